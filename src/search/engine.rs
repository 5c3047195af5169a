//! The search itself: per-agent relaxed products (heuristics), then for each component of the
//! neighbour graph an iterative-deepening, heuristically pruned breadth-first search for the
//! preferred accepting lasso (see `docs/search.md` for the definition it computes).

use super::fx::{self, FxHashMap, StateTable};
use super::graph::initial_differs;
use super::tba::AgentAutomaton;
use super::types::{Limit, NoPlanReason};
use crate::abstraction::{Abstraction, TransitionKey};
use crate::geometry::{Dir, Grid, Hex};
use crate::mitl::Letter;
use crate::model::Model;
use std::time::Instant;

pub(crate) const INF: u32 = u32::MAX;
/// Largest number of an agent's acceptance sets tracked in the cycle heuristic.
const MAX_LAYER_BITS: usize = 6;
/// Cycle-heuristic tables kept per agent (each is `nodes · 2^bits` words).
const BACK_CACHE: usize = 64;
/// States per prefetch batch.
pub(super) const CHUNK: usize = 512;

/// `x << s`, 0 when the shift is 64 or more (agents without sets after 64 others).
#[inline]
fn shl(x: u64, s: u32) -> u64 {
    x.checked_shl(s).unwrap_or(0)
}

/// Why a search pass stopped early.
#[derive(Debug)]
pub(crate) enum Stop {
    Limit(Limit),
    /// A local budget of the decomposed search ran out (`Budget::cap`): that attempt gives
    /// up, the search goes on.
    Cap,
}

pub(crate) struct Budget {
    pub start: Instant,
    pub max_states: u64,
    pub max_seconds: f64,
    pub explored: u64,
    pub joint: u64,
    pub relaxed: u64,
    pub iterations: u64,
    pub cycle_tests: u64,
    pub decomposed: u64,
    pub exact: u64,
    pub repairs: u64,
    pub subsumption: u64,
    /// A local cap on `explored` (the decomposed search's share of the budget).
    pub cap: Option<u64>,
    /// Estimated bytes of the states created so far, and the limit.
    pub bytes: u64,
    pub max_bytes: u64,
    /// The estimated bytes of one state of the current pass (its key, its slot in the hash
    /// index, its parent and layer entries).
    pub state_bytes: u64,
}

/// Estimated bytes of one state of `words` 32-bit words in a [`StateTable`] with its parent
/// and layer entries: twice what they hold, for the vectors' and the index's growth by
/// doubling (the index is kept at most half full). An upper estimate, so that the process
/// stays under `max_memory`.
pub(crate) fn state_bytes(words: usize) -> u64 {
    8 * words as u64 + 32
}

/// Estimated bytes of one transition kept by the abstraction (key with its context, answer,
/// hash-table overhead).
pub(crate) const KEY_BYTES: u64 = 192;

impl Budget {
    /// A budget of `limits`, nothing spent, its clock started now.
    pub(crate) fn new(limits: &super::types::SearchLimits) -> Budget {
        Budget {
            start: Instant::now(),
            max_states: limits.max_states,
            max_seconds: limits.max_seconds,
            explored: 0,
            joint: 0,
            relaxed: 0,
            iterations: 0,
            cycle_tests: 0,
            decomposed: 0,
            exact: 0,
            repairs: 0,
            subsumption: 0,
            cap: None,
            bytes: 0,
            max_bytes: limits.max_memory,
            state_bytes: state_bytes(2),
        }
    }

    #[inline]
    pub(crate) fn tick(&mut self) -> Result<(), Stop> {
        self.explored += 1;
        if self.explored > self.max_states {
            return Err(Stop::Limit(Limit::States));
        }
        if self.cap.is_some_and(|c| self.explored > c) {
            return Err(Stop::Cap);
        }
        self.bytes += self.state_bytes;
        if self.bytes > self.max_bytes {
            return Err(Stop::Limit(Limit::Memory));
        }
        if self.explored % 256 == 1 && self.start.elapsed().as_secs_f64() > self.max_seconds {
            return Err(Stop::Limit(Limit::Seconds));
        }
        Ok(())
    }
}

