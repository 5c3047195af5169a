//! Building the location graph: semantic (the run states some δ-word reaches), falling back
//! to syntactic; the candidate edges, their pruning and the compaction of the clocks.

use super::expand::*;
use super::*;

/// Builds the graph of `tba`: semantic, falling back to syntactic (see [`build_graph`]).
pub(super) fn build_semantic_or_syntactic(
    tba: &mut Tba,
    acc_index: &[Option<u8>],
    f: &Formula,
    limits: &TbaLimits,
    force_syntactic: bool,
    budget: &Budget,
) -> Result<(), Diagnostic> {
    // Semantic construction first (smallest automaton); when its run states exceed the
    // budget, fall back to the syntactic one (every candidate edge, every target location).
    // Ordered copies (`Copies::Multi`, `Copies::Blocks`) keep the syntactic automaton linear
    // in the copies, but their reachable valuations grow like the subsets of the recent
    // positions: with more than `SEMANTIC_ORDERED_CLOCKS` such clocks the exploration would
    // only run into its budget, so the syntactic construction is used at once.
    let ordered: usize = tba
        .copies
        .iter()
        .map(|c| match c {
            Some(Copies::Multi { count, .. } | Copies::Blocks { count, .. }) => *count as usize,
            _ => 0,
        })
        .sum();
    // With ordered copies the exploration either ends soon or runs into its budget: a
    // smaller budget keeps the fallback fast.
    let sem_budget = state_budget(limits, tba.clocks.len()).min(if ordered > 0 {
        SEMANTIC_STATES_ORDERED
    } else {
        SEMANTIC_STATES
    });
    let first = if force_syntactic || ordered > SEMANTIC_ORDERED_CLOCKS {
        Err(None)
    } else {
        build_graph(tba, acc_index, f, limits, Some(sem_budget), budget)
    };
    match first {
        Ok(()) => {}
        Err(Some(d)) => return Err(d),
        Err(None) => build_graph(tba, acc_index, f, limits, None, budget).map_err(|e| {
            // The syntactic construction has no run-state budget: it ends in one of the caps.
            e.unwrap_or_else(|| limit_diag(f, limits, Cap::Locations, String::new()))
        })?,
    }
    Ok(())
}

/// An edge before the location graph is final: target by (core, acceptance).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Proto {
    core: u32,
    acc: u64,
    pos: u64,
    neg: u64,
    guard: Vec<ClockGuard>,
    resets: Vec<u16>,
    keep: Vec<(u16, u16)>,
}

impl Proto {
    /// Estimated bytes of a candidate edge (and of the edge it becomes): the struct, its
    /// vectors with the allocator's share, and a flag.
    fn bytes(&self) -> u64 {
        (std::mem::size_of::<Proto>()
            + 3 * ALLOC_OVERHEAD
            + 1
            + self.guard.len() * std::mem::size_of::<ClockGuard>()
            + self.resets.len() * 2
            + self.keep.len() * 4) as u64
    }
}

fn mk_core(root: bool, obligations: Vec<(Id, Option<u16>)>, ir: &Ir) -> Core {
    let mut invariant = Vec::new();
    let mut active = Vec::new();
    for &(id, c) in &obligations {
        if let Some(c) = c {
            active.push(c);
            if let Node::Until(t, ..) | Node::Next(t, _) = ir.node(id) {
                if let Some(h) = t.hi {
                    invariant.push((c, h));
                }
            }
        }
    }
    active.sort();
    invariant.sort();
    Core {
        root,
        obligations,
        invariant,
        active,
        edges: Vec::new(),
    }
}

/// The delays (in ticks) worth trying from a valuation: `1..=d` where at `d` every active
/// clock is saturated (larger delays give the same valuation).
fn useful_delays(active: &[u16], v: &[u32], saturation: u32) -> u32 {
    active
        .iter()
        .map(|&c| saturation.saturating_sub(v[c as usize]))
        .max()
        .unwrap_or(1)
        .max(1)
}

