//! Search for an accepting lasso with subsumption (docs/search.md, "Fine time"): a state
//! simulated by one already stored is not stored again, and cycles are found in the graph of
//! the steps *down* the simulation.
//!
//! The graph is finite and `sim(a, b)` ("`b` simulates `a`") is a simulation preorder that
//! keeps acceptance: every step of `a` is matched by a step of `b` whose target simulates the
//! target of `a`'s (`TimedAutomaton::simulated_by`: LU simulation of clock valuations in
//! ticks).
//!
//! A [`Forest`] stores states breadth-first, each with the tree step that first reached it, and
//! for every step `p → t` it is offered an edge `p ⇒ r` to every stored `r` that `t`
//! simulates (`t` itself when it is stored).
//! - **Sound.** Along a cycle `r_0 ⇒ r_1 ⇒ … ⇒ r_k = r_0` of such edges, a real state `q`
//!   that simulates `r_i` has a step to a state that simulates `r_{i+1}`. Replaying the cycle
//!   from `r_0` ([`close`]) gives real states that simulate `r_0, r_1, …` in turn, rounds
//!   after rounds; the graph is finite, so some round starts where an earlier one did, and
//!   the rounds between are a real cycle through the same locations, so it meets the same
//!   acceptance sets. The lasso returned is made of real steps only. (Edges *up* the
//!   simulation, to a stored state that simulates `t`, would not be sound: `t` cannot follow
//!   what the stronger state does.)
//! - **Not complete.** A state dropped because another simulates it may be the only one on
//!   an accepting cycle (Herbreteau, Srivathsan, Tran, Walukiewicz 2016), so a search that
//!   ends without a cycle proves nothing: its callers then run their exhaustive search, which
//!   alone may conclude that there is no lasso.
//!
//! The stored states are numbered in the breadth-first order of insertion and every choice
//! takes the smallest number, so the result depends only on the order of the successors the
//! caller gives.

use crate::fx::{self, FxHashMap};
use std::hash::Hash;

/// What [`Forest::insert`] did with a state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Insert {
    /// Stored under this id.
    New(u32),
    /// Simulated by a stored state: not stored.
    Covered,
}

/// The states found so far: a tree of first discoveries, and the edges down the simulation.
pub struct Forest<N, L> {
    nodes: Vec<N>,
    /// The label of the step that first reached the node (`None` for a start).
    labels: Vec<Option<L>>,
    parent: Vec<u32>,
    acc: Vec<u64>,
    /// `p ⇒ r` edges, by `p`, deduplicated.
    down: Vec<Vec<u32>>,
    /// Exact states, for the common case of a state found again.
    ids: FxHashMap<N, u32>,
    /// Stored states by class, the candidates for simulation (dead ones removed).
    buckets: FxHashMap<u64, Vec<u32>>,
    /// A state not yet expanded that a later state simulates: it is never expanded.
    dead: Vec<bool>,
    /// The next state to expand (every state below it is expanded or dead).
    cursor: usize,
    /// The size at which [`Forest::look_due`] next says yes.
    look: usize,
}

/// The first look for a cycle comes at this many stored states, each later one at a quarter
/// more: the searches for cycles (linear in the states and edges) cost at most about five
/// times what the last one does.
const FIRST_LOOK: usize = 1 << 10;

const NONE: u32 = u32::MAX;

