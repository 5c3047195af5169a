//! The cone QP arranged by stage: dense stage blocks of `P`, dense dynamics `F_k`, the
//! inequality rows with their stage and local indices, and the products the iteration needs.

use super::cones::Cones;
use super::{Qp, Stages};

/// The largest number of variables of one stage (the stage blocks live on the stack).
pub const MAXZ: usize = 16;

/// The problem arranged by stage.
#[derive(Debug, PartialEq)]
pub struct Structure {
    pub nst: usize,
    pub nx: Vec<usize>,
    pub nz: Vec<usize>,
    /// The variables are renumbered by stage: local variable i of stage k is `voff[k] + i`,
    /// and original variable v is `pos[v]`. Everything below is in that numbering.
    pub voff: Vec<usize>,
    pub pos: Vec<usize>,
    /// `q`, and `P`'s upper-triangle entries.
    pub q: Vec<f64>,
    pub p: Vec<(usize, usize, f64)>,
    /// `P`'s block of stage k, dense `nz × nz` row-major at `hoff[k]`.
    pub h: Vec<f64>,
    pub hoff: Vec<usize>,
    /// Dynamics of stage k → k + 1, `x_{k+1} = F_k z_k + c`: `F_k` dense `nx_{k+1} × nz_k` at
    /// `foff[k]`.
    pub f: Vec<f64>,
    pub foff: Vec<usize>,
    /// The equality row that defines state variable r of stage k + 1: `eq[xoff[k + 1] + r]`.
    pub eq: Vec<usize>,
    /// Offset of stage k's state in vectors by state (`Σ_{j<k} nx_j`).
    pub xoff: Vec<usize>,
    /// Inequality rows (CSR): stage, entries `[rptr[i], rptr[i+1])` with local index, global
    /// index and value.
    pub rstage: Vec<usize>,
    pub rptr: Vec<usize>,
    pub rloc: Vec<usize>,
    pub rcol: Vec<usize>,
    pub rval: Vec<f64>,
    /// Runs `(first row, rows, entries per row)` of rows with the same number of entries.
    pub runs: Vec<(usize, usize, usize)>,
    /// The same entries by column (CSC): entries `[cptr[j], cptr[j+1])` of column `j`, in
    /// row order, with their row, their CSR entry and their value.
    pub cptr: Vec<usize>,
    pub crow: Vec<usize>,
    pub cent: Vec<usize>,
    pub cval: Vec<f64>,
    /// Per inequality row `i`, the entries of `g_i g_iᵀ` on and below the diagonal as `(index
    /// into Structure::h, value)` at `[pptr[i], pptr[i+1])`: the row's rank-one term of
    /// `GᵀW²G`, in its stage's block (the Riccati pass reads the lower triangles only).
    pub pptr: Vec<usize>,
    pub pairs: Vec<(usize, f64)>,
    /// Equality rows (CSR): global index and value.
    pub eptr: Vec<usize>,
    pub ecol: Vec<usize>,
    pub eval: Vec<f64>,
    pub cones: Cones,
    /// Mirrored pairs of stage k (at `mptr[k]..mptr[k + 1]`): local variables `(i, j)`, `j` one
    /// of the stage's last ones, that reach the rest of the problem only through the
    /// dynamics, with opposite columns of `F_k` (`F_k e_i = −F_k e_j ≠ 0`), and are otherwise
    /// alone in their rows (diagonal in `P`, each inequality row on them an orthant row on
    /// one of them alone). The pair enters as `δ = z_i − z_j`, which the Riccati pass keeps
    /// in place of `z_i`, its first `nzr[k]` variables (`docs/rocp.md`, "Mirrored pairs").
    pub nzr: Vec<usize>,
    pub mptr: Vec<usize>,
    pub mirror: Vec<(usize, usize)>,
    /// What [`Structure::refresh`] needs: the pattern of `A` it was built from, the stages
    /// (original and renumbered), the original index of every renumbered variable, and the
    /// entry of `A` behind every equality and inequality CSR entry.
    a_rc: Vec<(usize, usize)>,
    st_of: Vec<(usize, usize)>,
    sst: Stages,
    vars: Vec<usize>,
    eperm: Vec<usize>,
    rperm: Vec<usize>,
}

