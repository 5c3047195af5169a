//! The Newton matrix `P + GᵀW²G` restricted to the dynamics, by stage: factored by a backward
//! Riccati pass, solved by a backward and a forward pass (`docs/rocp.md`).
//!
//! Stage k's variables are `z_k = (x_k, v_k)` (state, then the rest); the dynamics
//! `x_{k+1} = F_k z_k + c_k`. With the cost-to-go `½ xᵀP_{k+1}x + p_{k+1}ᵀx` of stage k + 1,
//! stage k's block `Q = H_k + F_kᵀP_{k+1}F_k` with `Q_vv = LLᵀ` gives `M_k = L⁻¹ Q_vx`,
//! `P_k = Q_xx − M_kᵀM_k`, and the solution `v_k = −L⁻ᵀ(M_k x_k + L⁻¹ q_v)`.

// The dense stage blocks are walked by index on purpose.
#![allow(clippy::needless_range_loop)]

use super::cones::Scaling;
use super::structure::{offsets, Structure, MAXZ};

/// In-place Cholesky `A = LLᵀ` of the `N × N` row-major block (lower triangle ← L, its
/// diagonal stored inverted: the triangular solves then multiply, and a division's latency
/// is off their dependency chains); false if the block is not positive definite. `N` is a constant so that the compiler unrolls the
/// tiny loops ([`sized`] picks it).
fn cholesky_n<const N: usize>(a: &mut [f64]) -> bool {
    let Some(a) = a.get_mut(..N * N) else {
        return false;
    };
    for j in 0..N {
        let mut d = a[j * N + j];
        for k in 0..j {
            d -= a[j * N + k] * a[j * N + k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let inv = 1.0 / d.sqrt();
        a[j * N + j] = inv;
        for i in j + 1..N {
            let mut v = a[i * N + j];
            for k in 0..j {
                v -= a[i * N + k] * a[j * N + k];
            }
            a[i * N + j] = v * inv;
        }
    }
    true
}

/// `b ← L⁻¹ b` with the factor of [`cholesky_n`].
fn forward_sub_n<const N: usize>(l: &[f64], b: &mut [f64]) -> bool {
    let (Some(l), Some(b)) = (l.get(..N * N), b.get_mut(..N)) else {
        return false;
    };
    for i in 0..N {
        let mut v = b[i];
        for k in 0..i {
            v -= l[i * N + k] * b[k];
        }
        b[i] = v * l[i * N + i];
    }
    true
}

/// `b ← L⁻ᵀ b` with the factor of [`cholesky_n`].
fn back_sub_n<const N: usize>(l: &[f64], b: &mut [f64]) -> bool {
    let (Some(l), Some(b)) = (l.get(..N * N), b.get_mut(..N)) else {
        return false;
    };
    for i in (0..N).rev() {
        let mut v = b[i];
        for k in i + 1..N {
            v -= l[k * N + i] * b[k];
        }
        b[i] = v * l[i * N + i];
    }
    true
}

/// One stage's elimination of its non-state variables from its block `q` (`nz × nz`,
/// `nz = nx + NV`, rows `stride` apart): `Q_vv = LLᵀ` into `l`, `M = L⁻¹Q_vx` into `mm`
/// (`NV × nx`), `P = Q_xx − MᵀM` into `p`; false if `Q_vv` is not positive definite.
fn eliminate_n<const NV: usize>(
    q: &[f64],
    stride: usize,
    nx: usize,
    l: &mut [f64],
    mm: &mut [f64],
    p: &mut [f64],
) -> bool {
    let nz = nx + NV;
    if nz == 0 || stride < nz {
        return false;
    }
    let (Some(q), Some(l), Some(mm), Some(p)) = (
        q.get(..(nz - 1) * stride + nz),
        l.get_mut(..NV * NV),
        mm.get_mut(..NV * nx),
        p.get_mut(..nx * nx),
    ) else {
        return false;
    };
    for i in 0..NV {
        let row = (nx + i) * stride + nx;
        l[i * NV..(i + 1) * NV].copy_from_slice(&q[row..row + NV]);
    }
    if !cholesky_n::<NV>(l) {
        return false;
    }
    for c in 0..nx {
        let mut col = [0.0; NV];
        for i in 0..NV {
            col[i] = q[(nx + i) * stride + c];
        }
        if !forward_sub_n::<NV>(l, &mut col) {
            return false;
        }
        for i in 0..NV {
            mm[i * nx + c] = col[i];
        }
    }
    for r in 0..nx {
        for c in r..nx {
            let mut v = q[c * stride + r];
            for i in 0..NV {
                v -= mm[i * nx + r] * mm[i * nx + c];
            }
            p[r * nx + c] = v;
            p[c * nx + r] = v;
        }
    }
    true
}

/// `$f::<n>(args…)` for a block size `n` in 0..=16 ([`MAXZ`]); false for any other size.
macro_rules! sized {
    ($n:expr, $f:ident($($a:expr),*)) => {
        match $n {
            0 => $f::<0>($($a),*),
            1 => $f::<1>($($a),*),
            2 => $f::<2>($($a),*),
            3 => $f::<3>($($a),*),
            4 => $f::<4>($($a),*),
            5 => $f::<5>($($a),*),
            6 => $f::<6>($($a),*),
            7 => $f::<7>($($a),*),
            8 => $f::<8>($($a),*),
            9 => $f::<9>($($a),*),
            10 => $f::<10>($($a),*),
            11 => $f::<11>($($a),*),
            12 => $f::<12>($($a),*),
            13 => $f::<13>($($a),*),
            14 => $f::<14>($($a),*),
            15 => $f::<15>($($a),*),
            16 => $f::<16>($($a),*),
            _ => false,
        }
    };
}

fn forward_sub(l: &[f64], n: usize, b: &mut [f64]) -> bool {
    sized!(n, forward_sub_n(l, b))
}

fn back_sub(l: &[f64], n: usize, b: &mut [f64]) -> bool {
    sized!(n, back_sub_n(l, b))
}

/// The factorization and the workspace of its solves.
pub struct Riccati {
    /// Stage blocks `Q` (at `Structure::hoff`).
    q: Vec<f64>,
    /// Cholesky factors of `Q_vv` (`nv × nv` at `loff`).
    l: Vec<f64>,
    loff: Vec<usize>,
    /// `M = L⁻¹ Q_vx` (`nv × nx` at `koff`).
    k: Vec<f64>,
    koff: Vec<usize>,
    /// `P` (`nx × nx` at `poff`).
    p: Vec<f64>,
    poff: Vec<usize>,
    /// Solve workspace: the cost-to-go's linear term (at `Structure::xoff`) and `L⁻¹ q_v`
    /// (at `voff`).
    pv: Vec<f64>,
    kv: Vec<f64>,
    voff: Vec<usize>,
    /// The stages' reduced sizes it was made for (`Structure::nzr`), and the two curvatures
    /// `(D_i, D_j)` of every mirrored pair at the last factorization.
    nzr: Vec<usize>,
    md: Vec<(f64, f64)>,
}

impl Riccati {
    pub fn new(st: &Structure) -> Riccati {
        let nv = |k: usize| st.nzr[k] - st.nx[k];
        let loff = offsets((0..st.nst).map(|k| nv(k) * nv(k)));
        let koff = offsets((0..st.nst).map(|k| nv(k) * st.nx[k]));
        let poff = offsets((0..st.nst).map(|k| st.nx[k] * st.nx[k]));
        let voff = offsets((0..st.nst).map(nv));
        Riccati {
            q: vec![0.0; st.h.len()],
            l: vec![0.0; loff[st.nst]],
            k: vec![0.0; koff[st.nst]],
            p: vec![0.0; poff[st.nst]],
            pv: vec![0.0; st.xoff[st.nst]],
            kv: vec![0.0; voff[st.nst]],
            loff,
            koff,
            poff,
            voff,
            nzr: st.nzr.clone(),
            md: vec![(0.0, 0.0); st.mirror.len()],
        }
    }

    /// The length of its largest vector (the stage blocks).
    pub fn len(&self) -> usize {
        self.q.len()
    }

    /// Whether this workspace has the sizes of `st`'s (reduced) stages.
    pub fn fits(&self, st: &Structure) -> bool {
        self.nzr == st.nzr && self.md.len() == st.mirror.len() && self.q.len() == st.h.len()
    }

    /// Every stage's block of `P + GᵀW²G` into `self.q`, on and below the diagonal (the
    /// entries above it are left as `P`'s, and nothing reads them).
    fn hessian_blocks(&mut self, st: &Structure, sc: &Scaling) {
        self.q.copy_from_slice(&st.h);
        let n_nn = st.cones.n_nn;
        for (i, w) in st.pptr.windows(2).take(n_nn).enumerate() {
            let d2 = sc.d[i] * sc.d[i];
            for &(at, v) in &st.pairs[w[0]..w[1]] {
                self.q[at] += d2 * v;
            }
        }
        // W² = η²(2wwᵀ − J): 2η² (Gᵀw)(Gᵀw)ᵀ − η² Σ_i J_ii g_i g_iᵀ.
        let mut at = n_nn;
        for (c, &d) in st.cones.socs.iter().enumerate() {
            let k = st.rstage[at];
            let (n, off) = (st.nz[k], st.hoff[k]);
            let e2 = sc.eta[c] * sc.eta[c];
            let mut a = [0.0; MAXZ];
            let mut used = [false; MAXZ];
            let (mut idx, mut nidx) = ([0usize; MAXZ], 0);
            for i in 0..d {
                let row = at + i;
                let sign = if i == 0 { -e2 } else { e2 };
                for &(p, v) in &st.pairs[st.pptr[row]..st.pptr[row + 1]] {
                    self.q[p] += sign * v;
                }
                for x in st.rptr[row]..st.rptr[row + 1] {
                    let li = st.rloc[x];
                    a[li] += sc.w[row] * st.rval[x];
                    if !used[li] {
                        used[li] = true;
                        idx[nidx] = li;
                        nidx += 1;
                    }
                }
            }
            for &x in &idx[..nidx] {
                let ax = 2.0 * e2 * a[x];
                for &y in idx[..nidx].iter().filter(|&&y| y <= x) {
                    self.q[off + x * n + y] += ax * a[y];
                }
            }
            at += d;
        }
    }

    /// Factors the Newton matrix at the scaling `sc`; false if a block is not positive definite.
    pub fn factor(&mut self, st: &Structure, sc: &Scaling) -> bool {
        self.hessian_blocks(st, sc);
        if !self.merge_mirrors(st) {
            return false;
        }
        for k in (0..st.nst).rev() {
            let (nx, nz, nzr) = (st.nx[k], st.nz[k], st.nzr[k]);
            let nv = nzr - nx;
            let off = st.hoff[k];
            if k + 1 < st.nst {
                let (nxn, po) = (st.nx[k + 1], self.poff[k + 1]);
                let (q, p) = (&mut self.q[off..off + nz * nz], &self.p[po..po + nxn * nxn]);
                if !add_ftpf(q, &st.f[st.foff[k]..], p, nxn, (nzr, nz)) {
                    return false;
                }
            }
            let q = &self.q[off..off + nz * nz];
            let l = &mut self.l[self.loff[k]..self.loff[k] + nv * nv];
            let mm = &mut self.k[self.koff[k]..self.koff[k] + nv * nx];
            let p = &mut self.p[self.poff[k]..self.poff[k] + nx * nx];
            if !sized!(nv, eliminate_n(q, nz, nx, l, mm, p)) {
                return false;
            }
        }
        true
    }

    /// Every mirrored pair `(i, j)` of a stage leaves `δ = z_i − z_j` in place of `z_i`:
    /// minimizing `½D_i z_i² + ½D_j z_j²` at a fixed difference gives it the curvature
    /// `D_i D_j / (D_i + D_j)` (`md` keeps `D_i`, `D_j` for the solve); false if a curvature
    /// is not positive.
    fn merge_mirrors(&mut self, st: &Structure) -> bool {
        for k in 0..st.nst {
            let (n, off) = (st.nz[k], st.hoff[k]);
            for m in st.mptr[k]..st.mptr[k + 1] {
                let (i, j) = st.mirror[m];
                let (di, dj) = (self.q[off + i * n + i], self.q[off + j * n + j]);
                if !(di > 0.0 && dj > 0.0 && (di + dj).is_finite()) {
                    return false;
                }
                self.md[m] = (di, dj);
                self.q[off + i * n + i] = di * dj / (di + dj);
            }
        }
        true
    }

    /// Solves `(P + GᵀW²G) dx + Aᵀdy = −g`, `A dx = ` the dynamics with constant `c` (by
    /// equality row: `dx_{k+1} = F_k dz_k + c`), with the last factorization (false: a block
    /// of a size the kernels do not take, which `Structure::new` rules out).
    pub fn solve(
        &mut self,
        st: &Structure,
        g: &[f64],
        c: &[f64],
        dx: &mut [f64],
        dy: &mut [f64],
    ) -> bool {
        for k in (0..st.nst).rev() {
            let (nx, nz, nzr) = (st.nx[k], st.nz[k], st.nzr[k]);
            let nv = nzr - nx;
            let mut qz = [0.0; MAXZ];
            let gk = &g[st.voff[k]..st.voff[k] + nz];
            qz[..nzr].copy_from_slice(&gk[..nzr]);
            // The pair's linear term in δ: (D_j g_i − D_i g_j) / (D_i + D_j).
            for m in st.mptr[k]..st.mptr[k + 1] {
                let ((i, j), (di, dj)) = (st.mirror[m], self.md[m]);
                qz[i] = (dj * gk[i] - di * gk[j]) / (di + dj);
            }
            if k + 1 < st.nst {
                // qz += F_kᵀ (P_{k+1} c_k + p_{k+1}).
                let (nxn, xo) = (st.nx[k + 1], st.xoff[k + 1]);
                let p = &self.p[self.poff[k + 1]..];
                let f = &st.f[st.foff[k]..];
                for r in 0..nxn {
                    let mut t = self.pv[xo + r];
                    for j in 0..nxn {
                        t += p[r * nxn + j] * c[st.eq[xo + j]];
                    }
                    for (q, &fv) in qz[..nzr].iter_mut().zip(&f[r * nz..r * nz + nzr]) {
                        *q += fv * t;
                    }
                }
            }
            let kv = &mut self.kv[self.voff[k]..self.voff[k] + nv];
            kv.copy_from_slice(&qz[nx..nzr]);
            if !forward_sub(&self.l[self.loff[k]..], nv, kv) {
                return false;
            }
            let mm = &self.k[self.koff[k]..];
            for r in 0..nx {
                let mut v = qz[r];
                for i in 0..nv {
                    v -= mm[i * nx + r] * kv[i];
                }
                self.pv[st.xoff[k] + r] = v;
            }
        }
        let mut x = [0.0; MAXZ];
        for k in 0..st.nst {
            let (nx, nz, nzr) = (st.nx[k], st.nz[k], st.nzr[k]);
            let nv = nzr - nx;
            let mm = &self.k[self.koff[k]..];
            let mut z = [0.0; MAXZ];
            z[..nx].copy_from_slice(&x[..nx]);
            for i in 0..nv {
                let mut v = self.kv[self.voff[k] + i];
                for j in 0..nx {
                    v += mm[i * nx + j] * x[j];
                }
                z[nx + i] = -v;
            }
            if !back_sub(&self.l[self.loff[k]..], nv, &mut z[nx..nzr]) {
                return false;
            }
            if k + 1 < st.nst {
                let (nxn, xo) = (st.nx[k + 1], st.xoff[k + 1]);
                let f = &st.f[st.foff[k]..];
                for r in 0..nxn {
                    let mut v = c[st.eq[xo + r]];
                    for (&fv, &zi) in f[r * nz..r * nz + nzr].iter().zip(&z[..nzr]) {
                        v += fv * zi;
                    }
                    x[r] = v;
                }
                let p = &self.p[self.poff[k + 1]..];
                for r in 0..nxn {
                    let mut grad = self.pv[xo + r];
                    for j in 0..nxn {
                        grad += p[r * nxn + j] * x[j];
                    }
                    dy[st.eq[xo + r]] = -grad;
                }
            }
            // Each pair from its difference: z_i = (D_j δ − g_i − g_j) / (D_i + D_j).
            let gk = &g[st.voff[k]..st.voff[k] + nz];
            for m in st.mptr[k]..st.mptr[k + 1] {
                let ((i, j), (di, dj)) = (st.mirror[m], self.md[m]);
                let delta = z[i];
                z[i] = (dj * delta - gk[i] - gk[j]) / (di + dj);
                z[j] = z[i] - delta;
            }
            dx[st.voff[k]..st.voff[k] + nz].copy_from_slice(&z[..nz]);
        }
        true
    }
}

/// `q += Fᵀ P F` on the first `NZ` variables, on and below the diagonal (`F`: `nxn` rows
/// `stride` apart at the start of `f`, `P`: `nxn × nxn`, `q`: rows `stride` apart), one row
/// of `P F` at a time; false if a slice is too short.
fn add_ftpf_n<const NZ: usize>(
    q: &mut [f64],
    f: &[f64],
    p: &[f64],
    nxn: usize,
    stride: usize,
) -> bool {
    if NZ == 0 || stride < NZ || nxn == 0 {
        return true;
    }
    let (Some(q), Some(f), Some(p)) = (
        q.get_mut(..(NZ - 1) * stride + NZ),
        f.get(..(nxn - 1) * stride + NZ),
        p.get(..nxn * nxn),
    ) else {
        return false;
    };
    for r in 0..nxn {
        let mut pf = [0.0; NZ];
        for j in 0..nxn {
            let prj = p[r * nxn + j];
            let fj = &f[j * stride..j * stride + NZ];
            for i in 0..NZ {
                pf[i] += prj * fj[i];
            }
        }
        let fr = &f[r * stride..r * stride + NZ];
        for a in 0..NZ {
            let fa = fr[a];
            if fa != 0.0 {
                let qa = &mut q[a * stride..a * stride + a + 1];
                for (qb, &p) in qa.iter_mut().zip(&pf[..=a]) {
                    *qb += fa * p;
                }
            }
        }
    }
    true
}

fn add_ftpf(q: &mut [f64], f: &[f64], p: &[f64], nxn: usize, (nzr, nz): (usize, usize)) -> bool {
    sized!(nzr, add_ftpf_n(q, f, p, nxn, nz))
}

#[cfg(test)]
mod tests {
    use super::super::cones::Scaling;
    use super::super::structure::tests::uniform;
    use super::super::structure::Structure;
    use super::super::{Qp, Stages};
    use super::Riccati;

    /// Three stages with elastic dynamics `x_{k+1} = A x_k + B u_k + s⁺_k − s⁻_k` (stage k < 2
    /// holds `x_k` (k ≥ 1), `u_k`, `s⁺_k`, then `s⁻_k`; stage 2 holds `x_2`), sign rows on the
    /// slacks, a box row per input and a cone on `x_1`; `P` diagonal on the states and inputs,
    /// and, with `couple`, a coupling of size `couple` between `u_0` and `s⁻_0` (any
    /// coupling, however small, keeps that pair from being mirrored).
    type Data = (
        Vec<(usize, usize, f64)>,
        Vec<(usize, usize, f64)>,
        Vec<f64>,
        Vec<f64>,
        Stages,
        usize,
    );

    fn elastic(seed: u64, couple: Option<f64>) -> Data {
        let mut rnd = uniform(seed);
        let (nx, nz) = (vec![0, 2, 2], vec![6, 8, 2]);
        let voff = [0, 6, 14, 16];
        let of: Vec<(usize, usize)> = (0..3)
            .flat_map(|k| (0..nz[k]).map(move |i| (k, i)))
            .collect();
        let var = |k: usize, i: usize| voff[k] + i;
        let (mut a, mut row) = (Vec::new(), 0);
        for k in 0..2 {
            let x0 = nx[k];
            for r in 0..2 {
                a.push((row, var(k + 1, r), 1.0));
                for i in 0..nx[k] + 2 {
                    a.push((row, var(k, i), rnd()));
                }
                a.push((row, var(k, x0 + 2 + r), -1.0));
                a.push((row, var(k, x0 + 4 + r), 1.0));
                row += 1;
            }
        }
        let n_eq = row;
        for k in 0..2 {
            let x0 = nx[k];
            for i in 0..4 {
                a.push((row, var(k, x0 + 2 + i), -1.0));
                row += 1;
            }
            a.push((row, var(k, x0), 1.0 + 0.1 * rnd()));
            row += 1;
        }
        let n_nn = row - n_eq;
        for r in 1..3 {
            a.push((row + r, var(1, r - 1), -1.0));
        }
        row += 3;
        let mut p = Vec::new();
        for k in 0..3 {
            for i in 0..nx[k] + if k < 2 { 2 } else { 0 } {
                p.push((var(k, i), var(k, i), 1.0 + rnd().abs()));
            }
        }
        if let Some(c) = couple {
            p.push((var(0, 0), var(0, 4), c));
        }
        let q = (0..16).map(|_| rnd()).collect();
        let b = (0..row).map(|_| 1.0 + rnd().abs()).collect();
        (p, a, q, b, Stages { of, nx, nz }, n_nn)
    }

    /// The Newton direction `(dx, dy)` at an interior point drawn from `seed`, and the
    /// structure's mirrored pairs.
    fn direction(d: &Data, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<(usize, usize)>) {
        let socs = [3];
        let qp = Qp {
            nvar: 16,
            p: &d.0,
            q: &d.2,
            a: &d.1,
            b: &d.3,
            n_eq: 4,
            n_nn: d.5,
            socs: &socs,
        };
        let st = Structure::new(&qp, &d.4).expect("structured");
        let k = st.cones.clone();
        let m = k.dim();
        let wave = |i: usize, f: f64| 0.3 + ((i as f64 + 1.0) * f * seed as f64).sin().abs();
        let mut s: Vec<f64> = (0..m).map(|i| wave(i, 0.7)).collect();
        let mut z: Vec<f64> = (0..m).map(|i| wave(i, 1.9)).collect();
        for v in [&mut s, &mut z] {
            let at = k.n_nn;
            v[at] = (v[at + 1].powi(2) + v[at + 2].powi(2)).sqrt() + 0.4;
        }
        let mut sc = Scaling::identity(&k);
        assert!(sc.update(&k, &s, &z));
        let mut ric = Riccati::new(&st);
        assert!(ric.factor(&st, &sc));
        let g: Vec<f64> = (0..16)
            .map(|i| (i as f64 * 0.61 + seed as f64).cos())
            .collect();
        let c: Vec<f64> = (0..4)
            .map(|i| (i as f64 * 1.3 - seed as f64).sin())
            .collect();
        let (mut dx, mut dy) = (vec![0.0; 16], vec![0.0; 4]);
        assert!(ric.solve(&st, &g, &c, &mut dx, &mut dy));
        (dx, dy, st.mirror.clone())
    }

    /// Keeping only the difference of a mirrored pair solves the same Newton system: the
    /// direction equals the one with a pair kept whole (kept from mirroring by a coupling
    /// of 1e-300, far below the rounding of every entry), to rounding.
    #[test]
    fn mirrored_pairs_give_the_direction_of_the_full_blocks() {
        for seed in 1..25 {
            let (dx, dy, mirror) = direction(&elastic(seed, None), seed);
            assert_eq!(mirror, [(3, 5), (2, 4), (5, 7), (4, 6)]);
            let (fx, fy, full) = direction(&elastic(seed, Some(1e-300)), seed);
            // s⁻_0's first component is coupled to u_0: stage 0 keeps that pair whole.
            assert_eq!(full, [(3, 5), (5, 7), (4, 6)]);
            for (a, b) in dx.iter().zip(&fx).chain(dy.iter().zip(&fy)) {
                assert!(
                    (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                    "{seed}: {a} vs {b}"
                );
            }
        }
    }
}
