//! TBA acceptance of a lasso word, and emptiness with a witness lasso word.
//!
//! Both explore a finite graph and look for a reachable strongly connected component that
//! has a cycle and meets every acceptance set (generalized Büchi):
//! - [`accepts`]: nodes are (lasso position, automaton state); the word fixes the letters and
//!   delays, so the graph is finite (clock values are saturated);
//! - [`witness`]: nodes are automaton states; a step lets `d` ticks elapse, `1 ≤ d ≤ K + 1`
//!   (larger delays saturate every clock exactly like `K + 1`), and reads a letter, one per
//!   distinct letter guard of the location's edges (its positive part, the smallest letter
//!   that satisfies it).

use super::tba::{Budget, Tba, TbaState, DEADLINE_STRIDE};
use super::word::LassoWord;
use super::{Letter, TimedAutomaton};
use crate::rational::{self, Q};
use hashbrown::HashTable;
use std::collections::{BTreeSet, HashMap, VecDeque};
use std::hash::{Hash, Hasher};

/// Why an emptiness check stopped before deciding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stopped {
    /// More than the state budget: this many states.
    States(usize),
    /// The deadline of the [`Budget`] passed after this many states.
    Time(usize),
    /// The estimated bytes exceeded the budget's `max_bytes`: the estimate, and the states.
    Memory(u64, usize),
}

impl Stopped {
    /// The states explored when it stopped.
    pub fn states(&self) -> usize {
        match *self {
            Stopped::States(n) | Stopped::Time(n) | Stopped::Memory(_, n) => n,
        }
    }
}

/// Shards of a graph's node index: each grows (and rehashes) on its own, so one insertion never
/// stalls for the rehash of the whole index. With one table, the rehash of millions of nodes
/// took a tenth of a second or more, during which the deadline is not looked at.
const SHARDS: usize = 64;

/// The hash of a node (FxHash). Its top 6 bits pick the shard; the shard's table takes it
/// rotated by 26 bits, so that the bits it indexes buckets with and its 7-bit tags come from
/// the well-mixed upper half, not from the shard's bits.
fn node_hash<N: Hash>(n: &N) -> u64 {
    let mut h = super::tba::Fx::default();
    n.hash(&mut h);
    h.finish()
}

fn table_hash(h: u64) -> u64 {
    h.rotate_left(26)
}

struct Graph<N, L> {
    /// The node index, sharded: node ids, hashed and compared through `nodes` (every node is
    /// stored once).
    ids: Vec<HashTable<u32>>,
    nodes: Vec<N>,
    adj: Vec<Vec<(u32, L)>>,
    /// Initial nodes with the label of the edge that reaches them.
    init: Vec<(u32, L)>,
}

impl<N: Clone + Eq + Hash + Send + 'static, L: Clone + Send + 'static> Graph<N, L> {
    /// Explores from `init`; stops when more than `max_nodes` nodes are reachable, when the
    /// deadline of `budget` passes or when `node_bytes` per node exceed its `max_bytes`
    /// (both looked at every [`DEADLINE_STRIDE`] nodes).
    fn explore(
        init: Vec<(N, L)>,
        mut succ: impl FnMut(&N, &mut Vec<(N, L)>),
        max_nodes: usize,
        budget: &Budget,
        node_bytes: u64,
    ) -> Result<Self, Stopped> {
        let mut g = Graph {
            ids: (0..SHARDS).map(|_| HashTable::new()).collect(),
            nodes: Vec::new(),
            adj: Vec::new(),
            init: Vec::new(),
        };
        let mut queue = VecDeque::new();
        for (n, l) in init {
            let (id, new) = g.intern(n);
            if new {
                queue.push_back(id);
            }
            g.init.push((id, l));
        }
        let mut buf = Vec::new();
        let max_bytes = budget.max_bytes.unwrap_or(u64::MAX);
        while let Some(id) = queue.pop_front() {
            let n = g.nodes.len();
            if n > max_nodes {
                return Err(Stopped::States(n));
            }
            if (id as u64).is_multiple_of(DEADLINE_STRIDE) {
                let est = node_bytes.saturating_mul(n as u64);
                if budget.expired() {
                    super::tba::release_later((g, queue));
                    return Err(Stopped::Time(n));
                }
                if est > max_bytes {
                    return Err(Stopped::Memory(est, n));
                }
            }
            buf.clear();
            let n = g.nodes[id as usize].clone();
            succ(&n, &mut buf);
            let mut out = Vec::with_capacity(buf.len());
            for (m, l) in buf.drain(..) {
                let (mid, new) = g.intern(m);
                if new {
                    queue.push_back(mid);
                }
                out.push((mid, l));
            }
            g.adj[id as usize] = out;
        }
        Ok(g)
    }

