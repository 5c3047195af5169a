//! Infeasible ROCPs and the binding constraint they report.

mod rocp_common;
use mitlc::dynamics::Coupling;
use mitlc::geometry::{Dir, Grid, Hex, Side};
use mitlc::rocp::{
    build, explain_infeasible, solve, Binding, Evidence, Outcome, Tightened, Tightening,
};
use rocp_common::*;

fn threshold_model(umax: f64) -> mitlc::model::Model {
    model_with(&[[0.0, 0.0]], umax, (1, 4))
}

#[test]
fn zero_drift_feasibility_flips_at_the_analytic_input_threshold() {
    let m0 = threshold_model(1.0);
    let rh = m0.grid.rh();
    let eps = rh / 4.0;
    let d = 3f64.sqrt(); // centre to centre
    let thr = (d - eps) / 3.0;
    for dir in [Dir::N, Dir::SW] {
        // The analytic threshold is for the exact ROCP: no back-off.
        let above = threshold_model(thr * (1.0 + 1e-3));
        let mut p = build(
            &above,
            0,
            [0.0, 0.0],
            Hex::new(0, 0),
            dir,
            0,
            &[],
            Tightening::Nominal,
        )
        .expect("build");
        p.backoff = 0.0;
        assert!(
            solve(&p, &Zero, None).is_feasible(),
            "just above the threshold"
        );
        let below = threshold_model(thr * (1.0 - 1e-3));
        let mut p = build(
            &below,
            0,
            [0.0, 0.0],
            Hex::new(0, 0),
            dir,
            0,
            &[],
            Tightening::Nominal,
        )
        .expect("build");
        p.backoff = 0.0;
        match solve(&p, &Zero, None) {
            Outcome::Infeasible(inf) => {
                assert_eq!(inf.evidence, Evidence::Slack);
                let Binding::InputBound { needed, umax } = inf.binding else {
                    panic!("binding {:?}", inf.binding)
                };
                assert_eq!(umax, p.umax);
                // Bisection gives a bound found feasible within 1e-3 (relative) above the
                // threshold, then rounded up to four significant digits (one unit of the
                // fourth digit more at most); below it only by the feasibility tolerance
                // (1e-6·scale).
                let unit = 10f64.powi(thr.log10().floor() as i32 - 3);
                assert!(
                    needed >= thr * (1.0 - 1e-5) && needed <= thr * (1.0 + 1e-3) + unit,
                    "{needed} vs {thr}"
                );
                let diag = explain_infeasible(&below, 0, &p, &inf);
                assert_eq!(diag.code, "E0540");
                assert_eq!(
                    diag.primary.as_ref().map(|l| l.span),
                    Some(below.agents[0].umax_span)
                );
            }
            o => panic!("just below the threshold: {o:?}"),
        }
    }
}

#[test]
fn connectivity_binds_when_the_neighbour_is_too_far_behind() {
    let g = Grid::new([-10.0, 10.0], [-10.0, 10.0], 1.0);
    let nb = g.center(Hex::new(-6, 0));
    let target = g.center(Hex::new(1, 0));
    let eps = g.rh() / 4.0;
    let need = (target[0] - nb[0]).hypot(target[1] - nb[1]) - eps;
    let start_dist = nb[0].hypot(nb[1]);
    assert!(start_dist < need - 0.1);
    // `need` is for the exact terminal radius; the prediction backs off by 1e-3·R.
    for (r, feasible) in [(need - 0.05, false), (need + 0.05, true)] {
        let mut model = model_with(&[[0.0, 0.0], nb], 60.0, (1, 4));
        model.agents[0].sensing = r;
        model.agents[1].sensing = r;
        let xj = model.neighbour_starts(0);
        let p = build(
            &model,
            0,
            [0.0, 0.0],
            Hex::new(0, 0),
            Dir::NE,
            0,
            &xj,
            Tightening::Nominal,
        )
        .expect("build");
        let o = solve(&p, &Zero, None);
        if feasible {
            let s = o.solution().expect("feasible with the larger radius");
            let last = s.states.last().copied().unwrap_or_default();
            let dist = (last[0] - nb[0]).hypot(last[1] - nb[1]);
            assert!(dist <= r + 1e-6);
            assert!(
                dist > r - 0.2,
                "connectivity is nearly tight: {dist} vs {r}"
            );
        } else {
            let Outcome::Infeasible(inf) = &o else {
                panic!("{o:?}")
            };
            let Binding::Connectivity {
                slot,
                distance,
                radius,
                ..
            } = inf.binding
            else {
                panic!("binding {:?}", inf.binding)
            };
            assert_eq!(slot, 0);
            assert_eq!(
                radius,
                r - p.backoff,
                "effective radius: r minus the back-off"
            );
            assert!(
                distance > radius,
                "the closest trajectory breaks the radius"
            );
            let diag = explain_infeasible(&model, 0, &p, inf);
            assert_eq!(diag.code, "E0542");
            assert_eq!(
                diag.primary.as_ref().map(|l| l.span),
                Some(model.agents[0].sensing_span)
            );
            assert!(diag
                .secondary
                .iter()
                .any(|l| l.span == model.agents[1].start_span));
        }
    }
}

