//! The typed model: the output of `check` and the input of every later stage.
//!
//! Everything here has been validated: numbers are in range, names are resolved, the dynamics
//! have the form `f(x, x̄) + u` with `f` given by [`DynExpr`], each task mentions only its
//! agent's propositions. Spans are kept so that later stages can point at the text.

use crate::geometry::{Grid, Hex};
use crate::mitl::formula::Formula;
use crate::rational::Q;
use crate::span::Span;
use serde::Serialize;

#[derive(Clone, Debug)]
pub struct Model {
    pub workspace: Workspace,
    pub timing: Timing,
    /// The hexagonal partition of the workspace.
    pub grid: Grid,
    pub agents: Vec<Agent>,
    pub limits: Limits,
}

#[derive(Clone, Debug)]
pub struct Workspace {
    /// `[xmin, xmax]`, `[ymin, ymax]`.
    pub x: [f64; 2],
    pub y: [f64; 2],
    /// Hexagon side `R`.
    pub hex_side: f64,
    pub bounds_span: Span,
    pub hex_side_span: Span,
}

#[derive(Clone, Debug)]
pub struct Timing {
    /// Transition time `T` (exact).
    pub step: Q,
    /// Sampling period `h` (exact).
    pub sample: Q,
    /// `m = T / h`, a positive integer.
    pub samples_per_step: u32,
    pub step_span: Span,
    pub sample_span: Span,
}

#[derive(Clone, Debug)]
pub struct Agent {
    pub name: String,
    pub name_span: Span,
    pub start: [f64; 2],
    pub start_span: Span,
    /// The cell that contains the start position.
    pub start_cell: Hex,
    pub sensing: f64,
    pub sensing_span: Span,
    pub umax: f64,
    pub umax_span: Span,
    /// The agent's propositions Σ_i, in declaration order.
    pub props: Vec<Proposition>,
    /// Indices into `Model::agents` of 𝒩_i, ascending. The order of `DynExpr::Neighbour` slots.
    pub neighbours: Vec<usize>,
    pub dynamics: Dynamics,
    pub task: Option<Task>,
    pub controller: Controller,
}

#[derive(Clone, Debug)]
pub struct Proposition {
    pub name: String,
    pub span: Span,
    /// Cells of the grid it labels, sorted, deduplicated, all in the grid.
    pub cells: Vec<Hex>,
}

#[derive(Clone, Debug)]
pub struct Task {
    pub formula: Formula,
    pub span: Span,
}

#[derive(Clone, Debug)]
pub struct Dynamics {
    /// The coupling term `f_i(x_i, x̄_i)`, of type `Vec2`.
    pub coupling: DynExpr,
    /// The span of the whole `dynamics = ...` right-hand side.
    pub span: Span,
}

/// Robustness mode of the ROCP (docs/semantics.md §6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Robustness {
    Nominal,
    Lipschitz,
}

/// A setting's value with the span that set it (`None` for a built-in default).
#[derive(Clone, Debug, PartialEq)]
pub struct Setting<T> {
    pub value: T,
    pub span: Option<Span>,
}

/// ROCP settings, the spec's defaults with the agent's overrides applied.
#[derive(Clone, Debug)]
pub struct Controller {
    /// Diagonals of Q ⪰ 0, R ≻ 0, P ≻ 0.
    pub q: Setting<[f64; 2]>,
    pub r: Setting<[f64; 2]>,
    pub p: Setting<[f64; 2]>,
    /// Terminal radius ε, 0 < ε < r_h.
    pub terminal: Setting<f64>,
    /// Constraint back-off δ ≥ 0 (a length, < ε): every state constraint of the ROCP's
    /// prediction (corridor, connectivity, terminal ball) is tightened by δ, so that the true
    /// closed loop, disturbed by the neighbours' motion and the inter-sample excursions, still
    /// meets the untightened constraints. Default 1e-2 · R.
    pub backoff: Setting<f64>,
    pub robustness: Setting<Robustness>,
    pub solver: SolverSettings,
}

#[derive(Clone, Debug)]
pub struct SolverSettings {
    /// Feasibility and gap tolerances of each SOCP (the structured method's and clarabel's).
    pub tol_feas: Setting<f64>,
    pub tol_gap: Setting<f64>,
    /// Interior-point iterations per SOCP (the structured method stops at 50; then clarabel).
    pub max_iter: Setting<u32>,
    /// SCP outer iterations.
    pub scp_max_iter: Setting<u32>,
    /// SCP convergence tolerance on the step (∞-norm of the input change).
    pub scp_tol: Setting<f64>,
}

/// Explicit limits (search, formula, automaton). Each hit is reported as a limit.
#[derive(Clone, Debug)]
pub struct Limits {
    pub max_states: Setting<u64>,
    pub max_seconds: Setting<f64>,
    pub max_validation_retries: Setting<u32>,
    pub max_formula_size: Setting<u32>,
    pub max_tba_locations: Setting<u32>,
    pub max_cells: Setting<u64>,
    /// Memory budget in bytes for the sizes estimated before allocating (the grid, the
    /// neighbour lists, the samples of the ROCPs and of validation; the search's states).
    pub max_memory: Setting<u64>,
}

/// Bytes per cell of the grid (`Grid`: the cell list and its index, with the index's growth),
/// an upper estimate: 1.54·10⁶ cells peak at 99 MB RSS for the whole check (docs/PERFORMANCE.md).
pub const GRID_BYTES_PER_CELL: u64 = 64;

/// Bytes per sample of one ROCP's horizon (SOCP data, the solver's factorization, the SCP
/// iterates), an upper estimate measured with `mitlc lower` (docs/PERFORMANCE.md).
pub const ROCP_BYTES_PER_SAMPLE: u64 = 24_576;

