//! `mitlc synth`: the whole pipeline from a checked model to a validated plan
//! (SEMANTICS §7–§9).
//!
//! 1. Each task is lowered to its TBA (`mitl::lower`).
//! 2. Each agent's coupling term is compiled (`dynamics::Compiled`).
//! 3. The abstraction decides transitions lazily with the ROCP ([`RocpOracle`]), memoized by
//!    (agent, cell, direction, neighbours' cells), in parallel.
//! 4. The product is searched for the preferred accepting lasso (`search::search_erased`).
//! 5. The plan is executed in closed-loop simulation of the true coupled dynamics
//!    (`validate::validate`, with [`RocpController`]); a transition that fails is blocked in its
//!    context and the search runs again, at most `max_validation_retries` times.
//!
//! No I/O: progress goes through a callback, the result is a value.

mod oracle;

pub use oracle::{RocpController, RocpOracle};

use crate::abstraction::{Abstraction, TransitionKey};
use crate::diag::Diagnostic;
use crate::dynamics::{Compiled, Coupling};
use crate::mitl::{self, Tba, TbaLimits};
use crate::model::Model;
use crate::search::{self, AgentAutomaton, Interned, Plan, SearchLimits, SearchOutcome, TrueAutomaton};
use crate::validate::{self, CellRun, Validation};
use serde::Serialize;
use std::time::Instant;

/// Command-line overrides of the spec's limits.
#[derive(Clone, Debug, Default)]
pub struct SynthOptions {
    pub max_states: Option<u64>,
    pub max_seconds: Option<f64>,
    pub max_validation_retries: Option<u32>,
}

/// Counters of a run. Deterministic: the same input gives the same counts.
#[derive(Clone, Debug, Default, Serialize)]
pub struct SynthStats {
    /// Distinct transitions decided by the ROCP (each is one SCP solve plus a simulation check).
    pub rocps_solved: u64,
    /// Lookups answered from the abstraction's cache.
    pub cache_hits: u64,
    /// Transitions found blocked (infeasible) and those lost to solver failures.
    pub blocked: u64,
    pub solver_failures: u64,
    /// Product states created by the search, over all rounds.
    pub product_states: u64,
    /// Search rounds (1 + transitions blocked after a failed validation).
    pub rounds: u32,
    /// TBA sizes, per agent with a task.
    pub tba_locations: Vec<usize>,
}

/// Wall-clock time of each stage, in seconds. Not deterministic; the CLI prints it on stderr.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timings {
    pub tba: f64,
    pub compile: f64,
    pub search: f64,
    pub validation: f64,
    pub total: f64,
}

/// A blocked transition after a failed validation, with why.
#[derive(Clone, Debug, Serialize)]
pub struct Invalidated {
    pub transition: TransitionKey,
    pub reason: String,
}

#[derive(Debug)]
pub enum SynthOutcome {
    /// A plan whose closed-loop execution passed every check.
    Validated {
        plan: Box<Plan>,
        validation: Box<Validation>,
        invalidated: Vec<Invalidated>,
    },
    /// The search proved there is no accepting run of the abstraction.
    NoPlan {
        outcome: SearchOutcome,
        invalidated: Vec<Invalidated>,
    },
    /// A limit was hit (search states, time, validation retries): no claim either way.
    Limit { diagnostic: Diagnostic },
    /// An error in lowering (a task too large for the limits, a dynamics the tape rejects...).
    Error { diagnostics: Vec<Diagnostic> },
}

pub struct SynthResult {
    pub outcome: SynthOutcome,
    pub stats: SynthStats,
    pub timings: Timings,
}

