//! Fine time: the subsumption search of a component (docs/search.md, "Fine time").
//!
//! When an agent's relaxed product (its automaton times the geometric WTS, every valuation
//! enumerated) is larger than [`RELAXED_FIRST`] states, the default search does not build it
//! first. It looks for an accepting lasso of the component's product breadth-first, storing
//! a joint state only when no stored one with the same cells and locations simulates it (LU
//! simulation of the clock valuations, `crate::subsume`), and closes a cycle at a state that
//! simulates one of its ancestors. The lasso it returns is made of real steps of the product,
//! each enabled in its context by the abstraction, so it is re-checked and validated like any
//! other. When it ends without a lasso, which proves nothing, the complete relaxed products
//! are built and the exact searches decide as they always have.

use super::engine::{
    joint_acc, state_bytes, Budget, Comp, Engine, Lasso, Move, Prune, Stop, CHUNK, INF,
};
use super::tba::AgentAutomaton;
use crate::subsume::{Forest, Insert, Unclosed};
use std::hash::Hasher;

/// The states of one agent's relaxed product built before the default search turns to the
/// subsumption search instead (more than every spec of `specs/` and `tests/synth/` needs).
pub const RELAXED_FIRST: u64 = 65_536;

/// Rounds of replay allowed to close a cycle into a lasso ([`Forest::close`]).
const MAX_ROUNDS: usize = 1 << 12;

/// Whether joint state `b` simulates `a`: same step-0 flag, same cells, and each agent's
/// automaton state simulated.
fn joint_sim(
    auts: &[Box<dyn AgentAutomaton + '_>],
    agents: &[usize],
    a: &[u32],
    b: &[u32],
) -> bool {
    a[0] == b[0]
        && agents.iter().enumerate().all(|(x, &g)| {
            a[1 + 2 * x] == b[1 + 2 * x] && auts[g].simulated_by(a[2 + 2 * x], b[2 + 2 * x])
        })
}

/// The class of a joint state: the flag, the cells and each automaton state's class.
fn joint_class(auts: &[Box<dyn AgentAutomaton + '_>], agents: &[usize], s: &[u32]) -> u64 {
    let mut h = crate::fx::FxHasher::default();
    h.write_u32(s[0]);
    for (x, &g) in agents.iter().enumerate() {
        h.write_u32(s[1 + 2 * x]);
        h.write_u64(auts[g].sim_class(s[2 + 2 * x]));
    }
    h.finish()
}

/// Offers joint state `t`, reached from `parent`, to the forest; a stored state counts
/// against the budget.
fn offer(
    auts: &[Box<dyn AgentAutomaton + '_>],
    comp: &Comp,
    budget: &mut Budget,
    forest: &mut Forest<Vec<u32>, ()>,
    parent: Option<u32>,
    t: &[u32],
) -> Result<(), Stop> {
    let agents = &comp.agents;
    let (class, acc) = (joint_class(auts, agents, t), joint_acc(auts, comp, t));
    let label = parent.map(|_| ());
    let ins = forest.insert(parent, label, t.to_vec(), class, acc, |a, b| {
        joint_sim(auts, agents, a, b)
    });
    if let Insert::New(_) = ins {
        budget.tick()?;
        budget.joint += 1;
    }
    Ok(())
}

/// Every move is a candidate (no heuristic prunes; agents whose relaxed product is built
/// still drop the moves to states that reach no accepting cycle, which is exact).
const ALL: Prune = Prune::Goal(INF - 1);

impl Engine<'_, '_, '_> {
    /// A lasso of the component found by the subsumption search, `None` when the search
    /// ends without one (which is no verdict).
    pub(crate) fn subsumption(&mut self, agents: &[usize]) -> Result<Option<Lasso>, Stop> {
        let comp = self.make_comp(agents);
        let stride = 1 + 2 * agents.len();
        // A stored state: its key twice (the list and the index), its tree entries (parent,
        // acceptance, label), its slot in a class bucket and a few edges.
        self.budget.state_bytes = 2 * state_bytes(stride) + 64;
        let mut buf = Vec::new();
        let starts = self.initial_joint_states(&comp, agents, &mut buf)?;
        let mut forest: Forest<Vec<u32>, ()> = Forest::new();
        for s in &starts {
            offer(&self.auts, &comp, &mut self.budget, &mut forest, None, s)?;
        }
        loop {
            let mut ids = Vec::with_capacity(CHUNK);
            while ids.len() < CHUNK {
                match forest.next_to_expand() {
                    Some(i) => ids.push(i),
                    None => break,
                }
            }
            if forest.look_due(ids.is_empty()) {
                if let Some(cycle) = forest.accepting_cycle(comp.full) {
                    return self.close_cycle(&comp, &forest, &cycle);
                }
            }
            if ids.is_empty() {
                return Ok(None);
            }
            let states: Vec<Vec<u32>> = ids.iter().map(|&i| forest.node(i).clone()).collect();
            let moves = self.batch_moves(&comp, &states, &vec![ALL; states.len()])?;
            for (&i, per) in ids.iter().zip(&moves) {
                self.offer_successors(&comp, &mut forest, i, per, &mut buf)?;
            }
        }
    }

    /// Offers every successor of stored state `i` to the forest.
    fn offer_successors(
        &mut self,
        comp: &Comp,
        forest: &mut Forest<Vec<u32>, ()>,
        i: u32,
        per: &[Vec<Move>],
        buf: &mut Vec<u32>,
    ) -> Result<(), Stop> {
        let (auts, budget) = (&self.auts, &mut self.budget);
        Self::each_successor(per, buf, |t| {
            offer(auts, comp, budget, forest, Some(i), t)?;
            Ok(false)
        })?;
        Ok(())
    }

    /// The real lasso of `cycle` (stored ids, [`Forest::accepting_cycle`]): the tree path to
    /// its first state, then its steps replayed ([`Forest::close`]); `None` when the replay
    /// fails, which is no verdict either.
    fn close_cycle(
        &mut self,
        comp: &Comp,
        forest: &Forest<Vec<u32>, ()>,
        cycle: &[u32],
    ) -> Result<Option<Lasso>, Stop> {
        let mut buf = Vec::new();
        let closed = forest.close(
            cycle,
            |q: &Vec<u32>, p: &Vec<u32>| -> Result<Option<(Vec<u32>, ())>, Stop> {
                let moves = self.batch_moves(comp, std::slice::from_ref(q), &[ALL])?;
                let mut hit = None;
                let auts = &self.auts;
                Self::each_successor(&moves[0], &mut buf, |n| {
                    if joint_sim(auts, &comp.agents, p, n) {
                        hit = Some(n.to_vec());
                        return Ok(true);
                    }
                    Ok(false)
                })?;
                Ok(hit.map(|n| (n, ())))
            },
            MAX_ROUNDS,
        );
        match closed {
            Ok(l) => Ok(Some(Lasso {
                states: l.states,
                loop_start: l.loop_start,
            })),
            Err(Unclosed::Stop(e)) => Err(e),
            Err(Unclosed::Failed) => Ok(None),
        }
    }
}
