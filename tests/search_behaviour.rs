//! Behaviour of the search beyond completeness: limits are reported as limits, determinism
//! whatever the thread count, geometry-only infeasibility, blocking after validation, solver
//! failures never reported as infeasibility, independent components, timed words, and a
//! documentation file for every diagnostic code of the search.

use mitlc::abstraction::{
    Abstraction, GeometricOracle, TransitionKey, TransitionOracle, TransitionResult,
};
use mitlc::geometry::{Dir, Hex};
use mitlc::model::Model;
use mitlc::rational::{q, Q};
use mitlc::search::testing::*;
use mitlc::search::{
    plan_word, recheck, search, transition_key, Limit, NoPlanReason, Plan, SearchLimits,
    SearchOutcome, Strategy,
};

fn three(k_window: (i128, i128)) -> (Model, Vec<TestTask>) {
    let h = Hex::new;
    let tasks = vec![
        TestTask::Eventually(Eventually::new("red", q(k_window.0), Some(q(k_window.1)))),
        TestTask::Eventually(Eventually::new("green", q(0), Some(q(6)))),
        TestTask::Recurrence(Recurrence::new("grey", "blue")),
    ];
    let agents = vec![
        AgentSpec::new("a1", h(0, 2))
            .prop("red", &[h(2, -1)])
            .neighbours(&[1, 2])
            .task(tasks[0].formula()),
        AgentSpec::new("a2", h(-2, 0))
            .prop("green", &[h(-2, -1)])
            .neighbours(&[0, 2])
            .task(tasks[1].formula()),
        AgentSpec::new("a3", h(1, -1))
            .prop("grey", &[h(1, -2)])
            .prop("blue", &[h(2, -2)])
            .neighbours(&[0, 1])
            .task(tasks[2].formula()),
    ];
    (model([-4.5, 4.5], [-4.5, 4.5], 1.0, q(3), agents), tasks)
}

fn run(
    model: &Model,
    tasks: &[TestTask],
    abs: &mut Abstraction<'_>,
    limits: SearchLimits,
) -> SearchOutcome {
    let refs: Vec<Option<&TestTask>> = tasks.iter().map(Some).collect();
    search(model, &refs, abs, &limits).unwrap()
}

fn big() -> SearchLimits {
    SearchLimits {
        max_states: 10_000_000,
        max_seconds: 600.0,
        strategy: Strategy::default(),
        max_memory: 4 << 30,
        relaxed_first: mitlc::search::RELAXED_FIRST,
    }
}

fn plan_of(o: SearchOutcome) -> Plan {
    match o {
        SearchOutcome::Plan(p) => p,
        other => panic!("expected a plan: {other:?}"),
    }
}

#[test]
fn same_plan_whatever_the_thread_count() {
    let (m, tasks) = three((6, 12));
    let oracle = ProximityOracle {
        grid: &m.grid,
        k: 4,
    };
    for strategy in [Strategy::Decomposed, Strategy::Optimal] {
        let mut outs = Vec::new();
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let o = pool.install(|| {
                let mut abs = Abstraction::new(&oracle, &m.grid);
                run(&m, &tasks, &mut abs, SearchLimits { strategy, ..big() })
            });
            outs.push(format!("{o:?}"));
        }
        assert!(outs[0].starts_with("Plan("), "{}", outs[0]);
        assert_eq!(outs[0], outs[1], "{strategy:?}");
    }
}

#[test]
fn hitting_the_state_limit_is_a_limit_not_infeasibility() {
    let (m, tasks) = three((6, 12));
    let oracle = GeometricOracle { grid: &m.grid };
    let mut abs = Abstraction::new(&oracle, &m.grid);
    let o = run(
        &m,
        &tasks,
        &mut abs,
        SearchLimits {
            max_states: 50,
            max_seconds: 600.0,
            strategy: Strategy::default(),
            max_memory: 4 << 30,
            relaxed_first: mitlc::search::RELAXED_FIRST,
        },
    );
    match &o {
        SearchOutcome::LimitReached { which, explored } => {
            assert_eq!(*which, Limit::States);
            assert!(*explored > 50);
        }
        other => panic!("{other:?}"),
    }
    let d = o.diagnostic(&m).unwrap();
    assert_eq!(d.code, "E0603");
    // a time budget of zero is hit at the first check
    let mut abs = Abstraction::new(&oracle, &m.grid);
    let o = run(
        &m,
        &tasks,
        &mut abs,
        SearchLimits {
            max_states: 10_000_000,
            max_seconds: 0.0,
            strategy: Strategy::default(),
            max_memory: 4 << 30,
            relaxed_first: mitlc::search::RELAXED_FIRST,
        },
    );
    assert!(matches!(
        o,
        SearchOutcome::LimitReached {
            which: Limit::Seconds,
            ..
        }
    ));
}

