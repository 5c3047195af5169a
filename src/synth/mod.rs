//! `mitlc synth`: the whole pipeline from a checked model to a validated plan
//! (docs/semantics.md §7–§9).
//!
//! 1. Each task is lowered to its TBA (`mitl::lower`).
//! 2. Each agent's coupling term is compiled (`dynamics::Compiled`).
//! 3. The product is searched for an accepting lasso (`search::search_cached`: the decomposed
//!    search for coupled agents, or the exact one for the preferred lasso with `--optimal`;
//!    `docs/search.md`) over an *optimistic* abstraction: every move between adjacent cells is
//!    assumed enabled until the ROCP has decided it (for the decomposed search, unless the
//!    ROCP's checks before solving already block it: [`ScreenedOracle`]).
//! 4. The transitions of the candidate plan, each in its context (agent, cell, direction,
//!    neighbours' cells), are decided by the ROCP ([`RocpOracle`]), in parallel, memoized. A
//!    transition the ROCP blocks is recorded in the abstraction and the search runs again
//!    from the last candidate (counterexample-guided refinement). The optimistic abstraction
//!    contains the true one, so "no plan" of the optimistic abstraction is "no plan" of the
//!    true one; with `--optimal`, because the preference order of plans is total, the first
//!    candidate whose transitions are all enabled is exactly the preferred plan of the ROCP
//!    abstraction: the refinement changes only how many ROCPs are solved, never the answer.
//! 5. The plan is executed in closed-loop simulation of the true coupled dynamics
//!    (`validate::validate`, with [`RocpController`]); a transition that fails is blocked in its
//!    context and the search runs again, at most `max_validation_retries` times.
//!
//! No I/O: progress goes to a [`Progress`] observer, the result is a value.

pub mod oracle;
pub mod report;

pub use oracle::{OptimisticOracle, RocpController, RocpOracle, ScreenedOracle};

use crate::abstraction::{Abstraction, TransitionKey, TransitionOracle, TransitionResult};
use crate::diag::Diagnostic;
use crate::dynamics::{Compiled, Coupling};
use crate::mitl::{self, Tba, TbaLimits};
use crate::model::Model;
use crate::progress::{Progress, Silent, Stage};
use crate::search::{
    self, AgentAutomaton, Interned, NoPlanReason, Plan, SearchLimits, SearchOutcome, TrueAutomaton,
};
use crate::validate::{self, CellRun, Validation};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// Command-line overrides of the spec's limits.
#[derive(Clone, Debug, Default)]
pub struct SynthOptions {
    pub max_states: Option<u64>,
    pub max_seconds: Option<f64>,
    pub max_validation_retries: Option<u32>,
    /// Search for the preferred plan by the exact joint search (`search::Strategy::Optimal`)
    /// instead of the decomposed search.
    pub optimal: bool,
    /// When the run's clock started, if before this call (the CLI's checks of the tasks come
    /// first): `max_seconds` counts from there. `None`: from the call.
    pub started: Option<Instant>,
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
    /// Search rounds: candidate plans found (refinements by the ROCP and by validation).
    pub rounds: u32,
    /// Rounds that ended in a failed closed-loop validation.
    pub validation_failures: u32,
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
    /// The closed-loop validation's MPC solves (one per agent and sample): how many, and the
    /// median and 95th percentile of their wall-clock times in seconds (not meaningful
    /// without solves).
    pub mpc_solves: usize,
    pub mpc_median: f64,
    pub mpc_p95: f64,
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
    /// Every transition the ROCP decided, with its verdict (for reports and explanations).
    pub decided: BTreeMap<TransitionKey, TransitionResult>,
    pub stats: SynthStats,
    pub timings: Timings,
    /// The limits the run was under (the spec's with the overrides of [`SynthOptions`]).
    pub limits: SearchLimits,
}

