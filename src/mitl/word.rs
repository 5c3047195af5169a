//! Lasso timed words: a finite prefix followed by a cycle repeated forever.

use crate::rational::Q;
use std::collections::BTreeSet;

/// The timed word `(letters[0], times[0]) … (letters[n-1], times[n-1])` followed forever by
/// the cycle `loop_start..n`, shifted by `period` at each turn: position `n + k` has the letter
/// of `loop_start + (k mod c)` and time `times[loop_start + (k mod c)] + (k / c + 1)·period`,
/// where `c = n − loop_start`.
///
/// Well-formed when `n ≥ 1`, `loop_start < n`, `times` strictly increasing with
/// `times[0] = 0` not required (but non-negative), and
/// `period > times[n-1] − times[loop_start]` (so time keeps increasing across the wrap).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct LassoWord {
    pub letters: Vec<BTreeSet<String>>,
    pub times: Vec<Q>,
    pub loop_start: usize,
    pub period: Q,
}

impl LassoWord {
    pub fn len(&self) -> usize {
        self.letters.len()
    }

    pub fn is_empty(&self) -> bool {
        self.letters.is_empty()
    }

    /// Checks the well-formedness conditions above.
    pub fn is_well_formed(&self) -> bool {
        let n = self.letters.len();
        n >= 1
            && self.times.len() == n
            && self.loop_start < n
            && self.times.windows(2).all(|w| w[0] < w[1])
            && self.times[0] >= Q::from_integer(0)
            && crate::rational::sub(&self.times[n - 1], &self.times[self.loop_start])
                .is_some_and(|span| self.period > span)
    }

    /// Letter and time of position `i` (any `i`, unrolling the cycle).
    pub fn at(&self, i: usize) -> (&BTreeSet<String>, Q) {
        let n = self.letters.len();
        if i < n {
            return (&self.letters[i], self.times[i]);
        }
        let c = n - self.loop_start;
        let k = i - n;
        let j = self.loop_start + k % c;
        let turns = (k / c + 1) as i128;
        (
            &self.letters[j],
            self.times[j] + self.period * Q::from_integer(turns),
        )
    }
}
