//! The cone of the inequality rows (a nonnegative orthant, then second-order cones), its
//! Jordan algebra, and the Nesterov-Todd scaling.

// The cone blocks are walked by index on purpose.
#![allow(clippy::needless_range_loop)]

/// `K = ℝ₊^{n_nn} × Q^{socs[0]} × …`, over the vector of inequality rows.
#[derive(Clone, Debug, PartialEq)]
pub struct Cones {
    pub n_nn: usize,
    pub socs: Vec<usize>,
}

/// `v₀² − ‖v₁‖²`, as `(v₀ − ‖v₁‖)(v₀ + ‖v₁‖)` (no cancellation near the boundary).
pub fn soc_res(v: &[f64]) -> f64 {
    let n1 = v[1..].iter().map(|x| x * x).sum::<f64>().sqrt();
    (v[0] - n1) * (v[0] + n1)
}

impl Cones {
    pub fn dim(&self) -> usize {
        self.n_nn + self.socs.iter().sum::<usize>()
    }

    /// The barrier degree (rows of the orthant plus the number of second-order cones).
    pub fn degree(&self) -> usize {
        self.n_nn + self.socs.len()
    }

    /// `out = a ∘ b` (Jordan product).
    /// (The whole-row form, for the tests: the iteration fuses the orthant's part into its
    /// own loops and calls the cones' part, and `ipm`'s tests check it against this form.)
    #[cfg(test)]
    pub fn jprod(&self, a: &[f64], b: &[f64], out: &mut [f64]) {
        for i in 0..self.n_nn {
            out[i] = a[i] * b[i];
        }
        self.jprod_socs(a, b, out);
    }

    /// [`Cones::jprod`] on the second-order cones' rows alone.
    pub fn jprod_socs(&self, a: &[f64], b: &[f64], out: &mut [f64]) {
        let mut at = self.n_nn;
        for &q in &self.socs {
            let (ac, bc) = (&a[at..at + q], &b[at..at + q]);
            out[at] = (0..q).map(|i| ac[i] * bc[i]).sum();
            for i in 1..q {
                out[at + i] = ac[0] * bc[i] + bc[0] * ac[i];
            }
            at += q;
        }
    }

    /// `out = t` with `λ ∘ t = d` (`λ` interior).
    /// (The whole-row form, for the tests: the iteration fuses the orthant's part into its
    /// own loops and calls the cones' part, and `ipm`'s tests check it against this form.)
    #[cfg(test)]
    pub fn jdiv(&self, lambda: &[f64], d: &[f64], out: &mut [f64]) {
        for i in 0..self.n_nn {
            out[i] = d[i] / lambda[i];
        }
        self.jdiv_socs(lambda, d, out);
    }

    /// [`Cones::jdiv`] on the second-order cones' rows alone.
    pub fn jdiv_socs(&self, lambda: &[f64], d: &[f64], out: &mut [f64]) {
        let mut at = self.n_nn;
        for &q in &self.socs {
            let (l, dc) = (&lambda[at..at + q], &d[at..at + q]);
            let l1d1: f64 = (1..q).map(|i| l[i] * dc[i]).sum();
            let t0 = (l[0] * dc[0] - l1d1) / soc_res(l);
            out[at] = t0;
            for i in 1..q {
                out[at + i] = (dc[i] - t0 * l[i]) / l[0];
            }
            at += q;
        }
    }

    /// The largest `α ≤ cap` with `v + α dv` in the cone (`v` interior).
    /// (The whole-row form, for the tests: the iteration fuses the orthant's part into its
    /// own loops and calls the cones' part, and `ipm`'s tests check it against this form.)
    #[cfg(test)]
    pub fn max_step(&self, v: &[f64], dv: &[f64], cap: f64) -> f64 {
        self.max_step2((v, dv), (v, dv), cap)
    }

