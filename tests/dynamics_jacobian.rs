//! Forward-mode Jacobians of compiled couplings against central finite differences.

use mitlc::dynamics::build::*;
use mitlc::dynamics::{Compiled, Coupling};
use mitlc::model::DynExpr;

/// SplitMix64: a small deterministic generator.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn point(&mut self, lo: f64, hi: f64) -> [f64; 2] {
        [self.range(lo, hi), self.range(lo, hi)]
    }
}

/// The family: (name, expression, neighbours, coordinate range where it is smooth).
fn family() -> Vec<(&'static str, DynExpr, usize, [f64; 2])> {
    let d = || sub(nbr(0), x());
    vec![
        ("paper coupled", paper_coupled(), 2, [-10.0, 10.0]),
        ("paper linear", paper_linear(), 2, [-10.0, 10.0]),
        ("consensus", consensus(&[0, 1, 2], 0.7), 3, [-5.0, 5.0]),
        (
            "five neighbours (two AD passes)",
            add(consensus(&[0, 1, 2, 3, 4], 0.3), mul(sin(nbr(4)), nbr(3))),
            5,
            [-5.0, 5.0],
        ),
        (
            "connectivity norm^2 weight",
            mul(pow(norm(d()), 2), d()),
            1,
            [-3.0, 3.0],
        ),
        (
            "potential 1/(r^2 - |d|^2)",
            div(d(), sub(cst(400.0), dot(d(), d()))),
            1,
            [-5.0, 5.0],
        ),
        (
            "tanh saturation",
            mul(cst(2.0), tanh(sub(nbr(0), x()))),
            1,
            [-4.0, 4.0],
        ),
        (
            "exp/log safe",
            add(
                log(add(cvec(1.0, 1.0), pow(x(), 2))),
                mul(exp(mul(cst(-0.1), dot(x(), nbr(0)))), nbr(0)),
            ),
            1,
            [-3.0, 3.0],
        ),
        (
            "components and literal",
            vec2(
                mul(comp(x(), 1), cos(comp(nbr(0), 0))),
                sub(
                    sqrt(add(cst(2.0), pow(comp(x(), 0), 2))),
                    pow(comp(nbr(0), 1), 3),
                ),
            ),
            1,
            [-2.0, 2.0],
        ),
        (
            "division and negative power",
            add(
                div(x(), add(cst(3.0), pow(norm(nbr(0)), 2))),
                pow(add(cvec(5.0, 6.0), x()), -2),
            ),
            1,
            [-1.0, 1.0],
        ),
        (
            "tan on a safe range",
            tan(mul(cst(0.1), sub(x(), nbr(1)))),
            2,
            [-5.0, 5.0],
        ),
        (
            "abs away from the kink",
            mul(abs(add(cvec(10.0, -10.0), x())), nbr(0)),
            1,
            [-5.0, 5.0],
        ),
    ]
}