/// The joint acceptance mask of joint state `st` of `comp` (agent `a`'s sets shifted by
/// `comp.shift[a]`).
pub(super) fn joint_acc(auts: &[Box<dyn AgentAutomaton + '_>], comp: &Comp, st: &[u32]) -> u64 {
    let mut m = 0u64;
    for (a, &g) in comp.agents.iter().enumerate() {
        m |= shl(auts[g].accepting(st[2 + 2 * a]), comp.shift[a]);
    }
    m
}

/// The product of one agent's automaton with the geometric WTS (every move to an adjacent cell
/// of W): an over-approximation of the agent's part of any joint run, whatever the context.
pub(crate) struct Relaxed {
    pub table: StateTable,
    pub succ_off: Vec<u32>,
    pub succ: Vec<u32>,
    /// The agent's acceptance mask of each node.
    pub acc: Vec<u64>,
    /// Mask bits used in the layered distances (`0` when the agent has too many sets: then
    /// the distances ignore the masks, which stays admissible).
    pub bits: u32,
    pub pred_off: Vec<u32>,
    pub pred: Vec<u32>,
    /// Steps to a state on an accepting cycle of the relaxed product (`INF`: none).
    pub to_goal: Vec<u32>,
    back: FxHashMap<u32, Vec<u32>>,
    /// Whether an initial node reaches an accepting cycle.
    reachable: bool,
}

impl Relaxed {
    pub fn node(&self, cell: u32, tba: u32) -> Option<u32> {
        self.table.find(&[cell, tba])
    }

    pub(crate) fn full(&self) -> u64 {
        (1u64 << self.bits) - 1
    }

    /// Layered distances to `target` with every (tracked) set visited: entry
    /// `(v << bits) | m` is the fewest steps from node `v`, having visited the sets `m`, to
    /// `target` having visited all. Backward BFS over the layered graph, cached.
    pub(crate) fn back_to(&mut self, target: u32) -> &[u32] {
        if !self.back.contains_key(&target) {
            if self.back.len() >= BACK_CACHE {
                self.back.clear();
            }
            let n = self.table.len();
            let bits = self.bits;
            let full = self.full();
            let mut dist = vec![INF; n << bits];
            let goal = ((target as usize) << bits) | full as usize;
            dist[goal] = 0;
            let mut queue = vec![goal as u32];
            let mut i = 0;
            while i < queue.len() {
                let node = queue[i] as usize;
                i += 1;
                let (y, m2) = (node >> bits, (node as u64) & full);
                let d = dist[node];
                let ay = self.acc[y] & full;
                // predecessors (x, m) with m | acc(y) = m2
                let base = m2 & !ay;
                let free = m2 & ay;
                for &x in &self.pred[self.pred_off[y] as usize..self.pred_off[y + 1] as usize] {
                    let mut sub = free;
                    loop {
                        let m = base | sub;
                        let k = ((x as usize) << bits) | m as usize;
                        if dist[k] == INF {
                            dist[k] = d + 1;
                            queue.push(k as u32);
                        }
                        if sub == 0 {
                            break;
                        }
                        sub = (sub - 1) & free;
                    }
                }
            }
            self.back.insert(target, dist);
        }
        self.back.get(&target).map(|v| &v[..]).unwrap_or(&[])
    }

    /// The shortest relaxed accepting cycle through `v` (a lower bound for any joint cycle
    /// through a state whose projection is `v`), `INF` if none.
    fn min_cycle(&mut self, v: u32) -> u32 {
        let bits = self.bits;
        let full = self.full();
        let m0 = self.acc[v as usize] & full;
        let succ: Vec<u32> = self.succ
            [self.succ_off[v as usize] as usize..self.succ_off[v as usize + 1] as usize]
            .to_vec();
        let acc: Vec<u64> = succ.iter().map(|&y| self.acc[y as usize] & full).collect();
        let dist = self.back_to(v);
        let mut best = INF;
        for (y, ay) in succ.into_iter().zip(acc) {
            let d = dist[((y as usize) << bits) | (m0 | ay) as usize];
            if d != INF {
                best = best.min(d + 1);
            }
        }
        best
    }
}

/// The search state shared by the components.
pub(crate) struct Engine<'e, 'a, 'm> {
    pub model: &'e Model,
    pub grid: &'e Grid,
    pub auts: Vec<Box<dyn AgentAutomaton + 'm>>,
    /// Per agent, per cell index: the letter over the automaton's props.
    pub letters: Vec<Vec<Letter>>,
    pub abs: &'e mut Abstraction<'a>,
    pub budget: Budget,
    pub relaxed: Vec<Option<Relaxed>>,
    pub strategy: super::types::Strategy,
    /// `SearchLimits::relaxed_first`.
    pub relaxed_first: u64,
    /// The transitions the exact search found absent because the solver failed on them.
    pub solver_failed: std::collections::BTreeSet<TransitionKey>,
}

/// The preferred lasso of one component, as joint states (see `docs/search.md`).
pub(crate) struct Lasso {
    /// Positions `0..n`: `[init, c0, t0, c1, t1, …]` for each.
    pub states: Vec<Vec<u32>>,
    pub loop_start: usize,
}

pub(crate) enum CompResult {
    Found(Lasso),
    None(NoPlanReason),
}

#[derive(Clone, Copy)]
pub(super) enum Prune {
    /// `to_goal ≤ limit` for every agent.
    Goal(u32),
    /// back-distance to the cycle's target `≤ limit` for every agent, from a node that has
    /// visited the joint sets of the mask.
    Back(u32, u64),
}

pub(crate) struct Comp {
    pub agents: Vec<usize>,
    /// Per local agent: local indices of its neighbours, in `Agent::neighbours` order.
    pub nbrs: Vec<Vec<usize>>,
    pub shift: Vec<u32>,
    pub full: u64,
    /// Per local agent: back-distances to the current cycle target (during a cycle search).
    pub back: Vec<Vec<u32>>,
    /// Whether the step k = 0 differs from later ones (some agent starts off its centre).
    pub initial_differs: bool,
}

/// A move of one agent: direction, target cell index, successor TBA state.
pub(super) type Move = (Dir, u32, u32);

impl<'e, 'a, 'm> Engine<'e, 'a, 'm> {
    fn cell(&self, idx: u32) -> Hex {
        self.grid.cells()[idx as usize]
    }

