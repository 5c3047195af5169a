//! The convex subproblem of one SCP iteration as a clarabel SOCP with a fixed sparsity pattern.
//!
//! Variables `z = [u_0..u_{N-1}, x_1..x_N, s⁺_0..s⁺_{N-1}, s⁻_0..s⁻_{N-1}, σ_0..σ_{N-1},
//! w_1..w_N]` (σ only with interior checks; w is the penalized excess of the state trust region, so
//! that the trust region never makes a subproblem infeasible). Constraints, in cone order:
//! 1. zero cone: linearized dynamics `x_{k+1} = A_k x_k + B_k u_k + c_k + s⁺_k − s⁻_k`;
//! 2. nonnegative: trust region `|u_k − ū_k|_∞ ≤ Δ_u`, `|x_k − x̄_k|_∞ ≤ Δ_x + w_k`, `w ≥ 0`, `s⁺, s⁻ ≥ 0`, corridor at the samples
//!    `a·x_k ≤ b − ρ(k)` (k = 1..N), corridor at the linearized interior points of every
//!    period `a·x_{k+j/S} − σ_k ≤ b − ρ(k+1)` and `σ ≥ 0`;
//! 3. second-order cones: `‖u_k‖ ≤ u_max`, `‖x_k − x_j‖ ≤ r_j − ρ_c` (k = 1..N, every link
//!    not implied by the corridor: a link is left out when every vertex of the corridor lies
//!    inside its ball, since x_k is in the corridor at every sample),
//!    `‖x_N − x_des‖ ≤ ε − ρ(N)`.
//!
//! The pattern depends only on N, the number of half-planes and links and the midpoint flag,
//! so successive iterations only rewrite the values of `A` and `b` (`update_A`, `update_b`).

// The assembly walks parallel arrays (linearizations, guesses, rows) by index on purpose.
#![allow(clippy::needless_range_loop)]

pub use super::discretize::Lin;
use super::hessian::{cost_block, Hessian, M4};
use super::ipm;
use super::problem::{Problem, SocpMethod};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use std::cell::RefCell;

/// Index map of the variables, and the connectivity constraints the SOCP carries.
#[derive(Clone, Debug)]
pub struct Layout {
    pub n: usize,
    /// Indices into `Problem::links` of the constraints not implied by the corridor.
    pub links: Vec<usize>,
    /// Interior corridor checks per period (0: none).
    pub inner: usize,
    pub mid: bool,
    pub nvar: usize,
}

impl Layout {
    pub fn new(n: usize, inner: usize, links: Vec<usize>) -> Layout {
        let mid = inner > 0;
        Layout {
            n,
            links,
            inner,
            mid,
            nvar: 9 * n + if mid { n } else { 0 },
        }
    }
    pub fn u(&self, k: usize, c: usize) -> usize {
        2 * k + c
    }
    /// `k` in 1..=N.
    pub fn x(&self, k: usize, c: usize) -> usize {
        2 * self.n + 2 * (k - 1) + c
    }
    pub fn sp(&self, k: usize, c: usize) -> usize {
        4 * self.n + 2 * k + c
    }
    pub fn sn(&self, k: usize, c: usize) -> usize {
        6 * self.n + 2 * k + c
    }
    pub fn sig(&self, k: usize) -> usize {
        8 * self.n + k
    }
    /// Trust-region excess of `x_{k+1}`, k in 0..N.
    pub fn w(&self, k: usize) -> usize {
        8 * self.n + if self.mid { self.n } else { 0 } + k
    }
}

/// The stage structure of the variables for [`ipm`]: stage k in 0..=N holds `x_k` (its state,
/// k ≥ 1), then `u_k, s⁺_k, σ_k` (k < N), `w_{k−1}` (k ≥ 1, the trust-region excess of
/// `x_k`) and `s⁻_k` (k < N). Every row of the SOCP lies within one stage, the dynamics lead
/// from stage k to k + 1, and `P`'s blocks are the stages' `(x_k, u_k)`.
pub fn stages(lay: &Layout) -> ipm::Stages {
    let n = lay.n;
    let mut of = vec![(0, 0); lay.nvar];
    let (mut nx, mut nz) = (Vec::with_capacity(n + 1), Vec::with_capacity(n + 1));
    for k in 0..=n {
        let mut at = 0;
        let mut put = |v: usize, at: &mut usize| {
            of[v] = (k, *at);
            *at += 1;
        };
        if k >= 1 {
            put(lay.x(k, 0), &mut at);
            put(lay.x(k, 1), &mut at);
        }
        nx.push(at);
        if k < n {
            for c in 0..2 {
                put(lay.u(k, c), &mut at);
            }
            for c in 0..2 {
                put(lay.sp(k, c), &mut at);
            }
            if lay.mid {
                put(lay.sig(k), &mut at);
            }
        }
        if k >= 1 {
            put(lay.w(k - 1), &mut at);
        }
        // The dynamics slacks s⁻ last: each mirrors its s⁺ (the interior-point method's Riccati
        // pass keeps their difference alone, `ipm::structure`'s mirrored pairs).
        if k < n {
            for c in 0..2 {
                put(lay.sn(k, c), &mut at);
            }
        }
        nz.push(at);
    }
    ipm::Stages { of, nx, nz }
}

