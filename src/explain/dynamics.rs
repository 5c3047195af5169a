//! Class 3 of docs/semantics.md §10: the dynamics block every run. The transitions that were needed
//! and blocked, each with its binding constraint at the spec's spans.
//!
//! "Needed" is made precise by deletion, as for conjuncts: start from every transition of the
//! component the ROCP (or validation) blocked; the search with all of them blocked and every
//! undecided move assumed enabled has no run (that is how synthesis ended). Drop each blocked
//! transition in turn while the rest still leaves no run. What remains is a minimal set of
//! blocked transitions that rules out every run: enabling any one of them (the others blocked)
//! gives the search a candidate run.

use super::conjuncts::{tasks_of, Stopped};
use super::explainer::Explainer;
use crate::abstraction::{TransitionKey, TransitionResult, Verdict};
use crate::diag::Diagnostic;
use crate::mitl::formula::Formula;
use crate::model::Model;
use crate::rocp::report::sig_up;
use crate::rocp::Binding;
use crate::search::SearchOutcome;
use crate::synth::{self, RocpOracle};
use rayon::prelude::*;

/// The most blocked transitions explained one by one (the rest are counted).
const MAX_DETAILED: usize = 6;

/// How a transition reads in a note: "`a` from (0, 5) to (0, 4) (S), with `b` at (1, 1)".
pub fn describe(model: &Model, key: &TransitionKey) -> String {
    let name = |g: usize| model.agents.get(g).map(|a| a.name.as_str()).unwrap_or("?");
    let mut s = format!(
        "`{}` from {} to {} ({})",
        name(key.agent),
        key.cell,
        key.target(),
        key.dir.name()
    );
    let nbrs = model
        .agents
        .get(key.agent)
        .map(|a| a.neighbours.clone())
        .unwrap_or_default();
    if key.initial {
        s.push_str(", from the start positions");
    } else if !nbrs.is_empty() {
        let ctx: Vec<String> = nbrs
            .iter()
            .zip(&key.context)
            .map(|(&j, c)| format!("`{}` at {c}", name(j)))
            .collect();
        s.push_str(&format!(", with {}", ctx.join(", ")));
    }
    s
}

/// Why a blocked transition is blocked, in one line.
pub fn reason(r: &TransitionResult) -> String {
    match &r.verdict {
        Verdict::Blocked { reason } => reason.clone(),
        Verdict::Invalidated { reason } => format!("failed in closed-loop validation: {reason}"),
        Verdict::SolverFailure { status } => format!("solver failure ({status})"),
        Verdict::Enabled { .. } => "enabled".into(),
    }
}

/// The E0607 diagnostic with the transitions whose ROCP the solver did not solve.
pub fn solver_failures(ex: &Explainer<'_>, agents: &[usize], mut base: Diagnostic) -> Diagnostic {
    let failed: Vec<&TransitionKey> = ex
        .decided
        .iter()
        .filter(|(k, r)| {
            agents.contains(&k.agent) && matches!(r.verdict, Verdict::SolverFailure { .. })
        })
        .map(|(k, _)| k)
        .collect();
    for k in failed.iter().take(MAX_DETAILED) {
        let status = match ex.decided.get(*k).map(|r| &r.verdict) {
            Some(Verdict::SolverFailure { status }) => status.as_str(),
            _ => "",
        };
        base = base.with_note(format!(
            "not decided: {} (solver status {status})",
            describe(ex.model, k)
        ));
    }
    if failed.len() > MAX_DETAILED {
        base = base.with_note(format!(
            "and {} more transitions not decided",
            failed.len() - MAX_DETAILED
        ));
    }
    base
}

