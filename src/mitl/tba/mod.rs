//! MITL to timed Büchi automata: obligation sets with ages (Ouaknine–Worrell style, made
//! nondeterministic), exact on timed words whose time stamps are strictly increasing integer
//! multiples of δ (see `docs/tba-contract.md`).
//!
//! # Construction
//!
//! Time is counted in ticks of δ. A *location* is a set of pending obligations, each a
//! temporal subformula of the IR (`U`, `R`, `X`, `N`, see [`super::ir`]) with, when its
//! interval needs one, a clock measuring the obligation's age (the time since the position
//! that created it). Reading a position (an edge) processes every pending obligation and the
//! formulas required at this position:
//!
//! - `a U_I b` at age `x`: either *fulfil* (`x ∈ I` and `b` now) or *postpone* (`a` now, the
//!   obligation is carried to the next position, allowed only while `x < sup I`);
//! - `a R_I b` at age `x`: `x ∈ I ⇒ b` now, and unless `a` holds now (released) or
//!   `x ≥ sup I` (discharged) the obligation is carried;
//! - `X_I a` (created here, carried) is resolved at the next position: age `∈ I` and `a` there;
//!   `N_I a` likewise with age `∉ I` or `a`;
//! - formulas required now are expanded: literals constrain the letter, `∧` both, `∨` a
//!   choice, a temporal operator creates a new obligation of age 0, processed at once.
//!
//! Clock constraints on ages become the edge's clock guard (an integer interval of ticks per
//! clock), new carried obligations reset their clock. Copies of one obligation:
//! - intervals `[0, ∞)`-like (lower bound 0, no upper bound) need no clock at all;
//! - `U` with lower bound 0 and a finite upper bound keeps one copy, the oldest (it implies
//!   the younger ones); `R` with lower bound 0 keeps the youngest, `R` with no upper bound the
//!   oldest (same argument, dual);
//! - `a U_[l,∞) b` with `l > 0` is split in two phases: while a copy's age is below `l` it
//!   only needs `a`; at the first position where its age is ≥ `l` it turns into the clockless
//!   `a U_[0,∞) b`, whose copies are all equivalent and merge. In phase 1 a younger copy
//!   implies an older one, so two clocks suffice: a new copy takes a free clock or replaces
//!   the younger pending copy (the core records which clock holds it); the older one keeps
//!   ageing and converts within `l`, then the other becomes the older. (Replacing either copy
//!   nondeterministically would be unsound: a run could always drop the older copy and never
//!   convert any.)
//!   (Keeping only the youngest copy would be sound but not complete with Büchi acceptance:
//!   under `G F_[2,∞) p` with events every tick the youngest copy is always 1 tick old.)
//! - two-sided `U_[l,u]` with `l > 0` keeps every copy, *ordered*: carried copies have
//!   distinct ages below sup I, so `u/δ` clocks suffice; the `n` pending copies are on the
//!   obligation's first `n` clocks, oldest first. A step fulfils a prefix (the `j` oldest:
//!   fulfilling an older copy is never worse than fulfilling a younger one instead) and moves
//!   the others down (`Edge::moves`); a new copy goes after them. A location thus records how
//!   many copies are pending, not which clocks hold them: linear, not exponential, in `u/δ`.
//! - two-sided `R_[l,u]` with `l > 0` keeps *blocks*: a new copy whose window `[l, u]`
//!   overlaps or touches the window of the youngest pending copy joins its block (`b` must
//!   hold on the union, which is one interval); a block is its oldest and its youngest copy,
//!   two clocks, and blocks are ordered like the copies of `U`. Their windows are disjoint,
//!   so at most one block is inside its window at a time; `a` releases every block at once.
//!
//! Acceptance (Gastin–Oddoux): one set per clockless `U_[0,∞)`; a location is in set `k` iff
//! the step that entered it did not postpone a pending copy of that `U` (all its copies are
//! equivalent, so "some copy is fulfilled infinitely often" is exact).
//!
//! The location graph reachable from the initial location is built explicitly, with explicit
//! limits. The run semantics (the trait [`TimedAutomaton`]) keeps integer clock values in
//! ticks, saturated at `max constant + 1`.

// The error type of the public API is the project's `Diagnostic` (large by design).
#![allow(clippy::result_large_err)]

use super::ir::{Id, Ir, Node, TickIv};
use super::{Letter, TimedAutomaton};
use crate::diag::Diagnostic;
use crate::mitl::formula::Formula;
use crate::rational::{self, Q};
use crate::span::Span;
use std::hash::{BuildHasherDefault, Hasher};
use std::time::Instant;