/// Most run states explored (building, emptiness): 16 per allowed location, and at most
/// 2^24 clock values in total (64 MiB), so a limit is hit long before memory runs out.
pub fn state_budget(limits: &TbaLimits, clocks: usize) -> usize {
    (limits.max_locations.max(1) as usize)
        .saturating_mul(16)
        .min((1usize << 24) / clocks.max(1))
}

/// The clocks active in a target and not reset, with the clock each takes its value from:
/// `(c, d)` for a move `c := d`, `(c, c)` otherwise. All three lists are sorted by clock (a
/// merge, linear in their lengths).
fn kept_clocks(active: &[u16], resets: &[u16], moves: &[(u16, u16)]) -> Vec<(u16, u16)> {
    let mut out = Vec::with_capacity(active.len());
    let (mut r, mut m) = (0, 0);
    for &c in active {
        while r < resets.len() && resets[r] < c {
            r += 1;
        }
        if resets.get(r) == Some(&c) {
            continue;
        }
        while m < moves.len() && moves[m].0 < c {
            m += 1;
        }
        match moves.get(m) {
            Some(&(to, from)) if to == c => out.push((c, from)),
            _ => out.push((c, c)),
        }
    }
    out
}

/// Drops an edge when another one with the same target, clock guard, resets and moves has a weaker
/// letter guard (its literals are a subset). Keeps the order.
fn drop_subsumed(edges: Vec<Edge>) -> Vec<Edge> {
    /// Edges that differ only in their letter guard have the same key.
    fn same_key(a: &Edge, b: &Edge) -> bool {
        a.target == b.target && a.guard == b.guard && a.resets == b.resets && a.keep == b.keep
    }
    /// A hash of the key, one word per guard atom and per kept clock.
    fn fingerprint(e: &Edge) -> u64 {
        let mut h = Fx::default();
        h.write_u64(e.target as u64);
        for g in &e.guard {
            h.write_u64(
                (g.clock as u64) << 48 ^ (g.lo as u64) << 16 ^ g.hi.map_or(0, |x| x as u64 + 1),
            );
        }
        h.write_u64(u64::MAX);
        for &r in &e.resets {
            h.write_u64(r as u64);
        }
        h.write_u64(u64::MAX);
        for &(c, d) in &e.keep {
            h.write_u64((c as u64) << 16 | d as u64);
        }
        h.finish()
    }
    let prints: Vec<u64> = edges.iter().map(fingerprint).collect();
    let mut groups: HashMap<u64, Vec<usize>> = HashMap::default();
    for (i, &f) in prints.iter().enumerate() {
        groups.entry(f).or_default().push(i);
    }
    let keep: Vec<bool> = edges
        .iter()
        .zip(&prints)
        .map(|(e, f)| {
            !groups[f].iter().any(|&j| {
                let o = &edges[j];
                (o.pos, o.neg) != (e.pos, e.neg)
                    && o.pos & e.pos == o.pos
                    && o.neg & e.neg == o.neg
                    && same_key(o, e)
            })
        })
        .collect();
    edges
        .into_iter()
        .zip(keep)
        .filter_map(|(e, k)| k.then_some(e))
        .collect()
}

/// Most run states the semantic construction explores before falling back.
pub const SEMANTIC_STATES: usize = 1 << 16;
/// Most run states the semantic construction explores, with ordered copies, before falling
/// back.
pub const SEMANTIC_STATES_ORDERED: usize = 1 << 12;
/// Most clocks of ordered copies for which the semantic construction is tried.
pub const SEMANTIC_ORDERED_CLOCKS: usize = 10;