/// The data of one subproblem.
pub struct Data {
    /// `(row, col, value)`, in a fixed order with a fixed set of positions.
    pub trip: Vec<(usize, usize, f64)>,
    pub b: Vec<f64>,
    pub cones: Vec<SupportedConeT<f64>>,
    pub nrows: usize,
    /// First row of the interior corridor checks (`N · inner · half-planes` rows, by period,
    /// check point and half-plane).
    pub inner_row: usize,
    /// The rows by kind and period, in row order.
    pub groups: Vec<Group>,
}

/// Assembles the constraints around the guess `(ubar, Δ)` with the linearizations `lin`.
pub fn assemble(
    p: &Problem,
    lay: &Layout,
    lin: &[Lin],
    ubar: &[[f64; 2]],
    xbar: &[[f64; 2]],
    delta: (f64, f64),
) -> Data {
    // Capacities from the paper example's subproblems (with midpoints: about 62 entries,
    // 27 rows and one cone per period): a hint, not a limit.
    let mut rows = Rows {
        trip: Vec::with_capacity(64 * lay.n + 16),
        b: Vec::with_capacity(28 * lay.n + 8),
        row: 0,
        cones: Vec::with_capacity(lay.n + 4),
        groups: Vec::with_capacity(11 * lay.n + 1),
    };
    dynamics_rows(&mut rows, p, lay, lin);
    let n_eq = rows.row;
    trust_region_rows(&mut rows, lay, ubar, xbar, delta);
    sign_rows(&mut rows, lay);
    corridor_rows(&mut rows, p, lay);
    let inner_row = rows.row;
    inner_rows(&mut rows, p, lay, lin);
    let n_nn = rows.row - n_eq;
    rows.cones.push(SupportedConeT::ZeroConeT(n_eq));
    rows.cones.push(SupportedConeT::NonnegativeConeT(n_nn));
    cone_rows(&mut rows, p, lay);
    rows.finish();
    Data {
        trip: rows.trip,
        b: rows.b,
        cones: rows.cones,
        nrows: rows.row,
        inner_row,
        groups: rows.groups,
    }
}

/// The rows under construction: triplets, right-hand sides, the next row, the cones.
struct Rows {
    trip: Vec<(usize, usize, f64)>,
    b: Vec<f64>,
    row: usize,
    cones: Vec<SupportedConeT<f64>>,
    groups: Vec<Group>,
}

impl Rows {
    /// The rows from here on, up to the next mark, are `block`'s rows of period `k`.
    fn mark(&mut self, block: Block, k: usize) {
        if let Some(g) = self.groups.last_mut() {
            g.len = self.row - g.start;
        }
        self.groups.push(Group {
            block,
            k,
            start: self.row,
            len: 0,
        });
    }

    fn finish(&mut self) {
        if let Some(g) = self.groups.last_mut() {
            g.len = self.row - g.start;
        }
    }
}

/// The kinds of rows of the subproblem, in assembly order; each has one group of rows per
/// period (`k` as its constraints index it: the dynamics and inputs from 0, the states from 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Block {
    Dynamics,
    TrustU,
    TrustX,
    SignW,
    SignS,
    Corridor,
    Inner,
    Sigma,
    Input,
    Link,
    Terminal,
}

/// The rows `start..start + len` are `block`'s of period `k`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Group {
    pub block: Block,
    pub k: usize,
    pub start: usize,
    pub len: usize,
}

/// 1. Zero cone: the linearized dynamics `x_{k+1} = A_k x_k + B_k u_k + c_k + s⁺_k − s⁻_k`.
fn dynamics_rows(rows: &mut Rows, p: &Problem, lay: &Layout, lin: &[Lin]) {
    let n = lay.n;
    // 1. dynamics
    for k in 0..n {
        rows.mark(Block::Dynamics, k);
        let l = &lin[k];
        for r in 0..2 {
            rows.trip.push((rows.row, lay.x(k + 1, r), 1.0));
            let mut rhs = l.c[r];
            for c in 0..2 {
                if k >= 1 {
                    rows.trip.push((rows.row, lay.x(k, c), -l.a[r][c]));
                } else {
                    rhs += l.a[r][c] * p.x0[c];
                }
                rows.trip.push((rows.row, lay.u(k, c), -l.b[r][c]));
            }
            rows.trip.push((rows.row, lay.sp(k, r), -1.0));
            rows.trip.push((rows.row, lay.sn(k, r), 1.0));
            rows.b.push(rhs);
            rows.row += 1;
        }
    }
}

/// 2. Nonnegative orthant: the trust region `|u_k − ū_k|_∞ ≤ Δ_u`, `|x_k − x̄_k|_∞ ≤ Δ_x + w_k`.
fn trust_region_rows(
    rows: &mut Rows,
    lay: &Layout,
    ubar: &[[f64; 2]],
    xbar: &[[f64; 2]],
    (du, dx): (f64, f64),
) {
    let n = lay.n;
    // 2. nonnegative orthant
    for k in 0..n {
        rows.mark(Block::TrustU, k);
        for c in 0..2 {
            rows.trip.push((rows.row, lay.u(k, c), 1.0));
            rows.b.push(ubar[k][c] + du);
            rows.row += 1;
            rows.trip.push((rows.row, lay.u(k, c), -1.0));
            rows.b.push(du - ubar[k][c]);
            rows.row += 1;
        }
    }
    for k in 1..=n {
        rows.mark(Block::TrustX, k);
        for c in 0..2 {
            rows.trip.push((rows.row, lay.x(k, c), 1.0));
            rows.trip.push((rows.row, lay.w(k - 1), -1.0));
            rows.b.push(xbar[k][c] + dx);
            rows.row += 1;
            rows.trip.push((rows.row, lay.x(k, c), -1.0));
            rows.trip.push((rows.row, lay.w(k - 1), -1.0));
            rows.b.push(dx - xbar[k][c]);
            rows.row += 1;
        }
    }
}

