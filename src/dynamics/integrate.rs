//! Fixed-step classical Runge–Kutta (RK4) for the true dynamics `ẋ_i = f_i(x_i, x̄_i) + u_i`,
//! with the inputs held constant over the step (zero-order hold, as the sampled-data
//! controller applies them).

use super::Coupling;

#[inline]
fn axpy(x: [f64; 2], a: f64, k: [f64; 2]) -> [f64; 2] {
    [x[0] + a * k[0], x[1] + a * k[1]]
}

/// One RK4 step of length `dt` for the whole team at once.
///
/// Agent `i` has coupling `couplings[i]`, input `us[i]`, and its neighbour slot `k` is agent
/// `neighbour_slots[i][k]`. All agents' stages are evaluated from the same stage states, so
/// the coupled system is integrated as one ODE in `R^{2n}` (order 4).
///
/// Precondition (a model invariant, not user input): all four slices have the team's length
/// and every slot index is an agent index. A violated precondition leaves `xs` unchanged.
pub fn rk4_team(
    couplings: &[&dyn Coupling],
    neighbour_slots: &[Vec<usize>],
    xs: &mut [[f64; 2]],
    us: &[[f64; 2]],
    dt: f64,
) {
    let n = xs.len();
    if couplings.len() != n
        || neighbour_slots.len() != n
        || us.len() != n
        || neighbour_slots.iter().flatten().any(|&j| j >= n)
    {
        return;
    }
    let mut nb: Vec<[f64; 2]> = Vec::new();
    let deriv = |state: &[[f64; 2]], out: &mut Vec<[f64; 2]>, nb: &mut Vec<[f64; 2]>| {
        out.clear();
        for ((c, slots), (x, u)) in couplings
            .iter()
            .zip(neighbour_slots)
            .zip(state.iter().zip(us))
        {
            nb.clear();
            nb.extend(slots.iter().filter_map(|&j| state.get(j).copied()));
            let f = c.eval(*x, nb);
            out.push([f[0] + u[0], f[1] + u[1]]);
        }
    };
    let (mut k1, mut k2, mut k3, mut k4) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let x0: Vec<[f64; 2]> = xs.to_vec();
    deriv(&x0, &mut k1, &mut nb);
    let s: Vec<[f64; 2]> = x0
        .iter()
        .zip(&k1)
        .map(|(x, k)| axpy(*x, dt / 2.0, *k))
        .collect();
    deriv(&s, &mut k2, &mut nb);
    let s: Vec<[f64; 2]> = x0
        .iter()
        .zip(&k2)
        .map(|(x, k)| axpy(*x, dt / 2.0, *k))
        .collect();
    deriv(&s, &mut k3, &mut nb);
    let s: Vec<[f64; 2]> = x0.iter().zip(&k3).map(|(x, k)| axpy(*x, dt, *k)).collect();
    deriv(&s, &mut k4, &mut nb);
    for (i, x) in xs.iter_mut().enumerate() {
        let (Some(a), Some(b), Some(c), Some(d)) = (k1.get(i), k2.get(i), k3.get(i), k4.get(i))
        else {
            continue;
        };
        for comp in 0..2 {
            x[comp] += dt / 6.0 * (a[comp] + 2.0 * b[comp] + 2.0 * c[comp] + d[comp]);
        }
    }
}

/// One RK4 step of a single agent from time `t`, with its neighbours' positions given as
/// functions of time (`nbrs_at(t, out)` fills `out` with the positions at `t`).
pub fn rk4_single(
    c: &dyn Coupling,
    x: [f64; 2],
    u: [f64; 2],
    t: f64,
    dt: f64,
    mut nbrs_at: impl FnMut(f64, &mut Vec<[f64; 2]>),
) -> [f64; 2] {
    let mut nb = Vec::new();
    let mut f = |t: f64, x: [f64; 2], nb: &mut Vec<[f64; 2]>| {
        nb.clear();
        nbrs_at(t, nb);
        let v = c.eval(x, nb);
        [v[0] + u[0], v[1] + u[1]]
    };
    let k1 = f(t, x, &mut nb);
    let k2 = f(t + dt / 2.0, axpy(x, dt / 2.0, k1), &mut nb);
    let k3 = f(t + dt / 2.0, axpy(x, dt / 2.0, k2), &mut nb);
    let k4 = f(t + dt, axpy(x, dt, k3), &mut nb);
    [
        x[0] + dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
    ]
}

/// One RK4 step of a single agent with its neighbours held at `nbrs` (the ROCP's nominal
/// prediction, Remark 4).
pub fn rk4_single_const(
    c: &dyn Coupling,
    x: [f64; 2],
    u: [f64; 2],
    nbrs: &[[f64; 2]],
    dt: f64,
) -> [f64; 2] {
    let f = |x: [f64; 2]| {
        let v = c.eval(x, nbrs);
        [v[0] + u[0], v[1] + u[1]]
    };
    let k1 = f(x);
    let k2 = f(axpy(x, dt / 2.0, k1));
    let k3 = f(axpy(x, dt / 2.0, k2));
    let k4 = f(axpy(x, dt, k3));
    [
        x[0] + dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
    ]
}
