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

// ---------------------------------------------------------------------------------------
// Expansion of one core into its edges.

/// A core entry: an obligation (IR node) with its clock.
type Entry = (Id, Option<u16>);
/// A target core: its entries, the clocks reset on the way, the clocks moved (target clock,
/// source clock), and extra guard atoms (clock, lo, hi) the choice needs.
#[derive(Clone, Debug, Default)]
struct Target {
    entries: Vec<Entry>,
    resets: Vec<u16>,
    moves: Vec<(u16, u16)>,
    guard: Vec<(u16, u32, Option<u32>)>,
}

impl Target {
    fn new(entries: Vec<Entry>, resets: Vec<u16>) -> Self {
        Target {
            entries,
            resets,
            ..Target::default()
        }
    }
}

/// One choice for a group of ordered copies: guard atoms (clock, lo, hi), formulas required
/// now, and the first clock of the copies carried (they are always the clocks from there to
/// the end of the group; the end itself when none is carried).
type GroupChoice = (Vec<(u16, u32, Option<u32>)>, Vec<Id>, u16);

#[derive(Clone, Copy, Debug)]
enum Req {
    Now(Id),
    Pending(Id, Option<u16>),
    /// The `n` pending clocks of an ordered (`Copies::Multi` or `Copies::Blocks`) obligation.
    Group(Id, u16),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Src {
    New,
    Old(Option<u16>),
}

#[derive(Clone, Copy)]
enum Age {
    Static(u32),
    Clock(u16),
}

#[derive(Clone, Debug, Default)]
struct Partial {
    pos: u64,
    neg: u64,
    guard: Vec<ClockGuard>,
    carried: Vec<(Id, Src)>,
    /// Carried copies of ordered groups, `(id, first, end)`: clocks `first .. end` (kept
    /// apart from `carried`, so that the partial edges of a large group stay small).
    ranges: Vec<(Id, u16, u16)>,
    postponed: u64,
    done: Vec<Id>,
}

impl Partial {
    /// Estimated bytes: the struct, its vectors' contents and the allocator's share of each.
    fn bytes(&self) -> u64 {
        (std::mem::size_of::<Partial>()
            + 4 * ALLOC_OVERHEAD
            + self.guard.len() * std::mem::size_of::<ClockGuard>()
            + self.carried.len() * std::mem::size_of::<(Id, Src)>()
            + self.ranges.len() * 8
            + self.done.len() * 4) as u64
    }

    /// Constrains `age` to `[lo, hi]`; false when that is impossible.
    fn constrain(&mut self, age: Age, lo: u32, hi: Option<u32>) -> bool {
        match age {
            Age::Static(v) => v >= lo && hi.is_none_or(|h| v <= h),
            Age::Clock(c) => {
                let g = match self.guard.iter_mut().find(|g| g.clock == c) {
                    Some(g) => g,
                    None => {
                        self.guard.push(ClockGuard {
                            clock: c,
                            lo: 0,
                            hi: None,
                        });
                        let n = self.guard.len() - 1;
                        &mut self.guard[n]
                    }
                };
                g.lo = g.lo.max(lo);
                g.hi = match (g.hi, hi) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, None) => a,
                    (None, b) => b,
                };
                // A pending obligation was created at an earlier position: its age is ≥ 1.
                g.hi.is_none_or(|h| h >= g.lo.max(1))
            }
        }
    }
}

struct Expander<'a> {
    ir: &'a Ir,
    copies: &'a [Option<Copies>],
    acc_index: &'a [Option<u8>],
    budget: u64,
    deadline: Option<Instant>,
    max_bytes: u64,
    /// Estimated bytes held by the construction outside this expansion (set before each).
    held: u64,
    /// Estimated bytes of the partial edges output by the current expansion.
    out_bytes: u64,
}

/// A branch of an obligation: (clock region lo, hi, formulas required now, carry?).
type Branch = (u32, Option<u32>, Vec<Id>, bool);

/// What an obligation requires now (see [`Expander::branches`]).
enum Branching {
    /// Settled in the partial edge (or the stack): go on with the next requirement.
    Continue,
    /// Unsatisfiable: the partial edge is dropped.
    Dead,
    /// One continuation per branch.
    Split(Vec<Branch>),
}

