//! The number types the tape is evaluated over: `f64`, [`Interval`], and forward-mode dual
//! numbers over either ([`Dual`]), each carrying two tangents (one 2-vector input direction
//! pair per pass).

use super::interval::Interval;
use crate::model::Func;

/// Operations the tape needs from a number type.
pub trait Num: Copy {
    fn cst(c: f64) -> Self;
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    fn div(self, o: Self) -> Self;
    fn neg(self) -> Self;
    fn sqr(self) -> Self;
    fn powi(self, n: i32) -> Self;
    fn func(self, f: Func) -> Self;
    /// `sqrt(a² + b²)`.
    fn norm(a: Self, b: Self) -> Self;
    /// The value of `sign(v)` used as the derivative of `abs`; at 0 an element (`f64`) or an
    /// enclosure (`Interval`) of the Clarke generalized gradient `[-1, 1]`.
    fn abs_slope(self) -> Self;
    /// `d‖(a, b)‖ = (a·da + b·db)/n` with `n = ‖(a, b)‖`; at `n = 0` an element or an
    /// enclosure of the Clarke gradient (the unit disk applied to `(da, db)`).
    fn norm_tangent(a: Self, b: Self, n: Self, da: Self, db: Self) -> Self;
    /// Exactly zero (a tangent that no seeded input reaches).
    fn is_zero(&self) -> bool;
    /// `1 − t²` for `t = tanh(v)`.
    fn tanh_slope(t: Self) -> Self {
        Self::cst(1.0).sub(t.sqr())
    }
}

impl Num for f64 {
    #[inline]
    fn cst(c: f64) -> f64 {
        c
    }
    #[inline]
    fn add(self, o: f64) -> f64 {
        self + o
    }
    #[inline]
    fn sub(self, o: f64) -> f64 {
        self - o
    }
    #[inline]
    fn mul(self, o: f64) -> f64 {
        self * o
    }
    #[inline]
    fn div(self, o: f64) -> f64 {
        self / o
    }
    #[inline]
    fn neg(self) -> f64 {
        -self
    }
    #[inline]
    fn sqr(self) -> f64 {
        self * self
    }
    #[inline]
    fn powi(self, n: i32) -> f64 {
        f64::powi(self, n)
    }
    #[inline]
    fn func(self, f: Func) -> f64 {
        match f {
            Func::Sin => self.sin(),
            Func::Cos => self.cos(),
            Func::Tan => self.tan(),
            Func::Exp => self.exp(),
            Func::Log => self.ln(),
            Func::Sqrt => self.sqrt(),
            Func::Tanh => self.tanh(),
            Func::Abs => self.abs(),
        }
    }
    #[inline]
    fn is_zero(&self) -> bool {
        *self == 0.0
    }
    #[inline]
    fn norm(a: f64, b: f64) -> f64 {
        a.hypot(b)
    }
    #[inline]
    fn abs_slope(self) -> f64 {
        if self > 0.0 {
            1.0
        } else if self < 0.0 {
            -1.0
        } else if self == 0.0 {
            0.0
        } else {
            f64::NAN
        }
    }
    #[inline]
    fn norm_tangent(a: f64, b: f64, n: f64, da: f64, db: f64) -> f64 {
        if n == 0.0 {
            // 0 lies in the Clarke gradient (the unit disk) of the norm at the origin.
            0.0
        } else {
            (a * da + b * db) / n
        }
    }
}

