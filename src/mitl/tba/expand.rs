//! Expansion of one core (a set of pending obligations) into its candidate edges.

use super::*;

/// A core entry: an obligation (IR node) with its clock.
pub(super) type Entry = (Id, Option<u16>);
/// A target core: its entries, the clocks reset on the way, the clocks moved (target clock,
/// source clock), and extra guard atoms (clock, lo, hi) the choice needs.
#[derive(Clone, Debug, Default)]
pub(super) struct Target {
    pub(super) entries: Vec<Entry>,
    pub(super) resets: Vec<u16>,
    pub(super) moves: Vec<(u16, u16)>,
    pub(super) guard: Vec<(u16, u32, Option<u32>)>,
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
pub(super) enum Req {
    Now(Id),
    Pending(Id, Option<u16>),
    /// The `n` pending clocks of an ordered (`Copies::Multi` or `Copies::Blocks`) obligation.
    Group(Id, u16),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(super) enum Src {
    New,
    Old(Option<u16>),
}

#[derive(Clone, Copy)]
pub(super) enum Age {
    Static(u32),
    Clock(u16),
}

#[derive(Clone, Debug, Default)]
pub(super) struct Partial {
    pub(super) pos: u64,
    pub(super) neg: u64,
    pub(super) guard: Vec<ClockGuard>,
    pub(super) carried: Vec<(Id, Src)>,
    /// Carried copies of ordered groups, `(id, first, end)`: clocks `first .. end` (kept
    /// apart from `carried`, so that the partial edges of a large group stay small).
    pub(super) ranges: Vec<(Id, u16, u16)>,
    pub(super) postponed: u64,
    pub(super) done: Vec<Id>,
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
    pub(super) fn constrain(&mut self, age: Age, lo: u32, hi: Option<u32>) -> bool {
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

pub(super) struct Expander<'a> {
    pub(super) ir: &'a Ir,
    pub(super) copies: &'a [Option<Copies>],
    pub(super) acc_index: &'a [Option<u8>],
    pub(super) budget: u64,
    pub(super) deadline: Option<Instant>,
    pub(super) max_bytes: u64,
    /// Estimated bytes held by the construction outside this expansion (set before each).
    pub(super) held: u64,
    /// Estimated bytes of the partial edges output by the current expansion.
    pub(super) out_bytes: u64,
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
pub(super) enum Exhausted {
    /// The expansion-step cap.
    Steps,
    /// The deadline of the [`Budget`].
    Time,
    /// The `max_bytes` of the [`Budget`]: the estimated bytes.
    Memory(u64),
}

impl Expander<'_> {
    pub(super) fn expand(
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
    pub(super) fn targets(&self, p: &Partial, young_hi: &[Id]) -> Vec<Target> {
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