    /// `min(max_step(v, dv, cap), max_step(w, dw, cap))`, both in one pass over the rows
    /// (the same values as the two calls).
    ///
    /// The orthant's part is the minimum of the ratios `−x/d` over the rows with `d < 0`,
    /// taken without a branch on the data (every ratio is computed and selected, in
    /// `LANES` running minima): a branch per row on the sign of `d` is mispredicted about
    /// every other row.
    pub fn max_step2(&self, (v, dv): (&[f64], &[f64]), (w, dw): (&[f64], &[f64]), cap: f64) -> f64 {
        const LANES: usize = 8;
        let ratio = |x: f64, d: f64| if d < 0.0 { -x / d } else { f64::INFINITY };
        let lower = |m: f64, r: f64| if r < m { r } else { m };
        let n = self.n_nn;
        let whole = n - n % LANES;
        let mut m = [cap; LANES];
        let chunks = v[..whole]
            .chunks_exact(LANES)
            .zip(dv[..whole].chunks_exact(LANES))
            .zip(
                w[..whole]
                    .chunks_exact(LANES)
                    .zip(dw[..whole].chunks_exact(LANES)),
            );
        for ((x, d), (y, e)) in chunks {
            for j in 0..LANES {
                m[j] = lower(m[j], ratio(x[j], d[j]));
                m[j] = lower(m[j], ratio(y[j], e[j]));
            }
        }
        let mut a = m.iter().fold(cap, |a, &r| lower(a, r));
        for i in whole..n {
            a = lower(a, ratio(v[i], dv[i]));
            a = lower(a, ratio(w[i], dw[i]));
        }
        let mut at = self.n_nn;
        for &q in &self.socs {
            for (x, d) in [
                (&v[at..at + q], &dv[at..at + q]),
                (&w[at..at + q], &dw[at..at + q]),
            ] {
                if !inside_at(x, d, a) {
                    a = a.min(soc_step(x, d));
                }
            }
            at += q;
        }
        a.max(0.0)
    }

    /// The smallest `t` with `v + t e` in the cone (`e`: the identity).
    pub fn shift_needed(&self, v: &[f64]) -> f64 {
        let mut t = f64::NEG_INFINITY;
        for i in 0..self.n_nn {
            t = t.max(-v[i]);
        }
        let mut at = self.n_nn;
        for &q in &self.socs {
            let n1 = v[at + 1..at + q].iter().map(|x| x * x).sum::<f64>().sqrt();
            t = t.max(n1 - v[at]);
            at += q;
        }
        t
    }

    /// `v += t e`.
    pub fn add_identity(&self, v: &mut [f64], t: f64) {
        for x in v.iter_mut().take(self.n_nn) {
            *x += t;
        }
        self.add_identity_socs(v, t);
    }

    /// [`Cones::add_identity`] on the second-order cones' rows alone.
    pub fn add_identity_socs(&self, v: &mut [f64], t: f64) {
        let mut at = self.n_nn;
        for &q in &self.socs {
            v[at] += t;
            at += q;
        }
    }
}

/// Whether `x + a d` lies inside the second-order cone by a relative margin (1e-9 of `y₀²`),
/// without a root: the cone is convex and `x` interior, so the whole segment `x + [0, a] d`
/// is then inside, and the cone's step (at least `a`, by more than its rounding) cannot lower
/// a running minimum `a`. False for a non-finite `a`.
fn inside_at(x: &[f64], d: &[f64], a: f64) -> bool {
    let y0 = x[0] + a * d[0];
    let r: f64 = (1..x.len()).map(|i| (x[i] + a * d[i]).powi(2)).sum();
    y0 > 0.0 && y0 * y0 - r > 1e-9 * (y0 * y0)
}

