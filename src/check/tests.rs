use super::*;
use crate::geometry::Hex;
use crate::mitl::formula::FormulaKind;
use crate::model::{DynKind, Ty};

const BASE: &str = "workspace { bounds = [-10, 10] x [-10, 10]; hex_side = 1; }\n\
                    timing { step = 3; sample = 0.25; }\n";

fn codes(src: &str) -> Vec<&'static str> {
    check(src).diagnostics.iter().map(|d| d.code).collect()
}

fn model(src: &str) -> Model {
    let out = check(src);
    match out.model {
        Some(m) => m,
        None => panic!("{:#?}", out.diagnostics),
    }
}

#[test]
fn neighbour_starts_follow_the_neighbour_slots() {
    let m = model(include_str!("../../specs/paper_example.mitlsys"));
    assert_eq!(
        m.neighbour_starts(0),
        [m.agents[1].start, m.agents[2].start]
    );
    assert_eq!(
        m.neighbour_starts(1),
        [m.agents[0].start, m.agents[2].start]
    );
    assert!(m.neighbour_starts(m.agents.len()).is_empty());
}

#[test]
fn paper_example_model() {
    let src = include_str!("../../specs/paper_example.mitlsys");
    let m = model(src);
    assert_eq!(m.agents.len(), 3);
    let cells: Vec<Hex> = m.agents.iter().map(|a| a.start_cell).collect();
    assert_eq!(cells, [Hex::new(0, 5), Hex::new(-4, -2), Hex::new(5, -6)]);
    assert_eq!(m.agents[0].neighbours, [1, 2]);
    assert_eq!(m.agents[1].neighbours, [0, 2]);
    assert_eq!(m.timing.samples_per_step, 24);
    assert_eq!(m.agents[0].controller.terminal.value, 0.4);
    assert_eq!(m.agents[0].controller.backoff.value, 0.15);
    let f = &m.agents[0].dynamics.coupling;
    assert_eq!(f.ty, Ty::Vec2);
    // -2x + a2 + a3 - sin(x - a2)^2: ((((-2 * x) + a2) + a3) - (sin(x - a2))^2)
    let DynKind::Sub(lhs, rhs) = &f.kind else {
        panic!("{f:?}")
    };
    assert!(matches!(rhs.kind, DynKind::Pow(_, 2)));
    let DynKind::Add(_, a3) = &lhs.kind else {
        panic!("{lhs:?}")
    };
    assert_eq!(a3.kind, DynKind::Neighbour(1));
    assert!(m.agents[0].controller.terminal.value < m.grid.rh());
    assert_eq!(
        m.agents[0].controller.q.span,
        Some(m.agents[0].controller.q.span.unwrap())
    );
}

#[test]
fn input_may_come_first_and_drift_may_be_zero() {
    let m = model(&format!(
        "{BASE}agent a {{ start = (0, 0); sensing = 1; umax = 1; dynamics = u + -x; task = true; }}\n\
         agent b {{ start = (5, 0); sensing = 1; umax = 1; dynamics = u; task = true; }}"
    ));
    let DynKind::Neg(x) = &m.agents[0].dynamics.coupling.kind else {
        panic!()
    };
    assert_eq!(x.kind, DynKind::SelfPos);
    let DynKind::Vec(a, b) = &m.agents[1].dynamics.coupling.kind else {
        panic!()
    };
    assert_eq!(
        (a.kind.clone(), b.kind.clone()),
        (DynKind::Const(0.0), DynKind::Const(0.0))
    );
}

#[test]
fn neighbours_use_the_smaller_radius() {
    let src = format!(
        "{BASE}agent a {{ start = (0, 0); sensing = 10; umax = 1; dynamics = u; task = true; }}\n\
         agent b {{ start = (4.5, 2.598076211353316); sensing = 3; umax = 1; dynamics = u; task = true; }}\n\
         agent c {{ start = (-3, 0); sensing = 10; umax = 1; dynamics = a - x + u; task = true; }}"
    );
    let m = model(&src);
    assert_eq!(
        m.agents[0].neighbours,
        [2],
        "b is 5.2 away, beyond b's radius 3"
    );
    assert_eq!(m.agents[2].neighbours, [0]);
    assert!(matches!(
        m.agents[2].dynamics.coupling.kind,
        DynKind::Sub(ref n, _) if n.kind == DynKind::Neighbour(0)
    ));
}