/// Why an expansion stopped.
enum Exhausted {
    /// The expansion-step cap.
    Steps,
    /// The deadline of the [`Budget`].
    Time,
    /// The `max_bytes` of the [`Budget`]: the estimated bytes.
    Memory(u64),
}

impl Expander<'_> {
    fn expand(
        &mut self,
        mut p: Partial,
        mut stack: Vec<Req>,
        out: &mut Vec<Partial>,
    ) -> Result<(), Exhausted> {
        self.step()?;
        while let Some(req) = stack.pop() {
            let (id, pending) = match req {
                Req::Group(id, n) => return self.expand_group(p, stack, id, n, out),
                Req::Now(id) => {
                    if p.done.contains(&id) {
                        continue;
                    }
                    p.done.push(id);
                    (id, None)
                }
                Req::Pending(id, c) => (id, Some(c)),
            };
            let branches = match self.branches(&mut p, &mut stack, id, pending) {
                Branching::Continue => continue,
                Branching::Dead => return Ok(()),
                Branching::Split(b) => b,
            };
            return self.expand_branches(p, stack, id, pending, branches, out);
        }
        self.out_bytes += p.bytes();
        out.push(p);
        Ok(())
    }

    /// Counts one expansion step against the budget; every `DEADLINE_STRIDE` steps, also
    /// looks at the memory estimate and the deadline.
    #[inline]
    fn step(&mut self) -> Result<(), Exhausted> {
        if self.budget == 0 {
            return Err(Exhausted::Steps);
        }
        self.budget -= 1;
        if self.budget.is_multiple_of(DEADLINE_STRIDE) {
            let bytes = self.held + self.out_bytes;
            if bytes > self.max_bytes {
                return Err(Exhausted::Memory(bytes));
            }
            if self.deadline.is_some_and(|d| Instant::now() >= d) {
                return Err(Exhausted::Time);
            }
        }
        Ok(())
    }

    /// Expands the `n` pending clocks of the ordered obligation `id`: one continuation per
    /// choice of [`Expander::group_choices`].
    #[inline]
    fn expand_group(
        &mut self,
        p: Partial,
        stack: Vec<Req>,
        id: Id,
        n: u16,
        out: &mut Vec<Partial>,
    ) -> Result<(), Exhausted> {
        let end = self.group_base(id) + n;
        let choices = self.group_choices(id, n);
        let last = choices.len().saturating_sub(1);
        // The last choice takes the partial and the stack, the others copies.
        let mut own = Some((p, stack));
        for (k, (guard, reqs, first)) in choices.into_iter().enumerate() {
            let Some((mut q, mut st)) = branch_copy(&mut own, k == last) else {
                break;
            };
            if !guard
                .iter()
                .all(|&(c, lo, hi)| q.constrain(Age::Clock(c), lo, hi))
            {
                continue;
            }
            st.extend(reqs.into_iter().map(Req::Now));
            if first < end {
                q.ranges.push((id, first, end));
            }
            self.expand(q, st, out)?;
        }
        Ok(())
    }

    /// What obligation `id` (new when `pending` is `None`, else carried with that clock)
    /// requires now: settled in place (literals, conjunctions, a new `X`: `Continue`),
    /// unsatisfiable (`Dead`), or branches (clock region lo, hi, formulas required now, carry?).
    #[inline]
    fn branches(
        &self,
        p: &mut Partial,
        stack: &mut Vec<Req>,
        id: Id,
        pending: Option<Option<u16>>,
    ) -> Branching {
        let mut branches: Vec<Branch> = Vec::new();
        match self.ir.node(id) {
            Node::True => return Branching::Continue,
            Node::False => return Branching::Dead,
            Node::Lit(k, positive) => {
                let bit = 1u64 << k;
                if *positive {
                    if p.neg & bit != 0 {
                        return Branching::Dead;
                    }
                    p.pos |= bit;
                } else {
                    if p.pos & bit != 0 {
                        return Branching::Dead;
                    }
                    p.neg |= bit;
                }
                return Branching::Continue;
            }
            Node::And(a, b) => {
                stack.push(Req::Now(*b));
                stack.push(Req::Now(*a));
                return Branching::Continue;
            }
            Node::Or(a, b) => {
                branches.push((0, None, vec![*a], false));
                branches.push((0, None, vec![*b], false));
            }
            Node::Next(t, a) | Node::WNext(t, a) => {
                if pending.is_none() {
                    p.carried.push((id, Src::New));
                    return Branching::Continue;
                }
                let weak = matches!(self.ir.node(id), Node::WNext(..));
                branches.push((t.lo, t.hi, vec![*a], false));
                if weak {
                    if t.lo > 0 {
                        branches.push((0, Some(t.lo - 1), vec![], false));
                    }
                    if let Some(h) = t.hi {
                        branches.push((h + 1, None, vec![], false));
                    }
                }
            }
            Node::Until(t, a, b) if t.hi.is_none() && t.lo > 0 => {
                // Phase 1 of `a U_[l,∞) b`: while the age is below l, `a` holds and the
                // copy is carried; at the first position with age ≥ l it becomes the
                // untimed `a U b` (one merged, clockless obligation with a Büchi set).
                let Some(u) = self.ir.find(&Ir::untimed_until(*a, *b)) else {
                    return Branching::Dead;
                };
                branches.push((t.lo, None, vec![u], false));
                branches.push((0, Some(t.lo - 1), vec![*a], true));
            }
            Node::Until(t, a, b) => {
                branches.push((t.lo, t.hi, vec![*b], false));
                match t.hi_raw {
                    None => branches.push((0, None, vec![*a], true)),
                    Some(0) => {}
                    Some(h) => branches.push((0, Some(h - 1), vec![*a], true)),
                }
            }
            Node::Release(t, a, b) => release_branches(t, *a, *b, &mut branches),
        }
        Branching::Split(branches)
    }

    /// Expands each branch of obligation `id` (see [`Expander::branches`]) on.
    #[inline]
    fn expand_branches(
        &mut self,
        p: Partial,
        stack: Vec<Req>,
        id: Id,
        pending: Option<Option<u16>>,
        branches: Vec<Branch>,
        out: &mut Vec<Partial>,
    ) -> Result<(), Exhausted> {
        let age = match pending {
            None => Age::Static(0),
            Some(Some(c)) => Age::Clock(c),
            Some(None) => Age::Static(1),
        };
        let src = match pending {
            None => Src::New,
            Some(c) => Src::Old(c),
        };
        let is_until_unbounded = matches!(self.ir.node(id), Node::Until(t, ..) if t.clockless());
        let last = branches.len().saturating_sub(1);
        let mut own = Some((p, stack));
        for (k, (lo, hi, reqs, carry)) in branches.into_iter().enumerate() {
            // The last branch takes the partial and the stack, the others copies.
            let Some((mut q, mut st)) = branch_copy(&mut own, k == last) else {
                break;
            };
            if !q.constrain(age, lo, hi) {
                continue;
            }
            for r in reqs {
                st.push(Req::Now(r));
            }
            if carry {
                q.carried.push((id, src));
                if let (Some(_), true) = (pending, is_until_unbounded) {
                    if let Some(k) = self.acc_index[id as usize] {
                        q.postponed |= 1u64 << k;
                    }
                }
            }
            self.expand(q, st, out)?;
        }
        Ok(())
    }

    /// The first clock of an ordered obligation (0 for any other).
    fn group_base(&self, id: Id) -> u16 {
        match self.copies[id as usize] {
            Some(Copies::Multi { base, .. } | Copies::Blocks { base, .. }) => base,
            _ => 0,
        }
    }

    /// The choices for the `n` pending clocks of an ordered obligation (see
    /// [`Copies::Multi`], [`Copies::Blocks`]). Only choices that no other choice dominates
    /// (one that leaves a subset of the obligations with the same requirements) are listed:
    /// - `a U_[l,u] b` (copies oldest first, ages decreasing): fulfil the `j` oldest copies
    ///   (the youngest of them has age ≥ l, and `b` now) and carry the rest (the oldest of
    ///   them below sup I, and `a` now), for each `j`. Carrying a copy that could be
    ///   fulfilled while a younger one is fulfilled is dominated.
    /// - `a R_[l,u] b` (blocks, their windows disjoint and in order): the oldest blocks are
    ///   past their window (dropped), then at most one block is in its window (`b` now), the
    ///   rest before theirs; either `a` holds now and every block is released, or none is and
    ///   the blocks are carried (a block at the closed upper end of its window is dropped).
    ///   Releasing some blocks but carrying others is dominated: `a` releases every block.
    fn group_choices(&self, id: Id, n: u16) -> Vec<GroupChoice> {
        let mut out = Vec::new();
        match (self.ir.node(id), self.copies[id as usize]) {
            (Node::Until(t, a, b), Some(Copies::Multi { base, .. })) => {
                let Some(sup) = t.hi_raw else { return out };
                for j in 0..=n {
                    let mut guard = Vec::new();
                    let mut reqs = Vec::new();
                    if j > 0 {
                        guard.push((base + j - 1, t.lo, t.hi));
                        guard.push((base, 0, t.hi));
                        reqs.push(*b);
                    }
                    if j < n {
                        guard.push((base + j, 0, Some(sup.saturating_sub(1))));
                        reqs.push(*a);
                    }
                    out.push((guard, reqs, base + j));
                }
            }
            (Node::Release(t, a, b), Some(Copies::Blocks { base, .. })) => {
                let (Some(hi), Some(sup)) = (t.hi, t.hi_raw) else {
                    return out;
                };
                let lo = t.lo;
                let nb = n / 2;
                let end = base + 2 * nb;
                let (o, y) = (|k: u16| base + 2 * k, |k: u16| base + 2 * k + 1);
                for past in 0..=nb {
                    let mut g0 = Vec::new();
                    if past > 0 {
                        g0.push((y(past - 1), hi + 1, None));
                    }
                    if past == nb {
                        out.push((g0, Vec::new(), end));
                        continue;
                    }
                    for inside in [false, true] {
                        let mut g = g0.clone();
                        let mut reqs = Vec::new();
                        let before = if inside { past + 1 } else { past };
                        if inside {
                            g.push((o(past), lo, None));
                            g.push((y(past), 0, Some(hi)));
                            reqs.push(*b);
                        }
                        if before < nb {
                            g.push((o(before), 0, Some(lo.saturating_sub(1))));
                        }
                        let mut rel = reqs.clone();
                        rel.push(*a);
                        out.push((g.clone(), rel, end));
                        // Carried: the blocks from `before` on (and, below, the block inside
                        // its window too: `o(past)`, `y(past)` are just before `o(before)`).
                        if !inside {
                            out.push((g, reqs, o(before)));
                            continue;
                        }
                        if sup >= 1 {
                            let mut g1 = g.clone();
                            g1.push((y(past), 0, Some(hi.min(sup - 1))));
                            out.push((g1, reqs.clone(), o(past)));
                        }
                        if hi >= sup {
                            g.push((y(past), sup, Some(hi)));
                            out.push((g, reqs, o(before)));
                        }
                    }
                }
            }
            _ => {}
        }
        out
    }

    /// The target cores of a finished partial edge: obligations with clocks, and resets.
    /// `young_hi`: the `Copies::Pair` obligations whose marker is set in the source core. None
    /// when the copies do not fit (semantically impossible, see `Copies::Multi`).
    fn targets(&self, p: &Partial, young_hi: &[Id]) -> Vec<Target> {
        let mut carried = p.carried.clone();
        carried.sort();
        carried.dedup();
        let mut ranges = p.ranges.clone();
        ranges.sort();
        let size = carried.len() + ranges.iter().map(|r| (r.2 - r.1) as usize).sum::<usize>();
        let mut alts: Vec<Target> = vec![Target {
            entries: Vec::with_capacity(size + 2),
            moves: Vec::with_capacity(size),
            ..Target::default()
        }];
        let (mut i, mut r) = (0, 0);
        while i < carried.len() || r < ranges.len() {
            // The next obligation, in increasing id: its entries of `carried` and its range.
            let id = match (carried.get(i), ranges.get(r)) {
                (Some(c), Some(g)) => c.0.min(g.0),
                (Some(c), None) => c.0,
                (None, Some(g)) => g.0,
                (None, None) => break,
            };
            let mut j = i;
            while j < carried.len() && carried[j].0 == id {
                j += 1;
            }
            let group = &carried[i..j];
            let range = match ranges.get(r) {
                Some(&(g, first, end)) if g == id => {
                    r += 1;
                    Some((first, end))
                }
                _ => None,
            };
            let has_new = group.iter().any(|(_, s)| *s == Src::New);
            let mut olds: Vec<u16> = group
                .iter()
                .filter_map(|(_, s)| match s {
                    Src::Old(Some(c)) => Some(*c),
                    _ => None,
                })
                .collect();
            if let Some((first, end)) = range {
                olds.extend(first..end);
            }
            let has_old = range.is_some() || group.iter().any(|(_, s)| matches!(s, Src::Old(_)));
            let kept = Kept {
                id,
                has_new,
                has_old,
                olds: &olds,
            };
            match self.choices(&kept, young_hi, &mut alts) {
                Choices::Impossible => return Vec::new(),
                Choices::Written => {}
                Choices::Of(choices) => combine(&mut alts, &choices),
            }
            i = j;
        }
        for t in &mut alts {
            sort_if_needed(&mut t.entries);
            sort_if_needed(&mut t.resets);
            sort_if_needed(&mut t.moves);
        }
        alts
    }

    /// Choices for one obligation of a target: (kept (id, clock) list, resets). With one
    /// alternative so far and ordered copies, written straight into it.
    #[inline]
    fn choices(&self, k: &Kept, young_hi: &[Id], alts: &mut [Target]) -> Choices {
        let (id, has_new, olds) = (k.id, k.has_new, k.olds);
        let mut choices: Vec<Target> = Vec::new();
        match self.copies[id as usize] {
            Some(Copies::Clockless) | None => choices.push(Target::new(vec![(id, None)], vec![])),
            Some(Copies::Single { clock, youngest }) => {
                let reset = has_new && (youngest || !k.has_old);
                choices.push(Target::new(
                    vec![(id, Some(clock))],
                    if reset { vec![clock] } else { vec![] },
                ));
            }
            Some(Copies::Multi { base, count }) if alts.len() == 1 => {
                // As below, written straight into the one alternative (the common case).
                let t = &mut alts[0];
                for (n, &c) in olds.iter().enumerate() {
                    let to = base + n as u16;
                    t.entries.push((id, Some(to)));
                    t.moves.push((to, c));
                }
                if has_new {
                    let free = base + olds.len() as u16;
                    if free >= base + count {
                        return Choices::Impossible;
                    }
                    t.entries.push((id, Some(free)));
                    t.resets.push(free);
                }
                return Choices::Written;
            }
            Some(Copies::Multi { base, count }) => {
                // The carried copies (oldest first) move down to `base ..`; a new copy
                // is the youngest, after them.
                let mut t = ordered_kept(id, base, olds);
                if has_new {
                    let free = base + olds.len() as u16;
                    if free >= base + count {
                        return Choices::Impossible;
                    }
                    t.entries.push((id, Some(free)));
                    t.resets.push(free);
                }
                choices.push(t);
            }
            Some(Copies::Blocks { base, count }) => {
                self.block_choices(k, base, count, &mut choices);
            }
            Some(Copies::Pair { base }) => choices.push(pair_target(k, base, young_hi)),
        }
        Choices::Of(choices)
    }

    /// The choices for the blocks of a two-sided `R` ([`Copies::Blocks`]).
    #[inline]
    fn block_choices(&self, k: &Kept, base: u16, count: u16, choices: &mut Vec<Target>) {
        let (id, olds) = (k.id, k.olds);
        let t = ordered_kept(id, base, olds);
        if !k.has_new {
            choices.push(t);
        } else if let Node::Release(iv, ..) = self.ir.node(id) {
            // A new copy joins the youngest block when their windows overlap or
            // touch (its youngest copy is at most u − l + 1 ticks old), else it
            // starts a block.
            let join = iv.hi.unwrap_or(0).saturating_sub(iv.lo) + 1;
            let free = base + olds.len() as u16;
            if let Some(&y) = olds.last() {
                let mut m = t.clone();
                m.moves.retain(|&(c, _)| c != free - 1);
                m.resets.push(free - 1);
                m.guard.push((y, 0, Some(join)));
                choices.push(m);
            }
            if free + 1 < base + count {
                let mut b = t;
                if let Some(&y) = olds.last() {
                    b.guard.push((y, join + 1, None));
                }
                b.entries.push((id, Some(free)));
                b.entries.push((id, Some(free + 1)));
                b.resets.extend([free, free + 1]);
                choices.push(b);
            }
        }
    }
}

