//! Discretization of `ẋ = f(x, x̄) + u` over one sampling period with the input held constant,
//! with the sensitivities `∂x(h)/∂x(0)` and `∂x(h)/∂u`.
//!
//! Two methods (see `docs/rocp.md`):
//! - RK4 on the state and its variational equations `Φ̇ = J Φ`, `Γ̇ = J Γ + I`, with a fixed
//!   number of substeps per period (the state and sensitivities at the midpoint come for free
//!   when the number of substeps is even);
//! - the exact discretization of an affine `f(x) = J x + c` (J and c taken at the initial
//!   state) by the matrix exponential of the augmented generator.

use crate::dynamics::Coupling;
use nalgebra::Matrix5;

pub type M2 = [[f64; 2]; 2];

pub const I2: M2 = [[1.0, 0.0], [0.0, 1.0]];

/// How the ROCP discretizes the dynamics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Discretization {
    /// RK4 with this many substeps per sampling period (rounded up to an even number ≥ 2).
    Rk4 { substeps: u32 },
    /// Exact discretization, valid when `f` is affine in `x`. The caller asserts affinity; the
    /// Jacobian and offset are taken at the problem's initial state.
    Affine,
}

/// The linearization of one sampling period: `x_{k+1} ≈ a x_k + b u_k + c`, and likewise at the
/// interior points.
#[derive(Clone, Debug, PartialEq)]
pub struct Lin {
    pub a: M2,
    pub b: M2,
    pub c: [f64; 2],
    pub inner: Vec<(M2, M2, [f64; 2])>,
}

impl Lin {
    /// The affine model of the step `s` at its linearization point `(x, u)`.
    pub fn of(s: &Step, x: [f64; 2], u: [f64; 2]) -> Lin {
        Lin {
            a: s.a,
            b: s.b,
            c: offset(s.x, &s.a, &s.b, x, u),
            inner: s
                .inner
                .iter()
                .map(|i| (i.a, i.b, offset(i.x, &i.a, &i.b, x, u)))
                .collect(),
        }
    }
}

/// The offset `c` that makes `a x + b u + c` equal `xe` at `(x, u)`.
pub fn offset(xe: [f64; 2], a: &M2, b: &M2, x: [f64; 2], u: [f64; 2]) -> [f64; 2] {
    let (ax, bu) = (mat_vec(a, x), mat_vec(b, u));
    [xe[0] - ax[0] - bu[0], xe[1] - ax[1] - bu[1]]
}

/// A state inside a sampling period with its sensitivities to the period's initial state and
/// input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inner {
    pub x: [f64; 2],
    pub a: M2,
    pub b: M2,
}

/// The flow over one sampling period, linearized at its starting point.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    pub x: [f64; 2],
    pub a: M2,
    pub b: M2,
    /// The interior check points of the period: the midpoint `h/2` (`INNER` of them).
    pub inner: Vec<Inner>,
}

pub fn mat_mul(a: &M2, b: &M2) -> M2 {
    let mut c = [[0.0; 2]; 2];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j];
        }
    }
    c
}

pub fn mat_vec(a: &M2, x: [f64; 2]) -> [f64; 2] {
    [
        a[0][0] * x[0] + a[0][1] * x[1],
        a[1][0] * x[0] + a[1][1] * x[1],
    ]
}

fn axpy_v(x: [f64; 2], s: f64, d: [f64; 2]) -> [f64; 2] {
    [x[0] + s * d[0], x[1] + s * d[1]]
}

fn axpy_m(x: &M2, s: f64, d: &M2) -> M2 {
    [
        [x[0][0] + s * d[0][0], x[0][1] + s * d[0][1]],
        [x[1][0] + s * d[1][0], x[1][1] + s * d[1][1]],
    ]
}

/// Even substep count ≥ 2.
pub fn even_substeps(s: u32) -> u32 {
    let s = s.max(2);
    s + (s % 2)
}

type Deriv = ([f64; 2], M2, M2);

fn deriv(
    f: &dyn Coupling,
    nbrs: &[[f64; 2]],
    x: [f64; 2],
    phi: &M2,
    gam: &M2,
    u: [f64; 2],
) -> Deriv {
    let (fx, j) = f.eval_jacobian_x(x, nbrs);
    let dphi = mat_mul(&j, phi);
    let mut dgam = mat_mul(&j, gam);
    dgam[0][0] += 1.0;
    dgam[1][1] += 1.0;
    ([fx[0] + u[0], fx[1] + u[1]], dphi, dgam)
}