    /// [`Engine::build_relaxed`] within `cap` states (`None`: no cap); `Ok(None)` when the
    /// product has more (nothing is kept of it, but its states were counted).
    pub fn build_relaxed_capped(
        &mut self,
        g: usize,
        cap: Option<u64>,
    ) -> Result<Option<Result<(), NoPlanReason>>, Stop> {
        let Some(cap) = cap else {
            return self.build_relaxed(g).map(Some);
        };
        let (saved_cap, saved_bytes) = (self.budget.cap, self.budget.bytes);
        let local = self.budget.explored.saturating_add(cap);
        self.budget.cap = Some(saved_cap.map_or(local, |c| c.min(local)));
        let r = self.build_relaxed(g);
        self.budget.cap = saved_cap;
        match r {
            Ok(x) => Ok(Some(x)),
            Err(Stop::Cap) if saved_cap.is_none_or(|c| self.budget.explored <= c) => {
                self.budget.bytes = saved_bytes;
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }

    /// Builds the relaxed product of agent `g` (global index).
    pub fn build_relaxed(&mut self, g: usize) -> Result<Result<(), NoPlanReason>, Stop> {
        if let Some(r) = &self.relaxed[g] {
            // Built by an earlier search with the same automaton (`SearchCache`).
            return Ok(if r.reachable {
                Ok(())
            } else {
                Err(NoPlanReason::GeometryAlone { agent: g })
            });
        }
        let start = self.model.agents[g].start_cell;
        let Some(si) = self.grid.index_of(start) else {
            return Ok(Err(NoPlanReason::StartOutside { agent: g }));
        };
        let si = si as u32;
        let inits = self.auts[g].initial(self.letters[g][si as usize]);
        if inits.is_empty() {
            return Ok(Err(NoPlanReason::NoInitialState { agent: g }));
        }
        let (table, succ_off, succ) = self.relaxed_successors(g, si, &inits)?;
        let n = table.len();
        // predecessors
        let (pred_off, pred) = predecessors(n, &succ_off, &succ);
        // accepting SCCs
        let aut = &*self.auts[g];
        let sets = aut.acceptance_sets();
        let node_acc: Vec<u64> = (0..n)
            .map(|v| aut.accepting(table.get(v as u32)[1]))
            .collect();
        let to_goal = goal_distances(sets, &node_acc, &succ_off, &succ, &pred_off, &pred);
        let reachable = inits
            .iter()
            .filter_map(|&t| table.find(&[si, t]))
            .any(|v| to_goal[v as usize] != INF);
        self.relaxed[g] = Some(Relaxed {
            table,
            succ_off,
            succ,
            acc: node_acc,
            bits: if sets <= MAX_LAYER_BITS {
                sets as u32
            } else {
                0
            },
            pred_off,
            pred,
            to_goal,
            back: fx::map(),
            reachable,
        });
        if reachable {
            Ok(Ok(()))
        } else {
            Ok(Err(NoPlanReason::GeometryAlone { agent: g }))
        }
    }

    /// The nodes (cell, automaton state) of agent `g`'s relaxed product reachable from its
    /// start cell `si` and initial states `inits`, with their successors (offsets, targets).
    fn relaxed_successors(
        &mut self,
        g: usize,
        si: u32,
        inits: &[u32],
    ) -> Result<(StateTable, Vec<u32>, Vec<u32>), Stop> {
        // A relaxed node: its key, successor, predecessor and distance entries (about six
        // successors each).
        self.budget.state_bytes = state_bytes(2) + 56;
        let mut table = StateTable::new(2);
        for &t in inits {
            if table.insert(&[si, t]).1 {
                self.budget.tick()?;
                self.budget.relaxed += 1;
            }
        }
        let mut succ_off = vec![0u32];
        let mut succ = Vec::new();
        let mut i = 0u32;
        while (i as usize) < table.len() {
            let (c, t) = {
                let k = table.get(i);
                (k[0], k[1])
            };
            let cell = self.cell(c);
            for d in Dir::ALL {
                let Some(tc) = self.grid.neighbour(cell, d) else {
                    continue;
                };
                let ti = self.grid.index_of(tc).unwrap_or(0) as u32;
                let letter = self.letters[g][ti as usize];
                let nexts: Vec<u32> = self.auts[g].successors(t, letter).to_vec();
                for t2 in nexts {
                    let (id, new) = table.insert(&[ti, t2]);
                    if new {
                        self.budget.tick()?;
                        self.budget.relaxed += 1;
                    }
                    succ.push(id);
                }
            }
            succ_off.push(succ.len() as u32);
            i += 1;
        }
        Ok((table, succ_off, succ))
    }

    fn h_goal(&self, g: usize, cell: u32, tba: u32) -> u32 {
        match &self.relaxed[g] {
            Some(r) => match r.node(cell, tba) {
                Some(v) => r.to_goal[v as usize],
                None => 0,
            },
            None => 0,
        }
    }

    /// Lower bound on the steps back to the cycle's target for local agent `a` at
    /// `(cell, tba)` having visited the joint sets `mask`.
    fn h_back(&self, comp: &Comp, a: usize, cell: u32, tba: u32, mask: u64) -> u32 {
        let g = comp.agents[a];
        match &self.relaxed[g] {
            Some(r) => match r.node(cell, tba) {
                Some(v) => {
                    let m = mask.checked_shr(comp.shift[a]).unwrap_or(0) & r.full();
                    comp.back[a]
                        .get(((v as usize) << r.bits) | m as usize)
                        .copied()
                        .unwrap_or(0)
                }
                None => 0,
            },
            None => 0,
        }
    }

    fn h(&self, comp: &Comp, a: usize, cell: u32, tba: u32, prune: &Prune) -> u32 {
        match prune {
            Prune::Goal(_) => self.h_goal(comp.agents[a], cell, tba),
            Prune::Back(_, mask) => {
                let g = comp.agents[a];
                let acc = shl(self.auts[g].accepting(tba), comp.shift[a]);
                self.h_back(comp, a, cell, tba, mask | acc)
            }
        }
    }

    fn key(&self, comp: &Comp, st: &[u32], a: usize, dir: Dir) -> TransitionKey {
        let g = comp.agents[a];
        TransitionKey {
            agent: g,
            cell: self.cell(st[1 + 2 * a]),
            dir,
            context: comp.nbrs[a]
                .iter()
                .map(|&b| self.cell(st[1 + 2 * b]))
                .collect(),
            initial: st[0] == 1,
        }
    }

    /// The moves of local agent `a` from joint state `st` that survive the pruning, before
    /// asking the abstraction: direction order, then the automaton's successor order.
    fn candidate_moves(&mut self, comp: &Comp, st: &[u32], a: usize, prune: &Prune) -> Vec<Move> {
        let g = comp.agents[a];
        let (c, t) = (st[1 + 2 * a], st[2 + 2 * a]);
        let cell = self.cell(c);
        let limit = match prune {
            Prune::Goal(l) | Prune::Back(l, _) => *l,
        };
        let mut out = Vec::new();
        for d in Dir::ALL {
            let Some(tc) = self.grid.neighbour(cell, d) else {
                continue;
            };
            let ti = self.grid.index_of(tc).unwrap_or(0) as u32;
            let letter = self.letters[g][ti as usize];
            let nexts: Vec<u32> = self.auts[g].successors(t, letter).to_vec();
            for t2 in nexts {
                let hv = self.h(comp, a, ti, t2, prune);
                if hv != INF && hv <= limit {
                    out.push((d, ti, t2));
                }
            }
        }
        out
    }

    /// Prefetches the transitions a batch of states will ask for, then returns, per state, the
    /// enabled moves of each agent.
    pub(super) fn batch_moves(
        &mut self,
        comp: &Comp,
        states: &[Vec<u32>],
        prunes: &[Prune],
    ) -> Result<Vec<Vec<Vec<Move>>>, Stop> {
        let m = comp.agents.len();
        let mut cands: Vec<Vec<Vec<Move>>> = Vec::with_capacity(states.len());
        let mut keys = Vec::new();
        for (st, prune) in states.iter().zip(prunes) {
            let mut per = Vec::with_capacity(m);
            for a in 0..m {
                let mv = self.candidate_moves(comp, st, a, prune);
                let mut last: Option<Dir> = None;
                for &(d, _, _) in &mv {
                    if last != Some(d) {
                        keys.push(self.key(comp, st, a, d));
                        last = Some(d);
                    }
                }
                per.push(mv);
            }
            cands.push(per);
        }
        self.abs.prefetch(keys);
        // A batch of real solves can take long: check the time budget after each; and the
        // transitions kept by the abstraction count against the memory budget.
        if self.budget.start.elapsed().as_secs_f64() > self.budget.max_seconds {
            return Err(Stop::Limit(Limit::Seconds));
        }
        if self.budget.bytes + self.abs.len() as u64 * KEY_BYTES > self.budget.max_bytes {
            return Err(Stop::Limit(Limit::Memory));
        }
        for (st, per) in states.iter().zip(cands.iter_mut()) {
            for (a, mv) in per.iter_mut().enumerate() {
                let mut last: Option<(Dir, bool)> = None;
                let mut kept = Vec::with_capacity(mv.len());
                for &(d, ti, t2) in mv.iter() {
                    let en = match last {
                        Some((ld, en)) if ld == d => en,
                        _ => {
                            let k = self.key(comp, st, a, d);
                            let en = self.abs.enabled(&k);
                            if !en && self.abs.get(&k).is_some_and(|r| r.is_solver_failure()) {
                                self.solver_failed.insert(k);
                            }
                            last = Some((d, en));
                            en
                        }
                    };
                    if en {
                        kept.push((d, ti, t2));
                    }
                }
                *mv = kept;
            }
        }
        Ok(cands)
    }

    fn joint_acc(&self, comp: &Comp, st: &[u32]) -> u64 {
        joint_acc(&self.auts, comp, st)
    }

    /// Calls `f` on every joint successor (agent 0 most significant, each agent's moves in
    /// order) as `[0, c0, t0, …]`. Stops early when `f` returns `true`.
    pub(super) fn each_successor(
        per: &[Vec<Move>],
        buf: &mut Vec<u32>,
        mut f: impl FnMut(&[u32]) -> Result<bool, Stop>,
    ) -> Result<bool, Stop> {
        let m = per.len();
        if per.iter().any(|v| v.is_empty()) {
            return Ok(false);
        }
        let mut idx = vec![0usize; m];
        loop {
            buf.clear();
            buf.push(0);
            for a in 0..m {
                let (_, c, t) = per[a][idx[a]];
                buf.push(c);
                buf.push(t);
            }
            if f(buf)? {
                return Ok(true);
            }
            let mut a = m;
            loop {
                if a == 0 {
                    return Ok(false);
                }
                a -= 1;
                idx[a] += 1;
                if idx[a] < per[a].len() {
                    break;
                }
                idx[a] = 0;
            }
        }
    }

    pub(crate) fn make_comp(&self, agents: &[usize]) -> Comp {
        let pos = |g: usize| agents.iter().position(|&x| x == g);
        let nbrs = agents
            .iter()
            .map(|&g| {
                self.model.agents[g]
                    .neighbours
                    .iter()
                    .filter_map(|&j| pos(j))
                    .collect()
            })
            .collect();
        let mut shift = Vec::new();
        let mut s = 0u32;
        for &g in agents {
            shift.push(s);
            s += self.auts[g].acceptance_sets() as u32;
        }
        let full = if s >= 64 { u64::MAX } else { (1u64 << s) - 1 };
        let initial_differs = initial_differs(self.model, agents);
        Comp {
            agents: agents.to_vec(),
            nbrs,
            shift,
            full,
            back: Vec::new(),
            initial_differs,
        }
    }

    /// Searches the preferred lasso of a component (all relaxed products built).
    pub fn component(&mut self, agents: &[usize]) -> Result<CompResult, Stop> {
        let mut comp = self.make_comp(agents);
        let m = agents.len();
        let mut buf = Vec::new();
        let starts = self.initial_joint_states(&comp, agents, &mut buf)?;
        let mut bound = starts
            .iter()
            .map(|s| self.h_start(agents, s))
            .min()
            .unwrap_or(INF);
        if bound == INF {
            return Ok(CompResult::None(NoPlanReason::GeometryAlone {
                agent: agents[0],
            }));
        }
        let stride = 1 + 2 * m;
        let mut bad = StateTable::new(stride);
        // Each iteration's table replaces the last one's.
        let base = self.budget.bytes;
        loop {
            self.budget.iterations += 1;
            self.budget.bytes = base + state_bytes(stride) * bad.len() as u64;
            self.budget.state_bytes = state_bytes(stride);
            let mut it = Layers {
                table: StateTable::new(stride),
                parent: Vec::new(),
                next: Vec::new(),
                next_bound: INF,
                found: None,
                buf,
            };
            let mut layer: Vec<u32> = Vec::new();
            for s in &starts {
                if self.h_start(agents, s) <= bound {
                    let (id, new) = it.table.insert(s);
                    if new {
                        self.budget.tick()?;
                        self.budget.joint += 1;
                        it.parent.push(INF);
                        layer.push(id);
                    }
                }
            }
            // best: (cycle length, state id, cycle states)
            let mut best: Option<(u32, u32, Vec<Vec<u32>>)> = None;
            let mut depth = 0u32;
            while !layer.is_empty() {
                for chunk in layer.chunks(CHUNK) {
                    let states: Vec<Vec<u32>> =
                        chunk.iter().map(|&id| it.table.get(id).to_vec()).collect();
                    // candidate tests
                    self.test_candidates(&mut comp, chunk, &states, &mut bad, &mut best)?;
                    if best.is_some() {
                        continue;
                    }
                    if depth >= bound {
                        // Not expanded: their successors have f ≥ bound + 1.
                        it.next_bound = it.next_bound.min(bound + 1);
                        continue;
                    }
                    let limit = bound - depth - 1;
                    self.expand_goal_chunk(&comp, chunk, &states, depth, limit, &mut it)?;
                }
                if best.is_some() {
                    break;
                }
                layer = std::mem::take(&mut it.next);
                depth += 1;
            }
            if let Some((_, id, cyc)) = best {
                let prefix = it.path(id, stride);
                let loop_start = prefix.len() - 1;
                let mut states = prefix;
                states.extend(cyc.into_iter().skip(1));
                return Ok(CompResult::Found(Lasso { states, loop_start }));
            }
            if it.next_bound == INF {
                return Ok(CompResult::None(NoPlanReason::Exhausted {
                    agents: agents.to_vec(),
                    // Only those this search met: a failure elsewhere decides nothing here.
                    solver_failures: self.solver_failed.len() as u64,
                    states: it.table.len() as u64,
                }));
            }
            bound = it.next_bound;
            buf = it.buf;
        }
    }

    /// Initial joint states: product of the agents' initial states, agent 0 most significant.
    pub(super) fn initial_joint_states(
        &mut self,
        comp: &Comp,
        agents: &[usize],
        buf: &mut Vec<u32>,
    ) -> Result<Vec<Vec<u32>>, Stop> {
        let mut per: Vec<Vec<Move>> = Vec::new();
        for &g in agents {
            let si = self
                .grid
                .index_of(self.model.agents[g].start_cell)
                .unwrap_or(0) as u32;
            let inits = self.auts[g].initial(self.letters[g][si as usize]);
            per.push(inits.into_iter().map(|t| (Dir::N, si, t)).collect());
        }
        let mut starts: Vec<Vec<u32>> = Vec::new();
        Self::each_successor(&per, buf, |s| {
            let mut v = s.to_vec();
            v[0] = u32::from(comp.initial_differs);
            starts.push(v);
            Ok(false)
        })?;
        Ok(starts)
    }

    /// The heuristic of a joint start state: the largest of the agents' distances to an
    /// accepting component.
    fn h_start(&self, agents: &[usize], s: &[u32]) -> u32 {
        (0..agents.len())
            .map(|a| self.h_goal(agents[a], s[1 + 2 * a], s[2 + 2 * a]))
            .max()
            .unwrap_or(0)
    }

    /// Tests the joint states of a chunk (ids `chunk`) that may start the cycle: each at the
    /// goal for every agent and not known `bad`; the shortest cycle found goes to `best`.
    fn test_candidates(
        &mut self,
        comp: &mut Comp,
        chunk: &[u32],
        states: &[Vec<u32>],
        bad: &mut StateTable,
        best: &mut Option<(u32, u32, Vec<Vec<u32>>)>,
    ) -> Result<(), Stop> {
        let m = comp.agents.len();
        for (k, st) in states.iter().enumerate() {
            if st[0] == 0
                && (0..m).all(|a| self.h_goal(comp.agents[a], st[1 + 2 * a], st[2 + 2 * a]) == 0)
                && bad.find(st).is_none()
            {
                let cap = best.as_ref().map(|b| b.0 - 1);
                if cap.is_some_and(|c| c < 2) {
                    continue;
                }
                self.budget.cycle_tests += 1;
                match self.cycle(comp, st, cap)? {
                    CycleResult::Found(c, cyc) => {
                        *best = Some((c, chunk[k], cyc));
                    }
                    CycleResult::Exhausted => {
                        if cap.is_none() {
                            bad.insert(st);
                        }
                    }
                    CycleResult::Capped => {}
                }
            }
        }
        Ok(())
    }

    /// Expands the joint states of a chunk at `depth` towards the goal, within `limit` more
    /// steps: their new successors go to the next layer, the pruned ones bound the next
    /// iteration.
    fn expand_goal_chunk(
        &mut self,
        comp: &Comp,
        chunk: &[u32],
        states: &[Vec<u32>],
        depth: u32,
        limit: u32,
        it: &mut Layers,
    ) -> Result<(), Stop> {
        let prunes = vec![Prune::Goal(limit); states.len()];
        let moves = self.batch_moves(comp, states, &prunes)?;
        for (k, per) in moves.iter().enumerate() {
            let pid = chunk[k];
            // States pruned by the bound, for the next bound.
            let stf = &states[k];
            let min_pruned = self.min_pruned(comp, stf, depth, Prune::Goal(limit));
            it.next_bound = it.next_bound.min(min_pruned);
            let (table_r, parent_r, next_r, budget) = (
                &mut it.table,
                &mut it.parent,
                &mut it.next,
                &mut self.budget,
            );
            Self::each_successor(per, &mut it.buf, |s| {
                record(table_r, parent_r, next_r, budget, s, pid)?;
                Ok(false)
            })?;
        }
        Ok(())
    }

    /// The smallest `depth + 1 + h` over the geometric successors of `st` that the bound
    /// pruned (a lower bound for the next iteration's bound; `INF` if none).
    fn min_pruned(&mut self, comp: &Comp, st: &[u32], depth: u32, prune: Prune) -> u32 {
        let limit = match prune {
            Prune::Goal(l) | Prune::Back(l, _) => l,
        };
        // A joint successor is pruned iff some agent's h exceeds `limit`; its f is the max
        // over agents. The smallest such f: for each agent the smallest h it can take, and the
        // smallest h above `limit`; combine.
        let m = comp.agents.len();
        let mut best_all = Vec::with_capacity(m); // min h over moves
        let mut best_over = Vec::with_capacity(m); // min h > limit over moves
        for a in 0..m {
            let g = comp.agents[a];
            let (c, t) = (st[1 + 2 * a], st[2 + 2 * a]);
            let cell = self.cell(c);
            let (mut lo, mut over) = (INF, INF);
            for d in Dir::ALL {
                let Some(tc) = self.grid.neighbour(cell, d) else {
                    continue;
                };
                let ti = self.grid.index_of(tc).unwrap_or(0) as u32;
                let letter = self.letters[g][ti as usize];
                let nexts: Vec<u32> = self.auts[g].successors(t, letter).to_vec();
                for t2 in nexts {
                    let hv = self.h(comp, a, ti, t2, &prune);
                    lo = lo.min(hv);
                    if hv > limit {
                        over = over.min(hv);
                    }
                }
            }
            if lo == INF {
                return INF;
            }
            best_all.push(lo);
            best_over.push(over);
        }
        let base = best_all.iter().copied().max().unwrap_or(0);
        let mut f = INF;
        for &over in &best_over {
            if over != INF {
                f = f.min(over.max(base));
            }
        }
        if f == INF {
            INF
        } else {
            depth + 1 + f
        }
    }

    /// The shortest accepting cycle through `s` (joint state), lexicographically smallest
    /// among the shortest; only cycles of length `≤ cap` when `cap` is given.
    fn cycle(&mut self, comp: &mut Comp, s: &[u32], cap: Option<u32>) -> Result<CycleResult, Stop> {
        // Its table is freed when it returns: so is its share of the memory estimate.
        let (bytes, per) = (self.budget.bytes, self.budget.state_bytes);
        let r = self.cycle_search(comp, s, cap);
        (self.budget.bytes, self.budget.state_bytes) = (bytes, per);
        r
    }

    fn cycle_search(
        &mut self,
        comp: &mut Comp,
        s: &[u32],
        cap: Option<u32>,
    ) -> Result<CycleResult, Stop> {
        let m = comp.agents.len();
        let Some(lower) = self.cycle_lower_bound(comp, s) else {
            // Not even some agent's relaxed product has an accepting cycle through it.
            return Ok(CycleResult::Exhausted);
        };
        if cap.is_some_and(|c| lower > c) {
            return Ok(CycleResult::Capped);
        }
        let stride = 1 + 2 * m + 2;
        self.budget.state_bytes = state_bytes(stride);
        let mut bound = lower;
        let mut buf = Vec::new();
        loop {
            if cap.is_some_and(|c| bound > c) {
                return Ok(CycleResult::Capped);
            }
            let mut it = Layers {
                table: StateTable::new(stride),
                parent: Vec::new(),
                next: Vec::new(),
                next_bound: INF,
                found: None,
                buf,
            };
            let m0 = self.joint_acc(comp, s);
            let mut root = s.to_vec();
            root.push(m0 as u32);
            root.push((m0 >> 32) as u32);
            it.table.insert(&root);
            self.budget.tick()?;
            self.budget.joint += 1;
            it.parent.push(INF);
            let mut layer = vec![0u32];
            let mut depth = 0u32;
            while !layer.is_empty() && it.found.is_none() && depth < bound {
                let limit = bound - depth - 1;
                for chunk in layer.chunks(CHUNK) {
                    if it.found.is_some() {
                        break;
                    }
                    self.expand_cycle_chunk(comp, s, chunk, depth, limit, &mut it)?;
                }
                layer = std::mem::take(&mut it.next);
                depth += 1;
            }
            if let Some(last) = it.found {
                let path = it.path(last, 1 + 2 * m);
                return Ok(CycleResult::Found(path.len() as u32, path));
            }
            // Nodes at depth == bound were not expanded: they bound the next iteration too.
            if !layer.is_empty() {
                it.next_bound = it.next_bound.min(bound + 1);
            }
            if it.next_bound == INF {
                return Ok(CycleResult::Exhausted);
            }
            bound = it.next_bound.max(bound + 1);
            buf = it.buf;
        }
    }

    /// The back-distances of each agent to `s` (into `comp.back`) and the length bound they
    /// give a cycle through `s` (at least 2); `None` when some agent has no accepting cycle
    /// through its part of `s`.
    fn cycle_lower_bound(&mut self, comp: &mut Comp, s: &[u32]) -> Option<u32> {
        let m = comp.agents.len();
        comp.back = Vec::with_capacity(m);
        let mut lower = 2u32;
        for a in 0..m {
            let g = comp.agents[a];
            let (dist, lb) = match self.relaxed[g].as_mut() {
                Some(r) => match r.node(s[1 + 2 * a], s[2 + 2 * a]) {
                    Some(v) => {
                        let lb = r.min_cycle(v);
                        (r.back_to(v).to_vec(), lb)
                    }
                    None => (Vec::new(), 2),
                },
                None => (Vec::new(), 2),
            };
            comp.back.push(dist);
            if lb == INF {
                return None;
            }
            lower = lower.max(lb);
        }
        Some(lower)
    }

    /// Expands the nodes (joint state, acceptance sets met) of a chunk at `depth` of the
    /// cycle search through `s`, within `limit` more steps; `it.found` is set to the node from
    /// which `s` is reached with every set met.
    fn expand_cycle_chunk(
        &mut self,
        comp: &Comp,
        s: &[u32],
        chunk: &[u32],
        depth: u32,
        limit: u32,
        it: &mut Layers,
    ) -> Result<(), Stop> {
        let m = comp.agents.len();
        let full = comp.full;
        let nodes: Vec<Vec<u32>> = chunk.iter().map(|&id| it.table.get(id).to_vec()).collect();
        let states: Vec<Vec<u32>> = nodes.iter().map(|n| n[..1 + 2 * m].to_vec()).collect();
        let prunes: Vec<Prune> = nodes
            .iter()
            .map(|n| {
                Prune::Back(
                    limit,
                    u64::from(n[1 + 2 * m]) | (u64::from(n[2 + 2 * m]) << 32),
                )
            })
            .collect();
        let moves = self.batch_moves(comp, &states, &prunes)?;
        for (k, per) in moves.iter().enumerate() {
            let pid = chunk[k];
            let node = &nodes[k];
            let mask = u64::from(node[1 + 2 * m]) | (u64::from(node[2 + 2 * m]) << 32);
            it.next_bound = it.next_bound.min(self.min_pruned(
                comp,
                &states[k],
                depth,
                Prune::Back(limit, mask),
            ));
            let mut hit = None;
            let auts = &self.auts;
            let (table_r, parent_r, next_r, budget) = (
                &mut it.table,
                &mut it.parent,
                &mut it.next,
                &mut self.budget,
            );
            let done = Self::each_successor(per, &mut it.buf, |st| {
                let mut acc = 0u64;
                for (a, &g) in comp.agents.iter().enumerate() {
                    acc |= shl(auts[g].accepting(st[2 + 2 * a]), comp.shift[a]);
                }
                let mask2 = mask | acc;
                if st == s && mask2 & full == full {
                    hit = Some(pid);
                    return Ok(true);
                }
                let mut key = st.to_vec();
                key.push(mask2 as u32);
                key.push((mask2 >> 32) as u32);
                record(table_r, parent_r, next_r, budget, &key, pid)?;
                Ok(false)
            })?;
            if done {
                it.found = hit;
                break;
            }
        }
        Ok(())
    }
}

/// The layers of one iteration of an iterative-deepening search ([`Engine::component`],
/// [`Engine::cycle_search`]): the nodes reached, each one's parent, the next layer, the
/// smallest bound that pruned something, the node that closed a cycle, and a scratch buffer.
/// Records `key`, reached from the node `pid`, in an iteration's layers: when it is new, it
/// counts against the budget as an explored joint state and joins the next layer.
#[inline]
fn record(
    table: &mut StateTable,
    parent: &mut Vec<u32>,
    next: &mut Vec<u32>,
    budget: &mut Budget,
    key: &[u32],
    pid: u32,
) -> Result<(), Stop> {
    let (id, new) = table.insert(key);
    if new {
        budget.tick()?;
        budget.joint += 1;
        parent.push(pid);
        next.push(id);
    }
    Ok(())
}

struct Layers {
    table: StateTable,
    parent: Vec<u32>,
    next: Vec<u32>,
    next_bound: u32,
    found: Option<u32>,
    buf: Vec<u32>,
}

impl Layers {
    /// The first `width` values of the nodes on the path from a root to `last`, root first.
    fn path(&self, last: u32, width: usize) -> Vec<Vec<u32>> {
        let mut path = Vec::new();
        let mut v = last;
        while v != INF {
            path.push(self.table.get(v)[..width].to_vec());
            v = self.parent[v as usize];
        }
        path.reverse();
        path
    }
}

pub(crate) enum CycleResult {
    /// Length and the states `s, v1, …, v_{c-1}` (then back to `s`).
    Found(u32, Vec<Vec<u32>>),
    /// No accepting cycle through the state at all.
    Exhausted,
    /// None of length `≤ cap`.
    Capped,
}

/// The predecessors (offsets, sources) of the graph with successors `succ_off`, `succ` on `n`
/// nodes.
fn predecessors(n: usize, succ_off: &[u32], succ: &[u32]) -> (Vec<u32>, Vec<u32>) {
    let mut count = vec![0u32; n + 1];
    for &v in succ {
        count[v as usize + 1] += 1;
    }
    for k in 0..n {
        count[k + 1] += count[k];
    }
    let pred_off = count.clone();
    let mut fill = count;
    let mut pred = vec![0u32; succ.len()];
    for u in 0..n {
        for &v in &succ[succ_off[u] as usize..succ_off[u + 1] as usize] {
            pred[fill[v as usize] as usize] = u as u32;
            fill[v as usize] += 1;
        }
    }
    (pred_off, pred)
}

/// Per node, the steps to an accepting strongly connected component (one with a cycle that
/// meets all `sets` acceptance sets; `node_acc`: each node's sets), `INF` when none is
/// reachable.
fn goal_distances(
    sets: usize,
    node_acc: &[u64],
    succ_off: &[u32],
    succ: &[u32],
    pred_off: &[u32],
    pred: &[u32],
) -> Vec<u32> {
    let n = node_acc.len();
    let full: u64 = if sets >= 64 {
        u64::MAX
    } else {
        (1u64 << sets) - 1
    };
    let comp = crate::subsume::tarjan(n, succ_off, succ);
    let ncomp = comp.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
    let mut size = vec![0u32; ncomp];
    let mut acc = vec![0u64; ncomp];
    for (&c, &a) in comp.iter().zip(node_acc) {
        size[c as usize] += 1;
        acc[c as usize] |= a;
    }
    let mut to_goal = vec![INF; n];
    let mut queue = Vec::new();
    for v in 0..n {
        let c = comp[v] as usize;
        // No self-loops exist (the cell changes at every step), so a cycle needs two states.
        if size[c] >= 2 && acc[c] & full == full {
            to_goal[v] = 0;
            queue.push(v as u32);
        }
    }
    let mut qi = 0;
    while qi < queue.len() {
        let v = queue[qi] as usize;
        qi += 1;
        for &p in &pred[pred_off[v] as usize..pred_off[v + 1] as usize] {
            if to_goal[p as usize] == INF {
                to_goal[p as usize] = to_goal[v] + 1;
                queue.push(p);
            }
        }
    }
    to_goal
}