/// Bytes per agent and integration sub-step of a validation trajectory (position and time),
/// with validation's 10 sub-steps per sample.
pub const TRAJECTORY_BYTES_PER_SUBSTEP: u64 = 24;

/// Validation's integration sub-steps per sample (the minimum `validate` uses).
pub const SUBSTEPS_PER_SAMPLE: u64 = 10;

impl Model {
    /// The start positions of agent `i`'s neighbours, in the order of `Agent::neighbours` (the
    /// neighbour slots; NaN for an index outside the model, which a checked model never has;
    /// none for an agent outside it).
    pub fn neighbour_starts(&self, i: usize) -> Vec<[f64; 2]> {
        self.agents.get(i).map_or_else(Vec::new, |a| {
            a.neighbours
                .iter()
                .map(|&j| self.agents.get(j).map_or([f64::NAN; 2], |b| b.start))
                .collect()
        })
    }

    /// Estimated bytes of the validation trajectories of all agents over `steps` transitions
    /// (saturating). Validation should compare it with `limits.max_memory` before simulating.
    pub fn trajectory_bytes(&self, steps: u64) -> u64 {
        trajectory_bytes(
            u64::from(self.timing.samples_per_step),
            self.agents.len() as u64,
            steps,
        )
    }
}

/// Bytes of `agents` trajectories of `steps` transitions of `samples` samples each.
pub fn trajectory_bytes(samples: u64, agents: u64, steps: u64) -> u64 {
    samples
        .saturating_mul(SUBSTEPS_PER_SAMPLE)
        .saturating_mul(TRAJECTORY_BYTES_PER_SUBSTEP)
        .saturating_mul(agents)
        .saturating_mul(steps)
}

/// Bytes as text with a binary unit (`1.5 GiB`), for diagnostics.
pub fn show_bytes(b: u64) -> String {
    const UNITS: [&str; 6] = ["bytes", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} bytes")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

/// The static type of a dynamics expression.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Ty {
    Scalar,
    Vec2,
}

/// Componentwise elementary functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Func {
    Sin,
    Cos,
    Tan,
    Exp,
    Log,
    Sqrt,
    Tanh,
    Abs,
}

impl Func {
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Exp => "exp",
            Func::Log => "log",
            Func::Sqrt => "sqrt",
            Func::Tanh => "tanh",
            Func::Abs => "abs",
        }
    }
}

/// A typed dynamics expression. Every node carries its type; the checker guarantees:
/// - `Add`/`Sub`: both operands of the same type;
/// - `Mul`: any combination, a scalar broadcasts, `Vec2 * Vec2` is componentwise;
/// - `Div`: `Vec2 / Vec2` componentwise, `Vec2 / Scalar`, `Scalar / Scalar` (not `Scalar / Vec2`);
/// - `Pow`: integer exponent, componentwise on a `Vec2`;
/// - `Func`: componentwise, same type as its argument;
/// - `Norm`: `Vec2 -> Scalar`; `Dot`: `Vec2 × Vec2 -> Scalar`; `Comp`: `Vec2 -> Scalar`;
/// - `Vec`: two scalars to a `Vec2`.
#[derive(Clone, Debug, PartialEq)]
pub struct DynExpr {
    pub kind: DynKind,
    pub ty: Ty,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum DynKind {
    /// A scalar constant (already evaluated).
    Const(f64),
    /// The agent's own position `x_i`.
    SelfPos,
    /// The position of neighbour `slot`, an index into `Agent::neighbours`.
    Neighbour(usize),
    Vec(Box<DynExpr>, Box<DynExpr>),
    /// Component 0 (x) or 1 (y).
    Comp(Box<DynExpr>, u8),
    Neg(Box<DynExpr>),
    Add(Box<DynExpr>, Box<DynExpr>),
    Sub(Box<DynExpr>, Box<DynExpr>),
    Mul(Box<DynExpr>, Box<DynExpr>),
    Div(Box<DynExpr>, Box<DynExpr>),
    Pow(Box<DynExpr>, i32),
    Func(Func, Box<DynExpr>),
    Norm(Box<DynExpr>),
    Dot(Box<DynExpr>, Box<DynExpr>),
}

impl DynExpr {
    /// The expression as text in the spec's syntax, fully parenthesized, neighbour slot `k`
    /// written `names[k]` (or `nbr{k}` when no name is given). Reads back to the same value.
    pub fn to_text(&self, names: &[&str]) -> String {
        let t = |e: &DynExpr| e.to_text(names);
        match &self.kind {
            DynKind::Const(c) => {
                if *c < 0.0 {
                    format!("({c:?})")
                } else {
                    format!("{c:?}")
                }
            }
            DynKind::SelfPos => "x".into(),
            DynKind::Neighbour(k) => names
                .get(*k)
                .map(|s| s.to_string())
                .unwrap_or_else(|| format!("nbr{k}")),
            DynKind::Vec(a, b) => format!("({}, {})", t(a), t(b)),
            DynKind::Comp(a, c) => format!("{}.{}", t(a), if *c == 0 { "x" } else { "y" }),
            DynKind::Neg(a) => format!("(-{})", t(a)),
            DynKind::Add(a, b) => format!("({} + {})", t(a), t(b)),
            DynKind::Sub(a, b) => format!("({} - {})", t(a), t(b)),
            DynKind::Mul(a, b) => format!("({} * {})", t(a), t(b)),
            DynKind::Div(a, b) => format!("({} / {})", t(a), t(b)),
            DynKind::Pow(a, n) => format!("({}^{n})", t(a)),
            DynKind::Func(f, a) => format!("{}({})", f.name(), t(a)),
            DynKind::Norm(a) => format!("norm({})", t(a)),
            DynKind::Dot(a, b) => format!("dot({}, {})", t(a), t(b)),
        }
    }
}
