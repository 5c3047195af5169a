//! Sequential convex programming for the ROCP (docs/semantics.md §6), its outcome, and the
//! identification of the binding constraint when it is infeasible.

use super::discretize::{
    offset, rk4_state, rk4_state_mid, rk4_step, AffineMap, Discretization, Lin, Step, INNER, M2,
};
use super::hessian::{lagrangian_hessian, Weights};
use super::problem::Problem;
use super::socp::{
    active_links, assemble, curvature, kkt_residual, Carry, Layout, Multipliers, Socp, SocpResult,
};
use crate::dynamics::Coupling;
use crate::geometry::{HalfPlane, Side};
use serde::Serialize;
use std::cell::Cell;
use std::time::Instant;

/// The relative KKT residual at which an accepted iterate is taken as converged
/// ([`kkt_residual`]). Chosen by measurement: on the 68 instances of `benches/rocp.rs` the
/// optima move by at most 5e-9 relative (1e-4 would move them by 7.5e-9 and save no more
/// subproblems).
const KKT_TOL: f64 = 1e-5;

/// The accepted step (in units of the full trust region, as `Trial::normalized`) up to which
/// the next subproblem keeps the previous subproblem's Lagrangian Hessian, re-centred at the
/// new iterate, instead of computing it anew (four perturbed RK4 steps per period). Chosen by
/// measurement on `benches/rocp.rs`: up to 3e-2 the SOCPs and interior-point iterations of
/// every horizon are the same as with a new Hessian every time (N = 12: 170 SOCPs, 1,517
/// iterations) and the instructions fall 3.4 % (N = 12); at 0.1 the SOCPs grow (172).
const HESSIAN_REUSE: f64 = 3e-2;

thread_local! {
    /// The deadline of the solves on this thread ([`with_deadline`]).
    static DEADLINE: Cell<Option<Instant>> = const { Cell::new(None) };
}

/// Status of a solve stopped by [`with_deadline`]'s deadline (never seen by a caller of
/// `with_deadline`, which discards the result).
pub const DEADLINE_STATUS: &str = "Deadline";

/// Runs `f` (solves of this module, on this thread) under `deadline`: every SCP run looks at it
/// before each convex subproblem and stops when it has passed. `None` when the deadline passed
/// before `f` returned: its result is then discarded whatever it is, since a stopped solve
/// decides nothing (a bisection over stopped solves neither). So the time limit of a run is as
/// fine as one convex subproblem, not one whole ROCP solve or diagnosis.
pub fn with_deadline<T>(deadline: Option<Instant>, f: impl FnOnce() -> T) -> Option<T> {
    let previous = DEADLINE.with(|d| d.replace(deadline));
    let out = f();
    DEADLINE.with(|d| d.set(previous));
    match deadline {
        Some(t) if Instant::now() >= t => None,
        _ => Some(out),
    }
}

fn deadline_passed() -> bool {
    DEADLINE
        .with(|d| d.get())
        .is_some_and(|t| Instant::now() >= t)
}

/// A solution of the ROCP: the inputs `u_0..u_{N-1}` and the predicted states `x_0..x_N` (the
/// nonlinear prediction of the discretized model from `x0`, not the SOCP's variables).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Solution {
    pub inputs: Vec<[f64; 2]>,
    pub states: Vec<[f64; 2]>,
    /// Σ (eᵀQe + uᵀRu)·h + e_Nᵀ P e_N on the predicted states.
    pub cost: f64,
    /// SOCPs solved (accepted and rejected SCP steps).
    pub iterations: u32,
    /// The SCP budget ran out (or its trust region collapsed) before a stationary point, or a
    /// real-time iteration ([`Warm::real_time`]) stopped at its first feasible iterate: the
    /// last iterate, whose nonlinear prediction meets every constraint, is returned. Feasible
    /// all the same; its cost bounds the local optimum from above.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub unconverged: bool,
}

/// Which tightened constraint a robust tightening empties.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Tightened {
    /// The corridor: ρ is at least its Chebyshev radius (`margin`).
    Corridor,
    /// The terminal ball: ρ(T_z) ≥ ε (`margin`).
    Terminal,
    /// Connectivity with neighbour slot `slot`: ρ_c ≥ its radius (`margin`).
    Connectivity { slot: usize },
}

/// The constraint that makes the ROCP infeasible, with its numbers.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Binding {
    /// Feasible with a larger input bound; `needed` is the smallest bound found feasible by
    /// bisection on cold solves (as the transition oracle solves; decided answers only) to a
    /// relative 1e-3, rounded up to four significant digits and verified feasible at that
    /// value.
    InputBound { needed: f64, umax: f64 },
    /// Feasible without the corridor. `margin` is the smallest (tightened) corridor margin of
    /// the closest trajectory found (negative: outside), at time offset `at` (a sample or a
    /// predicted midpoint) on `side`.
    Corridor { side: Side, margin: f64, at: f64 },
    /// Feasible without connectivity to neighbour `slot`: the closest trajectory found reaches
    /// `distance` from it at `sample`, the (tightened) radius is `radius`.
    Connectivity {
        slot: usize,
        distance: f64,
        radius: f64,
        sample: usize,
    },
    /// None of the single relaxations above restores feasibility: the terminal ball (radius
    /// `eps`, tightened) is not reached; the closest trajectory ends at `distance`.
    Terminal { distance: f64, eps: f64 },
    /// Feasible with ρ ≡ 0, or a tightened set is empty: `rho` at time offset `at` against the
    /// size `margin` of the constraint it empties.
    RobustTightening {
        rho: f64,
        at: f64,
        margin: f64,
        constraint: Tightened,
    },
}

/// How infeasibility was established.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Evidence {
    /// A constraint set is empty (checked before solving): a set emptied by the tightening, or
    /// the terminal ball outside a connectivity ball.
    EmptySet,
    /// clarabel proved the SOCP primal infeasible (the constraint sets do not intersect).
    PrimalInfeasible,
    /// SCP converged with a nonzero dynamics slack.
    Slack,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Infeasibility {
    pub binding: Binding,
    pub evidence: Evidence,
    /// ℓ1 norm of the dynamics slack at convergence (0 unless `evidence` is `Slack`).
    pub slack: f64,
    pub iterations: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum Outcome {
    Feasible(Solution),
    Infeasible(Infeasibility),
    /// clarabel did not solve a subproblem (`NumericalError`, `InsufficientProgress`,
    /// `MaxIterations`, ...) or SCP hit a limit (`ScpMaxIterations`,
    /// `ScpTrustRegionCollapsed`). Never a statement about feasibility.
    SolverFailure {
        status: String,
        iterations: u32,
    },
}

impl Outcome {
    pub fn is_feasible(&self) -> bool {
        matches!(self, Outcome::Feasible(_))
    }
    pub fn solution(&self) -> Option<&Solution> {
        match self {
            Outcome::Feasible(s) => Some(s),
            _ => None,
        }
    }
}

/// The discretized model of a problem.
pub(crate) struct Discrete<'a> {
    p: &'a Problem,
    f: &'a dyn Coupling,
    affine: Option<AffineMap>,
}

