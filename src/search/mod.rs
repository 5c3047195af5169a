//! Product (Def. 10) and search for accepting lasso runs (SEMANTICS §8).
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

mod engine;
pub mod fx;
mod recheck;
pub mod tba;
pub mod testing;

pub use recheck::{plan_word, recheck, transition_key};
pub use tba::{erase_all, AgentAutomaton, Interned, TrueAutomaton};

use crate::abstraction::{Abstraction, AbstractionStats};
use crate::diag::Diagnostic;
use crate::geometry::Hex;
use crate::mitl::{Letter, TimedAutomaton};
use crate::model::Model;
use crate::rational::Q;
use engine::{Budget, CompResult, Engine, Stop};
use serde::Serialize;
use std::time::Instant;

/// Explicit limits of the search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchLimits {
    /// Product states the search may create, summed over all its passes (the per-agent relaxed
    /// products, every iteration of the prefix search, every cycle search).
    pub max_states: u64,
    /// Wall-clock budget in seconds, checked every 256 states and after every batch of
    /// transition decisions.
    pub max_seconds: f64,
}

impl SearchLimits {
    pub fn from_model(model: &Model) -> SearchLimits {
        SearchLimits {
            max_states: model.limits.max_states.value,
            max_seconds: model.limits.max_seconds.value,
        }
    }
}

/// Which limit was hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Limit {
    States,
    Seconds,
}

/// Why no plan exists (in the abstraction as decided so far).
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NoPlanReason {
    /// The agent's start position is in no cell of W.
    StartOutside { agent: usize },
    /// The agent's automaton has no initial state for the letter of its start cell.
    NoInitialState { agent: usize },
    /// Even if every move between adjacent cells of W were enabled, the agent's product has
    /// no accepting run: the task is unsatisfiable on the geometry alone (or in itself).
    GeometryAlone { agent: usize },
    /// Every joint product state of the component that can lie on an accepting lasso was
    /// explored. `solver_failures` transitions counted as absent because the solver failed:
    /// when nonzero, this is not a proof of infeasibility.
    Exhausted {
        agents: Vec<usize>,
        solver_failures: u64,
    },
}

/// Counters of a search.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SearchStats {
    /// All product states created (`joint + relaxed`), the quantity `max_states` bounds.
    pub explored: u64,
    /// Joint product states created, summed over the passes.
    pub joint_states: u64,
    /// States of the per-agent relaxed products.
    pub relaxed_states: u64,
    /// Iterations of the prefix search (bounds tried), over all components.
    pub iterations: u64,
    /// Cycle searches started.
    pub cycle_tests: u64,
    /// Interned TBA states per agent.
    pub tba_states: Vec<usize>,
    /// The abstraction's counters after the search.
    pub abstraction: AbstractionStats,
}

/// The run of one agent: positions `0..n` at times `μ·T`, then forever the cycle
/// `loop_start..n` (position `n − 1` is followed by `loop_start`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AgentRun {
    pub agent: usize,
    pub name: String,
    pub cells: Vec<Hex>,
    /// The automaton state at each position (its debug text).
    pub tba_states: Vec<String>,
    /// The agent's propositions true at each position, in declaration order.
    pub labels: Vec<Vec<String>>,
    pub loop_start: usize,
}

impl AgentRun {
    pub fn len(&self) -> usize {
        self.cells.len()
    }
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
    pub fn cycle_len(&self) -> usize {
        self.cells.len() - self.loop_start
    }
    /// The cell at any step `μ`, unrolling the cycle.
    pub fn cell_at(&self, mu: usize) -> Hex {
        self.cells[self.index_at(mu)]
    }
    /// The position of step `μ` in `cells`.
    pub fn index_at(&self, mu: usize) -> usize {
        let n = self.cells.len();
        if mu < n {
            mu
        } else {
            self.loop_start + (mu - self.loop_start) % (n - self.loop_start)
        }
    }
}

/// A component of the neighbour graph and the shape of its lasso.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ComponentPlan {
    pub agents: Vec<usize>,
    pub prefix: usize,
    pub cycle: usize,
}