/// One obligation of a target being built: its id, whether a new copy of it is required,
/// whether some is carried, and the clocks of the carried copies (oldest first).
struct Kept<'a> {
    id: Id,
    has_new: bool,
    has_old: bool,
    olds: &'a [u16],
}

/// The choices for one obligation of a target (see [`Expander::choices`]).
enum Choices {
    /// The copies do not fit: no target.
    Impossible,
    /// Written into the one alternative.
    Written,
    /// Each alternative so far is extended by each of these.
    Of(Vec<Target>),
}

/// Extends every alternative `alts` by each of `choices` (by the one choice in place).
#[inline]
fn combine(alts: &mut Vec<Target>, choices: &[Target]) {
    if let [c] = choices {
        for t in alts.iter_mut() {
            t.entries.extend_from_slice(&c.entries);
            t.resets.extend_from_slice(&c.resets);
            t.moves.extend_from_slice(&c.moves);
            t.guard.extend_from_slice(&c.guard);
        }
        return;
    }
    let mut next = Vec::with_capacity(alts.len() * choices.len());
    for t in alts.iter() {
        for c in choices {
            let mut t2 = t.clone();
            t2.entries.extend(c.entries.iter().copied());
            t2.resets.extend(c.resets.iter().copied());
            t2.moves.extend(c.moves.iter().copied());
            t2.guard.extend(c.guard.iter().copied());
            next.push(t2);
        }
    }
    *alts = next;
}

