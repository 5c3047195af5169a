//! Differential test of the lowering against the direct evaluator of Definition 4:
//! for random formulas and random lasso words whose time stamps are multiples of δ,
//! `accepts(lower(f), w) == holds(f, w)`; and the emptiness witness satisfies the formula.
//!
//! The normal run checks 1,200 formulas × 10 words = 12,000 cases with small bounds. The
//! ignored test `differential_long` (run with `cargo test --test tba_differential -- --ignored`)
//! checks 10,000 formulas × 20 words with larger bounds (use `--release`).
//! There, formulas whose automaton exceeds a size limit (E0402/E0403) or whose emptiness check
//! exceeds its state budget are skipped and counted; the first must stay under 0.05 %, the
//! second under 1 % (last run, 2026-12-15, ordered copies: 0 and 0 of 10,000, and 200,000
//! agreeing cases, in about 25 s; before ordered copies 37 and 28).

mod tba_util;

use mitlc::mitl::eval::holds;
use mitlc::mitl::formula::Formula;
use mitlc::mitl::word::LassoWord;
use mitlc::mitl::{accepts, lower, lower_syntactic, witness_limited, Tba, TbaLimits};
use mitlc::rational::{q, Q};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::collections::BTreeSet;
use tba_util::gen::*;
use tba_util::*;

/// Word shape: letters (bit masks), gaps in ticks (≥ 1), loop start (as a fraction), and the
/// closing gap.
type Shape = (Vec<(u8, u32)>, usize, u32);

fn word_strategy(max_gap: u32, max_len: usize) -> impl Strategy<Value = Shape> {
    (
        prop::collection::vec((0u8..8, 1..=max_gap), 1..=max_len),
        0usize..100,
        1..=max_gap,
    )
}

fn make_word(shape: &Shape, nprops: usize, delta: Q) -> LassoWord {
    let (pos, ls, close) = shape;
    let n = pos.len();
    let mut letters = Vec::new();
    let mut times = Vec::new();
    let mut t: i128 = 0;
    for (i, (m, gap)) in pos.iter().enumerate() {
        if i > 0 {
            t += *gap as i128;
        }
        letters.push(
            (0..nprops)
                .filter(|k| m & (1 << k) != 0)
                .map(|k| PROPS[k].to_string())
                .collect::<BTreeSet<_>>(),
        );
        times.push(q(t) * delta);
    }
    let loop_start = ls % n;
    let span = times[n - 1] - times[loop_start];
    let period = span + q(*close as i128) * delta;
    LassoWord {
        letters,
        times,
        loop_start,
        period,
    }
}

struct Counts {
    limited: usize,
    no_witness_check: usize,
    syntactic: usize,
    formulas: usize,
    cases: usize,
    accepted: usize,
    witnesses: usize,
}

