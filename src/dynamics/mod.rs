//! Dynamics: evaluation, forward-mode automatic differentiation and sound interval bounds of
//! the coupling terms `f_i(x_i, x̄_i)` (SEMANTICS §5).

/// An evaluable coupling term `f(x, x̄)`, the interface the ROCP and the simulation use.
/// `nbrs[k]` is the position of neighbour slot `k` (the order of `Agent::neighbours`).
pub trait Coupling: Send + Sync {
    fn eval(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> [f64; 2];
    /// `∂f/∂x` as rows: `jac[r][c] = ∂f_r/∂x_c`.
    fn jacobian_x(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> [[f64; 2]; 2];
}