/// `out[r] = Σ_t val[E r + t] x[col[E r + t]]` for a run of rows of `E` entries each, every
/// sum from 0 in entry order (the additions of the loop over a row's entries).
fn run_products<const E: usize>(out: &mut [f64], col: &[usize], val: &[f64], x: &[f64]) {
    for ((o, c), g) in out
        .iter_mut()
        .zip(col.chunks_exact(E))
        .zip(val.chunks_exact(E))
    {
        let mut v = 0.0;
        for t in 0..E {
            v += g[t] * x[c[t]];
        }
        *o = v;
    }
}

/// The runs `(first row, rows, entries per row)` of consecutive rows with the same number of
/// entries (rows without entries included, as runs of 0).
fn row_runs(rptr: &[usize]) -> Vec<(usize, usize, usize)> {
    let mut runs: Vec<(usize, usize, usize)> = Vec::new();
    for (r, w) in rptr.windows(2).enumerate() {
        let e = w[1] - w[0];
        match runs.last_mut() {
            Some(last) if last.2 == e => last.1 += 1,
            _ => runs.push((r, 1, e)),
        }
    }
    runs
}

/// Prefix sums of `sizes`, starting at 0 (`sizes.len() + 1` entries).
pub fn offsets(sizes: impl Iterator<Item = usize>) -> Vec<usize> {
    let mut out = vec![0];
    let mut at = 0;
    for s in sizes {
        at += s;
        out.push(at);
    }
    out
}

/// Rows as CSR `(ptr, col, val, from)` from the entries `a[i]` (`(row, col, val)`, rows
/// `row − first` in `0..nrows`) for `i` in `take`: `from[e]` is the `i` behind CSR entry `e`.
fn csr(nrows: usize, first: usize, a: &[(usize, usize, f64)], take: &[usize]) -> Option<Csr> {
    let mut ptr = vec![0usize; nrows + 1];
    for &i in take {
        let r = a.get(i)?.0.checked_sub(first)?;
        *ptr.get_mut(r + 1)? += 1;
    }
    for r in 0..nrows {
        ptr[r + 1] += ptr[r];
    }
    let mut fill = ptr.clone();
    let n = take.len();
    let (mut col, mut val, mut from) = (vec![0; n], vec![0.0; n], vec![0; n]);
    for &i in take {
        let (r, c, v) = a[i];
        let e = fill[r - first];
        col[e] = c;
        val[e] = v;
        from[e] = i;
        fill[r - first] += 1;
    }
    Some((ptr, col, val, from))
}

/// CSR rows: `(ptr, col, val, from)` of [`csr`].
type Csr = (Vec<usize>, Vec<usize>, Vec<f64>, Vec<usize>);

/// The dynamics by stage: `(f, foff, eq, xoff)` of [`Structure`].
type Dynamics = (Vec<f64>, Vec<usize>, Vec<usize>, Vec<usize>);

/// The CSR entries `rptr`, `rcol` by column (`ncol` columns): `(cptr, crow, cent)` of
/// [`Structure`], each column's entries in CSR order (so by row); `None` if a column index is
/// out of range.
type Csc = (Vec<usize>, Vec<usize>, Vec<usize>);
fn by_column(rptr: &[usize], rcol: &[usize], ncol: usize) -> Option<Csc> {
    let mut cptr = vec![0; ncol + 1];
    for &c in rcol {
        *cptr.get_mut(c.checked_add(1)?).filter(|_| c < ncol)? += 1;
    }
    for j in 0..ncol {
        cptr[j + 1] += cptr[j];
    }
    let (mut crow, mut cent) = (vec![0; rcol.len()], vec![0; rcol.len()]);
    let mut next = cptr.clone();
    for (i, w) in rptr.windows(2).enumerate() {
        for e in w[0]..w[1] {
            let at = next.get_mut(*rcol.get(e)?)?;
            *crow.get_mut(*at)? = i;
            *cent.get_mut(*at)? = e;
            *at += 1;
        }
    }
    Some((cptr, crow, cent))
}

