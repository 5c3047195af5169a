//! Search time on the geometric oracle: the paper-like instance (3 coupled agents on
//! [-10, 10]², F-tasks), growth with the workspace size and with the number of agents.
//! `cargo bench --bench search` (release profile); prints a table.

use mitlc::abstraction::{Abstraction, GeometricOracle};
use mitlc::geometry::Hex;
use mitlc::model::Model;
use mitlc::rational::{q, ratio, Q};
use mitlc::search::testing::*;
use mitlc::search::{search, SearchLimits, SearchOutcome, Strategy};
use std::time::Instant;

struct Case {
    name: String,
    model: Model,
    tasks: Vec<TestTask>,
}

fn cluster(c: Hex) -> Vec<Hex> {
    vec![c, Hex::new(c.q + 1, c.r), Hex::new(c.q, c.r + 1)]
}

/// The paper's three agents (starts (0, 5), (-4, -2), (5, -6), T = 3, F[15,27] red,
/// F[7.5,22] green, F[0,19] grey), on `[-s, s]²` with the regions scaled by `s / 10`.
fn paper_like(s: f64, coupled: bool) -> Case {
    let k = s / 10.0;
    let sc =
        |q: i32, r: i32| Hex::new((q as f64 * k).round() as i32, (r as f64 * k).round() as i32);
    let wk = |x: i128| -> Q { q(x) * Q::from_integer((k.round() as i128).max(1)) };
    let tasks = vec![
        TestTask::Eventually(Eventually::new("red", wk(15), Some(wk(27)))),
        TestTask::Eventually(Eventually::new(
            "green",
            ratio(15, 2).unwrap() * wk(1),
            Some(wk(22)),
        )),
        TestTask::Eventually(Eventually::new("grey", q(0), Some(wk(19)))),
    ];
    let nb = |i: usize| -> Vec<usize> {
        if coupled {
            (0..3).filter(|&j| j != i).collect()
        } else {
            vec![]
        }
    };
    let agents = vec![
        AgentSpec::new("agent1", sc(0, 5))
            .prop("red", &cluster(sc(4, 0)))
            .neighbours(&nb(0))
            .task(tasks[0].formula()),
        AgentSpec::new("agent2", sc(-4, -2))
            .prop("green", &cluster(sc(-3, 1)))
            .neighbours(&nb(1))
            .task(tasks[1].formula()),
        AgentSpec::new("agent3", sc(5, -6))
            .prop("grey", &cluster(sc(0, -1)))
            .neighbours(&nb(2))
            .task(tasks[2].formula()),
    ];
    Case {
        name: format!(
            "paper-like {}x{}{}",
            2.0 * s,
            2.0 * s,
            if coupled { "" } else { " uncoupled" }
        ),
        model: model([-s, s], [-s, s], 1.0, q(3), agents),
        tasks,
    }
}

/// `n` agents on [-10, 10]² in groups of `group` coupled agents (a clique per group), each
/// with F[0, 30] to a cell 3..5 steps away.
fn team(n: usize, group: usize) -> Case {
    let mut agents = Vec::new();
    let mut tasks = Vec::new();
    for i in 0..n {
        let g0 = i / group * group;
        let nb: Vec<usize> = (g0..(g0 + group).min(n)).filter(|&j| j != i).collect();
        let start = Hex::new(-5 + (i as i32 % 4) * 3, -3 + (i as i32 / 4) * 3);
        let grid = mitlc::geometry::Grid::new([-10.0, 10.0], [-10.0, 10.0], 1.0);
        let ring: Vec<Hex> = grid
            .within(start, 3 + (i as u32 % 3))
            .into_iter()
            .filter(|c| c.distance(start) == 3 + (i as u32 % 3))
            .collect();
        let goal = ring[(i * 7) % ring.len()];
        let t = TestTask::Eventually(Eventually::new("goal", q(0), Some(q(30))));
        agents.push(
            AgentSpec::new(&format!("a{i}"), start)
                .prop("goal", &[goal])
                .neighbours(&nb)
                .task(t.formula()),
        );
        tasks.push(t);
    }
    Case {
        name: format!("{n} agents, groups of {group}"),
        model: model([-10.0, 10.0], [-10.0, 10.0], 1.0, q(3), agents),
        tasks,
    }
}

fn main() {
    let limits = SearchLimits {
        max_states: 20_000_000,
        max_seconds: 60.0,
        strategy: Strategy::Optimal,
        max_memory: 4 << 30,
        relaxed_first: mitlc::search::RELAXED_FIRST,
    };
    let cases = vec![
        paper_like(10.0, true),
        paper_like(10.0, false),
        paper_like(20.0, true),
        paper_like(40.0, true),
        team(3, 3),
        team(6, 6),
        team(12, 12),
        team(6, 3),
        team(12, 3),
    ];
    println!(
        "| instance | cells | result | prefix/cycle | product states (joint / relaxed) | decided | time |"
    );
    println!("|---|---|---|---|---|---|---|");
    for c in cases {
        let oracle = GeometricOracle {
            grid: &c.model.grid,
        };
        let mut abs = Abstraction::new(&oracle, &c.model.grid);
        let refs: Vec<Option<&TestTask>> = c.tasks.iter().map(Some).collect();
        let t0 = Instant::now();
        let out = search(&c.model, &refs, &mut abs, &limits).expect("valid");
        let dt = t0.elapsed().as_secs_f64();
        let (res, shape, states) = match &out {
            SearchOutcome::Plan(p) => (
                "plan".to_string(),
                p.components
                    .iter()
                    .map(|c| format!("{}/{}", c.prefix, c.cycle))
                    .collect::<Vec<_>>()
                    .join(" "),
                format!(
                    "{} ({} / {})",
                    p.stats.explored, p.stats.joint_states, p.stats.relaxed_states
                ),
            ),
            SearchOutcome::NoPlan { explored, .. } => {
                ("no plan".into(), "-".into(), explored.to_string())
            }
            SearchOutcome::LimitReached { which, explored } => (
                format!("limit ({which:?})"),
                "-".into(),
                explored.to_string(),
            ),
        };
        println!(
            "| {} | {} | {} | {} | {} | {} | {:.3} s |",
            c.name,
            c.model.grid.len(),
            res,
            shape,
            states,
            abs.stats().decided,
            dt
        );
    }
}