/// A fast, deterministic hash for the construction's tables (FxHash; nothing iterates them
/// into output, so only speed matters).
#[derive(Default, Clone, Copy)]
pub(crate) struct Fx(u64);

impl Hasher for Fx {
    fn write(&mut self, bytes: &[u8]) {
        for c in bytes.chunks(8) {
            let mut b = [0u8; 8];
            b[..c.len()].copy_from_slice(c);
            self.write_u64(u64::from_le_bytes(b));
        }
    }
    fn write_u64(&mut self, w: u64) {
        self.0 = (self.0.rotate_left(5) ^ w).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_u32(&mut self, w: u32) {
        self.write_u64(w as u64);
    }
    fn write_u16(&mut self, w: u16) {
        self.write_u64(w as u64);
    }
    fn write_u8(&mut self, w: u8) {
        self.write_u64(w as u64);
    }
    fn write_usize(&mut self, w: usize) {
        self.write_u64(w as u64);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

type HashMap<K, V> = std::collections::HashMap<K, V, BuildHasherDefault<Fx>>;
type HashSet<K> = std::collections::HashSet<K, BuildHasherDefault<Fx>>;

/// Explicit size limits of the lowering.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TbaLimits {
    pub max_locations: u32,
    pub max_formula_size: u32,
}

impl Default for TbaLimits {
    fn default() -> Self {
        TbaLimits {
            max_locations: 100_000,
            max_formula_size: 200,
        }
    }
}

/// Time and memory bounds of a lowering and of its emptiness check (`mitlc check`, `mitlc tba`),
/// on top of the size caps of [`TbaLimits`]: the deadline is checked every
/// [`DEADLINE_STRIDE`] steps, the memory estimate as the automaton grows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Budget {
    /// Stop (E0603, naming the stage) once this instant has passed.
    pub deadline: Option<Instant>,
    /// The `max_seconds` the deadline was computed from (for the message).
    pub seconds: f64,
    /// Refuse (E0402, the `max_memory` cap) when the estimated bytes exceed this: `max_memory`
    /// less [`PROCESS_RESERVE`].
    pub max_bytes: Option<u64>,
}

/// Bytes of `max_memory` left to the rest of the process (its code, the spec, the
/// diagnostics): the construction and the emptiness check keep their estimates under
/// `max_memory` less this, so that the peak resident memory stays under `max_memory`.
pub const PROCESS_RESERVE: u64 = 16 << 20;

/// Bytes the allocator adds to each allocation (header and rounding), for the estimates.
pub const ALLOC_OVERHEAD: usize = 16;

/// Steps (expansion steps, run states, emptiness-check states) between two looks at the clock.
pub const DEADLINE_STRIDE: u64 = 1024;

impl Budget {
    /// `max_seconds` from `start` and `max_memory` (less [`PROCESS_RESERVE`], at least 1 MiB).
    pub fn new(start: Instant, max_seconds: f64, max_bytes: u64) -> Budget {
        Budget {
            deadline: std::time::Duration::try_from_secs_f64(max_seconds)
                .ok()
                .and_then(|d| start.checked_add(d)),
            seconds: max_seconds,
            max_bytes: Some(max_bytes.saturating_sub(PROCESS_RESERVE).max(1 << 20)),
        }
    }

    /// Whether the deadline has passed.
    pub fn expired(&self) -> bool {
        self.deadline.is_some_and(|d| Instant::now() >= d)
    }
}

/// One branch's copy of what the branches share: the last branch takes it, the others clone
/// it (`None` once taken).
#[inline]
fn branch_copy<T: Clone>(own: &mut Option<T>, last: bool) -> Option<T> {
    if last {
        own.take()
    } else {
        own.clone()
    }
}

/// Releases `x` on a thread of its own, so that a construction or a search stopped at its
/// deadline reports at once: releasing millions of small allocations takes a good fraction of
/// a second (about 0.5 s after a 2 s emptiness check on a loaded 2-core machine), and a
/// process that ends meanwhile does not wait for it. Released here when no thread starts.
pub(crate) fn release_later<T: Send + 'static>(x: T) {
    let _ = std::thread::Builder::new()
        .name("mitlc-release".into())
        .spawn(move || drop(x));
}