/// The target of a `Copies::Pair` obligation. Both slots busy: the core has the marker
/// `(id, None)` iff the copy on `base + 1` is the younger one. A new copy replaces the younger
/// copy (it implies it), so the older one keeps ageing and converts within `l`.
#[inline]
fn pair_target(k: &Kept, base: u16, young_hi: &[Id]) -> Target {
    let (id, olds) = (k.id, k.olds);
    let hi = base + 1;
    let younger_was_hi = young_hi.contains(&id);
    let (kept, resets, marker): (Vec<u16>, Vec<u16>, bool) = match (olds.len(), k.has_new) {
        (2, false) => (vec![base, hi], vec![], younger_was_hi),
        (2, true) => {
            let y = if younger_was_hi { hi } else { base };
            (vec![base, hi], vec![y], younger_was_hi)
        }
        (1, true) => {
            let free = if olds[0] == base { hi } else { base };
            (vec![base, hi], vec![free], free == hi)
        }
        (_, true) => (vec![base], vec![base], false),
        (_, false) => (olds.to_vec(), vec![], false),
    };
    let mut entries: Vec<(Id, Option<u16>)> = kept.iter().map(|&c| (id, Some(c))).collect();
    if marker {
        entries.push((id, None));
    }
    Target::new(entries, resets)
}

