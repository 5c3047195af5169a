//! The formula IR of the lowering: negation normal form, derived operators expanded, interval
//! bounds in integer ticks of δ, structurally shared nodes, each with the source span of the
//! subformula it came from.
//!
//! Operators of the IR (all intervals in ticks of δ, non-strict pointwise semantics):
//! - `U_I(a, b)`: `a U_I b` (Definition 4); `F_I a` is `true U_I a`.
//! - `R_I(a, b)`: the dual release, `¬(¬a U_I ¬b)`: at every later-or-equal position whose
//!   delay lies in `I`, `b` holds unless `a` held at some position from now up to (excluding)
//!   that one; `G_I a` is `false R_I a`.
//! - `X_I a`: the next position lies at a delay in `I` and `a` holds there.
//! - `N_I a`: the dual next, `¬X_I ¬a`: the next position lies at a delay outside `I`, or `a`
//!   holds there (every timed word is infinite, so the next position exists).

// The error type is the project's `Diagnostic` (large by design).
#![allow(clippy::result_large_err)]

use crate::diag::Diagnostic;
use crate::mitl::formula::{Formula, FormulaKind, Interval};
use crate::rational::{self, Q};
use crate::span::Span;
use std::collections::HashMap;

pub type Id = u32;

/// An interval in ticks, normalized to integer inclusive bounds: `lo..=hi` (`hi == None`: ∞).
/// `hi_raw` is the written upper bound in ticks (for "can still be met later" tests:
/// an age `x` can grow into the interval later iff `x < hi_raw`). Never empty (empty intervals
/// are simplified away when the IR is built).
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TickIv {
    pub lo: u32,
    pub hi: Option<u32>,
    pub hi_raw: Option<u32>,
}

impl TickIv {
    pub fn contains(&self, x: u32) -> bool {
        x >= self.lo && self.hi.is_none_or(|h| x <= h)
    }
    /// Whether an obligation of this interval needs no clock: `lo = 0`, `hi = ∞` (every age
    /// ≥ 1 tick is inside, so only "created now" versus "carried" matters).
    pub fn clockless(&self) -> bool {
        self.lo == 0 && self.hi.is_none()
    }
}

#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Node {
    True,
    False,
    /// Proposition index into the alphabet, and polarity (`true` = positive).
    Lit(u32, bool),
    And(Id, Id),
    Or(Id, Id),
    Next(TickIv, Id),
    WNext(TickIv, Id),
    Until(TickIv, Id, Id),
    Release(TickIv, Id, Id),
}

/// The IR of one formula: an arena of hash-consed nodes.
#[derive(Clone, Debug)]
pub struct Ir {
    pub nodes: Vec<Node>,
    /// Source span of each node (the first subformula that produced it).
    pub spans: Vec<Span>,
    /// The interval as written (rationals), for printing; `None` for non-temporal nodes.
    pub written: Vec<Option<Interval>>,
    pub root: Id,
    pub props: Vec<String>,
    pub delta: Q,
    memo: HashMap<Node, Id>,
}

/// δ: the largest rational such that `step` and every finite, nonzero interval bound of `f`
/// are integer multiples of it (`None` on arithmetic overflow or a non-positive step).
pub fn delta(step: &Q, f: &Formula) -> Option<Q> {
    if *step <= rational::q(0) {
        return None;
    }
    let mut xs = vec![*step];
    for i in f.intervals() {
        xs.push(i.lo);
        if let Some(h) = &i.hi {
            xs.push(*h);
        }
    }
    rational::gcd_all(&xs)
}

fn ticks(x: &Q, delta: &Q, span: Span) -> Result<u32, Diagnostic> {
    let t = rational::div(x, delta).filter(|t| t.is_integer() && *t.numer() >= 0);
    let t = t.and_then(|t| u32::try_from(*t.numer()).ok());
    // Keep a margin so that saturation (max + 1) and additions never overflow.
    match t {
        Some(t) if t <= (u32::MAX >> 2) => Ok(t),
        _ => Err(Diagnostic::error(
            "E0406",
            format!(
                "interval bound {} is too large relative to the time unit δ = {}",
                rational::display(x),
                rational::display(delta)
            ),
        )
        .at(span, "this interval")
        .with_note(format!(
            "the automaton counts time in ticks of δ; at most {} ticks are supported",
            u32::MAX >> 2
        ))
        .with_help("use coarser bounds (δ is the gcd of the step and every bound)")),
    }
}