/// A sideways push localized on the boundary between the two cells of a northward transition:
/// f = (c·exp(−(y − y_b)²/σ²), 0).
struct Gust {
    c: f64,
    y_b: f64,
    sigma: f64,
}
impl Coupling for Gust {
    fn eval(&self, x: [f64; 2], _n: &[[f64; 2]]) -> [f64; 2] {
        let s = (x[1] - self.y_b) / self.sigma;
        [self.c * (-s * s).exp(), 0.0]
    }
    fn jacobian_x(&self, x: [f64; 2], _n: &[[f64; 2]]) -> [[f64; 2]; 2] {
        let s = (x[1] - self.y_b) / self.sigma;
        let g = self.c * (-s * s).exp();
        [[0.0, -2.0 * s / self.sigma * g], [0.0, 0.0]]
    }
}

#[test]
fn corridor_binds_under_a_sideways_gust() {
    let model = model_with(&[[0.0, 0.0]], 2.5, (1, 4));
    let gust = Gust {
        c: 4.0,
        y_b: model.grid.rh(),
        sigma: 1.0,
    };
    let p = build(
        &model,
        0,
        [0.0, 0.0],
        Hex::new(0, 0),
        Dir::N,
        0,
        &[],
        Tightening::Nominal,
    )
    .expect("build");
    let o = solve(&p, &gust, None);
    let Outcome::Infeasible(inf) = &o else {
        panic!("{o:?}")
    };
    let Binding::Corridor { side, margin, .. } = inf.binding else {
        panic!("binding {:?}", inf.binding)
    };
    // The gust pushes +x; for a northward corridor that is its right side.
    assert_eq!(side, Side::Right);
    assert!(margin < 0.0);
    let diag = explain_infeasible(&model, 0, &p, inf);
    assert_eq!(diag.code, "E0541");
    // A weak gust is resisted.
    let weak = Gust { c: 1.0, ..gust };
    assert!(solve(&p, &weak, None).is_feasible());
}

#[test]
fn robust_tightening_that_empties_the_terminal_ball_is_reported_with_its_numbers() {
    let model = threshold_model(60.0);
    let eps = model.grid.rh() / 4.0;
    let n = 12;
    let mut rho: Vec<f64> = (0..=n).map(|k| 0.03 * k as f64).collect();
    rho[n] = 3.1;
    let p = build(
        &model,
        0,
        [0.0, 0.0],
        Hex::new(0, 0),
        Dir::N,
        0,
        &[],
        Tightening::Lipschitz {
            rho: rho.clone(),
            rho_c: 0.0,
        },
    )
    .expect("build");
    let Outcome::Infeasible(inf) = solve(&p, &Zero, None) else {
        panic!("not infeasible")
    };
    assert_eq!(inf.evidence, Evidence::EmptySet);
    assert_eq!(
        inf.binding,
        Binding::RobustTightening {
            rho: 3.1,
            at: 3.0,
            margin: eps,
            constraint: Tightened::Terminal
        }
    );
    let d = explain_infeasible(&model, 0, &p, &inf);
    assert_eq!(d.code, "E0544");
    assert!(
        d.message
            .contains("robust tightening ρ(3) = 3.1 exceeds the terminal radius ε = 0.2165"),
        "{}",
        d.message
    );

    // ρ that empties the corridor (its inscribed radius is R/2) at the first sample.
    let mut rho2 = vec![0.0; n + 1];
    rho2[1] = 0.6;
    let p2 = build(
        &model,
        0,
        [0.0, 0.0],
        Hex::new(0, 0),
        Dir::N,
        0,
        &[],
        Tightening::Lipschitz {
            rho: rho2,
            rho_c: 0.0,
        },
    )
    .expect("build");
    let Outcome::Infeasible(inf2) = solve(&p2, &Zero, None) else {
        panic!("not infeasible")
    };
    match inf2.binding {
        Binding::RobustTightening {
            rho,
            at,
            margin,
            constraint: Tightened::Corridor,
        } => {
            assert_eq!(rho, 0.6);
            assert_eq!(at, 0.25);
            assert!((margin - 0.5).abs() < 1e-9);
        }
        b => panic!("{b:?}"),
    }
}

