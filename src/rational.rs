//! Exact rationals for times, interval bounds and every number the spec writes.
//!
//! `Q` is `num_rational::Ratio<i128>`. Arithmetic on values a user can influence must use the
//! checked helpers here (overflow becomes `None`, which the caller reports as a diagnostic),
//! never the panicking operators.

use num_integer::Integer;
use num_traits::{CheckedAdd, CheckedDiv, CheckedMul, CheckedSub, ToPrimitive, Zero};

pub type Q = num_rational::Ratio<i128>;

pub fn q(n: i128) -> Q {
    Q::from_integer(n)
}

/// `n / d`, `None` when `d == 0`.
pub fn ratio(n: i128, d: i128) -> Option<Q> {
    if d == 0 {
        None
    } else {
        Some(Q::new(n, d))
    }
}

pub fn add(a: &Q, b: &Q) -> Option<Q> {
    a.checked_add(b)
}
pub fn sub(a: &Q, b: &Q) -> Option<Q> {
    a.checked_sub(b)
}
pub fn mul(a: &Q, b: &Q) -> Option<Q> {
    a.checked_mul(b)
}
pub fn div(a: &Q, b: &Q) -> Option<Q> {
    if b.is_zero() {
        None
    } else {
        a.checked_div(b)
    }
}

pub fn to_f64(a: &Q) -> f64 {
    a.to_f64().unwrap_or(f64::NAN)
}

/// Parses a decimal literal such as `7.5`, `1e-8`, `12`, `0.25E+2` exactly.
pub fn parse_decimal(text: &str) -> Option<Q> {
    let (mantissa, exp) = match text.find(['e', 'E']) {
        Some(i) => (&text[..i], text[i + 1..].parse::<i32>().ok()?),
        None => (text, 0),
    };
    let (int_part, frac_part) = match mantissa.find('.') {
        Some(i) => (&mantissa[..i], &mantissa[i + 1..]),
        None => (mantissa, ""),
    };
    if int_part.is_empty() && frac_part.is_empty() {
        return None;
    }
    let digits: String = format!("{int_part}{frac_part}");
    let digits = digits.trim_start_matches('0');
    let n: i128 = if digits.is_empty() {
        0
    } else {
        digits.parse().ok()?
    };
    let scale = exp.checked_sub(i32::try_from(frac_part.len()).ok()?)?;
    let pow = |k: u32| -> Option<i128> { 10i128.checked_pow(k) };
    if n == 0 {
        return Some(q(0));
    }
    if scale >= 0 {
        Some(q(n.checked_mul(pow(scale.unsigned_abs())?)?))
    } else {
        ratio(n, pow(scale.unsigned_abs())?)
    }
}

/// The largest rational `d > 0` such that every value in `xs` is an integer multiple of `d`
/// (the gcd of rationals: gcd of numerators over lcm of denominators). `None` when `xs` has no
/// nonzero value or on overflow.
pub fn gcd_all(xs: &[Q]) -> Option<Q> {
    let mut num: i128 = 0;
    let mut den: i128 = 1;
    let mut any = false;
    for x in xs {
        if x.is_zero() {
            continue;
        }
        any = true;
        let (n, d) = (x.numer().checked_abs()?, *x.denom());
        num = num.gcd(&n);
        let g = den.gcd(&d);
        den = (den / g).checked_mul(d)?;
    }
    if any {
        ratio(num, den)
    } else {
        None
    }
}

/// Formats a rational as the user would write it: `15`, `7.5`, or `1/3`.
pub fn display(x: &Q) -> String {
    if x.is_integer() {
        return x.numer().to_string();
    }
    // Finite decimal expansion iff the denominator has only factors 2 and 5.
    let mut d = *x.denom();
    let (mut twos, mut fives) = (0u32, 0u32);
    while d % 2 == 0 {
        d /= 2;
        twos += 1;
    }
    while d % 5 == 0 {
        d /= 5;
        fives += 1;
    }
    if d == 1 {
        let k = twos.max(fives);
        if let Some(p) = 10i128.checked_pow(k) {
            if let Some(scaled) = i128::checked_mul(*x.numer(), p / *x.denom()) {
                let neg = scaled < 0;
                let s = scaled.unsigned_abs().to_string();
                let k = k as usize;
                let s = if s.len() <= k {
                    format!("{}{}", "0".repeat(k - s.len() + 1), s)
                } else {
                    s
                };
                let (i, f) = s.split_at(s.len() - k);
                return format!("{}{}.{}", if neg { "-" } else { "" }, i, f);
            }
        }
    }
    format!("{}/{}", x.numer(), x.denom())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimals_are_exact() {
        assert_eq!(parse_decimal("7.5"), ratio(15, 2));
        assert_eq!(parse_decimal("1e-8"), ratio(1, 100_000_000));
        assert_eq!(parse_decimal("0.25E+2"), Some(q(25)));
        assert_eq!(parse_decimal("007"), Some(q(7)));
        assert_eq!(parse_decimal("1e999"), None);
    }

    #[test]
    fn gcd_of_rationals() {
        let xs = [q(3), ratio(15, 2).unwrap(), q(22), q(27)];
        assert_eq!(gcd_all(&xs), ratio(1, 2));
        assert_eq!(gcd_all(&[q(3), q(15), q(27)]), Some(q(3)));
        assert_eq!(gcd_all(&[q(0)]), None);
    }

    #[test]
    fn display_forms() {
        assert_eq!(display(&q(15)), "15");
        assert_eq!(display(&ratio(15, 2).unwrap()), "7.5");
        assert_eq!(display(&ratio(-1, 40).unwrap()), "-0.025");
        assert_eq!(display(&ratio(1, 3).unwrap()), "1/3");
    }
}