impl Num for Interval {
    fn cst(c: f64) -> Interval {
        Interval::point(c)
    }
    fn add(self, o: Interval) -> Interval {
        Interval::add(self, o)
    }
    fn sub(self, o: Interval) -> Interval {
        Interval::sub(self, o)
    }
    fn mul(self, o: Interval) -> Interval {
        Interval::mul(self, o)
    }
    fn div(self, o: Interval) -> Interval {
        Interval::div(self, o)
    }
    fn neg(self) -> Interval {
        Interval::neg(self)
    }
    fn sqr(self) -> Interval {
        Interval::sqr(self)
    }
    fn powi(self, n: i32) -> Interval {
        Interval::powi(self, n)
    }
    fn func(self, f: Func) -> Interval {
        Interval::func(self, f)
    }
    fn is_zero(&self) -> bool {
        self.lo == 0.0 && self.hi == 0.0 && !self.domain_error
    }
    fn norm(a: Interval, b: Interval) -> Interval {
        let s = a.sqr().add(b.sqr());
        let n = s.sqrt();
        Interval {
            lo: n.lo.max(0.0),
            ..n
        }
    }
    fn abs_slope(self) -> Interval {
        let e = self.domain_error;
        let s = if self.lo > 0.0 {
            Interval::point(1.0)
        } else if self.hi < 0.0 {
            Interval::point(-1.0)
        } else {
            Interval::new(-1.0, 1.0)
        };
        Interval {
            domain_error: e,
            ..s
        }
    }
    fn norm_tangent(a: Interval, b: Interval, n: Interval, da: Interval, db: Interval) -> Interval {
        // Cauchy–Schwarz: |(a·da + b·db)/n| ≤ ‖(da, db)‖, valid also for the Clarke gradient
        // at the origin. Intersect with the quotient where that one is finite.
        let r = Interval::norm(da, db);
        let cs = Interval {
            lo: -r.hi,
            hi: r.hi,
            domain_error: a.domain_error | b.domain_error | r.domain_error,
        };
        if n.lo > 0.0 {
            a.mul(da).add(b.mul(db)).div(n).intersect(cs)
        } else {
            cs
        }
    }
    fn tanh_slope(t: Interval) -> Interval {
        Interval::point(1.0)
            .sub(t.sqr())
            .intersect(Interval::new(0.0, 1.0))
    }
}

/// A forward-mode dual number: a value and its derivatives along `K` seeded directions
/// (`K = 2`: the two components of one 2-vector input; `K = 2·(N + 1)`: all inputs at once).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<V, const K: usize = 2> {
    pub v: V,
    pub d: [V; K],
}

impl<V: Num, const K: usize> Dual<V, K> {
    #[inline]
    pub fn constant(v: V) -> Self {
        Dual {
            v,
            d: [V::cst(0.0); K],
        }
    }

    /// `v` with derivative `1` along direction `k` and `0` along the others.
    #[inline]
    pub fn seeded(v: V, k: usize) -> Self {
        let mut d = [V::cst(0.0); K];
        if let Some(s) = d.get_mut(k) {
            *s = V::cst(1.0);
        }
        Dual { v, d }
    }

    /// `v` with tangents `slope·d`. A zero tangent stays zero whatever the slope (also an
    /// infinite or flagged one): an input that does not reach this node has no influence.
    #[inline]
    fn chain(v: V, slope: V, d: [V; K]) -> Self {
        Dual {
            v,
            d: d.map(|x| chain_tangent(slope, x)),
        }
    }
}

// The tangent rules, shared by `Dual` and the tape's lane-parallel `∂f/∂x` pass (which must
// give the same bits).

/// The tangent `slope·x` of a function of a node with tangent `x`; a zero tangent stays zero.
#[inline(always)]
pub(super) fn chain_tangent<V: Num>(slope: V, x: V) -> V {
    if x.is_zero() {
        x
    } else {
        slope.mul(x)
    }
}

/// The tangent of `a·b` from the values `av`, `bv` and the tangents `ad`, `bd`.
#[inline(always)]
pub(super) fn mul_tangent<V: Num>(av: V, ad: V, bv: V, bd: V) -> V {
    match (ad.is_zero(), bd.is_zero()) {
        (true, true) => V::cst(0.0),
        (true, false) => av.mul(bd),
        (false, true) => ad.mul(bv),
        (false, false) => ad.mul(bv).add(av.mul(bd)),
    }
}

/// The tangent of `q = a/b` from `q`, the tangents `ad`, `bd` and the value `bv`.
#[inline(always)]
pub(super) fn div_tangent<V: Num>(q: V, ad: V, bv: V, bd: V) -> V {
    match (ad.is_zero(), bd.is_zero()) {
        (true, true) => V::cst(0.0),
        (false, true) => ad.div(bv),
        _ => ad.sub(q.mul(bd)).div(bv),
    }
}