/// Runs the pipeline, reporting its stages and counts to `progress` as it goes.
pub fn synth(model: &Model, opts: &SynthOptions, progress: &dyn Progress) -> SynthResult {
    let t_start = opts.started.unwrap_or_else(Instant::now);
    progress.stage(Stage::Automata);
    let mut stats = SynthStats::default();
    let mut timings = Timings::default();
    let limits = effective_limits(model, opts);
    let err = |diagnostics: Vec<Diagnostic>, stats: SynthStats, timings: Timings| SynthResult {
        outcome: SynthOutcome::Error { diagnostics },
        decided: BTreeMap::new(),
        stats,
        timings,
        limits,
    };

    // 1. Automata.
    let t0 = Instant::now();
    let tbas = lower_model_tasks(model, &limits, t_start, &mut stats);
    timings.tba = t0.elapsed().as_secs_f64();
    let tbas = match tbas {
        Ok(t) => t,
        Err(diags) => return err(diags, stats, timings),
    };

    // 2. Dynamics.
    let t0 = Instant::now();
    let compiled = compile_dynamics(model);
    timings.compile = t0.elapsed().as_secs_f64();
    let compiled = match compiled {
        Ok(c) => c,
        Err(diags) => return err(diags, stats, timings),
    };
    let couplings: Vec<&dyn Coupling> = compiled.iter().map(|c| c as &dyn Coupling).collect();

    // 3-5. Search the optimistic abstraction, decide the candidate's transitions by the ROCP,
    // refine, validate, repeat.
    let oracle = RocpOracle::new(model, &compiled);
    let optimistic = OptimisticOracle { model };
    let screened = ScreenedOracle {
        rocp: &oracle,
        deadline: run_deadline(t_start, &limits),
    };
    let mut abs = Abstraction::new(search_oracle(&limits, &optimistic, &screened), &model.grid);
    let retries = opts
        .max_validation_retries
        .unwrap_or(model.limits.max_validation_retries.value);
    let controller = RocpController::new(model, &compiled).with_oracle(&oracle);
    // The automata and relaxed products, built once.
    let mut cache = search::SearchCache::new(automata(model, &tbas));
    let mut rounds = Rounds {
        model,
        limits,
        t_start,
        progress,
        oracle: &oracle,
        controller: &controller,
        couplings: &couplings,
        retries,
        stats,
        decided: BTreeMap::new(),
        invalidated: Vec::new(),
        t_search: 0.0,
        t_valid: 0.0,
    };
    let outcome = rounds.run(&mut abs, &mut cache);
    timings.search = rounds.t_search;
    timings.validation = rounds.t_valid;
    let solves = controller.solve_times();
    let pct = |q: usize| {
        solves
            .get(solves.len() * q / 100)
            .copied()
            .unwrap_or(f64::NAN)
    };
    (timings.mpc_solves, timings.mpc_median, timings.mpc_p95) = (solves.len(), pct(50), pct(95));
    timings.total = t_start.elapsed().as_secs_f64();
    SynthResult {
        outcome,
        decided: rounds.decided,
        stats: rounds.stats,
        timings,
        limits,
    }
}

/// The end of the run's time: `max_seconds` after its start (`None` if out of range).
fn run_deadline(t_start: Instant, limits: &SearchLimits) -> Option<Instant> {
    t_start.checked_add(std::time::Duration::from_secs_f64(
        limits.max_seconds.clamp(0.0, 1e9),
    ))
}