/// The first `α > 0` where `x + α d` leaves the second-order cone (∞ if never; `x` interior):
/// the first positive root of `(x₀ + αd₀)² − ‖x₁ + αd₁‖² = aα² + bα + c`, `c > 0`.
///
/// Written with selects instead of branches on the data (the roots' signs are mispredicted
/// often); the values are those of the root-by-root tests.
fn soc_step(x: &[f64], d: &[f64]) -> f64 {
    let positive = |r: f64| if r > 0.0 { r } else { f64::INFINITY };
    let a = soc_res(d);
    let b = 2.0 * (x[0] * d[0] - (1..x.len()).map(|i| x[i] * d[i]).sum::<f64>());
    let c = soc_res(x).max(0.0);
    // With a = 0 the discriminant is b² and t = −b: the one root −c/b (a root only when
    // b < 0), and t/a is ±∞ or NaN, neither positive and finite.
    let disc = b * b - 4.0 * a * c;
    let sq = disc.max(0.0).sqrt();
    let t = -0.5 * (b + if b >= 0.0 { sq } else { -sq });
    let r1 = positive(t / a);
    let r2 = positive(if t != 0.0 { c / t } else { f64::INFINITY });
    let roots = if disc >= 0.0 || a == 0.0 {
        r1.min(r2)
    } else {
        f64::INFINITY
    };
    let apex = if d[0] < 0.0 {
        -x[0] / d[0]
    } else {
        f64::INFINITY
    };
    roots.min(apex)
}

/// The Nesterov-Todd scaling `W` at an interior pair `(s, z)`, `W s = W⁻¹ z = λ`: `d[i] =
/// √(z_i/s_i)` on the orthant; per second-order cone `η` and `w` (`wᵀJw = 1`) with
/// `W = η M(w)`, `M(w) = [w₀ w₁ᵀ; w₁ I + w₁w₁ᵀ/(1 + w₀)]`, `M(w)⁻¹ = M(Jw)`, and
/// `W² = η²(2wwᵀ − J)`.
pub struct Scaling {
    pub d: Vec<f64>,
    pub eta: Vec<f64>,
    /// Every cone's `w`, at the cone's own rows (the orthant's part unused).
    pub w: Vec<f64>,
    pub lambda: Vec<f64>,
}

impl Scaling {
    /// `W = I` (and `λ = 0`, unused).
    pub fn identity(k: &Cones) -> Scaling {
        let mut w = vec![0.0; k.dim()];
        let mut at = k.n_nn;
        for &q in &k.socs {
            w[at] = 1.0;
            at += q;
        }
        Scaling {
            d: vec![1.0; k.n_nn],
            eta: vec![1.0; k.socs.len()],
            w,
            lambda: vec![0.0; k.dim()],
        }
    }

    /// Recomputes the scaling at `(s, z)`; false if either is not interior.
    pub fn update(&mut self, k: &Cones, s: &[f64], z: &[f64]) -> bool {
        let nn = k.n_nn;
        let (Some(so), Some(zo)) = (s.get(..nn), z.get(..nn)) else {
            return false;
        };
        if !so.iter().zip(zo).all(|(&a, &b)| a > 0.0 && b > 0.0) {
            return false;
        }
        // Without the test inside, the loop vectorizes (its divisions and roots are the
        // iteration's longest latency chain on the orthant).
        let lanes = self.d[..nn].iter_mut().zip(&mut self.lambda[..nn]);
        for ((d, l), (&si, &zi)) in lanes.zip(so.iter().zip(zo)) {
            let di = (zi / si).sqrt();
            *d = di;
            *l = si * di;
        }
        let mut at = nn;
        for (c, &q) in k.socs.iter().enumerate() {
            let (sc, zc) = (&s[at..at + q], &z[at..at + q]);
            let (ss, zs) = (soc_res(sc), soc_res(zc));
            if !(ss > 0.0 && zs > 0.0 && sc[0] > 0.0 && zc[0] > 0.0) {
                return false;
            }
            let (ss, zs) = (ss.sqrt(), zs.sqrt());
            self.eta[c] = (zs / ss).sqrt();
            let wc = &mut self.w[at..at + q];
            wc[0] = zc[0] / zs + sc[0] / ss;
            for i in 1..q {
                wc[i] = zc[i] / zs - sc[i] / ss;
            }
            let ws = soc_res(wc);
            if ws.is_nan() || ws <= 0.0 {
                return false;
            }
            let ws = ws.sqrt();
            for v in wc.iter_mut() {
                *v /= ws;
            }
            let w1sq: f64 = wc[1..].iter().map(|x| x * x).sum();
            wc[0] = (1.0 + w1sq).sqrt();
            at += q;
        }
        let mut lambda = std::mem::take(&mut self.lambda);
        self.apply_socs(k, s, &mut lambda, false);
        self.lambda = lambda;
        true
    }