    fn intern(&mut self, n: N) -> (u32, bool) {
        let h = node_hash(&n);
        let nodes = &self.nodes;
        let ids = &mut self.ids[(h >> 58) as usize % SHARDS];
        if let Some(&id) = ids.find(table_hash(h), |&id| nodes[id as usize] == n) {
            return (id, false);
        }
        let id = nodes.len() as u32;
        ids.insert_unique(table_hash(h), id, |&i| {
            table_hash(node_hash(&nodes[i as usize]))
        });
        self.nodes.push(n);
        self.adj.push(Vec::new());
        (id, true)
    }

    /// Strongly connected components (`subsume::tarjan_by`); `comp[v]` is v's component,
    /// and their number.
    fn sccs(&self) -> (Vec<u32>, u32) {
        let comp =
            crate::subsume::tarjan_by(self.nodes.len(), |v, i| self.adj[v].get(i).map(|&(w, _)| w));
        let ncomp = comp.iter().map(|&c| c + 1).max().unwrap_or(0);
        (comp, ncomp)
    }

    /// The smallest node of the first (by smallest node) accepting component: one with a
    /// cycle whose nodes together meet every set of `full`.
    fn accepting_component(&self, acc: impl Fn(&N) -> u64, full: u64) -> Option<(u32, Vec<u32>)> {
        self.accepting_component_at(acc, |_| true, full)
    }

    /// Like [`Graph::accepting_component`], the smallest node meeting `anchor` of the first
    /// accepting component that has one.
    fn accepting_component_at(
        &self,
        acc: impl Fn(&N) -> u64,
        anchor: impl Fn(&N) -> bool,
        full: u64,
    ) -> Option<(u32, Vec<u32>)> {
        let (comp, ncomp) = self.sccs();
        let mut union = vec![0u64; ncomp as usize];
        let mut cyclic = vec![false; ncomp as usize];
        let mut first = vec![u32::MAX; ncomp as usize];
        for v in 0..self.nodes.len() {
            let c = comp[v] as usize;
            union[c] |= acc(&self.nodes[v]);
            if anchor(&self.nodes[v]) {
                first[c] = first[c].min(v as u32);
            }
            for (w, _) in &self.adj[v] {
                if comp[*w as usize] as usize == c {
                    cyclic[c] = true;
                }
            }
        }
        let best = (0..ncomp as usize)
            .filter(|&c| cyclic[c] && union[c] & full == full && first[c] != u32::MAX)
            .min_by_key(|&c| first[c])?;
        Some((
            first[best],
            comp.iter()
                .map(|&c| if c as usize == best { 1 } else { 0 })
                .collect(),
        ))
    }

    /// Shortest path (as edge list (from, edge index)) from any of `starts` to a node meeting
    /// `goal`, moving only through `allowed` nodes. With `nonempty`, at least one edge.
    fn path(
        &self,
        starts: &[u32],
        goal: impl Fn(u32) -> bool,
        allowed: impl Fn(u32) -> bool,
        nonempty: bool,
    ) -> Option<(u32, Vec<(u32, usize)>)> {
        let mut parent: HashMap<u32, (u32, usize)> = HashMap::new();
        let mut seen: BTreeSet<u32> = BTreeSet::new();
        let mut queue = VecDeque::new();
        for &s in starts {
            if !nonempty && goal(s) {
                return Some((s, Vec::new()));
            }
            if seen.insert(s) {
                queue.push_back(s);
            }
        }
        let mut seen_goal_via_edge: BTreeSet<u32> = BTreeSet::new();
        while let Some(v) = queue.pop_front() {
            for (i, (w, _)) in self.adj[v as usize].iter().enumerate() {
                let w = *w;
                if !allowed(w) {
                    continue;
                }
                if goal(w) && seen_goal_via_edge.insert(w) {
                    let mut steps = vec![(v, i)];
                    let mut cur = v;
                    while let Some(&(p, j)) = parent.get(&cur) {
                        steps.push((p, j));
                        cur = p;
                    }
                    steps.reverse();
                    return Some((w, steps));
                }
                if seen.insert(w) {
                    parent.insert(w, (v, i));
                    queue.push_back(w);
                }
            }
        }
        None
    }
}