/// A plan: one lasso run per agent. Agents of one component share the lasso's shape.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Plan {
    /// The transition time `T`; position `μ` is at time `μ·T`.
    #[serde(serialize_with = "ser_q")]
    pub step: Q,
    pub agents: Vec<AgentRun>,
    pub components: Vec<ComponentPlan>,
    pub stats: SearchStats,
}

fn ser_q<S: serde::Serializer>(q: &Q, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&crate::rational::display(q))
}

#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum SearchOutcome {
    Plan(Plan),
    NoPlan { explored: u64, reason: NoPlanReason },
    LimitReached { which: Limit, explored: u64 },
}

/// Components of the (symmetrized) neighbour graph: each sorted, ordered by smallest agent.
pub fn components(model: &Model) -> Vec<Vec<usize>> {
    let n = model.agents.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for (i, a) in model.agents.iter().enumerate() {
        for &j in &a.neighbours {
            if j < n {
                let (ri, rj) = (find(&mut parent, i), find(&mut parent, j));
                if ri != rj {
                    parent[ri.max(rj)] = ri.min(rj);
                }
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for i in 0..n {
        let r = find(&mut parent, i);
        groups.entry(r).or_default().push(i);
    }
    let mut out: Vec<Vec<usize>> = groups.into_values().collect();
    out.sort();
    out
}

/// Whether the first step of a component differs from later ones: some agent of it does not
/// start at its cell's centre (then the transitions at `k = 0` are asked with
/// `TransitionKey::initial` set, and the lasso cannot loop back to position 0).
pub fn initial_differs(model: &Model, agents: &[usize]) -> bool {
    agents.iter().any(|&g| {
        let ag = &model.agents[g];
        let c = model.grid.center(ag.start_cell);
        (c[0] - ag.start[0]).abs() > 1e-12 * (1.0 + c[0].abs())
            || (c[1] - ag.start[1]).abs() > 1e-12 * (1.0 + c[1].abs())
    })
}

/// The letter of every cell for agent `agent` over the automaton's propositions: bit `k` is
/// set iff the agent's proposition named `props[k]` labels the cell.
pub fn cell_letters(model: &Model, agent: usize, props: &[String]) -> Vec<Letter> {
    let grid = &model.grid;
    let mut out = vec![0 as Letter; grid.len()];
    let ag = &model.agents[agent];
    for (k, name) in props.iter().enumerate().take(64) {
        for p in ag.props.iter().filter(|p| &p.name == name) {
            for &c in &p.cells {
                if let Some(i) = grid.index_of(c) {
                    out[i] |= 1 << k;
                }
            }
        }
    }
    out
}

/// The agent's propositions that label `cell`, in declaration order.
pub fn cell_labels(model: &Model, agent: usize, cell: Hex) -> Vec<String> {
    model.agents[agent]
        .props
        .iter()
        .filter(|p| p.cells.binary_search(&cell).is_ok())
        .map(|p| p.name.clone())
        .collect()
}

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
/// Components are independent (SEMANTICS §8), so this is the search of those components
/// exactly; the explanations use it to test one component without the others.
#[allow(clippy::result_large_err)]
pub fn search_components<'m>(
    model: &'m Model,
    automata: Vec<Box<dyn AgentAutomaton + 'm>>,
    abs: &mut Abstraction<'_>,
    limits: &SearchLimits,
    only: Option<&[usize]>,
) -> Result<SearchOutcome, Diagnostic> {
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
    let comps: Vec<Vec<usize>> = components(model)
        .into_iter()
        .filter(|c| {
            only.map(|o| c.iter().any(|g| o.contains(g)))
                .unwrap_or(true)
        })
        .collect();
    for c in &comps {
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
    let mut eng = Engine {
        model,
        grid: &model.grid,
        auts: automata,
        letters,
        abs,
        budget: Budget {
            start: Instant::now(),
            max_states: limits.max_states,
            max_seconds: limits.max_seconds,
            explored: 0,
            joint: 0,
            relaxed: 0,
            iterations: 0,
            cycle_tests: 0,
        },
        relaxed: (0..n).map(|_| None).collect(),
    };
    match run(&mut eng, &comps) {
        Ok(o) => Ok(o),
        Err(Stop::Limit(which)) => Ok(SearchOutcome::LimitReached {
            which,
            explored: eng.budget.explored,
        }),
    }
}

fn run(eng: &mut Engine<'_, '_>, comps: &[Vec<usize>]) -> Result<SearchOutcome, Stop> {
    let model = eng.model;
    let n = model.agents.len();
    // Cheapest test first: each agent alone on the geometry.
    let mut agents: Vec<usize> = comps.iter().flatten().copied().collect();
    agents.sort_unstable();
    for g in agents {
        if let Err(reason) = eng.build_relaxed(g)? {
            return Ok(SearchOutcome::NoPlan {
                explored: eng.budget.explored,
                reason,
            });
        }
    }
    let mut runs: Vec<Option<AgentRun>> = (0..n).map(|_| None).collect();
    let mut shapes = Vec::new();
    for comp in comps {
        match eng.component(comp)? {
            CompResult::None(reason) => {
                return Ok(SearchOutcome::NoPlan {
                    explored: eng.budget.explored,
                    reason,
                })
            }
            CompResult::Found(lasso) => {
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
                shapes.push(ComponentPlan {
                    agents: comp.clone(),
                    prefix: lasso.loop_start,
                    cycle: lasso.states.len() - lasso.loop_start,
                });
            }
        }
    }
    let stats = SearchStats {
        explored: eng.budget.explored,
        joint_states: eng.budget.joint,
        relaxed_states: eng.budget.relaxed,
        iterations: eng.budget.iterations,
        cycle_tests: eng.budget.cycle_tests,
        tba_states: eng.auts.iter().map(|a| a.interned()).collect(),
        abstraction: eng.abs.stats(),
    };
    Ok(SearchOutcome::Plan(Plan {
        step: model.timing.step,
        agents: runs.into_iter().flatten().collect(),
        components: shapes,
        stats,
    }))
}

impl SearchOutcome {
    /// The diagnostic for an outcome without a plan (`None` for a plan).
    pub fn diagnostic(&self, model: &Model) -> Option<Diagnostic> {
        let name = |g: usize| {
            model
                .agents
                .get(g)
                .map(|a| a.name.clone())
                .unwrap_or_else(|| format!("#{g}"))
        };
        match self {
            SearchOutcome::Plan(_) => None,
            SearchOutcome::LimitReached { which, explored } => {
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
                });
                Some(match setting {
                    Some(sp) => d.at(*sp, "this limit"),
                    None => d,
                })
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
                    let ag = &model.agents[*agent];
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
                NoPlanReason::Exhausted {
                    agents,
                    solver_failures,
                } => {
                    let names = agents
                        .iter()
                        .map(|&g| format!("`{}`", name(g)))
                        .collect::<Vec<_>>()
                        .join(", ");
                    let first = &model.agents[agents[0]];
                    let mut d = if *solver_failures > 0 {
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
                    d.with_note(exhausted_note(*explored))
                }
            }),
        }
    }
}

/// The note of an exhausted search: how many product states it explored.
pub fn exhausted_note(explored: u64) -> String {
    format!("every reachable joint product state explored ({explored} states)")
}

/// Hex steps from `from` to the nearest cell of `targets` over the cells of W, every move
/// between adjacent cells allowed (breadth-first). `None` when no target is reachable.
pub fn steps_to(grid: &crate::geometry::Grid, from: Hex, targets: &[Hex]) -> Option<u32> {
    let mut dist: std::collections::BTreeMap<Hex, u32> = std::collections::BTreeMap::new();
    let mut queue = std::collections::VecDeque::new();
    dist.insert(from, 0);
    queue.push_back(from);
    while let Some(h) = queue.pop_front() {
        let d = dist[&h];
        if targets.binary_search(&h).is_ok() {
            return Some(d);
        }
        for dir in crate::geometry::Dir::ALL {
            if let Some(n) = grid.neighbour(h, dir) {
                if let std::collections::btree_map::Entry::Vacant(e) = dist.entry(n) {
                    e.insert(d + 1);
                    queue.push_back(n);
                }
            }
        }
    }
    None
}