/// `w ≥ 0`, `s⁺ ≥ 0`, `s⁻ ≥ 0`.
fn sign_rows(rows: &mut Rows, lay: &Layout) {
    let n = lay.n;
    for k in 0..n {
        rows.mark(Block::SignW, k);
        rows.trip.push((rows.row, lay.w(k), -1.0));
        rows.b.push(0.0);
        rows.row += 1;
    }
    for k in 0..n {
        rows.mark(Block::SignS, k);
        for c in 0..2 {
            rows.trip.push((rows.row, lay.sp(k, c), -1.0));
            rows.b.push(0.0);
            rows.row += 1;
            rows.trip.push((rows.row, lay.sn(k, c), -1.0));
            rows.b.push(0.0);
            rows.row += 1;
        }
    }
}

/// The corridor at the samples, `a·x_k ≤ b − ρ(k)` (k = 1..N).
fn corridor_rows(rows: &mut Rows, p: &Problem, lay: &Layout) {
    let n = lay.n;
    for k in 1..=n {
        rows.mark(Block::Corridor, k);
        for hp in &p.corridor.halfplanes {
            rows.trip.push((rows.row, lay.x(k, 0), hp.a[0]));
            rows.trip.push((rows.row, lay.x(k, 1), hp.a[1]));
            rows.b.push(p.corridor_rhs(hp.b, k));
            rows.row += 1;
        }
    }
}

/// The corridor at the linearized interior points of every period, `a·x_{k+j/S} − σ_k ≤ b − ρ(k+1)`, and `σ ≥ 0`.
fn inner_rows(rows: &mut Rows, p: &Problem, lay: &Layout, lin: &[Lin]) {
    let n = lay.n;
    if lay.mid {
        for k in 0..n {
            rows.mark(Block::Inner, k);
            let l = &lin[k];
            for (am, bm, cm) in l.inner.iter().take(lay.inner) {
                for hp in &p.corridor.halfplanes {
                    // a·(A_j x_k + B_j u_k + c_j) − σ_k ≤ b − ρ(k+1) − backoff
                    let ax = [
                        hp.a[0] * am[0][0] + hp.a[1] * am[1][0],
                        hp.a[0] * am[0][1] + hp.a[1] * am[1][1],
                    ];
                    let bu = [
                        hp.a[0] * bm[0][0] + hp.a[1] * bm[1][0],
                        hp.a[0] * bm[0][1] + hp.a[1] * bm[1][1],
                    ];
                    let mut rhs = p.corridor_rhs(hp.b, k + 1) - (hp.a[0] * cm[0] + hp.a[1] * cm[1]);
                    for c in 0..2 {
                        if k >= 1 {
                            rows.trip.push((rows.row, lay.x(k, c), ax[c]));
                        } else {
                            rhs -= ax[c] * p.x0[c];
                        }
                        rows.trip.push((rows.row, lay.u(k, c), bu[c]));
                    }
                    rows.trip.push((rows.row, lay.sig(k), -1.0));
                    rows.b.push(rhs);
                    rows.row += 1;
                }
            }
        }
        for k in 0..n {
            rows.mark(Block::Sigma, k);
            rows.trip.push((rows.row, lay.sig(k), -1.0));
            rows.b.push(0.0);
            rows.row += 1;
        }
    }
}

/// 3. Second-order cones: the input ball, the connectivity links the SOCP carries, the terminal ball.
fn cone_rows(rows: &mut Rows, p: &Problem, lay: &Layout) {
    let n = lay.n;
    for k in 0..n {
        rows.mark(Block::Input, k);
        rows.b.push(p.umax);
        for c in 0..2 {
            rows.trip.push((rows.row + 1 + c, lay.u(k, c), -1.0));
            rows.b.push(0.0);
        }
        rows.row += 3;
        rows.cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    for k in 1..=n {
        rows.mark(Block::Link, k);
        for l in lay.links.iter().filter_map(|&i| p.links.get(i)) {
            let xj = p.nbr_pos[l.slot];
            rows.b.push(p.link_radius(l.radius));
            for c in 0..2 {
                rows.trip.push((rows.row + 1 + c, lay.x(k, c), -1.0));
                rows.b.push(-xj[c]);
            }
            rows.row += 3;
            rows.cones.push(SupportedConeT::SecondOrderConeT(3));
        }
    }
    rows.mark(Block::Terminal, n);
    rows.b.push(p.terminal_radius());
    for c in 0..2 {
        rows.trip.push((rows.row + 1 + c, lay.x(n, c), -1.0));
        rows.b.push(-p.x_des[c]);
    }
    rows.row += 3;
    rows.cones.push(SupportedConeT::SecondOrderConeT(3));
}

/// The vertices of a bounded polygon `{a_i·x ≤ b_i}`.
pub fn vertices(hps: &[crate::geometry::HalfPlane]) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for i in 0..hps.len() {
        for j in i + 1..hps.len() {
            let (a, b) = (hps[i], hps[j]);
            let det = a.a[0] * b.a[1] - a.a[1] * b.a[0];
            if det.abs() < 1e-12 {
                continue;
            }
            let x = [
                (a.b * b.a[1] - b.b * a.a[1]) / det,
                (a.a[0] * b.b - b.a[0] * a.b) / det,
            ];
            if hps.iter().all(|h| h.margin(x) >= -1e-9) {
                out.push(x);
            }
        }
    }
    out
}

