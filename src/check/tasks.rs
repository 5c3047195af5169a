//! The MITL part of checking: each task is lowered to its TBA and checked for emptiness
//! (`mitl::check_task`), so that `mitlc check` reports a task no timed word satisfies, and a
//! task too large for the limits, pointing at the formula.

use crate::diag::Diagnostic;
use crate::mitl::{self, TbaLimits};
use crate::model::Model;

/// The diagnostics of every agent's task (errors for empty automata and exceeded limits,
/// warnings where the check is inconclusive), in agent order.
pub fn check_tasks(model: &Model) -> Vec<Diagnostic> {
    let limits = TbaLimits {
        max_locations: model.limits.max_tba_locations.value,
        max_formula_size: model.limits.max_formula_size.value,
    };
    let mut out = Vec::new();
    for ag in &model.agents {
        if let Some(task) = &ag.task {
            let props: Vec<String> = ag.props.iter().map(|p| p.name.clone()).collect();
            out.extend(mitl::check_task(
                &task.formula,
                &props,
                &model.timing.step,
                &limits,
            ));
        }
    }
    out
}