/// Builds the locations and edges.
///
/// Semantic (`semantic = Some(budget)`): only what some run on a δ-word can use: the
/// reachable run states (location, saturated valuation) are explored with every delay (one
/// tick at a time, stopping at a delayed valuation already tried from an earlier state); the
/// cores (sets of pending obligations) are expanded into candidate edges on first use; an edge
/// is kept iff it is enabled in some reachable state. Dropping never-enabled edges (and so
/// unreachable locations) does not change the set of runs. `Err(None)` when more than
/// `budget` run states (or 4 × `budget` delayed valuations) are reachable.
///
/// Syntactic (`None`): every candidate edge of every reached core, every target location
/// (larger, but its size does not depend on the clock values).
fn build_graph(
    tba: &mut Tba,
    acc_index: &[Option<u8>],
    f: &Formula,
    limits: &TbaLimits,
    semantic: Option<usize>,
    budget: &Budget,
) -> Result<(), Option<Diagnostic>> {
    let syntactic = semantic.is_none();
    let full = tba.full_acceptance();
    let nclocks = tba.clocks.len();

    let mut g = Graph::new(&tba.ir);
    let mut exp = Expander {
        ir: &tba.ir,
        copies: &tba.copies,
        acc_index,
        budget: expansion_budget(limits),
        deadline: budget.deadline,
        max_bytes: budget.max_bytes.unwrap_or(u64::MAX),
        held: 0,
        out_bytes: 0,
    };
    let cx = BuildCx {
        f,
        limits,
        max_loc: limits.max_locations.max(1) as usize,
        syntactic,
        max_edges: EDGES_PER_LOCATION.saturating_mul(limits.max_locations.max(1) as u64),
        max_bytes: budget.max_bytes.unwrap_or(u64::MAX),
        budget0: exp.budget,
        nclocks,
        sat: tba.saturation,
        delta: tba.delta,
    };
    let stage = "the construction of the task's automaton";
    let mut popped: u64 = 0;
    // The syntactic construction ignores clock values: its run states are locations.
    let mut runs = Runs::new(
        if syntactic { 0 } else { nclocks },
        semantic.unwrap_or(usize::MAX),
    );

    while let Some((loc, val)) = runs.queue.pop_front() {
        popped += 1;
        let est = g.bytes + runs.bytes();
        if popped.is_multiple_of(DEADLINE_STRIDE) {
            if budget.expired() {
                release_later((g, runs));
                return Err(Some(budget.time_limit(f.span, stage)));
            }
            if est > cx.max_bytes {
                let note = format!(
                    "{} locations, {} run states so far",
                    g.locations.len(),
                    runs.seen.len()
                );
                return Err(Some(cx.memory(est, note)));
            }
        }
        let ci = g.locations[loc as usize].core as usize;
        if g.protos[ci].is_none() {
            exp.held = est;
            if let Err(e) = g.expand_core(&mut exp, ci, full) {
                if let Exhausted::Time = e {
                    release_later((g, runs));
                    return Err(Some(budget.time_limit(f.span, stage)));
                }
                return Err(Some(cx.exhausted(e, &g)));
            }
            cx.check_expanded(&g, &runs)?;
        }
        let Some(ps) = g.protos[ci].take() else {
            continue;
        };
        let active = std::mem::take(&mut g.cores[ci].active);
        let invariant = std::mem::take(&mut g.cores[ci].invariant);
        let from = RunState {
            ci,
            loc,
            val,
            active: &active,
            invariant: &invariant,
        };
        let outcome = cx.explore(&mut g, &mut runs, from, &ps);
        g.protos[ci] = Some(ps);
        g.cores[ci].active = active;
        g.cores[ci].invariant = invariant;
        outcome?;
    }
    g.finish(tba);
    Ok(())
}

/// The run states of [`build_graph`]'s exploration.
struct Runs {
    seen: HashSet<(u32, Box<[u32]>)>,
    queue: std::collections::VecDeque<(u32, Box<[u32]>)>,
    /// Delayed valuations (core, clock values after a delay, before reading a letter) already
    /// tried.
    waiting: HashSet<(u32, Box<[u32]>)>,
    max_states: usize,
    /// How many delayed valuations may be kept.
    max_waiting: usize,
    /// Clock values per run state (0 for the syntactic construction).
    width: usize,
    /// Bytes of one run state in `seen` and `queue` (or `waiting`).
    state_bytes: u64,
}

