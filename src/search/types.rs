//! The search's interface types: its limits and strategy, its outcome, the plan it returns.

use crate::abstraction::AbstractionStats;
use crate::geometry::Hex;
use crate::model::Model;
use crate::rational::Q;
use serde::Serialize;

/// How a coupled component is searched (`docs/search.md`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    /// Plan each agent on its own, compose the runs into a joint lasso, and repair the
    /// conflicts (transitions not enabled in their joint context) by re-planning only the
    /// agents involved; the exact joint search of [`Strategy::Optimal`] when that gives up.
    /// Finds *a* plan, deterministically; "no plan" only from the exact search.
    #[default]
    Decomposed,
    /// The exact joint search for the preferred lasso (earliest loop start, then shortest
    /// cycle, then lexicographically smallest moves). Exponential in the agents with slack.
    Optimal,
}

/// Explicit limits of the search, and its strategy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchLimits {
    /// Product states the search may create, summed over all its passes (the per-agent relaxed
    /// products, every iteration of the prefix search, every cycle search).
    pub max_states: u64,
    /// Wall-clock budget in seconds, checked every 256 states and after every batch of
    /// transition decisions.
    pub max_seconds: f64,
    /// How coupled components are searched.
    pub strategy: Strategy,
    /// Bytes the search's states and the transitions it asks for may take, estimated as they
    /// are created (`limits { max_memory }`).
    pub max_memory: u64,
    /// In the default strategy, the states of an agent's relaxed product built before its
    /// component is searched by subsumption first (`search::RELAXED_FIRST`; docs/search.md
    /// § Fine time).
    pub relaxed_first: u64,
}

impl SearchLimits {
    pub fn from_model(model: &Model) -> SearchLimits {
        SearchLimits {
            max_states: model.limits.max_states.value,
            max_seconds: model.limits.max_seconds.value,
            strategy: Strategy::default(),
            max_memory: model.limits.max_memory.value,
            relaxed_first: super::fine::RELAXED_FIRST,
        }
    }
}

/// Which limit was hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Limit {
    States,
    Seconds,
    Memory,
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
    /// when nonzero, this is not a proof of infeasibility. `states`: the distinct joint
    /// states of the last (complete) pass, the ones that can lie on an accepting lasso; not
    /// the work of earlier passes, of the relaxed products or of a decomposed search.
    Exhausted {
        agents: Vec<usize>,
        solver_failures: u64,
        states: u64,
    },
}

fn is_zero(x: &u64) -> bool {
    *x == 0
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
    /// Coupled components planned by decomposition (`Strategy::Decomposed`).
    pub decomposed: u64,
    /// Components planned by the exact joint search (single agents, `Strategy::Optimal`, and
    /// coupled components where decomposition gave up).
    pub exact: u64,
    /// Conflicts the decomposition repaired by re-planning some agents.
    pub repairs: u64,
    /// Components planned by the subsumption search (fine time: an agent's relaxed product
    /// over `search::RELAXED_FIRST` states; docs/search.md). Left out of JSON when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub subsumption: u64,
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
    /// The joint lassos as the search found them, to start the next search of a refinement
    /// loop from (see [`crate::search::search_hinted`]). Not part of the output.
    #[serde(skip)]
    pub hint: PlanHint,
}

/// The joint lassos of a plan in the search's own terms (cells and interned automaton
/// states), per component: a starting point for the decomposed search of the next round.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlanHint {
    pub(crate) comps: Vec<HintComp>,
}

#[derive(Clone, Debug, PartialEq)]
pub(crate) struct HintComp {
    pub agents: Vec<usize>,
    /// `[initial, cell, tba, …]` at every position.
    pub states: Vec<Vec<u32>>,
    pub loop_start: usize,
}

fn ser_q<S: serde::Serializer>(q: &Q, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&crate::rational::display(q))
}

#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
// A plan is returned once per search; boxing it would only add an indirection.
#[allow(clippy::large_enum_variant)]
pub enum SearchOutcome {
    Plan(Plan),
    NoPlan { explored: u64, reason: NoPlanReason },
    LimitReached { which: Limit, explored: u64 },
}