impl<N: Clone + Eq + Hash, L: Clone> Forest<N, L> {
    pub fn new() -> Forest<N, L> {
        Forest {
            nodes: Vec::new(),
            labels: Vec::new(),
            parent: Vec::new(),
            acc: Vec::new(),
            down: Vec::new(),
            ids: fx::map(),
            buckets: fx::map(),
            dead: Vec::new(),
            cursor: 0,
            look: FIRST_LOOK,
        }
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Whether it is time to look for an accepting cycle ([`Forest::accepting_cycle`]):
    /// always once nothing is left to expand (`exhausted`), else at [`FIRST_LOOK`] stored
    /// states and then each time the states have grown by a quarter.
    pub fn look_due(&mut self, exhausted: bool) -> bool {
        let n = self.nodes.len();
        if exhausted || n >= self.look {
            self.look = n + n / 4 + 1;
            return true;
        }
        false
    }

    /// Edges down the simulation recorded so far.
    pub fn edges(&self) -> usize {
        self.down.iter().map(Vec::len).sum()
    }

    pub fn node(&self, id: u32) -> &N {
        &self.nodes[id as usize]
    }

    /// The next state to expand, in insertion (breadth-first) order; dead ones are passed over.
    pub fn next_to_expand(&mut self) -> Option<u32> {
        while self.cursor < self.nodes.len() {
            let i = self.cursor;
            self.cursor += 1;
            if !self.dead[i] {
                return Some(i as u32);
            }
        }
        None
    }

    fn edge(&mut self, p: Option<u32>, r: u32) {
        if let Some(p) = p {
            let out = &mut self.down[p as usize];
            if !out.contains(&r) {
                out.push(r);
            }
        }
    }

    /// Offers the state `n` of class `class` (states of different classes are never
    /// compared), with acceptance mask `acc`, reached from `parent` by `label`.
    /// `sim(a, b)`: `b` simulates `a`.
    pub fn insert(
        &mut self,
        parent: Option<u32>,
        label: Option<L>,
        n: N,
        class: u64,
        acc: u64,
        sim: impl Fn(&N, &N) -> bool,
    ) -> Insert {
        if let Some(&r) = self.ids.get(&n) {
            self.edge(parent, r);
            return Insert::Covered;
        }
        let bucket = self.buckets.entry(class).or_default();
        let mut below = Vec::new();
        let mut covered = false;
        for &r in bucket.iter() {
            let x = &self.nodes[r as usize];
            if sim(x, &n) {
                below.push(r);
            } else if !covered && sim(&n, x) {
                covered = true;
            }
        }
        // Stored states not yet expanded that `n` simulates are dropped (not when `n` is
        // covered: then both are equivalent and the older one stays).
        let id = self.nodes.len() as u32;
        if !covered {
            let cursor = self.cursor as u32;
            let dead = &mut self.dead;
            bucket.retain(|&r| {
                if r >= cursor && below.contains(&r) {
                    dead[r as usize] = true;
                    false
                } else {
                    true
                }
            });
            bucket.push(id);
        }
        for r in below {
            self.edge(parent, r);
        }
        if covered {
            return Insert::Covered;
        }
        self.ids.insert(n.clone(), id);
        self.nodes.push(n);
        self.labels.push(label);
        self.parent.push(parent.unwrap_or(NONE));
        self.acc.push(acc);
        self.down.push(Vec::new());
        self.dead.push(false);
        self.edge(parent, id);
        Insert::New(id)
    }

    /// The tree path from a start to `id`, as ids.
    pub fn path(&self, id: u32) -> Vec<u32> {
        let mut out = vec![id];
        let mut x = id;
        while self.parent[x as usize] != NONE {
            x = self.parent[x as usize];
            out.push(x);
        }
        out.reverse();
        out
    }

    /// The label of the step that first reached `id`.
    pub fn label(&self, id: u32) -> Option<&L> {
        self.labels[id as usize].as_ref()
    }

    /// The real lasso of `cycle` ([`Forest::accepting_cycle`]): the tree path to its first
    /// state, with the labels into them, then [`close`].
    pub fn close<E>(
        &self,
        cycle: &[u32],
        step: impl FnMut(&N, &N) -> Result<Option<(N, L)>, E>,
        max_rounds: usize,
    ) -> Result<Lasso<N, L>, Unclosed<E>> {
        let Some(&r0) = cycle.first() else {
            return Err(Unclosed::Failed);
        };
        let prefix = self
            .path(r0)
            .iter()
            .map(|&v| (self.node(v).clone(), self.label(v).cloned()))
            .collect();
        let targets: Vec<N> = cycle.iter().map(|&v| self.node(v).clone()).collect();
        replay(prefix, &targets, step, max_rounds)
    }

    /// A cycle of edges down the simulation that meets every set of `full`: `r_0, …, r_k`
    /// with `r_k = r_0` and `k ≥ 1`, from the strongly connected component with the
    /// smallest state, through the sets in order; `None` if there is none yet.
    pub fn accepting_cycle(&self, full: u64) -> Option<Vec<u32>> {
        let n = self.nodes.len();
        let comp = tarjan_by(n, |v, i| self.down[v].get(i).copied());
        let ncomp = comp.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
        let mut mask = vec![0u64; ncomp];
        let mut size = vec![0u32; ncomp];
        let mut least = vec![NONE; ncomp];
        for (v, &cv) in comp.iter().enumerate() {
            let c = cv as usize;
            mask[c] |= self.acc[v];
            size[c] += 1;
            least[c] = least[c].min(v as u32);
        }
        let looped = |c: usize| {
            size[c] >= 2 || {
                let v = least[c];
                self.down[v as usize].contains(&v)
            }
        };
        let c = (0..ncomp)
            .filter(|&c| mask[c] & full == full && looped(c))
            .min_by_key(|&c| least[c])?;
        let inside = |v: u32| comp[v as usize] as usize == c;
        let r0 = least[c];
        let mut cycle = vec![r0];
        let mut cur = r0;
        let mut seen = self.acc[r0 as usize];
        for k in 0..64 {
            let bit = 1u64 << k;
            if full & bit == 0 || seen & bit != 0 {
                continue;
            }
            let steps = self.bfs(cur, |v| self.acc[v as usize] & bit != 0, &inside)?;
            for &v in &steps {
                seen |= self.acc[v as usize];
            }
            cur = *steps.last()?;
            cycle.extend(steps);
        }
        cycle.extend(self.bfs(cur, |v| v == r0, &inside)?);
        Some(cycle)
    }

    /// The shortest path of at least one edge from `from` to a node meeting `goal`, through
    /// nodes meeting `inside`: its nodes after `from`.
    fn bfs(
        &self,
        from: u32,
        goal: impl Fn(u32) -> bool,
        inside: &impl Fn(u32) -> bool,
    ) -> Option<Vec<u32>> {
        let mut parent: FxHashMap<u32, u32> = fx::map();
        let mut queue = std::collections::VecDeque::from([from]);
        while let Some(v) = queue.pop_front() {
            for &w in &self.down[v as usize] {
                if !inside(w) || parent.contains_key(&w) {
                    continue;
                }
                parent.insert(w, v);
                if goal(w) {
                    // parents lead back to `from` (the root of the first discoveries)
                    let mut out = vec![w];
                    let mut x = w;
                    while let Some(&p) = parent.get(&x) {
                        if p == from {
                            break;
                        }
                        out.push(p);
                        x = p;
                    }
                    out.reverse();
                    return Some(out);
                }
                queue.push_back(w);
            }
        }
        None
    }
}

impl<N: Clone + Eq + Hash, L: Clone> Default for Forest<N, L> {
    fn default() -> Self {
        Forest::new()
    }
}

/// A lasso of real steps: states `0 … n−1`, the label of the step into each (none for the
/// first), the loop start, and the label of the step from the last back to the loop start.
#[derive(Clone, Debug)]
pub struct Lasso<N, L> {
    pub states: Vec<N>,
    pub labels: Vec<Option<L>>,
    pub loop_start: usize,
    pub closing: Option<L>,
}

/// Why [`close`] stopped without a lasso.
#[derive(Debug)]
pub enum Unclosed<E> {
    /// The caller's error (a limit of its search).
    Stop(E),
    /// No step of a replay simulated the state it replays (the preorder is not a simulation,
    /// an internal error), or more than `max_rounds` rounds were replayed.
    Failed,
}

/// The real lasso of a cycle `r_0 ⇒ … ⇒ r_k = r_0` ([`Forest::accepting_cycle`]): `prefix`
/// (real states with the labels into them) ends at a state that simulates `r_0`; the cycle is
/// replayed from it, `step(q, r)` giving a successor of `q` that simulates `r` (and its label),
/// round after round until a round starts where an earlier one did.
fn replay<N: Clone + Eq + Hash, L: Clone, E>(
    prefix: Vec<(N, Option<L>)>,
    cycle: &[N],
    mut step: impl FnMut(&N, &N) -> Result<Option<(N, L)>, E>,
    max_rounds: usize,
) -> Result<Lasso<N, L>, Unclosed<E>> {
    let (mut states, mut labels): (Vec<N>, Vec<Option<L>>) = prefix.into_iter().unzip();
    let Some(mut z) = states.last().cloned() else {
        return Err(Unclosed::Failed);
    };
    if cycle.len() < 2 {
        return Err(Unclosed::Failed);
    }
    let mut starts: FxHashMap<N, usize> = fx::map();
    starts.insert(z.clone(), states.len() - 1);
    for _ in 0..max_rounds {
        let mut q = z.clone();
        let mut last = None;
        for (j, r) in cycle.iter().enumerate().skip(1) {
            let Some((n, l)) = step(&q, r).map_err(Unclosed::Stop)? else {
                return Err(Unclosed::Failed);
            };
            if j + 1 < cycle.len() {
                states.push(n.clone());
                labels.push(Some(l));
            } else {
                last = Some(l);
            }
            q = n;
        }
        if let Some(&at) = starts.get(&q) {
            return Ok(Lasso {
                states,
                labels,
                loop_start: at,
                closing: last,
            });
        }
        starts.insert(q.clone(), states.len());
        states.push(q.clone());
        labels.push(last);
        z = q;
    }
    Err(Unclosed::Failed)
}

/// Strongly connected components (iterative Tarjan) of the graph with `n` nodes whose node
/// `v` has the successors `succ(v, 0), succ(v, 1), …` (`None` past the last); component ids in
/// completion order, roots taken in increasing order and edges in their order.
pub fn tarjan_by(n: usize, succ: impl Fn(usize, usize) -> Option<u32>) -> Vec<u32> {
    let mut index = vec![NONE; n];
    let mut low = vec![0u32; n];
    let mut on = vec![false; n];
    let mut comp = vec![NONE; n];
    let mut stack: Vec<u32> = Vec::new();
    let mut call: Vec<(u32, usize)> = Vec::new();
    let mut next = 0u32;
    let mut ncomp = 0u32;
    for root in 0..n as u32 {
        if index[root as usize] != NONE {
            continue;
        }
        call.push((root, 0));
        index[root as usize] = next;
        low[root as usize] = next;
        next += 1;
        stack.push(root);
        on[root as usize] = true;
        while let Some(&mut (v, ref mut ei)) = call.last_mut() {
            if let Some(w) = succ(v as usize, *ei) {
                *ei += 1;
                if index[w as usize] == NONE {
                    index[w as usize] = next;
                    low[w as usize] = next;
                    next += 1;
                    stack.push(w);
                    on[w as usize] = true;
                    call.push((w, 0));
                } else if on[w as usize] {
                    low[v as usize] = low[v as usize].min(index[w as usize]);
                }
            } else {
                call.pop();
                if let Some(&(u, _)) = call.last() {
                    low[u as usize] = low[u as usize].min(low[v as usize]);
                }
                if low[v as usize] == index[v as usize] {
                    while let Some(w) = stack.pop() {
                        on[w as usize] = false;
                        comp[w as usize] = ncomp;
                        if w == v {
                            break;
                        }
                    }
                    ncomp += 1;
                }
            }
        }
    }
    comp
}

/// [`tarjan_by`] over successor lists in compressed form: node `v`'s successors are
/// `succ[off[v]..off[v + 1]]`.
pub fn tarjan(n: usize, off: &[u32], succ: &[u32]) -> Vec<u32> {
    tarjan_by(n, |v, i| {
        let k = off[v] as usize + i;
        (k < off[v + 1] as usize).then(|| succ[k])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tarjan_finds_components() {
        // 0 -> 1 -> 2 -> 0, 2 -> 3, 3 -> 4 -> 3, 5
        let edges = [vec![1], vec![2], vec![0, 3], vec![4], vec![3], vec![]];
        let mut off = vec![0u32];
        let mut succ = Vec::new();
        for e in &edges {
            succ.extend(e.iter().map(|&x| x as u32));
            off.push(succ.len() as u32);
        }
        let c = tarjan(6, &off, &succ);
        assert_eq!(c[0], c[1]);
        assert_eq!(c[1], c[2]);
        assert_eq!(c[3], c[4]);
        assert_ne!(c[0], c[3]);
        assert_ne!(c[5], c[0]);
        assert_ne!(c[5], c[3]);
    }

    /// A counter saturating at 5 that steps by +1 or resets to 0; a value simulates the ones
    /// below it, acceptance from 3 on (so the simulation keeps it). The lasso is found
    /// through edges down the simulation and closed into real steps.
    #[test]
    fn finds_a_cycle_down_the_simulation_and_closes_it() {
        let sim = |a: &u32, b: &u32| a <= b;
        let succ = |x: u32| vec![(x + 1).min(5), 0];
        let acc = |x: u32| u64::from(x >= 3);
        let mut f: Forest<u32, u8> = Forest::new();
        assert_eq!(f.insert(None, None, 0, 0, acc(0), sim), Insert::New(0));
        while let Some(i) = f.next_to_expand() {
            let x = *f.node(i);
            for (k, y) in succ(x).into_iter().enumerate() {
                f.insert(Some(i), Some(k as u8), y, 0, acc(y), sim);
            }
        }
        let cycle = f.accepting_cycle(1).expect("a cycle");
        assert_eq!(cycle.first(), cycle.last());
        let lasso = f
            .close(
                &cycle,
                |q: &u32, p: &u32| -> Result<Option<(u32, u8)>, ()> {
                    Ok(succ(*q)
                        .into_iter()
                        .enumerate()
                        .find(|(_, y)| sim(p, y))
                        .map(|(k, y)| (y, k as u8)))
                },
                100,
            )
            .expect("closed");
        assert_eq!(lasso.states[0], 0);
        // made of real steps, and its cycle meets the acceptance set
        let n = lasso.states.len();
        for w in 0..n {
            let next = if w + 1 < n {
                lasso.states[w + 1]
            } else {
                lasso.states[lasso.loop_start]
            };
            assert!(succ(lasso.states[w]).contains(&next), "step {w}");
        }
        assert!(lasso.states[lasso.loop_start..]
            .iter()
            .any(|&x| acc(x) == 1));
    }

    #[test]
    fn a_covered_state_is_not_stored_and_a_dominated_one_is_not_expanded() {
        let sim = |a: &u32, b: &u32| a <= b;
        let mut f: Forest<u32, ()> = Forest::new();
        assert_eq!(f.insert(None, None, 2, 7, 0, sim), Insert::New(0));
        assert_eq!(f.insert(None, None, 1, 7, 0, sim), Insert::Covered);
        // another class is never compared
        assert_eq!(f.insert(None, None, 1, 8, 0, sim), Insert::New(1));
        // 3 simulates the unexpanded 2: 2 is never expanded
        assert_eq!(f.insert(None, None, 3, 7, 0, sim), Insert::New(2));
        assert_eq!(f.next_to_expand(), Some(1));
        assert_eq!(f.next_to_expand(), Some(2));
        assert_eq!(f.next_to_expand(), None);
    }

    /// Edges up the simulation are never made: the step 2 → 1, with 1 covered by 2, is no
    /// edge 2 ⇒ 2 (1 may have no step at all); the step 2 → 2 is a real cycle.
    #[test]
    fn no_edge_up_the_simulation() {
        let sim = |a: &u32, b: &u32| a == b || (*a == 1 && *b == 2);
        let mut f: Forest<u32, ()> = Forest::new();
        assert_eq!(f.insert(None, None, 2, 0, 1, sim), Insert::New(0));
        assert_eq!(f.insert(Some(0), None, 1, 0, 1, sim), Insert::Covered);
        assert_eq!(f.edges(), 0);
        assert_eq!(f.accepting_cycle(1), None);
        f.insert(Some(0), None, 2, 0, 1, sim);
        assert_eq!(f.accepting_cycle(1), Some(vec![0, 0]));
    }
}
