//! The sampled-data closed loop of one agent over one transition (Sec. IV-A, eq. 9–10):
//! at every sample the decreasing-horizon ROCP is solved from the measured state, the first
//! input is applied, and the true dynamics are integrated with RK4 with the neighbours' given
//! trajectories. Each solve is warm-started from the previous one's inputs shifted by one
//! sample, its final SCP slack weight and its last SOCP's primal-dual point shifted by one
//! period.

use super::discretize::rk4_plain;
use super::problem::Problem;
use super::scp::{solve_warm, Outcome, Solution, Warm};
use crate::dynamics::Coupling;
use crate::geometry::Side;
use serde::Serialize;

/// A smallest margin along the trajectory and where it was attained.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CorridorMargin {
    /// `b − a·x` of the worst half-plane (≥ 0 inside), untightened.
    pub value: f64,
    pub t: f64,
    pub side: Side,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConnectivityMargin {
    /// `r_j − ‖x − x_j‖` (≥ 0 connected), untightened.
    pub value: f64,
    pub t: f64,
    pub slot: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InputMargin {
    /// `u_max − ‖u‖`.
    pub value: f64,
    pub t: f64,
}

/// One ROCP solve of the loop.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SampleSolve {
    pub z: u32,
    pub t: f64,
    pub iterations: u32,
    pub cost: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "end", rename_all = "snake_case")]
pub enum End {
    /// Every sample had a feasible ROCP; the loop ran to t_k + T.
    Completed,
    /// The ROCP at sample `z` (time `t`) was not solved.
    Failed { z: u32, t: f64, outcome: Outcome },
    /// The problem or the neighbour trajectory is malformed.
    BadInput { message: String },
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClosedLoop {
    /// Time since t_k of every integration step, and the state there.
    pub times: Vec<f64>,
    pub states: Vec<[f64; 2]>,
    /// The input applied on each sampling period.
    pub inputs: Vec<[f64; 2]>,
    pub solves: Vec<SampleSolve>,
    pub end: End,
    /// `‖x(t_k + T) − x_des‖ ≤ ε` (untightened) after a completed run.
    pub in_terminal: bool,
    pub terminal_distance: f64,
    pub min_corridor: Option<CorridorMargin>,
    pub min_connectivity: Option<ConnectivityMargin>,
    pub min_input: Option<InputMargin>,
}

impl ClosedLoop {
    /// Completed, in the terminal set, and every margin ≥ −tol.
    pub fn ok(&self, tol: f64) -> bool {
        self.end == End::Completed
            && self.in_terminal
            && self.min_corridor.as_ref().is_none_or(|m| m.value >= -tol)
            && self
                .min_connectivity
                .as_ref()
                .is_none_or(|m| m.value >= -tol)
            && self.min_input.as_ref().is_none_or(|m| m.value >= -tol)
    }
}

/// Runs the closed loop from `p0` (its sample `z`, state `x0`) to the end of the transition.
/// `nbr_traj(t)` gives the neighbours' positions (by slot) at time `t` since t_k; they are
/// measured at each sample for the ROCP and followed exactly by the integration, whose step is
/// `h / max(substeps, 10)`.
pub fn closed_loop(
    p0: &Problem,
    f: &dyn Coupling,
    nbr_traj: &dyn Fn(f64) -> Vec<[f64; 2]>,
    substeps: u32,
) -> ClosedLoop {
    let mut out = ClosedLoop {
        times: vec![],
        states: vec![],
        inputs: vec![],
        solves: vec![],
        end: End::Completed,
        in_terminal: false,
        terminal_distance: f64::NAN,
        min_corridor: None,
        min_connectivity: None,
        min_input: None,
    };
    if let Err(d) = p0.validate() {
        out.end = End::BadInput { message: d.message };
        return out;
    }
    let sub = substeps.max(10);
    let h = p0.h;
    let dt = h / f64::from(sub);
    let mut x = p0.x0;
    let mut t = f64::from(p0.z) * h;
    // The previous solution (inputs, predicted states) and its SCP's final slack weight.
    let mut prev: Option<Solution> = None;
    let mut next = super::scp::Next::default();
    let record = |out: &mut ClosedLoop, t: f64, x: [f64; 2], nbrs: &[[f64; 2]]| {
        out.times.push(t);
        out.states.push(x);
        let (m, side) = p0.corridor.margin(x);
        if out.min_corridor.as_ref().is_none_or(|c| m < c.value) {
            out.min_corridor = Some(CorridorMargin { value: m, t, side });
        }
        for l in &p0.links {
            if let Some(xj) = nbrs.get(l.slot) {
                let v = l.radius - (x[0] - xj[0]).hypot(x[1] - xj[1]);
                if out.min_connectivity.as_ref().is_none_or(|c| v < c.value) {
                    out.min_connectivity = Some(ConnectivityMargin {
                        value: v,
                        t,
                        slot: l.slot,
                    });
                }
            }
        }
    };
    let n0 = nbr_traj(t);
    if n0.len() != p0.nbr_pos.len() {
        out.end = End::BadInput {
            message: format!(
                "the neighbour trajectory gives {} positions, the problem has {} neighbours",
                n0.len(),
                p0.nbr_pos.len()
            ),
        };
        return out;
    }
    record(&mut out, t, x, &n0);
    for z in p0.z..p0.m {
        let nbrs = nbr_traj(t);
        let Some(p) = p0.at_sample(z, x, &nbrs) else {
            out.end = End::BadInput {
                message: format!("no problem at sample {z}"),
            };
            return out;
        };
        let (o, after) = solve_warm(
            &p,
            f,
            prev.as_ref().map(|s| Warm {
                inputs: s.inputs.get(1..).unwrap_or(&[]),
                states: s.states.get(2..),
                lambda: next.lambda,
                real_time: true,
                carry: next.carry.as_ref(),
            }),
        );
        next = after;
        let Outcome::Feasible(s) = o else {
            out.end = End::Failed { z, t, outcome: o };
            return out;
        };
        out.solves.push(SampleSolve {
            z,
            t,
            iterations: s.iterations,
            cost: s.cost,
        });
        let u = s.inputs.first().copied().unwrap_or([0.0; 2]);
        out.inputs.push(u);
        let mi = p0.umax - u[0].hypot(u[1]);
        if out.min_input.as_ref().is_none_or(|c| mi < c.value) {
            out.min_input = Some(InputMargin { value: mi, t });
        }
        prev = Some(s);
        for _ in 0..sub {
            x = rk4_plain(f, nbr_traj, t, x, u, dt);
            t += dt;
            let n = nbr_traj(t);
            record(&mut out, t, x, &n);
        }
    }
    out.terminal_distance = (x[0] - p0.x_des[0]).hypot(x[1] - p0.x_des[1]);
    out.in_terminal = out.terminal_distance <= p0.eps;
    out
}