/// The connectivity constraints that the corridor does not imply (indices into `p.links`).
pub fn active_links(p: &Problem) -> Vec<usize> {
    let vs = vertices(&p.corridor.halfplanes);
    p.links
        .iter()
        .enumerate()
        .filter(|(_, l)| {
            let r = p.link_radius(l.radius);
            let Some(xj) = p.nbr_pos.get(l.slot) else {
                return true;
            };
            vs.len() < 3
                || vs
                    .iter()
                    .any(|v| (v[0] - xj[0]).hypot(v[1] - xj[1]) > r - 1e-9 * (1.0 + r))
        })
        .map(|(i, _)| i)
        .collect()
}

/// CSC from triplets with distinct positions; the order of `nzval` is by (column, row), so it
/// is the same for every call with the same set of positions.
fn csc(nrows: usize, ncols: usize, trip: &[(usize, usize, f64)]) -> CscMatrix<f64> {
    let mut t: Vec<(usize, usize, f64)> = trip.iter().map(|&(r, c, v)| (c, r, v)).collect();
    t.sort_by_key(|a| (a.0, a.1));
    let mut colptr = vec![0usize; ncols + 1];
    for &(c, _, _) in &t {
        colptr[c + 1] += 1;
    }
    for c in 0..ncols {
        colptr[c + 1] += colptr[c];
    }
    let rowval = t.iter().map(|x| x.1).collect();
    let nzval = t.iter().map(|x| x.2).collect();
    CscMatrix::new(nrows, ncols, colptr, rowval, nzval)
}

/// The quadratic cost `½ zᵀ P z + qᵀ z` (up to a constant) with the slack weight `lambda`:
/// the ROCP's cost plus `½ (z − z̄)ᵀ Ĥ (z − z̄)`, where `P`'s block on `(x_k, u_k)` is
/// `hess.blocks[k]` (the cost's own block plus Ĥ_k, positive semidefinite; for k = 0 only the
/// `u_0` part is used) and `z̄` is `hess`'s linearization point. Without `hess`: the cost alone.
/// The pattern of `P` is the same with or without `hess`.
fn cost(
    p: &Problem,
    lay: &Layout,
    lambda: f64,
    hess: Option<&Hessian>,
) -> (CscMatrix<f64>, Vec<f64>) {
    let n = lay.n;
    // The upper triangles of the 4×4 blocks (3 entries at k = 0) and the terminal weight.
    let mut trip = Vec::with_capacity(10 * n + 2);
    let mut q = vec![0.0; lay.nvar];
    for k in 0..n {
        let idx = [
            if k >= 1 { lay.x(k, 0) } else { usize::MAX },
            if k >= 1 { lay.x(k, 1) } else { usize::MAX },
            lay.u(k, 0),
            lay.u(k, 1),
        ];
        let c = cost_block(p, k);
        let m: &M4 = hess.and_then(|h| h.blocks.get(k)).unwrap_or(&c);
        for i in 0..4 {
            for j in 0..4 {
                if idx[i] == usize::MAX || idx[j] == usize::MAX || idx[i] > idx[j] {
                    continue;
                }
                trip.push((idx[i], idx[j], m[i][j]));
            }
        }
        if let Some(h) = hess {
            // q −= Ĥ z̄ with Ĥ = m − c.
            let zbar = [h.xs[k][0], h.xs[k][1], h.us[k][0], h.us[k][1]];
            for i in 0..4 {
                if idx[i] == usize::MAX {
                    continue;
                }
                for j in 0..4 {
                    if idx[j] == usize::MAX {
                        continue;
                    }
                    q[idx[i]] -= (m[i][j] - c[i][j]) * zbar[j];
                }
            }
        }
    }
    for c in 0..2 {
        trip.push((lay.x(n, c), lay.x(n, c), 2.0 * p.p[c]));
    }
    for k in 1..=n {
        for c in 0..2 {
            let w = if k < n { p.q[c] * p.h } else { p.p[c] };
            q[lay.x(k, c)] += -2.0 * w * p.x_des[c];
        }
    }
    for k in 0..n {
        for c in 0..2 {
            q[lay.sp(k, c)] = lambda;
            q[lay.sn(k, c)] = lambda;
        }
        if lay.mid {
            q[lay.sig(k)] = lambda;
        }
        q[lay.w(k)] = lambda;
    }
    (csc(lay.nvar, lay.nvar, &trip), q)
}

