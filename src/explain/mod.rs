//! Why there is no plan (SEMANTICS §10): the explanation stage.
//!
//! Input: the checked [`Model`] and the [`SynthResult`] of a run that found no plan. Output:
//! diagnostics in terms of the user's spec, from the cheapest test to the dearest, stopping at
//! the first that explains:
//!
//! 1. a task unsatisfiable in itself (its TBA is empty) is reported by `check::check_tasks`
//!    (E0410) before synthesis starts;
//! 2. a task unsatisfiable on the geometry alone ([`geometry`], E0605 with numbers);
//! 3. the dynamics block it: the blocked transitions that were needed, each with its binding
//!    constraint;
//! 4. the coupling blocks it: each task is feasible alone, not together;
//! 5. for a conjunction, a minimal infeasible subset of its conjuncts.

pub mod geometry;

use crate::diag::Diagnostic;
use crate::model::Model;
use crate::search::{NoPlanReason, SearchOutcome};
use crate::synth::SynthResult;

/// The diagnostics that explain `outcome` (a `NoPlan` of `res`).
pub fn no_plan(model: &Model, outcome: &SearchOutcome, _res: &SynthResult) -> Vec<Diagnostic> {
    let Some(mut d) = outcome.diagnostic(model) else {
        return vec![Diagnostic::error(
            "E0600",
            "internal: no plan and no reason",
        )];
    };
    if let SearchOutcome::NoPlan {
        reason: NoPlanReason::GeometryAlone { agent } | NoPlanReason::NoInitialState { agent },
        ..
    } = outcome
    {
        if let Some(t) = model.agents.get(*agent).and_then(|a| a.task.as_ref()) {
            d = geometry::explain(model, *agent, &t.formula, d);
        }
    }
    vec![d]
}