/// The minimal set of blocked transitions of `agents` that leaves `tasks` without a run.
pub fn needed_blocked(
    ex: &mut Explainer<'_>,
    agents: &[usize],
    tasks: &[Option<Formula>],
) -> Result<Cut, Stopped> {
    let model = ex.model;
    let mut blocked: Vec<(TransitionKey, TransitionResult)> = ex
        .decided
        .iter()
        .filter(|(k, r)| agents.contains(&k.agent) && !r.enabled)
        .map(|(k, r)| (k.clone(), r.clone()))
        .collect();
    for x in &ex.invalidated {
        if agents.contains(&x.transition.agent) {
            blocked.retain(|(k, _)| *k != x.transition);
            blocked.push((
                x.transition.clone(),
                TransitionResult {
                    enabled: false,
                    verdict: Verdict::Invalidated {
                        reason: x.reason.clone(),
                    },
                    payload: None,
                },
            ));
        }
    }
    blocked.sort_by(|a, b| a.0.cmp(&b.0));
    let refs: Vec<Option<&Formula>> = tasks.iter().map(|t| t.as_ref()).collect();
    let tbas =
        synth::lower_tasks(model, &refs, &ex.tba_budget()).map_err(|d| Stopped(d.message))?;
    let has_run = |set: &[usize], ex: &mut Explainer<'_>| -> Result<bool, Stopped> {
        match ex.search_optimistic(&tbas, set.iter().map(|&i| &blocked[i]), agents)? {
            SearchOutcome::NoPlan { reason, .. } => ex.about_component(reason).map(|_| false),
            _ => Ok(true),
        }
    };
    let all: Vec<usize> = (0..blocked.len()).collect();
    if has_run(&all, ex)? {
        // Not blocked by these transitions alone (cannot happen after synthesis ended without
        // a plan on the same tasks; possible for a variant).
        return Ok(Cut {
            transitions: Vec::new(),
            stopped: None,
        });
    }
    let (keep, stopped) = match super::conjuncts::minimal_infeasible_subset(blocked.len(), |s| {
        Ok(!has_run(s, ex)?)
    }) {
        Ok(k) => (k, None),
        Err(p) => (p.keep, Some(p.why)),
    };
    Ok(Cut {
        transitions: keep.into_iter().map(|i| blocked[i].clone()).collect(),
        stopped,
    })
}

/// Blocked transitions that together leave no run: minimal unless the deletion `stopped` at a
/// limit (then still a set that leaves no run).
pub struct Cut {
    pub transitions: Vec<(TransitionKey, TransitionResult)>,
    pub stopped: Option<String>,
}

/// Class 3: the dynamics block every run of `tasks` in the component `agents`. The headline
/// (E0608) names the needed blocked transitions; one diagnostic per ROCP-infeasible one
/// follows (E0540–E0544, with the binding constraint's numbers and spans).
pub fn explain(
    ex: &mut Explainer<'_>,
    agents: &[usize],
    tasks: &[Option<Formula>],
    explored_note: Option<String>,
) -> Vec<Diagnostic> {
    let model = ex.model;
    let whatever = tasks.iter().all(|t| t.is_none());
    let mut d = headline(model, agents, tasks, whatever);
    let blocked_total = ex
        .decided
        .iter()
        .filter(|(k, r)| agents.contains(&k.agent) && !r.enabled)
        .count();
    let mut out = Vec::new();
    match needed_blocked(ex, agents, tasks) {
        Err(Stopped(why)) => {
            d = d.with_note(format!(
                "the needed transitions were not isolated: the deletion stopped at {why}"
            ));
        }
        Ok(cut) if cut.transitions.is_empty() => {
            d = d.with_note("no set of blocked transitions explains it (this is a bug of ours; please report the spec)");
        }
        Ok(Cut {
            transitions: cut,
            stopped,
        }) => {
            let (head, subs) = explain_cut(ex, agents, d, &cut, &stopped, whatever, blocked_total);
            d = head;
            out = subs;
        }
    }
    if let Some(n) = explored_note {
        d = d.with_note(n);
    }
    out.insert(0, d);
    out
}