impl<'a> Discrete<'a> {
    pub(crate) fn new(p: &'a Problem, f: &'a dyn Coupling) -> Discrete<'a> {
        let affine = match p.discretization {
            Discretization::Affine => Some(AffineMap::new(f, &p.nbr_pos, p.x0, p.h)),
            Discretization::Rk4 { .. } => None,
        };
        Discrete { p, f, affine }
    }

    /// Interior corridor checks per period.
    pub(crate) fn inner_count(&self) -> usize {
        if !self.p.midpoints {
            return 0;
        }
        INNER
    }

    fn step(&self, x: [f64; 2], u: [f64; 2]) -> Step {
        match (&self.affine, self.p.discretization) {
            (Some(m), _) => m.step(x, u),
            (None, Discretization::Rk4 { substeps }) => {
                rk4_step(self.f, &self.p.nbr_pos, x, u, self.p.h, substeps)
            }
            (None, Discretization::Affine) => rk4_step(self.f, &self.p.nbr_pos, x, u, self.p.h, 4),
        }
    }

    /// The state after one period, as [`Discrete::step`] gives it, without the sensitivities.
    fn advance(&self, x: [f64; 2], u: [f64; 2]) -> [f64; 2] {
        match (&self.affine, self.p.discretization) {
            (Some(m), _) => m.step(x, u).x,
            (None, Discretization::Rk4 { substeps }) => {
                rk4_state(self.f, &self.p.nbr_pos, x, u, self.p.h, substeps)
            }
            (None, Discretization::Affine) => rk4_state(self.f, &self.p.nbr_pos, x, u, self.p.h, 4),
        }
    }

    /// States `x_0..x_N` from `x0` under `us`.
    pub(crate) fn rollout(&self, us: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let mut xs = Vec::with_capacity(us.len() + 1);
        let mut x = self.p.x0;
        xs.push(x);
        for u in us {
            x = self.advance(x, *u);
            xs.push(x);
        }
        xs
    }

    /// The rollout `x_0..x_N` of `us` ([`Discrete::rollout`]) and the defect that
    /// [`Discrete::linearize`] gives along it, without the sensitivities: its samples' terms
    /// are zero (a rollout meets its own dynamics to the bit), which leaves the interior
    /// corridor violation; NaN when a state is not finite (as the samples' terms are then).
    fn rollout_defect(&self, us: &[[f64; 2]]) -> (Vec<[f64; 2]>, f64) {
        let p = self.p;
        let mut xs = Vec::with_capacity(us.len() + 1);
        let mut x = p.x0;
        xs.push(x);
        let mut defect = 0.0;
        for (k, &u) in us.iter().enumerate() {
            let (next, inner) = self.state_inner(k, x, u);
            if p.midpoints {
                defect += inner;
            }
            if !(next[0].is_finite() && next[1].is_finite()) {
                defect = f64::NAN;
            }
            x = next;
            xs.push(x);
        }
        (xs, defect)
    }

    /// The state after period `k` from `x` under `u` ([`Discrete::advance`]) and the interior
    /// corridor violation of the period ([`inner_violation`] of [`Discrete::step`]), to the
    /// bit, without the sensitivities.
    fn state_inner(&self, k: usize, x: [f64; 2], u: [f64; 2]) -> ([f64; 2], f64) {
        let p = self.p;
        let rk4 = |substeps| {
            let (next, mid) = rk4_state_mid(self.f, &p.nbr_pos, x, u, p.h, substeps);
            (next, inner_violation_at(p, k, std::iter::once(mid)))
        };
        match (&self.affine, p.discretization) {
            (Some(m), _) => {
                let s = m.step(x, u);
                (s.x, inner_violation(p, k, &s))
            }
            (None, Discretization::Rk4 { substeps }) => rk4(substeps),
            (None, Discretization::Affine) => rk4(4),
        }
    }

    /// The defect of [`Discrete::linearize`] along `xs` and `us`, to the bit, without the
    /// linearizations.
    fn defect(&self, xs: &[[f64; 2]], us: &[[f64; 2]]) -> f64 {
        let mut defect = 0.0;
        for (k, &u) in us.iter().enumerate() {
            let (next, inner) = self.state_inner(k, xs[k], u);
            defect += (xs[k + 1][0] - next[0]).abs() + (xs[k + 1][1] - next[1]).abs();
            if self.p.midpoints {
                defect += inner;
            }
        }
        defect
    }

    /// Linearizations along `xs` (`x_0..x_{N-1}` used) and `us`, and the nonlinear ℓ1 defect
    /// `Σ ‖x_{k+1} − F(x_k, u_k)‖₁` plus the interior corridor violation.
    fn linearize(&self, xs: &[[f64; 2]], us: &[[f64; 2]]) -> (Vec<Lin>, f64) {
        let p = self.p;
        let mut lins = Vec::with_capacity(us.len());
        let mut defect = 0.0;
        for k in 0..us.len() {
            let s = self.step(xs[k], us[k]);
            lins.push(Lin::of(&s, xs[k], us[k]));
            defect += (xs[k + 1][0] - s.x[0]).abs() + (xs[k + 1][1] - s.x[1]).abs();
            if p.midpoints {
                defect += inner_violation(p, k, &s);
            }
        }
        (lins, defect)
    }
}

/// Largest violation of the (tightened) corridor at the interior points of period `k`.
fn inner_violation(p: &Problem, k: usize, s: &Step) -> f64 {
    inner_violation_at(p, k, s.inner.iter().map(|i| i.x))
}

/// [`inner_violation`] at the interior points `xs` of period `k`.
fn inner_violation_at(p: &Problem, k: usize, xs: impl Iterator<Item = [f64; 2]>) -> f64 {
    let mut v: f64 = 0.0;
    for x in xs {
        for hp in &p.corridor.halfplanes {
            v = v.max(hp.a[0] * x[0] + hp.a[1] * x[1] - p.corridor_rhs(hp.b, k + 1));
        }
    }
    v
}

/// The cost of a trajectory.
pub fn cost_of(p: &Problem, xs: &[[f64; 2]], us: &[[f64; 2]]) -> f64 {
    let mut j = 0.0;
    for (k, u) in us.iter().enumerate() {
        let e = [xs[k][0] - p.x_des[0], xs[k][1] - p.x_des[1]];
        j += (p.q[0] * e[0] * e[0]
            + p.q[1] * e[1] * e[1]
            + p.r[0] * u[0] * u[0]
            + p.r[1] * u[1] * u[1])
            * p.h;
    }
    if let Some(x) = xs.get(us.len()) {
        let e = [x[0] - p.x_des[0], x[1] - p.x_des[1]];
        j += p.p[0] * e[0] * e[0] + p.p[1] * e[1] * e[1];
    }
    j
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    norm([a[0] - b[0], a[1] - b[1]])
}

/// The Chebyshev centre and radius of a polygon `{a_i·x ≤ b_i}` (‖a_i‖ = 1): the largest ball
/// inside it. `None` when the polygon has fewer than three sides (unbounded).
pub fn chebyshev(hps: &[HalfPlane]) -> Option<([f64; 2], f64)> {
    let n = hps.len();
    let mut best: Option<([f64; 2], f64)> = None;
    for i in 0..n {
        for j in i + 1..n {
            for l in j + 1..n {
                let rows = [hps[i], hps[j], hps[l]];
                // [a0 a1 1] [cx cy r]ᵀ = b
                let m = rows.map(|h| [h.a[0], h.a[1], 1.0, h.b]);
                let det3 = |c: [[f64; 3]; 3]| {
                    c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1])
                        - c[0][1] * (c[1][0] * c[2][2] - c[1][2] * c[2][0])
                        + c[0][2] * (c[1][0] * c[2][1] - c[1][1] * c[2][0])
                };
                let base = m.map(|r| [r[0], r[1], r[2]]);
                let d = det3(base);
                if d.abs() < 1e-12 {
                    continue;
                }
                let mut sol = [0.0; 3];
                for (col, s) in sol.iter_mut().enumerate() {
                    let mut c = base;
                    for r in 0..3 {
                        c[r][col] = m[r][3];
                    }
                    *s = det3(c) / d;
                }
                let (cx, r) = ([sol[0], sol[1]], sol[2]);
                let ok = hps.iter().all(|h| h.margin(cx) - r >= -1e-9);
                if ok && best.is_none_or(|b| r > b.1) {
                    best = Some((cx, r));
                }
            }
        }
    }
    best
}

/// Whether the ROCP is infeasible before any solve (a constraint set is empty), and why: the
/// check [`solve`] and [`decide`] make first, for screening transitions cheaply.
pub fn presolve(p: &Problem) -> Option<Binding> {
    empty_sets(p)
}

/// Constraint sets that are empty before any solve.
fn empty_sets(p: &Problem) -> Option<Binding> {
    let n = p.horizon;
    // The earliest sample at which a tightened set is empty is the most telling number; at
    // the last sample the corridor and the terminal ball are tightened by the same ρ(T_z), and
    // the smaller of the two sets is named.
    let mut first: Option<(usize, f64, Binding)> = None;
    let mut offer = |k: usize, margin: f64, b: Binding| {
        if first
            .as_ref()
            .is_none_or(|(k0, m0, _)| (k, margin) < (*k0, *m0))
        {
            first = Some((k, margin, b));
        }
    };
    if let Some((_, rc)) = chebyshev(&p.corridor.halfplanes) {
        if let Some(k) = (1..=n).find(|&k| p.rho[k] + p.backoff >= rc) {
            offer(
                k,
                rc,
                Binding::RobustTightening {
                    rho: p.rho[k],
                    at: k as f64 * p.h,
                    margin: rc,
                    constraint: Tightened::Corridor,
                },
            );
        }
    }
    if p.terminal_radius() <= 0.0 {
        offer(
            n,
            p.eps,
            Binding::RobustTightening {
                rho: p.rho[n],
                at: p.t_z(),
                margin: p.eps,
                constraint: Tightened::Terminal,
            },
        );
    }
    if let Some((_, _, b)) = first {
        return Some(b);
    }
    for l in &p.links {
        if p.link_radius(l.radius) <= 0.0 {
            return Some(Binding::RobustTightening {
                rho: p.rho_c,
                at: 0.0,
                margin: l.radius,
                constraint: Tightened::Connectivity { slot: l.slot },
            });
        }
    }
    // The terminal ball outside a connectivity ball: the distance at the last sample is at
    // least ‖x_des − x_j‖ − (ε − ρ(T_z)).
    for l in &p.links {
        let d = dist(p.x_des, p.nbr_pos[l.slot]) - p.terminal_radius();
        let r = p.link_radius(l.radius);
        if d > r {
            return Some(Binding::Connectivity {
                slot: l.slot,
                distance: d,
                radius: r,
                sample: n,
            });
        }
    }
    None
}

