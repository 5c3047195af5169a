//! Sound interval arithmetic with outward rounding.
//!
//! An [`Interval`] `[lo, hi]` encloses a set of reals. Every operation returns an interval that
//! contains the image of its operands' intervals:
//! - `+ − ×` and `/` and `sqrt` are correctly rounded in IEEE 754 (error ≤ ½ ulp), so moving each
//!   bound one ulp outward (`f64::next_down` / `f64::next_up`) is enough; the sign of the exact
//!   rounding error (TwoSum for `±`, an FMA residual for `× / sqrt`) says which way the exact
//!   value lies, so a bound moves only when it is inexact and only on its outer side (exact
//!   results such as `2·3` or `1·x` stay points);
//! - the transcendental functions (`sin cos tan exp log tanh`) come from the platform's libm,
//!   whose error is below 1 ulp on every platform Rust supports; their bounds are moved **two**
//!   ulps outward, and clamped to the function's known range (`[-1, 1]` for `sin cos tanh`,
//!   `[0, ∞]` for `exp`);
//! - integer powers are computed by repeated outward-rounded multiplication, not `powi`.
//!
//! Where a function is undefined on part of its argument's interval (`log`, `sqrt` of a range
//! reaching below 0, `log` at 0, division by a range containing 0, `tan` at a pole, a negative
//! power of a range containing 0), the result encloses the values on the defined part (or is
//! the whole line) and [`Interval::domain_error`] is set. The flag propagates through every
//! later operation.

use crate::model::Func;
use std::f64::consts::PI;

/// A closed interval of reals, possibly unbounded, with a domain-error flag.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
    /// Some point of the operands lies outside the domain of an operation that produced this.
    pub domain_error: bool,
}

impl Default for Interval {
    fn default() -> Interval {
        Interval::point(0.0)
    }
}

#[inline]
fn dn(x: f64) -> f64 {
    if x.is_nan() {
        f64::NEG_INFINITY
    } else {
        x.next_down()
    }
}

#[inline]
fn up(x: f64) -> f64 {
    if x.is_nan() {
        f64::INFINITY
    } else {
        x.next_up()
    }
}

#[inline]
fn dn2(x: f64) -> f64 {
    dn(dn(x))
}

#[inline]
fn up2(x: f64) -> f64 {
    up(up(x))
}

/// Magnitudes below this may lose bits in the error-free transformations (underflow): plain
/// one-ulp widening is used there.
const TINY: f64 = 1e-290;

/// Rounded result `r` and the sign of the exact error `exact − r` (−1, 0, 1), or `None` when
/// the error term cannot be trusted (overflow, underflow, NaN).
#[inline]
fn directed(r: f64, err: f64) -> Option<i8> {
    if !r.is_finite() || !err.is_finite() || (r != 0.0 && r.abs() < TINY) {
        return None;
    }
    Some(if err > 0.0 {
        1
    } else if err < 0.0 {
        -1
    } else {
        0
    })
}

/// `[lo, hi]` bounds of the exact value around the rounded `r` given the error sign.
#[inline]
fn around(r: f64, sign: Option<i8>) -> (f64, f64) {
    match sign {
        Some(0) => (r, r),
        Some(1) => (r, up(r)),
        Some(_) => (dn(r), r),
        None => (dn(r), up(r)),
    }
}

/// Bounds of the exact `a + b` (TwoSum error term).
#[inline]
fn sum_bounds(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    let err = (a - (s - bb)) + (b - bb);
    around(s, directed(s, err))
}

/// Bounds of the exact `a·b` (FMA error term), with `0·∞ = 0` (interval bounds are limits,
/// not attained values).
#[inline]
fn mul_bounds(a: f64, b: f64) -> (f64, f64) {
    if a == 0.0 || b == 0.0 {
        return (0.0, 0.0);
    }
    let p = a * b;
    let err = a.mul_add(b, -p);
    around(p, directed(p, err))
}