/// `(f(x), f'(x))` for a tape function.
#[inline(always)]
pub(super) fn func_slope<V: Num>(x: V, f: Func) -> (V, V) {
    match f {
        Func::Sin => (x.func(Func::Sin), x.func(Func::Cos)),
        Func::Cos => (x.func(Func::Cos), x.func(Func::Sin).neg()),
        Func::Tan => {
            let t = x.func(Func::Tan);
            (t, V::cst(1.0).add(t.sqr()))
        }
        Func::Exp => {
            let e = x.func(Func::Exp);
            (e, e)
        }
        Func::Log => (x.func(Func::Log), V::cst(1.0).div(x)),
        Func::Sqrt => {
            let s = x.func(Func::Sqrt);
            (s, V::cst(0.5).div(s))
        }
        Func::Tanh => {
            let t = x.func(Func::Tanh);
            (t, V::tanh_slope(t))
        }
        Func::Abs => (x.func(Func::Abs), x.abs_slope()),
    }
}

/// `(v^n, n·v^(n−1))` for `n ≠ 0`.
#[inline(always)]
pub(super) fn powi_slope<V: Num>(v: V, n: i32) -> (V, V) {
    (v.powi(n), V::cst(f64::from(n)).mul(v.powi(n - 1)))
}

impl<V: Num, const K: usize> Num for Dual<V, K> {
    #[inline]
    fn cst(c: f64) -> Self {
        Dual::constant(V::cst(c))
    }
    #[inline]
    fn add(self, o: Self) -> Self {
        Dual {
            v: self.v.add(o.v),
            d: std::array::from_fn(|k| self.d[k].add(o.d[k])),
        }
    }
    #[inline]
    fn sub(self, o: Self) -> Self {
        Dual {
            v: self.v.sub(o.v),
            d: std::array::from_fn(|k| self.d[k].sub(o.d[k])),
        }
    }
    #[inline]
    fn mul(self, o: Self) -> Self {
        let t = |k: usize| mul_tangent(self.v, self.d[k], o.v, o.d[k]);
        Dual {
            v: self.v.mul(o.v),
            d: std::array::from_fn(t),
        }
    }
    #[inline]
    fn div(self, o: Self) -> Self {
        let q = self.v.div(o.v);
        let t = |k: usize| div_tangent(q, self.d[k], o.v, o.d[k]);
        Dual {
            v: q,
            d: std::array::from_fn(t),
        }
    }
    #[inline]
    fn neg(self) -> Self {
        Dual {
            v: self.v.neg(),
            d: self.d.map(V::neg),
        }
    }
    #[inline]
    fn sqr(self) -> Self {
        let two_v = V::cst(2.0).mul(self.v);
        Dual::chain(self.v.sqr(), two_v, self.d)
    }
    #[inline]
    fn powi(self, n: i32) -> Self {
        if n == 0 {
            return Dual::constant(V::cst(1.0));
        }
        let (v, slope) = powi_slope(self.v, n);
        Dual::chain(v, slope, self.d)
    }
    #[inline]
    fn func(self, f: Func) -> Self {
        let (v, slope) = func_slope(self.v, f);
        Dual::chain(v, slope, self.d)
    }
    #[inline]
    fn norm(a: Self, b: Self) -> Self {
        let n = V::norm(a.v, b.v);
        Dual {
            v: n,
            d: std::array::from_fn(|k| V::norm_tangent(a.v, b.v, n, a.d[k], b.d[k])),
        }
    }
    fn is_zero(&self) -> bool {
        self.v.is_zero() && self.d.iter().all(V::is_zero)
    }
    fn abs_slope(self) -> Self {
        Dual::constant(self.v.abs_slope())
    }
    fn norm_tangent(_a: Self, _b: Self, _n: Self, _da: Self, _db: Self) -> Self {
        // Second derivatives are not needed: dual numbers are not nested.
        Dual::constant(V::cst(f64::NAN))
    }
}
