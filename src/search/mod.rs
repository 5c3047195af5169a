//! Product (Def. 10) and search for accepting lasso runs (docs/semantics.md §8).
//!
//! The Büchi WTS of each component of the neighbour graph is built on the fly: a joint state
//! holds every agent's cell and TBA state (location with saturated clocks, as the automaton
//! defines it); a joint step moves every agent to an adjacent cell by a transition the
//! [`Abstraction`] enables in that agent's context, and advances every automaton by the delay
//! `T` and the letter of the new cell. Acceptance is generalized Büchi over all agents' sets.
//! Agents in different components are planned independently.
//!
//! The plan found is the *preferred* lasso defined in `docs/search.md`: the earliest loop
//! start, then the shortest cycle, then the lexicographically smallest moves. The search is
//! goal-directed (an admissible, consistent heuristic from each agent's own product with the
//! geometric WTS) and bounded by explicit limits; hitting one is reported as such.

mod decomposed;
mod diagnose;
mod engine;
mod fine;
pub use crate::fx;
mod graph;
mod recheck;
pub mod tba;
pub mod testing;
mod types;

pub use diagnose::exhausted_note;
pub use fine::RELAXED_FIRST;
pub use graph::{cell_labels, cell_letters, components, initial_differs, steps_to};
pub use recheck::{plan_word, recheck, transition_key};
pub use tba::{erase_all, AgentAutomaton, Interned, TrueAutomaton};
use types::HintComp;
pub use types::{
    AgentRun, ComponentPlan, Limit, NoPlanReason, Plan, PlanHint, SearchLimits, SearchOutcome,
    SearchStats, Strategy,
};

use crate::abstraction::Abstraction;
use crate::diag::Diagnostic;
use crate::geometry::Hex;
use crate::mitl::TimedAutomaton;
use crate::model::Model;
use engine::{Budget, CompResult, Engine, Lasso, Stop};

// `Diagnostic` is the project's one error type; it is large but returned once per search.
#[allow(clippy::result_large_err)]
/// Searches the preferred accepting lasso of every component. `automata[i]` is agent `i`'s
/// task automaton (`None`: no task, every run accepted).
pub fn search<A: TimedAutomaton>(
    model: &Model,
    automata: &[Option<&A>],
    abs: &mut Abstraction<'_>,
    limits: &SearchLimits,
) -> Result<SearchOutcome, Diagnostic> {
    let auts = erase_all(automata, &model.timing.step);
    search_erased(model, auts, abs, limits)
}

/// [`search`] over type-erased automata (agents may use automata of different types).
#[allow(clippy::result_large_err)]
pub fn search_erased<'m>(
    model: &'m Model,
    automata: Vec<Box<dyn AgentAutomaton + 'm>>,
    abs: &mut Abstraction<'_>,
    limits: &SearchLimits,
) -> Result<SearchOutcome, Diagnostic> {
    search_components(model, automata, abs, limits, None)
}

/// [`search_erased`] restricted to the components of the neighbour graph that contain an
/// agent of `only` (all components for `None`): the plan has runs for their agents alone.
/// Components are independent (docs/semantics.md §8), so this is the search of those components
/// exactly; the explanations use it to test one component without the others.
#[allow(clippy::result_large_err)]
pub fn search_components<'m>(
    model: &'m Model,
    automata: Vec<Box<dyn AgentAutomaton + 'm>>,
    abs: &mut Abstraction<'_>,
    limits: &SearchLimits,
    only: Option<&[usize]>,
) -> Result<SearchOutcome, Diagnostic> {
    search_hinted(model, automata, abs, limits, only, None)
}

/// [`search_components`], the decomposed search of each coupled component starting from the
/// component's lasso in `hint` (the plan of the previous round of a refinement loop, with
/// the same automata), when it has one: it repairs that lasso's conflicts first. The hint
/// changes which plan is found, never whether one is (the exact search still decides when
/// the decomposition gives up) and never the optimal strategy's answer.
#[allow(clippy::result_large_err)]
pub fn search_hinted<'m>(
    model: &'m Model,
    automata: Vec<Box<dyn AgentAutomaton + 'm>>,
    abs: &mut Abstraction<'_>,
    limits: &SearchLimits,
    only: Option<&[usize]>,
    hint: Option<&PlanHint>,
) -> Result<SearchOutcome, Diagnostic> {
    search_cached(
        model,
        &mut SearchCache::new(automata),
        abs,
        limits,
        only,
        hint,
    )
}

/// The automata of a search and what the search learned of them that does not depend on the
/// abstraction: their interned states and the per-agent relaxed products. Kept across the
/// rounds of a refinement loop ([`search_cached`]), each is built once, and the automaton
/// states of a [`PlanHint`] keep their meaning.
pub struct SearchCache<'m> {
    auts: Vec<Box<dyn AgentAutomaton + 'm>>,
    relaxed: Vec<Option<engine::Relaxed>>,
    /// The agents whose relaxed product was found over `RELAXED_FIRST` states (not built).
    large: Vec<bool>,
}