/// Bounds of the exact `a / b`, `b ≠ 0` (residual `a − q·b` by FMA).
#[inline]
fn div_bounds(a: f64, b: f64) -> (f64, f64) {
    let q = a / b;
    if a == 0.0 && b != 0.0 {
        return (0.0, 0.0);
    }
    let r = (-q).mul_add(b, a);
    let sign = directed(q, r).map(|s| if b < 0.0 { -s } else { s });
    // The residual is exact only if a·(1 ± ε) does not underflow; `directed` checks q.
    around(q, if a.abs() < TINY { None } else { sign })
}

/// Bounds of the exact `sqrt(x)`, `x ≥ 0`.
#[inline]
fn sqrt_bounds(x: f64) -> (f64, f64) {
    let s = x.sqrt();
    if x == 0.0 {
        return (0.0, 0.0);
    }
    let r = (-s).mul_add(s, x);
    around(s, if x < TINY { None } else { directed(s, r) })
}

// The named methods are the primary API (they read well in chains such as `a.mul(b).add(c)`);
// the operator traits below delegate to them.
#[allow(clippy::should_implement_trait)]
impl Interval {
    pub const ENTIRE: Interval = Interval {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
        domain_error: false,
    };

    /// `[lo, hi]`; a NaN or reversed pair gives the whole line with the domain flag set.
    pub fn new(lo: f64, hi: f64) -> Interval {
        if lo.is_nan() || hi.is_nan() || lo > hi {
            return Interval::ENTIRE.with_error(true);
        }
        Interval {
            lo,
            hi,
            domain_error: false,
        }
    }

    pub const fn point(x: f64) -> Interval {
        Interval {
            lo: x,
            hi: x,
            domain_error: false,
        }
    }

    fn with_error(mut self, e: bool) -> Interval {
        self.domain_error |= e;
        self
    }

    /// Result of an operation: the domain flags of its operands are inherited.
    #[inline]
    fn res(lo: f64, hi: f64, e: bool) -> Interval {
        Interval {
            lo,
            hi,
            domain_error: e,
        }
    }

    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    /// Both bounds finite and no domain error.
    pub fn is_bounded(&self) -> bool {
        self.lo.is_finite() && self.hi.is_finite() && !self.domain_error
    }