impl Runs {
    /// The initial run state (location 0, every clock 0), reached.
    fn new(width: usize, max_states: usize) -> Self {
        let zero: Box<[u32]> = vec![0u32; width].into_boxed_slice();
        let mut runs = Runs {
            seen: HashSet::default(),
            queue: std::collections::VecDeque::new(),
            waiting: HashSet::default(),
            max_states,
            max_waiting: max_states.saturating_mul(4),
            width,
            // Its clock values twice, two boxes with the allocator's share, the location and
            // the hash table's share (with its growth).
            state_bytes: 8 * width as u64 + 128,
        };
        runs.seen.insert((0, zero.clone()));
        runs.queue.push_back((0, zero));
        runs
    }

    /// Estimated bytes of the run states and delayed valuations kept.
    #[inline]
    fn bytes(&self) -> u64 {
        self.state_bytes * (self.seen.len() + self.waiting.len()) as u64
    }
}

/// A run state being explored: its core, location and clock values, and the core's active
/// clocks and invariant.
struct RunState<'a> {
    ci: usize,
    loc: u32,
    val: Box<[u32]>,
    active: &'a [u16],
    invariant: &'a [(u16, u32)],
}

/// The parameters and limits of one [`build_graph`].
struct BuildCx<'a> {
    f: &'a Formula,
    limits: &'a TbaLimits,
    max_loc: usize,
    syntactic: bool,
    max_edges: u64,
    max_bytes: u64,
    /// The expansion-step budget at the start.
    budget0: u64,
    nclocks: usize,
    sat: u32,
    delta: Q,
}

impl BuildCx<'_> {
    /// The `max_memory` limit's diagnostic for the estimate `est`.
    fn memory(&self, est: u64, note: String) -> Diagnostic {
        limit_diag(self.f, self.limits, Cap::Memory(est, self.max_bytes), note)
    }

    /// The diagnostic of an expansion stopped by its steps or the memory estimate.
    fn exhausted(&self, e: Exhausted, g: &Graph) -> Diagnostic {
        if let Exhausted::Memory(bytes) = e {
            let note = format!(
                "{} locations so far, expanding the edges of one of them",
                g.locations.len()
            );
            return self.memory(bytes, note);
        }
        limit_diag(
            self.f,
            self.limits,
            Cap::Expansion,
            format!(
                "expansion stopped after {} steps ({} locations so far)",
                self.budget0,
                g.locations.len()
            ),
        )
    }

    /// The caps on candidate edges and memory after a core's expansion.
    fn check_expanded(&self, g: &Graph, runs: &Runs) -> Result<(), Option<Diagnostic>> {
        if g.edge_total > self.max_edges {
            return Err(Some(limit_diag(
                self.f,
                self.limits,
                Cap::Edges,
                format!("{} locations so far", g.locations.len()),
            )));
        }
        let est = g.bytes + runs.bytes();
        if est > self.max_bytes {
            let note = format!(
                "{} locations, {} candidate edges so far",
                g.locations.len(),
                g.edge_total
            );
            return Err(Some(self.memory(est, note)));
        }
        Ok(())
    }

    /// Every useful delay from the run state `s`, then every candidate edge `ps` of its core
    /// enabled after it.
    #[inline]
    fn explore(
        &self,
        g: &mut Graph,
        runs: &mut Runs,
        s: RunState,
        ps: &[Proto],
    ) -> Result<(), Option<Diagnostic>> {
        let (syntactic, sat) = (self.syntactic, self.sat);
        let dmax = if s.loc == 0 || syntactic {
            0
        } else {
            useful_delays(s.active, &s.val, sat)
        };
        let dmin = if s.loc == 0 || syntactic { 0 } else { 1 };
        let mut v = s.val;
        for d in dmin..=dmax {
            if d > 0 {
                for &c in s.active {
                    let x = &mut v[c as usize];
                    *x = x.saturating_add(1).min(sat);
                }
            }
            if !syntactic && s.invariant.iter().any(|&(c, h)| v[c as usize] > h) {
                break; // larger delays violate it too
            }
            if d > 0 {
                // The valuation after the delay, before the letter: when an earlier state
                // reached it, its letters and every longer delay have been tried from there
                // (same core, same clock values), so nothing new follows. This keeps the
                // exploration linear in the run states instead of states × delays.
                let key = (s.ci as u32, v.clone());
                if runs.waiting.contains(&key) {
                    break;
                }
                if runs.waiting.len() >= runs.max_waiting {
                    return Err(None);
                }
                runs.waiting.insert(key);
            }
            self.take_edges(g, runs, s.ci, &v, ps)?;
        }
        Ok(())
    }

    /// The candidate edges `ps` of core `ci` enabled at the clock values `v`: marked used, and
    /// their target run states reached.
    #[inline]
    fn take_edges(
        &self,
        g: &mut Graph,
        runs: &mut Runs,
        ci: usize,
        v: &[u32],
        ps: &[Proto],
    ) -> Result<(), Option<Diagnostic>> {
        'edges: for (k, e) in ps.iter().enumerate() {
            if !self.syntactic {
                for gd in &e.guard {
                    let x = v[gd.clock as usize];
                    if x < gd.lo || gd.hi.is_some_and(|h| x > h) {
                        continue 'edges;
                    }
                }
            }
            g.used[ci][k] = true;
            let Some(tloc) = g.location(e.core, e.acc, self.max_loc) else {
                return Err(Some(limit_diag(
                    self.f,
                    self.limits,
                    Cap::Locations,
                    format!(
                        "{} clocks, δ = {}",
                        self.nclocks,
                        rational::display(&self.delta)
                    ),
                )));
            };
            let mut w = vec![0u32; runs.width].into_boxed_slice();
            if !self.syntactic {
                for &(c, from) in &e.keep {
                    w[c as usize] = v[from as usize];
                }
            }
            let st = (tloc, w);
            if !runs.seen.contains(&st) {
                if runs.seen.len() >= runs.max_states {
                    return Err(None);
                }
                runs.seen.insert(st.clone());
                runs.queue.push_back(st);
            }
        }
        Ok(())
    }
}

