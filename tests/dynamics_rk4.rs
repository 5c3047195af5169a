//! The RK4 integrators against exact solutions of linear systems (matrix exponential).

use mitlc::dynamics::build::*;
use mitlc::dynamics::{rk4_single, rk4_single_const, rk4_team, Compiled, Coupling};
use nalgebra::DMatrix;

/// A linear team of three agents, each `A_i x_i + Σ_k B_ik x_{slot k} + c_i`.
struct Team {
    a: Vec<[[f64; 2]; 2]>,
    b: Vec<Vec<[[f64; 2]; 2]>>,
    c: Vec<[f64; 2]>,
    slots: Vec<Vec<usize>>,
    u: Vec<[f64; 2]>,
}

fn team() -> Team {
    Team {
        a: vec![
            [[-2.0, 0.3], [-0.1, -1.5]],
            [[-1.0, 0.0], [0.5, -2.0]],
            [[-2.0, 0.0], [0.0, -2.0]],
        ],
        b: vec![
            vec![[[1.0, 0.0], [0.0, 1.0]], [[0.2, -0.4], [0.1, 0.3]]],
            vec![[[0.5, 0.1], [0.0, 0.5]]],
            vec![[[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]]],
        ],
        c: vec![[0.1, -0.2], [0.0, 0.3], [0.0, 0.0]],
        slots: vec![vec![1, 2], vec![0], vec![0, 1]],
        u: vec![[0.5, 0.0], [-0.3, 0.2], [0.0, 1.0]],
    }
}

/// `z(t)` from the augmented exponential `exp([[𝔸, b], [0, 0]]·t)·[z0; 1]`.
fn exact(t: &Team, z0: &[[f64; 2]], time: f64) -> Vec<[f64; 2]> {
    let n = z0.len();
    let dim = 2 * n + 1;
    let mut m = DMatrix::<f64>::zeros(dim, dim);
    for i in 0..n {
        for r in 0..2 {
            for c in 0..2 {
                m[(2 * i + r, 2 * i + c)] += t.a[i][r][c];
                for (k, &j) in t.slots[i].iter().enumerate() {
                    m[(2 * i + r, 2 * j + c)] += t.b[i][k][r][c];
                }
            }
            m[(2 * i + r, 2 * n)] = t.c[i][r] + t.u[i][r];
        }
    }
    let e = (m * time).exp();
    let mut v = DMatrix::<f64>::zeros(dim, 1);
    for i in 0..n {
        v[(2 * i, 0)] = z0[i][0];
        v[(2 * i + 1, 0)] = z0[i][1];
    }
    v[(2 * n, 0)] = 1.0;
    let z = e * v;
    (0..n).map(|i| [z[(2 * i, 0)], z[(2 * i + 1, 0)]]).collect()
}

fn simulate(t: &Team, z0: &[[f64; 2]], time: f64, steps: usize) -> Vec<[f64; 2]> {
    let comps: Vec<Compiled> = (0..3)
        .map(|i| Compiled::new(&affine(t.a[i], &t.b[i], t.c[i]), t.b[i].len()))
        .collect();
    let refs: Vec<&dyn Coupling> = comps.iter().map(|c| c as &dyn Coupling).collect();
    let mut xs = z0.to_vec();
    let dt = time / steps as f64;
    for _ in 0..steps {
        rk4_team(&refs, &t.slots, &mut xs, &t.u, dt);
    }
    xs
}

fn err(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p[0] - q[0]).abs().max((p[1] - q[1]).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn team_rk4_converges_with_order_four() {
    let t = team();
    let z0 = [[1.0, -2.0], [0.5, 3.0], [-4.0, 1.0]];
    let want = exact(&t, &z0, 1.0);
    let errs: Vec<f64> = [10, 20, 40, 80]
        .iter()
        .map(|&s| err(&simulate(&t, &z0, 1.0, s), &want))
        .collect();
    assert!(errs[3] < 1e-7, "{errs:?}");
    for w in errs.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (3.7..4.4).contains(&order),
            "observed order {order} from {errs:?}"
        );
    }
}