/// The E0608 headline: the tasks the explanation is about (`tasks`, or, when `whatever`, every
/// task of the component: even the task `true` has no run), labelled, and why the geometry
/// alone is not to blame.
fn headline(
    model: &Model,
    agents: &[usize],
    tasks: &[Option<Formula>],
    whatever: bool,
) -> Diagnostic {
    let name = |g: usize| model.agents.get(g).map(|a| a.name.as_str()).unwrap_or("?");
    // The tasks the explanation is about: `tasks`, or every task of the component when even
    // the task `true` has no run.
    let tasked: Vec<usize> = agents
        .iter()
        .copied()
        .filter(|&g| {
            if whatever {
                model
                    .agents
                    .get(g)
                    .map(|a| a.task.is_some())
                    .unwrap_or(false)
            } else {
                tasks.get(g).map(|t| t.is_some()).unwrap_or(false)
            }
        })
        .collect();
    let whose = tasked
        .iter()
        .map(|&g| format!("`{}`", name(g)))
        .collect::<Vec<_>>()
        .join(", ");
    let all_names = agents
        .iter()
        .map(|&g| format!("`{}`", name(g)))
        .collect::<Vec<_>>()
        .join(", ");
    let mut d = Diagnostic::error(
        "E0608",
        if whatever {
            format!("the dynamics leave {all_names} no run at all, whatever the tasks")
        } else {
            format!("the dynamics block every run that satisfies the task of {whose}")
        },
    );
    for (n, &g) in tasked.iter().enumerate() {
        if let Some(t) = model.agents.get(g).and_then(|a| a.task.as_ref()) {
            d = if n == 0 {
                d.at(t.span, "this task")
            } else {
                d.with_label(t.span, "and this task")
            };
        }
    }
    d.with_note(if whatever {
        "agents move at every step (docs/semantics.md §3), and the ROCP blocks some move that every infinite run needs, even with every task replaced by `true`"
    } else {
        "with every move between adjacent cells allowed the task has runs, so the geometry alone does not rule it out"
    })
}

/// The headline `d` completed with the needed blocked transitions `cut` (the deletion
/// `stopped` or not, of the `blocked_total` the ROCP blocked): their owners, their binding
/// constraints, the input bound that would enable them; and the binding constraints' own
/// diagnostics.
fn explain_cut(
    ex: &mut Explainer<'_>,
    agents: &[usize],
    mut d: Diagnostic,
    cut: &[(TransitionKey, TransitionResult)],
    stopped: &Option<String>,
    whatever: bool,
    blocked_total: usize,
) -> (Diagnostic, Vec<Diagnostic>) {
    let model = ex.model;
    let name = |g: usize| model.agents.get(g).map(|a| a.name.as_str()).unwrap_or("?");
    // For the picture of the explanation (`Focus::blocked`).
    ex.needed.extend(cut.iter().map(|(k, _)| k.clone()));
    let owners: std::collections::BTreeSet<usize> = cut.iter().map(|(k, _)| k.agent).collect();
    if whatever {
        // No task is to blame: point at the agents whose moves are blocked.
        d.primary = None;
        d.secondary.clear();
        for (n, &g) in owners.iter().enumerate() {
            if let Some(ag) = model.agents.get(g) {
                let l = format!("every run needs a blocked move of `{}`", ag.name);
                d = if n == 0 {
                    d.at(ag.name_span, l)
                } else {
                    d.with_label(ag.name_span, l)
                };
            }
        }
    }
    let owners = owners
        .iter()
        .map(|&g| format!("`{}`", name(g)))
        .collect::<Vec<_>>()
        .join(", ");
    d = d.with_note(match stopped {
        None => format!(
            "{} of the {blocked_total} transitions the ROCP decided and blocked {} needed, all of {owners}: every run uses one of them (a minimal set, by deletion: enabling any one of them gives the search a run)",
            cut.len(),
            if cut.len() == 1 { "is" } else { "are" }
        ),
        Some(why) => format!(
            "every run uses one of these {} of the {blocked_total} transitions the ROCP decided and blocked, all of {owners} (the set was not shown minimal: the deletion stopped at {why})",
            cut.len()
        ),
    });
    let (diagnosed, late) = diagnose(ex, cut);
    if late > 0 {
        d = d.with_note(format!(
            "the binding constraints of {late} of these transitions were not diagnosed: the time limit of {} s (`max_seconds`, which bounds the whole run) ran out",
            ex.limits.max_seconds
        ));
    }
    let Bindings {
        mut head,
        subs,
        input_needed,
        all_input,
    } = bindings(model, d, cut, diagnosed);
    if cut.len() > MAX_DETAILED {
        head = head.with_note(format!(
            "and {} more needed transitions",
            cut.len() - MAX_DETAILED
        ));
    }
    if all_input && cut.len() <= MAX_DETAILED && !input_needed.is_empty() {
        head = umax_help(ex, agents, head, cut, &input_needed);
    }
    (head, subs)
}