/// Whether the automaton accepts the lasso word. Requires a well-formed word whose time
/// stamps and period are multiples of δ (the contract); returns `false` otherwise.
pub fn accepts(tba: &Tba, w: &LassoWord) -> bool {
    accepts_limited(tba, w, usize::MAX).unwrap_or(false)
}

fn letter_mask(tba: &Tba, letter: &BTreeSet<String>) -> Letter {
    let mut m = 0;
    for (k, p) in tba.ir.props.iter().enumerate() {
        if letter.contains(p) {
            m |= 1 << k;
        }
    }
    m
}

/// Like [`accepts`], `Err(n)` when more than `max_nodes` product nodes are reachable.
pub fn accepts_limited(tba: &Tba, w: &LassoWord, max_nodes: usize) -> Result<bool, usize> {
    if !w.is_well_formed() {
        return Ok(false);
    }
    let n = w.len();
    let to_ticks = |x: &Q| -> Option<i128> {
        let t = rational::div(x, &tba.delta)?;
        t.is_integer().then(|| *t.numer())
    };
    let mut ticks = Vec::with_capacity(n);
    for t in &w.times {
        match to_ticks(t) {
            Some(t) => ticks.push(t),
            None => return Ok(false),
        }
    }
    let Some(period) = to_ticks(&w.period) else {
        return Ok(false);
    };
    // delay[i]: ticks from position i to its successor position.
    let mut delay = Vec::with_capacity(n);
    for i in 0..n {
        let d = if i + 1 < n {
            ticks[i + 1] - ticks[i]
        } else {
            ticks[w.loop_start] + period - ticks[n - 1]
        };
        delay.push(u32::try_from(d).unwrap_or(u32::MAX).min(tba.saturation));
    }
    let letters: Vec<Letter> = w.letters.iter().map(|l| letter_mask(tba, l)).collect();
    let init: Vec<((u32, TbaState), ())> = tba
        .initial_states(letters[0])
        .into_iter()
        .map(|s| ((0u32, s), ()))
        .collect();
    let mut buf = Vec::new();
    let g = Graph::explore(
        init,
        |(pos, s): &(u32, TbaState), out: &mut Vec<((u32, TbaState), ())>| {
            let i = *pos as usize;
            let next = if i + 1 < n { i + 1 } else { w.loop_start };
            buf.clear();
            tba.step_ticks(s, delay[i], letters[next], &mut buf);
            buf.sort();
            buf.dedup();
            for t in buf.drain(..) {
                out.push(((next as u32, t), ()));
            }
        },
        max_nodes,
        &Budget::default(),
        0,
    )
    .map_err(|e| e.states())?;
    let full = tba.full_acceptance();
    Ok(
        g.accepting_component(|(_, s)| tba.locations[s.loc as usize].acc, full)
            .is_some(),
    )
}

/// A lasso word accepted by the automaton (so, by the contract, satisfying its formula), or
/// `None` when the automaton is empty. Explores the whole finite state space.
pub fn witness(tba: &Tba) -> Option<LassoWord> {
    witness_limited(tba, usize::MAX).unwrap_or(None)
}

/// Like [`witness`], `Err(n)` when more than `max_states` states are reachable.
pub fn witness_limited(tba: &Tba, max_states: usize) -> Result<Option<LassoWord>, usize> {
    witness_impl(tba, max_states, None, &Budget::default()).map_err(|e| e.states())
}