fn check_one(
    f: &Formula,
    nprops: usize,
    step: Q,
    shapes: &[Shape],
    counts: &mut Counts,
) -> Result<(), TestCaseError> {
    let alphabet = props(&PROPS[..nprops]);
    let trace = std::env::var_os("TBA_TRACE").is_some();
    let t0 = std::time::Instant::now();
    if trace {
        eprintln!("start {f} (step {step})");
    }
    let tba: Tba = match lower(f, &alphabet, &step, &TbaLimits::default()) {
        Ok(t) => t,
        // A size limit is a legitimate outcome for large nested windows; counted, must be rare.
        Err(d) if d.code == "E0402" || d.code == "E0403" => {
            counts.limited += 1;
            return Ok(());
        }
        Err(d) => {
            return Err(TestCaseError::fail(format!(
                "lowering failed for {f}: {}",
                d.message
            )))
        }
    };
    counts.formulas += 1;
    if counts.formulas.is_multiple_of(1000) {
        eprintln!("  {} formulas checked", counts.formulas);
    }
    // The emptiness check explores every run state; formulas whose state space exceeds the
    // budget skip the witness checks (counted, and required to be rare).
    if trace {
        eprintln!(
            "  lowered in {:?}: {} locations, {} clocks",
            t0.elapsed(),
            tba.locations.len(),
            tba.clocks.len()
        );
    }
    let Ok(wit) = witness_limited(&tba, 200_000) else {
        counts.no_witness_check += 1;
        return Ok(());
    };
    if let Some(w) = &wit {
        counts.witnesses += 1;
        prop_assert!(w.is_well_formed(), "witness ill-formed for {f}: {w:?}");
        prop_assert!(holds(f, w), "witness does not satisfy {f}: {w:?}");
        prop_assert!(accepts(&tba, w), "witness not accepted for {f}: {w:?}");
    }
    for s in shapes {
        let w = make_word(s, nprops, tba.delta);
        let h = holds(f, &w);
        let a = accepts(&tba, &w);
        counts.cases += 1;
        counts.accepted += a as usize;
        prop_assert_eq!(a, h, "formula {} (delta {}) word {:?}", f, tba.delta, w);
        if wit.is_none() {
            prop_assert!(!h, "empty automaton but {f} holds on {w:?}");
        }
    }
    // The syntactic construction (the fallback for large state spaces) must agree too; it can
    // be much larger, so it is checked where it fits in a small limit.
    let small = TbaLimits {
        max_locations: 2000,
        max_formula_size: 200,
    };
    if let Ok(syn) = lower_syntactic(f, &alphabet, &step, &small) {
        counts.syntactic += 1;
        for s in shapes {
            let w = make_word(s, nprops, syn.delta);
            prop_assert_eq!(
                accepts(&syn, &w),
                holds(f, &w),
                "syntactic: formula {} word {:?}",
                f,
                w
            );
        }
    }
    Ok(())
}

