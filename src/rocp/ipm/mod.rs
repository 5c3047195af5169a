//! A primal-dual interior-point method for cone QPs with the stage structure of an optimal
//! control problem, whose Newton systems are solved by a Riccati recursion over the stages
//! (the approach of HPIPM, Frison & Diehl 2020), for the SCP subproblem (`docs/rocp.md`,
//! "The structured interior-point method").
//!
//! The problem is clarabel's standard form, `min ½ xᵀPx + qᵀx` s.t. `Ax + s = b`, `s ∈ K`,
//! with `K` = zero cone (`n_eq` rows) × nonnegative orthant (`n_nn` rows) × second-order
//! cones, and the same meaning of the result (`x`, and the dual `z` of every row with
//! `Px + q + Aᵀz = 0`). It is solved only when it has stage structure
//! ([`Stages`]): every variable belongs to one stage; the first `nx_k` variables of stage `k`
//! are its state; every equality row defines one state variable of stage `k + 1`, with
//! coefficient one, from variables of stage `k`; every cone and every entry of `P` lies within
//! one stage.
//! Otherwise, or when the iteration does not reach its tolerances, the caller solves the
//! problem with clarabel: this method decides nothing by itself (it reports no infeasibility).
//!
//! The iteration is Mehrotra's predictor-corrector with Nesterov-Todd scaling from an
//! infeasible start (Vandenberghe, "The CVXOPT linear and quadratic cone program solvers",
//! 2010, §§ 2–5). Eliminating the slacks and the cone duals leaves the equality-constrained
//! QP `(P + GᵀW²G) Δx + AᵀΔy = r`, `A Δx = c` (`G`: the cone rows, `W`: the scaling), whose
//! Hessian is block-diagonal by stage: one backward Riccati pass factors it and one backward
//! and forward pass solve it, in time linear in the number of stages.

mod cones;
mod riccati;
mod structure;

use cones::{Cones, Scaling};
use riccati::Riccati;
use structure::Structure;

/// A cone QP in clarabel's standard form (rows: `n_eq` equalities, `n_nn` nonnegative rows,
/// then second-order cones of the sizes `socs`, in this order).
pub struct Qp<'a> {
    pub nvar: usize,
    /// Upper-triangle entries `(row, col, value)` of `P`, `row ≤ col`.
    pub p: &'a [(usize, usize, f64)],
    pub q: &'a [f64],
    /// Entries `(row, col, value)` of `A`.
    pub a: &'a [(usize, usize, f64)],
    pub b: &'a [f64],
    pub n_eq: usize,
    pub n_nn: usize,
    pub socs: &'a [usize],
}

/// The stage of every variable: `of[v] = (stage, local index)`, with the state first in each
/// stage (`nx[k]` variables) and `nz[k]` variables in all.
#[derive(Debug, PartialEq)]
pub struct Stages {
    pub of: Vec<(usize, usize)>,
    pub nx: Vec<usize>,
    pub nz: Vec<usize>,
}

/// Tolerances and the iteration budget.
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    pub tol_feas: f64,
    pub tol_gap: f64,
    pub max_iter: u32,
}