#[test]
fn every_semantic_error_is_reported_in_one_run() {
    let src = "workspace { bounds = [-10, 10] x [-10, 10]; hex_side = 1; }\n\
               timing { step = 3; sample = 0.7; }\n\
               agent a { start = (0, 0); sensing = 0; umax = 1; label p = cells (1, 0); dynamics = x; task = F[3, 1] p; }";
    assert_eq!(codes(src), ["E0304", "E0307", "E0208", "E0320"]);
}

#[test]
fn exact_where_needed_real_elsewhere() {
    let m = model(
        "let t = 10 * 3 / 4;\nworkspace { bounds = [-10, 10] x [-10, 10]; hex_side = 1; }\n\
         timing { step = t; sample = t / 5; }\n\
         agent a { start = (0, 2 * rh); sensing = 1; umax = pi; dynamics = u; task = F[0, t] true; }",
    );
    assert_eq!(m.timing.step, crate::rational::ratio(15, 2).unwrap());
    assert_eq!(m.timing.samples_per_step, 5);
    assert_eq!(m.agents[0].start_cell, Hex::new(0, 1));
    assert!((m.agents[0].umax - std::f64::consts::PI).abs() < 1e-15);
    assert_eq!(
        codes(&BASE.replace("step = 3", "step = 3 * rh / rh")),
        ["E0108", "E0305"]
    );
}

#[test]
fn settings_carry_their_spans_and_defaults() {
    let src = format!(
        "controller {{ R = diag(2, 3); max_iter = 50; }}\nlimits {{ max_states = 10; }}\n{BASE}\
         agent a {{ start = (0, 0); sensing = 1; umax = 1; dynamics = u; task = true; controller {{ R = diag(4, 5); }} }}\n\
         agent b {{ start = (5, 0); sensing = 1; umax = 1; dynamics = u; task = true; }}"
    );
    let m = model(&src);
    let (a, b) = (&m.agents[0].controller, &m.agents[1].controller);
    assert_eq!(a.r.value, [4.0, 5.0]);
    assert_eq!(b.r.value, [2.0, 3.0]);
    let s = b.r.span.expect("span");
    assert_eq!(&src[s.start..s.end], "R = diag(2, 3);");
    assert_eq!(a.solver.max_iter.value, 50);
    assert_eq!(a.q.span, None);
    assert_eq!(a.solver.scp_max_iter.value, 100);
    assert_eq!(m.limits.max_states.value, 10);
    assert_eq!(m.limits.max_cells.value, 1_000_000);
}

#[test]
fn fast_cells_equal_grid_cells_in() {
    use crate::geometry::{Grid, Shape};
    let g = Grid::new([-10.0, 10.0], [-7.0, 9.0], 0.7);
    let shapes = [
        Shape::Box {
            x: [-3.0, 2.5],
            y: [-1.0, 4.0],
        },
        Shape::Box {
            x: [-30.0, 30.0],
            y: [-30.0, 30.0],
        },
        Shape::Disk {
            center: [1.05, 0.606],
            radius: 2.0,
        },
        Shape::Disk {
            center: [9.0, 8.0],
            radius: 3.3,
        },
        Shape::Polygon(vec![[0.0, 0.0], [5.0, 1.0], [2.0, 6.0], [-1.0, 3.0]]),
        Shape::Polygon(vec![[-10.0, -7.0], [10.0, -7.0], [0.0, 9.0]]),
        Shape::Box {
            x: [20.0, 30.0],
            y: [0.0, 1.0],
        },
    ];
    for s in &shapes {
        assert_eq!(regions::cells_near(&g, s), g.cells_in(s), "{s:?}");
    }
}

#[test]
fn summary_reports_delta_per_task() {
    let src = include_str!("../../specs/paper_example.mitlsys");
    let s = Summary::of(&model(src));
    let deltas: Vec<Option<&str>> = s
        .agents
        .iter()
        .map(|a| a.task.as_ref().and_then(|t| t.delta.as_deref()))
        .collect();
    assert_eq!(deltas, [Some("3"), Some("0.5"), Some("1")]);
    assert_eq!(s.workspace.cells, model(src).grid.len());
}

#[test]
fn warnings_do_not_block_the_model() {
    let out = check(
        &(BASE.to_string() + "agent a { start = (0, 0); sensing = 1; umax = 1; dynamics = u; }"),
    );
    assert!(out.model.is_some());
    assert_eq!(
        out.diagnostics.iter().map(|d| d.code).collect::<Vec<_>>(),
        ["W0002"]
    );
}

#[test]
fn negative_exponents_and_unary_minus() {
    let m = model(&format!(
        "let half = 2^-1;\nlet minus_four = -2^2;\n{BASE}\
         agent a {{ start = (0, 0); sensing = minus_four + 5; umax = half; dynamics = u; task = true; }}"
    ));
    assert_eq!(m.agents[0].umax, 0.5);
    assert_eq!(m.agents[0].sensing, 1.0);
}