/// Step 1: the model's tasks lowered to their TBAs (`None` for an agent without a task), their
/// sizes counted in `stats`; every task is lowered, and all their diagnostics are returned.
fn lower_model_tasks(
    model: &Model,
    limits: &SearchLimits,
    t_start: Instant,
    stats: &mut SynthStats,
) -> Result<Vec<Option<Tba>>, Vec<Diagnostic>> {
    let tba_limits = TbaLimits {
        max_locations: model.limits.max_tba_locations.value,
        max_formula_size: model.limits.max_formula_size.value,
    };
    let budget = mitl::Budget::new(t_start, limits.max_seconds, limits.max_memory);
    let mut tbas: Vec<Option<Tba>> = Vec::with_capacity(model.agents.len());
    let mut diags = Vec::new();
    for ag in &model.agents {
        match &ag.task {
            None => tbas.push(None),
            Some(task) => {
                let props: Vec<String> = ag.props.iter().map(|p| p.name.clone()).collect();
                let step = &model.timing.step;
                match mitl::lower_within(&task.formula, &props, step, &tba_limits, &budget) {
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
    if diags.is_empty() {
        Ok(tbas)
    } else {
        Err(diags)
    }
}

/// Step 2: each agent's coupling term compiled to its tape; a diagnostic (E0650) for each one
/// that cannot be.
fn compile_dynamics(model: &Model) -> Result<Vec<Compiled>, Vec<Diagnostic>> {
    let mut compiled = Vec::with_capacity(model.agents.len());
    let mut diags = Vec::new();
    for ag in &model.agents {
        match Compiled::try_new(&ag.dynamics.coupling, ag.neighbours.len()) {
            Ok(c) => compiled.push(c),
            Err(e) => diags.push(
                Diagnostic::error(
                    "E0650",
                    format!(
                        "internal: the dynamics of `{}` cannot be compiled: {e:?}",
                        ag.name
                    ),
                )
                .at(ag.dynamics.span, "these dynamics"),
            ),
        }
    }
    if diags.is_empty() {
        Ok(compiled)
    } else {
        Err(diags)
    }
}

/// How one round of search and ROCP decisions (steps 3–4) ended.
enum Round {
    /// A transition of the candidate is blocked: search again, from this candidate.
    Refined(search::PlanHint),
    /// Every transition of the candidate is enabled: execute it.
    Candidate(Box<Plan>),
    /// The run is over.
    End(Box<SynthOutcome>),
}

/// The rounds of steps 3–5: what is fixed for the run, and what the rounds accumulate.
struct Rounds<'r, 'm> {
    model: &'m Model,
    /// The limits of the whole run.
    limits: SearchLimits,
    t_start: Instant,
    progress: &'r dyn Progress,
    oracle: &'r RocpOracle<'m>,
    controller: &'r RocpController<'m>,
    couplings: &'r [&'r dyn Coupling],
    /// The most closed-loop validations that may fail.
    retries: u32,
    stats: SynthStats,
    decided: BTreeMap<TransitionKey, TransitionResult>,
    invalidated: Vec<Invalidated>,
    t_search: f64,
    t_valid: f64,
}

impl<'m> Rounds<'_, 'm> {
    /// Searches, decides, refines and validates until a plan is validated or the run ends.
    fn run(
        &mut self,
        abs: &mut Abstraction<'_>,
        cache: &mut search::SearchCache<'m>,
    ) -> SynthOutcome {
        // The last candidate, which the next round's decomposed search repairs.
        let mut hint: Option<search::PlanHint> = None;
        loop {
            let plan = match self.search_and_decide(abs, cache, hint.as_ref()) {
                Round::Refined(h) => {
                    hint = Some(h);
                    continue;
                }
                Round::Candidate(plan) => plan,
                Round::End(outcome) => return *outcome,
            };
            let v = match self.execute(&plan) {
                Ok(v) => v,
                Err(d) => return SynthOutcome::Limit { diagnostic: *d },
            };
            if v.passed() {
                return self.validated(plan, v);
            }
            self.stats.validation_failures += 1;
            hint = Some(plan.hint.clone());
            if let Some(outcome) = self.block_failure(abs, &v) {
                return outcome;
            }
        }
    }

    /// Steps 3–4: one search of the optimistic abstraction within what is left of the limits,
    /// then the candidate's transitions decided by the ROCP.
    fn search_and_decide(
        &mut self,
        abs: &mut Abstraction<'_>,
        cache: &mut search::SearchCache<'m>,
        hint: Option<&search::PlanHint>,
    ) -> Round {
        let model = self.model;
        let limits = &self.limits;
        let stats = &mut self.stats;
        self.progress.stage(Stage::Search);
        stats.rounds += 1;
        // What is left of the limits after the earlier rounds.
        let round_limits = SearchLimits {
            max_states: limits.max_states.saturating_sub(stats.product_states),
            max_seconds: limits.max_seconds - self.t_start.elapsed().as_secs_f64(),
            ..*limits
        };
        let t0 = Instant::now();
        let found = if round_limits.max_seconds <= 0.0 {
            Ok(SearchOutcome::LimitReached {
                which: search::Limit::Seconds,
                explored: stats.product_states,
            })
        } else {
            search::search_cached(model, cache, abs, &round_limits, None, hint)
        };
        let found = match found {
            Ok(f) => f,
            Err(d) => {
                self.t_search += t0.elapsed().as_secs_f64();
                return Round::End(Box::new(SynthOutcome::Error {
                    diagnostics: vec![d],
                }));
            }
        };
        let plan = match found {
            SearchOutcome::Plan(plan) => plan,
            SearchOutcome::NoPlan { explored, reason } => {
                self.t_search += t0.elapsed().as_secs_f64();
                stats.product_states += explored;
                self.progress.states(stats.product_states);
                return Round::End(Box::new(SynthOutcome::NoPlan {
                    outcome: SearchOutcome::NoPlan { explored, reason },
                    invalidated: std::mem::take(&mut self.invalidated),
                }));
            }
            SearchOutcome::LimitReached { which, explored } => {
                self.t_search += t0.elapsed().as_secs_f64();
                stats.product_states += explored;
                self.progress.states(stats.product_states);
                let other = SearchOutcome::LimitReached {
                    which,
                    explored: stats.product_states,
                };
                let d = other
                    .diagnostic(model)
                    .unwrap_or_else(|| Diagnostic::error("E0603", "search limit reached"));
                return Round::End(Box::new(SynthOutcome::Limit { diagnostic: d }));
            }
        };
        stats.product_states += plan.stats.explored;
        self.progress.states(stats.product_states);
        let decision = decide_candidate(
            model,
            &plan,
            self.oracle,
            abs,
            &mut self.decided,
            stats,
            self.progress,
            run_deadline(self.t_start, limits),
        );
        self.t_search += t0.elapsed().as_secs_f64();
        if decision.timed_out {
            return Round::End(Box::new(SynthOutcome::Limit {
                diagnostic: rocp_time_limit(model, limits, stats.rocps_solved),
            }));
        }
        if decision.refined {
            return Round::Refined(plan.hint.clone());
        }
        Round::Candidate(Box::new(plan))
    }

    /// Step 5: the candidate executed in closed loop with the true coupled dynamics; `Err`: the
    /// limit (E0603) that ends the run first.
    fn execute(&mut self, plan: &Plan) -> Result<Validation, Box<Diagnostic>> {
        let model = self.model;
        let t0 = Instant::now();
        let runs: Vec<CellRun> = plan
            .agents
            .iter()
            .map(|r| CellRun {
                cells: r.cells.clone(),
                loop_start: r.loop_start,
            })
            .collect();
        let holds = |i: usize, w: &crate::mitl::word::LassoWord| match &model.agents[i].task {
            Some(t) => mitl::eval::holds(&t.formula, w),
            None => true,
        };
        self.progress.stage(Stage::Validation);
        let vopts = validate::Options {
            deadline: run_deadline(self.t_start, &self.limits),
            ..validate::Options::default()
        };
        // The trajectories are estimated before they are allocated.
        let bytes = validate::estimate_bytes(model, &runs, &vopts);
        if bytes > self.limits.max_memory {
            return Err(Box::new(validation_memory_limit(
                model,
                &self.limits,
                bytes,
                &runs,
                &vopts,
            )));
        }
        let v = validate::validate_observed(
            model,
            self.couplings,
            self.controller,
            &runs,
            &holds,
            &vopts,
            self.progress,
        );
        self.t_valid += t0.elapsed().as_secs_f64();
        if v.timed_out {
            return Err(Box::new(validation_time_limit(model, &self.limits)));
        }
        Ok(v)
    }

    /// The validated plan, with the ROCP abstraction's counts (not those of the optimistic
    /// one the search ran on).
    fn validated(&mut self, mut plan: Box<Plan>, v: Validation) -> SynthOutcome {
        let stats = &self.stats;
        plan.stats.abstraction = crate::abstraction::AbstractionStats {
            decided: stats.rocps_solved,
            cache_hits: stats.cache_hits,
            enabled: stats.rocps_solved - stats.blocked - stats.solver_failures,
            blocked: stats.blocked,
            solver_failures: stats.solver_failures,
            invalidated: self.invalidated.len() as u64,
        };
        SynthOutcome::Validated {
            plan,
            validation: Box::new(v),
            invalidated: std::mem::take(&mut self.invalidated),
        }
    }

    /// After a failed validation: the failing transition blocked in its context; `Some` when
    /// that ends the run (no failing transition, or too many retries).
    fn block_failure(&mut self, abs: &mut Abstraction<'_>, v: &Validation) -> Option<SynthOutcome> {
        let model = self.model;
        let retries = self.retries;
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
            return Some(SynthOutcome::Error {
                diagnostics: vec![Diagnostic::error(
                    "E0651",
                    format!("internal: the plan's word violates the task of {} although the automaton accepts it", bad.join(", ")),
                )
                .with_note("the TBA contract (docs/tba-contract.md) is broken; please report this spec")],
            });
        };
        let comp = search::components(model)
            .into_iter()
            .find(|c| c.contains(&f.agent))
            .unwrap_or_default();
        let Some(dir) = f.dir else {
            return Some(SynthOutcome::Error {
                diagnostics: vec![Diagnostic::error(
                    "E0651",
                    "internal: the plan's moves are not between adjacent cells",
                )],
            });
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
        let invalidated = &mut self.invalidated;
        invalidated.push(Invalidated {
            transition: key,
            reason,
        });
        if invalidated.len() as u32 > retries {
            let d = Diagnostic::error(
                "E0652",
                match invalidated.len() {
                    1 => format!("closed-loop validation failed once; the limit is {retries} retries"),
                    n => format!("closed-loop validation failed {n} times; the limit is {retries} retries"),
                },
            )
            .with_note(format!("last failure: {}", invalidated.last().map(|x| x.reason.as_str()).unwrap_or("")))
            .with_help("raise `max_validation_retries` in `limits`, or use `robustness = lipschitz` for transitions that hold by construction");
            let d = match model.limits.max_validation_retries.span {
                Some(s) => d.at(s, "this limit"),
                None => d,
            };
            return Some(SynthOutcome::Limit { diagnostic: d });
        }
        None
    }
}

/// The time limit reached in the closed-loop validation of a candidate plan (E0603).
fn validation_time_limit(model: &Model, limits: &SearchLimits) -> Diagnostic {
    let d = Diagnostic::error(
        "E0603",
        "time limit reached in the closed-loop validation, before the plan was validated",
    )
    .with_note(format!(
        "the limit is {} s (`max_seconds` bounds the whole run: search, ROCPs, validation, explanation)",
        limits.max_seconds
    ))
    .with_note("a plan was found but not validated: this is no claim either way")
    .with_note("the closed loop solves every agent's ROCP at every sample: a longer `sample` makes it cheaper")
    .with_help("raise `max_seconds` in the `limits` block");
    match model.limits.max_seconds.span {
        Some(sp) => d.at(sp, "this limit"),
        None => d,
    }
}

/// The memory limit reached before the closed-loop validation of a candidate plan (E0603):
/// its trajectories would not fit in `max_memory`.
fn validation_memory_limit(
    model: &Model,
    limits: &SearchLimits,
    bytes: u64,
    runs: &[CellRun],
    opts: &validate::Options,
) -> Diagnostic {
    let steps = runs
        .iter()
        .map(|r| r.loop_start + opts.turns.max(2) * r.cycle_len())
        .max()
        .unwrap_or(0);
    let d = Diagnostic::error(
        "E0603",
        format!(
            "memory limit reached before the closed-loop validation: its trajectories would need about {}",
            crate::model::show_bytes(bytes)
        ),
    )
    .with_note(format!(
        "the limit is {} (`max_memory`); nothing was allocated for the validation",
        crate::model::show_bytes(limits.max_memory)
    ))
    .with_note(format!(
        "{steps} steps (the prefix and {} turns of the cycle) × {} samples per step × {} sub-steps × {} {}, with the inputs and the plan's report",
        opts.turns.max(2),
        model.timing.samples_per_step,
        opts.substeps_per_sample.max(10),
        model.agents.len(),
        if model.agents.len() == 1 { "agent" } else { "agents" }
    ))
    .with_note("a plan was found but not validated: this is no claim either way")
    .with_help("choose a longer `sample` (fewer samples per step), or raise `max_memory` in the `limits` block");
    match model.limits.max_memory.span {
        Some(sp) => d.at(sp, "this limit"),
        None => d,
    }
}

/// The spec's limits with the command line's overrides.
pub fn effective_limits(model: &Model, opts: &SynthOptions) -> SearchLimits {
    let mut limits = SearchLimits::from_model(model);
    if let Some(s) = opts.max_states {
        limits.max_states = s;
    }
    if let Some(s) = opts.max_seconds {
        limits.max_seconds = s;
    }
    if opts.optimal {
        limits.strategy = search::Strategy::Optimal;
    }
    limits
}

/// The abstraction the search runs on: optimistic, screened by the ROCP's checks before
/// solving for the decomposed search (fewer refinement rounds), plain for the exact search
/// (which asks for far more contexts, each of which the screen would build an ROCP for).
fn search_oracle<'o>(
    limits: &SearchLimits,
    optimistic: &'o OptimisticOracle<'_>,
    screened: &'o ScreenedOracle<'_, '_>,
) -> &'o dyn TransitionOracle {
    match limits.strategy {
        search::Strategy::Decomposed => screened,
        search::Strategy::Optimal => optimistic,
    }
}