impl Budget {
    /// The time limit's diagnostic (E0603) for the task at `span`, stopped in `stage`.
    pub fn time_limit(&self, span: Span, stage: &str) -> Diagnostic {
        Diagnostic::error(
            "E0603",
            format!(
                "time limit reached in {stage}: `max_seconds` = {} s",
                self.seconds
            ),
        )
        .at(span, "this task")
        .with_note(format!(
            "stopped in {stage}; `max_seconds` bounds `check` and `tba` as well as `synth`"
        ))
        .with_note("this is a limit, not a verdict on the task")
        .with_help(
            "raise `max_seconds` in the `limits` block (or `--max-seconds`), or simplify the task",
        )
    }
}

/// Most clocks an automaton may have (each is a slot of an obligation copy).
pub const MAX_CLOCKS: usize = 256;
/// Most edges per location allowed, times `max_locations`, for the whole automaton.
pub const EDGES_PER_LOCATION: u64 = 16;

/// How the copies of one temporal obligation are kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Copies {
    /// No clock: the age never matters beyond "created now".
    Clockless,
    /// One copy on clock `clock`; keep the youngest (`true`) or the oldest copy.
    Single { clock: u16, youngest: bool },
    /// Every copy, ordered: the `n` pending copies are on clocks `base .. base + n`, the
    /// oldest on `base` (two-sided `U`). A step fulfils a prefix of them (the oldest) and
    /// moves the others down; a new copy takes clock `base + n`.
    Multi { base: u16, count: u16 },
    /// Blocks of copies whose windows overlap or touch, ordered, each on two clocks: the
    /// `k`-th pending block is on `base + 2k` (its oldest copy) and `base + 2k + 1` (its
    /// youngest copy), the oldest block first (two-sided `R`).
    Blocks { base: u16, count: u16 },
    /// At most two copies, on clocks `base` and `base + 1` (phase 1 of `U_[l,∞)`); when both
    /// are busy the core holds the marker `(id, None)` iff the copy on `base + 1` is younger.
    Pair { base: u16 },
}

/// A clock: copy `copy` of the obligation `obligation` (an IR node).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ClockInfo {
    pub obligation: Id,
    pub copy: u16,
}

/// A clock guard atom: `lo·δ ≤ clock ≤ hi·δ` (`hi == None`: no upper bound).
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ClockGuard {
    pub clock: u16,
    pub lo: u32,
    pub hi: Option<u32>,
}

#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Edge {
    pub target: u32,
    /// Letter guard: the propositions that must be true (`pos`) and false (`neg`).
    pub pos: u64,
    pub neg: u64,
    /// Conjunction, sorted by clock, at most one atom per clock.
    pub guard: Vec<ClockGuard>,
    /// Clocks reset to 0 on this edge, sorted.
    pub resets: Vec<u16>,
    /// Clocks active in the target and not reset: `(c, d)` gives `c` the value `d` had
    /// before the edge (`c == d`: kept; `c < d`: an ordered copy moved down).
    pub(crate) keep: Vec<(u16, u16)>,
}

/// A set of pending obligations, shared by the locations that differ only in acceptance.
#[derive(Clone, Debug)]
pub struct Core {
    /// The initial core: the whole formula is required at the next position read.
    pub root: bool,
    /// Pending obligations: IR node and its clock, sorted.
    pub obligations: Vec<(Id, Option<u16>)>,
    /// Invariant: `clock ≤ bound` (ticks), sorted by clock.
    pub invariant: Vec<(u16, u32)>,
    /// Clocks in use, sorted.
    pub active: Vec<u16>,
    pub edges: Vec<Edge>,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    pub core: u32,
    /// Bit `k`: the location is in acceptance set `k`.
    pub acc: u64,
}

/// A timed Büchi automaton for one formula (the initial location is 0).
#[derive(Clone, Debug)]
pub struct Tba {
    pub ir: Ir,
    /// The formula as written (canonical form) and its span.
    pub formula: String,
    pub span: Span,
    pub delta: Q,
    /// Clock values saturate at this many ticks (largest constant + 1).
    pub saturation: u32,
    pub clocks: Vec<ClockInfo>,
    /// Construction clock number → final clock number (unused clocks are dropped).
    pub clock_map: Vec<Option<u16>>,
    /// Per IR node, how its copies are kept (`None` for non-temporal nodes), in construction
    /// clock numbers (see `clock_map`).
    pub copies: Vec<Option<Copies>>,
    /// Acceptance set `k` belongs to the unbounded until `acceptance[k]` (an IR node).
    pub acceptance: Vec<Id>,
    pub locations: Vec<Location>,
    pub cores: Vec<Core>,
    /// Per clock, the LU bounds of the simulation (`Tba::simulated_by`): `(l, u1)` with `l`
    /// the largest lower bound (`x ≥ l`) and `u1` one more than the largest upper bound
    /// (`x ≤ u`, guards and invariants) that the clock's value can still meet, in ticks
    /// (taken over the clocks a value can move to, `Edge::keep`).
    pub lu: Vec<(u32, u32)>,
}

