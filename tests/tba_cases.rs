//! Hand-written cases with known answers: the evaluator of Definition 4 and the automaton must
//! both give the expected answer.
//!
//! Sources:
//! - tacos (`morxa/tacos`, `test/test_mtl_ata_translation.cpp`): accept/reject words of its
//!   MTL-to-ATA translation tests. Two differences had to be adjusted, case by case below:
//!   1. tacos' until is *strict-future* (`a U b` needs `b` at a later position, `a` strictly in
//!      between); the paper's (ours) is non-strict (the current position counts, `a` from the
//!      current position on). Where that changes the answer, the expected value is ours and the
//!      case is marked `ADJUSTED (strict → non-strict)`.
//!   2. tacos reads finite words; ours are infinite lassos. Each finite word is extended with a
//!      tail position repeated forever (1 time unit apart): the empty letter for until cases
//!      (so no witness appears in the tail), the letter `{b}` for dual-until cases (so the tail
//!      never violates the release). Words with repeated time stamps (`{b,0},{b,0}`) are not
//!      strictly increasing; those use the next time unit instead, marked `ADJUSTED (time)`.
//!
//!   The times are multiples of 0.1, so the step is 0.1 (δ = 0.1 divides every bound).
//! - MightyL / MightyPPL (`hsimho/MightyL`, `hsimho/MightyPPL` READMEs): satisfiability sanity
//!   formulas. Their semantics is strict-future too; for each formula used here the answer is
//!   the same under the non-strict semantics (the argument is given per formula).

mod tba_util;

use mitlc::mitl::eval::holds;
use mitlc::mitl::formula::Formula;
use mitlc::mitl::word::LassoWord;
use mitlc::mitl::{accepts, check_task, lower, witness, TbaLimits};
use mitlc::rational::{q, ratio, Q};
use tba_util::*;

fn tenth(n: i128) -> Q {
    ratio(n, 10).unwrap()
}

/// A finite word (letter, time in tenths) extended by `tail` repeated forever.
fn finite(pos: &[(&str, i128)], tail: &str) -> LassoWord {
    let mut letters: Vec<&str> = pos.iter().map(|(l, _)| *l).collect();
    let mut times: Vec<Q> = pos.iter().map(|(_, t)| tenth(*t)).collect();
    let last = *times.last().unwrap();
    letters.push(tail);
    times.push(last + q(1));
    let n = letters.len();
    word_q(&letters, &times, n - 1, q(1))
}

fn expect(f: &Formula, alphabet: &[&str], step: Q, w: &LassoWord, expected: bool) {
    assert!(w.is_well_formed(), "{w:?}");
    let tba = lower(f, &props(alphabet), &step, &TbaLimits::default()).unwrap();
    assert_eq!(holds(f, w), expected, "evaluator: {f} on {w:?}");
    assert_eq!(accepts(&tba, w), expected, "automaton: {f} on {w:?}");
}

const ABC: [&str; 4] = ["a", "b", "c", "d"];

fn tacos(f: &Formula, pos: &[(&str, i128)], tail: &str, expected: bool) {
    expect(f, &ABC, tenth(1), &finite(pos, tail), expected);
}