#[test]
fn huge_exact_values_fall_back_to_reals_without_panicking() {
    // -2^126 / -0.5 would make num-rational negate i128::MIN.
    let src = format!(
        "let a = -85070591730234615865843651857942052864 / -0.5;\nlet b = -(a * 2) - 1;\n\
         let c = 170141183460469231731687303715884105727 * 170141183460469231731687303715884105727;\n\
         let d = 2^126 * -2;\n{BASE}\
         agent p {{ start = (0, 0); sensing = 1; umax = abs(-d) + a + b + c; dynamics = u; task = true; }}"
    );
    let m = model(&src);
    assert!(m.agents[0].umax.is_finite());
    // T exact but with too large an operand: rejected as inexact, not a panic.
    let t = BASE.replace("step = 3", "step = 2^70 * 2^70 / 2^139");
    assert!(codes(&t).contains(&"E0305"));
}

#[test]
fn same_input_same_output() {
    for src in [
        include_str!("../../specs/paper_example.mitlsys"),
        include_str!("../../specs/ball_delivery.mitlsys"),
        include_str!("../../tests/ui/E0118_coupling_not_a_neighbour.mitlsys"),
    ] {
        let (a, b) = (check(src), check(src));
        assert_eq!(a.diagnostics, b.diagnostics);
        assert_eq!(
            a.model.as_ref().map(Summary::of),
            b.model.as_ref().map(Summary::of)
        );
    }
}

const TWO_GOALS: &str = "agent a { start = (0, 0); sensing = 5; umax = 1; label goal = cells (2, 0);\n\
                         dynamics = -x + u; task = F[0, 12] goal; }\n\
                         agent b { start = (3, 0); sensing = 5; umax = 1; label goal = cells (2, -1);\n\
                         dynamics = -x + u; task = TASK; }";

fn two_goals(task: &str) -> String {
    format!("{BASE}{}", TWO_GOALS.replace("TASK", task))
}

#[test]
fn two_agents_may_declare_the_same_local_name() {
    let m = model(&two_goals("G F goal"));
    let cells: Vec<&[Hex]> = m.agents.iter().map(|a| &a.props[0].cells[..]).collect();
    assert_eq!(cells, [&[Hex::new(2, 0)][..], &[Hex::new(2, -1)][..]]);
    assert_eq!(
        m.agents[1].task.as_ref().expect("task").formula.to_string(),
        "G[0, inf) F[0, inf) goal"
    );
}

#[test]
fn a_name_of_another_agent_only_is_e0113_naming_it() {
    let src = format!(
        "{BASE}agent a {{ start = (0, 0); sensing = 5; umax = 1; label home = cells (1, 0);\n\
         dynamics = -x + u; task = F home; }}\n\
         agent b {{ start = (3, 0); sensing = 5; umax = 1; label goal = cells (2, -1);\n\
         dynamics = -x + u; task = F goal && F home; }}"
    );
    let out = check(&src);
    let d: Vec<_> = out.diagnostics.iter().filter(|d| d.is_error()).collect();
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0].code, "E0113");
    assert_eq!(d[0].message, "`home` is declared by agent `a`, not `b`");
}

#[test]
fn a_qualified_name_in_a_task_is_e0114() {
    for (task, msg) in [
        (
            "F b.goal",
            "a task names its propositions unqualified: `b.goal`",
        ),
        (
            "F a.goal",
            "the task of `b` names `a.goal`: a proposition of agent `a`",
        ),
        (
            "F c.goal",
            "the task of `b` names `c.goal`: there is no agent `c`",
        ),
    ] {
        let out = check(&two_goals(task));
        let msgs: Vec<(&str, &str)> = out
            .diagnostics
            .iter()
            .map(|d| (d.code, d.message.as_str()))
            .collect();
        assert_eq!(msgs, [("E0114", msg)], "{task}");
        assert!(out.model.is_none());
    }
}

#[test]
fn a_standalone_formula_refuses_a_qualified_name() {
    let d = crate::check::parse_formula("F a1.goal").expect_err("qualified");
    assert_eq!(d.len(), 1);
    assert_eq!(d[0].code, "E0114");
    assert!(crate::check::parse_formula("F a1_goal").is_ok());
}

// ---- standalone formulas (`parse_formula`) ----------------------------------------------