/// Like [`witness_limited`] (or [`witness_with_step`] with `step`) within a time and memory
/// [`Budget`]: the reason it stopped when it could not decide.
pub fn witness_within(
    tba: &Tba,
    step: Option<&Q>,
    max_states: usize,
    budget: &Budget,
) -> Result<Option<LassoWord>, Stopped> {
    let Some(step) = step else {
        return witness_impl(tba, max_states, None, budget);
    };
    let Some(t) = tba.delay_ticks(step) else {
        return Ok(None);
    };
    let Some(exact) = rational::div(step, &tba.delta).map(|x| *x.numer()) else {
        return Ok(None);
    };
    witness_impl(tba, max_states, Some((t, exact)), budget)
}

/// Estimated bytes of one node of the emptiness graph: the state (in the node list) with its
/// clock values, its adjacency list (a few edges), the allocator's share of each allocation
/// and the index's share with its growth (a node id and a tag per bucket). Measured: peak RSS
/// over states explored 144 bytes per state with 2 clocks (1.14 GB for 7.9·10⁶ states; 219
/// when the index held a second copy of every state); the estimate keeps a quarter above it.
pub fn node_bytes(tba: &Tba) -> u64 {
    8 * tba.clocks.len() as u64 + 180
}

/// Like [`witness_limited`], over the words whose consecutive time stamps are exactly `step`
/// apart (the robots' runs, Def. 9); `Ok(None)` also when `step` is not a multiple of δ.
pub fn witness_with_step(
    tba: &Tba,
    step: &Q,
    max_states: usize,
) -> Result<Option<LassoWord>, usize> {
    let Some(t) = tba.delay_ticks(step) else {
        return Ok(None);
    };
    // exact number of ticks (delay_ticks saturates, which is right for exploring)
    let Some(exact) = rational::div(step, &tba.delta).map(|x| *x.numer()) else {
        return Ok(None);
    };
    witness_impl(tba, max_states, Some((t, exact)), &Budget::default()).map_err(|e| e.states())
}

/// A node of the emptiness graph: an automaton state, either right after reading a position
/// (`waiting == false`) or after some positive delay, before reading the next position.
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
struct Node {
    state: TbaState,
    waiting: bool,
}

/// A step of the emptiness graph: `None` lets one tick elapse; `Some(a)` reads the letter `a`
/// (after the fixed step, when there is one).
type Step = Option<Letter>;

/// `s` after one more tick (clocks saturated); `None` when the invariant of its location
/// forbids it, or (`only_if_changed`) when every active clock is already saturated.
fn tick(tba: &Tba, s: &TbaState, only_if_changed: bool) -> Option<TbaState> {
    let core = &tba.cores[tba.locations[s.loc as usize].core as usize];
    let mut v = s.clocks.clone();
    let mut changed = false;
    for &c in &core.active {
        let x = &mut v[c as usize];
        let y = x.saturating_add(1).min(tba.saturation);
        changed |= y != *x;
        *x = y;
    }
    if only_if_changed && !changed {
        return None;
    }
    if core.invariant.iter().any(|&(c, h)| v[c as usize] > h) {
        return None;
    }
    Some(TbaState {
        loc: s.loc,
        clocks: v,
    })
}

fn witness_impl(
    tba: &Tba,
    max_states: usize,
    fixed: Option<(u32, i128)>,
    budget: &Budget,
) -> Result<Option<LassoWord>, Stopped> {
    // Without a fixed step the delays are explored one tick at a time: a state after a
    // position moves to a waiting state one tick later, a waiting state moves one tick on
    // (while some active clock is not saturated and the invariant holds) or reads a letter.
    // A delay of d ticks followed by a letter is a path of d tick steps and one read step, so
    // the graph has the same runs as one with an edge per delay, with O(states × edges) work
    // instead of O(states × delays × edges). Every cycle reads a letter (tick steps between
    // waiting states strictly increase a clock), and only states after a position carry
    // acceptance, so accepting components are those of the runs.
    // A lasso found with subsumption first (sound, not complete: when it finds none, the
    // exhaustive exploration below decides).
    if let Some(word) = subsumed_witness(tba, max_states, fixed, budget)? {
        return Ok(Some(word));
    }
    let init = initial_nodes(tba);
    let mut succ = Successors::new(tba, fixed);
    let g = Graph::explore(
        init,
        |n: &Node, out: &mut Vec<(Node, Step)>| succ.push(n, out),
        max_states,
        budget,
        node_bytes(tba),
    )?;
    let Some(lasso) = accepting_lasso(tba, &g) else {
        return Ok(None);
    };
    Ok(Some(lasso_word(tba, &g, &lasso, fixed)))
}

