//! Snapshots of the text and DOT forms of the automata of small formulas, one or more per
//! operator, plus one JSON and one UPPAAL export. (The specs' tasks are added at merge, when
//! the parser exists.)

mod tba_util;

use mitlc::mitl::formula::Formula;
use mitlc::mitl::{export, lower, TbaLimits};
use mitlc::rational::{q, Q};
use tba_util::*;

fn cases() -> Vec<(&'static str, Formula, Vec<&'static str>, Q)> {
    let pq = vec!["p", "q"];
    let p1 = vec!["p"];
    vec![
        ("prop", p("p"), p1.clone(), q(1)),
        ("not_prop", not(p("p")), p1.clone(), q(1)),
        ("true", tt(), p1.clone(), q(1)),
        ("false", ff(), p1.clone(), q(1)),
        ("and", and(p("p"), p("q")), pq.clone(), q(1)),
        ("or_not", or(p("p"), not(p("q"))), pq.clone(), q(1)),
        ("implies", imp(p("p"), p("q")), pq.clone(), q(1)),
        (
            "next_bounded",
            next(cl(1, Some(2)), p("p")),
            p1.clone(),
            q(1),
        ),
        (
            "not_next_bounded",
            not(next(cl(1, Some(2)), p("p"))),
            p1.clone(),
            q(1),
        ),
        ("next_unbounded", next(inf(), p("p")), p1.clone(), q(1)),
        (
            "eventually_0_5",
            ev(cl(0, Some(5)), p("p")),
            p1.clone(),
            q(1),
        ),
        (
            "eventually_2_4",
            ev(cl(2, Some(4)), p("p")),
            p1.clone(),
            q(1),
        ),
        (
            "eventually_open_1_inf",
            ev(iv(q(1), false, None, false), p("p")),
            p1.clone(),
            q(1),
        ),
        ("eventually_unbounded", ev(inf(), p("p")), p1.clone(), q(1)),
        ("always_0_3", alw(cl(0, Some(3)), p("p")), p1.clone(), q(1)),
        ("always_2_4", alw(cl(2, Some(4)), p("p")), p1.clone(), q(1)),
        ("always_1_inf", alw(cl(1, None), p("p")), p1.clone(), q(1)),
        ("always_unbounded", alw(inf(), p("p")), p1.clone(), q(1)),
        (
            "until_0_3",
            until(cl(0, Some(3)), p("p"), p("q")),
            pq.clone(),
            q(1),
        ),
        (
            "until_1_3",
            until(cl(1, Some(3)), p("p"), p("q")),
            pq.clone(),
            q(1),
        ),
        (
            "until_unbounded",
            until(inf(), p("p"), p("q")),
            pq.clone(),
            q(1),
        ),
        (
            "release_1_2",
            not(until(cl(1, Some(2)), p("p"), p("q"))),
            pq.clone(),
            q(1),
        ),
        (
            "response_1_3",
            alw(inf(), imp(p("p"), ev(cl(1, Some(3)), p("q")))),
            pq.clone(),
            q(1),
        ),
        (
            "always_eventually",
            alw(inf(), ev(inf(), p("p"))),
            p1.clone(),
            q(1),
        ),
        (
            "always_eventually_after_1",
            alw(inf(), ev(iv(q(1), false, None, false), p("p"))),
            p1.clone(),
            q(1),
        ),
        (
            "paper_red",
            ev(cl(15, Some(27)), p("red")),
            vec!["red"],
            q(3),
        ),
        (
            "paper_green",
            ev(iv(half(15), true, Some(q(22)), true), p("green")),
            vec!["green"],
            q(3),
        ),
        (
            "paper_grey",
            ev(cl(0, Some(19)), p("grey")),
            vec!["grey"],
            q(3),
        ),
    ]
}

#[test]
fn text_and_dot() {
    for (name, f, alphabet, step) in cases() {
        let tba = lower(&f, &props(&alphabet), &step, &TbaLimits::default()).unwrap();
        insta::assert_snapshot!(format!("{name}_text"), export::text(&tba), &f.to_string());
        insta::assert_snapshot!(format!("{name}_dot"), export::dot(&tba), &f.to_string());
    }
}

#[test]
fn json_and_uppaal() {
    let f = until(cl(1, Some(3)), p("p"), p("q"));
    let tba = lower(&f, &props(&["p", "q"]), &q(1), &TbaLimits::default()).unwrap();
    let j = export::json(&tba);
    // valid JSON with the documented top-level fields
    let v: serde_json::Value = serde_json::from_str(&j).unwrap();
    for k in [
        "format",
        "delta",
        "props",
        "clocks",
        "acceptance_sets",
        "locations",
        "edges",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    insta::assert_snapshot!("until_1_3_json", j);
    insta::assert_snapshot!("until_1_3_uppaal", export::uppaal(&tba));
}

#[test]
fn outputs_are_deterministic() {
    for (_, f, alphabet, step) in cases() {
        let a = lower(&f, &props(&alphabet), &step, &TbaLimits::default()).unwrap();
        let b = lower(&f, &props(&alphabet), &step, &TbaLimits::default()).unwrap();
        assert_eq!(export::text(&a), export::text(&b));
        assert_eq!(export::json(&a), export::json(&b));
    }
}
