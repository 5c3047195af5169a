//! Why there is no plan (docs/semantics.md §10): the explanation stage.
//!
//! Input: the checked [`Model`] and the [`SynthResult`] of a run that found no plan. Output:
//! diagnostics in terms of the user's spec, from the cheapest test to the dearest, stopping at
//! the first that explains:
//!
//! 1. a task unsatisfiable in itself (its TBA is empty) is reported by `check::check_tasks`
//!    (E0410) before synthesis starts;
//! 2. a task unsatisfiable on the geometry alone ([`geometry`], E0605 with numbers);
//! 3. the dynamics block it ([`dynamics`], E0608): the blocked transitions that were needed,
//!    each with its binding constraint (E0540–E0544);
//! 4. the coupling blocks it ([`coupling`], E0609): each task is feasible alone, not together;
//! 5. for a conjunction, a minimal infeasible subset of its conjuncts ([`conjuncts`], E0610),
//!    with classes 2 to 4.
//!
//! Every test the explanation makes is a real search (and, for classes 3 to 5, real ROCPs,
//! memoized with the ones synthesis decided). The number of tests is bounded by
//! [`MAX_TESTS`]; an explanation cut short says so and names the limit.

pub mod conjuncts;
pub mod coupling;
pub mod dynamics;
pub mod explainer;
pub mod geometry;

pub use explainer::{Explainer, Level, MAX_TESTS};

use crate::abstraction::TransitionKey;
use crate::diag::Diagnostic;
use crate::model::Model;
use crate::progress::{Progress, Silent, Stage};
use crate::search::{NoPlanReason, SearchOutcome};
use crate::synth::SynthResult;
use conjuncts::Stopped;
use explainer::subset_diagnostic;
use serde::Serialize;

/// What an explanation is about, for a picture of it (`emit::svg_no_plan`): the agents, the
/// cells that matter and, on the geometry, the cells the agent can occupy at the step that
/// decides. Data the explanation computed, not a second analysis.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Focus {
    /// The agents without a run (the component the explanation is about).
    pub agents: Vec<usize>,
    /// E0605: the failing conjunct, its cells and the cells reachable at its deadline.
    pub geometry: Option<geometry::Spot>,
    /// E0608: the blocked transitions found needed (agent, cell, direction, context).
    pub blocked: Vec<TransitionKey>,
}

impl Focus {
    /// The picture's data (`emit::svg_no_plan`), with `caption` as its headline.
    pub fn view(&self, caption: String) -> crate::emit::NoPlanView {
        crate::emit::NoPlanView {
            caption,
            agents: self.agents.clone(),
            conjunct: self
                .geometry
                .as_ref()
                .map(|s| (s.conjunct.clone(), s.cells.clone())),
            reachable: self
                .geometry
                .as_ref()
                .map(|s| (s.step, s.time.clone(), s.reachable.clone())),
            blocked: self
                .blocked
                .iter()
                .map(|k| (k.agent, k.cell, k.dir))
                .collect(),
        }
    }

    /// The JSON form (`mitlc synth --format json` without a plan, docs/plan-json.md): agents by
    /// name, cells as `[q, r]`, in the order the explanation found them (the blocked
    /// transitions sorted by key).
    pub fn report(&self, model: &Model) -> crate::emit::FocusReport {
        use crate::emit::ReachableReport;
        use crate::emit::{ConjunctReport, FocusReport, NeededTransition, NeighbourCell};
        let name = |g: usize| {
            model
                .agents
                .get(g)
                .map(|a| a.name.clone())
                .unwrap_or_else(|| "?".into())
        };
        let qr = |h: &crate::geometry::Hex| [h.q, h.r];
        let needed = |k: &TransitionKey| {
            let nbrs = model
                .agents
                .get(k.agent)
                .map(|a| a.neighbours.as_slice())
                .unwrap_or_default();
            NeededTransition {
                agent: name(k.agent),
                cell: qr(&k.cell),
                dir: k.dir.name(),
                context: nbrs
                    .iter()
                    .zip(&k.context)
                    .map(|(&j, c)| NeighbourCell {
                        agent: name(j),
                        cell: qr(c),
                    })
                    .collect(),
                initial: k.initial,
            }
        };
        FocusReport {
            agents: self.agents.iter().map(|&g| name(g)).collect(),
            conjunct: self.geometry.as_ref().map(|s| ConjunctReport {
                text: s.conjunct.clone(),
                cells: s.cells.iter().map(qr).collect(),
            }),
            reachable: self.geometry.as_ref().map(|s| ReachableReport {
                step: s.step,
                time: s.time.clone(),
                cells: s.reachable.iter().map(qr).collect(),
            }),
            blocked: self.blocked.iter().map(needed).collect(),
        }
    }
}

/// An explanation: its diagnostics, and what they are about.
#[derive(Clone, Debug)]
pub struct Explanation {
    pub diagnostics: Vec<Diagnostic>,
    pub focus: Focus,
}

/// Class 1 with class 5: for each task reported unsatisfiable in itself (E0410, its automaton
/// is empty) that is a conjunction, a minimal subset of its conjuncts that is already
/// unsatisfiable (E0610), found by deletion with the same emptiness check.
pub fn unsatisfiable_tasks(model: &Model, diagnostics: &[Diagnostic]) -> Vec<Diagnostic> {
    unsatisfiable_tasks_within(model, diagnostics, &crate::mitl::Budget::default())
}