    /// `max |x|` over the interval (an upper bound, exact on the bounds).
    pub fn mag(&self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    pub fn width(&self) -> f64 {
        self.hi - self.lo
    }

    pub fn mid(&self) -> f64 {
        if self.lo.is_finite() && self.hi.is_finite() {
            self.lo + (self.hi - self.lo) / 2.0
        } else {
            0.0
        }
    }

    /// The interval hull.
    pub fn hull(self, o: Interval) -> Interval {
        Interval::res(
            self.lo.min(o.lo),
            self.hi.max(o.hi),
            self.domain_error | o.domain_error,
        )
    }

    /// The intersection (assumed nonempty: both enclose the same quantity).
    pub fn intersect(self, o: Interval) -> Interval {
        let lo = self.lo.max(o.lo);
        let hi = self.hi.min(o.hi);
        let e = self.domain_error | o.domain_error;
        if lo <= hi {
            Interval::res(lo, hi, e)
        } else {
            // Cannot happen for two enclosures of one quantity; keep the first, sound one.
            self.with_error(e)
        }
    }

    pub fn neg(self) -> Interval {
        Interval::res(-self.hi, -self.lo, self.domain_error)
    }

    pub fn add(self, o: Interval) -> Interval {
        Interval::res(
            sum_bounds(self.lo, o.lo).0,
            sum_bounds(self.hi, o.hi).1,
            self.domain_error | o.domain_error,
        )
    }

    pub fn sub(self, o: Interval) -> Interval {
        self.add(o.neg())
    }

    pub fn mul(self, o: Interval) -> Interval {
        let e = self.domain_error | o.domain_error;
        let p = [
            mul_bounds(self.lo, o.lo),
            mul_bounds(self.lo, o.hi),
            mul_bounds(self.hi, o.lo),
            mul_bounds(self.hi, o.hi),
        ];
        let lo = p.iter().map(|b| b.0).fold(f64::INFINITY, f64::min);
        let hi = p.iter().map(|b| b.1).fold(f64::NEG_INFINITY, f64::max);
        Interval::res(lo, hi, e)
    }

    /// Multiplication by an exact scalar.
    pub fn scale(self, k: f64) -> Interval {
        self.mul(Interval::point(k))
    }

    pub fn recip(self) -> Interval {
        Interval::point(1.0).div(self)
    }

    pub fn div(self, o: Interval) -> Interval {
        let e = self.domain_error | o.domain_error;
        if o.lo <= 0.0 && o.hi >= 0.0 {
            // Undefined where the denominator is 0.
            return Interval::ENTIRE.with_error(true);
        }
        let q = [
            div_bounds(self.lo, o.lo),
            div_bounds(self.lo, o.hi),
            div_bounds(self.hi, o.lo),
            div_bounds(self.hi, o.hi),
        ];
        // ∞/∞ only arises for unbounded operands; then the result is unbounded.
        if q.iter().any(|v| v.0.is_nan() || v.1.is_nan()) {
            return Interval::ENTIRE.with_error(e);
        }
        let lo = q.iter().map(|b| b.0).fold(f64::INFINITY, f64::min);
        let hi = q.iter().map(|b| b.1).fold(f64::NEG_INFINITY, f64::max);
        Interval::res(lo, hi, e)
    }

    /// `x²`, tight (no dependency problem).
    pub fn sqr(self) -> Interval {
        let e = self.domain_error;
        let (a, b) = (self.lo.abs(), self.hi.abs());
        let (small, big) = if self.lo <= 0.0 && self.hi >= 0.0 {
            (0.0, a.max(b))
        } else {
            (a.min(b), a.max(b))
        };
        let lo = mul_bounds(small, small).0.max(0.0);
        Interval::res(lo, mul_bounds(big, big).1, e)
    }

    /// `x^n` for an integer `n` (`x^0 = 1`).
    pub fn powi(self, n: i32) -> Interval {
        let e = self.domain_error;
        if n == 0 {
            return Interval::point(1.0).with_error(e);
        }
        if n < 0 {
            let p = self.powi_pos(n.unsigned_abs());
            return Interval::point(1.0).div(p).with_error(e);
        }
        self.powi_pos(n as u32)
    }

    fn powi_pos(self, n: u32) -> Interval {
        let e = self.domain_error;
        if n == 1 {
            return self;
        }
        if n.is_multiple_of(2) {
            // Even: x^n = (x²)^(n/2) with x² ≥ 0, monotone on [0, ∞).
            return pow_nonneg(self.sqr(), n / 2).with_error(e);
        }
        // Odd: monotone increasing.
        let lo = pow_point(self.lo, n).lo;
        let hi = pow_point(self.hi, n).hi;
        Interval::res(lo, hi, e)
    }

    pub fn abs(self) -> Interval {
        let e = self.domain_error;
        if self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            self.neg()
        } else {
            Interval::res(0.0, self.mag(), e)
        }
    }

    pub fn sqrt(self) -> Interval {
        let mut e = self.domain_error;
        if self.hi < 0.0 {
            return Interval::ENTIRE.with_error(true);
        }
        let lo = if self.lo <= 0.0 {
            if self.lo < 0.0 {
                e = true;
            }
            0.0
        } else {
            sqrt_bounds(self.lo).0.max(0.0)
        };
        Interval::res(lo, sqrt_bounds(self.hi).1, e)
    }

    pub fn exp(self) -> Interval {
        let lo = dn2(self.lo.exp()).max(0.0);
        let hi = up2(self.hi.exp());
        Interval::res(lo, hi, self.domain_error)
    }