fn fd_jac(c: &Compiled, x: [f64; 2], nbrs: &[[f64; 2]], input: usize) -> [[f64; 2]; 2] {
    let mut j = [[0.0; 2]; 2];
    for col in 0..2 {
        let h_at = |s: f64| {
            let (mut xx, mut nn) = (x, nbrs.to_vec());
            let v = if input == 0 {
                &mut xx[col]
            } else {
                &mut nn[input - 1][col]
            };
            let h = 1e-5 * (1.0 + v.abs());
            *v += s * h;
            (c.eval(xx, &nn), h)
        };
        let ((fp, h), (fm, _)) = (h_at(1.0), h_at(-1.0));
        for r in 0..2 {
            j[r][col] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    j
}

fn close(a: [[f64; 2]; 2], b: [[f64; 2]; 2], scale: f64) -> bool {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .all(|(p, q)| (p - q).abs() <= 1e-6 * (scale + p.abs().max(q.abs())))
}

#[test]
fn jacobians_match_central_differences() {
    let mut rng = Rng(7);
    for (name, e, n, [lo, hi]) in family() {
        let c = Compiled::new(&e, n);
        assert!(c.error().is_none(), "{name}: {:?}", c.error());
        for _ in 0..40 {
            let x = rng.point(lo, hi);
            let nbrs: Vec<[f64; 2]> = (0..n).map(|_| rng.point(lo, hi)).collect();
            let (f, jx, jn) = c.eval_with_jacobians(x, &nbrs);
            assert_eq!(f, c.eval(x, &nbrs), "{name}: value of the dual pass");
            assert_eq!(jx, c.jacobian_x(x, &nbrs), "{name}");
            assert_eq!(
                c.eval_jacobian_x(x, &nbrs),
                (f, jx),
                "{name}: value and Jacobian of one pass"
            );
            assert_eq!(jn, c.jacobian_nbr(x, &nbrs), "{name}");
            assert_eq!(jn.len(), n);
            let scale = 1.0 + f[0].abs().max(f[1].abs());
            let fx = fd_jac(&c, x, &nbrs, 0);
            assert!(
                close(jx, fx, scale),
                "{name} at {x:?} {nbrs:?}: ad {jx:?} fd {fx:?}"
            );
            for (k, j) in jn.iter().enumerate() {
                let fk = fd_jac(&c, x, &nbrs, k + 1);
                assert!(close(*j, fk, scale), "{name} slot {k}: ad {j:?} fd {fk:?}");
            }
        }
    }
}

#[test]
fn coupling_trait_agrees() {
    let e = paper_coupled();
    let c = Compiled::new(&e, 2);
    let dynamic: &dyn Coupling = &c;
    let (x, nb) = ([0.3, -1.2], [[1.0, 2.0], [-0.5, 0.25]]);
    assert_eq!(dynamic.eval(x, &nb), c.eval(x, &nb));
    assert_eq!(dynamic.jacobian_x(x, &nb), c.jacobian_x(x, &nb));
    assert_eq!(
        dynamic.eval_jacobian_x(x, &nb),
        (c.eval(x, &nb), c.jacobian_x(x, &nb))
    );
}

#[test]
fn paper_dynamics_closed_form() {
    // f = −2x + a + b − sin(x − a)², ∂f/∂x = −2I − diag(sin 2(x − a)), ∂f/∂a = I + diag(sin 2(x−a)).
    let c = Compiled::new(&paper_coupled(), 2);
    let (x, a, b) = ([0.4, -0.9], [1.5, 0.2], [-3.0, 2.0]);
    let f = c.eval(x, &[a, b]);
    let jx = c.jacobian_x(x, &[a, b]);
    let jn = c.jacobian_nbr(x, &[a, b]);
    for r in 0..2 {
        let d = x[r] - a[r];
        assert!((f[r] - (-2.0 * x[r] + a[r] + b[r] - d.sin().powi(2))).abs() < 1e-14);
        assert!((jx[r][r] - (-2.0 - (2.0 * d).sin())).abs() < 1e-14);
        assert_eq!(jx[r][1 - r], 0.0);
        assert!((jn[0][r][r] - (1.0 + (2.0 * d).sin())).abs() < 1e-14);
        assert_eq!(jn[1][r][r], 1.0);
        assert_eq!(jn[1][r][1 - r], 0.0);
    }
}

#[test]
fn domain_problems_are_non_finite_not_panics() {
    let cases = [
        (log(x()), [-1.0, 2.0]),
        (sqrt(x()), [0.0, 4.0]),
        (div(x(), comp(x(), 0)), [0.0, 1.0]),
        (pow(x(), -1), [0.0, 1.0]),
    ];
    for (e, p) in cases {
        let c = Compiled::new(&e, 0);
        let f = c.eval(p, &[]);
        let j = c.jacobian_x(p, &[]);
        let ok = f.iter().all(|v| v.is_finite()) && j.iter().flatten().all(|v| v.is_finite());
        assert!(
            !ok,
            "{e:?} at {p:?} should give a non-finite value or slope"
        );
    }
    // sqrt at 0: value finite, slope infinite.
    let c = Compiled::new(&sqrt(x()), 0);
    assert_eq!(c.eval([0.0, 1.0], &[]), [0.0, 1.0]);
    assert!(!mitlc::dynamics::jac_finite(&c.jacobian_x([0.0, 1.0], &[])));
}

#[test]
fn kinks_use_a_clarke_subgradient() {
    // norm(x − a)·(x − a) is C¹ with zero Jacobian at x = a; abs at 0 has slope 0.
    let d = sub(x(), nbr(0));
    let c = Compiled::new(&mul(norm(d.clone()), d), 1);
    let j = c.jacobian_x([1.0, 2.0], &[[1.0, 2.0]]);
    assert_eq!(j, [[0.0, 0.0], [0.0, 0.0]]);
    let c = Compiled::new(&abs(x()), 0);
    assert_eq!(c.jacobian_x([0.0, -2.0], &[]), [[0.0, 0.0], [0.0, -1.0]]);
}

#[test]
fn missing_neighbours_and_bad_slots_do_not_panic() {
    let c = Compiled::new(&paper_coupled(), 2);
    assert!(c.eval([0.0, 0.0], &[[1.0, 1.0]]).iter().any(|v| v.is_nan()));
    // Slot 2 with 2 neighbours: a compile error, evaluations are NaN.
    let bad = add(x(), nbr(2));
    assert!(Compiled::try_new(&bad, 2).is_err());
    let c = Compiled::new(&bad, 2);
    assert!(c.error().is_some());
    assert!(c
        .eval([0.0, 0.0], &[[0.0; 2]; 3])
        .iter()
        .all(|v| v.is_nan()));
    // A scalar coupling is rejected.
    assert!(Compiled::try_new(&norm(x()), 0).is_err());
}

#[test]
fn shared_subexpressions_are_compiled_once() {
    let d = || sub(nbr(0), x());
    let e = mul(dot(d(), d()), d());
    let c = Compiled::new(&e, 1);
    // nbr, x, sub, dot, mul.
    assert_eq!(c.len(), 5);
    let v = c.eval([1.0, 2.0], &[[4.0, 6.0]]);
    assert_eq!(v, [75.0, 100.0]);
}

#[test]
fn deep_expressions_are_rejected_not_overflowing() {
    let mut e = x();
    for _ in 0..1000 {
        e = neg(e);
    }
    assert!(matches!(
        Compiled::try_new(&e, 0),
        Err(mitlc::dynamics::CompileError::TooDeep { .. })
    ));
    assert!(mitlc::dynamics::affine_form(&e, 0).is_none());
    let mut ok = x();
    for _ in 0..200 {
        ok = neg(ok);
    }
    let c = Compiled::new(&ok, 0);
    assert_eq!(c.eval([1.0, -2.0], &[]), [1.0, -2.0]);
    assert!(mitlc::dynamics::is_affine(&ok));
}

/// A value and its Jacobian in `x`.
type ValueJacobian = ([f64; 2], [[f64; 2]; 2]);

/// `Σ_i sin(c_i·x + x̄_0)` with `c_i = 0.1·(i + 1)`, its value and `∂/∂x` in closed form.
fn sine_sum(m: usize) -> (DynExpr, impl Fn([f64; 2], [f64; 2]) -> ValueJacobian) {
    let e = (0..m)
        .map(|i| sin(add(mul(cst(0.1 * (i + 1) as f64), x()), nbr(0))))
        .reduce(add)
        .unwrap_or_else(|| cst(0.0));
    let exact = move |x: [f64; 2], n: [f64; 2]| {
        let (mut f, mut j) = ([0.0; 2], [[0.0; 2]; 2]);
        for i in 0..m {
            let c = 0.1 * (i + 1) as f64;
            for r in 0..2 {
                f[r] += (c * x[r] + n[r]).sin();
                j[r][r] += c * (c * x[r] + n[r]).cos();
            }
        }
        (f, j)
    };
    (e, exact)
}

#[test]
fn tapes_of_every_register_file_size_evaluate_exactly() {
    use mitlc::dynamics::tape::STACK_REGS;
    let mut rng = Rng(11);
    let mut tiers = [false; 3];
    for m in [1, 2, 3, 8, 12, 15, 16, 17, 40] {
        let (e, exact) = sine_sum(m);
        let c = Compiled::new(&e, 1);
        assert!(c.error().is_none(), "{m} terms: {:?}", c.error());
        let tier = if c.len() <= 16 {
            0
        } else if c.len() <= STACK_REGS {
            1
        } else {
            2
        };
        tiers[tier] = true;
        for _ in 0..20 {
            let (x, n) = (rng.point(-3.0, 3.0), rng.point(-3.0, 3.0));
            let (f, j) = exact(x, n);
            let (g, jx) = c.eval_jacobian_x(x, &[n]);
            let v = c.eval(x, &[n]);
            for r in 0..2 {
                let tol = 1e-12 * m as f64;
                assert!(
                    (v[r] - f[r]).abs() <= tol,
                    "{m} terms, len {}: value",
                    c.len()
                );
                assert_eq!(g[r], v[r], "{m} terms: the dual pass's value");
                for col in 0..2 {
                    assert!((jx[r][col] - j[r][col]).abs() <= tol, "{m} terms: ∂f/∂x");
                }
            }
        }
    }
    assert_eq!(tiers, [true; 3], "every register-file tier is exercised");
}