/// `½ (z − z̄)ᵀ Ĥ (z − z̄)` for the SOCP's variables `z`: the model's curvature term beyond
/// the cost (Ĥ_k = `hess.blocks[k]` − the cost's block).
pub fn curvature(hess: &Hessian, p: &Problem, lay: &Layout, z: &[f64]) -> f64 {
    let mut t = 0.0;
    for k in 0..lay.n.min(hess.blocks.len()) {
        let (m, c) = (&hess.blocks[k], cost_block(p, k));
        let mut d = [0.0; 4];
        if k >= 1 {
            for i in 0..2 {
                d[i] = z[lay.x(k, i)] - hess.xs[k][i];
            }
        }
        for i in 0..2 {
            d[2 + i] = z[lay.u(k, i)] - hess.us[k][i];
        }
        for i in 0..4 {
            for j in 0..4 {
                t += 0.5 * d[i] * (m[i][j] - c[i][j]) * d[j];
            }
        }
    }
    t
}

/// How far the subproblem's solution `z` with its multipliers `y` is from a KKT point of the
/// ROCP itself, judged with the rows `data` assembled from the linearization at `z` (and
/// otherwise the same rows as the subproblem's): the ∞-norm of the Lagrangian's gradient in
/// the inputs and states, `∇J(z) + Aᵀy`, relative to `1 +` its largest term, and the
/// complementarity `|Σ y_i (b_i − (A z)_i)|` over the cone rows. The subproblem's own KKT
/// conditions hold at the linearization it was solved with (to clarabel's accuracy), with the
/// curvature term centred at the previous iterate; at the new linearization that term is
/// zero, so both figures measure exactly what the linearization and the curvature missed.
pub fn kkt_residual(p: &Problem, lay: &Layout, data: &Data, z: &[f64], y: &[f64]) -> (f64, f64) {
    if z.len() != lay.nvar || y.len() != data.nrows || data.b.len() != data.nrows {
        return (f64::INFINITY, f64::INFINITY);
    }
    let (pm, q) = cost(p, lay, 0.0, None);
    // ∇J = P z + q with P stored upper triangular.
    let mut grad = q;
    for col in 0..pm.n {
        for i in pm.colptr[col]..pm.colptr[col + 1] {
            let (row, v) = (pm.rowval[i], pm.nzval[i]);
            grad[row] += v * z[col];
            if row != col {
                grad[col] += v * z[row];
            }
        }
    }
    let mut aty = vec![0.0; lay.nvar];
    let mut az = vec![0.0; data.nrows];
    let mut big = grad.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for &(r, c, v) in &data.trip {
        aty[c] += v * y[r];
        az[r] += v * z[c];
        big = big.max((v * y[r]).abs());
    }
    let cols = (0..lay.n)
        .flat_map(|k| [lay.u(k, 0), lay.u(k, 1)])
        .chain((1..=lay.n).flat_map(|k| [lay.x(k, 0), lay.x(k, 1)]));
    let res = cols.fold(0.0f64, |m, c| m.max((grad[c] + aty[c]).abs()));
    let compl: f64 = (2 * lay.n..data.nrows)
        .map(|r| y[r] * (data.b[r] - az[r]))
        .sum();
    (res / (1.0 + big), compl.abs())
}

/// The result of one SOCP.
pub enum SocpResult {
    /// Primal solution and its multipliers.
    Solved(Vec<f64>, Multipliers),
    PrimalInfeasible,
    Failed(String),
}

/// The multipliers of one solved subproblem.
pub struct Multipliers {
    /// Largest multiplier of the dynamics equalities.
    pub max_dyn: f64,
    /// The dynamics equalities' (row 2k + r: `x_{k+1, r}`).
    pub dynamics: Vec<f64>,
    /// The interior corridor checks' (by period, check point, half-plane), ≥ 0.
    pub inner: Vec<f64>,
    /// Every row's (clarabel's dual `z`, in row order).
    pub all: Vec<f64>,
}

/// A clarabel solver kept across SCP iterations (the pattern is fixed).
pub struct Socp {
    solver: Option<DefaultSolver<f64>>,
    /// Set when clarabel refused a data update; every later iteration rebuilds.
    rebuild: bool,
    lambda: f64,
    /// The slack weight or the Hessian changed since the solver was set up.
    lambda_changed: bool,
    hess: Option<Hessian>,
    /// The constraint matrix's positions in triplet order and the permutation to CSC order
    /// (`nzval[i] = trip[perm[i]].2`), from the set-up.
    pattern: Option<Pattern>,
    /// Subproblems solved by the structured method, and by clarabel.
    pub counts: SolveCounts,
    /// The structured method's last solution `(x, z)`, the next subproblem's start, and the
    /// row groups of its subproblem.
    last: Option<(Vec<f64>, Vec<f64>)>,
    last_groups: Vec<Group>,
    /// The slack weight `last` was solved with.
    last_lambda: f64,
    /// The previous sample's solution, the first subproblem's start when no subproblem of
    /// this run has been solved yet.
    carried: Option<Carry>,
    /// The structured method's arrangement of the last subproblem (the next one, of the same
    /// pattern, refreshes it).
    ipm_cache: ipm::Cache,
}

