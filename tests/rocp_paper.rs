//! The paper's example (Sec. V): three agents with f_i = −2x_i + Σ_j x_j − sin²(x_i − x_j)
//! componentwise, at their start cells, neighbours held at the others' starts, u_max = 60.
//! Every direction whose target cell is in W must converge to a verdict (feasible, or
//! infeasible with its binding constraint; never a solver failure); the results are snapshot-tested
//! (cost to 4 significant digits, SCP iterations) so that regressions show.

mod rocp_common;
use mitlc::geometry::Dir;
use mitlc::rocp::report::{binding_text, sig};
use mitlc::rocp::{build, solve, Outcome, Tightening};
use rocp_common::*;
use std::fmt::Write;

#[test]
fn paper_example_converges_in_every_direction() {
    let model = paper_model(60.0);
    let mut table = String::new();
    for (i, ag) in model.agents.iter().enumerate() {
        let f = paper_coupling(i);
        let nb = model.neighbour_starts(i);
        for dir in Dir::ALL {
            if !model.grid.contains(ag.start_cell.step(dir)) {
                let _ = writeln!(
                    table,
                    "{} {} {:<2} target outside W",
                    ag.name,
                    ag.start_cell,
                    dir.name()
                );
                continue;
            }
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
            let o = solve(&p, &f, None);
            match &o {
                Outcome::Feasible(s) => {
                    let last = s.states.last().copied().unwrap_or_default();
                    let e = (last[0] - p.x_des[0]).hypot(last[1] - p.x_des[1]);
                    assert!(e <= p.eps + 1e-6);
                    assert!(s.inputs.iter().all(|u| u[0].hypot(u[1]) <= p.umax + 1e-6));
                    let _ = writeln!(
                        table,
                        "{} {} {:<2} feasible cost {} iterations {} |e_N| {}",
                        ag.name,
                        ag.start_cell,
                        dir.name(),
                        sig(s.cost, 4),
                        s.iterations,
                        sig(e, 3)
                    );
                }
                Outcome::Infeasible(inf) => {
                    let _ = writeln!(
                        table,
                        "{} {} {:<2} infeasible ({:?}) after {} iterations: {}",
                        ag.name,
                        ag.start_cell,
                        dir.name(),
                        inf.evidence,
                        inf.iterations,
                        binding_text(&inf.binding)
                    );
                }
                o => panic!("{} {:?}: {o:?}", ag.name, dir),
            }
        }
    }
    insta::assert_snapshot!(table);
}
