//! `rocp::ipm`, the structured interior-point method of the SCP subproblems, against clarabel
//! on the same subproblems: the paper's agents in every direction from their start cells, at
//! several trust regions and slack weights. The structured method must solve each subproblem
//! itself (not hand it to clarabel), to the same optimum, with multipliers that make its
//! solution a KKT point; a subproblem it cannot solve (an infeasible one) must reach clarabel,
//! which decides it.

mod rocp_common;
use mitlc::geometry::Dir;
use mitlc::rocp::socp::{active_links, assemble, kkt_residual, Layout, Socp, SocpResult};
use mitlc::rocp::{Problem, SocpMethod};
use rocp_common::*;

/// `½ zᵀPz + qᵀz` of the subproblem is not exposed; its cost on the solution is judged
/// through the primal variables instead: the ROCP cost plus the slack penalty.
fn objective(p: &Problem, lay: &Layout, z: &[f64], lambda: f64) -> f64 {
    let us: Vec<[f64; 2]> = (0..lay.n)
        .map(|k| [z[lay.u(k, 0)], z[lay.u(k, 1)]])
        .collect();
    let mut xs = vec![p.x0];
    xs.extend((1..=lay.n).map(|k| [z[lay.x(k, 0)], z[lay.x(k, 1)]]));
    let mut slack = 0.0;
    for k in 0..lay.n {
        for c in 0..2 {
            slack += z[lay.sp(k, c)] + z[lay.sn(k, c)];
        }
        if lay.mid {
            slack += z[lay.sig(k)];
        }
        slack += z[lay.w(k)];
    }
    mitlc::rocp::scp::cost_of(p, &xs, &us) + lambda * slack
}

#[test]
fn the_structured_method_solves_every_subproblem_to_clarabels_optimum() {
    let model = paper_model(60.0);
    let mut checked = 0;
    for (i, dir, mut p) in start_problems(&model, 0..3) {
        let ag = &model.agents[i];
        let f = paper_coupling(i);
        for (u, delta, lambda) in [
            ([0.0, 0.0], (4.0 * p.umax, 10.0), 1e3),
            ([3.0, -2.0], (5.0, 0.2), 10.0),
            ([-1.0, 1.0], (0.5, 0.05), 1e5),
        ] {
            let (xs, us) = line(&p, u);
            let lins = linearize(&p, &f, &xs, &us);
            let lay = layout_of(&p, &lins);
            p.solver.method = SocpMethod::Clarabel;
            let mut reference = Socp::new(lambda);
            let clarabel = reference.solve(&p, &lay, assemble(&p, &lay, &lins, &us, &xs, delta));
            p.solver.method = SocpMethod::Structured;
            let mut socp = Socp::new(lambda);
            let ours = socp.solve(&p, &lay, assemble(&p, &lay, &lins, &us, &xs, delta));
            let (SocpResult::Solved(zc, _), SocpResult::Solved(z, m)) = (clarabel, ours) else {
                // One direction of the paper's instances is infeasible; its subproblem
                // may be too, and then clarabel decides it (the test below).
                continue;
            };
            assert_eq!(
                (socp.counts.structured, socp.counts.clarabel),
                (1, 0),
                "{} {dir:?}: the structured method did not solve the subproblem",
                ag.name
            );
            assert!(socp.counts.ipm_iterations <= 30);
            let (jc, j) = (
                objective(&p, &lay, &zc, lambda),
                objective(&p, &lay, &z, lambda),
            );
            assert!(
                (j - jc).abs() <= 1e-7 * (1.0 + jc.abs()),
                "{} {dir:?}: objective {j} against clarabel's {jc}",
                ag.name
            );
            let same = assemble(&p, &lay, &lins, &us, &xs, delta);
            let (res, compl) = kkt_residual(&p, &lay, &same, &z, &m.all);
            assert!(
                res <= 1e-7 && compl <= 1e-6 * (1.0 + j.abs()),
                "{} {dir:?}: KKT residual {res:e}, complementarity {compl:e}",
                ag.name
            );
            checked += 1;
        }
    }
    assert!(checked >= 12, "only {checked} subproblems");
}

