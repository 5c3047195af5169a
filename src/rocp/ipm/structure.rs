//! The cone QP arranged by stage: dense stage blocks of `P`, dense dynamics `F_k`, the
//! inequality rows with their stage and local indices, and the products the iteration needs.

use super::cones::Cones;
use super::{Qp, Stages};

/// The largest number of variables of one stage (the stage blocks live on the stack).
pub const MAXZ: usize = 16;

/// The problem arranged by stage.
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
    /// The row of every entry (the same entries, for loops over all of them).
    pub rrow: Vec<usize>,
    /// Per inequality row `i`, the entries of `g_i g_iᵀ` as `(index into Structure::h, value)`
    /// at `[pptr[i], pptr[i+1])`: the row's rank-one term of `GᵀW²G`, in its stage's block.
    pub pptr: Vec<usize>,
    pub pairs: Vec<(usize, f64)>,
    /// Equality rows (CSR): global index and value.
    pub eptr: Vec<usize>,
    pub ecol: Vec<usize>,
    pub eval: Vec<f64>,
    pub cones: Cones,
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

/// Rows as CSR `(ptr, col, val)` from `(row, col, val)` entries of rows `0..nrows`.
fn csr(nrows: usize, a: &[(usize, usize, f64)]) -> Option<(Vec<usize>, Vec<usize>, Vec<f64>)> {
    let mut ptr = vec![0usize; nrows + 1];
    for &(r, _, _) in a {
        *ptr.get_mut(r + 1)? += 1;
    }
    for r in 0..nrows {
        ptr[r + 1] += ptr[r];
    }
    let mut fill = ptr.clone();
    let (mut col, mut val) = (vec![0; a.len()], vec![0.0; a.len()]);
    for &(r, c, v) in a {
        col[fill[r]] = c;
        val[fill[r]] = v;
        fill[r] += 1;
    }
    Some((ptr, col, val))
}

/// The dynamics by stage: `(f, foff, eq, xoff)` of [`Structure`].
type Dynamics = (Vec<f64>, Vec<usize>, Vec<usize>, Vec<usize>);

/// The inequality rows: `(rstage, rptr, rloc, rcol, rval, pptr, pairs)` of [`Structure`].
type Rows = (
    Vec<usize>,
    Vec<usize>,
    Vec<usize>,
    Vec<usize>,
    Vec<f64>,
    Vec<usize>,
    Vec<(usize, f64)>,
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
    let ineq: Vec<(usize, usize, f64)> =
        qp.a.iter()
            .filter(|t| t.0 >= qp.n_eq)
            .map(|&(r, c, v)| (r - qp.n_eq, c, v))
            .collect();
    let (rptr, rcol, rval) = csr(m, &ineq).ok_or("row index")?;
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
    let mut pptr = vec![0];
    let mut pairs = Vec::new();
    for (w, &k) in rptr.windows(2).zip(&rstage) {
        let (n, off) = (st.nz[k], hoff[k]);
        for a in w[0]..w[1] {
            for b in w[0]..w[1] {
                pairs.push((
                    off + st.of[rcol[a]].1 * n + st.of[rcol[b]].1,
                    rval[a] * rval[b],
                ));
            }
        }
        pptr.push(pairs.len());
    }
    Ok((rstage, rptr, rloc, rcol, rval, pptr, pairs))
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
        let eq_entries: Vec<(usize, usize, f64)> =
            a.iter().filter(|t| t.0 < qp.n_eq).copied().collect();
        let (eptr, ecol, eval) = csr(qp.n_eq, &eq_entries).ok_or("row index")?;
        let (f, foff, eq, xoff) = dynamics(&sst, &eptr, &ecol, &eval)?;
        let (rstage, rptr, rloc, rcol, rval, pptr, pairs) = inequality_rows(&sqp, &sst, &hoff)?;
        let mut rrow = vec![0; rcol.len()];
        for (i, w) in rptr.windows(2).enumerate() {
            rrow[w[0]..w[1]].fill(i);
        }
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
            rptr,
            rloc,
            rcol,
            rval,
            rrow,
            pptr,
            pairs,
            eptr,
            ecol,
            eval,
            cones: Cones {
                n_nn: qp.n_nn,
                socs: qp.socs.to_vec(),
            },
        })
    }

    /// `out = G x` (the inequality rows).
    pub fn mul_g(&self, x: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for ((&r, &c), &v) in self.rrow.iter().zip(&self.rcol).zip(&self.rval) {
            out[r] += v * x[c];
        }
    }

    /// `out += Gᵀ z`.
    pub fn add_gt(&self, z: &[f64], out: &mut [f64]) {
        for ((&r, &c), &v) in self.rrow.iter().zip(&self.rcol).zip(&self.rval) {
            out[c] += v * z[r];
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