/// The nodes after the first position: the initial state reading each letter of its edges.
fn initial_nodes(tba: &Tba) -> Vec<(Node, Step)> {
    let zero = TbaState {
        loc: 0,
        clocks: vec![0; tba.clocks.len()].into_boxed_slice(),
    };
    let mut letters0: Vec<Letter> = tba.cores[0].edges.iter().map(|e| e.pos).collect();
    letters0.sort();
    letters0.dedup();
    let mut init = Vec::new();
    let mut buf = Vec::new();
    for &a in &letters0 {
        buf.clear();
        tba.step_ticks(&zero, 0, a, &mut buf);
        buf.sort();
        buf.dedup();
        for s in buf.drain(..) {
            init.push((
                Node {
                    state: s,
                    waiting: false,
                },
                Some(a),
            ));
        }
    }
    init
}

/// The successors of a node of [`witness_impl`]'s graph, with the letters of each core's
/// edges computed once.
struct Successors<'a> {
    tba: &'a Tba,
    fixed: Option<(u32, i128)>,
    letter_cache: HashMap<u32, Vec<Letter>>,
    /// Also the tick of a waiting state whose clocks are all saturated (the same state): the
    /// replay of a subsumption cycle needs every step a weaker state has.
    complete: bool,
}

impl<'a> Successors<'a> {
    fn new(tba: &'a Tba, fixed: Option<(u32, i128)>) -> Successors<'a> {
        Successors {
            tba,
            fixed,
            letter_cache: HashMap::new(),
            complete: false,
        }
    }

    #[inline]
    fn push(&mut self, n: &Node, out: &mut Vec<(Node, Step)>) {
        let (tba, fixed, complete) = (self.tba, self.fixed, self.complete);
        let s = &n.state;
        let core = tba.locations[s.loc as usize].core;
        let letters = self.letter_cache.entry(core).or_insert_with(|| {
            let mut ls: Vec<Letter> = tba.cores[core as usize]
                .edges
                .iter()
                .map(|e| e.pos)
                .collect();
            ls.sort();
            ls.dedup();
            ls
        });
        let mut tmp = Vec::new();
        let mut read = |ticks: u32, out: &mut Vec<(Node, Step)>| {
            for &a in letters.iter() {
                tmp.clear();
                tba.step_ticks(s, ticks, a, &mut tmp);
                tmp.sort();
                tmp.dedup();
                for t in tmp.drain(..) {
                    out.push((
                        Node {
                            state: t,
                            waiting: false,
                        },
                        Some(a),
                    ));
                }
            }
        };
        match (fixed, n.waiting) {
            (Some((t, _)), _) => read(t, out),
            (None, true) => {
                read(0, out);
                if let Some(t) = tick(tba, s, !complete) {
                    out.push((
                        Node {
                            state: t,
                            waiting: true,
                        },
                        None,
                    ));
                }
            }
            (None, false) => {
                if let Some(t) = tick(tba, s, false) {
                    out.push((
                        Node {
                            state: t,
                            waiting: true,
                        },
                        None,
                    ));
                }
            }
        }
        // Keep one edge per target (the first: smallest letter).
        let mut seen = BTreeSet::new();
        out.retain(|(t, _)| seen.insert(t.clone()));
    }
}

/// The acceptance sets a node of [`witness_impl`]'s graph meets (none while waiting).
fn node_acc(tba: &Tba, n: &Node) -> u64 {
    if n.waiting {
        0
    } else {
        tba.locations[n.state.loc as usize].acc
    }
}

/// An accepting lasso of the graph: the prefix's steps from an initial node, the cycle's,
/// and the first letter read.
struct Lasso {
    prefix: Vec<(u32, usize)>,
    cycle: Vec<(u32, usize)>,
    a0: Letter,
}

/// A lasso through an accepting component, if any.
fn accepting_lasso(tba: &Tba, g: &Graph<Node, Step>) -> Option<Lasso> {
    let full = tba.full_acceptance();
    let acc = |n: &Node| node_acc(tba, n);
    let (s0, in_comp) = g.accepting_component_at(acc, |n| !n.waiting, full)?;
    let inside = |v: u32| in_comp[v as usize] == 1;
    // Prefix: from an initial node to s0.
    let starts: Vec<u32> = g.init.iter().map(|(v, _)| *v).collect();
    let (_, prefix) = g.path(&starts, |v| v == s0, |_| true, false)?;
    let first = prefix.first().map_or(s0, |(v, _)| *v);
    let &(_, Some(a0)) = g.init.iter().find(|(v, _)| *v == first)? else {
        return None;
    };
    // Cycle: from s0 through each acceptance set, back to s0.
    let mut cycle: Vec<(u32, usize)> = Vec::new();
    let mut cur = s0;
    for k in 0..tba.acceptance.len() {
        let bit = 1u64 << k;
        let has = |v: u32| acc(&g.nodes[v as usize]) & bit != 0;
        if has(cur) {
            continue;
        }
        let (end, steps) = g.path(&[cur], has, inside, true)?;
        cycle.extend(steps);
        cur = end;
    }
    let (_, back) = g.path(&[cur], |v| v == s0, inside, cycle.is_empty())?;
    cycle.extend(back);
    if cycle.is_empty() {
        return None;
    }
    Some(Lasso { prefix, cycle, a0 })
}

/// The lasso word read along `lasso`.
fn lasso_word(
    tba: &Tba,
    g: &Graph<Node, Step>,
    lasso: &Lasso,
    fixed: Option<(u32, i128)>,
) -> LassoWord {
    let label = |&(v, i): &(u32, usize)| g.adj[v as usize][i].1;
    let prefix: Vec<Step> = lasso.prefix.iter().map(label).collect();
    let cycle: Vec<Step> = lasso.cycle.iter().map(label).collect();
    word_of_steps(tba, lasso.a0, &prefix, &cycle, fixed)
}

/// The lasso word of a run: the first letter, then the steps of the prefix and of the cycle
/// (a tick, or a letter read after the fixed step or after the ticks before it).
fn word_of_steps(
    tba: &Tba,
    a0: Letter,
    prefix: &[Step],
    cycle: &[Step],
    fixed: Option<(u32, i128)>,
) -> LassoWord {
    let name = |a: Letter| -> BTreeSet<String> {
        tba.ir
            .props
            .iter()
            .enumerate()
            .filter(|(k, _)| a & (1 << k) != 0)
            .map(|(_, p)| p.clone())
            .collect()
    };
    let mut letters = vec![name(a0)];
    let mut t: i128 = 0;
    let mut times = vec![rational::q(0)];
    // (ticks elapsed, letter read) of a step
    let label = |st: &Step| match (*st, fixed) {
        (None, _) => (1, None),
        (Some(a), Some((_, exact))) => (exact, Some(a)),
        (Some(a), None) => (0, Some(a)),
    };
    for st in prefix {
        let (d, a) = label(st);
        t += d;
        if let Some(a) = a {
            letters.push(name(a));
            times.push(rational::q(t) * tba.delta);
        }
    }
    let loop_start = letters.len();
    let mut period: i128 = 0;
    for st in cycle {
        let (d, a) = label(st);
        t += d;
        period += d;
        if let Some(a) = a {
            letters.push(name(a));
            times.push(rational::q(t) * tba.delta);
        }
    }
    LassoWord {
        letters,
        times,
        loop_start,
        period: rational::q(period) * tba.delta,
    }
}

/// A lasso word found by the subsumption search (`crate::subsume`), within `max_states`
/// stored states and the budget: `Ok(None)` when it ends without one, which is no verdict.
/// Nodes are those of [`witness_impl`]'s graph, compared by LU simulation
/// (`TimedAutomaton::simulated_by`) when their locations and waiting flags agree; a cycle
/// must also read a letter (an extra set, met by the states right after a position), so that
/// its time diverges.
fn subsumed_witness(
    tba: &Tba,
    max_states: usize,
    fixed: Option<(u32, i128)>,
    budget: &Budget,
) -> Result<Option<LassoWord>, Stopped> {
    if tba.acceptance.len() >= 64 {
        return Ok(None);
    }
    let mut succ = Successors::new(tba, fixed);
    let Some((forest, cycle)) = subsumed_cycle(tba, &mut succ, max_states, budget)? else {
        return Ok(None);
    };
    let a0 = forest
        .path(cycle[0])
        .first()
        .and_then(|&v| forest.label(v).copied());
    let Some(Some(a0)) = a0 else {
        return Ok(None);
    };
    succ.complete = true;
    let mut out = Vec::new();
    let closed = forest.close(
        &cycle,
        |q: &Node, r: &Node| -> Result<Option<(Node, Step)>, ()> {
            out.clear();
            succ.push(q, &mut out);
            Ok(out.drain(..).find(|(m, _)| simulates(tba, r, m)))
        },
        1 << 12,
    );
    let Ok(lasso) = closed else {
        return Ok(None);
    };
    let steps: Vec<Step> = lasso.labels.iter().skip(1).map(|l| l.flatten()).collect();
    let (pre, cyc) = steps.split_at(lasso.loop_start);
    let mut cyc = cyc.to_vec();
    cyc.push(lasso.closing.flatten());
    Ok(Some(word_of_steps(tba, a0, pre, &cyc, fixed)))
}

/// Whether node `b` simulates node `a` (same waiting flag, LU simulation of the states).
fn simulates(tba: &Tba, a: &Node, b: &Node) -> bool {
    a.waiting == b.waiting && tba.simulated_by(&a.state, &b.state)
}

/// The forest of [`subsumed_cycle`].
type SubForest = crate::subsume::Forest<Node, Step>;

/// The breadth-first exploration of [`subsumed_witness`] up to its first accepting cycle
/// (`subsume::Forest::accepting_cycle`, the read bit `1 << sets` included).
fn subsumed_cycle(
    tba: &Tba,
    succ: &mut Successors<'_>,
    max_states: usize,
    budget: &Budget,
) -> Result<Option<(SubForest, Vec<u32>)>, Stopped> {
    let read_bit = 1u64 << tba.acceptance.len();
    let full = tba.full_acceptance() | read_bit;
    let acc = |n: &Node| node_acc(tba, n) | if n.waiting { 0 } else { read_bit };
    let class = |n: &Node| {
        let c = tba.sim_class(&n.state).unwrap_or(u64::from(n.state.loc));
        c.rotate_left(1) ^ u64::from(n.waiting)
    };
    let sim = |a: &Node, b: &Node| simulates(tba, a, b);
    let mut forest = crate::subsume::Forest::new();
    for (n, l) in initial_nodes(tba) {
        let (c, a) = (class(&n), acc(&n));
        forest.insert(None, Some(l), n, c, a, sim);
    }
    let max_bytes = budget.max_bytes.unwrap_or(u64::MAX);
    let node_bytes = 2 * node_bytes(tba);
    let mut buf = Vec::new();
    loop {
        let next = forest.next_to_expand();
        // A look is linear in the forest, so the deadline is looked at before it too.
        let look = forest.look_due(next.is_none());
        let stride = next.is_some_and(|i| u64::from(i).is_multiple_of(DEADLINE_STRIDE));
        let n = forest.len();
        if (look || stride) && budget.expired() {
            // Millions of small allocations: released on another thread, as the
            // exhaustive check does.
            super::tba::release_later(forest);
            return Err(Stopped::Time(n));
        }
        let est = node_bytes.saturating_mul(n as u64);
        if stride && est > max_bytes {
            super::tba::release_later(forest);
            return Err(Stopped::Memory(est, n));
        }
        if look {
            if let Some(c) = forest.accepting_cycle(full) {
                return Ok(Some((forest, c)));
            }
        }
        let Some(i) = next else {
            return Ok(None);
        };
        if n > max_states {
            super::tba::release_later(forest);
            return Ok(None);
        }
        buf.clear();
        let node = forest.node(i).clone();
        succ.push(&node, &mut buf);
        for (m, l) in buf.drain(..) {
            let (c, a) = (class(&m), acc(&m));
            forest.insert(Some(i), Some(l), m, c, a, sim);
        }
    }
}