/// A core's key: initial or not, and its entries; hashed one word per entry.
#[derive(PartialEq, Eq)]
struct CoreKey(bool, Vec<Entry>);

impl std::hash::Hash for CoreKey {
    fn hash<H: Hasher>(&self, h: &mut H) {
        h.write_u8(self.0 as u8);
        h.write_usize(self.1.len());
        for &(id, c) in &self.1 {
            h.write_u64((id as u64) << 32 | c.map_or(0, |c| c as u64 + 1));
        }
    }
}

/// The construction's state: the cores (sets of pending obligations) reached, with their
/// candidate edges once expanded, and the locations (core, acceptance) reached.
struct Graph {
    core_ids: HashMap<CoreKey, u32>,
    cores: Vec<Core>,
    /// Candidate edges per core, sorted (`None` until the core is expanded).
    protos: Vec<Option<Vec<Proto>>>,
    /// Per core and candidate edge: enabled in some reached run state.
    used: Vec<Vec<bool>>,
    loc_ids: HashMap<(u32, u64), u32>,
    locations: Vec<Location>,
    /// Candidate edges of all expanded cores.
    edge_total: u64,
    /// Estimated bytes of the cores and candidate edges built (see [`Proto::bytes`]).
    bytes: u64,
}

impl Graph {
    /// The initial core (the formula required at the first position) and location.
    fn new(ir: &Ir) -> Self {
        let mut g = Graph {
            core_ids: HashMap::default(),
            cores: vec![mk_core(true, Vec::new(), ir)],
            protos: vec![None],
            used: vec![Vec::new()],
            loc_ids: HashMap::default(),
            locations: vec![Location { core: 0, acc: 0 }],
            edge_total: 0,
            bytes: 0,
        };
        g.core_ids.insert(CoreKey(true, Vec::new()), 0);
        g.loc_ids.insert((0, 0), 0);
        g
    }