/// A run state: location and clock values in ticks (saturated; unused clocks are 0).
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TbaState {
    pub loc: u32,
    pub clocks: Box<[u32]>,
}

impl std::fmt::Debug for TbaState {
    /// Compact: the location and the clocks that are not 0, in ticks of δ: `l2 c0=6 c3=1`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "l{}", self.loc)?;
        for (i, c) in self.clocks.iter().enumerate() {
            if *c != 0 {
                write!(f, " c{i}={c}")?;
            }
        }
        Ok(())
    }
}

mod build;
mod expand;
mod lowering;

pub use build::{state_budget, SEMANTIC_ORDERED_CLOCKS, SEMANTIC_STATES, SEMANTIC_STATES_ORDERED};
pub use lowering::{lower, lower_syntactic, lower_within};

// ---------------------------------------------------------------------------------------
// The limits of the construction, as diagnostics.

/// The size caps of the construction, all proportional to `max_tba_locations` (so that
/// raising it in the spec's `limits` raises the one that was hit).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Cap {
    /// `max_tba_locations` locations.
    Locations,
    /// `EDGES_PER_LOCATION` × `max_tba_locations` candidate edges.
    Edges,
    /// `EXPANSION_STEPS_PER_LOCATION` × `max_tba_locations` expansion steps (at least 2¹⁶).
    Expansion,
    /// `max_memory` (of the [`Budget`]): the estimated bytes and the bound.
    Memory(u64, u64),
}

/// Bytes as MiB with one decimal, for messages.
fn mib(b: u64) -> String {
    format!("{:.1} MiB", b as f64 / (1u64 << 20) as f64)
}

/// Expansion steps (each may hold a partial edge in memory) per allowed location.
pub const EXPANSION_STEPS_PER_LOCATION: u64 = 10;

fn expansion_budget(limits: &TbaLimits) -> u64 {
    EXPANSION_STEPS_PER_LOCATION
        .saturating_mul(limits.max_locations.max(1) as u64)
        .max(1 << 16)
}

fn limit_diag(f: &Formula, limits: &TbaLimits, cap: Cap, note: String) -> Diagnostic {
    let l = limits.max_locations.max(1) as u64;
    let (what, cap_text) = match cap {
        Cap::Locations => (
            format!("more than {l} locations"),
            format!("the cap hit is `max_tba_locations` = {l} locations"),
        ),
        Cap::Edges => {
            let n = EDGES_PER_LOCATION.saturating_mul(l);
            (
                format!("more than {n} candidate edges"),
                format!("the cap hit is {n} candidate edges ({EDGES_PER_LOCATION} × `max_tba_locations` = {l})"),
            )
        }
        Cap::Memory(..) => (String::new(), String::new()),
        Cap::Expansion => {
            let n = expansion_budget(limits);
            (
                "too many edge combinations".to_string(),
                format!("the cap hit is {n} expansion steps ({EXPANSION_STEPS_PER_LOCATION} × `max_tba_locations` = {l}, at least 65536)"),
            )
        }
    };
    if let Cap::Memory(estimate, max) = cap {
        return Diagnostic::error(
            "E0402",
            format!("the task's automaton exceeds a limit: about {} estimated, more than `max_memory`", mib(estimate)),
        )
        .at(f.span, "this task")
        .with_note(format!("estimated size of the automaton and of the run states explored so far, before allocating more: {} bytes; {note}", estimate))
        .with_help(format!("the cap hit is `max_memory` (less {} for the rest of the process: {} = {max} bytes): raise `max_memory` in the spec's `limits` (or `--max-memory`), or simplify the task (smaller interval bounds relative to the step T shrink the automaton)", mib(PROCESS_RESERVE), mib(max)));
    }
    let d = Diagnostic::error("E0402", format!("the task's automaton exceeds a limit: {what}"))
        .at(f.span, "this task")
        .with_help(format!("{cap_text}: raise `max_tba_locations` in the spec's `limits` (the cap grows with it), or simplify the task (smaller interval bounds relative to the step T shrink the automaton)"));
    if note.is_empty() {
        d
    } else {
        d.with_note(note)
    }
}