/// The result of one solve.
#[derive(Debug)]
pub enum Outcome {
    /// Primal solution, the dual of every row (in row order), interior-point iterations.
    Solved {
        x: Vec<f64>,
        z: Vec<f64>,
        iterations: u32,
    },
    /// The problem lacks the stage structure.
    Unstructured(&'static str),
    /// The iteration stopped short of its tolerances (why).
    Stopped(&'static str),
}

/// The iterate: primal `x`, equality duals `y`, slacks `s` and cone duals `z`.
struct Point {
    x: Vec<f64>,
    y: Vec<f64>,
    s: Vec<f64>,
    z: Vec<f64>,
}

/// The residuals at a point and the products they came from: `rx = Px + q + Aᵀy + Gᵀz`,
/// `ry = Ax − b`, `rz = Gx + s − h`.
struct Residuals {
    rx: Vec<f64>,
    ry: Vec<f64>,
    rz: Vec<f64>,
    px: Vec<f64>,
    gx: Vec<f64>,
}

/// A search direction and the workspace that computes it.
struct Direction {
    dx: Vec<f64>,
    dy: Vec<f64>,
    dz: Vec<f64>,
    ds: Vec<f64>,
    /// Workspace by inequality row (three) and by variable (one), by equality row (one).
    t: Vec<f64>,
    u: Vec<f64>,
    gdx: Vec<f64>,
    g: Vec<f64>,
    c: Vec<f64>,
}

impl Direction {
    fn new(nvar: usize, n_eq: usize, m: usize) -> Direction {
        Direction {
            dx: vec![0.0; nvar],
            dy: vec![0.0; n_eq],
            dz: vec![0.0; m],
            ds: vec![0.0; m],
            t: vec![0.0; m],
            u: vec![0.0; m],
            gdx: vec![0.0; m],
            g: vec![0.0; nvar],
            c: vec![0.0; n_eq],
        }
    }
}

/// The vectors of one solve, kept between solves of the same dimensions (the iteration
/// overwrites every entry it reads, so a reused workspace gives the same result to the bit).
struct Work {
    /// `(nvar, n_eq, cones)` it was made for.
    dims: (usize, usize, Cones),
    r: Residuals,
    sc: Scaling,
    aff: Direction,
    d: Direction,
    /// `λ∘λ`, the complementarity right-hand side, `WΔs_a`, `W⁻¹Δz_a`.
    ll: Vec<f64>,
    rhs: Vec<f64>,
    wds: Vec<f64>,
    wdz: Vec<f64>,
}

impl Work {
    fn new(nvar: usize, n_eq: usize, k: &Cones) -> Work {
        let m = k.dim();
        Work {
            dims: (nvar, n_eq, k.clone()),
            r: Residuals {
                rx: vec![0.0; nvar],
                ry: vec![0.0; n_eq],
                rz: vec![0.0; m],
                px: vec![0.0; nvar],
                gx: vec![0.0; m],
            },
            sc: Scaling::identity(k),
            aff: Direction::new(nvar, n_eq, m),
            d: Direction::new(nvar, n_eq, m),
            ll: vec![0.0; m],
            rhs: vec![0.0; m],
            wds: vec![0.0; m],
            wdz: vec![0.0; m],
        }
    }
}

/// The problem with its structure, the factorization and the data the iteration needs.
struct Solver<'a> {
    qp: &'a Qp<'a>,
    st: Structure,
    ric: Riccati,
    h: &'a [f64],
    beq: &'a [f64],
}

/// The largest `|v_i|` (0 for none; NaN entries ignored, as `f64::max` ignores them), by
/// four running maxima: a maximum is exact in any order, so this is the value of one running
/// maximum, with a quarter of its dependency chain.
fn inf_norm(v: &[f64]) -> f64 {
    let mut m = [0.0f64; 4];
    let mut quads = v.chunks_exact(4);
    for q in &mut quads {
        for (mi, x) in m.iter_mut().zip(q) {
            *mi = mi.max(x.abs());
        }
    }
    for x in quads.remainder() {
        m[0] = m[0].max(x.abs());
    }
    m[0].max(m[1]).max(m[2].max(m[3]))
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `(dot(a, b), dot(c, d))` in one pass when the four have one length (two independent
/// sums, each in `dot`'s order from `dot`'s −0.0: the same bits, their chains side by side).
fn dot2(a: &[f64], b: &[f64], c: &[f64], d: &[f64]) -> (f64, f64) {
    if !(a.len() == b.len() && b.len() == c.len() && c.len() == d.len()) {
        return (dot(a, b), dot(c, d));
    }
    let (mut s, mut t) = (-0.0, -0.0);
    for (((x, y), u), v) in a.iter().zip(b).zip(c).zip(d) {
        s += x * y;
        t += u * v;
    }
    (s, t)
}

/// How far a warm start's slacks and duals are pushed into the cone. Measured on the
/// subproblems of `benches/rocp.rs` (mean interior-point iterations at N = 12 / 24, 13.4 / 14.1
/// from the cold start): 1e-3: 13.6 / –, 1e-2: 11.4 / –, 0.1: 10.9 / –, 0.3: 10.9 / 10.6,
/// 0.5: 10.9 / 10.9, 1: 10.8 / 10.9, 3: 11.3 / 11.6, 10: 11.6 / 12.1.
const WARM_DELTA: f64 = 0.5;

/// A previous solution to start from: `x` and the duals `z` of every row, as
/// [`Outcome::Solved`] gives them, of a problem with the same rows and variables.
pub struct Warm<'a> {
    pub x: &'a [f64],
    pub z: &'a [f64],
}

/// Solves the cone QP `qp` with the stage structure `st`, from `warm` if given.
pub fn solve(qp: &Qp, st: &Stages, set: Settings, warm: Option<Warm>) -> Outcome {
    solve_cached(qp, st, set, warm, &mut Cache::default())
}

/// The arrangement of the last problem solved, kept for the next one: successive SCP
/// subproblems differ in their values only, and the arrangement is then refreshed, not
/// rebuilt ([`solve_cached`]).
#[derive(Default)]
pub struct Cache {
    structure: Option<Structure>,
    riccati: Option<Riccati>,
    work: Option<Work>,
}

impl Cache {
    /// Whether it holds the arrangement of a problem with these dimensions and cones (its
    /// pattern may still differ: [`solve_cached`] checks that and rebuilds if so).
    pub fn holds(&self, nvar: usize, n_eq: usize, n_nn: usize, socs: &[usize]) -> bool {
        self.work.as_ref().is_some_and(|w| {
            w.dims.0 == nvar && w.dims.1 == n_eq && w.dims.2.n_nn == n_nn && w.dims.2.socs == socs
        })
    }

    /// About how many bytes it holds (its vectors' lengths, by the arrangement's sizes).
    pub fn bytes(&self) -> usize {
        let st = self.structure.as_ref().map_or(0, |s| {
            s.h.len() + s.f.len() + 2 * s.pairs.len() + 6 * s.rcol.len() + 8 * s.pos.len()
        });
        let ric = self.riccati.as_ref().map_or(0, |r| 2 * r.len());
        let work = self
            .work
            .as_ref()
            .map_or(0, |w| 20 * w.dims.2.dim() + 10 * w.dims.0);
        8 * (st + ric + work)
    }

    /// Whether it holds nothing.
    pub fn is_empty(&self) -> bool {
        self.structure.is_none() && self.riccati.is_none() && self.work.is_none()
    }
}

/// [`solve`], reusing the arrangement in `cache` when `qp` has the pattern of the problem it
/// was made for (the result is the same to the bit), and leaving this problem's there.
pub fn solve_cached(
    qp: &Qp,
    st: &Stages,
    set: Settings,
    warm: Option<Warm>,
    cache: &mut Cache,
) -> Outcome {
    let refreshed = match cache.structure.as_mut().and_then(|s| s.refresh(qp, st)) {
        Some(Err(why)) => {
            cache.structure = None;
            return Outcome::Unstructured(why);
        }
        Some(Ok(())) => cache.structure.take(),
        None => None,
    };
    let (structure, ric) = match refreshed {
        Some(s) => {
            let ric = match cache.riccati.take() {
                Some(r) if r.fits(&s) => r,
                _ => Riccati::new(&s),
            };
            (s, ric)
        }
        None => match Structure::new(qp, st) {
            Ok(s) => {
                let ric = Riccati::new(&s);
                (s, ric)
            }
            Err(why) => {
                cache.structure = None;
                return Outcome::Unstructured(why);
            }
        },
    };
    let mut solver = Solver {
        qp,
        st: structure,
        ric,
        h: &qp.b[qp.n_eq..],
        beq: &qp.b[..qp.n_eq],
    };
    let k = &solver.st.cones;
    let mut work = match cache.work.take() {
        Some(w) if w.dims.0 == qp.nvar && w.dims.1 == qp.n_eq && w.dims.2 == *k => w,
        _ => Work::new(qp.nvar, qp.n_eq, k),
    };
    let out = solver.run(set, warm, &mut work);
    cache.work = Some(work);
    cache.structure = Some(solver.st);
    cache.riccati = Some(solver.ric);
    out
}

/// The predictor's complementarity right-hand side `rhs = −λ∘λ`, with `ll = λ∘λ` (the
/// orthant's rows in one pass).
fn predictor_rhs(k: &Cones, sc: &Scaling, ll: &mut [f64], rhs: &mut [f64]) {
    let nn = k.n_nn;
    let lanes = ll[..nn].iter_mut().zip(&mut rhs[..nn]);
    for ((l, r), &lam) in lanes.zip(&sc.lambda[..nn]) {
        *l = lam * lam;
        *r = -*l;
    }
    k.jprod_socs(&sc.lambda, &sc.lambda, ll);
    for (r, &l) in rhs.iter_mut().zip(ll.iter()).skip(nn) {
        *r = -l;
    }
}

/// The corrector's right-hand side `rhs = −λ∘λ − (WΔs_a)∘(W⁻¹Δz_a) + shift·e` from the affine
/// direction `aff` and `ll = λ∘λ` (the orthant's rows in one pass; `wds`, `wdz` scratch).
fn corrector_rhs(
    k: &Cones,
    sc: &Scaling,
    aff: &Direction,
    ll: &[f64],
    shift: f64,
    (wds, wdz): (&mut [f64], &mut [f64]),
    rhs: &mut [f64],
) {
    let nn = k.n_nn;
    let lanes = rhs[..nn].iter_mut().zip(&ll[..nn]).zip(&sc.d[..nn]);
    for (((r, &l), &w), (&ds, &dz)) in lanes.zip(aff.ds[..nn].iter().zip(&aff.dz[..nn])) {
        *r = -l - (ds * w) * (dz / w) + shift;
    }
    sc.apply_socs(k, &aff.ds, wds, false);
    sc.apply_socs(k, &aff.dz, wdz, true);
    k.jprod_socs(wds, wdz, rhs);
    for (r, &l) in rhs.iter_mut().zip(ll).skip(nn) {
        *r = -l - *r;
    }
    k.add_identity_socs(rhs, shift);
}

impl Solver<'_> {
    fn residuals(&self, pt: &Point, r: &mut Residuals) {
        let st = &self.st;
        r.px.fill(0.0);
        for &(i, j, v) in &st.p {
            r.px[i] += v * pt.x[j];
            if i != j {
                r.px[j] += v * pt.x[i];
            }
        }
        for i in 0..st.q.len() {
            r.rx[i] = r.px[i] + st.q[i];
        }
        self.st.mul_a_add_at(&pt.x, &pt.y, &mut r.ry, &mut r.rx);
        for (ry, b) in r.ry.iter_mut().zip(self.beq) {
            *ry -= b;
        }
        self.st.add_gt(&pt.z, &mut r.rx);
        self.st.mul_g(&pt.x, &mut r.gx);
        for i in 0..r.gx.len() {
            r.rz[i] = r.gx[i] + pt.s[i] - self.h[i];
        }
    }

    /// The Newton direction for the complementarity right-hand side `ds_rhs`
    /// (`λ ∘ (W Δs + W⁻¹ Δz) = ds_rhs`) and the full residuals: with `t = λ ⋄ ds_rhs` and
    /// `u = W² rz + W t`, `(P + GᵀW²G) Δx + AᵀΔy = −rx − Gᵀu`, `A Δx = −ry`, then
    /// `Δz = W² G Δx + u` and `Δs = −rz − G Δx`.
    fn direction(
        &mut self,
        sc: &Scaling,
        r: &Residuals,
        ds_rhs: &[f64],
        d: &mut Direction,
    ) -> bool {
        let k = &self.st.cones;
        let (m, nn) = (self.h.len(), k.n_nn);
        // u = W (W rz + t): on the orthant in one pass, on the cones with dz as scratch.
        let lanes = d.u[..nn].iter_mut().zip(&r.rz[..nn]).zip(&sc.d[..nn]);
        for (((u, &rz), &w), (&rhs, &lam)) in lanes.zip(ds_rhs[..nn].iter().zip(&sc.lambda[..nn])) {
            *u = (rz * w + rhs / lam) * w;
        }
        k.jdiv_socs(&sc.lambda, ds_rhs, &mut d.t);
        sc.apply_socs(k, &r.rz, &mut d.dz, false);
        for i in nn..m {
            d.dz[i] += d.t[i];
        }
        sc.apply_socs(k, &d.dz, &mut d.u, false);
        d.g.copy_from_slice(&r.rx);
        self.st.add_gt(&d.u, &mut d.g);
        for (c, ry) in d.c.iter_mut().zip(&r.ry) {
            *c = -ry;
        }
        if !self.ric.solve(&self.st, &d.g, &d.c, &mut d.dx, &mut d.dy) {
            return false;
        }
        self.st.mul_g(&d.dx, &mut d.gdx);
        let lanes = d.dz[..nn].iter_mut().zip(&mut d.ds[..nn]).zip(&d.gdx[..nn]);
        for (((dz, ds), &g), ((&w, &u), &rz)) in
            lanes.zip(sc.d[..nn].iter().zip(&d.u[..nn]).zip(&r.rz[..nn]))
        {
            *dz = g * w * w + u;
            *ds = -rz - g;
        }
        sc.apply_sq_socs(k, &d.gdx, &mut d.dz);
        for i in nn..m {
            d.dz[i] += d.u[i];
            d.ds[i] = -r.rz[i] - d.gdx[i];
        }
        true
    }

    /// The starting point (Vandenberghe 2010, § 5.3): the solution of the Newton system with
    /// `W = I`, its slacks `s = h − Gx` and duals `z = −s` shifted into the cone's interior.
    fn start(&mut self) -> Option<Point> {
        let k = self.st.cones.clone();
        let sc = Scaling::identity(&k);
        if !self.ric.factor(&self.st, &sc) {
            return None;
        }
        let mut g = self.st.q.clone();
        let minus_h: Vec<f64> = self.h.iter().map(|v| -v).collect();
        self.st.add_gt(&minus_h, &mut g);
        let mut x = vec![0.0; self.qp.nvar];
        let mut y = vec![0.0; self.qp.n_eq];
        if !self.ric.solve(&self.st, &g, self.beq, &mut x, &mut y) {
            return None;
        }
        let m = self.h.len();
        let mut gx = vec![0.0; m];
        self.st.mul_g(&x, &mut gx);
        let mut s: Vec<f64> = (0..m).map(|i| self.h[i] - gx[i]).collect();
        let mut z: Vec<f64> = s.iter().map(|v| -v).collect();
        for v in [&mut s, &mut z] {
            let t = k.shift_needed(v);
            let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
            if t >= -1e-8 * norm.max(1.0) {
                k.add_identity(v, 1.0 + t);
            }
        }
        Some(Point { x, y, s, z })
    }

    /// Whether the point meets the tolerances (clarabel's criteria: the residuals relative to
    /// the data and the products, the gap absolute or relative to the smaller objective), and
    /// the gap `s·z`; `(nb, nq)` = `(‖b‖∞, ‖q‖∞)`, the same at every iterate.
    fn converged(
        &self,
        pt: &Point,
        r: &Residuals,
        set: &Settings,
        (nb, nq): (f64, f64),
    ) -> Option<(bool, f64)> {
        let (gap, zrz) = dot2(&pt.s, &pt.z, &pt.z, &r.rz);
        let (xpx, qx) = dot2(&pt.x, &r.px, &self.st.q, &pt.x);
        let pcost = 0.5 * xpx + qx;
        let dcost = pcost + dot(&pt.y, &r.ry) + zrz - gap;
        let pres = inf_norm(&r.ry).max(inf_norm(&r.rz)) / 1f64.max(nb).max(inf_norm(&r.gx));
        let dres = inf_norm(&r.rx) / 1f64.max(nq).max(inf_norm(&r.px));
        let gap_rel = gap / 1f64.max(pcost.abs().min(dcost.abs()));
        if !(pres.is_finite() && dres.is_finite() && gap.is_finite()) {
            return None;
        }
        let done = pres <= set.tol_feas
            && dres <= set.tol_feas
            && (gap <= set.tol_gap || gap_rel <= set.tol_gap);
        Some((done, gap))
    }

    /// The starting point from a previous solution: its `x`, `y`, `z` and the slacks of `x`
    /// in the new rows, every slack and dual pushed at least `delta` into the cone.
    fn start_warm(&self, w: &Warm, delta: f64) -> Option<Point> {
        let (nvar, n_eq, m) = (self.qp.nvar, self.qp.n_eq, self.h.len());
        if w.x.len() != nvar || w.z.len() != n_eq + m {
            return None;
        }
        let mut x = vec![0.0; nvar];
        for (v, &j) in self.st.pos.iter().enumerate() {
            x[j] = w.x[v];
        }
        let y = w.z[..n_eq].to_vec();
        let mut z = w.z[n_eq..].to_vec();
        let mut gx = vec![0.0; m];
        self.st.mul_g(&x, &mut gx);
        let mut s: Vec<f64> = (0..m).map(|i| self.h[i] - gx[i]).collect();
        let k = &self.st.cones;
        for v in [&mut s, &mut z] {
            for e in v.iter_mut().take(k.n_nn) {
                *e = e.max(delta);
            }
            let mut at = k.n_nn;
            for &q in &k.socs {
                let n1 = v[at + 1..at + q].iter().map(|a| a * a).sum::<f64>().sqrt();
                if v[at] < n1 + delta {
                    v[at] = n1 + delta;
                }
                at += q;
            }
        }
        Some(Point { x, y, s, z })
    }

    fn run(&mut self, set: Settings, warm: Option<Warm>, w: &mut Work) -> Outcome {
        let k = self.st.cones.clone();
        let degree = k.degree().max(1) as f64;
        let from_warm = warm.and_then(|w| self.start_warm(&w, WARM_DELTA));
        let Some(mut pt) = from_warm.or_else(|| self.start()) else {
            return Outcome::Stopped("starting point");
        };
        let Work {
            r,
            sc,
            aff,
            d,
            ll,
            rhs,
            wds,
            wdz,
            ..
        } = w;
        let data = (inf_norm(self.qp.b), inf_norm(self.qp.q));
        for it in 0..=set.max_iter {
            self.residuals(&pt, r);
            let gap = match self.converged(&pt, r, &set, data) {
                None => return Outcome::Stopped("non-finite iterate"),
                Some((true, _)) => {
                    let mut z = pt.y;
                    z.extend_from_slice(&pt.z);
                    return Outcome::Solved {
                        x: self.st.pos.iter().map(|&j| pt.x[j]).collect(),
                        z,
                        iterations: it,
                    };
                }
                Some((false, _)) if it == set.max_iter => break,
                Some((false, gap)) => gap,
            };
            if !sc.update(&k, &pt.s, &pt.z) {
                return Outcome::Stopped("left the cone");
            }
            if !self.ric.factor(&self.st, sc) {
                return Outcome::Stopped("factorization");
            }
            // Predictor: the affine direction, ds_rhs = −λ∘λ.
            predictor_rhs(&k, sc, ll, rhs);
            if !self.direction(sc, r, rhs, aff) {
                return Outcome::Stopped("solve");
            }
            let alpha_aff = k.max_step2((&pt.s, &aff.ds), (&pt.z, &aff.dz), 1.0);
            let sigma = (1.0 - alpha_aff).powi(3);
            // The gap of this iterate, as `converged` summed it.
            let mu = gap / degree;
            // Corrector: ds_rhs = −λ∘λ − (WΔs_a)∘(W⁻¹Δz_a) + σμe.
            corrector_rhs(&k, sc, aff, ll, sigma * mu, (wds, wdz), rhs);
            if !self.direction(sc, r, rhs, d) {
                return Outcome::Stopped("solve");
            }
            let alpha_max = k.max_step2((&pt.s, &d.ds), (&pt.z, &d.dz), f64::INFINITY);
            let alpha = (0.99 * alpha_max).min(1.0);
            if alpha.is_nan() || alpha <= 1e-10 {
                return Outcome::Stopped("step too short");
            }
            for (v, dv) in [
                (&mut pt.x, &d.dx),
                (&mut pt.y, &d.dy),
                (&mut pt.s, &d.ds),
                (&mut pt.z, &d.dz),
            ] {
                for (a, b) in v.iter_mut().zip(dv) {
                    *a += alpha * b;
                }
            }
        }
        Outcome::Stopped("iteration limit")
    }
}

#[cfg(test)]
mod tests {
    use super::structure::tests::{data_qp, qp_data, uniform};
    use super::*;

