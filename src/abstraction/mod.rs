//! The abstraction (Def. 9, Algorithm 1, docs/semantics.md §7): which transitions of which agent exist
//! in which context, decided lazily, memoized, and decided in parallel in batches.
//!
//! A transition `p →ℓ̃ p'` of agent `i` exists *in a context*: the cells of `i`'s neighbours
//! (in `Agent::neighbours` order) at `t_k`, and whether `k = 0` (then the agent starts at
//! `x_i(0)`, not at the centre of `p`). A [`TransitionOracle`] decides one such transition (the
//! ROCP does it for real, [`GeometricOracle`] on the geometry alone); [`Abstraction`] caches the
//! answers by [`TransitionKey`] and can block a transition after validation fails (§9).
//!
//! The core does no I/O: progress is reported through a callback (the CLI draws the bar).

use crate::fx::{self, FxHashMap};
use crate::geometry::{Dir, Grid, Hex};
use rayon::prelude::*;
use serde::Serialize;
use std::any::Any;
use std::sync::Arc;

/// One transition in its context: the memoization key of the abstraction.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct TransitionKey {
    /// Index into `Model::agents`.
    pub agent: usize,
    /// The source cell `p`.
    pub cell: Hex,
    /// The direction ℓ̃; the target is `cell.step(dir)`.
    pub dir: Dir,
    /// The cells of the agent's neighbours at `t_k`, in `Agent::neighbours` order.
    pub context: Vec<Hex>,
    /// `k = 0`: every agent is at its start position `x_i(0)` (which need not be the centre of
    /// its cell), not at a cell centre.
    pub initial: bool,
}

impl TransitionKey {
    pub fn target(&self) -> Hex {
        self.cell.step(self.dir)
    }
}

impl std::fmt::Display for TransitionKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "agent {} {} -{}-> {}",
            self.agent,
            self.cell,
            self.dir.name(),
            self.target()
        )?;
        if !self.context.is_empty() {
            write!(f, " with neighbours at")?;
            for (k, c) in self.context.iter().enumerate() {
                write!(f, "{}{c}", if k == 0 { " " } else { ", " })?;
            }
        }
        if self.initial {
            write!(f, " (from the start position)")?;
        }
        Ok(())
    }
}

/// What the oracle found out about a transition.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "verdict", rename_all = "snake_case")]
pub enum Verdict {
    /// The transition exists; `cost` is the optimal ROCP cost (0 for the geometric oracle).
    Enabled { cost: f64 },
    /// The transition does not exist; `reason` names the binding constraint.
    Blocked { reason: String },
    /// The solver failed: the transition is treated as absent, but this is not infeasibility
    /// and is reported as a solver failure.
    SolverFailure { status: String },
    /// The oracle enabled it, but closed-loop validation failed on it (docs/semantics.md §9).
    Invalidated { reason: String },
}

/// The oracle's answer: whether the transition is enabled, the verdict behind it, and an opaque
/// payload (for example the ROCP solution, so that realization can reuse it).
#[derive(Clone, Debug)]
pub struct TransitionResult {
    pub enabled: bool,
    pub verdict: Verdict,
    pub payload: Option<Payload>,
}

/// An opaque, shareable payload.
#[derive(Clone)]
pub struct Payload(pub Arc<dyn Any + Send + Sync>);

impl std::fmt::Debug for Payload {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Payload(..)")
    }
}

impl TransitionResult {
    /// Whether the answer is a solver failure (absent, but not infeasible).
    pub fn is_solver_failure(&self) -> bool {
        matches!(self.verdict, Verdict::SolverFailure { .. })
    }

    pub fn enabled(cost: f64) -> TransitionResult {
        TransitionResult {
            enabled: true,
            verdict: Verdict::Enabled { cost },
            payload: None,
        }
    }

    pub fn blocked(reason: impl Into<String>) -> TransitionResult {
        TransitionResult {
            enabled: false,
            verdict: Verdict::Blocked {
                reason: reason.into(),
            },
            payload: None,
        }
    }

    pub fn solver_failure(status: impl Into<String>) -> TransitionResult {
        TransitionResult {
            enabled: false,
            verdict: Verdict::SolverFailure {
                status: status.into(),
            },
            payload: None,
        }
    }

    pub fn with_payload(mut self, p: Arc<dyn Any + Send + Sync>) -> TransitionResult {
        self.payload = Some(Payload(p));
        self
    }
}

/// Decides whether one transition exists in its context. Must be a pure function of the key
/// (the search relies on it for determinism) and safe to call from several threads.
pub trait TransitionOracle: Sync {
    fn decide(&self, key: &TransitionKey) -> TransitionResult;
}