/// The inequality rows: `(rstage, rptr, rloc, rcol, rval, pptr, pairs)` of [`Structure`], and
/// the entry of `A` behind every entry.
type Rows = (
    Vec<usize>,
    Vec<usize>,
    Vec<usize>,
    Vec<usize>,
    Vec<f64>,
    Vec<usize>,
    Vec<(usize, f64)>,
    Vec<usize>,
);

/// Whether the dimensions of `qp` and `st` agree (and every stage fits [`MAXZ`]).
fn dimensions_agree(qp: &Qp, st: &Stages) -> bool {
    let nst = st.nz.len();
    let m = qp.b.len();
    st.of.len() == qp.nvar
        && st.nx.len() == nst
        && qp.q.len() == qp.nvar
        && qp.n_eq + qp.n_nn + qp.socs.iter().sum::<usize>() == m
        && nst > 0
        && st.nx[0] == 0
        && st.nz.iter().zip(&st.nx).all(|(&z, &x)| x <= z && z <= MAXZ)
        && st.of.iter().all(|&(k, i)| k < nst && i < st.nz[k])
        && qp.a.iter().all(|&(r, c, _)| r < m && c < qp.nvar)
        && qp.p.iter().all(|&(r, c, _)| r < qp.nvar && c < qp.nvar)
}

/// The global index of every local variable (`vars`, `voff`), every one exactly once.
fn stage_map(qp: &Qp, st: &Stages) -> Result<(Vec<usize>, Vec<usize>), &'static str> {
    let voff = offsets(st.nz.iter().copied());
    if voff[st.nz.len()] != qp.nvar {
        return Err("stage map");
    }
    let mut vars = vec![usize::MAX; qp.nvar];
    for (v, &(k, i)) in st.of.iter().enumerate() {
        vars[voff[k] + i] = v;
    }
    if vars.contains(&usize::MAX) {
        return Err("stage map");
    }
    Ok((vars, voff))
}

/// `P`'s dense block of every stage (`h`, `hoff`).
fn p_blocks(qp: &Qp, st: &Stages) -> Result<(Vec<f64>, Vec<usize>), &'static str> {
    let hoff = offsets(st.nz.iter().map(|n| n * n));
    let mut h = vec![0.0; hoff[st.nz.len()]];
    for &(r, c, v) in qp.p {
        let ((kr, ir), (kc, ic)) = (st.of[r], st.of[c]);
        if kr != kc {
            return Err("P couples stages");
        }
        let n = st.nz[kr];
        h[hoff[kr] + ir * n + ic] += v;
        if ir != ic {
            h[hoff[kr] + ic * n + ir] += v;
        }
    }
    Ok((h, hoff))
}