    #[test]
    fn the_split_reductions_give_the_sequential_ones_to_the_bit() {
        let mut u = uniform(3);
        let specials = [0.0, -0.0, f64::NAN, f64::INFINITY, -f64::INFINITY, 1e-300];
        for n in 0..40 {
            let mut v: Vec<Vec<f64>> = (0..4)
                .map(|_| (0..n).map(|_| u() * 10.0).collect())
                .collect();
            // Special values in some vectors, and all −0.0 products in one case.
            if n > 2 {
                v[0][n / 2] = specials[n % specials.len()];
                v[3][1] = specials[(n + 1) % specials.len()];
            }
            if n == 7 {
                v[0] = vec![-0.0; n];
                v[1] = vec![1.0; n];
            }
            let seq_max = v[0].iter().fold(0.0f64, |m, x| m.max(x.abs()));
            assert_eq!(inf_norm(&v[0]).to_bits(), seq_max.to_bits(), "n = {n}");
            let (s, t) = dot2(&v[0], &v[1], &v[2], &v[3]);
            let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
            assert!(
                same(s, dot(&v[0], &v[1])) && same(t, dot(&v[2], &v[3])),
                "n = {n}"
            );
        }
        // Lengths that differ: each pair as `dot` zips it.
        let (a, b) = (vec![1.0, 2.0, 3.0], vec![4.0, 5.0]);
        assert_eq!(dot2(&a, &b, &b, &a), (dot(&a, &b), dot(&b, &a)));
    }