/// RK4 flow with sensitivities over `h` in `substeps` (made even) steps.
pub fn rk4_step(
    f: &dyn Coupling,
    nbrs: &[[f64; 2]],
    x0: [f64; 2],
    u: [f64; 2],
    h: f64,
    substeps: u32,
) -> Step {
    let s = even_substeps(substeps);
    let dt = h / f64::from(s);
    let (mut x, mut phi, mut gam) = (x0, I2, [[0.0; 2]; 2]);
    let mut inner = Vec::with_capacity(1);
    for i in 0..s {
        let k1 = deriv(f, nbrs, x, &phi, &gam, u);
        let k2 = deriv(
            f,
            nbrs,
            axpy_v(x, dt / 2.0, k1.0),
            &axpy_m(&phi, dt / 2.0, &k1.1),
            &axpy_m(&gam, dt / 2.0, &k1.2),
            u,
        );
        let k3 = deriv(
            f,
            nbrs,
            axpy_v(x, dt / 2.0, k2.0),
            &axpy_m(&phi, dt / 2.0, &k2.1),
            &axpy_m(&gam, dt / 2.0, &k2.2),
            u,
        );
        let k4 = deriv(
            f,
            nbrs,
            axpy_v(x, dt, k3.0),
            &axpy_m(&phi, dt, &k3.1),
            &axpy_m(&gam, dt, &k3.2),
            u,
        );
        for c in 0..2 {
            x[c] += dt / 6.0 * (k1.0[c] + 2.0 * k2.0[c] + 2.0 * k3.0[c] + k4.0[c]);
            for d in 0..2 {
                phi[c][d] +=
                    dt / 6.0 * (k1.1[c][d] + 2.0 * k2.1[c][d] + 2.0 * k3.1[c][d] + k4.1[c][d]);
                gam[c][d] +=
                    dt / 6.0 * (k1.2[c][d] + 2.0 * k2.2[c][d] + 2.0 * k3.2[c][d] + k4.2[c][d]);
            }
        }
        if i + 1 == s / 2 {
            inner.push(Inner { x, a: phi, b: gam });
        }
    }
    Step {
        x,
        a: phi,
        b: gam,
        inner,
    }
}

/// The state of [`rk4_step`] alone, without its sensitivities: the same substeps with the
/// same operations on the same values (a coupling's `eval` computes the value part of its
/// `eval_jacobian_x`), so the same result to the bit, at a fraction of the cost.
pub fn rk4_state(
    f: &dyn Coupling,
    nbrs: &[[f64; 2]],
    x0: [f64; 2],
    u: [f64; 2],
    h: f64,
    substeps: u32,
) -> [f64; 2] {
    rk4_state_mid(f, nbrs, x0, u, h, substeps).0
}

/// [`rk4_state`] with the state at the period's midpoint as well (the interior check point
/// of [`rk4_step`], to the bit, without its sensitivities).
pub fn rk4_state_mid(
    f: &dyn Coupling,
    nbrs: &[[f64; 2]],
    x0: [f64; 2],
    u: [f64; 2],
    h: f64,
    substeps: u32,
) -> ([f64; 2], [f64; 2]) {
    let s = even_substeps(substeps);
    let dt = h / f64::from(s);
    let g = |x: [f64; 2]| {
        let v = f.eval(x, nbrs);
        [v[0] + u[0], v[1] + u[1]]
    };
    let (mut x, mut mid) = (x0, x0);
    for i in 0..s {
        let k1 = g(x);
        let k2 = g(axpy_v(x, dt / 2.0, k1));
        let k3 = g(axpy_v(x, dt / 2.0, k2));
        let k4 = g(axpy_v(x, dt, k3));
        for c in 0..2 {
            x[c] += dt / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c]);
        }
        if i + 1 == s / 2 {
            mid = x;
        }
    }
    (x, mid)
}

/// RK4 state-only step of `ẋ = f(x, nbrs(t)) + u` over `dt` from time `t`, neighbours given as a
/// function of time (used by the closed-loop simulation).
pub fn rk4_plain(
    f: &dyn Coupling,
    nbrs: &dyn Fn(f64) -> Vec<[f64; 2]>,
    t: f64,
    x: [f64; 2],
    u: [f64; 2],
    dt: f64,
) -> [f64; 2] {
    let g = |t: f64, x: [f64; 2]| {
        let n = nbrs(t);
        let v = f.eval(x, &n);
        [v[0] + u[0], v[1] + u[1]]
    };
    let k1 = g(t, x);
    let k2 = g(t + dt / 2.0, axpy_v(x, dt / 2.0, k1));
    let k3 = g(t + dt / 2.0, axpy_v(x, dt / 2.0, k2));
    let k4 = g(t + dt, axpy_v(x, dt, k3));
    [
        x[0] + dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
    ]
}

/// Number of interior check points per period (the midpoint).
pub const INNER: usize = 1;

/// The exact discretization of `ẋ = J x + c + u` over `h`: `x(h) = A x + B u + d`, and over
/// `h/2`.
#[derive(Clone, Debug, PartialEq)]
pub struct AffineMap {
    pub a: M2,
    pub b: M2,
    pub d: [f64; 2],
    pub inner: Vec<(M2, M2, [f64; 2])>,
}