fn w(xs: &[(&'static str, f64)]) -> Vec<(&'static str, i128)> {
    xs.iter()
        .map(|(l, t)| (*l, (*t * 10.0).round() as i128))
        .collect()
}

#[test]
fn tacos_simple_until() {
    let f = until(inf(), p("a"), p("b"));
    tacos(&f, &[("a", 0), ("a", 10), ("b", 25)], "", true);
    tacos(&f, &[("a", 0), ("a", 10), ("b", 15)], "", true);
    tacos(&f, &[("c", 0), ("b", 15)], "", false);
    tacos(&f, &[("a", 0), ("b", 15)], "", true);
    // ADJUSTED (strict → non-strict): tacos rejects {b,0}; here b at position 0 fulfils it.
    tacos(&f, &[("b", 0)], "", true);
    // ADJUSTED (time): tacos' {b,0},{b,0}; accepted either way.
    tacos(&f, &[("b", 0), ("b", 10)], "", true);
    tacos(&f, &[("b", 0), ("b", 10)], "", true);
}

#[test]
fn tacos_true_and_false_literals() {
    let f = until(inf(), tt(), p("b"));
    tacos(&f, &[("a", 0), ("a", 10), ("b", 20)], "", true);
    tacos(&f, &[("a", 0), ("a", 10), ("a", 20)], "", false);
    let g = until(inf(), ff(), p("b"));
    tacos(&g, &[("a", 0), ("a", 10), ("b", 20)], "", false);
    // ADJUSTED (strict → non-strict): tacos accepts {a,0},{b,2} (b at the next position, no
    // position in between); non-strictly `false U b` needs b at position 0.
    tacos(&g, &[("a", 0), ("b", 20)], "", false);
    tacos(&g, &[("b", 0), ("a", 20)], "", true);
}

#[test]
fn tacos_until_with_bounds() {
    let f = until(cl(2, Some(3)), p("a"), p("b"));
    tacos(&f, &[("a", 0), ("a", 5), ("b", 20)], "", true);
    tacos(&f, &[("a", 0), ("a", 10), ("b", 30)], "", true);
    tacos(&f, &[("a", 0), ("a", 29), ("b", 30)], "", true);
    tacos(&f, &[("a", 0), ("a", 10), ("b", 31)], "", false);
    tacos(&f, &[("a", 0), ("a", 50), ("b", 70)], "", false);
    tacos(&f, &[("a", 0), ("a", 1), ("b", 19)], "", false);

    let strict_lo = until(iv(q(2), false, None, false), p("a"), p("b"));
    tacos(&strict_lo, &[("a", 0), ("a", 5), ("b", 21)], "", true);
    tacos(&strict_lo, &[("a", 0), ("a", 5), ("b", 20)], "", false);
    tacos(
        &strict_lo,
        &[("a", 0), ("a", 5), ("a", 50), ("a", 100), ("b", 120)],
        "",
        true,
    );
    tacos(&strict_lo, &[("a", 0), ("b", 120)], "", true);
    tacos(&strict_lo, &[("a", 0), ("a", 1), ("b", 120)], "", true);

    let strict_hi = until(iv(q(2), true, Some(q(3)), false), p("a"), p("b"));
    tacos(&strict_hi, &[("a", 0), ("a", 5), ("b", 20)], "", true);
    tacos(&strict_hi, &[("a", 0), ("a", 10), ("b", 30)], "", false);
}

#[test]
fn tacos_until_with_boolean_subformulas() {
    let f = until(inf(), not(p("a")), p("b"));
    tacos(&f, &[("a", 0), ("a", 10), ("b", 15)], "", false);
    // tacos comments this one out ("no c in the automaton"); our alphabet has c.
    tacos(&f, &[("c", 0), ("c", 10), ("b", 25)], "", true);

    let f = until(inf(), or(p("a"), p("b")), p("c"));
    tacos(&f, &[("a", 0), ("a", 5), ("c", 10)], "", true);
    tacos(&f, &[("b", 0), ("b", 5), ("c", 10)], "", true);
    tacos(&f, &[("b", 0), ("a", 5), ("b", 8), ("c", 10)], "", true);

    let f = until(inf(), and(p("a"), p("b")), p("c"));
    tacos(&f, &[("a", 0), ("a", 5), ("c", 10)], "", false);
    tacos(&f, &[("a", 0), ("b", 5), ("c", 10)], "", false);
    // ADJUSTED (strict → non-strict): tacos accepts {a,0},{c,0.5},{c,1}; non-strictly position
    // 0 must satisfy a && b or c.
    tacos(&f, &[("a", 0), ("c", 5), ("c", 10)], "", false);
    tacos(&f, &[("a b", 0), ("c", 5), ("c", 10)], "", true);

    let f = until(inf(), and(not(p("a")), not(p("b"))), p("c"));
    tacos(&f, &[("a", 0), ("a", 5), ("c", 10)], "", false);
    tacos(&f, &[("a", 0), ("b", 5), ("c", 10)], "", false);
    tacos(&f, &[("c", 0), ("c", 5), ("c", 10)], "", true);
    // ADJUSTED (strict → non-strict): tacos' commented-out {a,0},{d,0.5},{c,1} (true when
    // strict); non-strictly position 0 has a, so !a && !b fails there.
    tacos(&f, &[("a", 0), ("d", 5), ("c", 10)], "", false);
    tacos(&f, &[("d", 0), ("d", 5), ("c", 10)], "", true);

    let f = until(inf(), not(and(p("a"), p("b"))), p("c"));
    tacos(&f, &[("a", 0), ("a", 5), ("c", 10)], "", true);
    tacos(&f, &[("a", 0), ("b", 5), ("c", 10)], "", true);
    tacos(&f, &[("c", 0), ("c", 5), ("c", 10)], "", true);
    tacos(&f, &[("a", 0), ("a", 5), ("a", 10)], "", false);
}

#[test]
fn tacos_nested_until() {
    let f = until(inf(), p("a"), until(inf(), p("b"), p("c")));
    tacos(&f, &[("a", 0), ("b", 10), ("c", 30)], "", true);
    // ADJUSTED (time and strict → non-strict): tacos' {a,0},{c,1},{b,1} is rejected there; with
    // b moved to time 2, non-strictly c at position 1 makes `b U c` true there.
    tacos(&f, &[("a", 0), ("c", 10), ("b", 20)], "", true);
    tacos(&f, &[("d", 0), ("c", 10), ("b", 20)], "", false);

    let f = until(
        cl(0, Some(1)),
        p("a"),
        until(cl(1, Some(2)), p("b"), p("c")),
    );
    tacos(&f, &[("a", 0), ("b", 10), ("c", 30)], "", true);
    tacos(&f, &[("a", 0), ("b", 10), ("c", 15)], "", false);
}

/// tacos' `a.dual_until(b, I)` is `!(!a U_I !b)`, written here the same way (non-strict).
fn dual_until(i: mitlc::mitl::formula::Interval) -> Formula {
    not(until(i, not(p("a")), not(p("b"))))
}

#[test]
fn tacos_dual_until() {
    let f = dual_until(inf());
    tacos(&f, &[("b", 0)], "b", true);
    tacos(&f, &[("b", 0), ("b", 10), ("b", 20)], "b", true);
    tacos(&f, &[("b", 0), ("b", 10), ("b", 20), ("b", 30)], "b", true);
    tacos(&f, &[("a", 0), ("b", 10), ("a", 20), ("b", 30)], "b", false);
    tacos(
        &f,
        &[("a", 0), ("b", 10), ("a", 20), ("b", 30), ("a", 40)],
        "b",
        false,
    );
    // ours: released at position 0 by a && b
    tacos(&f, &[("a b", 0), ("d", 10)], "d", true);
}

#[test]
fn tacos_dual_until_with_bounds() {
    dual_until_closed_bounds();
    dual_until_open_bounds();
}

/// `a R[2,3] b` (the dual until with a closed interval) against tacos' cases.
fn dual_until_closed_bounds() {
    let f = dual_until(cl(2, Some(3)));
    tacos(
        &f,
        &w(&[("b", 0.0), ("b", 1.0), ("b", 3.0), ("b", 4.0)]),
        "b",
        true,
    );
    // ADJUSTED (strict → non-strict): tacos rejects; non-strictly the a at position 0 releases.
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 3.0), ("b", 4.0)]),
        "b",
        true,
    );
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 3.1), ("b", 4.0)]),
        "b",
        true,
    );
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 1.9), ("b", 4.0)]),
        "b",
        true,
    );
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 1.9), ("a", 2.5), ("b", 4.0)]),
        "b",
        true,
    );
    // ADJUSTED (strict → non-strict): both rejected by tacos, released by position 0 here.
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 2.0), ("b", 4.0)]),
        "b",
        true,
    );
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 2.0), ("b", 3.0), ("a", 4.0)]),
        "b",
        true,
    );
    // ours, with no release at position 0: the same words are rejected as in tacos.
    tacos(
        &f,
        &w(&[("b", 0.0), ("b", 1.0), ("a", 3.0), ("b", 4.0)]),
        "b",
        false,
    );
    tacos(
        &f,
        &w(&[("b", 0.0), ("b", 1.0), ("a", 2.0), ("b", 4.0)]),
        "b",
        false,
    );
    tacos(
        &f,
        &w(&[("b", 0.0), ("a", 1.0), ("a", 2.0), ("b", 4.0)]),
        "b",
        true,
    );
}