/// The dense `F_k` of every stage from the equality rows (CSR `eptr`, `ecol`, `eval`): each
/// row must define one state variable of the next stage (coefficient 1) from the variables of
/// its stage.
fn dynamics(
    st: &Stages,
    eptr: &[usize],
    ecol: &[usize],
    eval: &[f64],
) -> Result<Dynamics, &'static str> {
    let nst = st.nz.len();
    let xoff = offsets(st.nx.iter().copied());
    let foff = offsets((0..nst).map(|k| {
        if k + 1 < nst {
            st.nx[k + 1] * st.nz[k]
        } else {
            0
        }
    }));
    let mut f = vec![0.0; foff[nst]];
    let mut eq = vec![usize::MAX; xoff[nst]];
    for (row, w) in eptr.windows(2).enumerate() {
        let ent = w[0]..w[1];
        let top = ent
            .clone()
            .map(|e| st.of[ecol[e]].0)
            .max()
            .ok_or("empty equality")?;
        if top == 0 {
            return Err("equality without a next state");
        }
        let mut next = None;
        for e in ent.clone() {
            let (k, i) = st.of[ecol[e]];
            if k == top {
                if next.is_some() || i >= st.nx[k] || eval[e] != 1.0 {
                    return Err("equality's next state");
                }
                next = Some(i);
            } else if k + 1 != top {
                return Err("equality spans stages");
            }
        }
        let r = next.ok_or("equality's next state")?;
        if eq[xoff[top] + r] != usize::MAX {
            return Err("state defined twice");
        }
        eq[xoff[top] + r] = row;
        let nzk = st.nz[top - 1];
        for e in ent {
            let (k, i) = st.of[ecol[e]];
            if k + 1 == top {
                f[foff[k] + r * nzk + i] -= eval[e];
            }
        }
    }
    if eq.contains(&usize::MAX) {
        return Err("state without dynamics");
    }
    Ok((f, foff, eq, xoff))
}

/// The inequality rows with their stage (every row, and every cone, within one stage) and the
/// entries of their rank-one terms.
fn inequality_rows(qp: &Qp, st: &Stages, hoff: &[usize]) -> Result<Rows, &'static str> {
    let m = qp.b.len() - qp.n_eq;
    let take: Vec<usize> = (0..qp.a.len()).filter(|&i| qp.a[i].0 >= qp.n_eq).collect();
    let (rptr, rcol, rval, rperm) = csr(m, qp.n_eq, qp.a, &take).ok_or("row index")?;
    let rloc = rcol.iter().map(|&c| st.of[c].1).collect();
    let mut rstage = Vec::with_capacity(m);
    for w in rptr.windows(2) {
        let mut ks = (w[0]..w[1]).map(|e| st.of[rcol[e]].0);
        let stage = ks.next().unwrap_or(usize::MAX);
        if ks.any(|k| k != stage) {
            return Err("row couples stages");
        }
        rstage.push(stage);
    }
    let mut at = qp.n_nn;
    for &d in qp.socs {
        let cone = &mut rstage[at..at + d];
        let stage = cone.iter().copied().find(|&k| k != usize::MAX).unwrap_or(0);
        if d < 2 || cone.iter().any(|&k| k != usize::MAX && k != stage) {
            return Err("cone couples stages");
        }
        cone.fill(stage);
        at += d;
    }
    for k in rstage.iter_mut().filter(|k| **k == usize::MAX) {
        *k = 0;
    }
    let mut pptr = Vec::with_capacity(m + 1);
    pptr.push(0);
    let mut pairs = Vec::with_capacity(rptr.windows(2).map(|w| (w[1] - w[0]).pow(2)).sum());
    for (w, &k) in rptr.windows(2).zip(&rstage) {
        let (n, off) = (st.nz[k], hoff[k]);
        for a in w[0]..w[1] {
            for b in w[0]..w[1] {
                let (la, lb) = (st.of[rcol[a]].1, st.of[rcol[b]].1);
                if la >= lb {
                    pairs.push((off + la * n + lb, rval[a] * rval[b]));
                }
            }
        }
        pptr.push(pairs.len());
    }
    Ok((rstage, rptr, rloc, rcol, rval, pptr, pairs, rperm))
}