/// The LU bounds of every clock (`Tba::lu`). A value moved from clock `d` to clock `c`
/// (`Edge::keep`) is compared with `c`'s constants later, so the clocks linked by moves share
/// their bounds (the largest of the group).
///
/// With these bounds `b` simulates `a` (same location) when for every clock `a(x) = b(x)`, or
/// `b(x) < a(x)` and `b(x) ≥ l(x)`, or `b(x) > a(x)` and `a(x) ≥ u1(x)` (Behrmann, Bouyer,
/// Larsen, Pelánek 2006, on integer valuations): each guard and invariant `a` meets, `b`
/// meets, a common delay (saturated) and a common edge keep the relation, and the location
/// fixes the acceptance.
fn lu_bounds(tba: &Tba) -> Vec<(u32, u32)> {
    let n = tba.clocks.len();
    let mut group: Vec<usize> = (0..n).collect();
    fn root(g: &mut [usize], mut x: usize) -> usize {
        while g[x] != x {
            g[x] = g[g[x]];
            x = g[x];
        }
        x
    }
    let mut own = vec![(0u32, 0u32); n];
    for core in &tba.cores {
        for &(c, h) in &core.invariant {
            if let Some(b) = own.get_mut(c as usize) {
                b.1 = b.1.max(h.saturating_add(1));
            }
        }
        for e in &core.edges {
            for g in &e.guard {
                if let Some(b) = own.get_mut(g.clock as usize) {
                    b.0 = b.0.max(g.lo);
                    if let Some(h) = g.hi {
                        b.1 = b.1.max(h.saturating_add(1));
                    }
                }
            }
            for &(c, d) in &e.keep {
                if (c as usize) < n && (d as usize) < n {
                    let (rc, rd) = (root(&mut group, c as usize), root(&mut group, d as usize));
                    group[rc] = rd;
                }
            }
        }
    }
    let mut joint = vec![(0u32, 0u32); n];
    for (x, &(l, u1)) in own.iter().enumerate() {
        let r = root(&mut group, x);
        joint[r].0 = joint[r].0.max(l);
        joint[r].1 = joint[r].1.max(u1);
    }
    (0..n).map(|x| joint[root(&mut group, x)]).collect()
}

impl Edge {
    /// The clocks this edge moves, `(c, d)`: `c` takes the value `d` had before the edge,
    /// `c < d`, in increasing `c` (so that applying them in order, before the resets, reads
    /// every `d` before it is overwritten).
    pub fn moves(&self) -> impl Iterator<Item = (u16, u16)> + '_ {
        self.keep.iter().copied().filter(|(c, d)| c != d)
    }
}

impl Tba {
    /// Whether a core entry is the order marker of a `Copies::Pair` obligation.
    pub fn is_marker(&self, id: Id, clock: Option<u16>) -> bool {
        clock.is_none()
            && matches!(
                self.copies.get(id as usize),
                Some(Some(Copies::Pair { .. }))
            )
    }

    /// Text of a core entry: `formula @clock`, or the order marker.
    pub fn entry_text(&self, id: Id, clock: Option<u16>) -> String {
        match (clock, self.copies.get(id as usize)) {
            (None, Some(Some(Copies::Pair { base }))) => {
                let c = self
                    .clock_map
                    .get(*base as usize + 1)
                    .copied()
                    .flatten()
                    .unwrap_or(base + 1);
                format!("(younger copy of {} on c{c})", self.ir.show(id))
            }
            (Some(c), _) => format!("{} @c{c}", self.ir.show(id)),
            (None, _) => self.ir.show(id),
        }
    }

    pub fn core_of(&self, loc: u32) -> &Core {
        &self.cores[self.locations[loc as usize].core as usize]
    }

    /// Number of edges (over all locations).
    pub fn edge_count(&self) -> usize {
        self.locations
            .iter()
            .map(|l| self.cores[l.core as usize].edges.len())
            .sum()
    }