/// [`unsatisfiable_tasks`], each emptiness check within `budget` (the run's time and memory);
/// a deletion cut short by it reports the set it has, marked as not shown minimal.
pub fn unsatisfiable_tasks_within(
    model: &Model,
    diagnostics: &[Diagnostic],
    budget: &crate::mitl::Budget,
) -> Vec<Diagnostic> {
    let limits = crate::mitl::TbaLimits {
        max_locations: model.limits.max_tba_locations.value,
        max_formula_size: model.limits.max_formula_size.value,
    };
    let mut out = Vec::new();
    for (g, ag) in model.agents.iter().enumerate() {
        let Some(t) = &ag.task else { continue };
        let reported = diagnostics.iter().any(|d| {
            d.code == "E0410" && d.primary.as_ref().map(|l| l.span) == Some(t.formula.span)
        });
        if !reported {
            continue;
        }
        let all = conjuncts::of_agents(model, &[g]);
        if all.len() < 2 {
            continue;
        }
        let props: Vec<String> = ag.props.iter().map(|p| p.name.clone()).collect();
        let mut tests = 0u32;
        let result = conjuncts::minimal_infeasible_subset(all.len(), |s| {
            tests += 1;
            if tests > MAX_TESTS {
                return Err(Stopped(format!(
                    "the explanation's budget of {MAX_TESTS} feasibility tests"
                )));
            }
            let tasks = conjuncts::tasks(model, &all, s);
            match tasks.get(g).and_then(|x| x.as_ref()) {
                None => Ok(false),
                Some(f) => {
                    let step = &model.timing.step;
                    let d = crate::mitl::check_task_within(f, &props, step, &limits, budget);
                    if d.iter().any(|x| x.code == "E0410") {
                        Ok(true)
                    } else if d
                        .iter()
                        .any(|x| x.code == "W0401" || x.severity == crate::diag::Severity::Error)
                    {
                        Err(Stopped(
                            d.first().map(|x| x.message.clone()).unwrap_or_default(),
                        ))
                    } else {
                        Ok(false)
                    }
                }
            }
        });
        out.push(match result {
            Ok(keep) => subset_diagnostic(model, &all, &keep, Level::Itself, None),
            Err(p) => subset_diagnostic(model, &all, &p.keep, Level::Itself, Some(&p.why)),
        });
    }
    out
}

/// The diagnostics that explain `outcome` (a `NoPlan` of `res`).
pub fn no_plan(model: &Model, outcome: &SearchOutcome, res: &SynthResult) -> Vec<Diagnostic> {
    explain_no_plan(model, outcome, res).diagnostics
}

/// The explanation of `outcome` (a `NoPlan` of `res`): its diagnostics and its [`Focus`].
pub fn explain_no_plan(model: &Model, outcome: &SearchOutcome, res: &SynthResult) -> Explanation {
    explain_no_plan_observed(model, outcome, res, &Silent)
}

/// [`explain_no_plan`], reporting the stage and the ROCPs its tests decide to `progress`.
pub fn explain_no_plan_observed(
    model: &Model,
    outcome: &SearchOutcome,
    res: &SynthResult,
    progress: &dyn Progress,
) -> Explanation {
    progress.stage(Stage::Explanation);
    let mut focus = Focus::default();
    let diagnostics = explain_into(model, outcome, res, &mut focus, progress);
    Explanation { diagnostics, focus }
}

fn explain_into(
    model: &Model,
    outcome: &SearchOutcome,
    res: &SynthResult,
    focus: &mut Focus,
    progress: &dyn Progress,
) -> Vec<Diagnostic> {
    let Some(base) = outcome.diagnostic(model) else {
        return vec![Diagnostic::error(
            "E0600",
            "internal: no plan and no reason",
        )];
    };
    let SearchOutcome::NoPlan { reason, .. } = outcome else {
        return vec![base];
    };
    focus.agents = match reason {
        NoPlanReason::StartOutside { agent }
        | NoPlanReason::GeometryAlone { agent }
        | NoPlanReason::NoInitialState { agent } => vec![*agent],
        NoPlanReason::Exhausted { agents, .. } => agents.clone(),
    };
    let Some(mut ex) = Explainer::new(model, res) else {
        return vec![base];
    };
    ex.progress = progress;
    match reason {
        NoPlanReason::StartOutside { .. } => vec![base],
        NoPlanReason::GeometryAlone { agent } | NoPlanReason::NoInitialState { agent } => {
            ex.component = vec![*agent];
            let mut out = Vec::new();
            match model.agents.get(*agent).and_then(|a| a.task.as_ref()) {
                Some(t) => {
                    let (d, spot) = geometry::explain_with_spot(model, *agent, &t.formula, base);
                    out.push(d);
                    focus.geometry = spot;
                    let all = conjuncts::of_agents(model, &[*agent]);
                    out.extend(ex.minimal_subset(&all, Level::Geometry));
                }
                None => out.push(base),
            }
            out
        }
        NoPlanReason::Exhausted {
            agents,
            solver_failures,
            states,
        } => {
            if *solver_failures > 0 {
                return vec![dynamics::solver_failures(&ex, agents, base)];
            }
            let out = coupling::explain(&mut ex, agents, base, *states);
            focus.blocked = std::mem::take(&mut ex.needed);
            focus.blocked.sort();
            focus.blocked.dedup();
            out
        }
    }
}
