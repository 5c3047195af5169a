//! The sampled-data closed loop of one agent (Sec. IV-A): with the nominal model and static
//! neighbours it ends in the terminal set, respects every constraint at every integration step,
//! and reproduces the open-loop plan of the first solve.

mod rocp_common;
use mitlc::geometry::Dir;
use mitlc::rocp::closed_loop::End;
use mitlc::rocp::{build, closed_loop, solve, Tightening};
use rocp_common::*;

#[test]
fn closed_loop_with_static_neighbours_reaches_the_terminal_set() {
    let model = paper_model(60.0);
    for (i, dir) in [(0usize, Dir::S), (1, Dir::NE), (2, Dir::NW)] {
        let ag = &model.agents[i];
        let f = paper_coupling(i);
        let nb = model.neighbour_starts(i);
        let p = build(
            &model,
            i,
            ag.start,
            ag.start_cell,
            dir,
            0,
            &nb,
            Tightening::Nominal,
        )
        .expect("build");
        let plan = solve(&p, &f, None);
        let plan = plan.solution().expect("feasible").clone();
        let nb2 = nb.clone();
        let cl = closed_loop(&p, &f, &move |_t| nb2.clone(), 10);
        assert_eq!(cl.end, End::Completed, "{:?}", cl.end);
        assert_eq!(cl.solves.len(), p.m as usize);
        assert_eq!(cl.states.len(), 10 * p.m as usize + 1);
        assert!(
            cl.in_terminal,
            "ends {} from the target (ε = {})",
            cl.terminal_distance, p.eps
        );
        assert!(
            cl.ok(0.0),
            "{:?} {:?} {:?}",
            cl.min_corridor,
            cl.min_connectivity,
            cl.min_input
        );
        // The nominal prediction is exact up to the integration error: the samples of the
        // closed loop follow the first plan.
        for (k, x) in plan.states.iter().enumerate() {
            let y = cl.states[10 * k];
            assert!(
                (x[0] - y[0]).abs() < 1e-4 && (x[1] - y[1]).abs() < 1e-4,
                "sample {k}: {x:?} vs {y:?}"
            );
        }
        for (u, v) in plan.inputs.iter().zip(&cl.inputs) {
            assert!((u[0] - v[0]).abs() < 1e-3 && (u[1] - v[1]).abs() < 1e-3);
        }
    }
}

#[test]
fn closed_loop_absorbs_moving_neighbours() {
    // Agent 3 (linear coupling −2x + x1 + x2) while its neighbours drift slowly: the loop
    // re-solves from the measured state at every sample and still ends in the terminal set.
    let model = paper_model(60.0);
    let ag = &model.agents[2];
    let f = paper_coupling(2);
    let nb = model.neighbour_starts(2);
    let p = build(
        &model,
        2,
        ag.start,
        ag.start_cell,
        Dir::N,
        0,
        &nb,
        Tightening::Nominal,
    )
    .expect("build");
    let nb2 = nb.clone();
    let traj = move |t: f64| {
        nb2.iter()
            .map(|x| [x[0] + 0.1 * t, x[1] - 0.05 * t])
            .collect::<Vec<_>>()
    };
    let cl = closed_loop(&p, &f, &traj, 10);
    assert_eq!(cl.end, End::Completed, "{:?}", cl.end);
    assert!(
        cl.in_terminal,
        "ends {} from the target",
        cl.terminal_distance
    );
    assert!(cl.ok(0.0));
}