/// An ROCP and the diagnosis of its infeasibility.
type Diagnosed = (crate::rocp::Problem, crate::rocp::Infeasibility);

/// The binding constraints of the first [`MAX_DETAILED`] transitions of `cut` (each a
/// diagnosis of its ROCP: relaxations and a bisection), in parallel, in the cut's order; and
/// how many were not diagnosed because the run's time budget (`max_seconds`) ran out.
fn diagnose(
    ex: &Explainer<'_>,
    cut: &[(TransitionKey, TransitionResult)],
) -> (Vec<Option<Diagnosed>>, usize) {
    let oracle = RocpOracle::new(ex.model, &ex.compiled);
    // None is started after the run's time budget (`max_seconds`) has run out.
    let deadline = ex.started.checked_add(std::time::Duration::from_secs_f64(
        ex.seconds.clamp(0.0, 1e9),
    ));
    let late = std::sync::atomic::AtomicUsize::new(0);
    let diagnosed: Vec<Option<Diagnosed>> = cut
        .iter()
        .take(MAX_DETAILED)
        .collect::<Vec<_>>()
        .par_iter()
        .map(|(k, _)| {
            // A diagnosis still running at the deadline stops there: not diagnosed.
            match crate::rocp::with_deadline(deadline, || oracle.infeasibility(k)) {
                Some(x) => x,
                None => {
                    late.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    None
                }
            }
        })
        .collect();
    (diagnosed, late.into_inner())
}

/// What the binding constraints of a cut give.
struct Bindings {
    /// The headline with a note per needed transition.
    head: Diagnostic,
    /// One diagnostic per distinct binding constraint (E0540–E0544).
    subs: Vec<Diagnostic>,
    /// The input bound each transition bound by it needs.
    input_needed: Vec<f64>,
    /// Whether every needed transition was diagnosed as bound by the input bound.
    all_input: bool,
}