/// The result of the SCP without diagnosis.
pub(crate) enum Core {
    Feasible(Solution),
    Infeasible {
        last_u: Vec<[f64; 2]>,
        evidence: Evidence,
        slack: f64,
        iterations: u32,
    },
    Failure {
        status: String,
        iterations: u32,
    },
}

fn lin_close(a: &[Lin], b: &[Lin]) -> bool {
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * (1.0 + x.abs().max(y.abs()));
    let close_m = |x: &M2, y: &M2| (0..2).all(|r| (0..2).all(|c| close(x[r][c], y[r][c])));
    let close_v = |x: &[f64; 2], y: &[f64; 2]| close(x[0], y[0]) && close(x[1], y[1]);
    a.len() == b.len()
        && a.iter().zip(b).all(|(l, m)| {
            close_m(&l.a, &m.a)
                && close_m(&l.b, &m.b)
                && close_v(&l.c, &m.c)
                && l.inner.len() == m.inner.len()
                && l.inner
                    .iter()
                    .zip(&m.inner)
                    .all(|(x, y)| close_m(&x.0, &y.0) && close_m(&x.1, &y.1) && close_v(&x.2, &y.2))
        })
}

fn clip(u: [f64; 2], umax: f64) -> [f64; 2] {
    let n = norm(u);
    if n > umax && n > 0.0 {
        [u[0] * umax / n, u[1] * umax / n]
    } else {
        u
    }
}

/// Scale of positions, for tolerances.
fn scale(p: &Problem) -> f64 {
    1.0 + dist(p.x0, p.x_des) + p.side
}

/// The largest ℓ1 slack weight λ_max: the exact-penalty weight at which a remaining slack is
/// taken as infeasibility (see `docs/rocp.md`). `u_typ` is a typical input size.
fn slack_weight_max(p: &Problem, u_typ: f64) -> f64 {
    let t = p.t_z();
    let qm = p.q[0].max(p.q[1]);
    let pm = p.p[0].max(p.p[1]);
    let rm = p.r[0].max(p.r[1]);
    1e4 * (1.0 + qm * t + pm + rm * t) * scale(p) * (1.0 + u_typ)
}

/// One solved subproblem.
struct Candidate {
    us: Vec<[f64; 2]>,
    xs: Vec<[f64; 2]>,
    /// ℓ1 dynamics slack plus midpoint slack.
    slack: f64,
    /// `J + λ (slack + trust-region excess)`.
    model_merit: f64,
    /// Largest multiplier of the linearized dynamics.
    nu: f64,
    /// The subproblem's multipliers (for the next iterations' second-order information).
    mults: Multipliers,
    /// The subproblem's solution (every variable).
    z: Vec<f64>,
    /// The linearization at the candidate (`None` in a real-time run until it is accepted:
    /// a run that stops at it never needs it).
    lins: Option<Vec<Lin>>,
    defect: f64,
    viol: f64,
    merit: f64,
}

enum Sub {
    Ok(Candidate),
    Stop(Core),
}

#[allow(clippy::too_many_arguments)]
fn subproblem(
    p: &Problem,
    model: &Discrete,
    lay: &Layout,
    socp: &mut Socp,
    lins: &[Lin],
    us: &[[f64; 2]],
    xs: &[[f64; 2]],
    delta: (f64, f64),
    lambda: f64,
    iterations: u32,
    lazy: bool,
) -> Sub {
    let n = lay.n;
    let finite_m = |m: &M2| m.iter().flatten().all(|v| v.is_finite());
    let finite_v = |v: &[f64; 2]| v[0].is_finite() && v[1].is_finite();
    let finite = lins.iter().all(|l| {
        finite_m(&l.a)
            && finite_m(&l.b)
            && finite_v(&l.c)
            && l.inner
                .iter()
                .all(|(a, b, c)| finite_m(a) && finite_m(b) && finite_v(c))
    }) && us.iter().chain(xs).all(finite_v);
    if !finite {
        return Sub::Stop(Core::Failure {
            status: "NonFiniteDynamics".into(),
            iterations,
        });
    }
    let data = assemble(p, lay, lins, us, xs, delta);
    let (z, mults) = match socp.solve(p, lay, data) {
        SocpResult::Solved(z, m) => (z, m),
        SocpResult::PrimalInfeasible => {
            return Sub::Stop(Core::Infeasible {
                last_u: us.to_vec(),
                evidence: Evidence::PrimalInfeasible,
                slack: 0.0,
                iterations,
            });
        }
        SocpResult::Failed(status) => {
            return Sub::Stop(Core::Failure { status, iterations });
        }
    };
    if z.len() != lay.nvar || z.iter().any(|v| !v.is_finite()) {
        return Sub::Stop(Core::Failure {
            status: "NonFiniteSolution".into(),
            iterations,
        });
    }
    let nu: Vec<[f64; 2]> = (0..n).map(|k| [z[lay.u(k, 0)], z[lay.u(k, 1)]]).collect();
    let mut nx = Vec::with_capacity(n + 1);
    nx.push(p.x0);
    for k in 1..=n {
        nx.push([z[lay.x(k, 0)], z[lay.x(k, 1)]]);
    }
    let mut slack = 0.0;
    let mut wsum = 0.0;
    for k in 0..n {
        for c in 0..2 {
            slack += z[lay.sp(k, c)].max(0.0) + z[lay.sn(k, c)].max(0.0);
        }
        if lay.mid {
            slack += z[lay.sig(k)].max(0.0);
        }
        wsum += z[lay.w(k)].max(0.0);
    }
    let j = cost_of(p, &nx, &nu);
    let curv = socp.hessian().map_or(0.0, |h| curvature(h, p, lay, &z));
    let (nlins, defect) = if lazy {
        (None, model.defect(&nx, &nu))
    } else {
        let (l, d) = model.linearize(&nx, &nu);
        (Some(l), d)
    };
    let viol = state_violation(p, &nx);
    Sub::Ok(Candidate {
        nu: mults.max_dyn,
        mults,
        z,
        model_merit: j + curv + lambda * (slack + wsum),
        merit: j + lambda * (defect + viol),
        us: nu,
        xs: nx,
        slack,
        lins: nlins,
        defect,
        viol,
    })
}

/// The linearizations `lins` with their offsets moved by the linearization residual at the
/// candidate (a second-order correction: the corrected subproblem meets the nonlinear dynamics
/// at the candidate).
fn corrected(model: &Discrete, lins: &[Lin], c: &Candidate) -> Vec<Lin> {
    lins.iter()
        .enumerate()
        .map(|(k, l)| {
            let s = model.step(c.xs[k], c.us[k]);
            let off = |xe: [f64; 2], a: &M2, b: &M2| offset(xe, a, b, c.xs[k], c.us[k]);
            Lin {
                a: l.a,
                b: l.b,
                c: off(s.x, &l.a, &l.b),
                inner: l
                    .inner
                    .iter()
                    .zip(&s.inner)
                    .map(|((a, b, _), i)| (*a, *b, off(i.x, a, b)))
                    .collect(),
            }
        })
        .collect()
}

/// The subproblem's second-order information at `(xs, us)` with the multipliers `m`.
fn sqp_hessian(
    model: &Discrete,
    lay: &Layout,
    lins: &[Lin],
    xs: &[[f64; 2]],
    us: &[[f64; 2]],
    m: &Multipliers,
) -> Option<super::hessian::Hessian> {
    let w = Weights {
        dynamics: &m.dynamics,
        inner_rows: &m.inner,
        inner: lay.inner,
    };
    lagrangian_hessian(model.p, &|x, u| model.step(x, u), lins, xs, us, &w)
}

fn max_diff(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs()))
        .fold(0.0, f64::max)
}

pub(crate) fn run(p: &Problem, f: &dyn Coupling, warm: Option<&[[f64; 2]]>) -> Core {
    run_from(p, f, warm, None, None, false, None).0
}

/// The SCP from the inputs `warm`, linearized along `warm_states` (`x_1..x_N`; `None`: the
/// inputs' rollout), with the initial slack weight `lambda0` (clamped to the problem's own
/// range; `None`: the default start λ_max / 10⁵), the first subproblem started from `carry`
/// shifted by one period ([`Socp::start_from`]). Also returns the final slack weight and the
/// last structured solution.
///
/// First with second-order information (SQP); if that run stalls without a verdict
/// (`ScpMaxIterations`, `ScpTrustRegionCollapsed`), the first-order SCP is run again from the
/// same start and its answer is returned, with the SOCPs of both runs counted (the block-wise
/// projected Hessian can hold the trust region small where the first-order steps do not).
fn run_from(
    p: &Problem,
    f: &dyn Coupling,
    warm: Option<&[[f64; 2]]>,
    warm_states: Option<&[[f64; 2]]>,
    lambda0: Option<f64>,
    real_time: bool,
    carry: Option<&Carry>,
) -> (Core, f64, Option<Carry>) {
    let first = run_scp(p, f, warm, warm_states, lambda0, real_time, true, carry);
    let spent = match &first.0 {
        Core::Failure { status, iterations }
            if status == "ScpMaxIterations" || status == "ScpTrustRegionCollapsed" =>
        {
            *iterations
        }
        _ => return first,
    };
    let (core, lambda, carried) =
        run_scp(p, f, warm, warm_states, lambda0, real_time, false, carry);
    let add = |n: u32| n.saturating_add(spent);
    let core = match core {
        Core::Feasible(mut s) => {
            s.iterations = add(s.iterations);
            Core::Feasible(s)
        }
        Core::Infeasible {
            last_u,
            evidence,
            slack,
            iterations,
        } => Core::Infeasible {
            last_u,
            evidence,
            slack,
            iterations: add(iterations),
        },
        Core::Failure { status, iterations } => Core::Failure {
            status,
            iterations: add(iterations),
        },
    };
    (core, lambda, carried)
}