/// Sorts `v` unless it is sorted already (the common case: entries are built in order).
fn sort_if_needed<T: Ord>(v: &mut [T]) {
    if !v.is_sorted() {
        v.sort();
    }
}

/// The carried copies `olds` (clocks, oldest first) of an ordered obligation, moved down to
/// `base, base + 1, …`.
fn ordered_kept(id: Id, base: u16, olds: &[u16]) -> Target {
    let mut t = Target {
        entries: Vec::with_capacity(olds.len() + 2),
        moves: Vec::with_capacity(olds.len()),
        ..Target::default()
    };
    for (i, &c) in olds.iter().enumerate() {
        let to = base + i as u16;
        t.entries.push((id, Some(to)));
        t.moves.push((to, c));
    }
    t
}

fn release_branches(t: &TickIv, a: Id, b: Id, branches: &mut Vec<Branch>) {
    // Regions of the age x: below I, in I and carriable (x < sup I), in I at sup I (closed
    // upper end), beyond I (discharged: nothing left to check).
    let carry_hi = t.hi_raw.map(|h| h.checked_sub(1));
    let in_c_hi = match (t.hi, carry_hi) {
        (Some(h), Some(Some(c))) => Some(Some(h.min(c))),
        (Some(_), Some(None)) => None, // sup I = 0: nothing carriable
        (None, _) => Some(None),
        (Some(h), None) => Some(Some(h)),
    };
    if let Some(hi) = in_c_hi {
        if hi.is_none_or(|h| h >= t.lo) {
            branches.push((t.lo, hi, vec![b, a], false));
            branches.push((t.lo, hi, vec![b], true));
        }
    }
    if let (Some(h), Some(raw)) = (t.hi, t.hi_raw) {
        if h >= raw && h >= t.lo {
            // closed upper end: x = sup I is in I but nothing can follow
            branches.push((raw, Some(h), vec![b], false));
        }
    }
    if t.lo > 0 {
        branches.push((0, Some(t.lo - 1), vec![a], false));
        branches.push((0, Some(t.lo - 1), vec![], true));
    }
    if let Some(h) = t.hi {
        branches.push((h + 1, None, vec![], false));
    }
}

