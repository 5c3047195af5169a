//! The diagnostic of a search outcome without a plan (E0603–E0607).

use super::types::{Limit, NoPlanReason, SearchOutcome};
use crate::diag::Diagnostic;
use crate::model::Model;

impl SearchOutcome {
    /// The diagnostic for an outcome without a plan (`None` for a plan).
    pub fn diagnostic(&self, model: &Model) -> Option<Diagnostic> {
        match self {
            SearchOutcome::Plan(_) => None,
            SearchOutcome::LimitReached { which, explored } => {
                Some(limit_reached(model, *which, *explored))
            }
            SearchOutcome::NoPlan { explored, reason } => Some(match reason {
                NoPlanReason::StartOutside { agent } => {
                    let ag = &model.agents[*agent];
                    Diagnostic::error(
                        "E0604",
                        format!(
                            "the start of agent `{}` lies in no cell of the workspace",
                            ag.name
                        ),
                    )
                    .at(ag.start_span, "this start position")
                }
                NoPlanReason::NoInitialState { agent } | NoPlanReason::GeometryAlone { agent } => {
                    geometry_alone(model, *agent, reason, *explored)
                }
                NoPlanReason::Exhausted {
                    agents,
                    solver_failures,
                    states,
                } => exhausted(model, agents, *solver_failures, *states),
            }),
        }
    }
}

/// A search limit reached before a plan was found (E0603).
fn limit_reached(model: &Model, which: Limit, explored: u64) -> Diagnostic {
    let (what, setting, value) = match which {
        Limit::States => (
            "state",
            &model.limits.max_states.span,
            model.limits.max_states.value.to_string(),
        ),
        Limit::Seconds => (
            "time",
            &model.limits.max_seconds.span,
            format!("{} s", model.limits.max_seconds.value),
        ),
        Limit::Memory => (
            "memory",
            &model.limits.max_memory.span,
            format!(
                "{} of estimated search memory (states and kept transitions)",
                bytes_text(model.limits.max_memory.value)
            ),
        ),
    };
    let d = Diagnostic::error(
        "E0603",
        format!("search {what} limit reached before a plan was found"),
    )
    .with_note(format!(
        "{explored} product states explored; the limit is {value}"
    ))
    .with_note("this is not a proof that no plan exists")
    .with_help(match which {
        Limit::States => "raise `max_states` in the `limits` block",
        Limit::Seconds => "raise `max_seconds` in the `limits` block",
        Limit::Memory => "raise `max_memory` in the `limits` block",
    });
    match setting {
        Some(sp) => d.at(*sp, "this limit"),
        None => d,
    }
}

/// The task of `agent` cannot be met even with every move possible (E0605).
fn geometry_alone(model: &Model, agent: usize, reason: &NoPlanReason, explored: u64) -> Diagnostic {
    let ag = &model.agents[agent];
    let mut d = Diagnostic::error(
        "E0605",
        format!(
            "the task of agent `{}` cannot be met even if every move between adjacent cells were possible",
            ag.name
        ),
    );
    d = match &ag.task {
        Some(t) => d.at(t.span, "this task"),
        None => d.at(ag.name_span, "this agent"),
    };
    if matches!(reason, NoPlanReason::NoInitialState { .. }) {
        d = d.with_note(format!(
            "the task's automaton rejects the start cell {} already",
            ag.start_cell
        ));
    }
    d = d.with_label(ag.start_span, "starting here");
    d.with_note(format!("{explored} product states explored"))
}

/// No run of the abstraction satisfies the tasks of `agents` (E0606), or none was found with
/// transitions left undecided by solver failures (E0607).
fn exhausted(model: &Model, agents: &[usize], solver_failures: u64, states: u64) -> Diagnostic {
    let name = |g: usize| {
        model
            .agents
            .get(g)
            .map(|a| a.name.clone())
            .unwrap_or_else(|| format!("#{g}"))
    };
    let names = agents
        .iter()
        .map(|&g| format!("`{}`", name(g)))
        .collect::<Vec<_>>()
        .join(", ");
    let first = &model.agents[agents[0]];
    let mut d = if solver_failures > 0 {
        Diagnostic::error(
            "E0607",
            format!(
                "no plan found for {names}, but {solver_failures} transitions could not be decided because the solver failed"
            ),
        )
        .with_note("a solver failure is not infeasibility: the plan may exist")
        .with_help("adjust the solver settings (`max_iter`, `tol_feas`, `scp_max_iter`) in the `controller` block")
    } else {
        Diagnostic::error(
            "E0606",
            format!("no run of the abstraction satisfies the tasks of {names}"),
        )
    };
    d = match &first.task {
        Some(t) => d.at(t.span, "this task"),
        None => d.at(first.name_span, "this agent"),
    };
    for &g in agents.iter().skip(1) {
        let ag = &model.agents[g];
        if let Some(t) = &ag.task {
            d = d.with_label(t.span, "planned jointly with this task");
        }
    }
    d.with_note(exhausted_note(states))
}

/// `n` bytes, in MiB or GiB when it is a whole number of them.
fn bytes_text(n: u64) -> String {
    match n {
        n if n >= 1 << 30 && n % (1 << 30) == 0 => format!("{} GiB", n >> 30),
        n if n >= 1 << 20 && n % (1 << 20) == 0 => format!("{} MiB", n >> 20),
        n => format!("{n} bytes"),
    }
}

/// The note of an exhausted search: how many distinct joint states its complete pass held.
pub fn exhausted_note(states: u64) -> String {
    match states {
        1 => "the one joint product state that can lie on an accepting run was explored".into(),
        n => format!("all {n} joint product states that can lie on an accepting run were explored"),
    }
}