/// The notes of the needed transitions `cut` on the headline `d`, with their binding
/// constraints where `diagnosed` (the first [`MAX_DETAILED`], in order) has them.
fn bindings(
    model: &Model,
    mut d: Diagnostic,
    cut: &[(TransitionKey, TransitionResult)],
    mut diagnosed: Vec<Option<Diagnosed>>,
) -> Bindings {
    let mut out = Vec::new();
    let mut input_needed: Vec<f64> = Vec::new();
    type Sig = (&'static str, String, Vec<String>, Option<String>);
    let mut same: Vec<(Sig, usize, usize)> = Vec::new();
    let mut all_input = true;
    diagnosed.reverse();
    for (i, (k, r)) in cut.iter().enumerate() {
        let inf = if i < MAX_DETAILED {
            diagnosed.pop().flatten()
        } else {
            None
        };
        let why = match &inf {
            Some((_, inf)) => crate::rocp::report::binding_text_named(model, k.agent, &inf.binding),
            None => reason(r),
        };
        if i < MAX_DETAILED {
            d = d.with_note(format!("needed and blocked: {}: {why}", describe(model, k)));
        }
        match &inf {
            Some((_, x)) => match &x.binding {
                Binding::InputBound { needed, .. } => input_needed.push(*needed),
                _ => all_input = false,
            },
            None => all_input = false,
        }
        if let Some((p, inf)) = inf {
            let mut sub = crate::rocp::report::explain_infeasible(model, k.agent, &p, &inf);
            // One diagnostic per distinct constraint and numbers: the same binding of
            // another needed transition is counted on the first one.
            let what = sub
                .message
                .split(": ")
                .skip(1)
                .collect::<Vec<_>>()
                .join(": ");
            let sig = (sub.code, what, sub.notes.clone(), sub.help.clone());
            match same.iter_mut().find(|(s, _, _)| *s == sig) {
                Some((_, _, n)) => *n += 1,
                None => {
                    sub.message = format!("{} (needed)", sub.message);
                    same.push((sig, out.len(), 0));
                    out.push(sub);
                }
            }
        }
    }
    for (_, at, n) in &same {
        if *n > 0 {
            if let Some(x) = out.get_mut(*at) {
                x.notes.push(format!(
                    "the same constraint, with the same numbers, blocks {n} more of the needed transitions (listed in the E0608 notes)"
                ));
            }
        }
    }
    Bindings {
        head: d,
        subs: out,
        input_needed,
        all_input,
    }
}

/// When every needed transition of `cut` is bound by the input bound: the bounds that enable
/// one and all of them, and, for one agent, whether its tasks have a run with that bound.
fn umax_help(
    ex: &mut Explainer<'_>,
    agents: &[usize],
    d: Diagnostic,
    cut: &[(TransitionKey, TransitionResult)],
    input_needed: &[f64],
) -> Diagnostic {
    let model = ex.model;
    let name = |g: usize| model.agents.get(g).map(|a| a.name.as_str()).unwrap_or("?");
    let most = input_needed.iter().cloned().fold(0.0, f64::max);
    let least = input_needed.iter().cloned().fold(f64::INFINITY, f64::min);
    let range = format!(
        "u_max must be at least {} to enable one of them, and at least {} to enable all {}",
        sig_up(least, 4),
        sig_up(most, 4),
        input_needed.len()
    );
    let ids: std::collections::BTreeSet<usize> = cut.iter().map(|(k, _)| k.agent).collect();
    let single = (ids.len() == 1)
        .then(|| ids.iter().next().copied())
        .flatten();
    let retry = single.map(|g| (g, with_umax(ex, agents, g, most)));
    match retry {
        Some((g, Ok(true))) => d.with_note(format!("every needed transition is bound by the input bound: {range}")).with_help(format!(
            "with `umax = {}` for `{}` the tasks have a run in the abstraction the ROCP decides (searched again with that bound; synthesis then validates the run)",
            sig_up(most, 4),
            name(g)
        )),
        Some((g, Ok(false))) => d.with_help(format!(
            "every needed transition is bound by the input bound: {range}; with `umax = {}` for `{}` the tasks still have no run (searched again with that bound: other transitions are then needed)",
            sig_up(most, 4),
            name(g)
        )),
        _ => d.with_help(format!(
            "every needed transition is bound by the input bound: {range} (other transitions may then be needed)"
        )),
    }
}

/// Whether the model's tasks of the component `agents` have a run in the ROCP abstraction when
/// agent `g`'s input bound is `umax` (a fresh abstraction: every decision depends on it).
fn with_umax(
    ex: &mut Explainer<'_>,
    agents: &[usize],
    g: usize,
    umax: f64,
) -> Result<bool, Stopped> {
    ex.spend()?;
    let mut m = ex.model.clone();
    match m.agents.get_mut(g) {
        Some(a) => a.umax = umax,
        None => return Err(Stopped("no such agent".into())),
    }
    let owned = tasks_of(&m, agents, None);
    let tasks: Vec<Option<&Formula>> = owned.iter().map(|t| t.as_ref()).collect();
    let mut decided = std::collections::BTreeMap::new();
    match synth::feasible(
        &m,
        &ex.compiled,
        &tasks,
        &mut decided,
        &[],
        &ex.limits(),
        Some(agents),
    ) {
        synth::Feasibility::Plan(_) => Ok(true),
        synth::Feasibility::NoPlan(_) => Ok(false),
        synth::Feasibility::Unknown(d) => Err(Stopped(d.message)),
    }
}