#[test]
fn a_subproblem_the_structured_method_cannot_solve_is_decided_by_clarabel() {
    // Inputs held at 3·u_max by a tight trust region: no input meets ‖u‖ ≤ u_max.
    let model = paper_model(60.0);
    let f = paper_coupling(0);
    let p = Dir::ALL
        .into_iter()
        .find_map(|d| start_problem(&model, 0, d))
        .expect("a direction");
    let (xs, us) = line(&p, [3.0 * p.umax, 0.0]);
    let lins = linearize(&p, &f, &xs, &us);
    let lay = layout_of(&p, &lins);
    let mut socp = Socp::new(1e3);
    let r = socp.solve(&p, &lay, assemble(&p, &lay, &lins, &us, &xs, (1.0, 1.0)));
    assert!(
        matches!(r, SocpResult::PrimalInfeasible),
        "not found infeasible"
    );
    assert_eq!((socp.counts.structured, socp.counts.clarabel), (0, 1));
}

/// `b − A·x` of every row.
fn row_residuals(data: &mitlc::rocp::socp::Data, x: &[f64]) -> Vec<f64> {
    let mut r = data.b.clone();
    for &(i, j, v) in &data.trip {
        r[i] -= v * x[j];
    }
    r
}

#[test]
fn the_carried_point_shifted_by_one_period_meets_each_row_as_it_met_the_next_periods() {
    // A subproblem at sample 0 is solved; the subproblem at sample 1 starts from its predicted
    // x_1 and is linearized along the same guess shifted by one sample, so its period k is the
    // first one's period k + 1. The carried solution shifted into it must leave in every row
    // of period k the residual it left in the same row of period k + 1, and its duals must be
    // those rows' duals: the shift maps variables and rows alike.
    let model = paper_model(60.0);
    let mut checked = 0;
    for (i, dir, p) in start_problems(&model, 0..3) {
        let f = paper_coupling(i);
        let (xs, us) = line(&p, [1.0, -1.0]);
        let lins = linearize(&p, &f, &xs, &us);
        let lay = layout_of(&p, &lins);
        let delta = (5.0, 0.5);
        let data = assemble(&p, &lay, &lins, &us, &xs, delta);
        let mut socp = Socp::new(1e3);
        let SocpResult::Solved(z, m) = socp.solve(&p, &lay, data) else {
            continue;
        };
        let carry = socp.carry(&lay).expect("a structured solution");
        let x1 = [z[lay.x(1, 0)], z[lay.x(1, 1)]];
        let p1 = p.at_sample(1, x1, &p.nbr_pos).expect("sample 1");
        let lay1 = Layout::new(p1.horizon, lay.inner, active_links(&p1));
        assert_eq!(lay1.n + 1, lay.n);
        let data1 = assemble(&p1, &lay1, &lins[1..], &us[1..], &xs[1..], delta);
        let (x, duals) = carry
            .shifted(&lay1, &data1.groups)
            .expect("the layouts correspond");
        assert_eq!((x.len(), duals.len()), (lay1.nvar, data1.nrows));
        let data0 = assemble(&p, &lay, &lins, &us, &xs, delta);
        let (r0, r1) = (row_residuals(&data0, &z), row_residuals(&data1, &x));
        for g in &data1.groups {
            let o = data0
                .groups
                .iter()
                .find(|o| o.block == g.block && o.k == g.k + 1)
                .expect("the next period's rows");
            assert_eq!(o.len, g.len, "{:?} {}", g.block, g.k);
            for j in 0..g.len {
                let (a, b) = (r1[g.start + j], r0[o.start + j]);
                assert!(
                    (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                    "{dir:?} {:?} period {} row {j}: residual {a} against {b}",
                    g.block,
                    g.k
                );
                assert_eq!(duals[g.start + j], m.all[o.start + j]);
            }
        }
        checked += 1;
    }
    assert!(checked >= 12, "only {checked} subproblems");
}