thread_local! {
    /// The interior-point arrangements of this thread's finished SCP runs, most recent last:
    /// in the closed loop every sample is a new run one period shorter, so a run's pattern is
    /// rarely its predecessor's but often that of an earlier run (another agent, another
    /// transition, at the same horizon). A refreshed arrangement is the one a new one would
    /// be, to the bit (`ipm::solve_cached`), so the pool changes no result.
    static IPM_POOL: RefCell<Vec<ipm::Cache>> = const { RefCell::new(Vec::new()) };
}

/// How many arrangements [`IPM_POOL`] keeps per thread, and how many bytes in all (about:
/// `ipm::Cache::bytes`); an arrangement larger than the whole budget is not kept.
const IPM_POOL_SIZE: usize = 32;
const IPM_POOL_BYTES: usize = 8 << 20;

/// A pooled arrangement for a problem of these dimensions, the most recent one that holds
/// them (else an empty one), with `current` given to the pool in its place.
fn pooled_cache(
    nvar: usize,
    n_eq: usize,
    n_nn: usize,
    socs: &[usize],
    current: &mut ipm::Cache,
) -> ipm::Cache {
    let current = std::mem::take(current);
    IPM_POOL
        .try_with(|pool| {
            let Ok(mut pool) = pool.try_borrow_mut() else {
                return ipm::Cache::default();
            };
            let found = pool
                .iter()
                .rposition(|c| c.holds(nvar, n_eq, n_nn, socs))
                .map(|i| pool.remove(i));
            give_back(&mut pool, current);
            found.unwrap_or_default()
        })
        .unwrap_or_default()
}

/// Puts `cache` in the pool (when it holds anything within the budget), dropping the oldest
/// beyond the pool's size and bytes.
fn give_back(pool: &mut Vec<ipm::Cache>, cache: ipm::Cache) {
    if cache.is_empty() || cache.bytes() > IPM_POOL_BYTES {
        return;
    }
    pool.push(cache);
    let mut bytes: usize = pool.iter().map(ipm::Cache::bytes).sum();
    while pool.len() > IPM_POOL_SIZE || bytes > IPM_POOL_BYTES {
        bytes -= pool.remove(0).bytes();
    }
}

impl Drop for Socp {
    fn drop(&mut self) {
        let cache = std::mem::take(&mut self.ipm_cache);
        // `try_with`: nothing is kept while the thread's storage is being torn down.
        let _ = IPM_POOL.try_with(|pool| {
            if let Ok(mut pool) = pool.try_borrow_mut() {
                give_back(&mut pool, cache);
            }
        });
    }
}

/// A structured solution kept for the next sample of the closed loop, with the layout and
/// row groups of its subproblem (the shift initialization of real-time NMPC, applied to the
/// interior-point method's primal and dual point).
#[derive(Clone, Debug)]
pub struct Carry {
    lay: Layout,
    groups: Vec<Group>,
    /// The slack weight the point was solved with.
    lambda: f64,
    x: Vec<f64>,
    z: Vec<f64>,
}

impl Carry {
    /// The point shifted by one period into the subproblem of layout `lay` and row groups
    /// `groups`: period `k` takes the carried period `k + 1`, variable by variable and row
    /// group by row group. `None` unless `lay` is the carried layout one period shorter with
    /// the same links and checks, and every row group has a counterpart of the same size.
    pub fn shifted(&self, lay: &Layout, groups: &[Group]) -> Option<(Vec<f64>, Vec<f64>)> {
        let old = &self.lay;
        if lay.n + 1 != old.n
            || lay.links != old.links
            || lay.inner != old.inner
            || self.x.len() != old.nvar
        {
            return None;
        }
        let mut x = vec![0.0; lay.nvar];
        for k in 0..lay.n {
            for c in 0..2 {
                x[lay.u(k, c)] = self.x[old.u(k + 1, c)];
                x[lay.sp(k, c)] = self.x[old.sp(k + 1, c)];
                x[lay.sn(k, c)] = self.x[old.sn(k + 1, c)];
                x[lay.x(k + 1, c)] = self.x[old.x(k + 2, c)];
            }
            if lay.mid {
                x[lay.sig(k)] = self.x[old.sig(k + 1)];
            }
            x[lay.w(k)] = self.x[old.w(k + 1)];
        }
        // Both subproblems list their groups block by block in the same order, periods
        // ascending within a block, so the counterparts are found in one forward scan (a
        // group without one, or out of that order, gives up the shift).
        let mut old_groups = self.groups.iter();
        let mut z = Vec::with_capacity(self.z.len());
        for g in groups {
            let o = old_groups.find(|o| o.block == g.block && o.k == g.k + 1)?;
            if o.len != g.len || z.len() != g.start {
                return None;
            }
            z.extend_from_slice(self.z.get(o.start..o.start + o.len)?);
        }
        Some((x, z))
    }
}

/// How many subproblems each solver took (the structured method's fallbacks included in
/// `clarabel`).
#[derive(Clone, Copy, Debug, Default)]
pub struct SolveCounts {
    pub structured: u32,
    pub clarabel: u32,
    /// Interior-point iterations of the structured method.
    pub ipm_iterations: u32,
}