#[test]
fn single_agent_with_moving_neighbour() {
    // ẋ = −2x + a(t) + u with a(t) = (sin t, cos t): exact solution in closed form.
    let c = Compiled::new(&add(mul(cst(-2.0), x()), nbr(0)), 1);
    let u = [0.4, -0.2];
    let x0 = [1.0, -1.0];
    let tf: f64 = 2.0;
    let e2 = (-2.0 * tf).exp();
    let want = [
        e2 * x0[0] + (2.0 * tf.sin() - tf.cos() + e2) / 5.0 + u[0] * (1.0 - e2) / 2.0,
        e2 * x0[1] + (tf.sin() + 2.0 * tf.cos() - 2.0 * e2) / 5.0 + u[1] * (1.0 - e2) / 2.0,
    ];
    let run = |steps: usize| {
        let dt = tf / steps as f64;
        let mut x = x0;
        for s in 0..steps {
            x = rk4_single(&c, x, u, s as f64 * dt, dt, |t, out| {
                out.push([t.sin(), t.cos()])
            });
        }
        err(&[x], &[want])
    };
    let (e1, e2_) = (run(20), run(40));
    assert!(e2_ < 1e-6, "{e2_}");
    let order = (e1 / e2_).log2();
    assert!((3.6..4.5).contains(&order), "order {order}");
}

#[test]
fn constant_neighbours_agree_with_the_team_step() {
    // With the neighbours' own dynamics zero, the team step and the single step coincide.
    let f = paper_coupled();
    let c = Compiled::new(&f, 2);
    let still = Compiled::new(&mul(cst(0.0), x()), 0);
    let refs: [&dyn Coupling; 3] = [&c, &still, &still];
    let slots = vec![vec![1, 2], vec![], vec![]];
    let mut xs = [[0.3, 0.1], [1.0, -1.0], [2.0, 0.5]];
    let us = [[0.2, 0.1], [0.0, 0.0], [0.0, 0.0]];
    let single = rk4_single_const(&c, xs[0], us[0], &[xs[1], xs[2]], 0.05);
    rk4_team(&refs, &slots, &mut xs, &us, 0.05);
    assert_eq!(xs[0], single);
    assert_eq!(xs[1], [1.0, -1.0]);
}

#[test]
fn inconsistent_team_leaves_state_unchanged() {
    let c = Compiled::new(&paper_linear(), 2);
    let refs: [&dyn Coupling; 1] = [&c];
    let mut xs = [[1.0, 2.0]];
    rk4_team(&refs, &[vec![0, 5]], &mut xs, &[[0.0, 0.0]], 0.1);
    assert_eq!(xs, [[1.0, 2.0]]);
}

#[test]
fn the_state_only_rk4_step_equals_the_state_of_the_step_with_sensitivities_to_the_bit() {
    // The SCP's rollouts use `rk4_state` in place of `rk4_step(..).x`: the same answers must
    // come out, to the last bit, for the dynamics of every bundled spec.
    use mitlc::rocp::discretize::{rk4_state, rk4_step};
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("specs");
    let mut checked = 0;
    let mut entries: Vec<_> = std::fs::read_dir(dir).expect("specs").flatten().collect();
    entries.sort_by_key(|e| e.path());
    for e in entries {
        let src = std::fs::read_to_string(e.path()).expect("spec");
        let Some(model) = mitlc::check::check(&src).model else {
            continue;
        };
        for ag in &model.agents {
            let f = Compiled::try_new(&ag.dynamics.coupling, ag.neighbours.len()).expect("tape");
            for i in 0..20 {
                let t = f64::from(i);
                let x = [ag.start[0] + 0.37 * t.sin(), ag.start[1] - 0.21 * t];
                let u = [
                    ag.umax * (0.3 * t).cos() / 2.0,
                    -ag.umax * (0.7 * t).sin() / 3.0,
                ];
                let nbrs: Vec<[f64; 2]> = ag
                    .neighbours
                    .iter()
                    .map(|&j| {
                        let s = model.agents[j].start;
                        [s[0] + 0.1 * t, s[1] - 0.05 * t]
                    })
                    .collect();
                for (h, sub) in [(0.25, 4), (0.125, 3), (0.5, 8)] {
                    let a = rk4_state(&f, &nbrs, x, u, h, sub);
                    let b = rk4_step(&f, &nbrs, x, u, h, sub).x;
                    assert_eq!(
                        a.map(f64::to_bits),
                        b.map(f64::to_bits),
                        "{} at {x:?}, u {u:?}, h {h}: {a:?} vs {b:?}",
                        ag.name
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked >= 600, "only {checked} steps");
}