impl Ir {
    fn intern(&mut self, n: Node, span: Span, written: Option<Interval>) -> Id {
        if let Some(&id) = self.memo.get(&n) {
            return id;
        }
        let id = self.nodes.len() as Id;
        self.nodes.push(n.clone());
        self.spans.push(span);
        self.written.push(written);
        self.memo.insert(n, id);
        id
    }

    pub fn node(&self, id: Id) -> &Node {
        &self.nodes[id as usize]
    }

    fn mk_and(&mut self, a: Id, b: Id, span: Span) -> Id {
        match (self.node(a), self.node(b)) {
            (Node::False, _) | (_, Node::True) => a,
            (_, Node::False) | (Node::True, _) => b,
            _ if a == b => a,
            _ => {
                let (x, y) = (a.min(b), a.max(b));
                self.intern(Node::And(x, y), span, None)
            }
        }
    }

    fn mk_or(&mut self, a: Id, b: Id, span: Span) -> Id {
        match (self.node(a), self.node(b)) {
            (Node::True, _) | (_, Node::False) => a,
            (_, Node::True) | (Node::False, _) => b,
            _ if a == b => a,
            _ => {
                let (x, y) = (a.min(b), a.max(b));
                self.intern(Node::Or(x, y), span, None)
            }
        }
    }

    /// Builds the IR of `f` (negated when `neg`) over the alphabet `props`.
    pub fn build(f: &Formula, props: &[String], delta: Q) -> Result<Ir, Diagnostic> {
        let mut ir = Ir {
            nodes: Vec::new(),
            spans: Vec::new(),
            written: Vec::new(),
            root: 0,
            props: props.to_vec(),
            delta,
            memo: HashMap::new(),
        };
        ir.root = ir.go(f, false)?;
        Ok(ir)
    }

    fn tick_iv(&self, i: &Interval) -> Result<Option<TickIv>, Diagnostic> {
        let lo = ticks(&i.lo, &self.delta, i.span)?;
        let lo = if i.lo_closed { lo } else { lo + 1 };
        let (hi, hi_raw) = match &i.hi {
            None => (None, None),
            Some(h) => {
                let h = ticks(h, &self.delta, i.span)?;
                if i.hi_closed {
                    (Some(h), Some(h))
                } else if h == 0 {
                    return Ok(None);
                } else {
                    (Some(h - 1), Some(h))
                }
            }
        };
        if hi.is_some_and(|h| h < lo) {
            return Ok(None);
        }
        Ok(Some(TickIv { lo, hi, hi_raw }))
    }

    fn go(&mut self, f: &Formula, neg: bool) -> Result<Id, Diagnostic> {
        use FormulaKind::*;
        let span = f.span;
        Ok(match &f.kind {
            True => self.intern(if neg { Node::False } else { Node::True }, span, None),
            False => self.intern(if neg { Node::True } else { Node::False }, span, None),
            Prop(p) => {
                let Some(k) = self.props.iter().position(|x| x == p) else {
                    return Err(Diagnostic::error(
                        "E0404",
                        format!("proposition `{p}` is not in the agent's alphabet"),
                    )
                    .at(span, "unknown proposition")
                    .with_note(format!("the alphabet is {{{}}}", self.props.join(", "))));
                };
                self.intern(Node::Lit(k as u32, !neg), span, None)
            }
            Not(a) => self.go(a, !neg)?,
            And(a, b) | Or(a, b) => {
                let x = self.go(a, neg)?;
                let y = self.go(b, neg)?;
                let is_and = matches!(f.kind, And(..)) != neg;
                if is_and {
                    self.mk_and(x, y, span)
                } else {
                    self.mk_or(x, y, span)
                }
            }
            Implies(a, b) => {
                // a -> b  ==  !a || b;   !(a -> b)  ==  a && !b
                let x = self.go(a, !neg)?;
                let y = self.go(b, neg)?;
                if neg {
                    self.mk_and(x, y, span)
                } else {
                    self.mk_or(x, y, span)
                }
            }
            Next(i, a) => {
                let body = self.go(a, neg)?;
                match self.tick_iv(i)? {
                    // X over an empty interval is false, its dual true.
                    None => self.intern(if neg { Node::True } else { Node::False }, span, None),
                    Some(t) => {
                        let n = if neg {
                            Node::WNext(t, body)
                        } else {
                            Node::Next(t, body)
                        };
                        self.intern(n, span, Some(i.clone()))
                    }
                }
            }
            Eventually(i, a) | Always(i, a) => {
                let body = self.go(a, neg)?;
                // F_I a = true U_I a;  G_I a = false R_I a;  negation swaps them.
                let until = matches!(f.kind, Eventually(..)) != neg;
                match self.tick_iv(i)? {
                    None => self.intern(if until { Node::False } else { Node::True }, span, None),
                    Some(t) => {
                        let n = if until {
                            let tt = self.intern(Node::True, span, None);
                            self.untimed(&t, tt, body, span, i);
                            Node::Until(t, tt, body)
                        } else {
                            let ff = self.intern(Node::False, span, None);
                            Node::Release(t, ff, body)
                        };
                        self.intern(n, span, Some(i.clone()))
                    }
                }
            }
            Until(i, a, b) => {
                let x = self.go(a, neg)?;
                let y = self.go(b, neg)?;
                match self.tick_iv(i)? {
                    None => self.intern(if neg { Node::True } else { Node::False }, span, None),
                    Some(t) => {
                        let n = if neg {
                            Node::Release(t, x, y)
                        } else {
                            self.untimed(&t, x, y, span, i);
                            Node::Until(t, x, y)
                        };
                        self.intern(n, span, Some(i.clone()))
                    }
                }
            }
        })
    }