/// The time limit reached while the ROCP decided the transitions of a candidate plan (E0603).
fn rocp_time_limit(model: &Model, limits: &SearchLimits, decided: u64) -> Diagnostic {
    let d = Diagnostic::error(
        "E0603",
        "search time limit reached while the ROCP decided the transitions of a candidate plan (the abstraction and search stage)",
    )
    .with_note(format!(
        "the limit is {} s (`max_seconds` bounds the whole run: search, ROCPs, validation, explanation)",
        limits.max_seconds
    ))
    .with_note(format!("{decided} transitions were decided by the ROCP before it"))
    .with_note("this is not a proof that no plan exists")
    .with_help("raise `max_seconds` in the `limits` block");
    match model.limits.max_seconds.span {
        Some(sp) => d.at(sp, "this limit"),
        None => d,
    }
}

/// What deciding a candidate's transitions found.
struct Decision {
    /// A transition of the candidate is not enabled: the search must run again.
    refined: bool,
    /// The deadline passed before every transition was decided (those left are undecided).
    timed_out: bool,
}

/// Decides the transitions of a candidate plan by the ROCP, in parallel, in a fixed order,
/// memoized in `decided`; records every one that is not enabled in `abs`. No ROCP is started
/// after `deadline`.
#[allow(clippy::too_many_arguments)]
fn decide_candidate(
    model: &Model,
    plan: &Plan,
    oracle: &RocpOracle<'_>,
    abs: &mut Abstraction<'_>,
    decided: &mut BTreeMap<TransitionKey, TransitionResult>,
    stats: &mut SynthStats,
    progress: &dyn Progress,
    deadline: Option<Instant>,
) -> Decision {
    let mut keys: Vec<TransitionKey> = Vec::new();
    for run in &plan.agents {
        for mu in 0..run.cells.len() {
            if let Some(k) = search::transition_key(plan, model, run.agent, mu) {
                keys.push(k);
            }
        }
    }
    keys.sort();
    keys.dedup();
    let (known, todo): (Vec<TransitionKey>, Vec<TransitionKey>) =
        keys.into_iter().partition(|k| decided.contains_key(k));
    stats.cache_hits += known.len() as u64;
    let mut refined = false;
    for k in known {
        // Blocked in an earlier search of another variant (see [`feasible`]).
        if let Some(r) = decided.get(&k) {
            if !r.enabled && abs.get(&k).map(|x| x.enabled).unwrap_or(true) {
                abs.record(&k, r.clone());
                refined = true;
            }
        }
    }
    let results: Vec<Option<TransitionResult>> = todo
        .par_iter()
        .map(|k| {
            if deadline.is_some_and(|d| Instant::now() >= d) {
                return None;
            }
            // A decision still running at the deadline stops there and counts as undecided.
            let r = crate::rocp::with_deadline(deadline, || oracle.decide(k))?;
            progress.rocp_decided();
            Some(r)
        })
        .collect();
    let mut timed_out = false;
    for (k, r) in todo.into_iter().zip(results) {
        let Some(r) = r else {
            timed_out = true;
            continue;
        };
        stats.rocps_solved += 1;
        match r.verdict {
            crate::abstraction::Verdict::Enabled { .. } => {}
            crate::abstraction::Verdict::SolverFailure { .. } => stats.solver_failures += 1,
            _ => stats.blocked += 1,
        }
        if !r.enabled {
            refined = true;
        }
        // Enabled ones too: the abstraction counts, per move, the contexts that enable it.
        abs.record(&k, r.clone());
        decided.insert(k, r);
    }
    Decision { refined, timed_out }
}