    /// The id of the (non-initial) core with these entries, created when new.
    fn core_id(&mut self, entries: Vec<Entry>, ir: &Ir) -> u32 {
        let key = CoreKey(false, entries);
        if let Some(&c) = self.core_ids.get(&key) {
            return c;
        }
        let c = self.cores.len() as u32;
        // The core (its entries, active clocks, invariant) and its key in `core_ids`.
        self.bytes += 256 + 20 * key.1.len() as u64;
        self.cores.push(mk_core(false, key.1.clone(), ir));
        self.protos.push(None);
        self.used.push(Vec::new());
        self.core_ids.insert(key, c);
        c
    }

    /// The location (core, acceptance), created when new; `None` at `max_loc` locations.
    fn location(&mut self, core: u32, acc: u64, max_loc: usize) -> Option<u32> {
        if let Some(&l) = self.loc_ids.get(&(core, acc)) {
            return Some(l);
        }
        if self.locations.len() >= max_loc {
            return None;
        }
        let l = self.locations.len() as u32;
        self.locations.push(Location { core, acc });
        self.loc_ids.insert((core, acc), l);
        Some(l)
    }

    /// Expands core `ci` into its candidate edges (`protos[ci]`, sorted, distinct).
    fn expand_core(&mut self, exp: &mut Expander, ci: usize, full: u64) -> Result<(), Exhausted> {
        let mut stack = Vec::new();
        let mut young_hi = Vec::new();
        let mut groups: Vec<(Id, u16)> = Vec::new();
        for &(id, c) in self.cores[ci].obligations.iter().rev() {
            match exp.copies[id as usize] {
                Some(Copies::Pair { .. }) if c.is_none() => {
                    young_hi.push(id); // order marker, not an obligation
                }
                Some(Copies::Multi { .. } | Copies::Blocks { .. }) => match groups.last_mut() {
                    Some((g, n)) if *g == id => *n += 1,
                    _ => groups.push((id, 1)),
                },
                _ => stack.push(Req::Pending(id, c)),
            }
        }
        stack.extend(groups.into_iter().map(|(id, n)| Req::Group(id, n)));
        if self.cores[ci].root {
            stack.push(Req::Now(exp.ir.root));
        }
        let mut partials = Vec::new();
        exp.out_bytes = 0;
        if let Err(e) = exp.expand(Partial::default(), stack, &mut partials) {
            release_later(partials);
            return Err(e);
        }
        let mut set = Vec::with_capacity(partials.len());
        let mut rest = partials.into_iter().enumerate();
        while let Some((k, p)) = rest.next() {
            if k as u64 % DEADLINE_STRIDE == DEADLINE_STRIDE - 1
                && exp.deadline.is_some_and(|d| Instant::now() >= d)
            {
                release_later((set, rest));
                return Err(Exhausted::Time);
            }
            for t in exp.targets(&p, &young_hi) {
                // The extra atoms of a target constrain a copy of the partial's guard.
                let mut q = Partial {
                    guard: p.guard.clone(),
                    ..Partial::default()
                };
                if !t
                    .guard
                    .iter()
                    .all(|&(c, lo, hi)| q.constrain(Age::Clock(c), lo, hi))
                {
                    continue;
                }
                let Target {
                    entries,
                    resets,
                    moves,
                    ..
                } = t;
                let core = self.core_id(entries, exp.ir);
                // Drop atoms implied by every pending age being ≥ 1 tick.
                let mut guard: Vec<ClockGuard> = q
                    .guard
                    .into_iter()
                    .filter(|g| g.lo > 1 || g.hi.is_some())
                    .collect();
                guard.sort();
                let keep = kept_clocks(&self.cores[core as usize].active, &resets, &moves);
                set.push(Proto {
                    core,
                    acc: !p.postponed & full,
                    pos: p.pos,
                    neg: p.neg,
                    guard,
                    resets,
                    keep,
                });
            }
        }
        // Sorted and distinct (the order the exploration numbers new locations in).
        set.sort_unstable();
        set.dedup();
        self.edge_total += set.len() as u64;
        self.bytes += set.iter().map(Proto::bytes).sum::<u64>();
        self.used[ci] = vec![false; set.len()];
        self.protos[ci] = Some(set);
        Ok(())
    }

