//! The explanation's shared state (docs/semantics.md §10): [`Explainer`], the budget and the
//! searches every test of an explanation makes, and [`Level`], how a subset of conjuncts is
//! tested, with the E0610 diagnostic of such a subset. The classes of the explanation (the
//! modules `geometry`, `dynamics` and `coupling`) use it; the module's root only dispatches.

use super::conjuncts::{self, Conjunct, Stopped};
use crate::abstraction::{Abstraction, TransitionKey, TransitionResult};
use crate::diag::Diagnostic;
use crate::dynamics::Compiled;
use crate::mitl::formula::Formula;
use crate::model::Model;
use crate::progress::{Progress, Silent};
use crate::search::{NoPlanReason, SearchLimits, SearchOutcome};
use crate::synth::{self, Feasibility, Invalidated, OptimisticOracle, SynthOutcome, SynthResult};
use std::collections::BTreeMap;

/// The most feasibility tests (searches of a variant of the tasks) one explanation makes.
pub const MAX_TESTS: u32 = 200;

/// What the tests of an explanation share: the model, its compiled dynamics, the transitions
/// decided so far (synthesis's and the explanation's own) and the test budget.
pub struct Explainer<'m> {
    pub model: &'m Model,
    pub compiled: Vec<Compiled>,
    pub decided: BTreeMap<TransitionKey, TransitionResult>,
    pub invalidated: Vec<Invalidated>,
    pub tests: u32,
    /// The agents the explanation is about (the component that has no run). A variant that
    /// fails in another component says nothing about this one and stops the test.
    pub component: Vec<usize>,
    /// When the explanation started.
    pub started: std::time::Instant,
    /// The limits of the run (the spec's, with the command line's overrides): each test is
    /// searched under them.
    pub limits: SearchLimits,
    /// Wall-clock seconds left for the explanation: what synthesis left of `max_seconds`,
    /// which bounds the whole run.
    pub seconds: f64,
    /// The blocked transitions an explanation found needed (E0608), for `Focus::blocked`.
    pub needed: Vec<TransitionKey>,
    /// Where the ROCPs the tests decide are reported.
    pub progress: &'m dyn Progress,
}

/// How a subset of conjuncts is tested.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    /// The formula alone: its automaton is empty (no timed word satisfies it).
    Itself,
    /// The agent's product with every move between adjacent cells allowed.
    Geometry,
    /// The ROCP abstraction (transitions decided by the ROCP, in context).
    Rocp,
}

impl Level {
    pub fn text(self) -> &'static str {
        match self {
            Level::Itself => "in itself (no timed word satisfies it)",
            Level::Geometry => "on the geometry alone",
            Level::Rocp => "in the abstraction the ROCP decides",
        }
    }
}