/// A previous solution's duals `z` (rows `groups`) made dual feasible for a slack weight
/// changed by `dl`: the penalized variables (`w`, `s⁺`, `s⁻`, `σ`) carry the weight as their
/// linear cost, and each has its own sign row `−v ≤ 0`, so stationarity in `v`,
/// `λ − z_sign + (the other rows' terms) = 0`, holds again with `z_sign + dl`. The weight
/// typically grows ~8× after the first subproblem. Interior-point iterations of all the
/// subproblems of `benches/rocp.rs` (cold, warm and RTI), without → with: N = 6 1,489 →
/// 1,207, N = 12 1,682 → 1,517, N = 24 1,891 → 1,753, N = 30 1,968 → 1,812.
pub fn reweigh_slack_duals(z: &mut [f64], groups: &[Group], dl: f64) {
    if dl == 0.0 {
        return;
    }
    for g in groups {
        if matches!(g.block, Block::SignW | Block::SignS | Block::Sigma) {
            if let Some(rows) = z.get_mut(g.start..g.start + g.len) {
                for v in rows {
                    *v += dl;
                }
            }
        }
    }
}

/// Positions `(row, col)` in triplet order, and the permutation to CSC order.
type Pattern = (Vec<(usize, usize)>, Vec<usize>);

/// The permutation that sorts triplets into CSC order (by column, then row).
fn csc_order(trip: &[(usize, usize, f64)]) -> Vec<usize> {
    let mut perm: Vec<usize> = (0..trip.len()).collect();
    perm.sort_by_key(|&i| (trip[i].1, trip[i].0));
    perm
}

impl Socp {
    pub fn new(lambda: f64) -> Socp {
        Socp {
            solver: None,
            rebuild: false,
            lambda,
            lambda_changed: false,
            hess: None,
            pattern: None,
            counts: SolveCounts::default(),
            last: None,
            last_groups: Vec::new(),
            last_lambda: lambda,
            carried: None,
            ipm_cache: ipm::Cache::default(),
        }
    }

    /// The first subproblem starts from `c` shifted by one period (when the layouts
    /// correspond; otherwise as without it).
    pub fn start_from(&mut self, c: Carry) {
        self.carried = Some(c);
    }

    /// The last structured solution, for the next sample ([`Socp::start_from`]).
    pub fn carry(&self, lay: &Layout) -> Option<Carry> {
        let (x, z) = self.last.as_ref()?;
        Some(Carry {
            lay: lay.clone(),
            groups: self.last_groups.clone(),
            lambda: self.last_lambda,
            x: x.clone(),
            z: z.clone(),
        })
    }

    /// The values of `trip` in the CSC order of the set-up's pattern, if `trip` has the same
    /// positions (it always does for one layout; otherwise the solver is rebuilt).
    fn a_values(&self, trip: &[(usize, usize, f64)]) -> Option<Vec<f64>> {
        let (rc, perm) = self.pattern.as_ref()?;
        let same = rc.len() == trip.len() && rc.iter().zip(trip).all(|(a, t)| *a == (t.0, t.1));
        same.then(|| perm.iter().map(|&i| trip[i].2).collect())
    }

    /// The second-order information of the following subproblems (`None`: the cost alone).
    pub fn set_hessian(&mut self, hess: Option<Hessian>) {
        self.hess = hess;
        self.lambda_changed = true;
    }

    pub fn hessian(&self) -> Option<&Hessian> {
        self.hess.as_ref()
    }

    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// Changes the slack weight (a `q` update on the next solve).
    pub fn set_lambda(&mut self, lambda: f64) {
        if lambda != self.lambda {
            self.lambda = lambda;
            self.lambda_changed = true;
        }
    }

    /// Solves the subproblem: with the structured method first (unless `p.solver.method` says
    /// clarabel), with clarabel if that does not reach its tolerances.
    pub fn solve(&mut self, p: &Problem, lay: &Layout, data: Data) -> SocpResult {
        if p.solver.method == SocpMethod::Structured {
            if let Some((x, duals, its)) = self.solve_structured(p, lay, &data) {
                self.counts.structured += 1;
                self.counts.ipm_iterations += its;
                return solved(p, lay, &data, x, duals);
            }
        }
        self.counts.clarabel += 1;
        self.solve_clarabel(p, lay, data)
    }

