//! With inactive constraints the ROCP is a discrete-time LQ problem: compare the SCP solution
//! with a Riccati recursion written here, independently of the solver.

mod rocp_common;
use mitlc::geometry::{Dir, Hex};
use mitlc::rocp::{build, solve, Discretization, Outcome, Tightening};
use nalgebra::{Matrix2, Vector2};
use rocp_common::*;

/// Affine LQ: e_{k+1} = A e_k + B u_k + w, cost Σ (eᵀQe + uᵀRu)h + e_NᵀPe_N.
/// Returns the optimal inputs and the optimal cost.
#[allow(clippy::too_many_arguments)]
fn lq(
    a: Matrix2<f64>,
    b: Matrix2<f64>,
    w: Vector2<f64>,
    q: Matrix2<f64>,
    r: Matrix2<f64>,
    p: Matrix2<f64>,
    h: f64,
    n: usize,
    e0: Vector2<f64>,
) -> (Vec<Vector2<f64>>, f64) {
    let mut s = p;
    let mut sv = Vector2::zeros();
    let mut gains = vec![(Matrix2::zeros(), Vector2::zeros()); n];
    for k in (0..n).rev() {
        let g = r * h + b.transpose() * s * b;
        let gi = g.try_inverse().expect("G invertible");
        let kk = gi * b.transpose() * s * a;
        let kv = gi * b.transpose() * (s * w + sv);
        let s_new = q * h + a.transpose() * s * a - a.transpose() * s * b * kk;
        let sv_new = a.transpose() * (s * w + sv) - a.transpose() * s * b * kv;
        gains[k] = (kk, kv);
        s = s_new;
        sv = sv_new;
    }
    let mut e = e0;
    let mut us = Vec::new();
    let mut cost = 0.0;
    for (kk, kv) in &gains {
        let u = -kk * e - kv;
        cost += (e.transpose() * q * e)[0] * h + (u.transpose() * r * u)[0] * h;
        e = a * e + b * u + w;
        us.push(u);
    }
    cost += (e.transpose() * p * e)[0];
    (us, cost)
}