/// The initial iterate: the warm inputs (clipped to the input ball) with the warm states
/// (`x_1..x_N`) or their rollout; cold, the straight line from x0 to x_des with the inputs
/// that follow it against the drift (clipped).
fn initial_guess(
    p: &Problem,
    f: &dyn Coupling,
    model: &Discrete,
    warm: Option<&[[f64; 2]]>,
    warm_states: Option<&[[f64; 2]]>,
) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let n = p.horizon;
    let finite = |x: &[f64; 2]| x[0].is_finite() && x[1].is_finite();
    let clipped = |u: [f64; 2]| {
        if finite(&u) {
            clip(u, p.umax)
        } else {
            [0.0; 2]
        }
    };
    match warm {
        Some(w) if !w.is_empty() => {
            let us: Vec<[f64; 2]> = (0..n)
                .map(|k| clipped(w.get(k).or(w.last()).copied().unwrap_or([0.0; 2])))
                .collect();
            let xs = match warm_states {
                // The previous prediction shifted (x_1..x_N), not the inputs' rollout from the
                // measured state, which drifts off when the measurement is off the prediction.
                Some(ws) if ws.len() == n && ws.iter().all(finite) => {
                    std::iter::once(p.x0).chain(ws.iter().copied()).collect()
                }
                _ => model.rollout(&us),
            };
            (us, xs)
        }
        _ => {
            let xs: Vec<[f64; 2]> = (0..=n)
                .map(|k| {
                    let s = k as f64 / n as f64;
                    [
                        p.x0[0] + s * (p.x_des[0] - p.x0[0]),
                        p.x0[1] + s * (p.x_des[1] - p.x0[1]),
                    ]
                })
                .collect();
            let us = (0..n)
                .map(|k| {
                    let fx = f.eval(xs[k], &p.nbr_pos);
                    clipped([
                        (xs[k + 1][0] - xs[k][0]) / p.h - fx[0],
                        (xs[k + 1][1] - xs[k][1]) / p.h - fx[1],
                    ])
                })
                .collect();
            (us, xs)
        }
    }
}

/// What one SCP iteration leads to.
enum Flow {
    Continue,
    Stop(Core),
    /// The trust region collapsed (τ < 1e-9).
    Collapsed,
}

/// The state of one SCP run: the current iterate, its linearization and merit, the trust
/// region and the slack weight.
struct Scp<'a> {
    model: &'a Discrete<'a>,
    lay: &'a Layout,
    tol_slack: f64,
    tol_defect: f64,
    /// Δ_u at τ = 1, and Δ_x at τ = 1 (2 · scale).
    du_full: f64,
    dx_full: f64,
    lambda_max: f64,
    real_time: bool,
    second_order: bool,
    us: Vec<[f64; 2]>,
    xs: Vec<[f64; 2]>,
    lins: Vec<Lin>,
    defect: f64,
    viol: f64,
    merit: f64,
    lambda: f64,
    tau: f64,
    iterations: u32,
    /// Linearized slack of the accepted iterations whose trust region was inactive.
    stalled: Vec<f64>,
    pending_hessian: Option<Multipliers>,
    /// The last accepted or rejected step, in units of the full trust region.
    last_normalized: f64,
}

