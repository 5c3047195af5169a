//! One ROCP instance (eq. 8 at sample `z`, docs/semantics.md §6) and its builder from the model.

use super::discretize::Discretization;
use crate::diag::Diagnostic;
use crate::geometry::{Corridor, Dir, Hex};
use crate::model::{Model, Robustness};
use crate::rational::to_f64;
use serde::Serialize;

/// The constraint tightening of the robustness mode (docs/semantics.md §6).
#[derive(Clone, Debug, PartialEq)]
pub enum Tightening {
    /// ρ ≡ 0, ρ_c ≡ 0.
    Nominal,
    /// `rho[s]` is ρ(s·h) for the sample offsets s = 0..=N (length N + 1) and tightens the
    /// corridor half-planes at sample s and the terminal ball (with ρ(N·h) = ρ(T_z)); `rho_c`
    /// tightens every connectivity radius.
    Lipschitz { rho: Vec<f64>, rho_c: f64 },
}

/// A connectivity constraint `‖x − x_j‖ ≤ radius − ρ_c` with neighbour slot `slot`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Link {
    /// Index into `Problem::nbr_pos` (the order of `Agent::neighbours`).
    pub slot: usize,
    /// Index of the neighbour in `Model::agents`.
    pub agent: usize,
    /// Connectivity radius `min(r_i, r_j)`.
    pub radius: f64,
}

/// Solver settings (from `controller { ... }`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SolverOptions {
    pub tol_feas: f64,
    pub tol_gap: f64,
    /// Interior-point iterations per SOCP: clarabel's limit, and the structured method's
    /// (at most 50 of them before clarabel takes the subproblem).
    pub max_iter: u32,
    /// SCP outer iterations.
    pub scp_max_iter: u32,
    /// SCP step tolerance (∞-norm of the input change).
    pub scp_tol: f64,
    /// Which solver takes the SOCP subproblems first (`docs/rocp.md`, "The structured
    /// interior-point method"); not part of the exported instance.
    #[serde(skip)]
    pub method: SocpMethod,
}

/// The solver of the SOCP subproblems.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SocpMethod {
    /// The Riccati-structured interior-point method (`rocp::ipm`), with clarabel for every
    /// subproblem it does not solve to its tolerances (and for every infeasible one).
    #[default]
    Structured,
    /// clarabel alone.
    Clarabel,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            tol_feas: 1e-8,
            tol_gap: 1e-8,
            max_iter: 200,
            scp_max_iter: 30,
            scp_tol: 1e-6,
            method: SocpMethod::default(),
        }
    }
}

/// One ROCP instance. All fields are public so that tests and other stages can build variants;
/// [`Problem::validate`] states what a well-formed instance is, and `solve` checks it.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    pub agent: usize,
    pub cell: Hex,
    pub dir: Dir,
    pub target: Hex,
    /// Sample index z; the horizon is `horizon = m − z` periods of length `h`.
    pub z: u32,
    /// Samples per transition, m = T / h.
    pub m: u32,
    pub h: f64,
    pub horizon: usize,
    /// Current (measured) position.
    pub x0: [f64; 2],
    /// Target centre; the error is `e = x − x_des`.
    pub x_des: [f64; 2],
    /// Hexagon side R and inscribed radius r_h.
    pub side: f64,
    pub rh: f64,
    pub corridor: Corridor,
    /// Neighbours' positions held at their last measurement (Remark 4), by slot.
    pub nbr_pos: Vec<[f64; 2]>,
    /// Connectivity constraints, one per neighbour.
    pub links: Vec<Link>,
    pub umax: f64,
    /// Diagonals of Q, R, P.
    pub q: [f64; 2],
    pub r: [f64; 2],
    pub p: [f64; 2],
    /// Terminal radius ε.
    pub eps: f64,
    pub robustness: Robustness,
    /// ρ(s·h), s = 0..=horizon.
    pub rho: Vec<f64>,
    pub rho_c: f64,
    pub solver: SolverOptions,
    pub discretization: Discretization,
    /// Also impose the corridor at the predicted midpoint of every sampling period,
    /// linearized, with an ℓ1-penalized slack (see `docs/rocp.md`).
    pub midpoints: bool,
    /// A back-off added to every state-constraint tightening in the prediction (corridor,
    /// connectivity, terminal), so that the finer integration of the closed loop, which differs
    /// from the prediction by the discretization error, still meets the untightened
    /// constraints, and the excursions between the checked points stay inside. Default `1e-2 · R` (1e-3 · R left the inter-sample bulge of the paper example's strong drift outside the corridor by up to 2e-3 · R).
    pub backoff: f64,
}