/// Matrix exponential by a long Taylor series with scaling and squaring (an implementation
/// independent of the one in the crate).
fn expm5(m: [[f64; 5]; 5]) -> [[f64; 5]; 5] {
    let mut a = m;
    let norm: f64 = m.iter().flatten().map(|v| v.abs()).sum();
    let mut sq = 0;
    while norm / 2f64.powi(sq) > 0.1 {
        sq += 1;
    }
    for row in a.iter_mut() {
        for v in row.iter_mut() {
            *v /= 2f64.powi(sq);
        }
    }
    let mul = |x: &[[f64; 5]; 5], y: &[[f64; 5]; 5]| {
        let mut z = [[0.0; 5]; 5];
        for i in 0..5 {
            for j in 0..5 {
                for k in 0..5 {
                    z[i][j] += x[i][k] * y[k][j];
                }
            }
        }
        z
    };
    let mut term = [[0.0; 5]; 5];
    let mut sum = [[0.0; 5]; 5];
    for i in 0..5 {
        term[i][i] = 1.0;
        sum[i][i] = 1.0;
    }
    for k in 1..30 {
        term = mul(&term, &a);
        for row in term.iter_mut() {
            for v in row.iter_mut() {
                *v /= k as f64;
            }
        }
        for i in 0..5 {
            for j in 0..5 {
                sum[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..sq {
        sum = mul(&sum, &sum);
    }
    sum
}

#[test]
fn zero_drift_matches_the_riccati_solution() {
    let mut model = model_with(&[[0.0, 0.0]], 60.0, (1, 4));
    // A terminal weight that makes the unconstrained LQ land well inside ε.
    model.agents[0].controller.p.value = [20.0, 20.0];
    model.agents[0].controller.q.value = [2.0, 1.0];
    model.agents[0].controller.r.value = [0.5, 1.5];
    for dir in Dir::ALL {
        let p = build(
            &model,
            0,
            [0.0, 0.0],
            Hex::new(0, 0),
            dir,
            0,
            &[],
            Tightening::Nominal,
        )
        .expect("build");
        let o = solve(&p, &Zero, None);
        let Outcome::Feasible(s) = &o else {
            panic!("{dir:?}: {o:?}")
        };
        let e0 = Vector2::new(p.x0[0] - p.x_des[0], p.x0[1] - p.x_des[1]);
        let (us, cost) = lq(
            Matrix2::identity(),
            Matrix2::identity() * p.h,
            Vector2::zeros(),
            Matrix2::from_diagonal(&Vector2::new(p.q[0], p.q[1])),
            Matrix2::from_diagonal(&Vector2::new(p.r[0], p.r[1])),
            Matrix2::from_diagonal(&Vector2::new(p.p[0], p.p[1])),
            p.h,
            p.horizon,
            e0,
        );
        // The constraints are inactive for the LQ solution: final error inside ε, inputs
        // far below u_max, path on the segment between the centres (inside the corridor).
        let mut e = e0;
        for u in &us {
            assert!(u.norm() < 0.5 * p.umax);
            e += u * p.h;
            let x = [e[0] + p.x_des[0], e[1] + p.x_des[1]];
            assert!(p.corridor.margin(x).0 > 0.1);
        }
        assert!(e.norm() < 0.5 * p.eps, "LQ lands at {}", e.norm());
        assert_eq!(s.inputs.len(), us.len());
        for (a, b) in s.inputs.iter().zip(&us) {
            assert!(
                (a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6,
                "{a:?} vs {b}"
            );
        }
        assert!(
            (s.cost - cost).abs() < 1e-6 * (1.0 + cost),
            "{} vs {cost}",
            s.cost
        );
        assert_eq!(s.iterations, 1, "f ≡ 0 is affine: one SCP iteration");
    }
}

#[test]
fn linear_coupling_needs_one_iteration_and_matches_the_exact_lq() {
    // Agent at (0,0) with a neighbour at cell (2,0); f = A x + b x_j + c.
    let g = mitlc::geometry::Grid::new([-10.0, 10.0], [-10.0, 10.0], 1.0);
    let nb = g.center(Hex::new(2, 0));
    let mut model = model_with(&[[0.0, 0.0], nb], 60.0, (1, 4));
    model.agents[0].controller.p.value = [100.0, 100.0];
    let a = [[-0.8, 0.3], [-0.2, -0.5]];
    let f = Linear {
        a,
        b: vec![0.25],
        c: [0.1, -0.2],
    };
    let xj = model.neighbour_starts(0);
    for dir in Dir::ALL {
        let mut p = build(
            &model,
            0,
            [0.0, 0.0],
            Hex::new(0, 0),
            dir,
            0,
            &xj,
            Tightening::Nominal,
        )
        .expect("build");
        p.discretization = Discretization::Affine;
        let o = solve(&p, &f, None);
        let Outcome::Feasible(s) = &o else {
            panic!("{dir:?}: {o:?}")
        };
        // Exact discretization of ẋ = A x + (b x_j + c) + u.
        let cst = [0.25 * xj[0][0] + 0.1, 0.25 * xj[0][1] - 0.2];
        let mut gen = [[0.0; 5]; 5];
        for r in 0..2 {
            for c in 0..2 {
                gen[r][c] = a[r][c] * p.h;
            }
            gen[r][2 + r] = p.h;
            gen[r][4] = cst[r] * p.h;
        }
        let e = expm5(gen);
        let ad = Matrix2::new(e[0][0], e[0][1], e[1][0], e[1][1]);
        let bd = Matrix2::new(e[0][2], e[0][3], e[1][2], e[1][3]);
        let dd = Vector2::new(e[0][4], e[1][4]);
        let xd = Vector2::new(p.x_des[0], p.x_des[1]);
        let w = ad * xd + dd - xd;
        let e0 = Vector2::new(p.x0[0], p.x0[1]) - xd;
        let (us, cost) = lq(
            ad,
            bd,
            w,
            Matrix2::identity(),
            Matrix2::identity(),
            Matrix2::identity() * 100.0,
            p.h,
            p.horizon,
            e0,
        );
        let mut ee = e0;
        for u in &us {
            ee = ad * ee + bd * u + w;
            let x = [ee[0] + xd[0], ee[1] + xd[1]];
            assert!(p.corridor.margin(x).0 > 0.05, "LQ path leaves the corridor");
        }
        assert!(ee.norm() < 0.5 * p.eps, "LQ lands at {}", ee.norm());
        assert_eq!(s.iterations, 1);
        for (a, b) in s.inputs.iter().zip(&us) {
            assert!(
                (a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6,
                "{a:?} vs {b}"
            );
        }
        assert!((s.cost - cost).abs() < 1e-6 * (1.0 + cost));
        // RK4 (the default) converges in one iteration too and agrees to its accuracy.
        p.discretization = Discretization::Rk4 { substeps: 8 };
        let o = solve(&p, &f, None);
        let Outcome::Feasible(s4) = &o else {
            panic!("{dir:?} rk4: {o:?}")
        };
        assert_eq!(s4.iterations, 1);
        for (a, b) in s4.inputs.iter().zip(&us) {
            assert!((a[0] - b[0]).abs() < 1e-4 && (a[1] - b[1]).abs() < 1e-4);
        }
    }
}