impl<'a> Scp<'a> {
    fn new(
        model: &'a Discrete<'a>,
        lay: &'a Layout,
        (us, xs): (Vec<[f64; 2]>, Vec<[f64; 2]>),
        lambda0: Option<f64>,
        (real_time, second_order): (bool, bool),
    ) -> Scp<'a> {
        let (p, f) = (model.p, model.f);
        let sc = scale(p);
        let (lins, defect) = model.linearize(&xs, &us);
        let viol = state_violation(p, &xs);
        // Normalized trust radius τ ∈ (0, 1]: Δ_u = D_u τ, Δ_x = 2 scale τ, with D_u twice the
        // smaller of u_max and a typical input (distance over time plus the drift on the guess).
        let drift0 = xs
            .iter()
            .map(|x| norm(f.eval(*x, &p.nbr_pos)))
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let u_typ = p.umax.min(1.0 + dist(p.x0, p.x_des) / p.t_z() + drift0);
        // The slack weight starts at λ_max / 10⁵ and grows (never shrinks) to 10× the largest
        // dynamics multiplier, up to λ_max; a moderate weight keeps the merit function from
        // rejecting good steps, λ_max makes a remaining slack an infeasibility verdict.
        let lambda_max = slack_weight_max(p, u_typ);
        let lambda = match lambda0 {
            Some(l) if l.is_finite() => l.clamp(1e-5 * lambda_max, lambda_max),
            _ => 1e-5 * lambda_max,
        };
        let merit = cost_of(p, &xs, &us) + lambda * (defect + viol);
        Scp {
            model,
            lay,
            tol_slack: 1e-6 * sc,
            tol_defect: 1e-7 * sc,
            du_full: 2.0 * u_typ,
            dx_full: 2.0 * sc,
            lambda_max,
            real_time,
            second_order,
            us,
            xs,
            lins,
            defect,
            viol,
            merit,
            lambda,
            tau: 1.0,
            iterations: 0,
            stalled: Vec::new(),
            pending_hessian: None,
            last_normalized: f64::INFINITY,
        }
    }

    /// One iteration: the subproblem at the current trust region (with one second-order
    /// correction of a poor step), then the step's acceptance or the trust region's update.
    fn iterate(&mut self, socp: &mut Socp) -> Flow {
        let (p, model, lay) = (self.model.p, self.model, self.lay);
        self.iterations += 1;
        if let Some(m) = self.pending_hessian.take() {
            // After a short step the curvature is the last one's, re-centred at the new
            // iterate (it moved by O(step)); see `HESSIAN_REUSE`.
            let kept = (self.last_normalized <= HESSIAN_REUSE)
                .then(|| socp.hessian().cloned())
                .flatten();
            let hess = match kept {
                Some(mut h) => {
                    h.xs.clone_from(&self.xs);
                    h.us.clone_from(&self.us);
                    Some(h)
                }
                None => sqp_hessian(model, lay, &self.lins, &self.xs, &self.us, &m),
            };
            socp.set_hessian(hess);
        }
        let delta = (self.du_full * self.tau, self.dx_full * self.tau);
        let mut cand = match subproblem(
            p,
            model,
            lay,
            socp,
            &self.lins,
            &self.us,
            &self.xs,
            delta,
            self.lambda,
            self.iterations,
            self.real_time,
        ) {
            Sub::Ok(c) => c,
            Sub::Stop(core) => return Flow::Stop(core),
        };
        // Below this the predicted decrease is at the subproblem's accuracy (clarabel's gap
        // tolerance), and the ratio is noise.
        let tiny = 1e-8 * (1.0 + self.merit.abs());
        let pred = self.merit - cand.model_merit;
        let mut ratio = if pred > tiny {
            (self.merit - cand.merit) / pred
        } else {
            1.0
        };
        // Second-order correction of a poor step, once.
        if ratio < 0.1 && pred > tiny && self.iterations < p.solver.scp_max_iter {
            self.iterations += 1;
            let lc = corrected(model, &self.lins, &cand);
            match subproblem(
                p,
                model,
                lay,
                socp,
                &lc,
                &self.us,
                &self.xs,
                delta,
                self.lambda,
                self.iterations,
                self.real_time,
            ) {
                Sub::Ok(c2) => {
                    let r2 = (self.merit - c2.merit) / pred;
                    if r2 > ratio {
                        ratio = r2;
                        cand = c2;
                    }
                }
                Sub::Stop(Core::Failure { status, iterations }) => {
                    return Flow::Stop(Core::Failure { status, iterations })
                }
                Sub::Stop(_) => {}
            }
        }
        let step = max_diff(&self.us, &cand.us);
        let xstep = max_diff(&self.xs, &cand.xs);
        // The step in units of the full trust region (shrinking starts from the step taken).
        let normalized = (step / self.du_full).max(xstep / self.dx_full);
        self.last_normalized = normalized;
        if pred <= tiny || ratio >= 1e-4 || self.viol > self.tol_defect {
            let trial = Trial {
                delta,
                step,
                xstep,
                pred,
                tiny,
                ratio,
                normalized,
            };
            if let Some(core) = self.accept(socp, cand, &trial) {
                return Flow::Stop(core);
            }
        } else {
            self.tau = 0.5 * self.tau.min(normalized);
        }
        if self.tau < 1e-9 {
            return Flow::Collapsed;
        }
        Flow::Continue
    }

    /// Whether the accepted candidate is a KKT point of the ROCP itself (to `KKT_TOL`), with
    /// the subproblem's multipliers: the SCP has converged there, and the subproblem that
    /// would only confirm it is not solved.
    fn is_kkt(&self, cand: &Candidate, lins: &[Lin], delta: (f64, f64)) -> bool {
        let p = self.model.p;
        cand.slack <= self.tol_slack
            && cand.defect <= self.tol_defect
            && cand.viol <= self.tol_defect
            && {
                let data = assemble(p, self.lay, lins, &self.us, &self.xs, delta);
                let (res, compl) = kkt_residual(p, self.lay, &data, &cand.z, &cand.mults.all);
                res <= KKT_TOL && compl <= KKT_TOL * (1.0 + cost_of(p, &cand.xs, &cand.us))
            }
    }

    /// Takes the candidate as the new iterate; returns the run's verdict when it ends here
    /// (converged, a real-time iterate, or infeasible by slack), else updates λ and τ.
    fn accept(&mut self, socp: &mut Socp, mut cand: Candidate, t: &Trial) -> Option<Core> {
        let (p, tol_slack, tol_defect) = (self.model.p, self.tol_slack, self.tol_defect);
        // Real-time iteration: the first accepted iterate whose own nonlinear prediction
        // meets every constraint is returned, as a feasible plan (marked unconverged whether
        // or not the tests below would find it converged: the plan is the same, and its
        // linearization, which those tests need, is then never computed).
        if self.real_time {
            if let Some(sol) =
                feasible_iterate(p, self.model, &cand.us, self.iterations, tol_defect)
            {
                return Some(Core::Feasible(sol));
            }
        }
        let lins = match cand.lins.take() {
            Some(l) => l,
            None => self.model.linearize(&cand.xs, &cand.us).0,
        };
        let same = lin_close(&self.lins, &lins);
        let tr_inactive = t.step < 0.999 * t.delta.0 && t.xstep < 0.999 * t.delta.1;
        let restoring = self.viol > tol_defect;
        let kkt = !restoring && tr_inactive && self.is_kkt(&cand, &lins, t.delta);
        let slack = cand.slack;
        let cand_nu = cand.nu;
        self.us = cand.us;
        self.xs = cand.xs;
        self.lins = lins;
        self.defect = cand.defect;
        self.viol = cand.viol;
        self.merit = cand.merit;
        // SQP: the next subproblems carry the Lagrangian's curvature at the new iterate,
        // weighted by this subproblem's multipliers (computed when the next subproblem is
        // solved: a run that stops here never needs it).
        if self.second_order && self.model.affine.is_none() {
            self.pending_hessian = Some(cand.mults);
        }
        // With the linearization unchanged at the candidate (exactly so for affine
        // dynamics) and the trust region inactive, the candidate solves the subproblem of its
        // own linearization: a fixed point of the SCP, even when the iterate it started
        // from violated the state constraints (a warm start off the measured state).
        let stationary = (same && tr_inactive)
            || kkt
            || (!restoring && (t.step <= p.solver.scp_tol || (t.pred <= t.tiny && tr_inactive)));
        // A slack that stays put over four unrestricted steps has converged even when the
        // iterates still creep (SCP converges linearly when the slack is nonzero).
        if tr_inactive {
            self.stalled.push(slack);
        } else {
            self.stalled.clear();
        }
        let settled = !restoring
            && self.stalled.len() >= 4
            && slack > 100.0 * tol_slack
            && self.stalled[self.stalled.len() - 4..]
                .iter()
                .all(|s| (s - slack).abs() <= 1e-4 * slack);
        if stationary && slack <= tol_slack && self.defect <= tol_defect && self.viol <= tol_defect
        {
            let states = self.model.rollout(&self.us);
            let cost = cost_of(p, &states, &self.us);
            return Some(Core::Feasible(Solution {
                inputs: std::mem::take(&mut self.us),
                states,
                cost,
                iterations: self.iterations,
                unconverged: false,
            }));
        }
        let grown = (10.0 * cand_nu).clamp(self.lambda, self.lambda_max);
        if (stationary || settled) && slack > tol_slack && self.lambda < self.lambda_max {
            self.raise_lambda(socp, grown);
            return None;
        }
        if grown > self.lambda {
            self.lambda = grown;
            socp.set_lambda(self.lambda);
            self.merit = cost_of(p, &self.xs, &self.us) + self.lambda * (self.defect + self.viol);
        }
        if (stationary || settled) && slack > tol_slack {
            return Some(Core::Infeasible {
                last_u: std::mem::take(&mut self.us),
                evidence: Evidence::Slack,
                slack,
                iterations: self.iterations,
            });
        }
        if t.ratio > 0.5 || t.pred <= t.tiny {
            self.tau = (2.0 * self.tau).min(1.0);
        } else if t.ratio < 0.1 {
            self.tau = 0.5 * self.tau.min(t.normalized);
        }
        None
    }

    /// λ × 10 (at least `grown`), up to λ_max, at a stationary or settled iterate with a
    /// nonzero slack.
    fn raise_lambda(&mut self, socp: &mut Socp, grown: f64) {
        self.lambda = (10.0 * self.lambda).max(grown).min(self.lambda_max);
        // Five decades from λ_max / 10⁵ may land an ulp below λ_max: that is λ_max.
        if self.lambda >= (1.0 - 1e-9) * self.lambda_max {
            self.lambda = self.lambda_max;
        }
        socp.set_lambda(self.lambda);
        self.merit =
            cost_of(self.model.p, &self.xs, &self.us) + self.lambda * (self.defect + self.viol);
        self.stalled.clear();
    }

    /// Out of budget, or the trust region collapsed: the instance is decided all the same when
    /// the current iterate's own prediction is feasible (the SCP creeps along a curved valley
    /// of the cost, its steps limited by the linearization error, with every constraint met);
    /// else the stall is examined ([`stall`]).
    fn out_of_budget(&self, socp: &mut Socp, collapsed: bool) -> Core {
        let p = self.model.p;
        if let Some(sol) =
            feasible_iterate(p, self.model, &self.us, self.iterations, self.tol_defect)
        {
            return Core::Feasible(sol);
        }
        let status = if collapsed {
            "ScpTrustRegionCollapsed"
        } else {
            "ScpMaxIterations"
        };
        stall(
            &Stall {
                p,
                model: self.model,
                lay: self.lay,
                lins: &self.lins,
                us: &self.us,
                xs: &self.xs,
                defect: self.defect,
                full: (self.du_full, self.dx_full),
                lambda_max: self.lambda_max,
                tol_slack: self.tol_slack,
                iterations: self.iterations,
            },
            socp,
            status,
        )
    }
}

/// The figures of one trial step that its acceptance is judged by.
struct Trial {
    delta: (f64, f64),
    step: f64,
    xstep: f64,
    pred: f64,
    tiny: f64,
    ratio: f64,
    normalized: f64,
}

/// One SCP run; `second_order`: with the Lagrangian's curvature in the subproblems.
#[allow(clippy::too_many_arguments)]
fn run_scp(
    p: &Problem,
    f: &dyn Coupling,
    warm: Option<&[[f64; 2]]>,
    warm_states: Option<&[[f64; 2]]>,
    lambda0: Option<f64>,
    real_time: bool,
    second_order: bool,
    carry: Option<&Carry>,
) -> (Core, f64, Option<Carry>) {
    let model = Discrete::new(p, f);
    let lay = Layout::new(p.horizon, model.inner_count(), active_links(p));
    let guess = initial_guess(p, f, &model, warm, warm_states);
    let mut scp = Scp::new(&model, &lay, guess, lambda0, (real_time, second_order));
    let mut socp = Socp::new(scp.lambda);
    if let Some(c) = carry {
        socp.start_from(c.clone());
    }
    let mut collapsed = false;
    while scp.iterations < p.solver.scp_max_iter {
        if deadline_passed() {
            let status = DEADLINE_STATUS.to_string();
            let iterations = scp.iterations;
            return (Core::Failure { status, iterations }, scp.lambda, None);
        }
        match scp.iterate(&mut socp) {
            Flow::Continue => {}
            Flow::Stop(core) => return (core, scp.lambda, socp.carry(&lay)),
            Flow::Collapsed => {
                collapsed = true;
                break;
            }
        }
    }
    let core = scp.out_of_budget(&mut socp, collapsed);
    (core, scp.lambda, socp.carry(&lay))
}