    /// `out = W v` (or `W⁻¹ v` with `inverse`).
    /// (The whole-row form, for the tests: the iteration fuses the orthant's part into its
    /// own loops and calls the cones' part, and `ipm`'s tests check it against this form.)
    #[cfg(test)]
    pub fn apply(&self, k: &Cones, v: &[f64], out: &mut [f64], inverse: bool) {
        for i in 0..k.n_nn {
            out[i] = if inverse {
                v[i] / self.d[i]
            } else {
                v[i] * self.d[i]
            };
        }
        self.apply_socs(k, v, out, inverse);
    }

    /// [`Scaling::apply`] on the second-order cones' rows alone.
    pub fn apply_socs(&self, k: &Cones, v: &[f64], out: &mut [f64], inverse: bool) {
        let mut at = k.n_nn;
        let sgn = if inverse { -1.0 } else { 1.0 };
        for (&q, &eta) in k.socs.iter().zip(&self.eta) {
            let w = &self.w[at..at + q];
            let (vc, oc) = (&v[at..at + q], &mut out[at..at + q]);
            // M(w) v = (w₀v₀ + w₁ᵀv₁, v₁ + (v₀ + w₁ᵀv₁/(1 + w₀)) w₁), M(w)⁻¹ = M(Jw).
            let w1v1: f64 = (1..q).map(|i| w[i] * vc[i]).sum::<f64>() * sgn;
            let scale = if inverse { 1.0 / eta } else { eta };
            oc[0] = scale * (w[0] * vc[0] + w1v1);
            let t = sgn * (vc[0] + w1v1 / (1.0 + w[0]));
            for i in 1..q {
                oc[i] = scale * (vc[i] + t * w[i]);
            }
            at += q;
        }
    }

    /// `out = W² v`.
    /// (The whole-row form, for the tests: the iteration fuses the orthant's part into its
    /// own loops and calls the cones' part, and `ipm`'s tests check it against this form.)
    #[cfg(test)]
    pub fn apply_sq(&self, k: &Cones, v: &[f64], out: &mut [f64]) {
        for i in 0..k.n_nn {
            out[i] = v[i] * self.d[i] * self.d[i];
        }
        self.apply_sq_socs(k, v, out);
    }

