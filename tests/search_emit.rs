//! Snapshots of the plan's text, JSON and SVG on a small instance.

use mitlc::abstraction::{Abstraction, GeometricOracle, TransitionOracle};
use mitlc::emit::{self, PlanReport};
use mitlc::geometry::Hex;
use mitlc::model::Model;
use mitlc::rational::q;
use mitlc::search::testing::*;
use mitlc::search::{search, Plan, SearchLimits, SearchOutcome};

fn instance() -> (Model, Vec<TestTask>) {
    let h = Hex::new;
    let tasks = vec![
        TestTask::Eventually(Eventually::new("red", q(6), Some(q(9)))),
        TestTask::Eventually(Eventually::new("green", q(0), Some(q(9)))),
        TestTask::Never(Never::new("grey")),
    ];
    let agents = vec![
        AgentSpec::new("a1", h(0, 1))
            .prop("red", &[h(2, -1), h(2, -2)])
            .neighbours(&[1, 2])
            .task(tasks[0].formula()),
        AgentSpec::new("a2", h(-2, 1))
            .prop("green", &[h(-2, -1)])
            .neighbours(&[0])
            .task(tasks[1].formula()),
        AgentSpec::new("a3", h(1, -2))
            .prop("grey", &[h(0, -1), h(1, -1)])
            .neighbours(&[0])
            .task(tasks[2].formula()),
    ];
    (model([-4.0, 4.0], [-3.5, 3.5], 1.0, q(3), agents), tasks)
}

fn plan(model: &Model, tasks: &[TestTask], oracle: &dyn TransitionOracle) -> Plan {
    let refs: Vec<Option<&TestTask>> = tasks.iter().map(Some).collect();
    let mut abs = Abstraction::new(oracle, &model.grid);
    match search(model, &refs, &mut abs, &SearchLimits::from_model(model)).unwrap() {
        SearchOutcome::Plan(p) => p,
        other => panic!("no plan: {other:?}"),
    }
}

#[test]
fn text_snapshot() {
    let (m, tasks) = instance();
    let p = plan(&m, &tasks, &GeometricOracle { grid: &m.grid });
    insta::assert_snapshot!(emit::text(&m, &p));
}

#[test]
fn coupled_text_snapshot() {
    let (m, tasks) = instance();
    let p = plan(
        &m,
        &tasks,
        &ProximityOracle {
            grid: &m.grid,
            k: 4,
        },
    );
    insta::assert_snapshot!(emit::text(&m, &p));
}

#[test]
fn json_snapshot() {
    let (m, tasks) = instance();
    let p = plan(&m, &tasks, &GeometricOracle { grid: &m.grid });
    let r = PlanReport::new(&m, &p);
    let j = r.to_json();
    let v: serde_json::Value = serde_json::from_str(&j).unwrap();
    assert_eq!(v["schema"], "mitlc-plan/1");
    assert_eq!(v["agents"].as_array().unwrap().len(), 3);
    assert!(v["validation"].is_null());
    // the outcome itself serializes too (tagged)
    let o = serde_json::to_value(SearchOutcome::Plan(p.clone())).unwrap();
    assert_eq!(o["outcome"], "plan");
    assert_eq!(o["step"], "3");
    insta::assert_snapshot!(j);
}

#[test]
fn svg_snapshot() {
    let (m, tasks) = instance();
    let p = plan(&m, &tasks, &GeometricOracle { grid: &m.grid });
    // agent 0 with a given trajectory, the others drawn from their plans
    let traj: Vec<[f64; 2]> = p.agents[0]
        .cells
        .iter()
        .map(|&c| m.grid.center(c))
        .map(|c| [c[0] + 0.1, c[1] - 0.1])
        .collect();
    let s = emit::svg(&m, &p, &[traj, vec![], vec![]]);
    assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
    assert_eq!(s.matches("<polygon").count(), m.grid.len());
    assert_eq!(s.matches("<polyline").count(), 3);
    insta::assert_snapshot!(s);
}