impl AffineMap {
    /// `J` and `c = f(x_ref) − J x_ref` at `x_ref`.
    pub fn new(f: &dyn Coupling, nbrs: &[[f64; 2]], x_ref: [f64; 2], h: f64) -> AffineMap {
        let j = f.jacobian_x(x_ref, nbrs);
        let fx = f.eval(x_ref, nbrs);
        let jx = mat_vec(&j, x_ref);
        let c = [fx[0] - jx[0], fx[1] - jx[1]];
        let gen = |tau: f64| {
            let mut m = Matrix5::<f64>::zeros();
            for r in 0..2 {
                for k in 0..2 {
                    m[(r, k)] = j[r][k] * tau;
                }
                m[(r, 2 + r)] = tau;
                m[(r, 4)] = c[r] * tau;
            }
            let e = m.exp();
            let mut a = [[0.0; 2]; 2];
            let mut b = [[0.0; 2]; 2];
            let mut d = [0.0; 2];
            for r in 0..2 {
                for k in 0..2 {
                    a[r][k] = e[(r, k)];
                    b[r][k] = e[(r, 2 + k)];
                }
                d[r] = e[(r, 4)];
            }
            (a, b, d)
        };
        let (a, b, d) = gen(h);
        let inner = (1..=INNER)
            .map(|j| gen(h * j as f64 / (INNER + 1) as f64))
            .collect();
        AffineMap { a, b, d, inner }
    }

    pub fn step(&self, x: [f64; 2], u: [f64; 2]) -> Step {
        let apply = |a: &M2, b: &M2, d: &[f64; 2]| {
            let ax = mat_vec(a, x);
            let bu = mat_vec(b, u);
            [ax[0] + bu[0] + d[0], ax[1] + bu[1] + d[1]]
        };
        Step {
            x: apply(&self.a, &self.b, &self.d),
            a: self.a,
            b: self.b,
            inner: self
                .inner
                .iter()
                .map(|(a, b, d)| Inner {
                    x: apply(a, b, d),
                    a: *a,
                    b: *b,
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Lin;
    impl Coupling for Lin {
        fn eval(&self, x: [f64; 2], _n: &[[f64; 2]]) -> [f64; 2] {
            [-x[0] + 0.5 * x[1] + 1.0, -2.0 * x[1] - 0.3]
        }
        fn jacobian_x(&self, _x: [f64; 2], _n: &[[f64; 2]]) -> M2 {
            [[-1.0, 0.5], [0.0, -2.0]]
        }
    }

    #[test]
    fn rk4_matches_the_exact_affine_map() {
        let f = Lin;
        let map = AffineMap::new(&f, &[], [0.0, 0.0], 0.25);
        let x = [0.7, -1.2];
        let u = [2.0, -0.5];
        let e = map.step(x, u);
        let r = rk4_step(&f, &[], x, u, 0.25, 16);
        let r4 = rk4_step(&f, &[], x, u, 0.25, 4);
        assert_eq!(r4.inner.len(), e.inner.len());
        for (a, b) in r4.inner.iter().zip(&e.inner) {
            for c in 0..2 {
                assert!((a.x[c] - b.x[c]).abs() < 1e-5);
                assert!((a.b[c][0] - b.b[c][0]).abs() < 1e-5);
            }
        }
        for c in 0..2 {
            assert!((e.x[c] - r.x[c]).abs() < 1e-8);
            for d in 0..2 {
                assert!(
                    (e.a[c][d] - r.a[c][d]).abs() < 1e-8,
                    "{} {}",
                    e.a[c][d],
                    r.a[c][d]
                );
                assert!((e.b[c][d] - r.b[c][d]).abs() < 1e-8);
            }
        }
    }

    #[test]
    fn sensitivities_match_finite_differences() {
        struct Nl;
        impl Coupling for Nl {
            fn eval(&self, x: [f64; 2], _n: &[[f64; 2]]) -> [f64; 2] {
                [
                    -2.0 * x[0] - x[1].sin().powi(2),
                    -2.0 * x[1] + (x[0] * x[1]).cos(),
                ]
            }
            fn jacobian_x(&self, x: [f64; 2], _n: &[[f64; 2]]) -> M2 {
                let s = (x[0] * x[1]).sin();
                [
                    [-2.0, -2.0 * x[1].sin() * x[1].cos()],
                    [-x[1] * s, -2.0 - x[0] * s],
                ]
            }
        }
        let f = Nl;
        let x = [0.3, 1.1];
        let u = [0.4, -0.2];
        let base = rk4_step(&f, &[], x, u, 0.25, 8);
        let d = 1e-6;
        for k in 0..2 {
            let mut xp = x;
            xp[k] += d;
            let mut up = u;
            up[k] += d;
            let sx = rk4_step(&f, &[], xp, u, 0.25, 8);
            let su = rk4_step(&f, &[], x, up, 0.25, 8);
            for r in 0..2 {
                assert!(((sx.x[r] - base.x[r]) / d - base.a[r][k]).abs() < 1e-5);
                assert!(((su.x[r] - base.x[r]) / d - base.b[r][k]).abs() < 1e-5);
            }
        }
    }
}