    pub fn log(self) -> Interval {
        let mut e = self.domain_error;
        if self.hi <= 0.0 {
            return Interval::ENTIRE.with_error(true);
        }
        let lo = if self.lo <= 0.0 {
            e = true;
            f64::NEG_INFINITY
        } else {
            dn2(self.lo.ln())
        };
        Interval::res(lo, up2(self.hi.ln()), e)
    }

    pub fn tanh(self) -> Interval {
        let lo = dn2(self.lo.tanh()).max(-1.0);
        let hi = up2(self.hi.tanh()).min(1.0);
        Interval::res(lo, hi, self.domain_error)
    }

    pub fn sin(self) -> Interval {
        // sin has its maxima at π/2 + 2kπ and minima at −π/2 + 2kπ.
        self.periodic_extrema(|x| x.sin(), PI / 2.0)
    }

    pub fn cos(self) -> Interval {
        // cos has its maxima at 2kπ and minima at π + 2kπ.
        self.periodic_extrema(|x| x.cos(), 0.0)
    }

    /// Enclosure of a 2π-periodic function with range [-1, 1], a maximum at `peak + 2kπ`, a
    /// minimum at `peak + π + 2kπ`, monotone in between.
    fn periodic_extrema(self, f: impl Fn(f64) -> f64, peak: f64) -> Interval {
        let e = self.domain_error;
        let full = Interval::res(-1.0, 1.0, e);
        if !(self.lo.is_finite() && self.hi.is_finite())
            || self.hi - self.lo >= 2.0 * PI
            || self.lo.abs().max(self.hi.abs()) > 1e12
        {
            return full;
        }
        let has_max = contains_periodic(self.lo, self.hi, peak);
        let has_min = contains_periodic(self.lo, self.hi, peak + PI);
        let (fa, fb) = (f(self.lo), f(self.hi));
        let lo = if has_min {
            -1.0
        } else {
            dn2(fa.min(fb)).max(-1.0)
        };
        let hi = if has_max {
            1.0
        } else {
            up2(fa.max(fb)).min(1.0)
        };
        Interval::res(lo, hi, e)
    }

    pub fn tan(self) -> Interval {
        let e = self.domain_error;
        if !(self.lo.is_finite() && self.hi.is_finite())
            || self.hi - self.lo >= PI
            || self.lo.abs().max(self.hi.abs()) > 1e12
        {
            return Interval::ENTIRE.with_error(true);
        }
        // Poles at π/2 + kπ.
        if contains_period(self.lo, self.hi, PI / 2.0, PI) {
            return Interval::ENTIRE.with_error(true);
        }
        Interval::res(dn2(self.lo.tan()), up2(self.hi.tan()), e)
    }

    pub fn func(self, f: Func) -> Interval {
        match f {
            Func::Sin => self.sin(),
            Func::Cos => self.cos(),
            Func::Tan => self.tan(),
            Func::Exp => self.exp(),
            Func::Log => self.log(),
            Func::Sqrt => self.sqrt(),
            Func::Tanh => self.tanh(),
            Func::Abs => self.abs(),
        }
    }
}

impl std::ops::Add for Interval {
    type Output = Interval;
    fn add(self, o: Interval) -> Interval {
        Interval::add(self, o)
    }
}

impl std::ops::Sub for Interval {
    type Output = Interval;
    fn sub(self, o: Interval) -> Interval {
        Interval::sub(self, o)
    }
}

impl std::ops::Mul for Interval {
    type Output = Interval;
    fn mul(self, o: Interval) -> Interval {
        Interval::mul(self, o)
    }
}

impl std::ops::Div for Interval {
    type Output = Interval;
    fn div(self, o: Interval) -> Interval {
        Interval::div(self, o)
    }
}

