//! Emitting plans: text, JSON ([`PlanReport`], schema in `docs/plan-json.md`) and SVG (a
//! picture like the paper's Fig. 6, with the order of the steps and an animation; and a
//! picture of what the explanation is about when there is no plan). Pure functions from values to strings; no I/O.

mod canvas;
mod json;
mod svg;
mod svg_no_plan;
mod text;

pub use json::{
    AgentReport, BlockedTransition, CheckReport, ConjunctReport, FocusReport, NeededTransition,
    NeighbourCell, NoPlanReport, PlanReport, ReachableReport, SampleInput, StepReport,
    TrajectoryPoint, ValidationReport, NO_PLAN_SCHEMA, PLAN_SCHEMA,
};
pub use svg::{svg, svg_timed};
pub use svg_no_plan::{svg_no_plan, NoPlanView};
pub use text::text;

/// Formats a float for output: fixed decimals, no `-0`.
pub(crate) fn num(x: f64, decimals: usize) -> String {
    let s = format!("{x:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}