#[test]
fn a_window_closing_too_early_is_infeasible_on_the_geometry_alone() {
    // red is 3 steps away (T = 3: time 9), the window closes at 6
    let (m, tasks) = three((0, 6));
    let oracle = GeometricOracle { grid: &m.grid };
    let mut abs = Abstraction::new(&oracle, &m.grid);
    let o = run(&m, &tasks, &mut abs, big());
    match &o {
        SearchOutcome::NoPlan { reason, .. } => {
            assert_eq!(*reason, NoPlanReason::GeometryAlone { agent: 0 })
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(o.diagnostic(&m).unwrap().code, "E0605");
    // no transition was asked: the geometric test comes first
    assert_eq!(abs.stats().decided, 0);
}

#[test]
fn blocked_transitions_are_avoided_by_the_next_search() {
    let (m, tasks) = three((6, 12));
    let oracle = GeometricOracle { grid: &m.grid };
    let mut abs = Abstraction::new(&oracle, &m.grid);
    let first = plan_of(run(&m, &tasks, &mut abs, big()));
    // block agent 0's first transition in its context
    let r = &first.agents[0];
    let dir = Dir::ALL
        .into_iter()
        .find(|d| r.cells[0].step(*d) == r.cells[1])
        .unwrap();
    let key = TransitionKey {
        agent: 0,
        cell: r.cells[0],
        dir,
        context: vec![first.agents[1].cells[0], first.agents[2].cells[0]],
        initial: false,
    };
    assert_eq!(transition_key(&first, &m, 0, 0), Some(key.clone()));
    abs.block(&key, "corridor violated at t = 1.4");
    let second = plan_of(run(&m, &tasks, &mut abs, big()));
    assert_ne!(second.agents[0].cells[1], first.agents[0].cells[1]);
    assert_eq!(second.stats.abstraction.invalidated, 1);
    let enabled = |k: &TransitionKey| abs.get(k).is_some_and(|r| r.enabled);
    let holds = |i: usize, w: &mitlc::mitl::word::LassoWord| tasks[i].holds(w);
    recheck(&second, &m, &enabled, &holds).unwrap();
    // and the first plan no longer passes the re-check
    assert!(recheck(&first, &m, &enabled, &holds).is_err());
}

/// The solver fails on every move into the red cell.
struct FailsOnRed<'g> {
    grid: &'g mitlc::geometry::Grid,
}
impl TransitionOracle for FailsOnRed<'_> {
    fn decide(&self, key: &TransitionKey) -> TransitionResult {
        if key.target() == Hex::new(2, -1) {
            TransitionResult::solver_failure("MaxIterations")
        } else {
            GeometricOracle { grid: self.grid }.decide(key)
        }
    }
}

#[test]
fn solver_failures_are_not_reported_as_infeasibility() {
    let (m, tasks) = three((6, 12));
    let oracle = FailsOnRed { grid: &m.grid };
    let mut abs = Abstraction::new(&oracle, &m.grid);
    let o = run(&m, &tasks, &mut abs, big());
    match &o {
        SearchOutcome::NoPlan {
            reason: NoPlanReason::Exhausted {
                solver_failures, ..
            },
            ..
        } => assert!(*solver_failures > 0),
        other => panic!("{other:?}"),
    }
    let d = o.diagnostic(&m).unwrap();
    assert_eq!(d.code, "E0607");
    assert!(d.message.contains("solver failed"), "{}", d.message);
}

#[test]
fn uncoupled_agents_are_planned_independently() {
    let h = Hex::new;
    let tasks = vec![
        TestTask::Eventually(Eventually::new("p", q(0), Some(q(100)))),
        TestTask::Eventually(Eventually::new("p", q(0), Some(q(100)))),
    ];
    let agents = vec![
        AgentSpec::new("near", h(0, 0)).prop("p", &[h(1, 0)]),
        AgentSpec::new("far", h(-3, 0)).prop("p", &[h(3, 0)]),
    ];
    let m = model([-6.0, 6.0], [-6.0, 6.0], 1.0, q(1), agents);
    let oracle = GeometricOracle { grid: &m.grid };
    let mut abs = Abstraction::new(&oracle, &m.grid);
    let p = plan_of(run(&m, &tasks, &mut abs, big()));
    assert_eq!(p.components.len(), 2);
    assert_eq!((p.components[0].prefix, p.components[1].prefix), (1, 6));
    assert_eq!(p.agents[0].loop_start, 1);
    assert_eq!(p.agents[1].loop_start, 6);
}