fn run(cases: u32, max_bound: i128, max_gap: u32, words: usize, seed_name: &str) {
    let mut config = Config::with_cases(cases);
    config.failure_persistence = None;
    let mut runner = TestRunner::new_with_rng(
        config,
        proptest::test_runner::TestRng::from_seed(proptest::test_runner::RngAlgorithm::ChaCha, &{
            let mut s = [0u8; 32];
            for (i, b) in seed_name.bytes().enumerate().take(32) {
                s[i] = b;
            }
            s
        }),
    );
    let counts = std::cell::RefCell::new(Counts {
        limited: 0,
        no_witness_check: 0,
        syntactic: 0,
        formulas: 0,
        cases: 0,
        accepted: 0,
        witnesses: 0,
    });
    let strat = (
        2usize..=3,
        formula_strategy(3, max_bound),
        prop_oneof![Just((1i128, 1i128)), Just((1, 2)), Just((3, 2))],
        1i128..=3,
        prop::collection::vec(word_strategy(max_gap, 12), words),
    );
    let result = runner.run(&strat, |(nprops, fs, (un, ud), step_mult, shapes)| {
        let unit = Q::new(un, ud);
        // Atoms beyond the alphabet are folded onto it.
        let fs = fold(&fs, nprops);
        let f = build(&fs, unit);
        check_one(
            &f,
            nprops,
            unit * q(step_mult),
            &shapes,
            &mut counts.borrow_mut(),
        )
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let counts = counts.into_inner();
    eprintln!(
        "{} formulas, {} cases, {} accepted, {} non-empty, {} also checked syntactically, {} without witness check, {} over a size limit",
        counts.formulas, counts.cases, counts.accepted, counts.witnesses, counts.syntactic, counts.no_witness_check, counts.limited
    );
    assert!(
        counts.syntactic * 10 >= counts.formulas * 8,
        "too few syntactic checks"
    );
    // Formulas stopped at a size limit: under 0.05 %; skipped emptiness checks: under 1 %.
    let all = counts.formulas + counts.limited;
    assert!(
        counts.limited * 2000 < all,
        "{} of {all} formulas over a size limit",
        counts.limited
    );
    assert!(
        counts.no_witness_check * 100 < counts.formulas,
        "{} emptiness checks skipped",
        counts.no_witness_check
    );
    // The generators must exercise both answers.
    assert!(counts.accepted > counts.cases / 20 && counts.accepted < counts.cases * 19 / 20);
    assert!(counts.witnesses > counts.formulas / 10 && counts.witnesses < counts.formulas);
}

/// `G (p -> φ)` with a timed obligation φ under `G` whose window does not start at 0: the
/// ordered copies of two-sided `U` and the blocks of two-sided `R` (`src/mitl/tba/`), with
/// longer, denser words than the general generator so that many copies are pending at once.
fn response_strategy(max_lo: i128, max_len: i128) -> impl Strategy<Value = F> {
    let window = (1..=max_lo, any::<bool>(), 1..=max_len, any::<bool>())
        .prop_map(|(lo, lc, len, hc)| (lo, lc, Some(lo + len), hc));
    let atom = |k: usize| Box::new(F::Atom(k));
    let obligation = (0usize..6, window.clone(), window).prop_map(move |(kind, i, j)| match kind {
        0 => F::Ev(i, atom(1)),
        1 => F::Alw(i, atom(1)),
        2 => F::Until(i, atom(1), atom(2)),
        3 => F::Ev(i, Box::new(F::And(atom(1), Box::new(F::Alw(j, atom(2)))))),
        4 => F::Alw(i, Box::new(F::Imp(atom(1), Box::new(F::Ev(j, atom(2)))))),
        _ => F::And(Box::new(F::Ev(i, atom(1))), Box::new(F::Alw(j, atom(2)))),
    });
    obligation.prop_map(|o| {
        F::Alw(
            (0, true, None, false),
            Box::new(F::Imp(Box::new(F::Atom(0)), Box::new(o))),
        )
    })
}

fn run_response(cases: u32, max_lo: i128, max_len: i128, words: usize, seed_name: &str) {
    let mut config = Config::with_cases(cases);
    config.failure_persistence = None;
    let mut s = [0u8; 32];
    for (i, b) in seed_name.bytes().enumerate().take(32) {
        s[i] = b;
    }
    let mut runner = TestRunner::new_with_rng(
        config,
        proptest::test_runner::TestRng::from_seed(proptest::test_runner::RngAlgorithm::ChaCha, &s),
    );
    let counts = std::cell::RefCell::new(Counts {
        limited: 0,
        no_witness_check: 0,
        syntactic: 0,
        formulas: 0,
        cases: 0,
        accepted: 0,
        witnesses: 0,
    });
    let strat = (
        response_strategy(max_lo, max_len),
        prop_oneof![Just((1i128, 1i128)), Just((1, 2))],
        prop::collection::vec(word_strategy(2, 30), words),
    );
    let result = runner.run(&strat, |(fs, (un, ud), shapes)| {
        let unit = Q::new(un, ud);
        let f = build(&fs, unit);
        check_one(&f, 3, unit, &shapes, &mut counts.borrow_mut())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let c = counts.into_inner();
    eprintln!(
        "{} formulas, {} cases, {} accepted, {} non-empty, {} also checked syntactically, {} without witness check, {} over a size limit",
        c.formulas, c.cases, c.accepted, c.witnesses, c.syntactic, c.no_witness_check, c.limited
    );
    assert_eq!(c.limited, 0, "a response formula stopped at a size limit");
    assert!(c.accepted > c.cases / 20 && c.accepted < c.cases * 19 / 20);
}

#[test]
fn differential_response_under_g() {
    run_response(300, 6, 4, 10, "tba-differential-response");
}

#[test]
#[ignore = "long: 2,000 response formulas x 20 words, windows up to [12, 20]"]
fn differential_response_under_g_long() {
    run_response(2000, 12, 8, 20, "tba-differential-response-long");
}

#[test]
fn differential_small_bounds() {
    run(1200, 3, 3, 10, "tba-differential-small");
}

#[test]
#[ignore = "long: 10,000 formulas x 20 words with bounds up to 5"]
fn differential_long() {
    run(10_000, 5, 4, 20, "tba-differential-long");
}

/// `Tba::simulated_by` is a simulation (docs/search.md § Fine time): for every pair of
/// reachable states `a`, `b` with `b` simulating `a`, both accept alike and have the same
/// class (`sim_class`), and for every delay
/// (1 to saturation + 1 ticks) and letter every successor of `a` is simulated by a successor
/// of `b`. Reachable states up to 1,500 per automaton; the response formulas (ordered copies,
/// blocks) and the general ones.
fn check_simulation(tba: &Tba, nprops: usize) -> Result<usize, TestCaseError> {
    use mitlc::mitl::{TbaState, TimedAutomaton};
    let letters: Vec<u64> = (0..1u64 << nprops).collect();
    let delays: Vec<Q> = (1..=tba.saturation + 1)
        .map(|k| q(k as i128) * tba.delta)
        .collect();
    let succ = |s: &TbaState| -> Vec<Vec<TbaState>> {
        let mut out = Vec::new();
        for d in &delays {
            for &a in &letters {
                out.push(tba.successors(s, d, a));
            }
        }
        out
    };
    let mut seen: BTreeSet<TbaState> = BTreeSet::new();
    let mut queue: Vec<TbaState> = Vec::new();
    for &a in &letters {
        for s in tba.initial(a) {
            if seen.insert(s.clone()) {
                queue.push(s);
            }
        }
    }
    let mut i = 0;
    while i < queue.len() && queue.len() < 1500 {
        for v in succ(&queue[i]) {
            for s in v {
                if seen.insert(s.clone()) {
                    queue.push(s);
                }
            }
        }
        i += 1;
    }
    let mut pairs = 0;
    for a in &queue {
        for b in &queue {
            if a == b || !tba.simulated_by(a, b) {
                continue;
            }
            pairs += 1;
            prop_assert_eq!(tba.accepting(a), tba.accepting(b));
            // related states share their class (the searches compare only within one)
            prop_assert_eq!(tba.sim_class(a), tba.sim_class(b));
            for (sa, sb) in succ(a).iter().zip(succ(b)) {
                for x in sa {
                    prop_assert!(
                        sb.iter().any(|y| tba.simulated_by(x, y)),
                        "{:?} simulates {:?}, but no successor of it simulates {:?}",
                        b,
                        a,
                        x
                    );
                }
            }
        }
    }
    Ok(pairs)
}

#[test]
fn lu_simulation_is_a_simulation() {
    let mut config = Config::with_cases(150);
    config.failure_persistence = None;
    let mut s = [0u8; 32];
    for (i, b) in b"tba-lu-simulation".iter().enumerate() {
        s[i] = *b;
    }
    let mut runner = TestRunner::new_with_rng(
        config,
        proptest::test_runner::TestRng::from_seed(proptest::test_runner::RngAlgorithm::ChaCha, &s),
    );
    let pairs = std::cell::Cell::new(0usize);
    let strat = (
        prop_oneof![
            response_strategy(4, 3),
            formula_strategy(3, 4).prop_map(|f| fold(&f, 3))
        ],
        prop_oneof![Just((1i128, 1i128)), Just((1, 2))],
    );
    let result = runner.run(&strat, |(fs, (un, ud))| {
        let unit = Q::new(un, ud);
        let f = build(&fs, unit);
        let Ok(tba) = lower(&f, &props(&PROPS[..3]), &unit, &TbaLimits::default()) else {
            return Ok(());
        };
        pairs.set(pairs.get() + check_simulation(&tba, 3)?);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    // the relation is not only equality on these automata
    assert!(pairs.get() > 1000, "{} strict pairs", pairs.get());
}