impl<'m> SearchCache<'m> {
    pub fn new(automata: Vec<Box<dyn AgentAutomaton + 'm>>) -> SearchCache<'m> {
        let n = automata.len();
        SearchCache {
            auts: automata,
            relaxed: (0..n).map(|_| None).collect(),
            large: vec![false; n],
        }
    }
}

/// [`search_hinted`] with the automata and relaxed products of `cache`, which it extends
/// (their states count against `max_states` when they are first built only).
#[allow(clippy::result_large_err)]
pub fn search_cached<'m>(
    model: &'m Model,
    cache: &mut SearchCache<'m>,
    abs: &mut Abstraction<'_>,
    limits: &SearchLimits,
    only: Option<&[usize]>,
    hint: Option<&PlanHint>,
) -> Result<SearchOutcome, Diagnostic> {
    let comps: Vec<Vec<usize>> = components(model)
        .into_iter()
        .filter(|c| {
            only.map(|o| c.iter().any(|g| o.contains(g)))
                .unwrap_or(true)
        })
        .collect();
    let letters = letters_within_limits(model, &cache.auts, &comps)?;
    let mut eng = Engine {
        model,
        grid: &model.grid,
        auts: std::mem::take(&mut cache.auts),
        letters,
        abs,
        budget: Budget::new(limits),
        relaxed: std::mem::take(&mut cache.relaxed),
        strategy: limits.strategy,
        relaxed_first: limits.relaxed_first,
        solver_failed: Default::default(),
    };
    let result = run(&mut eng, &comps, hint, &mut cache.large);
    let explored = eng.budget.explored;
    cache.auts = eng.auts;
    cache.relaxed = eng.relaxed;
    match result {
        Ok(o) => Ok(o),
        Err(Stop::Limit(which)) => Ok(SearchOutcome::LimitReached { which, explored }),
        Err(Stop::Cap) => Err(Diagnostic::error(
            "E0600",
            "internal: a local search budget escaped the decomposed search",
        )),
    }
}