/// Whether a variant of the tasks has a run in the ROCP abstraction.
#[derive(Debug)]
pub enum Feasibility {
    /// A candidate plan whose every transition the ROCP enabled (not validated).
    Plan(Box<Plan>),
    /// No accepting run: the search's reason.
    NoPlan(NoPlanReason),
    /// Undecided: a limit was hit, or a task could not be lowered (the diagnostic says which).
    Unknown(Box<Diagnostic>),
}

/// Searches the ROCP abstraction with the tasks `tasks` (one per agent, `None` for `true`)
/// instead of the model's, by the same refinement loop as [`synth`] without validation: the
/// transitions already decided are taken from `decided` (and new decisions added to it), those
/// blocked by validation (`invalidated`) stay blocked; only the components with an agent of
/// `only` are searched (all for `None`). Used by the explanations of docs/semantics.md
/// §10 to test a task alone, a subset of conjuncts, or the tasks of one component.
pub fn feasible(
    model: &Model,
    compiled: &[Compiled],
    tasks: &[Option<&mitl::formula::Formula>],
    decided: &mut BTreeMap<TransitionKey, TransitionResult>,
    invalidated: &[Invalidated],
    limits: &SearchLimits,
    only: Option<&[usize]>,
) -> Feasibility {
    feasible_observed(
        model,
        compiled,
        tasks,
        decided,
        invalidated,
        limits,
        only,
        &Silent,
    )
}

