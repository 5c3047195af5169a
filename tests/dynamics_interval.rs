//! Interval enclosures of values and Jacobians contain dense random samples, for every
//! function and operator of dynamics expressions.

use mitlc::dynamics::build::*;
use mitlc::dynamics::{Compiled, Interval};
use mitlc::model::{DynExpr, Func};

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
    /// A random interval centred in `[-c, c]` of a width drawn from several scales.
    fn interval(&mut self, c: f64) -> [f64; 2] {
        let w = [1e-6, 0.05, 0.5, 2.0, 7.0][(self.next() * 5.0) as usize % 5];
        let m = self.range(-c, c);
        let w = w * self.next();
        [m - w / 2.0, m + w / 2.0]
    }
}

/// The sampled value lies in the enclosure, up to a few ulps: the sample is itself computed in
/// f64 (the enclosure contains the exact real value).
fn inside(v: f64, i: &Interval) -> bool {
    if !v.is_finite() {
        return true; // outside the domain: nothing to enclose
    }
    let slack = 8.0 * f64::EPSILON * v.abs() + 1e-300;
    i.lo - slack <= v && v <= i.hi + slack
}

/// Every operator and function, on `x` and neighbour 0 (and 1).
fn cases() -> Vec<(String, DynExpr, usize, f64)> {
    let mut v: Vec<(String, DynExpr, usize, f64)> = vec![
        ("add".into(), add(x(), nbr(0)), 1, 5.0),
        ("sub".into(), sub(x(), nbr(0)), 1, 5.0),
        ("neg".into(), neg(x()), 0, 5.0),
        ("mul vv".into(), mul(x(), nbr(0)), 1, 5.0),
        ("mul sv".into(), mul(comp(nbr(0), 1), x()), 1, 5.0),
        ("mul vs".into(), mul(x(), comp(x(), 0)), 0, 5.0),
        ("div vv".into(), div(x(), nbr(0)), 1, 5.0),
        ("div vs".into(), div(nbr(0), comp(x(), 1)), 1, 5.0),
        (
            "div ss".into(),
            vec2(div(comp(x(), 0), comp(nbr(0), 1)), cst(1.0)),
            1,
            5.0,
        ),
        ("norm".into(), mul(norm(sub(x(), nbr(0))), x()), 1, 4.0),
        ("dot".into(), mul(dot(x(), nbr(0)), nbr(1)), 2, 3.0),
        (
            "dot self".into(),
            mul(dot(x(), x()), cvec(1.0, -1.0)),
            0,
            3.0,
        ),
        (
            "comp and literal".into(),
            vec2(comp(nbr(0), 1), comp(x(), 0)),
            1,
            5.0,
        ),
        ("paper coupled".into(), paper_coupled(), 2, 6.0),
        (
            "five neighbours".into(),
            add(consensus(&[0, 1, 2, 3, 4], 0.3), mul(sin(nbr(4)), nbr(3))),
            5,
            3.0,
        ),
        (
            "cos squared".into(),
            mul(pow(cos(sub(x(), nbr(0))), 2), nbr(0)),
            1,
            6.0,
        ),
        (
            "sin squared scalar".into(),
            mul(pow(sin(comp(x(), 1)), 2), x()),
            0,
            6.0,
        ),
        (
            "potential".into(),
            div(
                sub(nbr(0), x()),
                sub(cst(30.0), dot(sub(nbr(0), x()), sub(nbr(0), x()))),
            ),
            1,
            2.0,
        ),
    ];
    for n in [-3, -2, -1, 0, 1, 2, 3, 4, 5] {
        v.push((format!("pow {n}"), pow(sub(x(), nbr(0)), n), 1, 3.0));
    }
    for f in [
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Exp,
        Func::Log,
        Func::Sqrt,
        Func::Tanh,
        Func::Abs,
    ] {
        v.push((format!("{} x", f.name()), func(f, x()), 0, 6.0));
        // Composed with a product so that chain rule and broadcasting are exercised.
        v.push((
            format!("{} of x*nbr", f.name()),
            mul(func(f, mul(comp(nbr(0), 0), x())), nbr(0)),
            1,
            2.5,
        ));
    }
    v
}