/// `a R(2,3) b` (the dual until with an open interval) against tacos' cases.
fn dual_until_open_bounds() {
    let f = dual_until(iv(q(2), false, Some(q(3)), false));
    tacos(
        &f,
        &w(&[("b", 0.0), ("b", 1.0), ("b", 3.0), ("b", 4.0)]),
        "b",
        true,
    );
    // ADJUSTED (strict → non-strict): rejected by tacos, released by position 0 here.
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 2.9), ("b", 4.0)]),
        "b",
        true,
    );
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 3.0), ("b", 4.0)]),
        "b",
        true,
    );
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 3.1), ("b", 4.0)]),
        "b",
        true,
    );
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 1.9), ("b", 4.0)]),
        "b",
        true,
    );
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 1.9), ("a", 2.5), ("b", 4.0)]),
        "b",
        true,
    );
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 2.0), ("b", 4.0)]),
        "b",
        true,
    );
    // ADJUSTED (strict → non-strict): rejected by tacos, released by position 0 here.
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 2.1), ("b", 4.0)]),
        "b",
        true,
    );
    tacos(
        &f,
        &w(&[("a", 0.0), ("b", 1.0), ("a", 2.0), ("b", 3.0), ("a", 4.0)]),
        "b",
        true,
    );
    // ours: no release at position 0
    tacos(
        &f,
        &w(&[("b", 0.0), ("b", 1.0), ("a", 2.1), ("b", 4.0)]),
        "b",
        false,
    );
    tacos(
        &f,
        &w(&[("b", 0.0), ("b", 1.0), ("a", 2.9), ("b", 4.0)]),
        "b",
        false,
    );
}

