//! The robust optimal control problem of Sec. IV-A (eq. 8), solved by sequential convex
//! programming: SOCP subproblems solved by a Riccati-structured interior-point method, with
//! clarabel for every one it does not solve (docs/semantics.md §6). See `docs/rocp.md`.
//!
//! - [`problem`]: one instance ([`Problem`]) and its builder from the model ([`build`]);
//! - [`discretize`]: RK4 with sensitivities, exact discretization of affine dynamics;
//! - [`hessian`]: second-order information for the subproblem (SQP);
//! - [`ipm`]: the structured interior-point method of the subproblems;
//! - [`socp`]: the convex subproblem with a fixed sparsity pattern;
//! - [`scp`]: the SCP loop ([`solve`]), its [`Outcome`] and the binding constraint;
//! - [`closed_loop`]: the sampled-data NMPC of one agent ([`closed_loop()`]);
//! - [`report`]: text report, JSON export, diagnostics.

pub mod closed_loop;
pub mod discretize;
pub mod hessian;
pub mod ipm;
pub mod problem;
pub mod report;
pub mod scp;
pub mod socp;

pub use closed_loop::{closed_loop, ClosedLoop};
pub use discretize::Discretization;
pub use problem::{build, Link, Problem, SocpMethod, SolverOptions, Tightening};
pub use report::{explain_infeasible, instance_json, report_text};
pub use scp::{
    decide, presolve, solve, solve_warm, with_deadline, Binding, Decision, Evidence, Infeasibility,
    Next, Outcome, Solution, Tightened, Warm,
};
pub use socp::Carry;