#[test]
fn enclosures_contain_samples() {
    let mut rng = Rng(42);
    let mut checked = 0usize;
    for (name, e, n, c) in cases() {
        let comp = Compiled::new(&e, n);
        assert!(comp.error().is_none(), "{name}");
        for _ in 0..25 {
            let bx = [rng.interval(c), rng.interval(c)];
            let bn: Vec<[[f64; 2]; 2]> =
                (0..n).map(|_| [rng.interval(c), rng.interval(c)]).collect();
            let iv = |b: [[f64; 2]; 2]| {
                [
                    Interval::new(b[0][0], b[0][1]),
                    Interval::new(b[1][0], b[1][1]),
                ]
            };
            let ix = iv(bx);
            let inb: Vec<[Interval; 2]> = bn.iter().map(|b| iv(*b)).collect();
            let vals = comp.eval_interval(ix, &inb);
            let jac = comp.jacobians_interval(ix, &inb);
            assert_eq!(
                vals, jac.f,
                "{name}: the dual pass's values are the plain enclosure"
            );
            for s in 0..60 {
                // Corners first, then uniform samples.
                let pick = |b: [f64; 2], rng: &mut Rng, bit: usize| {
                    if s < 4 {
                        b[(s >> bit) & 1]
                    } else {
                        rng.range(b[0], b[1])
                    }
                };
                let x = [pick(bx[0], &mut rng, 0), pick(bx[1], &mut rng, 1)];
                let nb: Vec<[f64; 2]> = bn
                    .iter()
                    .map(|b| [pick(b[0], &mut rng, 0), pick(b[1], &mut rng, 1)])
                    .collect();
                let (f, jx, jn) = comp.eval_with_jacobians(x, &nb);
                for r in 0..2 {
                    assert!(
                        inside(f[r], &vals[r]),
                        "{name}: f{r}({x:?},{nb:?}) = {} ∉ {:?}",
                        f[r],
                        vals[r]
                    );
                    for cc in 0..2 {
                        assert!(
                            inside(jx[r][cc], &jac.jx[r][cc]),
                            "{name}: ∂f{r}/∂x{cc} = {} ∉ {:?} at {x:?} {nb:?}",
                            jx[r][cc],
                            jac.jx[r][cc]
                        );
                        for (k, (j, ij)) in jn.iter().zip(&jac.jn).enumerate() {
                            assert!(
                                inside(j[r][cc], &ij[r][cc]),
                                "{name}: ∂f{r}/∂nbr{k}_{cc} = {} ∉ {:?}",
                                j[r][cc],
                                ij[r][cc]
                            );
                        }
                    }
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 40_000);
}

#[test]
fn sin_cos_extrema_are_detected_and_endpoints_are_tight() {
    let i = |a: f64, b: f64| Interval::new(a, b);
    let pi = std::f64::consts::PI;
    // Interior maximum of sin, no minimum.
    let s = i(1.0, 2.0).sin();
    assert_eq!(s.hi, 1.0);
    assert!(s.lo <= 1f64.sin() && s.lo > 0.8);
    // Both extrema of cos.
    let c = i(-0.1, pi + 0.1).cos();
    assert_eq!((c.lo, c.hi), (-1.0, 1.0));
    // Monotone piece: enclosure within a few ulps of the endpoint values.
    let s = i(0.1, 0.2).sin();
    assert!(s.lo <= 0.1f64.sin() && 0.1f64.sin() - s.lo < 1e-15);
    assert!(s.hi >= 0.2f64.sin() && s.hi - 0.2f64.sin() < 1e-15);
    // Far from the origin.
    let c = i(1000.0 * pi - 0.01, 1000.0 * pi + 0.01).cos();
    assert_eq!(c.hi, 1.0);
}

#[test]
fn domain_errors_are_marked() {
    let i = |a: f64, b: f64| Interval::new(a, b);
    assert!(i(-1.0, 1.0).log().domain_error);
    assert!(i(-1.0, -0.5).log().domain_error);
    assert!(!i(0.5, 1.0).log().domain_error);
    assert!(i(-0.1, 1.0).sqrt().domain_error);
    assert!(!i(0.0, 1.0).sqrt().domain_error);
    assert!(i(1.0, 2.0).tan().domain_error, "pole at π/2");
    let t = i(-1.0, 1.0).tan();
    assert!(!t.domain_error && t.is_bounded());
    assert!(i(-1.0, 1.0).recip().domain_error);
    assert!(i(-1.0, 1.0).powi(-2).domain_error);
    // Flags propagate.
    assert!(
        i(-1.0, 1.0)
            .log()
            .add(i(0.0, 1.0))
            .mul(i(2.0, 3.0))
            .domain_error
    );
    // On a tape: the Jacobian of sqrt on a range touching 0 is unbounded.
    let c = Compiled::new(&sqrt(x()), 0);
    let j = c.jacobians_interval([i(0.0, 1.0), i(1.0, 2.0)], &[]);
    assert!(j.f[0].is_bounded());
    assert!(!j.jx[0][0].is_bounded());
    assert!(j.jx[1][1].is_bounded());
    // ... and zero cross-derivatives stay exactly zero (no spurious flag).
    assert_eq!(
        (j.jx[0][1].lo, j.jx[0][1].hi, j.jx[0][1].domain_error),
        (0.0, 0.0, false)
    );
}

#[test]
fn clarke_enclosures_at_kinks() {
    let i = |a: f64, b: f64| Interval::new(a, b);
    // d|x|/dx over a range containing 0 encloses [-1, 1].
    let c = Compiled::new(&abs(x()), 0);
    let j = c.jacobians_interval([i(-1.0, 1.0), i(2.0, 3.0)], &[]);
    assert!(j.jx[0][0].lo <= -1.0 && j.jx[0][0].hi >= 1.0);
    assert_eq!((j.jx[1][1].lo, j.jx[1][1].hi), (1.0, 1.0));
    // The norm's gradient is bounded by 1 even over a box containing the origin.
    let c = Compiled::new(&mul(norm(x()), cvec(1.0, 0.0)), 0);
    let j = c.jacobians_interval([i(-1.0, 1.0), i(-1.0, 1.0)], &[]);
    for cc in 0..2 {
        assert!(j.jx[0][cc].is_bounded() && j.jx[0][cc].mag() <= 1.0 + 1e-12);
    }
}

/// The exact real result of `+ − × /` and `sqrt` on doubles lies in the interval, checked in
/// exact rational arithmetic; exact results stay points; inexact ones are one ulp wide.
#[test]
fn basic_operations_enclose_the_exact_real_result() {
    use num_rational::BigRational;
    let q = |v: f64| BigRational::from_float(v).unwrap();
    let mut rng = Rng(3);
    for _ in 0..2000 {
        let scale = 10f64.powi((rng.next() * 12.0) as i32 - 6);
        let a = rng.range(-1.0, 1.0) * scale;
        let b = rng.range(-1.0, 1.0) * 10f64.powi((rng.next() * 8.0) as i32 - 4);
        let (pa, pb) = (Interval::point(a), Interval::point(b));
        let checks = [
            (pa.add(pb), q(a) + q(b)),
            (pa.sub(pb), q(a) - q(b)),
            (pa.mul(pb), q(a) * q(b)),
            (pa.div(pb), q(a) / q(b)),
        ];
        for (k, (iv, exact)) in checks.iter().enumerate() {
            assert!(
                q(iv.lo) <= *exact && *exact <= q(iv.hi),
                "op {k} on {a}, {b}: {iv:?}"
            );
            if q(iv.lo) == *exact {
                assert_eq!(iv.lo, iv.hi, "exact result kept as a point");
            } else {
                assert_eq!(iv.lo.next_up(), iv.hi, "inexact result one ulp wide");
            }
        }
        let s = Interval::point(a.abs()).sqrt();
        assert!(q(s.lo) * q(s.lo) <= q(a.abs()) && q(a.abs()) <= q(s.hi) * q(s.hi));
    }
    let p = Interval::point(2.0).mul(Interval::point(3.0));
    assert_eq!((p.lo, p.hi), (6.0, 6.0));
}