    /// The automaton: reached cores in order of first use, used edges only, unused clocks
    /// dropped.
    fn finish(mut self, tba: &mut Tba) {
        let mut core_map: HashMap<u32, u32> = HashMap::default();
        let mut final_cores: Vec<Core> = Vec::new();
        for loc in &mut self.locations {
            let nc = match core_map.get(&loc.core) {
                Some(&c) => c,
                None => {
                    let c = final_cores.len() as u32;
                    let old = &mut self.cores[loc.core as usize];
                    final_cores.push(Core {
                        root: old.root,
                        obligations: std::mem::take(&mut old.obligations),
                        invariant: std::mem::take(&mut old.invariant),
                        active: std::mem::take(&mut old.active),
                        edges: Vec::new(),
                    });
                    core_map.insert(loc.core, c);
                    c
                }
            };
            loc.core = nc;
        }
        for (&old, &new) in &core_map {
            let Some(ps) = self.protos[old as usize].take() else {
                continue;
            };
            let mut edges: Vec<Edge> = Vec::with_capacity(ps.len());
            for (k, e) in ps.into_iter().enumerate() {
                if !self.used[old as usize][k] {
                    continue;
                }
                let Some(&target) = self.loc_ids.get(&(e.core, e.acc)) else {
                    continue;
                };
                edges.push(Edge {
                    target,
                    pos: e.pos,
                    neg: e.neg,
                    guard: e.guard,
                    resets: e.resets,
                    keep: e.keep,
                });
            }
            // Distinct edges (one location per (core, acceptance)): any sort gives this order.
            edges.sort_unstable();
            final_cores[new as usize].edges = drop_subsumed(edges);
        }
        let map = compact_clocks(tba, &mut final_cores);
        tba.clock_map = map;
        tba.cores = final_cores;
        tba.locations = self.locations;
    }
}

/// Keeps the clocks some core uses, renumbered in order (copy indices per obligation stay
/// 0, 1, …); returns the map from construction clock numbers.
fn compact_clocks(tba: &mut Tba, cores: &mut [Core]) -> Vec<Option<u16>> {
    let nclocks = tba.clocks.len();
    let mut used_clock = vec![false; nclocks];
    for c in cores.iter() {
        for &k in &c.active {
            used_clock[k as usize] = true;
        }
    }
    let mut map: Vec<Option<u16>> = vec![None; nclocks];
    let mut clocks = Vec::new();
    for (k, info) in tba.clocks.iter().enumerate() {
        if used_clock[k] {
            map[k] = Some(clocks.len() as u16);
            clocks.push(info.clone());
        }
    }
    let m = |k: u16| map[k as usize].unwrap_or(k);
    let identity = map.iter().enumerate().all(|(k, c)| *c == Some(k as u16));
    for c in cores.iter_mut().filter(|_| !identity) {
        for o in &mut c.obligations {
            o.1 = o.1.map(m);
        }
        for i in &mut c.invariant {
            i.0 = m(i.0);
        }
        for k in &mut c.active {
            *k = m(*k);
        }
        for e in &mut c.edges {
            for g in &mut e.guard {
                g.clock = m(g.clock);
            }
            for r in &mut e.resets {
                *r = m(*r);
            }
            for k in &mut e.keep {
                *k = (m(k.0), m(k.1));
            }
        }
    }
    let mut next_copy: HashMap<Id, u16> = HashMap::default();
    for info in &mut clocks {
        let n = next_copy.entry(info.obligation).or_insert(0);
        info.copy = *n;
        *n += 1;
    }
    tba.clocks = clocks;
    map
}
