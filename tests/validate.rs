//! The closed-loop validation stage on small specs, with simple controllers whose behaviour is
//! known in closed form.

use mitlc::dynamics::Coupling;
use mitlc::geometry::Hex;
use mitlc::mitl::word::LassoWord;
use mitlc::model::Model;
use mitlc::validate::{validate, CellRun, ControlRequest, Controller, FailureKind, Options};
use std::sync::Mutex;

const SPEC: &str = r#"
workspace { bounds = [-5, 5] x [-5, 5]; hex_side = 1; }
timing { step = 2; sample = 0.5; }
agent a { start = (0, 0); sensing = 4; umax = 5; label p = cells (0, 1); dynamics = u; task = G F[0, 4] p; }
agent b { start = (1.5, 3 * rh); sensing = 4; umax = 5; dynamics = u; task = G F[0, 4] !p2; label p2 = cells (9, 9), (1, 1); }
"#;

fn model(src: &str) -> Model {
    let out = mitlc::check::check(src);
    out.model
        .unwrap_or_else(|| panic!("spec does not check: {:?}", out.diagnostics))
}

struct Zero;
impl Coupling for Zero {
    fn eval(&self, _x: [f64; 2], _n: &[[f64; 2]]) -> [f64; 2] {
        [0.0, 0.0]
    }
    fn jacobian_x(&self, _x: [f64; 2], _n: &[[f64; 2]]) -> [[f64; 2]; 2] {
        [[0.0; 2]; 2]
    }
}

/// Drives straight to the target centre so that it is reached exactly at t_k + T
/// (for ẋ = u: u = (c − x) / (T − z·h)), scaled by `gain`.
struct DeadBeat<'m> {
    model: &'m Model,
    gain: f64,
}
impl Controller for DeadBeat<'_> {
    fn first_input(&self, r: &ControlRequest<'_>) -> Result<[f64; 2], String> {
        let c = self.model.grid.center(r.cell.step(r.dir));
        let t = mitlc::rational::to_f64(&self.model.timing.step);
        let h = t / f64::from(self.model.timing.samples_per_step);
        let left = t - f64::from(r.z) * h;
        Ok([
            self.gain * (c[0] - r.x[0]) / left,
            self.gain * (c[1] - r.x[1]) / left,
        ])
    }
}

fn runs() -> Vec<CellRun> {
    vec![
        CellRun {
            cells: vec![Hex::new(0, 0), Hex::new(0, 1)],
            loop_start: 0,
        },
        CellRun {
            cells: vec![Hex::new(1, 1), Hex::new(1, 0)],
            loop_start: 0,
        },
    ]
}

#[test]
fn a_dead_beat_plan_passes_and_its_words_are_read_off_the_trajectory() {
    let m = model(SPEC);
    let ctrl = DeadBeat {
        model: &m,
        gain: 1.0,
    };
    let seen: Mutex<Vec<(usize, LassoWord)>> = Mutex::new(Vec::new());
    let holds = |i: usize, w: &LassoWord| {
        seen.lock().unwrap().push((i, w.clone()));
        true
    };
    let v = validate(
        &m,
        &[&Zero, &Zero],
        &ctrl,
        &runs(),
        &holds,
        &Options::default(),
    );
    assert!(v.failure.is_none(), "{:?}", v.failure);
    assert!(v.passed());
    // Prefix 0 + two turns of a 2-cycle = 4 transitions, 4 samples × 10 RK4 steps each.
    assert_eq!(v.steps, 4);
    assert_eq!(v.times.len(), 1 + 4 * 4 * 10);
    assert_eq!(v.inputs[0].len(), 16);
    let seen = seen.into_inner().unwrap();
    assert_eq!(seen.len(), 2);
    let (i, w) = &seen[0];
    assert_eq!(*i, 0);
    assert!(w.is_well_formed());
    assert_eq!(w.letters.len(), 2);
    assert!(w.letters[0].is_empty() && w.letters[1].contains("p"));
    assert_eq!(w.period, mitlc::rational::q(4));
    let (_, wb) = &seen[1];
    assert!(wb.letters[0].contains("p2") && wb.letters[1].is_empty());
    // Straight lines at constant speed √3/2 per unit time: ‖u‖/umax = (√3/2)/5.
    let r = v.max_input_ratio.unwrap().value;
    assert!((r - 3f64.sqrt() / 2.0 / 5.0).abs() < 1e-9, "{r}");
    // The corridor's nearest side along the centre line is the side at R/2.
    let mc = v.min_corridor_margin.unwrap().value;
    assert!(mc > 0.49 && mc <= 0.5 + 1e-9, "{mc}");
    assert!(v.max_terminal_ratio.unwrap().value < 1e-6);
}