/// The iterate `us` as an unconverged solution, if its nonlinear prediction meets every
/// constraint: at the samples (as [`checked`] tests a converged one) and, with midpoints, at
/// the predicted midpoints (as the SCP's own defect measures them).
fn feasible_iterate(
    p: &Problem,
    model: &Discrete,
    us: &[[f64; 2]],
    iterations: u32,
    tol_defect: f64,
) -> Option<Solution> {
    let (states, inner) = model.rollout_defect(us);
    // NaN-safe: a non-finite violation is not feasible.
    let within = |v: f64, tol: f64| v.is_finite() && v <= tol;
    if !within(violation(p, &states, us), 1e-6 * scale(p)) {
        return None;
    }
    if !within(inner, tol_defect) {
        return None;
    }
    let cost = cost_of(p, &states, us);
    Some(Solution {
        inputs: us.to_vec(),
        states,
        cost,
        iterations,
        unconverged: true,
    })
}

/// The state of an SCP that stopped without a verdict (trust region collapsed or budget spent).
struct Stall<'a> {
    p: &'a Problem,
    model: &'a Discrete<'a>,
    lay: &'a Layout,
    /// The linearization at the current (last accepted) iterate `us`, `xs`.
    lins: &'a [Lin],
    us: &'a [[f64; 2]],
    xs: &'a [[f64; 2]],
    /// Nonlinear ℓ1 defect (plus midpoint violation) of the current iterate: its slack.
    defect: f64,
    /// The full trust region (Δ_u, Δ_x) at τ = 1.
    full: (f64, f64),
    lambda_max: f64,
    tol_slack: f64,
    iterations: u32,
}

/// Relative slack decrease below which the linearization at a stalled iterate counts as
/// stationary for the slack.
const STALL_REL: f64 = 1e-3;

/// The verdict on a stalled SCP. A stall is not a statement about feasibility, except when
/// the current iterate is a stationary point of the slack: one more SOCP at the current
/// linearization, with the full trust region (τ = 1) and λ = λ_max, cannot reduce the slack
/// (its optimal slack is at least (1 − 10⁻³) times the current one) and that slack is clearly
/// nonzero (> 100 × the feasibility tolerance). That is "converged with nonzero slack" — the
/// local statement SCP makes about infeasibility (`docs/rocp.md`) — and is reported as
/// [`Evidence::Slack`]; a stall anywhere else stays the solver failure `status`.
fn stall(s: &Stall, socp: &mut Socp, status: &str) -> Core {
    // A failure reports the SCP's own count (the probe is not an SCP step); a verdict counts
    // the probe, which is part of its evidence.
    let failure = || Core::Failure {
        status: status.into(),
        iterations: s.iterations,
    };
    if !(s.defect.is_finite() && s.defect > 100.0 * s.tol_slack) {
        return failure();
    }
    socp.set_lambda(s.lambda_max);
    // The probe asks about the linearized slack alone: no second-order term.
    socp.set_hessian(None);
    let iterations = s.iterations.saturating_add(1);
    match subproblem(
        s.p,
        s.model,
        s.lay,
        socp,
        s.lins,
        s.us,
        s.xs,
        s.full,
        s.lambda_max,
        iterations,
        false,
    ) {
        Sub::Ok(c) if c.slack > 100.0 * s.tol_slack && c.slack >= (1.0 - STALL_REL) * s.defect => {
            Core::Infeasible {
                last_u: s.us.to_vec(),
                evidence: Evidence::Slack,
                slack: c.slack,
                iterations,
            }
        }
        // clarabel proved the linearized constraint sets disjoint: sound as always.
        Sub::Stop(core @ Core::Infeasible { .. }) => core,
        _ => failure(),
    }
}

/// Total violation of the state constraints (corridor at the samples, connectivity, terminal)
/// by `xs` (0 when satisfied): the merit function's exact penalty on them.
fn state_violation(p: &Problem, xs: &[[f64; 2]]) -> f64 {
    let mut v = 0.0;
    for (k, x) in xs.iter().enumerate().skip(1) {
        for hp in &p.corridor.halfplanes {
            v += (hp.a[0] * x[0] + hp.a[1] * x[1] - p.corridor_rhs(hp.b, k)).max(0.0);
        }
        for l in &p.links {
            v += (dist(*x, p.nbr_pos[l.slot]) - p.link_radius(l.radius)).max(0.0);
        }
    }
    if let Some(x) = xs.last() {
        v += (dist(*x, p.x_des) - p.terminal_radius()).max(0.0);
    }
    v
}

/// Largest violation of the rollout against the problem's constraints (≤ 0 when satisfied),
/// checked at the samples and, with midpoints, at the predicted midpoints.
pub(crate) fn violation(p: &Problem, xs: &[[f64; 2]], us: &[[f64; 2]]) -> f64 {
    let mut v = f64::NEG_INFINITY;
    for u in us {
        v = v.max(norm(*u) - p.umax);
    }
    for (k, x) in xs.iter().enumerate().skip(1) {
        for hp in &p.corridor.halfplanes {
            v = v.max(hp.a[0] * x[0] + hp.a[1] * x[1] - p.corridor_rhs(hp.b, k));
        }
        for l in &p.links {
            v = v.max(dist(*x, p.nbr_pos[l.slot]) - p.link_radius(l.radius));
        }
    }
    if let Some(x) = xs.last() {
        v = v.max(dist(*x, p.x_des) - p.terminal_radius());
    }
    v
}

/// Solves the ROCP by SCP from `warm` (inputs; shifted previous solution) or a straight-line
/// guess.
pub fn solve(p: &Problem, f: &dyn Coupling, warm: Option<&[[f64; 2]]>) -> Outcome {
    if let Err(d) = p.validate() {
        return Outcome::SolverFailure {
            status: format!("InvalidProblem: {}", d.message),
            iterations: 0,
        };
    }
    if let Some(binding) = empty_sets(p) {
        return Outcome::Infeasible(Infeasibility {
            binding,
            evidence: Evidence::EmptySet,
            slack: 0.0,
            iterations: 0,
        });
    }
    outcome_of(p, f, run(p, f, warm))
}

/// A warm start of [`solve_warm`]: the previous sample's solution shifted by one sample.
#[derive(Clone, Copy, Debug)]
pub struct Warm<'a> {
    /// `u_0..u_{N-1}` (missing ones repeat the last).
    pub inputs: &'a [[f64; 2]],
    /// The predicted `x_1..x_N` to linearize along (`None`, or not N of them: the inputs'
    /// rollout from `x0`).
    pub states: Option<&'a [[f64; 2]]>,
    /// The previous SCP's final slack weight (`None`: the default start).
    pub lambda: Option<f64>,
    /// Real-time iteration: return the first accepted SCP iterate whose own nonlinear
    /// prediction meets every constraint (marked `unconverged`; typically after one SOCP),
    /// instead of iterating to a stationary point. For the closed loop, where only the first
    /// input is applied and the true trajectory is checked.
    pub real_time: bool,
    /// The previous sample's last structured SOCP solution ([`Next::carry`]), the first
    /// subproblem's primal-dual start shifted by one period.
    pub carry: Option<&'a Carry>,
}

/// What [`solve_warm`] hands to the next sample's warm start.
#[derive(Clone, Debug, Default)]
pub struct Next {
    /// The SCP's final slack weight.
    pub lambda: Option<f64>,
    /// The last subproblem's structured solution (`None`: none was solved by the structured
    /// method, or the run was stopped).
    pub carry: Option<Carry>,
}

/// Like [`solve`], from the warm start `warm` (`None`: cold, exactly as [`solve`]). Also
/// returns the SCP's final slack weight and its last subproblem's solution, for the next
/// sample's warm start. The closed loop's
/// controllers solve this way (the usual shift initialization of real-time NMPC): the
/// previous prediction is close to the new optimum, and the multipliers of successive samples
/// are close, so the first subproblem already weighs the dynamics slack as the last one of the
/// previous sample did.
pub fn solve_warm(p: &Problem, f: &dyn Coupling, warm: Option<Warm<'_>>) -> (Outcome, Next) {
    if let Err(d) = p.validate() {
        let o = Outcome::SolverFailure {
            status: format!("InvalidProblem: {}", d.message),
            iterations: 0,
        };
        return (o, Next::default());
    }
    if let Some(binding) = empty_sets(p) {
        let o = Outcome::Infeasible(Infeasibility {
            binding,
            evidence: Evidence::EmptySet,
            slack: 0.0,
            iterations: 0,
        });
        return (o, Next::default());
    }
    let (core, lambda, carry) = match warm {
        Some(w) => run_from(
            p,
            f,
            Some(w.inputs),
            w.states,
            w.lambda,
            w.real_time,
            w.carry,
        ),
        None => run_from(p, f, None, None, None, false, None),
    };
    let next = Next {
        lambda: Some(lambda),
        carry,
    };
    (outcome_of(p, f, core), next)
}