/// Satisfiability: the witness exists iff expected, satisfies the formula, and `check_task`
/// reports E0410 exactly for the unsatisfiable ones.
fn sat(f: &Formula, alphabet: &[&str], expected: bool) {
    let tba = lower(f, &props(alphabet), &q(1), &TbaLimits::default()).unwrap();
    let w = witness(&tba);
    assert_eq!(w.is_some(), expected, "satisfiability of {f}");
    if let Some(w) = &w {
        assert!(holds(f, w), "witness of {f} does not satisfy it: {w:?}");
    }
    let diags = check_task(f, &props(alphabet), &q(1), &TbaLimits::default());
    assert_eq!(
        diags.iter().any(|d| d.code == "E0410"),
        !expected,
        "{f}: {diags:?}"
    );
}

#[test]
fn mightyppl_until_sanity_table() {
    // F((p U[1,2] q) && !(p U[1,3] q)): unsatisfiable — a witness for [1,2] is one for [1,3]
    // (the same under non-strict semantics).
    let pq = |lo, hi| until(cl(lo, Some(hi)), p("p"), p("q"));
    sat(&ev(inf(), and(pq(1, 2), not(pq(1, 3)))), &["p", "q"], false);
    // F((p U[1,3] q) && !(p U[1,2] q)): satisfiable (q only at delay 3).
    sat(&ev(inf(), and(pq(1, 3), not(pq(1, 2)))), &["p", "q"], true);
    // F((p U[1,2] q) && !(p U[0,3] q)): unsatisfiable.
    sat(&ev(inf(), and(pq(1, 2), not(pq(0, 3)))), &["p", "q"], false);
    // F((p U[0,3] q) && !(p U[1,2] q)): satisfiable (q now — non-strict: delay 0 counts).
    sat(&ev(inf(), and(pq(0, 3), not(pq(1, 2)))), &["p", "q"], true);
}