    /// `a U_[0,∞) b`, the form an `a U_[l,∞) b` obligation (l > 0) takes once its age
    /// reaches `l`.
    pub fn untimed_until(a: Id, b: Id) -> Node {
        Node::Until(
            TickIv {
                lo: 0,
                hi: None,
                hi_raw: None,
            },
            a,
            b,
        )
    }

    fn untimed(&mut self, t: &TickIv, a: Id, b: Id, span: Span, i: &Interval) {
        if t.hi.is_none() && t.lo > 0 {
            let mut w = i.clone();
            w.lo = rational::q(0);
            w.lo_closed = true;
            self.intern(Ir::untimed_until(a, b), span, Some(w));
        }
    }

    /// The id of an interned node.
    pub fn find(&self, n: &Node) -> Option<Id> {
        self.memo.get(n).copied()
    }

    /// The largest finite constant in ticks (every interval bound), 0 when there is none.
    pub fn max_constant(&self) -> u32 {
        let mut k = 0;
        for n in &self.nodes {
            if let Node::Next(t, _)
            | Node::WNext(t, _)
            | Node::Until(t, ..)
            | Node::Release(t, ..) = n
            {
                k = k.max(t.lo);
                if let Some(h) = t.hi_raw {
                    k = k.max(h);
                }
            }
        }
        k
    }

    /// Canonical text of a node, in the formula syntax plus `R` (release) and `N` (dual next).
    pub fn show(&self, id: Id) -> String {
        let iv = |id: Id| -> String {
            match &self.written[id as usize] {
                Some(i) => i.to_string(),
                None => String::from("[?]"),
            }
        };
        match self.node(id) {
            Node::True => "true".into(),
            Node::False => "false".into(),
            Node::Lit(k, pos) => {
                let name = self.props.get(*k as usize).cloned().unwrap_or_default();
                if *pos {
                    name
                } else {
                    format!("!{name}")
                }
            }
            Node::And(a, b) => format!("({} && {})", self.show(*a), self.show(*b)),
            Node::Or(a, b) => format!("({} || {})", self.show(*a), self.show(*b)),
            Node::Next(_, a) => format!("X{} {}", iv(id), self.show(*a)),
            Node::WNext(_, a) => format!("N{} {}", iv(id), self.show(*a)),
            Node::Until(_, a, b) => {
                if matches!(self.node(*a), Node::True) {
                    format!("F{} {}", iv(id), self.show(*b))
                } else {
                    format!("({} U{} {})", self.show(*a), iv(id), self.show(*b))
                }
            }
            Node::Release(_, a, b) => {
                if matches!(self.node(*a), Node::False) {
                    format!("G{} {}", iv(id), self.show(*b))
                } else {
                    format!("({} R{} {})", self.show(*a), iv(id), self.show(*b))
                }
            }
        }
    }
}