/// Each agent's letters of the cells, after the sizes the product supports are checked: the
/// automata given match the agents, at most 64 propositions per task (E0601) and 64
/// acceptance sets per component (E0602).
#[allow(clippy::result_large_err)]
fn letters_within_limits(
    model: &Model,
    automata: &[Box<dyn AgentAutomaton + '_>],
    comps: &[Vec<usize>],
) -> Result<Vec<Vec<crate::mitl::Letter>>, Diagnostic> {
    let n = model.agents.len();
    if automata.len() != n {
        return Err(Diagnostic::error(
            "E0600",
            format!(
                "internal: {} automata given for {} agents",
                automata.len(),
                n
            ),
        ));
    }
    let mut letters = Vec::with_capacity(n);
    for (i, a) in automata.iter().enumerate() {
        if a.props().len() > 64 {
            let ag = &model.agents[i];
            let d = Diagnostic::error(
                "E0601",
                format!(
                    "the task of agent `{}` uses {} propositions; at most 64 are supported",
                    ag.name,
                    a.props().len()
                ),
            );
            let d = match &ag.task {
                Some(t) => d.at(t.span, "this task"),
                None => d.at(ag.name_span, "this agent"),
            };
            return Err(d.with_help("split the agent's labels into fewer propositions"));
        }
        letters.push(cell_letters(model, i, a.props()));
    }
    for c in comps {
        let sets: usize = c.iter().map(|&g| automata[g].acceptance_sets()).sum();
        if sets > 64 {
            let ag = &model.agents[c[0]];
            return Err(Diagnostic::error(
                "E0602",
                format!(
                    "the coupled agents {} have {} acceptance sets together; at most 64 are supported",
                    c.iter()
                        .map(|&g| format!("`{}`", model.agents[g].name))
                        .collect::<Vec<_>>()
                        .join(", "),
                    sets
                ),
            )
            .at(ag.name_span, "in the component of this agent")
            .with_help("simplify the tasks (each unbounded until adds an acceptance set)"));
        }
    }
    Ok(letters)
}

/// The lasso of one component: the subsumption search first when one of its agents has a
/// `large` relaxed product (then, if it finds none, the relaxed products are built after all);
/// for coupled agents decomposition, then the exact joint search when it gives up; for one
/// agent the exact search.
fn plan_component(
    eng: &mut Engine<'_, '_, '_>,
    comp: &[usize],
    large: &[bool],
    hint: Option<&PlanHint>,
) -> Result<CompResult, Stop> {
    if comp.iter().any(|&g| large[g] && eng.relaxed[g].is_none()) {
        if let Some(lasso) = eng.subsumption(comp)? {
            eng.budget.subsumption += 1;
            return Ok(CompResult::Found(lasso));
        }
        for &g in comp {
            if let Err(reason) = eng.build_relaxed(g)? {
                return Ok(CompResult::None(reason));
            }
        }
    }
    // One agent alone: the exact search is linear in its product and gives the preferred
    // run. Coupled agents: decomposition first, the exact joint search when it gives up.
    let decomposed = if eng.strategy == Strategy::Decomposed && comp.len() > 1 {
        let start = hint.and_then(|h| h.comps.iter().find(|c| c.agents == *comp));
        eng.decomposed(comp, start)?
    } else {
        None
    };
    Ok(match decomposed {
        Some(lasso) => {
            eng.budget.decomposed += 1;
            CompResult::Found(lasso)
        }
        None => {
            eng.budget.exact += 1;
            eng.component(comp)?
        }
    })
}

/// Cheapest test first: each agent's relaxed product, alone on the geometry (its reason when
/// it proves there is no plan). In the default strategy an agent whose relaxed product is
/// over `relaxed_first` states (fine time) is marked `large` and left to the subsumption
/// search of its component.
fn relaxed_products(
    eng: &mut Engine<'_, '_, '_>,
    comps: &[Vec<usize>],
    large: &mut [bool],
) -> Result<Option<NoPlanReason>, Stop> {
    let cap = (eng.strategy == Strategy::Decomposed).then_some(eng.relaxed_first);
    let mut agents: Vec<usize> = comps.iter().flatten().copied().collect();
    agents.sort_unstable();
    for g in agents {
        if cap.is_some() && large[g] && eng.relaxed[g].is_none() {
            continue;
        }
        match eng.build_relaxed_capped(g, cap)? {
            Some(Ok(())) => {}
            Some(Err(reason)) => return Ok(Some(reason)),
            None => large[g] = true,
        }
    }
    Ok(None)
}

/// The run of every agent of `comp` along its lasso.
fn agent_runs(
    eng: &Engine<'_, '_, '_>,
    comp: &[usize],
    lasso: &Lasso,
    runs: &mut [Option<AgentRun>],
) {
    let model = eng.model;
    for (a, &g) in comp.iter().enumerate() {
        let cells: Vec<Hex> = lasso
            .states
            .iter()
            .map(|s| eng.grid.cells()[s[1 + 2 * a] as usize])
            .collect();
        let tba_states = lasso
            .states
            .iter()
            .map(|s| eng.auts[g].describe(s[2 + 2 * a]))
            .collect();
        let labels = cells.iter().map(|&c| cell_labels(model, g, c)).collect();
        runs[g] = Some(AgentRun {
            agent: g,
            name: model.agents[g].name.clone(),
            cells,
            tba_states,
            labels,
            loop_start: lasso.loop_start,
        });
    }
}

fn run(
    eng: &mut Engine<'_, '_, '_>,
    comps: &[Vec<usize>],
    hint: Option<&PlanHint>,
    large: &mut [bool],
) -> Result<SearchOutcome, Stop> {
    let model = eng.model;
    let no_plan = |eng: &Engine, reason| SearchOutcome::NoPlan {
        explored: eng.budget.explored,
        reason,
    };
    if let Some(reason) = relaxed_products(eng, comps, large)? {
        return Ok(no_plan(eng, reason));
    }
    let mut runs: Vec<Option<AgentRun>> = (0..model.agents.len()).map(|_| None).collect();
    let mut shapes = Vec::new();
    let mut hints = Vec::new();
    for comp in comps {
        let lasso = match plan_component(eng, comp, large, hint)? {
            CompResult::None(reason) => return Ok(no_plan(eng, reason)),
            CompResult::Found(lasso) => lasso,
        };
        agent_runs(eng, comp, &lasso, &mut runs);
        shapes.push(ComponentPlan {
            agents: comp.clone(),
            prefix: lasso.loop_start,
            cycle: lasso.states.len() - lasso.loop_start,
        });
        hints.push(HintComp {
            agents: comp.clone(),
            states: lasso.states,
            loop_start: lasso.loop_start,
        });
    }
    let stats = SearchStats {
        explored: eng.budget.explored,
        joint_states: eng.budget.joint,
        relaxed_states: eng.budget.relaxed,
        iterations: eng.budget.iterations,
        cycle_tests: eng.budget.cycle_tests,
        decomposed: eng.budget.decomposed,
        exact: eng.budget.exact,
        repairs: eng.budget.repairs,
        subsumption: eng.budget.subsumption,
        tba_states: eng.auts.iter().map(|a| a.interned()).collect(),
        abstraction: eng.abs.stats(),
    };
    Ok(SearchOutcome::Plan(Plan {
        step: model.timing.step,
        agents: runs.into_iter().flatten().collect(),
        components: shapes,
        stats,
        hint: PlanHint { comps: hints },
    }))
}