fn invalid(msg: String) -> Diagnostic {
    Diagnostic::error("E0530", format!("invalid ROCP instance: {msg}"))
}

impl Problem {
    /// The transition time left, T_z = horizon · h.
    pub fn t_z(&self) -> f64 {
        self.horizon as f64 * self.h
    }

    /// The right-hand side `b − ρ(k) − backoff` of a corridor half-plane at sample offset `k`.
    pub fn corridor_rhs(&self, b: f64, k: usize) -> f64 {
        b - self.rho.get(k).copied().unwrap_or(0.0) - self.backoff
    }

    /// The effective connectivity radius `r − ρ_c − backoff`.
    pub fn link_radius(&self, radius: f64) -> f64 {
        radius - self.rho_c - self.backoff
    }

    /// The effective terminal radius `ε − ρ(T_z) − backoff`.
    pub fn terminal_radius(&self) -> f64 {
        self.eps - self.rho.get(self.horizon).copied().unwrap_or(0.0) - self.backoff
    }

    /// Checks the shape and ranges of the instance (what `build` guarantees).
    #[allow(clippy::result_large_err)]
    pub fn validate(&self) -> Result<(), Diagnostic> {
        let fin2 = |v: [f64; 2]| v[0].is_finite() && v[1].is_finite();
        if self.horizon == 0 {
            return Err(invalid("the horizon is empty (z must be < m)".into()));
        }
        if !(self.h.is_finite() && self.h > 0.0) {
            return Err(invalid(format!(
                "sampling period h = {} is not positive",
                self.h
            )));
        }
        if !fin2(self.x0) || !fin2(self.x_des) {
            return Err(invalid("a position is not finite".into()));
        }
        if !(self.umax.is_finite() && self.umax > 0.0) {
            return Err(invalid(format!("u_max = {} is not positive", self.umax)));
        }
        if !(self.eps.is_finite() && self.eps > 0.0) {
            return Err(invalid(format!(
                "terminal radius ε = {} is not positive",
                self.eps
            )));
        }
        for (name, d, strict) in [
            ("Q", self.q, false),
            ("R", self.r, true),
            ("P", self.p, true),
        ] {
            if !fin2(d) || d.iter().any(|&v| if strict { v <= 0.0 } else { v < 0.0 }) {
                return Err(invalid(format!(
                    "{name} = diag({}, {}) is out of range",
                    d[0], d[1]
                )));
            }
        }
        if self.rho.len() != self.horizon + 1 {
            return Err(invalid(format!(
                "ρ has {} entries, the horizon needs {}",
                self.rho.len(),
                self.horizon + 1
            )));
        }
        if self.rho.iter().any(|r| !r.is_finite() || *r < 0.0)
            || !self.rho_c.is_finite()
            || self.rho_c < 0.0
        {
            return Err(invalid(
                "a tightening radius is negative or not finite".into(),
            ));
        }
        if self.nbr_pos.iter().any(|p| !fin2(*p)) {
            return Err(invalid("a neighbour position is not finite".into()));
        }
        for l in &self.links {
            if l.slot >= self.nbr_pos.len() || !l.radius.is_finite() || l.radius <= 0.0 {
                return Err(invalid(format!(
                    "connectivity link to slot {} is malformed",
                    l.slot
                )));
            }
        }
        for hp in &self.corridor.halfplanes {
            if !fin2(hp.a) || !hp.b.is_finite() {
                return Err(invalid("a corridor half-plane is not finite".into()));
            }
        }
        if !(self.backoff.is_finite() && self.backoff >= 0.0) {
            return Err(invalid(format!("back-off {} is negative", self.backoff)));
        }
        if self.solver.scp_max_iter == 0 || self.solver.max_iter == 0 {
            return Err(invalid("iteration limits must be positive".into()));
        }
        Ok(())
    }

    /// A copy for the sample `z' ≥ z` of the same transition, from the measured state `x`, with
    /// neighbours measured at `nbrs` (the decreasing-horizon policy, eq. 9). ρ keeps its first
    /// `m − z' + 1` entries (ρ is a function of the offset from the current sample).
    pub fn at_sample(&self, z: u32, x: [f64; 2], nbrs: &[[f64; 2]]) -> Option<Problem> {
        if z >= self.m || z < self.z {
            return None;
        }
        let horizon = (self.m - z) as usize;
        let mut p = self.clone();
        p.z = z;
        p.horizon = horizon;
        p.x0 = x;
        if nbrs.len() != p.nbr_pos.len() {
            return None;
        }
        p.nbr_pos = nbrs.to_vec();
        p.rho.truncate(horizon + 1);
        Some(p)
    }
}

