//! Emitting plans: text, JSON ([`PlanReport`], schema in `docs/plan-json.md`) and SVG (a
//! picture like the paper's Fig. 6). Pure functions from values to strings; no I/O.

mod json;
mod svg;
mod text;

pub use json::{
    AgentReport, BlockedTransition, CheckReport, PlanReport, SampleInput, StepReport,
    TrajectoryPoint, ValidationReport, PLAN_SCHEMA,
};
pub use svg::svg;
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