    /// The structured interior-point method on the subproblem (`None`: it did not solve it).
    fn solve_structured(
        &mut self,
        p: &Problem,
        lay: &Layout,
        data: &Data,
    ) -> Option<(Vec<f64>, Vec<f64>, u32)> {
        let (pm, q) = cost(p, lay, self.lambda, self.hess.as_ref());
        let mut pt = Vec::with_capacity(pm.nzval.len());
        for col in 0..pm.n {
            for i in pm.colptr[col]..pm.colptr[col + 1] {
                pt.push((pm.rowval[i], col, pm.nzval[i]));
            }
        }
        // ipm takes the rows in the order zero cone, orthant, second-order cones.
        let (mut n_eq, mut n_nn, mut socs) = (0, 0, Vec::new());
        for c in &data.cones {
            match c {
                SupportedConeT::ZeroConeT(d) if n_nn == 0 && socs.is_empty() => n_eq += d,
                SupportedConeT::NonnegativeConeT(d) if socs.is_empty() => n_nn += d,
                SupportedConeT::SecondOrderConeT(d) => socs.push(*d),
                _ => return None,
            }
        }
        let qp = ipm::Qp {
            nvar: lay.nvar,
            p: &pt,
            q: &q,
            a: &data.trip,
            b: &data.b,
            n_eq,
            n_nn,
            socs: &socs,
        };
        let set = ipm::Settings {
            tol_feas: p.solver.tol_feas,
            tol_gap: p.solver.tol_gap,
            max_iter: p.solver.max_iter.min(50),
        };
        let shifted = match (&self.last, self.carried.take()) {
            (None, Some(c)) => c.shifted(lay, &data.groups).map(|(x, mut z)| {
                reweigh_slack_duals(&mut z, &data.groups, self.lambda - c.lambda);
                (x, z)
            }),
            _ => None,
        };
        if let Some((_, z)) = self.last.as_mut() {
            reweigh_slack_duals(z, &data.groups, self.lambda - self.last_lambda);
            self.last_lambda = self.lambda;
        }
        let warm = match (&self.last, &shifted) {
            (Some((x, z)), _) | (None, Some((x, z))) => Some(ipm::Warm { x, z }),
            (None, None) => None,
        };
        if !self.ipm_cache.holds(lay.nvar, n_eq, n_nn, &socs) {
            self.ipm_cache = pooled_cache(lay.nvar, n_eq, n_nn, &socs, &mut self.ipm_cache);
        }
        match ipm::solve_cached(&qp, &stages(lay), set, warm, &mut self.ipm_cache) {
            ipm::Outcome::Solved { x, z, iterations } => {
                self.last = Some((x.clone(), z.clone()));
                self.last_lambda = self.lambda;
                self.last_groups.clone_from(&data.groups);
                Some((x, z, iterations))
            }
            ipm::Outcome::Unstructured(_) | ipm::Outcome::Stopped(_) => None,
        }
    }

    fn solve_clarabel(&mut self, p: &Problem, lay: &Layout, data: Data) -> SocpResult {
        let mut reused = false;
        let values = if self.rebuild || self.solver.is_none() {
            None
        } else {
            self.a_values(&data.trip)
        };
        if let Some(nzval) = values {
            if let Some(s) = self.solver.as_mut() {
                let q_ok = !self.lambda_changed || {
                    let (pm, q) = cost(p, lay, self.lambda, self.hess.as_ref());
                    s.update_P(&pm.nzval).is_ok() && s.update_q(&q).is_ok()
                };
                if q_ok && s.update_A(&nzval).is_ok() && s.update_b(&data.b).is_ok() {
                    reused = true;
                } else {
                    self.rebuild = true;
                }
            }
        }
        self.lambda_changed = false;
        if !reused && self.solver.is_some() {
            // A refused update or a changed pattern: rebuild from now on.
            self.rebuild = true;
        }
        if !reused {
            let a = csc(data.nrows, lay.nvar, &data.trip);
            self.pattern = Some((
                data.trip.iter().map(|t| (t.0, t.1)).collect(),
                csc_order(&data.trip),
            ));
            let (pm, q) = cost(p, lay, self.lambda, self.hess.as_ref());
            let settings = DefaultSettingsBuilder::default()
                .verbose(false)
                .max_iter(p.solver.max_iter)
                .tol_feas(p.solver.tol_feas)
                .tol_gap_abs(p.solver.tol_gap)
                .tol_gap_rel(p.solver.tol_gap)
                .presolve_enable(false)
                .input_sparse_dropzeros(false)
                // Iterative refinement halves the speed and is not needed at these sizes: the
                // results are checked on the nonlinear prediction anyway.
                .iterative_refinement_enable(false)
                .build();
            let settings = match settings {
                Ok(s) => s,
                Err(e) => return SocpResult::Failed(format!("SettingsError: {e}")),
            };
            match DefaultSolver::new(&pm, &q, &a, &data.b, &data.cones, settings) {
                Ok(s) => self.solver = Some(s),
                Err(e) => return SocpResult::Failed(format!("SetupError: {e}")),
            }
        }
        let Some(s) = self.solver.as_mut() else {
            return SocpResult::Failed("SetupError".into());
        };
        s.solve();
        match s.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                solved(p, lay, &data, s.solution.x.clone(), s.solution.z.clone())
            }
            // Only a full-accuracy certificate counts as infeasibility; a reduced-accuracy one
            // is reported as a solver failure.
            SolverStatus::PrimalInfeasible => SocpResult::PrimalInfeasible,
            st => SocpResult::Failed(format!("{st:?}")),
        }
    }
}

/// The result of a solved subproblem: its primal solution `x` and the dual `z` of every row.
fn solved(p: &Problem, lay: &Layout, data: &Data, x: Vec<f64>, z: Vec<f64>) -> SocpResult {
    let n_eq = 2 * lay.n;
    let dynamics: Vec<f64> = z.iter().take(n_eq).copied().collect();
    let max_dyn = dynamics.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let n_inner = lay.n * lay.inner * p.corridor.halfplanes.len();
    let inner = z
        .get(data.inner_row..data.inner_row + n_inner)
        .map(<[f64]>::to_vec)
        .unwrap_or_default();
    SocpResult::Solved(
        x,
        Multipliers {
            max_dyn,
            dynamics,
            inner,
            all: z,
        },
    )
}