#[test]
fn mightyppl_window_examples() {
    // (p1 U[1,2] p2) && G[1,3] !p2: unsatisfiable (a p2 at delay in [1,2] is in [1,3]).
    let f = and(
        until(cl(1, Some(2)), p("p1"), p("p2")),
        alw(cl(1, Some(3)), not(p("p2"))),
    );
    sat(&f, &["p1", "p2"], false);
    // Swapped intervals: satisfiable (p2 at delay 3, p1 before).
    let f = and(
        until(cl(1, Some(3)), p("p1"), p("p2")),
        alw(cl(1, Some(2)), not(p("p2"))),
    );
    sat(&f, &["p1", "p2"], true);
}

#[test]
fn mightyl_readme_formula() {
    // G (p -> F[0,20) q && F(30,inf) r): satisfiable (MightyL README example).
    let f = alw(
        inf(),
        imp(
            p("p"),
            and(
                ev(iv(q(0), true, Some(q(20)), false), p("q")),
                ev(iv(q(30), false, None, false), p("r")),
            ),
        ),
    );
    // With T = 10 (δ = 10) the constants are 2 and 3 ticks: a small automaton.
    let tba = lower(&f, &props(&["p", "q", "r"]), &q(10), &TbaLimits::default()).unwrap();
    let w = witness(&tba).unwrap();
    assert!(holds(&f, &w));
    // p every 10 time units, q with it, r never: violates F(30, inf) r.
    let w = word(&["p q"], &[0], 0, 10);
    assert!(!holds(&f, &w) && !accepts(&tba, &w));
    let w = word(&["p q r"], &[0], 0, 10);
    assert!(holds(&f, &w) && accepts(&tba, &w));
}

#[test]
fn paper_tasks() {
    // The paper's tasks with T = 3: reach red within [15, 27], green within [7.5, 22],
    // grey within [0, 19].
    let red = ev(cl(15, Some(27)), p("red"));
    let tba = lower(&red, &props(&["red"]), &q(3), &TbaLimits::default()).unwrap();
    assert_eq!(tba.delta, q(3));
    // red first at step 5 (time 15) and at step 9 (time 27), then never/always
    for (k, expected) in [(4usize, false), (5, true), (9, true), (10, false)] {
        let mut letters = vec![""; k + 2];
        letters[k] = "red";
        let times: Vec<i128> = (0..=(k as i128 + 1)).map(|i| 3 * i).collect();
        let w = word(&letters, &times, k + 1, 3);
        assert_eq!(holds(&red, &w), expected, "red at step {k}");
        assert_eq!(accepts(&tba, &w), expected, "red at step {k}");
    }
    let green = ev(iv(half(15), true, Some(q(22)), true), p("green"));
    let tba = lower(&green, &props(&["green"]), &q(3), &TbaLimits::default()).unwrap();
    assert_eq!(tba.delta, half(1));
    // multiples of T: green at time 9 is the first in the window (7.5 is not a time stamp)
    let w = word(&["", "", "", "green", ""], &[0, 3, 6, 9, 12], 4, 3);
    assert!(holds(&green, &w) && accepts(&tba, &w));
    let w = word(&["", "", "green", ""], &[0, 3, 6, 9], 3, 3);
    assert!(!holds(&green, &w) && !accepts(&tba, &w));
    let grey = ev(cl(0, Some(19)), p("grey"));
    let tba = lower(&grey, &props(&["grey"]), &q(3), &TbaLimits::default()).unwrap();
    assert_eq!(tba.delta, q(1));
    let w = word(&["", "grey"], &[0, 18], 1, 3);
    assert!(holds(&grey, &w) && accepts(&tba, &w));
    let w = word(&["", "grey"], &[0, 21], 1, 3);
    assert!(!holds(&grey, &w) && !accepts(&tba, &w));
}

