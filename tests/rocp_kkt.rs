//! `rocp::socp::kkt_residual`, the SCP's convergence test: at a subproblem's solution, judged
//! with the linearization the subproblem was solved with, the residual is the subproblem's own
//! KKT residual (clarabel's accuracy); judged with another linearization, it is not small.
//! A sign or index slip in the gradient, in `Aᵀy` or in the complementarity fails the first
//! half; a residual that ignores the rows fails the second.

mod rocp_common;
use mitlc::geometry::Dir;
use mitlc::rocp::discretize::{rk4_step, Lin};
use mitlc::rocp::scp::cost_of;
use mitlc::rocp::socp::{active_links, assemble, kkt_residual, Layout, Socp, SocpResult};
use mitlc::rocp::{build, Problem, Tightening};
use rocp_common::*;

/// The linearization of the paper's dynamics along `(xs, us)`.
fn linearize(p: &Problem, f: &Paper, xs: &[[f64; 2]], us: &[[f64; 2]]) -> Vec<Lin> {
    (0..us.len())
        .map(|k| Lin::of(&rk4_step(f, &p.nbr_pos, xs[k], us[k], p.h, 4), xs[k], us[k]))
        .collect()
}

/// The straight line from x0 to x_des with zero inputs (states x_0..x_N).
fn line(p: &Problem) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let n = p.horizon;
    let xs = (0..=n)
        .map(|k| {
            let s = k as f64 / n as f64;
            [
                p.x0[0] + s * (p.x_des[0] - p.x0[0]),
                p.x0[1] + s * (p.x_des[1] - p.x0[1]),
            ]
        })
        .collect();
    (xs, vec![[0.0; 2]; n])
}

#[test]
fn the_kkt_residual_is_small_exactly_at_the_subproblems_own_linearization() {
    let model = paper_model(60.0);
    let mut checked = 0;
    for i in 0..2 {
        let ag = &model.agents[i];
        let f = paper_coupling(i);
        let nb = nbr_starts(&model, i);
        for dir in Dir::ALL {
            if !model.grid.contains(ag.start_cell.step(dir)) {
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
            let (xs, us) = line(&p);
            let lins = linearize(&p, &f, &xs, &us);
            let lay = Layout::new(p.horizon, lins[0].inner.len(), active_links(&p));
            let delta = (4.0 * p.umax, 10.0);
            let data = assemble(&p, &lay, &lins, &us, &xs, delta);
            let mut socp = Socp::new(1e3);
            // (One direction of the paper's instances is infeasible: its subproblem may be too.)
            let SocpResult::Solved(z, m) = socp.solve(&p, &lay, data) else {
                continue;
            };
            let same = assemble(&p, &lay, &lins, &us, &xs, delta);
            let (res, compl) = kkt_residual(&p, &lay, &same, &z, &m.all);
            let zu: Vec<[f64; 2]> = (0..p.horizon)
                .map(|k| [z[lay.u(k, 0)], z[lay.u(k, 1)]])
                .collect();
            let mut zx = vec![p.x0];
            zx.extend((1..=p.horizon).map(|k| [z[lay.x(k, 0)], z[lay.x(k, 1)]]));
            let compl = compl / (1.0 + cost_of(&p, &zx, &zu));
            assert!(
                res <= 1e-7 && compl <= 1e-7,
                "{} {dir:?}: own linearization, residual {res:e}, complementarity {compl:e}",
                ag.name
            );
            // The linearization at the subproblem's solution differs from the line's (the
            // sine coupling is not affine): the line's multipliers do not make it stationary.
            let moved = assemble(&p, &lay, &linearize(&p, &f, &zx, &zu), &us, &xs, delta);
            let (res, _) = kkt_residual(&p, &lay, &moved, &z, &m.all);
            assert!(
                res > 1e-4,
                "{} {dir:?}: another linearization, residual {res:e}",
                ag.name
            );
            checked += 1;
        }
    }
    assert!(checked >= 4, "only {checked} instances");
}
