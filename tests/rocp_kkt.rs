//! `rocp::socp::kkt_residual`, the SCP's convergence test: at a subproblem's solution, judged
//! with the linearization the subproblem was solved with, the residual is the subproblem's own
//! KKT residual (clarabel's accuracy); judged with another linearization, it is not small.
//! A sign or index slip in the gradient, in `Aᵀy` or in the complementarity fails the first
//! half; a residual that ignores the rows fails the second. Also `socp::reweigh_slack_duals`:
//! the penalized variables stay stationary when the slack weight changes.

mod rocp_common;
use mitlc::rocp::scp::cost_of;
use mitlc::rocp::socp::{
    assemble, kkt_residual, reweigh_slack_duals, Data, Layout, Socp, SocpResult,
};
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
        let lay = layout_of(&p, &lins);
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

/// The dual residual of the penalized variables (`w`, `s⁺`, `s⁻`, `σ`: linear cost `lambda`,
/// no quadratic term) at the duals `z`: `λ + Σ_r A_rv z_r`, the largest in absolute value.
fn penalized_residual(lay: &Layout, data: &Data, lambda: f64, z: &[f64]) -> f64 {
    let mut cols: Vec<usize> = (0..lay.n)
        .flat_map(|k| {
            [
                lay.sp(k, 0),
                lay.sp(k, 1),
                lay.sn(k, 0),
                lay.sn(k, 1),
                lay.w(k),
            ]
        })
        .collect();
    if lay.mid {
        cols.extend((0..lay.n).map(|k| lay.sig(k)));
    }
    let mut r = vec![lambda; lay.nvar];
    for &(row, col, v) in &data.trip {
        r[col] += v * z[row];
    }
    cols.iter().fold(0.0f64, |m, &c| m.max(r[c].abs()))
}

#[test]
fn reweighing_the_slack_duals_keeps_the_penalized_variables_stationary_at_a_new_weight() {
    let model = paper_model(60.0);
    let mut checked = 0;
    for (i, dir, p) in start_problems(&model, 0..2) {
        let f = paper_coupling(i);
        let (xs, us) = line(&p, [0.0; 2]);
        let lins = linearize(&p, &f, &xs, &us);
        let lay = layout_of(&p, &lins);
        let delta = (4.0 * p.umax, 10.0);
        let (l1, l2) = (1e2, 8e2);
        let mut socp = Socp::new(l1);
        let data = assemble(&p, &lay, &lins, &us, &xs, delta);
        let groups = data.groups.clone();
        let same = assemble(&p, &lay, &lins, &us, &xs, delta);
        let SocpResult::Solved(_, m) = socp.solve(&p, &lay, data) else {
            continue;
        };
        let at_l1 = penalized_residual(&lay, &same, l1, &m.all);
        assert!(
            at_l1 <= 1e-6 * l1,
            "{i} {dir:?}: solved at λ1, residual {at_l1:e}"
        );
        // Not reweighed, the old duals miss stationarity by the weight's change.
        let stale = penalized_residual(&lay, &same, l2, &m.all);
        assert!(
            stale >= 0.5 * (l2 - l1),
            "{i} {dir:?}: stale residual {stale:e}"
        );
        let mut z = m.all.clone();
        reweigh_slack_duals(&mut z, &groups, l2 - l1);
        let at_l2 = penalized_residual(&lay, &same, l2, &z);
        assert!(
            at_l2 <= 1e-6 * l1,
            "{i} {dir:?}: reweighed at λ2, residual {at_l2:e}"
        );
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} instances");
}