impl<'m> Explainer<'m> {
    /// `None` when the dynamics cannot be compiled (synthesis reports that itself).
    pub fn new(model: &'m Model, res: &SynthResult) -> Option<Explainer<'m>> {
        let mut compiled = Vec::with_capacity(model.agents.len());
        for ag in &model.agents {
            compiled.push(Compiled::try_new(&ag.dynamics.coupling, ag.neighbours.len()).ok()?);
        }
        let invalidated = match &res.outcome {
            SynthOutcome::NoPlan { invalidated, .. }
            | SynthOutcome::Validated { invalidated, .. } => invalidated.clone(),
            _ => Vec::new(),
        };
        Some(Explainer {
            model,
            compiled,
            decided: res.decided.clone(),
            invalidated,
            tests: 0,
            component: Vec::new(),
            started: std::time::Instant::now(),
            limits: res.limits,
            seconds: res.limits.max_seconds - res.timings.total,
            needed: Vec::new(),
            progress: &Silent,
        })
    }

    /// The search limits of one test: the run's state limit and strategy, and what is left of
    /// the time.
    pub(super) fn limits(&self) -> SearchLimits {
        SearchLimits {
            max_seconds: self.seconds - self.started.elapsed().as_secs_f64(),
            ..self.limits
        }
    }

    /// The time and memory left to the automata an explanation builds.
    pub fn tba_budget(&self) -> crate::mitl::Budget {
        crate::mitl::Budget::new(self.started, self.seconds, self.limits.max_memory)
    }

    pub(super) fn spend(&mut self) -> Result<(), Stopped> {
        if self.started.elapsed().as_secs_f64() >= self.seconds {
            return Err(Stopped(format!(
                "the time limit of {} s (`max_seconds`, which bounds the whole run, explanation included)",
                self.limits.max_seconds
            )));
        }
        if self.tests >= MAX_TESTS {
            return Err(Stopped(format!(
                "the explanation's budget of {MAX_TESTS} feasibility tests"
            )));
        }
        self.tests += 1;
        Ok(())
    }

    /// Whether the tasks `tasks` have a run in the ROCP abstraction (a candidate plan whose
    /// every transition the ROCP enables).
    pub fn feasible(&mut self, tasks: &[Option<Formula>]) -> Result<Feasibility, Stopped> {
        self.spend()?;
        let refs: Vec<Option<&Formula>> = tasks.iter().map(|t| t.as_ref()).collect();
        let limits = self.limits();
        let r = synth::feasible_observed(
            self.model,
            &self.compiled,
            &refs,
            &mut self.decided,
            &self.invalidated,
            &limits,
            (!self.component.is_empty()).then_some(self.component.as_slice()),
            self.progress,
        );
        match r {
            Feasibility::Unknown(d) => Err(Stopped(d.message)),
            Feasibility::NoPlan(reason) => self.about_component(reason),
            r => Ok(r),
        }
    }

    /// A `NoPlan` of a variant, if it concerns [`Explainer::component`]; a failure of another
    /// component stops the test instead (a guard: the tests search this component only).
    pub(super) fn about_component(&self, reason: NoPlanReason) -> Result<Feasibility, Stopped> {
        let ours = |g: &usize| self.component.is_empty() || self.component.contains(g);
        let concerned: Vec<usize> = match &reason {
            NoPlanReason::StartOutside { agent }
            | NoPlanReason::NoInitialState { agent }
            | NoPlanReason::GeometryAlone { agent } => vec![*agent],
            NoPlanReason::Exhausted { agents, .. } => agents.clone(),
        };
        if concerned.iter().any(ours) {
            return Ok(Feasibility::NoPlan(reason));
        }
        let names = concerned
            .iter()
            .filter_map(|&g| self.model.agents.get(g))
            .map(|a| format!("`{}`", a.name))
            .collect::<Vec<_>>()
            .join(", ");
        Err(Stopped(format!(
            "a variant in which the agents of another component ({names}) have no run, which says nothing about this one"
        )))
    }

    /// Whether agent `agent`'s task `task` has an accepting run with every move between
    /// adjacent cells allowed (its relaxed product).
    pub fn geometry_feasible(&mut self, agent: usize, task: &Formula) -> Result<bool, Stopped> {
        let mut tasks: Vec<Option<&Formula>> = vec![None; self.model.agents.len()];
        if let Some(t) = tasks.get_mut(agent) {
            *t = Some(task);
        }
        let tbas = synth::lower_tasks(self.model, &tasks, &self.tba_budget())
            .map_err(|d| Stopped(d.message))?;
        match self.search_optimistic(&tbas, [], &[agent])? {
            SearchOutcome::NoPlan {
                reason:
                    NoPlanReason::GeometryAlone { agent: g } | NoPlanReason::NoInitialState { agent: g },
                ..
            } if g == agent => Ok(false),
            _ => Ok(true),
        }
    }

    /// One search of `tbas` over the optimistic abstraction (every move between adjacent
    /// cells enabled) with the transitions `blocks` blocked, of the components of `only`. A
    /// plan or a `NoPlan`; a limit or an error stops the test.
    pub(super) fn search_optimistic<'b>(
        &mut self,
        tbas: &[Option<crate::mitl::Tba>],
        blocks: impl IntoIterator<Item = &'b (TransitionKey, TransitionResult)>,
        only: &[usize],
    ) -> Result<SearchOutcome, Stopped> {
        self.spend()?;
        let optimistic = OptimisticOracle { model: self.model };
        let mut abs = Abstraction::new(&optimistic, &self.model.grid);
        for (k, r) in blocks {
            abs.record(k, r.clone());
        }
        match synth::search_with(self.model, tbas, &mut abs, &self.limits(), Some(only)) {
            Err(d) => Err(Stopped(d.message)),
            Ok(o @ SearchOutcome::LimitReached { .. }) => Err(Stopped(
                o.diagnostic(self.model)
                    .map(|d| d.message)
                    .unwrap_or_else(|| "search limit reached".into()),
            )),
            Ok(o) => Ok(o),
        }
    }