/// A standalone formula as it prints, or its error codes.
fn show_formula(src: &str) -> String {
    match parse_formula(src) {
        Ok(f) => f.to_string(),
        Err(ds) => format!(
            "error {}",
            ds.iter().map(|d| d.code).collect::<Vec<_>>().join(",")
        ),
    }
}

#[test]
fn precedence_and_associativity() {
    assert_eq!(show_formula("F[0,5] p && q"), "(F[0, 5] p && q)");
    assert_eq!(show_formula("p U q U r"), "(p U[0, inf) (q U[0, inf) r))");
    assert_eq!(show_formula("a -> b -> c"), "(a -> (b -> c))");
    assert_eq!(show_formula("a || b && c"), "(a || (b && c))");
    assert_eq!(show_formula("a && b || c -> d"), "(((a && b) || c) -> d)");
    assert_eq!(show_formula("!p U[1, 2] q"), "(!p U[1, 2] q)");
    assert_eq!(show_formula("G F p"), "G[0, inf) F[0, inf) p");
    assert_eq!(show_formula("X[0, 3) (p)"), "X[0, 3) p");
    assert_eq!(show_formula("F (p || q)"), "F[0, inf) (p || q)");
    assert_eq!(show_formula("true && !false"), "(true && !false)");
}

#[test]
fn unicode_and_word_operators_mean_the_same() {
    assert_eq!(
        show_formula("◇[0, 5] p ∧ ¬q"),
        show_formula("F[0, 5] p && !q")
    );
    assert_eq!(
        show_formula("□ (p → ○ q) ∨ r"),
        show_formula("G (p -> X q) || r")
    );
    assert_eq!(
        show_formula("eventually[0, 5] p until[1, ∞) q"),
        show_formula("F[0, 5] p U[1, inf) q")
    );
    assert_eq!(show_formula("always next p"), show_formula("G X p"));
}

#[test]
fn single_character_and_or_are_aliases() {
    assert_eq!(
        show_formula("F[0, 5] p & !q"),
        show_formula("F[0, 5] p && !q")
    );
    assert_eq!(show_formula("a | b & c"), "(a || (b && c))");
    assert_eq!(
        show_formula("a & b | c -> d"),
        show_formula("a && b || c -> d")
    );
    // Mixed spellings in one formula, and `|` next to a parenthesis.
    assert_eq!(
        show_formula("(a|b)&&(c||d)"),
        show_formula("(a || b) && (c || d)")
    );
    // A missing operand is the same error as with the two-character spelling.
    assert_eq!(show_formula("a &"), show_formula("a &&"));
    assert!(show_formula("a &").starts_with("error"));
    assert_eq!(show_formula("| a"), show_formula("|| a"));
    assert!(show_formula("| a").starts_with("error"));
}

#[test]
fn intervals_are_exact_and_keep_their_brackets() {
    let f = parse_formula("F(0, 7.5] p").expect("parses");
    let FormulaKind::Eventually(i, _) = &f.kind else {
        panic!("{f:?}")
    };
    assert!(!i.lo_closed && i.hi_closed);
    assert_eq!(i.hi, crate::rational::ratio(15, 2));
    assert_eq!(show_formula("F[2 * 3, 10 / 4 * 4] p"), "F[6, 10] p");
    assert_eq!(show_formula("F[1/3, 1] p"), "F[1/3, 1] p");
}

#[test]
fn formula_errors_have_codes_and_spans() {
    assert_eq!(show_formula("F[0,] p"), "error E0001");
    assert_eq!(show_formula("F[5, 3] p"), "error E0320");
    assert_eq!(show_formula("F[0, rh] p"), "error E0101");
    assert_eq!(show_formula("F[0, pi] p"), "error E0305");
    assert_eq!(show_formula("F[2, 2] p"), "error E0321");
    assert_eq!(show_formula("G[0, inf] p"), "error E0323");
    assert_eq!(
        show_formula("F[0, 5] p && F[1, 0] q && G[-1, 2] r"),
        "error E0320,E0322"
    );
    let e = parse_formula("p && ").expect_err("incomplete");
    assert_eq!(e[0].code, "E0005");
    assert!(e[0].message.contains("a formula"), "{}", e[0].message);
}

#[test]
fn spans_point_into_the_text() {
    let src = "p U[0, 5] (q && r)";
    let f = parse_formula(src).expect("parses");
    assert_eq!(f.span, Span::new(0, src.len()));
    let FormulaKind::Until(i, a, b) = &f.kind else {
        panic!()
    };
    assert_eq!(&src[a.span.start..a.span.end], "p");
    assert_eq!(&src[b.span.start..b.span.end], "(q && r)");
    assert_eq!(&src[i.span.start..i.span.end], "[0, 5]");
}