    /// A delay as a number of ticks, saturated; `None` unless a positive multiple of δ.
    pub fn delay_ticks(&self, delay: &Q) -> Option<u32> {
        // delay / δ = (dn·δd) / (dd·δn), without the gcd of a rational division.
        let x = delay.numer().checked_mul(*self.delta.denom())?;
        let y = delay.denom().checked_mul(*self.delta.numer())?;
        if y <= 0 || x <= 0 || x % y != 0 {
            return None;
        }
        Some(
            u32::try_from(x / y)
                .unwrap_or(u32::MAX)
                .min(self.saturation),
        )
    }

    fn zero(&self) -> Box<[u32]> {
        vec![0u32; self.clocks.len()].into_boxed_slice()
    }

    /// The successors of `s` after `ticks` ticks (0 only from the initial location) and the
    /// letter `letter`, appended to `out` (unsorted, may repeat).
    pub fn step_ticks(&self, s: &TbaState, ticks: u32, letter: Letter, out: &mut Vec<TbaState>) {
        let Some(loc) = self.locations.get(s.loc as usize) else {
            return;
        };
        let core = &self.cores[loc.core as usize];
        let mut v = s.clocks.clone();
        for &c in &core.active {
            let x = &mut v[c as usize];
            *x = x.saturating_add(ticks).min(self.saturation);
        }
        for &(c, h) in &core.invariant {
            if v[c as usize] > h {
                return;
            }
        }
        'edges: for e in &core.edges {
            if letter & e.pos != e.pos || letter & e.neg != 0 {
                continue;
            }
            for g in &e.guard {
                let x = v[g.clock as usize];
                if x < g.lo || g.hi.is_some_and(|h| x > h) {
                    continue 'edges;
                }
            }
            let mut w = self.zero();
            for &(c, from) in &e.keep {
                w[c as usize] = v[from as usize];
            }
            out.push(TbaState {
                loc: e.target,
                clocks: w,
            });
        }
    }

    /// The states after reading position 0 with `letter`.
    pub fn initial_states(&self, letter: Letter) -> Vec<TbaState> {
        let mut out = Vec::new();
        let s = TbaState {
            loc: 0,
            clocks: self.zero(),
        };
        self.step_ticks(&s, 0, letter, &mut out);
        out.sort();
        out.dedup();
        out
    }

    /// A bit mask with all acceptance sets.
    pub fn full_acceptance(&self) -> u64 {
        if self.acceptance.len() >= 64 {
            u64::MAX
        } else {
            (1u64 << self.acceptance.len()) - 1
        }
    }
}

impl TimedAutomaton for Tba {
    type State = TbaState;

    fn props(&self) -> &[String] {
        &self.ir.props
    }

    fn acceptance_sets(&self) -> usize {
        self.acceptance.len()
    }

    fn initial(&self, letter: Letter) -> Vec<TbaState> {
        self.initial_states(letter)
    }

    /// Empty when `delay` is not a positive integer multiple of δ (outside the contract).
    fn successors(&self, s: &TbaState, delay: &Q, letter: Letter) -> Vec<TbaState> {
        let Some(t) = self.delay_ticks(delay) else {
            return Vec::new();
        };
        if s.loc == 0 {
            return Vec::new();
        }
        let mut out = Vec::new();
        self.step_ticks(s, t, letter, &mut out);
        out.sort();
        out.dedup();
        out
    }

    fn accepting(&self, s: &TbaState) -> u64 {
        self.locations.get(s.loc as usize).map_or(0, |l| l.acc)
    }

    /// The location and every clock's value capped at the smaller of its bounds,
    /// `min(v, l, u1)`: below that cap a related value is the same value, at or above it a
    /// related value is at or above it too (see `lu_bounds`).
    fn sim_class(&self, s: &TbaState) -> Option<u64> {
        let mut h = Fx::default();
        h.write_u32(s.loc);
        for (c, &v) in s.clocks.iter().enumerate() {
            let (l, u1) = self.lu.get(c).copied().unwrap_or((u32::MAX, u32::MAX));
            h.write_u32(v.min(l.min(u1)));
        }
        Some(h.finish())
    }

    /// LU simulation (see `lu_bounds`): same location, every clock related by its bounds.
    fn simulated_by(&self, a: &TbaState, b: &TbaState) -> bool {
        a.loc == b.loc
            && a.clocks.len() == b.clocks.len()
            && a.clocks
                .iter()
                .zip(b.clocks.iter())
                .enumerate()
                .all(|(c, (&x, &y))| {
                    let (l, u1) = self.lu.get(c).copied().unwrap_or((u32::MAX, u32::MAX));
                    x == y || (y < x && y >= l) || (y > x && x >= u1)
                })
    }
}