/// Every move to an adjacent cell of W is enabled, whatever the context. The abstraction of
/// the geometry alone: used in tests, benchmarks and for "unsatisfiable on the geometry alone".
pub struct GeometricOracle<'g> {
    pub grid: &'g Grid,
}

impl TransitionOracle for GeometricOracle<'_> {
    fn decide(&self, key: &TransitionKey) -> TransitionResult {
        if self.grid.contains(key.cell) && self.grid.contains(key.target()) {
            TransitionResult::enabled(0.0)
        } else {
            TransitionResult::blocked("target outside the workspace")
        }
    }
}

/// Counters of the abstraction. All are deterministic for a deterministic search.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct AbstractionStats {
    /// Transitions the oracle decided (each at most once).
    pub decided: u64,
    /// Queries of the search answered from the cache.
    pub cache_hits: u64,
    /// Decided transitions that are enabled.
    pub enabled: u64,
    /// Decided transitions the oracle blocked.
    pub blocked: u64,
    /// Decided transitions whose solve failed.
    pub solver_failures: u64,
    /// Transitions blocked after validation.
    pub invalidated: u64,
}

struct Entry {
    result: TransitionResult,
    /// Decided by a prefetch and not yet queried: its first query is not a cache hit.
    fresh: bool,
    /// Decided elsewhere (`record`, `block`), not by this abstraction's oracle.
    external: bool,
}

/// A transition with one neighbour of its context: agent, source cell, direction, the
/// neighbour's slot and its cell.
type Move = (usize, Hex, Dir, usize, Hex);

/// The memoized abstraction: all agents' transitions, keyed by [`TransitionKey`], filled lazily.
pub struct Abstraction<'a> {
    oracle: &'a dyn TransitionOracle,
    grid: &'a Grid,
    table: FxHashMap<TransitionKey, Entry>,
    stats: AbstractionStats,
    progress: Option<Box<dyn Fn(u64) + 'a>>,
    /// Per move (agent, cell, direction) with one neighbour at one cell: in how many contexts
    /// a decision made elsewhere enabled it and in how many it did not.
    moves: FxHashMap<Move, (u32, u32)>,
}