#[test]
fn tightening_that_leaves_too_little_input_is_named_against_the_nominal_problem() {
    // Nominally just reachable; with the terminal ball halved by ρ, not.
    let m0 = threshold_model(1.0);
    let eps = m0.grid.rh() / 4.0;
    let thr = (3f64.sqrt() - eps) / 3.0;
    let model = threshold_model(thr * 1.01);
    let n = 12;
    let mut rho = vec![0.0; n + 1];
    rho[n] = 0.5 * eps;
    let p = build(
        &model,
        0,
        [0.0, 0.0],
        Hex::new(0, 0),
        Dir::N,
        0,
        &[],
        Tightening::Lipschitz { rho, rho_c: 0.0 },
    )
    .expect("build");
    let Outcome::Infeasible(inf) = solve(&p, &Zero, None) else {
        panic!("not infeasible")
    };
    assert_eq!(inf.evidence, Evidence::Slack);
    match &inf.binding {
        Binding::RobustTightening {
            rho,
            margin,
            constraint: Tightened::Terminal,
            ..
        } => {
            assert!((rho - 0.5 * eps).abs() < 1e-12);
            assert!((margin - eps).abs() < 1e-12);
        }
        b => panic!("{b:?}"),
    }
}

#[test]
fn builder_errors_are_diagnostics() {
    let model = paper_model(60.0);
    let xj = model.neighbour_starts(0);
    // (0,5) → N is (0,6), centre y = 10.39 > 10.
    let e = build(
        &model,
        0,
        model.agents[0].start,
        Hex::new(0, 5),
        Dir::N,
        0,
        &xj,
        Tightening::Nominal,
    )
    .expect_err("outside");
    assert_eq!(e.code, "E0531");
    let e = build(
        &model,
        0,
        model.agents[0].start,
        Hex::new(0, 5),
        Dir::S,
        12,
        &xj,
        Tightening::Nominal,
    )
    .expect_err("no horizon");
    assert_eq!(e.code, "E0532");
    let e = build(
        &model,
        7,
        [0.0, 0.0],
        Hex::new(0, 0),
        Dir::S,
        0,
        &[],
        Tightening::Nominal,
    )
    .expect_err("agent");
    assert_eq!(e.code, "E0530");
    let e = build(
        &model,
        0,
        model.agents[0].start,
        Hex::new(0, 5),
        Dir::S,
        0,
        &xj,
        Tightening::Lipschitz {
            rho: vec![0.0; 3],
            rho_c: 0.0,
        },
    )
    .expect_err("rho length");
    assert_eq!(e.code, "E0530");
    let e = build(
        &model,
        0,
        [f64::NAN, 0.0],
        Hex::new(0, 5),
        Dir::S,
        0,
        &xj,
        Tightening::Nominal,
    )
    .expect_err("nan");
    assert_eq!(e.code, "E0530");
}

/// A coupling that returns NaN.
struct Broken;
impl Coupling for Broken {
    fn eval(&self, _x: [f64; 2], _n: &[[f64; 2]]) -> [f64; 2] {
        [f64::NAN, 0.0]
    }
    fn jacobian_x(&self, _x: [f64; 2], _n: &[[f64; 2]]) -> [[f64; 2]; 2] {
        [[f64::NAN, 0.0], [0.0, 0.0]]
    }
}

#[test]
fn solver_failures_and_limits_are_never_infeasibility() {
    let model = paper_model(60.0);
    let ag = &model.agents[0];
    let nb = model.neighbour_starts(0);
    let mut p = build(
        &model,
        0,
        ag.start,
        ag.start_cell,
        Dir::NE,
        0,
        &nb,
        Tightening::Nominal,
    )
    .expect("build");
    match solve(&p, &Broken, None) {
        Outcome::SolverFailure { status, .. } => assert_eq!(status, "NonFiniteDynamics"),
        o => panic!("{o:?}"),
    }
    // One SCP iteration is not enough for the nonlinear coupling: a limit, reported as such.
    // The budget is per SCP run: the second-order run that stalled is followed by one
    // first-order run (docs/rocp.md), and the SOCPs of both are counted.
    p.solver.scp_max_iter = 1;
    match solve(&p, &paper_coupling(0), None) {
        Outcome::SolverFailure { status, iterations } => {
            assert_eq!(status, "ScpMaxIterations");
            assert_eq!(iterations, 2);
        }
        o => panic!("{o:?}"),
    }
    // A malformed instance is refused without a panic.
    p.rho.pop();
    assert!(matches!(
        solve(&p, &Zero, None),
        Outcome::SolverFailure { .. }
    ));
}