    /// A point strictly inside the cone of `k`, its entries drawn from `seed`.
    fn interior(k: &Cones, seed: f64) -> Vec<f64> {
        let mut v: Vec<f64> = (0..k.dim())
            .map(|i| 0.3 + (seed * (i as f64 + 1.0)).sin().abs())
            .collect();
        let mut at = k.n_nn;
        for &q in &k.socs {
            let n1 = v[at + 1..at + q].iter().map(|a| a * a).sum::<f64>().sqrt();
            v[at] = n1 + 0.5;
            at += q;
        }
        v
    }

    /// The fused passes of the iteration (orthant rows in one loop, cones by their own
    /// methods) give, to the bit, what the whole-row algebra of `cones` gives: the predictor's
    /// and the corrector's right-hand sides and the Newton direction.
    #[test]
    fn the_fused_row_passes_equal_the_whole_row_algebra_to_the_bit() {
        for seed in 1..40 {
            fused_passes_at(seed);
        }
    }

    fn fused_passes_at(seed: u64) {
        let data = qp_data(seed, seed.is_multiple_of(2));
        let socs = [3, 3, 3];
        let qp = data_qp(&data, &socs);
        let (b, st) = (&data.3, &data.4);
        let structure = Structure::new(&qp, st).expect("structured");
        let ric = Riccati::new(&structure);
        let mut solver = Solver {
            qp: &qp,
            st: structure,
            ric,
            h: &b[4..],
            beq: &b[..4],
        };
        let k = solver.st.cones.clone();
        let m = k.dim();
        assert!(k.n_nn > 0 && !k.socs.is_empty());
        let pt = Point {
            x: (0..8).map(|i| (i as f64 * 0.7).cos()).collect(),
            y: (0..4).map(|i| (i as f64 * 1.3).sin()).collect(),
            s: interior(&k, 0.9 + seed as f64),
            z: interior(&k, 2.3 * seed as f64),
        };
        let mut w = Work::new(8, 4, &k);
        solver.residuals(&pt, &mut w.r);
        assert!(w.sc.update(&k, &pt.s, &pt.z));
        assert!(solver.ric.factor(&solver.st, &w.sc));

        // Predictor.
        predictor_rhs(&k, &w.sc, &mut w.ll, &mut w.rhs);
        let mut ll = vec![0.0; m];
        k.jprod(&w.sc.lambda, &w.sc.lambda, &mut ll);
        let rhs: Vec<f64> = ll.iter().map(|v| -v).collect();
        assert_eq!(bits(&w.ll), bits(&ll));
        assert_eq!(bits(&w.rhs), bits(&rhs));

        // The direction, against the whole-row steps it fuses.
        assert!(solver.direction(&w.sc, &w.r, &rhs, &mut w.aff));
        let mut d = Direction::new(8, 4, m);
        k.jdiv(&w.sc.lambda, &rhs, &mut d.t);
        w.sc.apply(&k, &w.r.rz, &mut d.dz, false);
        for i in 0..m {
            d.dz[i] += d.t[i];
        }
        w.sc.apply(&k, &d.dz, &mut d.u, false);
        d.g.copy_from_slice(&w.r.rx);
        solver.st.add_gt(&d.u, &mut d.g);
        let c: Vec<f64> = w.r.ry.iter().map(|v| -v).collect();
        assert!(solver.ric.solve(&solver.st, &d.g, &c, &mut d.dx, &mut d.dy));
        solver.st.mul_g(&d.dx, &mut d.gdx);
        w.sc.apply_sq(&k, &d.gdx, &mut d.dz);
        for i in 0..m {
            d.dz[i] += d.u[i];
            d.ds[i] = -w.r.rz[i] - d.gdx[i];
        }
        for (got, want) in [
            (&w.aff.dx, &d.dx),
            (&w.aff.dy, &d.dy),
            (&w.aff.dz, &d.dz),
            (&w.aff.ds, &d.ds),
        ] {
            assert_eq!(bits(got), bits(want));
        }

        // Corrector.
        let shift = 0.037 * seed as f64;
        corrector_rhs(
            &k,
            &w.sc,
            &w.aff,
            &w.ll,
            shift,
            (&mut w.wds, &mut w.wdz),
            &mut w.rhs,
        );
        let (mut wds, mut wdz, mut want) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        w.sc.apply(&k, &d.ds, &mut wds, false);
        w.sc.apply(&k, &d.dz, &mut wdz, true);
        k.jprod(&wds, &wdz, &mut want);
        for i in 0..m {
            want[i] = -ll[i] - want[i];
        }
        k.add_identity(&mut want, shift);
        assert_eq!(bits(&w.rhs), bits(&want));
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }
}