impl<'a> Abstraction<'a> {
    pub fn new(oracle: &'a dyn TransitionOracle, grid: &'a Grid) -> Abstraction<'a> {
        Abstraction {
            oracle,
            grid,
            table: fx::map(),
            stats: AbstractionStats::default(),
            progress: None,
            moves: fx::map(),
        }
    }

    /// Calls `f(decided)` after every batch of decisions (for a progress display).
    pub fn with_progress(mut self, f: impl Fn(u64) + 'a) -> Abstraction<'a> {
        self.progress = Some(Box::new(f));
        self
    }

    pub fn grid(&self) -> &'a Grid {
        self.grid
    }

    pub fn stats(&self) -> AbstractionStats {
        self.stats
    }

    /// How many transitions the abstraction keeps.
    pub fn len(&self) -> usize {
        self.table.len()
    }

    pub fn is_empty(&self) -> bool {
        self.table.is_empty()
    }

    /// The cached answer, if any (no oracle call, no statistics).
    pub fn get(&self, key: &TransitionKey) -> Option<&TransitionResult> {
        self.table.get(key).map(|e| &e.result)
    }

    fn outside(&self, key: &TransitionKey) -> bool {
        !self.grid.contains(key.cell) || !self.grid.contains(key.target())
    }

    /// Counts a fresh decision and makes `enabled` agree with the verdict.
    fn count(&mut self, r: &mut TransitionResult) {
        r.enabled = matches!(r.verdict, Verdict::Enabled { .. });
        self.stats.decided += 1;
        match r.verdict {
            Verdict::Enabled { .. } => self.stats.enabled += 1,
            Verdict::Blocked { .. } | Verdict::Invalidated { .. } => self.stats.blocked += 1,
            Verdict::SolverFailure { .. } => self.stats.solver_failures += 1,
        }
    }

    /// Whether the transition is enabled, deciding it now if needed. Moves out of W are never
    /// enabled (and never reach the oracle).
    pub fn enabled(&mut self, key: &TransitionKey) -> bool {
        if self.outside(key) {
            return false;
        }
        if let Some(e) = self.table.get_mut(key) {
            if e.fresh {
                e.fresh = false;
            } else {
                self.stats.cache_hits += 1;
            }
            return e.result.enabled;
        }
        let mut r = self.oracle.decide(key);
        self.count(&mut r);
        let en = r.enabled;
        self.table.insert(
            key.clone(),
            Entry {
                result: r,
                fresh: false,
                external: false,
            },
        );
        if let Some(p) = &self.progress {
            p(self.stats.decided);
        }
        en
    }

    /// Decides every undecided key of `keys` in parallel (rayon) and stores the answers in
    /// the order of the keys (sorted and deduplicated first), so the result does not depend on
    /// the thread count.
    pub fn prefetch(&mut self, mut keys: Vec<TransitionKey>) {
        keys.retain(|k| !self.outside(k) && !self.table.contains_key(k));
        if keys.is_empty() {
            return;
        }
        keys.sort();
        keys.dedup();
        let oracle = self.oracle;
        let results: Vec<TransitionResult> = if keys.len() == 1 {
            vec![oracle.decide(&keys[0])]
        } else {
            keys.par_iter().map(|k| oracle.decide(k)).collect()
        };
        for (k, mut r) in keys.into_iter().zip(results) {
            self.count(&mut r);
            self.table.insert(
                k,
                Entry {
                    result: r,
                    fresh: true,
                    external: false,
                },
            );
        }
        if let Some(p) = &self.progress {
            p(self.stats.decided);
        }
    }

    /// Blocks a transition in its context after validation failed on it (docs/semantics.md §9). The
    /// next search will not use it.
    pub fn block(&mut self, key: &TransitionKey, reason: impl Into<String>) {
        let result = TransitionResult {
            enabled: false,
            verdict: Verdict::Invalidated {
                reason: reason.into(),
            },
            payload: None,
        };
        self.stats.invalidated += 1;
        let old = self.table.get(key).map(|e| (e.external, e.result.enabled));
        self.tally(key, old, false);
        match self.table.get_mut(key) {
            Some(e) => {
                e.result = TransitionResult {
                    payload: e.result.payload.take(),
                    ..result
                }
            }
            None => {
                self.table.insert(
                    key.clone(),
                    Entry {
                        result,
                        fresh: false,
                        external: true,
                    },
                );
            }
        }
    }

    /// Replaces the answer for `key` by one decided elsewhere (for example by the ROCP, when
    /// the search runs on an optimistic oracle and only the transitions of candidate plans are
    /// decided for real: see `synth`). The statistics count it as a decision of its verdict.
    pub fn record(&mut self, key: &TransitionKey, mut result: TransitionResult) {
        let before = self.table.get(key).map(|e| (e.external, e.result.enabled));
        self.tally(
            key,
            before,
            matches!(result.verdict, Verdict::Enabled { .. }),
        );
        if let Some(old) = self.table.remove(key) {
            // Undo the count of the answer it replaces.
            self.stats.decided = self.stats.decided.saturating_sub(1);
            match old.result.verdict {
                Verdict::Enabled { .. } => {
                    self.stats.enabled = self.stats.enabled.saturating_sub(1)
                }
                Verdict::Blocked { .. } => {
                    self.stats.blocked = self.stats.blocked.saturating_sub(1)
                }
                Verdict::SolverFailure { .. } => {
                    self.stats.solver_failures = self.stats.solver_failures.saturating_sub(1)
                }
                Verdict::Invalidated { .. } => {}
            }
        }
        self.count(&mut result);
        self.table.insert(
            key.clone(),
            Entry {
                result,
                fresh: false,
                external: true,
            },
        );
    }

    /// Counts a decision made elsewhere for the move of `key`, replacing `old` (whether the
    /// entry it replaces was made elsewhere, and enabled).
    fn tally(&mut self, key: &TransitionKey, old: Option<(bool, bool)>, enabled: bool) {
        for (slot, &c) in key.context.iter().enumerate() {
            let t = self
                .moves
                .entry((key.agent, key.cell, key.dir, slot, c))
                .or_default();
            if let Some((true, was)) = old {
                if was {
                    t.0 = t.0.saturating_sub(1);
                } else {
                    t.1 = t.1.saturating_sub(1);
                }
            }
            if enabled {
                t.0 += 1;
            } else {
                t.1 += 1;
            }
        }
    }

    /// Whether the move of `key` (agent, cell, direction), with some neighbour of its context
    /// at the cell `key` has it at, has been found not enabled in at least `contexts`
    /// contexts and in more than twice as many as enabled it, by decisions made elsewhere
    /// (`record`, `block`). A heuristic for searches that would rather not try it in yet
    /// another such context; it says nothing about `key`'s own context.
    pub fn suspect(&self, key: &TransitionKey, contexts: u32) -> bool {
        key.context.iter().enumerate().any(|(slot, &c)| {
            self.moves
                .get(&(key.agent, key.cell, key.dir, slot, c))
                .is_some_and(|&(en, not)| not >= contexts && not > 2 * en)
        })
    }

    /// Every decided transition, sorted by key (for diagnostics and reports).
    pub fn entries(&self) -> Vec<(&TransitionKey, &TransitionResult)> {
        let mut v: Vec<_> = self.table.iter().map(|(k, e)| (k, &e.result)).collect();
        v.sort_by(|a, b| a.0.cmp(b.0));
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicU64, Ordering};

    struct Counting<'g> {
        grid: &'g Grid,
        calls: AtomicU64,
    }

    impl TransitionOracle for Counting<'_> {
        fn decide(&self, key: &TransitionKey) -> TransitionResult {
            self.calls.fetch_add(1, Ordering::SeqCst);
            if key.dir == Dir::N {
                TransitionResult::blocked("no north")
            } else if key.dir == Dir::S && key.context.first() == Some(&Hex::new(0, 0)) {
                TransitionResult::solver_failure("MaxIterations")
            } else {
                let _ = self.grid;
                TransitionResult::enabled(1.0)
            }
        }
    }

    fn key(cell: Hex, dir: Dir, ctx: Vec<Hex>) -> TransitionKey {
        TransitionKey {
            agent: 0,
            cell,
            dir,
            context: ctx,
            initial: false,
        }
    }

    #[test]
    fn memoizes_and_counts() {
        let grid = Grid::new([-5.0, 5.0], [-5.0, 5.0], 1.0);
        let o = Counting {
            grid: &grid,
            calls: AtomicU64::new(0),
        };
        let seen = std::cell::Cell::new(0);
        let mut a = Abstraction::new(&o, &grid).with_progress(|d| seen.set(d));
        let c = Hex::new(0, 0);
        assert!(!a.enabled(&key(c, Dir::N, vec![])));
        assert!(a.enabled(&key(c, Dir::NE, vec![])));
        assert!(a.enabled(&key(c, Dir::NE, vec![])));
        // a different context is a different transition
        assert!(!a.enabled(&key(c, Dir::S, vec![c])));
        assert!(a.enabled(&key(c, Dir::S, vec![Hex::new(1, 0)])));
        assert_eq!(o.calls.load(Ordering::SeqCst), 4);
        let s = a.stats();
        assert_eq!(
            (
                s.decided,
                s.cache_hits,
                s.enabled,
                s.blocked,
                s.solver_failures
            ),
            (4, 1, 2, 1, 1)
        );
        assert_eq!(seen.get(), 4);
        // outside W: never enabled, never asked
        let edge = *grid.cells().last().unwrap();
        let out = Dir::ALL
            .into_iter()
            .find(|d| !grid.contains(edge.step(*d)))
            .unwrap();
        assert!(!a.enabled(&key(edge, out, vec![])));
        assert_eq!(o.calls.load(Ordering::SeqCst), 4);
    }

    #[test]
    fn prefetch_decides_each_key_once_and_block_overrides() {
        let grid = Grid::new([-5.0, 5.0], [-5.0, 5.0], 1.0);
        let o = Counting {
            grid: &grid,
            calls: AtomicU64::new(0),
        };
        let mut a = Abstraction::new(&o, &grid);
        let mut keys = Vec::new();
        for &c in grid.cells().iter().take(10) {
            for d in Dir::ALL {
                keys.push(key(c, d, vec![Hex::new(1, 1)]));
                keys.push(key(c, d, vec![Hex::new(1, 1)]));
            }
        }
        a.prefetch(keys.clone());
        let decided = a.stats().decided;
        assert_eq!(o.calls.load(Ordering::SeqCst), decided);
        a.prefetch(keys.clone());
        assert_eq!(a.stats().decided, decided);
        // first queries of prefetched keys are misses, later ones hits
        let k = key(Hex::new(0, 0), Dir::NE, vec![Hex::new(1, 1)]);
        assert!(a.enabled(&k));
        assert_eq!(a.stats().cache_hits, 0);
        assert!(a.enabled(&k));
        assert_eq!(a.stats().cache_hits, 1);
        a.block(&k, "corridor left at t = 1.2");
        assert!(!a.enabled(&k));
        assert!(matches!(
            a.get(&k).map(|r| &r.verdict),
            Some(Verdict::Invalidated { .. })
        ));
        assert_eq!(a.stats().invalidated, 1);
        let e = a.entries();
        assert!(e.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn geometric_oracle_enables_exactly_the_moves_inside_w() {
        let grid = Grid::new([-3.0, 3.0], [-3.0, 3.0], 1.0);
        let o = GeometricOracle { grid: &grid };
        let mut a = Abstraction::new(&o, &grid);
        for &c in grid.cells() {
            for d in Dir::ALL {
                assert_eq!(
                    a.enabled(&key(c, d, vec![])),
                    grid.contains(c.step(d)),
                    "{c} {d:?}"
                );
            }
        }
    }
}