    /// [`Scaling::apply_sq`] on the second-order cones' rows alone.
    pub fn apply_sq_socs(&self, k: &Cones, v: &[f64], out: &mut [f64]) {
        let mut at = k.n_nn;
        for (&q, &eta) in k.socs.iter().zip(&self.eta) {
            let w = &self.w[at..at + q];
            let vc = &v[at..at + q];
            // η²(2w(wᵀv) − Jv)
            let wv: f64 = (0..q).map(|i| w[i] * vc[i]).sum();
            let e2 = eta * eta;
            out[at] = e2 * (2.0 * w[0] * wv - vc[0]);
            for i in 1..q {
                out[at + i] = e2 * (2.0 * w[i] * wv + vc[i]);
            }
            at += q;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cones() -> Cones {
        Cones {
            n_nn: 2,
            socs: vec![3, 4],
        }
    }

    const S: [f64; 9] = [0.5, 2.0, 3.0, 1.0, -2.0, 2.0, 0.3, 0.2, -0.4];
    const Z: [f64; 9] = [4.0, 0.1, 1.5, 0.2, 0.9, 1.0, -0.5, 0.1, 0.6];

    #[test]
    fn the_scaling_maps_s_and_z_to_the_same_point() {
        let k = cones();
        let mut sc = Scaling::identity(&k);
        assert!(sc.update(&k, &S, &Z));
        let (mut ws, mut wiz, mut w2s) = ([0.0; 9], [0.0; 9], [0.0; 9]);
        sc.apply(&k, &S, &mut ws, false);
        sc.apply(&k, &Z, &mut wiz, true);
        sc.apply_sq(&k, &S, &mut w2s);
        for i in 0..9 {
            assert!((ws[i] - wiz[i]).abs() < 1e-12, "W s ≠ W⁻¹ z at {i}");
            assert!((ws[i] - sc.lambda[i]).abs() < 1e-12);
            assert!((w2s[i] - Z[i]).abs() < 1e-12, "W² s ≠ z at {i}");
        }
        // W⁻¹ W v = v.
        let v = [0.3, -1.0, 2.0, 0.5, 0.7, 1.1, -0.2, 0.9, 0.4];
        let (mut wv, mut back) = ([0.0; 9], [0.0; 9]);
        sc.apply(&k, &v, &mut wv, false);
        sc.apply(&k, &wv, &mut back, true);
        for i in 0..9 {
            assert!((back[i] - v[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn jdiv_inverts_jprod() {
        let k = cones();
        let (mut p, mut t) = ([0.0; 9], [0.0; 9]);
        k.jdiv(&S, &Z, &mut t);
        k.jprod(&S, &t, &mut p);
        for i in 0..9 {
            assert!((p[i] - Z[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn max_step_stops_on_the_boundary() {
        let k = cones();
        let dv = [-1.0, 0.5, -2.0, 0.3, 1.0, -1.0, 2.0, -1.0, 0.5];
        let a = k.max_step(&S, &dv, f64::INFINITY);
        let at: Vec<f64> = (0..9).map(|i| S[i] + a * dv[i]).collect();
        let after: Vec<f64> = (0..9).map(|i| S[i] + 1.001 * a * dv[i]).collect();
        let inside = |v: &[f64], tol: f64| {
            v[..2].iter().all(|x| *x >= -tol)
                && soc_res(&v[2..5]) >= -tol
                && v[2] >= -tol
                && soc_res(&v[5..9]) >= -tol
                && v[5] >= -tol
        };
        assert!(inside(&at, 1e-12));
        assert!(!inside(&after, 0.0));
        // An orthant row binding first: 0.5 − 10α = 0 at α = 0.05, before every cone.
        let mut dv = dv;
        dv[0] = -10.0;
        let a = k.max_step(&S, &dv, f64::INFINITY);
        assert!((a - 0.05).abs() < 1e-15, "{a}");
        assert_eq!(k.max_step(&S, &dv, 0.01), 0.01);
    }

    #[test]
    fn the_joint_step_is_the_smaller_of_the_two() {
        let k = cones();
        let ds = [-1.0, 0.5, -2.0, 0.3, 1.0, -1.0, 2.0, -1.0, 0.5];
        let dz = [0.2, -3.0, 0.1, -0.4, 0.3, -2.0, 0.5, 0.2, -0.1];
        for cap in [0.01, 1.0, f64::INFINITY] {
            let (a, b) = (k.max_step(&S, &ds, cap), k.max_step(&Z, &dz, cap));
            assert_eq!(k.max_step2((&S, &ds), (&Z, &dz), cap), a.min(b));
            assert_eq!(k.max_step2((&Z, &dz), (&S, &ds), cap), a.min(b));
        }
        // Each bound binds in its own vector: z's orthant row 1 (0.1 − 3α) first here.
        let a = k.max_step2((&S, &ds), (&Z, &dz), f64::INFINITY);
        assert!((a - 0.1 / 3.0).abs() < 1e-15, "{a}");
    }

    /// The step of one second-order cone as it was written root by root, with branches.
    fn soc_step_by_roots(x: &[f64], d: &[f64]) -> f64 {
        let a = soc_res(d);
        let b = 2.0 * (x[0] * d[0] - (1..x.len()).map(|i| x[i] * d[i]).sum::<f64>());
        let c = soc_res(x).max(0.0);
        let mut first = f64::INFINITY;
        if a == 0.0 {
            if b < 0.0 {
                first = -c / b;
            }
        } else {
            let disc = b * b - 4.0 * a * c;
            if disc >= 0.0 {
                let sq = disc.sqrt();
                let t = -0.5 * (b + if b >= 0.0 { sq } else { -sq });
                for r in [t / a, if t != 0.0 { c / t } else { f64::INFINITY }] {
                    if r > 0.0 && r < first {
                        first = r;
                    }
                }
            }
        }
        if d[0] < 0.0 {
            first = first.min(-x[0] / d[0]);
        }
        first
    }

    /// A deterministic sequence in (−1, 1).
    fn wave(i: usize, seed: f64) -> f64 {
        ((i as f64 + 1.0) * seed).sin()
    }

    /// The branch-free step lengths equal, to the bit, the row-by-row minimum and the
    /// root-by-root cone steps, over orthants longer and shorter than the running minima's
    /// lanes (with a small cap most cones are passed over by `inside_at`, with none they are
    /// all solved) and over cone directions with `a = 0` (on the cone's boundary direction),
    /// `b = 0` and no crossing at all; a cone passed over never has a shorter step.
    #[test]
    fn the_branch_free_steps_equal_the_row_by_row_ones_to_the_bit() {
        for (seed, n_nn) in [
            (0.7, 0),
            (1.3, 5),
            (2.9, 8),
            (0.37, 37),
            (5.1, 64),
            (3.3, 101),
        ] {
            let k = Cones {
                n_nn,
                socs: vec![3, 4, 3],
            };
            let m = k.dim();
            let mut v: Vec<f64> = (0..m).map(|i| 0.1 + wave(i, seed).abs()).collect();
            let mut w: Vec<f64> = (0..m).map(|i| 0.2 + wave(i, seed + 0.5).abs()).collect();
            let dv: Vec<f64> = (0..m).map(|i| 3.0 * wave(i, 2.0 * seed)).collect();
            let dw: Vec<f64> = (0..m).map(|i| 2.0 * wave(i, seed + 1.1)).collect();
            let mut at = n_nn;
            for &q in &k.socs {
                for u in [&mut v, &mut w] {
                    let n1 = u[at + 1..at + q].iter().map(|a| a * a).sum::<f64>().sqrt();
                    u[at] = n1 + 0.3;
                }
                at += q;
            }
            for cap in [1e-3, 1.0, f64::INFINITY] {
                let mut want = cap;
                for i in 0..n_nn {
                    for (x, d) in [(v[i], dv[i]), (w[i], dw[i])] {
                        if d < 0.0 {
                            want = want.min(-x / d);
                        }
                    }
                }
                let mut at = n_nn;
                for &q in &k.socs {
                    want = want.min(soc_step_by_roots(&v[at..at + q], &dv[at..at + q]));
                    want = want.min(soc_step_by_roots(&w[at..at + q], &dw[at..at + q]));
                    at += q;
                }
                let got = k.max_step2((&v, &dv), (&w, &dw), cap);
                assert_eq!(
                    got.to_bits(),
                    want.max(0.0).to_bits(),
                    "{seed} {n_nn} {cap}"
                );
            }
        }
        let x = [2.0, 0.6, -0.8];
        for d in [
            [1.0, 1.0, 0.0],   // a = 0, b < 0: one root
            [1.0, -1.0, 0.0],  // a = 0, b > 0: none
            [-1.0, 0.6, -0.8], // a = 0 leaving through the apex
            [0.0, 0.8, 0.6],   // b = 0
            [3.0, 0.1, 0.1],   // inside the cone's direction: no crossing
            [0.1, 2.0, -1.0],  // crossing
            [-0.5, -3.0, 4.0], // crossing, d₀ < 0
            [0.0, 0.0, 0.0],
        ] {
            let (got, want) = (soc_step(&x, &d), soc_step_by_roots(&x, &d));
            assert_eq!(got.to_bits(), want.to_bits(), "{d:?}: {got} vs {want}");
        }
        let mut passed = 0;
        for i in 0..2000 {
            let x = [1.0 + wave(i, 0.3).abs(), wave(i, 0.7), wave(i, 1.1)];
            let x = [
                x[0].max(x[1].hypot(x[2]) + 1e-6 * wave(i, 1.3).abs()),
                x[1],
                x[2],
            ];
            let d = [3.0 * wave(i, 1.7), 3.0 * wave(i, 2.3), 3.0 * wave(i, 2.9)];
            let a = 2.0 * wave(i, 3.7).abs();
            if inside_at(&x, &d, a) {
                passed += 1;
                assert!(soc_step_by_roots(&x, &d) >= a, "{x:?} {d:?} {a}");
            }
        }
        assert!(passed > 100, "{passed}");
    }
}