impl Structure {
    pub fn new(qp: &Qp, st: &Stages) -> Result<Structure, &'static str> {
        if !dimensions_agree(qp, st) {
            return Err("dimensions");
        }
        let (vars, voff) = stage_map(qp, st)?;
        // Renumber by stage.
        let pos: Vec<usize> = st.of.iter().map(|&(k, i)| voff[k] + i).collect();
        let a: Vec<(usize, usize, f64)> = qp.a.iter().map(|&(r, c, v)| (r, pos[c], v)).collect();
        let p: Vec<(usize, usize, f64)> =
            qp.p.iter()
                .map(|&(r, c, v)| (pos[r].min(pos[c]), pos[r].max(pos[c]), v))
                .collect();
        let q: Vec<f64> = vars.iter().map(|&v| qp.q[v]).collect();
        let sst = Stages {
            of: vars.iter().map(|&v| st.of[v]).collect(),
            nx: st.nx.clone(),
            nz: st.nz.clone(),
        };
        let sqp = Qp {
            nvar: qp.nvar,
            p: &p,
            q: &q,
            a: &a,
            b: qp.b,
            n_eq: qp.n_eq,
            n_nn: qp.n_nn,
            socs: qp.socs,
        };
        let (h, hoff) = p_blocks(&sqp, &sst)?;
        let take: Vec<usize> = (0..a.len()).filter(|&i| a[i].0 < qp.n_eq).collect();
        let (eptr, ecol, eval, eperm) = csr(qp.n_eq, 0, &a, &take).ok_or("row index")?;
        let (f, foff, eq, xoff) = dynamics(&sst, &eptr, &ecol, &eval)?;
        let (rstage, rptr, rloc, rcol, rval, pptr, pairs, rperm) =
            inequality_rows(&sqp, &sst, &hoff)?;
        let (cptr, crow, cent) = by_column(&rptr, &rcol, pos.len()).ok_or("column index")?;
        let cval = cent.iter().map(|&e| rval[e]).collect();
        Ok(Structure {
            nst: st.nz.len(),
            nx: st.nx.clone(),
            nz: st.nz.clone(),
            voff,
            pos,
            q,
            p,
            h,
            hoff,
            f,
            foff,
            eq,
            xoff,
            rstage,
            runs: row_runs(&rptr),
            rptr,
            rloc,
            rcol,
            rval,
            cptr,
            crow,
            cent,
            cval,
            pptr,
            pairs,
            eptr,
            ecol,
            eval,
            cones: Cones {
                n_nn: qp.n_nn,
                socs: qp.socs.to_vec(),
            },
            nzr: Vec::new(),
            mptr: Vec::new(),
            mirror: Vec::new(),
            a_rc: qp.a.iter().map(|t| (t.0, t.1)).collect(),
            st_of: st.of.clone(),
            sst,
            vars,
            eperm,
            rperm,
        })
        .map(|mut s| {
            s.find_mirrors();
            s
        })
    }

    /// The mirrored pairs of every stage ([`Structure::mirror`]), from the current values.
    fn find_mirrors(&mut self) {
        let nvar = self.pos.len();
        // Per variable: whether every inequality row on it is an orthant row on it alone, and
        // whether it has one.
        let (mut alone, mut has_row) = (vec![true; nvar], vec![false; nvar]);
        for (r, w) in self.rptr.windows(2).enumerate() {
            let ent = &self.rcol[w[0]..w[1]];
            let single = ent.len() == 1 && r < self.cones.n_nn;
            for &c in ent {
                alone[c] &= single;
                has_row[c] = true;
            }
        }
        self.nzr.clear();
        self.mptr.clear();
        self.mirror.clear();
        self.mptr.push(0);
        for k in 0..self.nst {
            let n = self.nz[k];
            let mut nzr = n;
            if k + 1 < self.nst {
                let (nxn, f) = (self.nx[k + 1], &self.f[self.foff[k]..]);
                let h = &self.h[self.hoff[k]..self.hoff[k] + n * n];
                let ok = |i: usize| {
                    let v = self.voff[k] + i;
                    alone[v] && has_row[v] && (0..n).all(|c| c == i || h[i * n + c] == 0.0)
                };
                let col = |i: usize| (0..nxn).map(move |r| f[r * n + i]);
                let start = self.mirror.len();
                'trailing: while nzr > self.nx[k] + 1 {
                    let j = nzr - 1;
                    let partner = self.mirror[start..].iter().any(|&(a, _)| a == j);
                    if !partner && ok(j) {
                        for i in self.nx[k]..j {
                            let used = self.mirror[start..].iter().any(|&(a, _)| a == i);
                            if !used
                                && ok(i)
                                && col(i).any(|v| v != 0.0)
                                && col(i).zip(col(j)).all(|(a, b)| a == -b)
                            {
                                self.mirror.push((i, j));
                                nzr -= 1;
                                continue 'trailing;
                            }
                        }
                    }
                    break;
                }
            }
            self.nzr.push(nzr);
            self.mptr.push(self.mirror.len());
        }
    }

    /// Takes the values of `qp` when it has the pattern of `A`, the stages and the cones this
    /// structure was built from (`None` otherwise): the result is then the structure
    /// [`Structure::new`] would build from `qp`, to the bit, for a fraction of its work.
    /// `P` may have another pattern (its blocks are rebuilt).
    pub fn refresh(&mut self, qp: &Qp, st: &Stages) -> Option<Result<(), &'static str>> {
        let same = qp.nvar == self.pos.len()
            && qp.n_eq == self.eptr.len() - 1
            && qp.b.len() == qp.n_eq + self.rptr.len() - 1
            && qp.n_nn == self.cones.n_nn
            && qp.socs == self.cones.socs.as_slice()
            && qp.q.len() == qp.nvar
            && st.of == self.st_of
            && st.nx == self.nx
            && st.nz == self.nz
            && qp.a.len() == self.a_rc.len()
            && qp.a.iter().zip(&self.a_rc).all(|(t, rc)| (t.0, t.1) == *rc)
            && qp.p.iter().all(|&(r, c, _)| r < qp.nvar && c < qp.nvar);
        same.then(|| self.refill(qp, st))
    }

    /// The values of [`Structure::refresh`].
    fn refill(&mut self, qp: &Qp, st: &Stages) -> Result<(), &'static str> {
        let pos = &self.pos;
        self.p.clear();
        self.p.extend(
            qp.p.iter()
                .map(|&(r, c, v)| (pos[r].min(pos[c]), pos[r].max(pos[c]), v)),
        );
        for (q, &v) in self.q.iter_mut().zip(&self.vars) {
            *q = qp.q[v];
        }
        // The original numbering reaches the same stage blocks in the same order.
        self.h = p_blocks(qp, st)?.0;
        for (val, &i) in self.eval.iter_mut().zip(&self.eperm) {
            *val = qp.a[i].2;
        }
        self.f = dynamics(&self.sst, &self.eptr, &self.ecol, &self.eval)?.0;
        for (val, &i) in self.rval.iter_mut().zip(&self.rperm) {
            *val = qp.a[i].2;
        }
        for (val, &e) in self.cval.iter_mut().zip(&self.cent) {
            *val = self.rval[e];
        }
        let mut at = 0;
        for w in self.rptr.windows(2) {
            for a in w[0]..w[1] {
                for b in w[0]..w[1] {
                    if self.rloc[a] >= self.rloc[b] {
                        self.pairs[at].1 = self.rval[a] * self.rval[b];
                        at += 1;
                    }
                }
            }
        }
        self.find_mirrors();
        Ok(())
    }

    /// `out = G x` (the inequality rows), row by row with the sum in a register: the same
    /// additions in the same order as entry by entry into `out`, without a store and a load
    /// of `out[r]` between two entries of a row.
    ///
    /// The rows come in runs of rows with the same number of entries (each block of rows of
    /// the SOCP is assembled period after period: `runs`), and each run is one loop whose
    /// rows' sums are unrolled to that number.
    pub fn mul_g(&self, x: &[f64], out: &mut [f64]) {
        for &(start, rows, e) in &self.runs {
            let (Some(o), Some(col), Some(val)) = (
                out.get_mut(start..start + rows),
                self.rcol.get(self.rptr[start]..self.rptr[start] + rows * e),
                self.rval.get(self.rptr[start]..self.rptr[start] + rows * e),
            ) else {
                continue;
            };
            match e {
                0 => o.fill(0.0),
                1 => run_products::<1>(o, col, val, x),
                2 => run_products::<2>(o, col, val, x),
                3 => run_products::<3>(o, col, val, x),
                4 => run_products::<4>(o, col, val, x),
                5 => run_products::<5>(o, col, val, x),
                _ => {
                    for ((o, c), g) in o.iter_mut().zip(col.chunks(e)).zip(val.chunks(e)) {
                        let mut v = 0.0;
                        for (&c, &g) in c.iter().zip(g) {
                            v += g * x[c];
                        }
                        *o = v;
                    }
                }
            }
        }
    }

    /// `out += Gᵀ z`, column by column (rows ascending: the additions into each `out[c]` of
    /// a pass over the rows, in their order).
    pub fn add_gt(&self, z: &[f64], out: &mut [f64]) {
        for (o, w) in out.iter_mut().zip(self.cptr.windows(2)) {
            let mut v = *o;
            for (&r, &g) in self.crow[w[0]..w[1]].iter().zip(&self.cval[w[0]..w[1]]) {
                v += g * z[r];
            }
            *o = v;
        }
    }

    /// `out = A x` (the equality rows) and `grad += Aᵀ y`.
    pub fn mul_a_add_at(&self, x: &[f64], y: &[f64], out: &mut [f64], grad: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            let mut v = 0.0;
            for e in self.eptr[i]..self.eptr[i + 1] {
                let c = self.ecol[e];
                v += self.eval[e] * x[c];
                grad[c] += self.eval[e] * y[i];
            }
            *o = v;
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    type Triplets = Vec<(usize, usize, f64)>;
    /// `P`, `A` (triplets), `q`, `b` and the stages.
    pub(in crate::rocp::ipm) type Data = (Triplets, Triplets, Vec<f64>, Vec<f64>, Stages);

    /// A deterministic sequence in [−0.5, 0.5) from `seed` (a linear congruential generator).
    pub(in crate::rocp::ipm) fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        }
    }

    /// A stage-structured QP of three stages (states of two, inputs of two), its values
    /// drawn from `seed`: dynamics `x_{k+1} = F_k z_k`, a box row and a three-row cone per
    /// stage, and `P` diagonal (or with one coupling inside each stage when `coupled`).
    pub(in crate::rocp::ipm) fn qp_data(seed: u64, coupled: bool) -> Data {
        let mut rnd = uniform(seed);
        // Stage k holds x_k (k ≥ 1, 2 variables) and u_k (k < 2, 2 variables).
        let (nx, nz) = (vec![0, 2, 2], vec![2, 4, 2]);
        let voff = offsets(nz.iter().copied());
        let of: Vec<(usize, usize)> = (0..3)
            .flat_map(|k| (0..nz[k]).map(move |i| (k, i)))
            .collect();
        let var = |k: usize, i: usize| voff[k] + i;
        let mut a = Vec::new();
        let mut row = 0;
        for (k, &nzk) in nz.iter().enumerate().take(2) {
            for r in 0..2 {
                a.push((row, var(k + 1, r), 1.0));
                for i in 0..nzk {
                    a.push((row, var(k, i), rnd()));
                }
                row += 1;
            }
        }
        for k in 0..3 {
            a.push((row, var(k, 0), 1.0 + rnd()));
            row += 1;
        }
        for k in 0..3 {
            for r in 1..3 {
                a.push((row + r, var(k, r - 1), -1.0 + 0.1 * rnd()));
            }
            row += 3;
        }
        let mut p: Vec<(usize, usize, f64)> = (0..8).map(|v| (v, v, 1.0 + rnd().abs())).collect();
        if coupled {
            p.push((var(1, 0), var(1, 2), 0.1 * rnd()));
        }
        let q = (0..8).map(|_| rnd()).collect();
        let b = (0..row).map(|_| 1.0 + rnd().abs()).collect();
        (p, a, q, b, Stages { of, nx, nz })
    }

    /// `G x` and `out + Gᵀ z` by rows and by columns are, to the bit, the sums entry by entry
    /// in CSR order (the order of the loops they replaced).
    /// The QP of [`qp_data`]'s data: 8 variables, 4 equality rows, 3 orthant rows, then the
    /// cones `socs`.
    pub(in crate::rocp::ipm) fn data_qp<'a>(d: &'a Data, socs: &'a [usize]) -> Qp<'a> {
        Qp {
            nvar: 8,
            p: &d.0,
            q: &d.2,
            a: &d.1,
            b: &d.3,
            n_eq: 4,
            n_nn: 3,
            socs,
        }
    }

    #[test]
    fn the_row_and_column_products_equal_the_entry_by_entry_sums_to_the_bit() {
        let socs = [3, 3, 3];
        for seed in 1..20 {
            let data = qp_data(seed, seed % 2 == 0);
            let (qp, st) = (data_qp(&data, &socs), &data.4);
            let s = Structure::new(&qp, st).expect("structured");
            let m = s.rptr.len() - 1;
            let x: Vec<f64> = (0..8)
                .map(|i| (seed as f64 + i as f64 * 0.37).sin())
                .collect();
            let z: Vec<f64> = (0..m)
                .map(|i| (seed as f64 * 1.7 + i as f64).cos())
                .collect();
            let (mut gx, mut want_gx) = (vec![f64::NAN; m], vec![0.0; m]);
            let base: Vec<f64> = (0..8).map(|i| 0.1 * i as f64 - 0.3).collect();
            let (mut gtz, mut want_gtz) = (base.clone(), base);
            for (i, w) in s.rptr.windows(2).enumerate() {
                for e in w[0]..w[1] {
                    want_gx[i] += s.rval[e] * x[s.rcol[e]];
                    want_gtz[s.rcol[e]] += s.rval[e] * z[i];
                }
            }
            s.mul_g(&x, &mut gx);
            s.add_gt(&z, &mut gtz);
            let bits = |v: &[f64]| v.iter().map(|a| a.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&gx), bits(&want_gx), "seed {seed}: G x");
            assert_eq!(bits(&gtz), bits(&want_gtz), "seed {seed}: Gᵀ z");
        }
    }

    #[test]
    fn a_refreshed_structure_is_the_structure_built_from_the_new_values() {
        let socs = [3, 3, 3];
        let (p1, a1, q1, b1, st) = qp_data(1, false);
        let one = Qp {
            nvar: 8,
            p: &p1,
            q: &q1,
            a: &a1,
            b: &b1,
            n_eq: 4,
            n_nn: 3,
            socs: &socs,
        };
        for (seed, coupled) in [(2, false), (3, true)] {
            let (p2, a2, q2, b2, st2) = qp_data(seed, coupled);
            assert_eq!(st2, st);
            let two = Qp {
                nvar: 8,
                p: &p2,
                q: &q2,
                a: &a2,
                b: &b2,
                n_eq: 4,
                n_nn: 3,
                socs: &socs,
            };
            let mut s = Structure::new(&one, &st).expect("structured");
            assert_eq!(s.refresh(&two, &st), Some(Ok(())));
            assert_eq!(s, Structure::new(&two, &st).expect("structured"));
        }
        // Another pattern of A is not refreshed.
        let mut a3 = a1.clone();
        a3.pop();
        let three = Qp { a: &a3, ..one };
        let mut s = Structure::new(&one, &st).expect("structured");
        assert_eq!(s.refresh(&three, &st), None);
        // Nor are dynamics whose next state's coefficient is not 1, as `new` rejects them.
        let mut a4 = a1.clone();
        assert_eq!(a4[0], (0, 2, 1.0), "the first row's next state");
        a4[0].2 = 2.0;
        let four = Qp { a: &a4, ..one };
        assert!(Structure::new(&four, &st).is_err());
        assert_eq!(s.refresh(&four, &st), Some(Err("equality's next state")));
    }
}