/// [`feasible`], reporting each ROCP it decides to `progress`.
#[allow(clippy::too_many_arguments)]
pub fn feasible_observed(
    model: &Model,
    compiled: &[Compiled],
    tasks: &[Option<&mitl::formula::Formula>],
    decided: &mut BTreeMap<TransitionKey, TransitionResult>,
    invalidated: &[Invalidated],
    limits: &SearchLimits,
    only: Option<&[usize]>,
    progress: &dyn Progress,
) -> Feasibility {
    let budget = mitl::Budget::new(Instant::now(), limits.max_seconds, limits.max_memory);
    let tbas = match lower_tasks(model, tasks, &budget) {
        Ok(t) => t,
        Err(d) => return Feasibility::Unknown(Box::new(d)),
    };
    let oracle = RocpOracle::new(model, compiled);
    // Not screened: every transition an explanation may name is then decided by the ROCP and
    // recorded in `decided`, with its verdict.
    let optimistic = OptimisticOracle { model };
    let mut abs = Abstraction::new(&optimistic, &model.grid);
    for (k, r) in decided.iter() {
        abs.record(k, r.clone());
    }
    for x in invalidated {
        abs.block(&x.transition, x.reason.clone());
    }
    let t_start = Instant::now();
    let mut stats = SynthStats::default();
    let mut hint: Option<search::PlanHint> = None;
    let mut cache = search::SearchCache::new(automata(model, &tbas));
    loop {
        let round = SearchLimits {
            max_states: limits.max_states.saturating_sub(stats.product_states),
            max_seconds: limits.max_seconds - t_start.elapsed().as_secs_f64(),
            ..*limits
        };
        let found = if round.max_seconds <= 0.0 {
            Ok(SearchOutcome::LimitReached {
                which: search::Limit::Seconds,
                explored: stats.product_states,
            })
        } else {
            search::search_cached(model, &mut cache, &mut abs, &round, only, hint.as_ref())
        };
        let plan = match found {
            Err(d) => return Feasibility::Unknown(Box::new(d)),
            Ok(SearchOutcome::NoPlan { reason, .. }) => return Feasibility::NoPlan(reason),
            Ok(o @ SearchOutcome::LimitReached { .. }) => {
                let d = o
                    .diagnostic(model)
                    .unwrap_or_else(|| Diagnostic::error("E0603", "search limit reached"));
                return Feasibility::Unknown(Box::new(d));
            }
            Ok(SearchOutcome::Plan(p)) => p,
        };
        stats.product_states += plan.stats.explored;
        let deadline = run_deadline(t_start, limits);
        let decision = decide_candidate(
            model, &plan, &oracle, &mut abs, decided, &mut stats, progress, deadline,
        );
        if decision.timed_out {
            return Feasibility::Unknown(Box::new(rocp_time_limit(
                model,
                limits,
                stats.rocps_solved,
            )));
        }
        if !decision.refined {
            return Feasibility::Plan(Box::new(plan));
        }
        hint = Some(plan.hint);
    }
}