// ---------------------------------------------------------------------------------------
// Lowering.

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

/// Lowers `f` over the alphabet `props` (the agent's Σ_i, in order: letter bit `k` is
/// `props[k]`) with the transition time `step` (T).
pub fn lower(
    f: &Formula,
    props: &[String],
    step: &Q,
    limits: &TbaLimits,
) -> Result<Tba, Diagnostic> {
    lower_mode(f, props, step, limits, false, &Budget::default())
}

/// [`lower`] within a time and memory [`Budget`]: E0603 when the deadline passes during the
/// construction, E0402 (the `max_memory` cap) when the estimated size exceeds `max_bytes`.
pub fn lower_within(
    f: &Formula,
    props: &[String],
    step: &Q,
    limits: &TbaLimits,
    budget: &Budget,
) -> Result<Tba, Diagnostic> {
    lower_mode(f, props, step, limits, false, budget)
}

/// [`lower`] forced to the syntactic construction (every candidate edge of every reached set of
/// obligations, no pruning by clock values). Same language on δ-words, usually larger; for
/// tests and comparisons.
pub fn lower_syntactic(
    f: &Formula,
    props: &[String],
    step: &Q,
    limits: &TbaLimits,
) -> Result<Tba, Diagnostic> {
    lower_mode(f, props, step, limits, true, &Budget::default())
}