/// Runs the pipeline. `progress(decided)` is called as transitions are decided.
pub fn synth(model: &Model, opts: &SynthOptions, progress: &(dyn Fn(u64) + Sync)) -> SynthResult {
    let t_start = Instant::now();
    let mut stats = SynthStats::default();
    let mut timings = Timings::default();
    let err = |diagnostics: Vec<Diagnostic>, stats: SynthStats, timings: Timings| SynthResult {
        outcome: SynthOutcome::Error { diagnostics },
        stats,
        timings,
    };

    // 1. Automata.
    let t0 = Instant::now();
    let tba_limits = TbaLimits {
        max_locations: model.limits.max_tba_locations.value,
        max_formula_size: model.limits.max_formula_size.value,
    };
    let mut tbas: Vec<Option<Tba>> = Vec::with_capacity(model.agents.len());
    let mut diags = Vec::new();
    for ag in &model.agents {
        match &ag.task {
            None => tbas.push(None),
            Some(task) => {
                let props: Vec<String> = ag.props.iter().map(|p| p.name.clone()).collect();
                match mitl::lower(&task.formula, &props, &model.timing.step, &tba_limits) {
                    Ok(t) => {
                        stats.tba_locations.push(t.locations.len());
                        tbas.push(Some(t));
                    }
                    Err(d) => {
                        diags.push(d);
                        tbas.push(None);
                    }
                }
            }
        }
    }
    timings.tba = t0.elapsed().as_secs_f64();
    if !diags.is_empty() {
        return err(diags, stats, timings);
    }

    // 2. Dynamics.
    let t0 = Instant::now();
    let mut compiled = Vec::with_capacity(model.agents.len());
    for ag in &model.agents {
        match Compiled::try_new(&ag.dynamics.coupling, ag.neighbours.len()) {
            Ok(c) => compiled.push(c),
            Err(e) => diags.push(
                Diagnostic::error("E0650", format!("internal: the dynamics of `{}` cannot be compiled: {e:?}", ag.name))
                    .at(ag.dynamics.span, "these dynamics"),
            ),
        }
    }
    timings.compile = t0.elapsed().as_secs_f64();
    if !diags.is_empty() {
        return err(diags, stats, timings);
    }
    let couplings: Vec<&dyn Coupling> = compiled.iter().map(|c| c as &dyn Coupling).collect();

    // 3-5. Search, validate, block, repeat.
    let oracle = RocpOracle::new(model, &compiled);
    let mut abs = Abstraction::new(&oracle, &model.grid).with_progress(progress);
    let mut limits = SearchLimits::from_model(model);
    if let Some(s) = opts.max_states {
        limits.max_states = s;
    }
    if let Some(s) = opts.max_seconds {
        limits.max_seconds = s;
    }
    let retries = opts
        .max_validation_retries
        .unwrap_or(model.limits.max_validation_retries.value);
    let controller = RocpController::new(model, &compiled);
    let mut invalidated: Vec<Invalidated> = Vec::new();
    let mut t_search = 0.0;
    let mut t_valid = 0.0;
    let outcome = loop {
        stats.rounds += 1;
        let t0 = Instant::now();
        let automata: Vec<Box<dyn AgentAutomaton + '_>> = tbas
            .iter()
            .map(|t| -> Box<dyn AgentAutomaton + '_> {
                match t {
                    Some(t) => Box::new(Interned::new(t, model.timing.step)),
                    None => Box::new(Interned::new(&TrueAutomaton, model.timing.step)),
                }
            })
            .collect();
        let found = search::search_erased(model, automata, &mut abs, &limits);
        t_search += t0.elapsed().as_secs_f64();
        let found = match found {
            Ok(f) => f,
            Err(d) => break SynthOutcome::Error { diagnostics: vec![d] },
        };
        match found {
            SearchOutcome::Plan(plan) => {
                stats.product_states += plan.stats.explored;
                let t0 = Instant::now();
                let runs: Vec<CellRun> = plan
                    .agents
                    .iter()
                    .map(|r| CellRun { cells: r.cells.clone(), loop_start: r.loop_start })
                    .collect();
                let holds = |i: usize, w: &crate::mitl::word::LassoWord| match &model.agents[i].task {
                    Some(t) => mitl::eval::holds(&t.formula, w),
                    None => true,
                };
                let v = validate::validate(model, &couplings, &controller, &runs, &holds, &validate::Options::default());
                t_valid += t0.elapsed().as_secs_f64();
                if v.passed() {
                    break SynthOutcome::Validated { plan: Box::new(plan), validation: Box::new(v), invalidated };
                }
                let Some(f) = &v.failure else {
                    // Every check passed but a task is false on the executed word: the TBA and
                    // the evaluator disagree. That is a bug of ours, never the user's.
                    let bad: Vec<String> = v
                        .verdicts
                        .iter()
                        .enumerate()
                        .filter(|(_, x)| **x == Some(false))
                        .map(|(i, _)| model.agents[i].name.clone())
                        .collect();
                    break SynthOutcome::Error {
                        diagnostics: vec![Diagnostic::error(
                            "E0651",
                            format!("internal: the plan's word violates the task of {} although the automaton accepts it", bad.join(", ")),
                        )
                        .with_note("the TBA contract (docs/tba-contract.md) is broken; please report this spec")],
                    };
                };
                let comp = search::components(model)
                    .into_iter()
                    .find(|c| c.contains(&f.agent))
                    .unwrap_or_default();
                let Some(dir) = f.dir else {
                    break SynthOutcome::Error {
                        diagnostics: vec![Diagnostic::error("E0651", "internal: the plan's moves are not between adjacent cells")],
                    };
                };
                let key = TransitionKey {
                    agent: f.agent,
                    cell: f.cell,
                    dir,
                    context: f.context.clone(),
                    initial: f.step == 0 && search::initial_differs(model, &comp),
                };
                let reason = oracle::failure_text(model, f);
                abs.block(&key, reason.clone());
                invalidated.push(Invalidated { transition: key, reason });
                if invalidated.len() as u32 > retries {
                    let d = Diagnostic::error(
                        "E0652",
                        format!("closed-loop validation failed {} times; the limit is {}", invalidated.len(), retries),
                    )
                    .with_note(format!("last failure: {}", invalidated.last().map(|x| x.reason.as_str()).unwrap_or("")))
                    .with_help("raise `max_validation_retries` in `limits`, or use `robustness = lipschitz` for transitions that hold by construction");
                    let d = match model.limits.max_validation_retries.span {
                        Some(s) => d.at(s, "this limit"),
                        None => d,
                    };
                    break SynthOutcome::Limit { diagnostic: d };
                }
            }
            other @ SearchOutcome::NoPlan { .. } => {
                if let SearchOutcome::NoPlan { explored, .. } = &other {
                    stats.product_states += explored;
                }
                break SynthOutcome::NoPlan { outcome: other, invalidated };
            }
            other @ SearchOutcome::LimitReached { .. } => {
                let d = other.diagnostic(model).unwrap_or_else(|| Diagnostic::error("E0602", "search limit reached"));
                break SynthOutcome::Limit { diagnostic: d };
            }
        }
    };
    let a = abs.stats();
    stats.rocps_solved = a.decided;
    stats.cache_hits = a.cache_hits;
    stats.blocked = a.blocked;
    stats.solver_failures = a.solver_failures;
    timings.search = t_search;
    timings.validation = t_valid;
    timings.total = t_start.elapsed().as_secs_f64();
    SynthResult { outcome, stats, timings }
}