#[test]
fn plan_words_are_timed_at_multiples_of_t() {
    let (m, tasks) = three((6, 12));
    let oracle = GeometricOracle { grid: &m.grid };
    let decided = std::cell::Cell::new(0u64);
    let mut abs = Abstraction::new(&oracle, &m.grid).with_progress(|d| decided.set(d));
    let p = plan_of(run(&m, &tasks, &mut abs, big()));
    assert_eq!(decided.get(), p.stats.abstraction.decided);
    for (i, r) in p.agents.iter().enumerate() {
        let w = plan_word(&p, i, &m).unwrap();
        assert!(w.is_well_formed());
        assert_eq!(w.len(), r.cells.len());
        for (mu, t) in w.times.iter().enumerate() {
            assert_eq!(*t, Q::from_integer(mu as i128) * q(3));
        }
        assert_eq!(w.period, Q::from_integer(r.cycle_len() as i128) * q(3));
        assert_eq!(w.loop_start, r.loop_start);
        assert!(tasks[i].holds(&w));
    }
    // the red visit is inside the window [6, 12]
    let w = plan_word(&p, 0, &m).unwrap();
    let red_at: Vec<Q> = (0..w.len())
        .filter(|&k| w.letters[k].contains("red"))
        .map(|k| w.times[k])
        .collect();
    assert!(
        red_at.iter().any(|t| *t >= q(6) && *t <= q(12)),
        "{red_at:?}"
    );
}

#[test]
fn every_search_code_has_its_documentation() {
    let mut codes = std::collections::BTreeSet::new();
    for dir in ["src/search", "src/abstraction", "src/emit"] {
        for e in std::fs::read_dir(dir).unwrap() {
            let text = std::fs::read_to_string(e.unwrap().path()).unwrap();
            let b = text.as_bytes();
            for i in 0..b.len().saturating_sub(5) {
                if &b[i..i + 3] == b"\"E0" && b[i + 1..i + 6].iter().skip(1).all(u8::is_ascii_digit)
                {
                    codes.insert(String::from_utf8(b[i + 1..i + 6].to_vec()).unwrap());
                }
            }
        }
    }
    assert!(codes.len() >= 6, "{codes:?}");
    for c in &codes {
        assert!(
            c.as_str() >= "E0600" && c.as_str() <= "E0649",
            "{c} outside the range"
        );
        let doc = std::fs::read_to_string(format!("docs/errors/{c}.md"))
            .unwrap_or_else(|_| panic!("docs/errors/{c}.md missing"));
        assert!(doc.starts_with(&format!("# {c}: ")), "{c}: bad first line");
    }
}

#[test]
fn paper_like_instance_meets_its_windows() {
    // The paper's agents, starts and tasks on [-10, 10]², T = 3, all mutual neighbours; the
    // regions are placed here (the paper does not give them).
    let h = Hex::new;
    let tasks = vec![
        TestTask::Eventually(Eventually::new("red", q(15), Some(q(27)))),
        TestTask::Eventually(Eventually::new(
            "green",
            mitlc::rational::ratio(15, 2).unwrap(),
            Some(q(22)),
        )),
        TestTask::Eventually(Eventually::new("grey", q(0), Some(q(19)))),
    ];
    let rh = 3f64.sqrt() / 2.0;
    let starts = [[0.0, 10.0 * rh], [-6.0, -8.0 * rh], [7.5, -7.0 * rh]];
    let regions = [
        ("red", vec![h(4, 0), h(5, 0), h(4, 1)]),
        ("green", vec![h(-3, 1), h(-2, 1), h(-3, 2)]),
        ("grey", vec![h(0, -1), h(1, -1), h(0, 0)]),
    ];
    let grid = mitlc::geometry::Grid::new([-10.0, 10.0], [-10.0, 10.0], 1.0);
    let agents = (0..3)
        .map(|i| {
            let nb: Vec<usize> = (0..3).filter(|&j| j != i).collect();
            AgentSpec::new(&format!("agent{}", i + 1), grid.cell_of(starts[i]).unwrap())
                .prop(regions[i].0, &regions[i].1)
                .neighbours(&nb)
                .task(tasks[i].formula())
        })
        .collect();
    let m = model([-10.0, 10.0], [-10.0, 10.0], 1.0, q(3), agents);
    assert_eq!(m.agents[0].start_cell, h(0, 5));
    assert_eq!(m.agents[1].start_cell, h(-4, -2));
    assert_eq!(m.agents[2].start_cell, h(5, -6));
    let oracle = ProximityOracle {
        grid: &m.grid,
        k: 12,
    };
    let mut abs = Abstraction::new(&oracle, &m.grid);
    let p = plan_of(run(&m, &tasks, &mut abs, big()));
    let enabled = |k: &TransitionKey| abs.get(k).is_some_and(|r| r.enabled);
    let holds = |i: usize, w: &mitlc::mitl::word::LassoWord| tasks[i].holds(w);
    recheck(&p, &m, &enabled, &holds).unwrap();
    // red is 4 steps from agent 1's start, but the window opens at 15 = 5·T: the earliest
    // step from which the run can repeat is 5
    let w = plan_word(&p, 0, &m).unwrap();
    assert!((0..w.len())
        .any(|k| w.letters[k].contains("red") && w.times[k] >= q(15) && w.times[k] <= q(27)));
    assert_eq!(p.components[0].prefix, 5);
}