impl std::ops::Neg for Interval {
    type Output = Interval;
    fn neg(self) -> Interval {
        Interval::neg(self)
    }
}

/// Whether some `base + 2kπ` may lie in `[a, b]` (conservative: true when it is close).
fn contains_periodic(a: f64, b: f64, base: f64) -> bool {
    contains_period(a, b, base, 2.0 * PI)
}

/// Whether some `base + k·period` may lie in `[a, b]`. The test is widened by a slack far above
/// the rounding error of the computation, so a `false` is certain; a `true` may be spurious,
/// which only widens the enclosure.
fn contains_period(a: f64, b: f64, base: f64, period: f64) -> bool {
    let ta = (a - base) / period;
    let tb = (b - base) / period;
    let slack = 1e-9 + 1e-12 * ta.abs().max(tb.abs());
    (tb + slack).floor() >= (ta - slack).ceil()
}

/// Enclosure of `x^n`, `n ≥ 1`, by repeated outward-rounded multiplication.
fn pow_point(x: f64, n: u32) -> Interval {
    let p = Interval::point(x);
    if x >= 0.0 {
        pow_nonneg(p, n)
    } else {
        // n odd here (callers): x^n = −(|x|^n).
        let m = pow_nonneg(p.neg(), n);
        if n % 2 == 1 {
            m.neg()
        } else {
            m
        }
    }
}

/// `x^n` for `x ⊆ [0, ∞)`, `n ≥ 1`: square-and-multiply, monotone so bounds map to bounds.
fn pow_nonneg(x: Interval, n: u32) -> Interval {
    let mut result = Interval::point(1.0);
    let mut base = x;
    let mut k = n;
    while k > 0 {
        if k & 1 == 1 {
            result = result.mul(base);
        }
        k >>= 1;
        if k > 0 {
            base = base.sqr();
        }
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_encloses() {
        let a = Interval::new(0.1, 0.3);
        let b = Interval::new(-0.2, 0.7);
        let s = a.add(b);
        assert!(s.lo <= -0.1 && s.hi >= 1.0);
        let p = a.mul(b);
        assert!(p.lo <= 0.3 * -0.2 && p.hi >= 0.3 * 0.7);
        assert!(a.div(b).domain_error);
        assert!(!a.div(Interval::new(1.0, 2.0)).domain_error);
    }

    #[test]
    fn sin_extrema() {
        let s = Interval::new(1.0, 2.0).sin();
        assert_eq!(s.hi, 1.0);
        assert!(s.lo <= 1f64.sin().min(2f64.sin()));
        let s = Interval::new(0.1, 0.2).sin();
        assert!(s.hi < 1.0 && s.lo > 0.0);
        let c = Interval::new(3.0, 3.5).cos();
        assert_eq!(c.lo, -1.0);
    }

    #[test]
    fn tan_pole() {
        assert!(Interval::new(1.0, 2.0).tan().domain_error);
        assert!(!Interval::new(-1.0, 1.0).tan().domain_error);
    }

    #[test]
    fn log_sqrt_domain() {
        assert!(Interval::new(-1.0, 2.0).log().domain_error);
        assert!(Interval::new(-1.0, 2.0).sqrt().domain_error);
        let s = Interval::new(0.0, 4.0).sqrt();
        assert!(!s.domain_error && s.lo == 0.0 && s.hi >= 2.0);
    }

    #[test]
    fn powers() {
        let p = Interval::new(-2.0, 1.0).powi(2);
        assert_eq!(p.lo, 0.0);
        assert!(p.hi >= 4.0);
        let p = Interval::new(-2.0, 1.0).powi(3);
        assert!(p.lo <= -8.0 && p.hi >= 1.0);
        assert!(Interval::new(-2.0, 1.0).powi(-1).domain_error);
        let p = Interval::new(2.0, 3.0).powi(-2);
        assert!(p.lo <= 1.0 / 9.0 && p.hi >= 0.25);
    }
}