fn lower_mode(
    f: &Formula,
    props: &[String],
    step: &Q,
    limits: &TbaLimits,
    force_syntactic: bool,
    budget: &Budget,
) -> Result<Tba, Diagnostic> {
    let delta = check_task_size(f, props, step, limits)?;
    let ir = Ir::build(f, props, delta)?;
    let k = ir.max_constant();
    let saturation = k + 1;

    // Clocks and copy policies.
    let ClockPlan {
        clocks,
        copies,
        acceptance,
        acc_index,
    } = plan_clocks(&ir, f, &delta)?;

    let mut tba = Tba {
        formula: f.to_string(),
        span: f.span,
        delta,
        saturation,
        clocks,
        clock_map: Vec::new(),
        copies,
        acceptance,
        locations: Vec::new(),
        cores: Vec::new(),
        ir,
        lu: Vec::new(),
    };
    build_semantic_or_syntactic(&mut tba, &acc_index, f, limits, force_syntactic, budget)?;
    tba.lu = lu_bounds(&tba);
    Ok(tba)
}

/// The limits on the task itself (E0401, E0405) and its time unit δ (E0406).
fn check_task_size(
    f: &Formula,
    props: &[String],
    step: &Q,
    limits: &TbaLimits,
) -> Result<Q, Diagnostic> {
    let size = f.size();
    if size > limits.max_formula_size as usize {
        return Err(Diagnostic::error(
            "E0401",
            format!(
                "the task has {size} operators and atoms, more than the limit {}",
                limits.max_formula_size
            ),
        )
        .at(f.span, "this formula")
        .with_help("raise `max_formula_size` in the spec's limits, or split the task"));
    }
    if props.len() > 64 {
        return Err(Diagnostic::error(
            "E0405",
            format!(
                "the agent has {} propositions, at most 64 are supported",
                props.len()
            ),
        )
        .at(f.span, "the task of this agent"));
    }
    let Some(delta) = super::ir::delta(step, f) else {
        return Err(Diagnostic::error(
            "E0406",
            "cannot compute the time unit δ of the task (arithmetic overflow or a non-positive step)",
        )
        .at(f.span, "this task")
        .with_note(format!("step T = {}", rational::display(step))));
    };
    Ok(delta)
}

/// The clocks of a task and how each timed obligation uses them.
struct ClockPlan {
    clocks: Vec<ClockInfo>,
    copies: Vec<Option<Copies>>,
    acceptance: Vec<Id>,
    /// Per node: its acceptance set, for an unbounded until.
    acc_index: Vec<Option<u8>>,
}