/// The outcome of an SCP result, an infeasible one diagnosed.
fn outcome_of(p: &Problem, f: &dyn Coupling, core: Core) -> Outcome {
    match core {
        Core::Feasible(s) => checked(p, s),
        Core::Failure { status, iterations } => Outcome::SolverFailure { status, iterations },
        Core::Infeasible {
            last_u,
            evidence,
            slack,
            iterations,
        } => Outcome::Infeasible(Infeasibility {
            binding: diagnose(p, f, &last_u),
            evidence,
            slack,
            iterations,
        }),
    }
}

/// Feasibility only, for deciding transitions: like [`solve`], but an infeasible instance is
/// not diagnosed (finding the binding constraint costs many more SCP runs; [`solve`] does it
/// when an explanation needs it). An empty constraint set still comes with its binding.
pub fn decide(p: &Problem, f: &dyn Coupling, warm: Option<&[[f64; 2]]>) -> Decision {
    if let Err(d) = p.validate() {
        return Decision::Outcome(Outcome::SolverFailure {
            status: format!("InvalidProblem: {}", d.message),
            iterations: 0,
        });
    }
    if let Some(binding) = empty_sets(p) {
        return Decision::Outcome(Outcome::Infeasible(Infeasibility {
            binding,
            evidence: Evidence::EmptySet,
            slack: 0.0,
            iterations: 0,
        }));
    }
    match run(p, f, warm) {
        Core::Feasible(s) => Decision::Outcome(checked(p, s)),
        Core::Failure { status, iterations } => {
            Decision::Outcome(Outcome::SolverFailure { status, iterations })
        }
        Core::Infeasible {
            evidence,
            slack,
            iterations,
            ..
        } => Decision::Infeasible {
            evidence,
            slack,
            iterations,
        },
    }
}

/// The answer of [`decide`].
#[derive(Clone, Debug, PartialEq)]
pub enum Decision {
    /// What [`solve`] would answer (feasible, a solver failure, or an empty set with its
    /// binding).
    Outcome(Outcome),
    /// Infeasible, binding constraint not diagnosed.
    Infeasible {
        evidence: Evidence,
        slack: f64,
        iterations: u32,
    },
}

/// A feasible SCP result whose nonlinear prediction violates a constraint by more than the
/// tolerance is reported as a solver failure, never as feasible.
fn checked(p: &Problem, s: Solution) -> Outcome {
    let v = violation(p, &s.states, &s.inputs);
    if v > 1e-6 * scale(p) {
        return Outcome::SolverFailure {
            status: format!("PredictionViolatesConstraints({v:.3e})"),
            iterations: s.iterations,
        };
    }
    Outcome::Feasible(s)
}

/// Whether a relaxed variant is feasible (diagnosis only: three times the SCP budget, since
/// the relaxed problem may have to travel far from the infeasible iterate).
fn feasible(p: &Problem, f: &dyn Coupling, warm: &[[f64; 2]]) -> Option<Solution> {
    if empty_sets(p).is_some() {
        return None;
    }
    let mut q = p.clone();
    q.solver.scp_max_iter = p.solver.scp_max_iter.saturating_mul(3);
    let p = &q;
    match run(p, f, Some(warm)) {
        Core::Feasible(s) if violation(p, &s.states, &s.inputs) <= 1e-6 * scale(p) => Some(s),
        _ => None,
    }
}

/// Deletion-based identification of the binding constraint (see `docs/rocp.md`): the
/// tightening, then single relaxations of the corridor and of connectivity, then the input
/// bound; the terminal set when none of them makes the problem feasible.
fn diagnose(p: &Problem, f: &dyn Coupling, last_u: &[[f64; 2]]) -> Binding {
    let model = Discrete::new(p, f);
    let last_x = model.rollout(last_u);
    let terminal = || Binding::Terminal {
        distance: last_x.last().map_or(f64::NAN, |x| dist(*x, p.x_des)),
        eps: p.terminal_radius(),
    };
    // 1. Is it the tightening?
    if let Some(b) = tightening_binding(p, f, last_u) {
        return b;
    }
    // 2. Single relaxations of the (tightened) problem, in a fixed order.
    if let Some(b) = relaxed_binding(p, f, &model, last_u, &last_x) {
        return b;
    }
    // 3. Input bound: a much larger bound, then bisection.
    input_binding(p, f, last_u, &last_x).unwrap_or_else(terminal)
}

/// The tightening binds when the nominal problem is feasible: which of its parts (the
/// corridor's, connectivity's, else the terminal set's).
fn tightening_binding(p: &Problem, f: &dyn Coupling, last_u: &[[f64; 2]]) -> Option<Binding> {
    let robust = p.rho.iter().any(|r| *r > 0.0) || p.rho_c > 0.0;
    if !robust {
        return None;
    }
    let mut nominal = p.clone();
    nominal.rho.iter_mut().for_each(|r| *r = 0.0);
    nominal.rho_c = 0.0;
    feasible(&nominal, f, last_u)?;
    let rc = chebyshev(&p.corridor.halfplanes).map_or(f64::INFINITY, |c| c.1);
    let mut corr = p.clone();
    let keep = p.rho[p.horizon];
    corr.rho.iter_mut().for_each(|r| *r = 0.0);
    corr.rho[p.horizon] = keep;
    let (k, rmax) = p
        .rho
        .iter()
        .enumerate()
        .skip(1)
        .fold((0, 0.0), |b, (k, r)| if *r > b.1 { (k, *r) } else { b });
    if p.rho[1..].iter().any(|r| *r > 0.0) && feasible(&corr, f, last_u).is_some() {
        return Some(Binding::RobustTightening {
            rho: rmax,
            at: k as f64 * p.h,
            margin: rc,
            constraint: Tightened::Corridor,
        });
    }
    let mut conn = p.clone();
    conn.rho_c = 0.0;
    if p.rho_c > 0.0 && !p.links.is_empty() && feasible(&conn, f, last_u).is_some() {
        let (slot, radius) = connectivity_worst(p);
        return Some(Binding::RobustTightening {
            rho: p.rho_c,
            at: 0.0,
            margin: radius,
            constraint: Tightened::Connectivity { slot },
        });
    }
    Some(Binding::RobustTightening {
        rho: p.rho[p.horizon],
        at: p.t_z(),
        margin: p.eps,
        constraint: Tightened::Terminal,
    })
}

/// The corridor, or connectivity, binds when the problem without it is feasible.
fn relaxed_binding(
    p: &Problem,
    f: &dyn Coupling,
    model: &Discrete,
    last_u: &[[f64; 2]],
    last_x: &[[f64; 2]],
) -> Option<Binding> {
    let mut no_corr = p.clone();
    no_corr.corridor.halfplanes.clear();
    no_corr.midpoints = false;
    if !p.corridor.halfplanes.is_empty() {
        if let Some(s) = feasible(&no_corr, f, last_u) {
            let (mut side, mut margin, mut at) = corridor_worst(p, model, last_u);
            if margin >= 0.0 {
                (side, margin, at) = corridor_worst(p, model, &s.inputs);
            }
            return Some(Binding::Corridor { side, margin, at });
        }
    }
    if !p.links.is_empty() {
        let mut no_conn = p.clone();
        no_conn.links.clear();
        if let Some(s) = feasible(&no_conn, f, last_u) {
            let mut w = connectivity_violation(p, last_x);
            if w.1 <= w.2 {
                w = connectivity_violation(p, &s.states);
            }
            return Some(Binding::Connectivity {
                slot: w.0,
                distance: w.1,
                radius: w.2,
                sample: w.3,
            });
        }
    }
    None
}

