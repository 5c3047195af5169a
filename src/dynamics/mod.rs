//! Dynamics: evaluation, forward-mode automatic differentiation and sound interval bounds of
//! the coupling terms `f_i(x_i, x̄_i)` (docs/semantics.md §5). See `docs/dynamics.md`.
//!
//! - [`tape`]: [`Compiled`], the flat tape, values and Jacobians (`f64`, intervals);
//! - [`num`]: the number types of the tape, forward-mode [`Dual`] numbers;
//! - [`interval`]: outward-rounded [`Interval`] arithmetic;
//! - [`bounds`](mod@bounds): M, L, L̄ over a domain, the transition domains, Lemma 2's ρ, ρ_c;
//! - [`robust`]: explaining the `lipschitz` tightening (E0504);
//! - [`affine`]: exact affine closed forms;
//! - [`integrate`]: RK4 for the team and for one agent;
//! - [`build`]: constructors of typed expressions.

/// An evaluable coupling term `f(x, x̄)`, the interface the ROCP and the simulation use.
/// `nbrs[k]` is the position of neighbour slot `k` (the order of `Agent::neighbours`).
pub trait Coupling: Send + Sync {
    fn eval(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> [f64; 2];
    /// `∂f/∂x` as rows: `jac[r][c] = ∂f_r/∂x_c`.
    fn jacobian_x(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> [[f64; 2]; 2];
    /// `f` and `∂f/∂x` together (the RK4 sensitivities need both at every stage); an
    /// implementation may compute them in one pass.
    fn eval_jacobian_x(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> ([f64; 2], [[f64; 2]; 2]) {
        (self.eval(x, nbrs), self.jacobian_x(x, nbrs))
    }
}

pub mod affine;
pub mod bounds;
pub mod build;
pub mod integrate;
pub mod interval;
pub mod num;
pub mod robust;
pub mod tape;

pub use affine::{affine_form, is_affine, AffineForm};
pub use bounds::{
    bounds, bounds_with, local_domains, rho, rho_connectivity, Bounds, BoundsError, BoundsOptions,
    Boxd,
};
pub use integrate::{rk4_single, rk4_single_const, rk4_team};
pub use interval::Interval;
pub use num::Dual;
pub use robust::{tightening_diagnostic, RhoParams};
pub use tape::{all_finite, jac_finite, CompileError, Compiled, IntervalJacobians, Trouble};