#[test]
fn next_and_gaps() {
    // X[2,3] p looks only at the next position and its delay.
    let f = next(cl(2, Some(3)), p("p"));
    let ab = ["p"];
    expect(&f, &ab, q(1), &word(&["", "p"], &[0, 2], 1, 1), true);
    expect(&f, &ab, q(1), &word(&["", "p"], &[0, 4], 1, 1), false);
    expect(
        &f,
        &ab,
        q(1),
        &word(&["", "", "p"], &[0, 1, 2], 2, 1),
        false,
    );
    // !X[2,3] p holds when the next position is too early even if p holds there.
    expect(
        &not(f.clone()),
        &ab,
        q(1),
        &word(&["", "p"], &[0, 1], 1, 1),
        true,
    );
    // X across the lasso wrap: position 0 is the whole cycle, the next one is itself + period.
    expect(
        &alw(inf(), f.clone()),
        &ab,
        q(1),
        &word(&["p"], &[0], 0, 2),
        true,
    );
    expect(&alw(inf(), f), &ab, q(1), &word(&["p"], &[0], 0, 4), false);
}

#[test]
fn always_eventually_with_lower_bound() {
    // G F(1,inf) p with p everywhere and events every tick: every obligation is met two ticks
    // later. (A construction keeping only the youngest pending copy rejects this word.)
    let f = alw(inf(), ev(iv(q(1), false, None, false), p("p")));
    expect(&f, &["p"], q(1), &word(&["p"], &[0], 0, 1), true);
    expect(&f, &["p"], q(1), &word(&["p", ""], &[0, 1], 0, 2), true);
    expect(&f, &["p"], q(1), &word(&["p", ""], &[0, 1], 1, 1), false);
}

#[test]
fn unsatisfiable_tasks_are_errors_with_the_formula_span() {
    let f = and(ev(cl(0, Some(2)), p("p")), alw(cl(0, Some(3)), not(p("p"))));
    let d = check_task(&f, &props(&["p"]), &q(1), &TbaLimits::default());
    assert_eq!(d.len(), 1);
    assert_eq!(d[0].code, "E0410");
    assert_eq!(d[0].primary.as_ref().unwrap().span, f.span);
    // open window (0, 1) with integer time stamps: no position can be in it.
    let f = ev(iv(q(0), false, Some(q(1)), false), p("p"));
    let d = check_task(&f, &props(&["p"]), &q(1), &TbaLimits::default());
    assert!(d.iter().any(|d| d.code == "E0410"));
    // with T = 1/2 it is satisfiable.
    let d = check_task(&f, &props(&["p"]), &half(1), &TbaLimits::default());
    assert!(d.is_empty(), "{d:?}");
}

