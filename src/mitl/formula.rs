//! The MITL formula AST as the user wrote it (after name resolution), with spans.
//!
//! This is the interface between the front end (which builds it from the text) and the MITL
//! lowering (which turns it into negation normal form and then into a TBA). The semantics is
//! the paper's Definition 4: pointwise, non-strict (see `docs/semantics.md`).

use crate::rational::Q;
use crate::span::Span;
use serde::Serialize;

/// A time interval `I` with rational bounds. `hi == None` means `∞` (then `hi_closed` is false).
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct Interval {
    pub lo: Q,
    pub lo_closed: bool,
    pub hi: Option<Q>,
    pub hi_closed: bool,
    pub span: Span,
}

impl Interval {
    /// `[0, ∞)`, the interval of an operator written without one.
    pub fn unbounded(span: Span) -> Interval {
        Interval {
            lo: Q::from_integer(0),
            lo_closed: true,
            hi: None,
            hi_closed: false,
            span,
        }
    }

    /// Whether `d` lies in the interval.
    pub fn contains(&self, d: &Q) -> bool {
        let lo_ok = if self.lo_closed {
            *d >= self.lo
        } else {
            *d > self.lo
        };
        let hi_ok = match &self.hi {
            None => true,
            Some(h) => {
                if self.hi_closed {
                    d <= h
                } else {
                    d < h
                }
            }
        };
        lo_ok && hi_ok
    }
}

#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum FormulaKind {
    True,
    False,
    /// An atomic proposition of the agent, by name.
    Prop(String),
    Not(Box<Formula>),
    And(Box<Formula>, Box<Formula>),
    Or(Box<Formula>, Box<Formula>),
    Implies(Box<Formula>, Box<Formula>),
    /// `○_I φ`
    Next(Interval, Box<Formula>),
    /// `◇_I φ`
    Eventually(Interval, Box<Formula>),
    /// `□_I φ`
    Always(Interval, Box<Formula>),
    /// `φ1 U_I φ2`
    Until(Interval, Box<Formula>, Box<Formula>),
}

#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct Formula {
    pub kind: FormulaKind,
    pub span: Span,
}

impl Formula {
    pub fn new(kind: FormulaKind, span: Span) -> Formula {
        Formula { kind, span }
    }

    /// Number of operator and atom nodes.
    pub fn size(&self) -> usize {
        use FormulaKind::*;
        1 + match &self.kind {
            True | False | Prop(_) => 0,
            Not(a) | Next(_, a) | Eventually(_, a) | Always(_, a) => a.size(),
            And(a, b) | Or(a, b) | Implies(a, b) | Until(_, a, b) => a.size() + b.size(),
        }
    }

    /// Every interval in the formula, in pre-order.
    pub fn intervals(&self) -> Vec<&Interval> {
        use FormulaKind::*;
        let mut out = Vec::new();
        fn go<'a>(f: &'a Formula, out: &mut Vec<&'a Interval>) {
            match &f.kind {
                True | False | Prop(_) => {}
                Not(a) => go(a, out),
                And(a, b) | Or(a, b) | Implies(a, b) => {
                    go(a, out);
                    go(b, out)
                }
                Next(i, a) | Eventually(i, a) | Always(i, a) => {
                    out.push(i);
                    go(a, out)
                }
                Until(i, a, b) => {
                    out.push(i);
                    go(a, out);
                    go(b, out)
                }
            }
        }
        go(self, &mut out);
        out
    }

    /// Every proposition name with the span of each use, in pre-order.
    pub fn props(&self) -> Vec<(&str, Span)> {
        use FormulaKind::*;
        let mut out = Vec::new();
        fn go<'a>(f: &'a Formula, out: &mut Vec<(&'a str, Span)>) {
            match &f.kind {
                True | False => {}
                Prop(p) => out.push((p.as_str(), f.span)),
                Not(a) | Next(_, a) | Eventually(_, a) | Always(_, a) => go(a, out),
                And(a, b) | Or(a, b) | Implies(a, b) | Until(_, a, b) => {
                    go(a, out);
                    go(b, out)
                }
            }
        }
        go(self, &mut out);
        out
    }
}

impl std::fmt::Display for Interval {
    /// Canonical form: `[15, 27]`, `(0, 7.5]`, `[2, inf)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use crate::rational::display;
        let open = if self.lo_closed { '[' } else { '(' };
        match &self.hi {
            None => write!(f, "{open}{}, inf)", display(&self.lo)),
            Some(h) => {
                let close = if self.hi_closed { ']' } else { ')' };
                write!(f, "{open}{}, {}{close}", display(&self.lo), display(h))
            }
        }
    }
}

impl std::fmt::Display for Formula {
    /// Canonical ASCII form, fully parenthesized binary operators:
    /// `F[15, 27] red`, `(p U[0, 5] q)`, `G[0, inf) (p -> F[2, 4] q)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use FormulaKind::*;
        match &self.kind {
            True => write!(f, "true"),
            False => write!(f, "false"),
            Prop(p) => write!(f, "{p}"),
            Not(a) => write!(f, "!{a}"),
            And(a, b) => write!(f, "({a} && {b})"),
            Or(a, b) => write!(f, "({a} || {b})"),
            Implies(a, b) => write!(f, "({a} -> {b})"),
            Next(i, a) => write!(f, "X{i} {a}"),
            Eventually(i, a) => write!(f, "F{i} {a}"),
            Always(i, a) => write!(f, "G{i} {a}"),
            Until(i, a, b) => write!(f, "({a} U{i} {b})"),
        }
    }
}