/// Blocks one transition in one context (a coupling constraint of the test: agent 0 may not
/// leave `from` northwards while agent 1 is at `at`); every other move between adjacent
/// cells is enabled.
struct BlocksOne<'g> {
    grid: &'g mitlc::geometry::Grid,
    from: Hex,
    at: Hex,
}
impl TransitionOracle for BlocksOne<'_> {
    fn decide(&self, key: &TransitionKey) -> TransitionResult {
        if key.agent == 0 && key.cell == self.from && key.dir == Dir::N && key.context == [self.at]
        {
            TransitionResult::blocked("connectivity with agent 1")
        } else {
            GeometricOracle { grid: self.grid }.decide(key)
        }
    }
}

#[test]
fn a_binding_coupling_is_resolved_where_the_conflict_is() {
    // Two coupled agents; agent 0 must reach (1, 2), three steps away (N, N, NE or any order),
    // agent 1 must reach (3, 1). Alone, agent 0 starts northwards; in its real context (agent
    // 1 at its start) that first move is blocked, so its run must take another first step.
    let h = Hex::new;
    let tasks = vec![
        TestTask::Eventually(Eventually::new("goal", q(0), Some(q(4)))),
        TestTask::Eventually(Eventually::new("dock", q(0), Some(q(4)))),
    ];
    let agents = vec![
        AgentSpec::new("a", h(0, 0))
            .prop("goal", &[h(1, 2)])
            .neighbours(&[1])
            .task(tasks[0].formula()),
        AgentSpec::new("b", h(3, -1))
            .prop("dock", &[h(3, 1)])
            .neighbours(&[0])
            .task(tasks[1].formula()),
    ];
    let m = model([-6.0, 6.0], [-6.0, 6.0], 1.0, q(1), agents);
    // The per-agent plans: nothing binds.
    let geo = GeometricOracle { grid: &m.grid };
    let mut abs = Abstraction::new(&geo, &m.grid);
    let alone = plan_of(run(&m, &tasks, &mut abs, big()));
    let a0 = &alone.agents[0].cells;
    assert_eq!(
        a0[1],
        h(0, 1),
        "agent 0's own plan starts northwards: {a0:?}"
    );
    // The coupled abstraction blocks that first move in its context.
    let oracle = BlocksOne {
        grid: &m.grid,
        from: h(0, 0),
        at: h(3, -1),
    };
    let mut abs = Abstraction::new(&oracle, &m.grid);
    let coupled = plan_of(run(&m, &tasks, &mut abs, big()));
    // Found by repairing the conflict, not by the exact search.
    assert_eq!(coupled.stats.decomposed, 1);
    assert!(coupled.stats.repairs >= 1, "{:?}", coupled.stats);
    let enabled = |k: &TransitionKey| oracle.decide(k).enabled;
    let holds = |i: usize, w: &mitlc::mitl::word::LassoWord| tasks[i].holds(w);
    recheck(&coupled, &m, &enabled, &holds).unwrap();
    // Agent 1 is untouched; agent 0's run differs from its own plan at the detour only: the
    // same shape, the same cells before the conflict and from the goal on.
    assert_eq!(coupled.agents[1], alone.agents[1]);
    let c0 = &coupled.agents[0].cells;
    assert_eq!(c0.len(), a0.len());
    assert_eq!(coupled.agents[0].loop_start, alone.agents[0].loop_start);
    let differ: Vec<usize> = (0..c0.len()).filter(|&p| c0[p] != a0[p]).collect();
    assert_eq!(c0[0], a0[0]);
    assert_ne!(c0[1], h(0, 1), "the blocked move is not taken");
    let goal = a0.iter().position(|&c| c == h(1, 2)).unwrap();
    assert!(
        differ.iter().all(|&p| (1..goal).contains(&p)),
        "differences {differ:?} outside the detour 1..{goal}: {a0:?} vs {c0:?}"
    );
    assert_eq!(c0[goal], h(1, 2));
}
