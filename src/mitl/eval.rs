//! The direct evaluator of Definition 4 (pointwise, non-strict) on lasso timed words: the
//! semantic oracle of the lowering, and the final check of every synthesized plan.
//!
//! # Why a finite table is exact
//!
//! Let the word have `n` positions, cycle `loop_start..n` of length `c` and period `P`. For
//! `i ≥ loop_start`, position `i + c` has the letter of `i` and time `τ(i) + P`, so the suffix
//! from `i + c` is the suffix from `i` shifted in time by `P`. Definition 4 only uses time
//! differences, so every formula has the same truth value at `i` and at `i + c`. Truth at any
//! position is therefore the truth at its *canonical* position in `0..n`, and a formula's
//! truth is a table of `n` booleans, computed bottom-up.
//!
//! For a temporal operator at position `μ`, the later positions `μ' ≥ μ` are scanned in order
//! (time strictly increases):
//! - a bounded interval `I`: the scan stops at the first `μ'` with `τ(μ') − τ(μ) > sup I`;
//!   positions beyond are all outside `I` (times increase by `P > 0` per turn, so this is
//!   finite);
//! - an unbounded interval: once `μ' ≥ n` and the delay is in `I`, every later position is in
//!   `I` too (I is upward closed) and the positions `μ' .. μ' + c` visit each cycle position
//!   once; after them the pattern of truth values repeats, so scanning them decides the
//!   operator (an until whose `φ2` does not occur there, with `φ1` holding throughout, never
//!   finds a witness; an always that holds there holds on all repeats).

use super::formula::{Formula, FormulaKind, Interval};
use super::word::LassoWord;
use crate::rational::Q;

/// Whether the lasso word satisfies `f` at position 0. `false` on an ill-formed word.
pub fn holds(f: &Formula, w: &LassoWord) -> bool {
    holds_at(f, w, 0)
}

/// Whether the lasso word satisfies `f` at position `pos` (any position: the cycle unrolls).
/// `false` on an ill-formed word.
pub fn holds_at(f: &Formula, w: &LassoWord, pos: usize) -> bool {
    if !w.is_well_formed() {
        return false;
    }
    let table = Eval { w }.table(f);
    table[canonical(w, pos)]
}

/// The truth table of `f` on the canonical positions `0..n` of a well-formed word.
pub fn truth_table(f: &Formula, w: &LassoWord) -> Option<Vec<bool>> {
    w.is_well_formed().then(|| Eval { w }.table(f))
}

fn canonical(w: &LassoWord, i: usize) -> usize {
    let n = w.len();
    if i < n {
        i
    } else {
        let c = n - w.loop_start;
        w.loop_start + (i - n) % c
    }
}

struct Eval<'a> {
    w: &'a LassoWord,
}

/// One step of a scan: the position (unrolled index), its canonical index, and the delay.
struct Scan<'a> {
    w: &'a LassoWord,
    t0: Q,
    iv: &'a Interval,
    next: usize,
    /// For an unbounded interval: the last unrolled index to look at, once known.
    end: Option<usize>,
}

impl Iterator for Scan<'_> {
    type Item = (usize, Q);
    fn next(&mut self) -> Option<(usize, Q)> {
        let i = self.next;
        if self.end.is_some_and(|e| i > e) {
            return None;
        }
        let (_, t) = self.w.at(i);
        let d = t - self.t0;
        match &self.iv.hi {
            Some(h) => {
                if d > *h {
                    return None;
                }
            }
            None => {
                if self.end.is_none() && i >= self.w.len() && self.iv.contains(&d) {
                    let c = self.w.len() - self.w.loop_start;
                    self.end = Some(i + c - 1);
                }
            }
        }
        self.next += 1;
        Some((canonical(self.w, i), d))
    }
}

impl Eval<'_> {
    fn scan<'b>(&'b self, mu: usize, iv: &'b Interval) -> Scan<'b> {
        Scan {
            w: self.w,
            t0: self.w.at(mu).1,
            iv,
            next: mu,
            end: None,
        }
    }

    fn table(&self, f: &Formula) -> Vec<bool> {
        use FormulaKind::*;
        let n = self.w.len();
        match &f.kind {
            True => vec![true; n],
            False => vec![false; n],
            Prop(p) => self.w.letters.iter().map(|l| l.contains(p)).collect(),
            Not(a) => self.table(a).into_iter().map(|x| !x).collect(),
            And(a, b) => {
                let (x, y) = (self.table(a), self.table(b));
                x.iter().zip(&y).map(|(p, q)| *p && *q).collect()
            }
            Or(a, b) => {
                let (x, y) = (self.table(a), self.table(b));
                x.iter().zip(&y).map(|(p, q)| *p || *q).collect()
            }
            Implies(a, b) => {
                let (x, y) = (self.table(a), self.table(b));
                x.iter().zip(&y).map(|(p, q)| !*p || *q).collect()
            }
            Next(iv, a) => {
                let x = self.table(a);
                (0..n)
                    .map(|mu| {
                        let d = self.w.at(mu + 1).1 - self.w.at(mu).1;
                        iv.contains(&d) && x[canonical(self.w, mu + 1)]
                    })
                    .collect()
            }
            Eventually(iv, a) => {
                let x = self.table(a);
                (0..n)
                    .map(|mu| self.scan(mu, iv).any(|(j, d)| iv.contains(&d) && x[j]))
                    .collect()
            }
            Always(iv, a) => {
                let x = self.table(a);
                (0..n)
                    .map(|mu| self.scan(mu, iv).all(|(j, d)| !iv.contains(&d) || x[j]))
                    .collect()
            }
            Until(iv, a, b) => {
                let (x, y) = (self.table(a), self.table(b));
                (0..n)
                    .map(|mu| {
                        for (j, d) in self.scan(mu, iv) {
                            if iv.contains(&d) && y[j] {
                                return true;
                            }
                            if !x[j] {
                                return false;
                            }
                        }
                        false
                    })
                    .collect()
            }
        }
    }
}