    /// The minimal infeasible subset of the conjuncts `all` at `level` (the whole set being
    /// infeasible), with the diagnostic that shows it; `None` for fewer than two conjuncts.
    pub fn minimal_subset(&mut self, all: &[Conjunct<'_>], level: Level) -> Option<Diagnostic> {
        if all.len() < 2 {
            return None;
        }
        let model = self.model;
        let result = conjuncts::minimal_infeasible_subset(all.len(), |s| {
            let tasks = conjuncts::tasks(model, all, s);
            match level {
                Level::Itself | Level::Geometry => {
                    let g = all[0].agent;
                    match tasks.get(g).and_then(|t| t.as_ref()) {
                        None => Ok(false),
                        Some(f) => Ok(!self.geometry_feasible(g, f)?),
                    }
                }
                Level::Rocp => Ok(matches!(self.feasible(&tasks)?, Feasibility::NoPlan(_))),
            }
        });
        Some(match result {
            Ok(keep) => subset_diagnostic(model, all, &keep, level, None),
            Err(p) => subset_diagnostic(model, all, &p.keep, level, Some(&p.why)),
        })
    }
}

/// The E0610 diagnostic of the subset `keep` of `all`; `stopped` when the deletion stopped at
/// a limit (the subset is then infeasible but not shown minimal).
pub(super) fn subset_diagnostic(
    model: &Model,
    all: &[Conjunct<'_>],
    keep: &[usize],
    level: Level,
    stopped: Option<&str>,
) -> Diagnostic {
    let name = |g: usize| model.agents.get(g).map(|a| a.name.as_str()).unwrap_or("?");
    let agents: std::collections::BTreeSet<usize> = keep.iter().map(|&i| all[i].agent).collect();
    let whose = agents
        .iter()
        .map(|&g| format!("`{}`", name(g)))
        .collect::<Vec<_>>()
        .join(" and ");
    let k = keep.len();
    let tasks_word = if agents.len() > 1 { "tasks" } else { "task" };
    let mut d = Diagnostic::error(
        "E0610",
        if k == all.len() && stopped.is_none() {
            format!(
                "the {k} conjuncts of the {tasks_word} of {whose} cannot hold together, and each one is needed for the conflict"
            )
        } else {
            format!(
                "{} of the {} conjuncts of the {tasks_word} of {whose} cannot hold together",
                if k == 1 {
                    "one".to_string()
                } else {
                    k.to_string()
                },
                all.len(),
            )
        },
    );
    for (n, &i) in keep.iter().enumerate() {
        let c = &all[i];
        let label = if agents.len() > 1 {
            format!("conjunct {} of {k} (`{}`)", n + 1, name(c.agent))
        } else {
            format!("conjunct {} of {k}", n + 1)
        };
        d = if n == 0 {
            d.at(c.formula.span, label)
        } else {
            d.with_label(c.formula.span, label)
        };
    }
    d = d.with_note(match stopped {
        None => format!(
            "a minimal infeasible subset {}, found by deletion: {}",
            level.text(),
            if k == 1 {
                "this conjunct alone is infeasible".to_string()
            } else {
                "dropping any one of them makes the rest feasible".to_string()
            }
        ),
        Some(why) => format!(
            "an infeasible subset {}, not shown minimal: the deletion stopped at {why}",
            level.text()
        ),
    });
    // Conjuncts of several agents' tasks meet in this note: each is named with its agent.
    let several = all.iter().any(|c| c.agent != all[0].agent);
    let others: Vec<String> = (0..all.len())
        .filter(|i| !keep.contains(i))
        .map(|i| {
            if several {
                format!("`{}` (`{}`)", all[i].formula, name(all[i].agent))
            } else {
                format!("`{}`", all[i].formula)
            }
        })
        .collect();
    if !others.is_empty() {
        d = d.with_note(format!(
            "not needed for the conflict: {}",
            others.join(", ")
        ));
    }
    d.with_help(if k == 1 {
        "relax or drop this conjunct"
    } else {
        "relax or drop one of these conjuncts"
    })
}