/// Clocks and copy policies of every timed node of `ir` (E0403 when they do not fit).
fn plan_clocks(ir: &Ir, f: &Formula, delta: &Q) -> Result<ClockPlan, Diagnostic> {
    let mut clocks = Vec::new();
    let mut copies = vec![None; ir.nodes.len()];
    let mut acceptance = Vec::new();
    let mut acc_index = vec![None; ir.nodes.len()];
    for (id, n) in ir.nodes.iter().enumerate() {
        let (t, is_until, is_next) = match n {
            Node::Next(t, _) | Node::WNext(t, _) => (t, false, true),
            Node::Until(t, ..) => (t, true, false),
            Node::Release(t, ..) => (t, false, false),
            _ => continue,
        };
        if is_until && t.clockless() {
            if acceptance.len() >= 64 {
                return Err(Diagnostic::error(
                    "E0403",
                    "the task has more than 64 unbounded until/eventually operators",
                )
                .at(ir.spans[id], "the 65th")
                .with_note("each one is an acceptance set of the automaton"));
            }
            acc_index[id] = Some(acceptance.len() as u8);
            acceptance.push(id as Id);
        }
        let base = clocks.len();
        let c = copy_policy(t, is_until, is_next, base, ir.spans[id], delta)?;
        let count = match c {
            Copies::Clockless => 0,
            Copies::Single { .. } => 1,
            Copies::Multi { count, .. } | Copies::Blocks { count, .. } => count as usize,
            Copies::Pair { .. } => 2,
        };
        if base + count > MAX_CLOCKS {
            return Err(Diagnostic::error(
                "E0403",
                format!("the task needs more than {MAX_CLOCKS} clocks"),
            )
            .at(f.span, "this task"));
        }
        for i in 0..count {
            clocks.push(ClockInfo {
                obligation: id as Id,
                copy: i as u16,
            });
        }
        copies[id] = Some(c);
    }
    Ok(ClockPlan {
        clocks,
        copies,
        acceptance,
        acc_index,
    })
}

/// How a timed obligation (interval `t`, at `span`) keeps its copies, its clocks from `base`.
fn copy_policy(
    t: &TickIv,
    is_until: bool,
    is_next: bool,
    base: usize,
    span: Span,
    delta: &Q,
) -> Result<Copies, Diagnostic> {
    Ok(if t.clockless() {
        Copies::Clockless
    } else if is_next {
        Copies::Single {
            clock: base as u16,
            youngest: true,
        }
    } else if t.lo == 0 {
        // lower bound 0: U keeps the oldest, R the youngest
        Copies::Single {
            clock: base as u16,
            youngest: !is_until,
        }
    } else if t.hi.is_none() && !is_until {
        Copies::Single {
            clock: base as u16,
            youngest: false,
        }
    } else if is_until && t.hi.is_none() {
        Copies::Pair { base: base as u16 }
    } else {
        // Two-sided `U`: carried ages are distinct and below sup I, one clock each.
        // Two-sided `R`: blocks whose youngest copies are more than u − l + 1 ticks
        // apart, all below sup I: at most ⌊(sup − 1)/(u − l + 2)⌋ + 1, two clocks each.
        let sup = t.hi_raw.unwrap_or(1) as usize;
        let count = if is_until {
            sup
        } else {
            let gap = (t.hi.unwrap_or(0) as usize + 2)
                .saturating_sub(t.lo as usize)
                .max(1);
            2 * (sup.saturating_sub(1) / gap + 1)
        };
        if base + count > MAX_CLOCKS {
            return Err(Diagnostic::error(
                "E0403",
                format!("the task needs more than {MAX_CLOCKS} clocks"),
            )
            .at(
                span,
                "this bounded operator alone needs one clock per tick of its upper bound",
            )
            .with_note(format!(
                "its upper bound is {count} ticks of δ = {}",
                rational::display(delta)
            ))
            .with_help("use bounds that are small multiples of the step, or a lower bound 0"));
        }
        if is_until {
            Copies::Multi {
                base: base as u16,
                count: count as u16,
            }
        } else {
            Copies::Blocks {
                base: base as u16,
                count: count as u16,
            }
        }
    })
}

/// Builds the graph of `tba`: semantic, falling back to syntactic (see [`build_graph`]).
fn build_semantic_or_syntactic(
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
pub(crate) fn useful_delays(active: &[u16], v: &[u32], saturation: u32) -> u32 {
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

    fn sim_class(&self, s: &TbaState) -> Option<u32> {
        Some(s.loc)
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