/// The input bound binds when a much larger bound makes the problem feasible: the bound
/// needed, bisected on decided cold solves (or, when only the warm relaxation finds the large
/// bound feasible, on warm ones).
fn input_binding(
    p: &Problem,
    f: &dyn Coupling,
    last_u: &[[f64; 2]],
    last_x: &[[f64; 2]],
) -> Option<Binding> {
    let reach = dist(p.x0, p.x_des) + p.side;
    let drift = last_x
        .iter()
        .map(|x| norm(f.eval(*x, &p.nbr_pos)))
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let big = 100.0 * (p.umax + reach / p.t_z() + drift);
    if !big.is_finite() {
        return None;
    }
    let with_umax = |u: f64| {
        let mut q = p.clone();
        q.umax = u;
        q
    };
    // The threshold is bisected with cold solves, exactly as the transition oracle decides
    // (`solve` from no guess, the problem's own SCP budget), so that "feasible with u_max = X"
    // means what synthesis would find; warm starts make SCP path-dependent.
    // Only decided answers move the bracket: a solver failure says nothing about feasibility.
    let decided = |q: &Problem| -> Option<bool> {
        if empty_sets(q).is_some() {
            return Some(false);
        }
        match run(q, f, None) {
            Core::Feasible(s) => Some(violation(q, &s.states, &s.inputs) <= 1e-6 * scale(q)),
            Core::Infeasible { .. } => Some(false),
            Core::Failure { .. } => None,
        }
    };
    let cold = |q: &Problem| decided(q) == Some(true);
    if cold(&with_umax(big)) {
        let hi = bisect_decided(p.umax, big, 1e-3, |u| decided(&with_umax(u)));
        // Report a value with four significant digits that is itself verified feasible (SCP
        // near the threshold is not exactly monotone in u_max): round up, then step up in the
        // last digit until a cold solve succeeds.
        let mut x = round_up_sig(hi, 4);
        for _ in 0..20 {
            if cold(&with_umax(x)) {
                return Some(Binding::InputBound {
                    needed: x,
                    umax: p.umax,
                });
            }
            x = round_up_sig(x * (1.0 + 1e-9) + ulp_sig(x, 4) * 0.5, 4);
        }
        return Some(Binding::InputBound {
            needed: hi,
            umax: p.umax,
        });
    }
    let mut best = feasible(&with_umax(big), f, last_u)?;
    let hi = bisect(p.umax, big, 1e-4, |u| {
        match feasible(&with_umax(u), f, &best.inputs) {
            Some(s) => {
                best = s;
                true
            }
            None => false,
        }
    });
    Some(Binding::InputBound {
        needed: hi,
        umax: p.umax,
    })
}

/// Bisection of a threshold between `lo` (infeasible) and `hi` (feasible) to the relative
/// accuracy `rel`, geometric while the bracket spans more than a factor 4, in at most 40
/// tests; returns the smallest value found feasible.
fn bisect(lo: f64, hi: f64, rel: f64, mut feasible_at: impl FnMut(f64) -> bool) -> f64 {
    bisect_decided(lo, hi, rel, |u| Some(feasible_at(u)))
}

/// [`bisect`] on decided answers only: where `feasible_at` is undecided (`None`), the points
/// a quarter, a half and three quarters of the way from there to `hi` are tried instead; when
/// none of them is decided either, the bisection stops at the bracket it has.
fn bisect_decided(
    mut lo: f64,
    mut hi: f64,
    rel: f64,
    mut feasible_at: impl FnMut(f64) -> Option<bool>,
) -> f64 {
    let mut solves = 0;
    'bisect: while hi - lo > rel * hi && solves < 40 {
        let mid = if hi / lo > 4.0 {
            (lo * hi).sqrt()
        } else {
            0.5 * (lo + hi)
        };
        for j in 0..4 {
            let at = mid + (hi - mid) * f64::from(j) / 4.0;
            solves += 1;
            match feasible_at(at) {
                Some(true) => {
                    hi = at;
                    continue 'bisect;
                }
                Some(false) => {
                    lo = at;
                    continue 'bisect;
                }
                None => {}
            }
        }
        break;
    }
    hi
}

/// The smallest number of `digits` significant digits that is at least `x` (up to rounding of
/// the last binary digit).
pub fn round_up_sig(x: f64, digits: u32) -> f64 {
    if !x.is_finite() || x <= 0.0 {
        return x;
    }
    let u = ulp_sig(x, digits);
    ((x / u) * (1.0 - 1e-12)).ceil() * u
}

/// One unit in the last of `digits` significant digits of `x > 0`.
fn ulp_sig(x: f64, digits: u32) -> f64 {
    10f64.powi(x.log10().floor() as i32 + 1 - digits as i32)
}

/// Smallest tightened corridor margin of the prediction under `us`, over the samples 1..=N and
/// (with midpoints) the predicted midpoints: (side, margin, time offset).
fn corridor_worst(p: &Problem, model: &Discrete, us: &[[f64; 2]]) -> (Side, f64, f64) {
    let mut best = (Side::Back, f64::INFINITY, 0.0);
    let mut x = p.x0;
    for (k, u) in us.iter().enumerate() {
        let s = model.step(x, *u);
        let mut pts: Vec<([f64; 2], f64)> = Vec::new();
        if p.midpoints {
            pts.extend(s.inner.iter().map(|i| (i.x, (k as f64 + 0.5) * p.h)));
        }
        pts.push((s.x, (k + 1) as f64 * p.h));
        for (y, t) in pts {
            for hp in &p.corridor.halfplanes {
                let m = p.corridor_rhs(hp.b, k + 1) - hp.a[0] * y[0] - hp.a[1] * y[1];
                if m < best.1 {
                    best = (hp.side, m, t);
                }
            }
        }
        x = s.x;
    }
    best
}

/// Largest excess of distance over tightened radius: (slot, distance, radius, sample).
fn connectivity_violation(p: &Problem, xs: &[[f64; 2]]) -> (usize, f64, f64, usize) {
    let mut best = (0, f64::NEG_INFINITY, 0.0, 0);
    let mut excess = f64::NEG_INFINITY;
    for (k, x) in xs.iter().enumerate().skip(1) {
        for l in &p.links {
            let d = dist(*x, p.nbr_pos[l.slot]);
            let r = p.link_radius(l.radius);
            if d - r > excess {
                excess = d - r;
                best = (l.slot, d, r, k);
            }
        }
    }
    best
}

/// The link with the smallest radius: (slot, radius).
fn connectivity_worst(p: &Problem) -> (usize, f64) {
    p.links
        .iter()
        .map(|l| (l.slot, l.radius))
        .fold((0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b })
}

#[cfg(test)]
mod tests {
    use super::{bisect_decided, Discrete};
    use crate::dynamics::Compiled;
    use crate::geometry::Dir;
    use crate::rocp::problem::{build, Tightening};

    #[test]
    fn the_state_only_passes_give_the_linearization_defect_to_the_bit() {
        let out = crate::check::check(include_str!("../../specs/paper_example.mitlsys"));
        let Some(model) = out.model else {
            panic!("{:#?}", out.diagnostics)
        };
        let mut violated = false;
        for (i, ag) in model.agents.iter().enumerate() {
            let nbrs = model.neighbour_starts(i);
            let p = build(
                &model,
                i,
                ag.start,
                ag.start_cell,
                Dir::NE,
                0,
                &nbrs,
                Tightening::Nominal,
            );
            let p = match p {
                Ok(p) => p,
                Err(d) => panic!("{d:?}"),
            };
            let f = Compiled::for_agent(ag);
            let model_i = Discrete::new(&p, &f);
            // Gentle inputs stay inside the corridor; hard ones leave it between samples.
            for scale in [0.5, 8.0, 40.0] {
                let us: Vec<[f64; 2]> = (0..p.horizon)
                    .map(|k| {
                        [
                            scale * (0.3 * k as f64).cos(),
                            scale * (0.2 * k as f64).sin(),
                        ]
                    })
                    .collect();
                let (xs, d) = model_i.rollout_defect(&us);
                assert_eq!(
                    xs,
                    model_i.rollout(&us),
                    "agent {i}, scale {scale}: the rollout"
                );
                let (_, d_lin) = model_i.linearize(&xs, &us);
                assert_eq!(d.to_bits(), d_lin.to_bits(), "agent {i}, scale {scale}");
                violated |= d > 0.0;
                // Off the rollout (states moved), the defect alone equals the linearization's.
                let moved: Vec<[f64; 2]> = xs
                    .iter()
                    .enumerate()
                    .map(|(k, x)| [x[0] + 0.01 * (k as f64).sin(), x[1] - 0.02])
                    .collect();
                let d_moved = model_i.defect(&moved, &us);
                assert_eq!(
                    d_moved.to_bits(),
                    model_i.linearize(&moved, &us).1.to_bits()
                );
                assert!(d_moved > 0.0);
            }
            // A non-finite state: both NaN.
            let bad = vec![[f64::INFINITY, 0.0]; p.horizon];
            let (xs, d) = model_i.rollout_defect(&bad);
            assert!(d.is_nan() && model_i.linearize(&xs, &bad).1.is_nan());
        }
        assert!(violated, "some input leaves the corridor between samples");
    }

    #[test]
    fn the_bisection_moves_on_decided_answers_only() {
        // Feasible from 30 on, undecided on (29, 31): the bracket never moves on an undecided
        // answer, and the result is a decided feasible point just above the undecided band.
        let answer = |u: f64| {
            if u > 29.0 && u < 31.0 {
                None
            } else {
                Some(u >= 30.0)
            }
        };
        let mut asked = Vec::new();
        let hi = bisect_decided(20.0, 60.0, 1e-3, |u| {
            asked.push(u);
            answer(u)
        });
        assert_eq!(answer(hi), Some(true));
        assert!((31.0..31.5).contains(&hi), "{hi}");
        // Without an undecided band it converges to the threshold.
        let hi = bisect_decided(20.0, 60.0, 1e-3, |u| Some(u >= 30.0));
        assert!((30.0..30.0 * (1.0 + 1e-3)).contains(&hi), "{hi}");
        assert!(asked.iter().all(|u| (20.0..=60.0).contains(u)));
    }
}