#[test]
fn a_false_verdict_fails_the_plan() {
    let m = model(SPEC);
    let ctrl = DeadBeat {
        model: &m,
        gain: 1.0,
    };
    let v = validate(
        &m,
        &[&Zero, &Zero],
        &ctrl,
        &runs(),
        &|i, _| i != 1,
        &Options::default(),
    );
    assert!(v.failure.is_none());
    assert_eq!(v.verdicts, vec![Some(true), Some(false)]);
    assert!(!v.passed());
}

#[test]
fn too_much_input_is_caught_with_the_transition_to_block() {
    let m = model(SPEC);
    // Gain 10: ‖u‖ = 10·√3/2 ≈ 8.7 at the first sample, above u_max = 5.
    let ctrl = DeadBeat {
        model: &m,
        gain: 10.0,
    };
    let v = validate(
        &m,
        &[&Zero, &Zero],
        &ctrl,
        &runs(),
        &|_, _| true,
        &Options::default(),
    );
    let f = v.failure.expect("must fail");
    assert_eq!((f.agent, f.step), (0, 0));
    assert!(matches!(f.kind, FailureKind::InputBound { norm, umax } if norm > umax));
    assert_eq!(f.cell, Hex::new(0, 0));
    assert_eq!(f.dir, Some(mitlc::geometry::Dir::N));
    assert_eq!(f.context, vec![Hex::new(1, 1)]);
}

#[test]
fn an_undershooting_controller_ends_in_the_wrong_place() {
    let m = model(SPEC);
    let ctrl = DeadBeat {
        model: &m,
        gain: 0.2,
    };
    let v = validate(
        &m,
        &[&Zero, &Zero],
        &ctrl,
        &runs(),
        &|_, _| true,
        &Options::default(),
    );
    let f = v.failure.expect("must fail");
    assert_eq!(f.step, 0);
    assert!(
        matches!(
            f.kind,
            FailureKind::WrongCell { .. } | FailureKind::Terminal { .. }
        ),
        "{:?}",
        f.kind
    );
}

#[test]
fn connectivity_is_checked_at_every_integration_step() {
    // Sensing radius 3.1; a and b start 3.0 apart and move away from each other.
    let src = SPEC.replace("sensing = 4", "sensing = 3.1");
    let m = model(&src);
    let far = vec![
        CellRun {
            cells: vec![Hex::new(0, 0), Hex::new(0, -1)],
            loop_start: 0,
        },
        CellRun {
            cells: vec![Hex::new(1, 1), Hex::new(1, 2)],
            loop_start: 0,
        },
    ];
    let ctrl = DeadBeat {
        model: &m,
        gain: 1.0,
    };
    let v = validate(
        &m,
        &[&Zero, &Zero],
        &ctrl,
        &far,
        &|_, _| true,
        &Options::default(),
    );
    let f = v.failure.expect("must fail");
    match f.kind {
        FailureKind::Connectivity {
            other,
            distance,
            radius,
        } => {
            assert_eq!(other, 1);
            assert!(distance > radius && radius == 3.1);
        }
        k => panic!("{k:?}"),
    }
    // It fails during the first transition, not only at its end.
    assert!(f.time < 2.0, "{}", f.time);
}

#[test]
fn non_adjacent_plans_are_rejected() {
    let m = model(SPEC);
    let bad = vec![
        CellRun {
            cells: vec![Hex::new(0, 0), Hex::new(0, 2)],
            loop_start: 0,
        },
        CellRun {
            cells: vec![Hex::new(1, 1), Hex::new(1, 0)],
            loop_start: 0,
        },
    ];
    let ctrl = DeadBeat {
        model: &m,
        gain: 1.0,
    };
    let v = validate(
        &m,
        &[&Zero, &Zero],
        &ctrl,
        &bad,
        &|_, _| true,
        &Options::default(),
    );
    assert!(matches!(
        v.failure.map(|f| f.kind),
        Some(FailureKind::NotAdjacent { .. })
    ));
}
