//! `rocp::socp::kkt_residual`, the SCP's convergence test: at a subproblem's solution, judged
//! with the linearization the subproblem was solved with, the residual is the subproblem's own
//! KKT residual (clarabel's accuracy); judged with another linearization, it is not small.
//! A sign or index slip in the gradient, in `Aᵀy` or in the complementarity fails the first
//! half; a residual that ignores the rows fails the second.

mod rocp_common;
use mitlc::rocp::scp::cost_of;
use mitlc::rocp::socp::{active_links, assemble, kkt_residual, Layout, Socp, SocpResult};
use rocp_common::*;

#[test]
fn the_kkt_residual_is_small_exactly_at_the_subproblems_own_linearization() {
    let model = paper_model(60.0);
    let mut checked = 0;
    for (i, dir, p) in start_problems(&model, 0..2) {
        let ag = &model.agents[i];
        let f = paper_coupling(i);
        let (xs, us) = line(&p, [0.0; 2]);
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
    assert!(checked >= 4, "only {checked} instances");
}