#[test]
fn limits_are_reported() {
    let f = alw(inf(), imp(p("p"), ev(cl(3, Some(40)), p("q"))));
    let small = TbaLimits {
        max_locations: 10,
        max_formula_size: 200,
    };
    let e = lower(&f, &props(&["p", "q"]), &q(1), &small).unwrap_err();
    assert_eq!(e.code, "E0402");
    let help = e.help.clone().unwrap_or_default();
    assert!(
        help.contains("`max_tba_locations` = 10 locations"),
        "{help}"
    );
    // 42 locations fit in 50, but 16 × 50 candidate edges do not: the help names that cap.
    let fifty = TbaLimits {
        max_locations: 50,
        max_formula_size: 200,
    };
    let e = lower(&f, &props(&["p", "q"]), &q(1), &fifty).unwrap_err();
    assert_eq!(e.code, "E0402");
    let help = e.help.clone().unwrap_or_default();
    assert!(
        help.contains("800 candidate edges (16 × `max_tba_locations` = 50)"),
        "{help}"
    );
    // Raising `max_tba_locations`, as the help says, raises that cap.
    let more = TbaLimits {
        max_locations: 400,
        max_formula_size: 200,
    };
    assert!(lower(&f, &props(&["p", "q"]), &q(1), &more).is_ok());
    let tiny = TbaLimits {
        max_locations: 10,
        max_formula_size: 3,
    };
    let e = lower(&f, &props(&["p", "q"]), &q(1), &tiny).unwrap_err();
    assert_eq!(e.code, "E0401");
    let e = lower(&p("x"), &props(&["p"]), &q(1), &TbaLimits::default()).unwrap_err();
    assert_eq!(e.code, "E0404");
    let f = alw(inf(), imp(p("p"), ev(cl(3, Some(4000)), p("q"))));
    let e = lower(&f, &props(&["p", "q"]), &q(1), &TbaLimits::default()).unwrap_err();
    assert_eq!(e.code, "E0403");
    let d = check_task(&f, &props(&["p", "q"]), &q(1), &TbaLimits::default());
    assert_eq!(d[0].code, "E0403");
}

#[test]
fn every_code_of_the_lowering_has_its_doc() {
    // The codes src/mitl emits (grep "E04\|W04" src/mitl); each needs docs/errors/CODE.md whose
    // first line is `# CODE: title`.
    // every `.rs` file under src/mitl, its directories (`tba/`) included
    let mut dirs = vec![std::path::PathBuf::from(format!(
        "{}/src/mitl",
        env!("CARGO_MANIFEST_DIR")
    ))];
    let mut files = Vec::new();
    while let Some(dir) = dirs.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                files.push(p);
            }
        }
    }
    files.sort();
    assert!(files.len() >= 8, "{files:?}");
    let src: String = files
        .iter()
        .map(|f| std::fs::read_to_string(f).unwrap())
        .collect();
    let mut codes: Vec<String> = Vec::new();
    for (i, _) in src.match_indices('"') {
        let rest = &src[i + 1..];
        if rest.len() > 6
            && (rest.starts_with("E04") || rest.starts_with("W04"))
            && rest.as_bytes()[5] == b'"'
        {
            codes.push(rest[..5].to_string());
        }
    }
    codes.sort();
    codes.dedup();
    assert!(codes.len() >= 8, "{codes:?}");
    for c in codes {
        let path = format!("{}/docs/errors/{c}.md", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|_| panic!("missing {path}"));
        assert!(text.starts_with(&format!("# {c}: ")), "{path}: first line");
    }
}

#[test]
fn tasks_only_satisfiable_off_the_step_grid_warn() {
    use mitlc::mitl::witness_with_step;
    // δ = 0.5 but every run has time stamps 0, 3, 6, 9, ...: none lies in [7.5, 8].
    let f = ev(iv(half(15), true, Some(q(8)), true), p("green"));
    let d = check_task(&f, &props(&["green"]), &q(3), &TbaLimits::default());
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!((d[0].code, d[0].is_error()), ("W0402", false));
    // The paper's green task is reachable on the grid (time 9).
    let f = ev(iv(half(15), true, Some(q(22)), true), p("green"));
    assert!(check_task(&f, &props(&["green"]), &q(3), &TbaLimits::default()).is_empty());
    let tba = lower(&f, &props(&["green"]), &q(3), &TbaLimits::default()).unwrap();
    let w = witness_with_step(&tba, &q(3), 1 << 20).unwrap().unwrap();
    assert!(holds(&f, &w) && accepts(&tba, &w));
    assert!(w.times.windows(2).all(|t| t[1] - t[0] == q(3)), "{w:?}");
    let n = w.len();
    assert_eq!(w.times[w.loop_start] + w.period - w.times[n - 1], q(3));
}