/// Lowers one task per agent (`None` for `true`) to its TBA, under the model's limits.
#[allow(clippy::result_large_err)]
/// The automata of `tasks` (one per agent), built within `budget` (the time and memory left).
pub fn lower_tasks(
    model: &Model,
    tasks: &[Option<&mitl::formula::Formula>],
    budget: &mitl::Budget,
) -> Result<Vec<Option<Tba>>, Diagnostic> {
    let tba_limits = TbaLimits {
        max_locations: model.limits.max_tba_locations.value,
        max_formula_size: model.limits.max_formula_size.value,
    };
    let mut tbas = Vec::with_capacity(model.agents.len());
    for (i, ag) in model.agents.iter().enumerate() {
        match tasks.get(i).copied().flatten() {
            None => tbas.push(None),
            Some(f) => {
                let props: Vec<String> = ag.props.iter().map(|p| p.name.clone()).collect();
                tbas.push(Some(mitl::lower_within(
                    f,
                    &props,
                    &model.timing.step,
                    &tba_limits,
                    budget,
                )?));
            }
        }
    }
    Ok(tbas)
}

/// The search automata of `tbas` (one per agent, `None` for `true`).
pub fn automata<'t>(model: &Model, tbas: &'t [Option<Tba>]) -> Vec<Box<dyn AgentAutomaton + 't>> {
    tbas.iter()
        .map(|t| -> Box<dyn AgentAutomaton + 't> {
            match t {
                Some(t) => Box::new(Interned::new(t, model.timing.step)),
                None => Box::new(Interned::new(&TrueAutomaton, model.timing.step)),
            }
        })
        .collect()
}

/// One search of the product of `tbas` (one per agent, `None` for `true`) over `abs`, of
/// every component, or of those with an agent of `only`.
#[allow(clippy::result_large_err)]
pub fn search_with(
    model: &Model,
    tbas: &[Option<Tba>],
    abs: &mut Abstraction<'_>,
    limits: &SearchLimits,
    only: Option<&[usize]>,
) -> Result<SearchOutcome, Diagnostic> {
    search::search_components(model, automata(model, tbas), abs, limits, only)
}