/// Builds the ROCP of `agent` for the transition from `cell` in direction `dir`, at sample `z`
/// (horizon m − z), from position `x0`, with the neighbours (in the order of
/// `Agent::neighbours`) at `nbr_pos`.
#[allow(clippy::too_many_arguments, clippy::result_large_err)]
pub fn build(
    model: &Model,
    agent: usize,
    x0: [f64; 2],
    cell: Hex,
    dir: Dir,
    z: u32,
    nbr_pos: &[[f64; 2]],
    tightening: Tightening,
) -> Result<Problem, Diagnostic> {
    let Some(ag) = model.agents.get(agent) else {
        return Err(invalid(format!(
            "agent index {agent} (the model has {} agents)",
            model.agents.len()
        )));
    };
    let grid = &model.grid;
    if !grid.contains(cell) {
        return Err(Diagnostic::error(
            "E0531",
            format!("the source cell {cell} is not a cell of the workspace"),
        )
        .at(model.workspace.bounds_span, "the workspace")
        .with_note(format!("agent `{}`", ag.name)));
    }
    let target = cell.step(dir);
    if !grid.contains(target) {
        return Err(Diagnostic::error(
            "E0531",
            format!(
                "the target cell {target} of the transition {cell} → {} lies outside the workspace",
                dir.name()
            ),
        )
        .at(model.workspace.bounds_span, "the workspace")
        .with_note(format!(
            "agent `{}`: only directions whose neighbouring cell has its centre in W are transitions",
            ag.name
        )));
    }
    let m = model.timing.samples_per_step;
    if z >= m {
        return Err(Diagnostic::error(
            "E0532",
            format!("sample z = {z} leaves no horizon (m = T/h = {m}, z must be below m)"),
        )
        .at(model.timing.sample_span, "the sampling period"));
    }
    if nbr_pos.len() != ag.neighbours.len() {
        return Err(invalid(format!(
            "agent `{}` has {} neighbours, {} positions were given",
            ag.name,
            ag.neighbours.len(),
            nbr_pos.len()
        )));
    }
    let horizon = (m - z) as usize;
    let h = to_f64(&model.timing.sample);
    let (rho, rho_c) = match tightening {
        Tightening::Nominal => (vec![0.0; horizon + 1], 0.0),
        Tightening::Lipschitz { rho, rho_c } => {
            if rho.len() != horizon + 1 {
                return Err(invalid(format!(
                    "ρ has {} entries, the horizon of {horizon} samples needs {}",
                    rho.len(),
                    horizon + 1
                )));
            }
            (rho, rho_c)
        }
    };
    let mut links = Vec::new();
    for (slot, &j) in ag.neighbours.iter().enumerate() {
        let Some(aj) = model.agents.get(j) else {
            return Err(invalid(format!(
                "neighbour index {j} of agent `{}`",
                ag.name
            )));
        };
        links.push(Link {
            slot,
            agent: j,
            radius: ag.sensing.min(aj.sensing),
        });
    }
    let c = &ag.controller;
    let p = Problem {
        agent,
        cell,
        dir,
        target,
        z,
        m,
        h,
        horizon,
        x0,
        x_des: grid.center(target),
        side: grid.side(),
        rh: grid.rh(),
        corridor: grid.corridor(cell, dir),
        nbr_pos: nbr_pos.to_vec(),
        links,
        umax: ag.umax,
        q: c.q.value,
        r: c.r.value,
        p: c.p.value,
        eps: c.terminal.value,
        robustness: c.robustness.value,
        rho,
        rho_c,
        solver: SolverOptions {
            tol_feas: c.solver.tol_feas.value,
            tol_gap: c.solver.tol_gap.value,
            max_iter: c.solver.max_iter.value,
            scp_max_iter: c.solver.scp_max_iter.value,
            scp_tol: c.solver.scp_tol.value,
            method: SocpMethod::default(),
        },
        discretization: Discretization::Rk4 { substeps: 4 },
        midpoints: true,
        backoff: ag.controller.backoff.value,
    };
    p.validate()?;
    Ok(p)
}
