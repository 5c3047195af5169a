//! Detection of affine couplings `f(x, x̄) = A·x + Σ_k B_k·x_k + c`.
//!
//! The detection is structural and exact in the sense that a `Some` answer is an identity of
//! real functions (up to the rounding of the coefficients, which are computed in `f64`): every
//! node is tracked as an affine function of the inputs, and a product (or quotient, power,
//! function, norm) is accepted only when all but one factor is constant. An affine function
//! written in a non-affine way (`(x + y)^2 − x^2 − 2·x·y − y^2`) is reported as not affine.

use super::tape::MAX_DEPTH;
use crate::model::{DynExpr, DynKind, Func};

/// `(A, [B_k], c)` with `f(x, x̄) = A·x + Σ_k B_k·x_k + c`, matrices as rows.
pub type AffineForm = ([[f64; 2]; 2], Vec<[[f64; 2]; 2]>, [f64; 2]);

/// An affine scalar function `c + g·z` of the stacked inputs `z = (x, x_1, …, x_N)`.
#[derive(Clone, Debug)]
struct Lin {
    c: f64,
    g: Vec<f64>,
}

impl Lin {
    fn constant(c: f64, n: usize) -> Lin {
        Lin { c, g: vec![0.0; n] }
    }
    fn unit(i: usize, n: usize) -> Lin {
        let mut l = Lin::constant(0.0, n);
        if let Some(v) = l.g.get_mut(i) {
            *v = 1.0;
        }
        l
    }
    fn as_const(&self) -> Option<f64> {
        self.g.iter().all(|v| *v == 0.0).then_some(self.c)
    }
    fn map(&self, f: impl Fn(f64) -> f64) -> Lin {
        Lin {
            c: f(self.c),
            g: self.g.iter().map(|v| f(*v)).collect(),
        }
    }
    fn zip(&self, o: &Lin, f: impl Fn(f64, f64) -> f64) -> Lin {
        Lin {
            c: f(self.c, o.c),
            g: self.g.iter().zip(&o.g).map(|(a, b)| f(*a, *b)).collect(),
        }
    }
    fn mul(&self, o: &Lin) -> Option<Lin> {
        if let Some(k) = self.as_const() {
            Some(o.map(|v| k * v))
        } else {
            o.as_const().map(|k| self.map(|v| v * k))
        }
    }
}

#[derive(Clone, Debug)]
enum Av {
    S(Lin),
    V([Lin; 2]),
}

impl Av {
    fn lane(&self, c: usize) -> &Lin {
        match self {
            Av::S(l) => l,
            Av::V(v) => &v[c & 1],
        }
    }
    fn is_vec(&self) -> bool {
        matches!(self, Av::V(_))
    }
    /// Applies `f` lanewise; the result is a vector if either operand is.
    fn zip(&self, o: &Av, f: impl Fn(&Lin, &Lin) -> Option<Lin>) -> Option<Av> {
        if self.is_vec() || o.is_vec() {
            Some(Av::V([
                f(self.lane(0), o.lane(0))?,
                f(self.lane(1), o.lane(1))?,
            ]))
        } else {
            Some(Av::S(f(self.lane(0), o.lane(0))?))
        }
    }
    fn map(&self, f: impl Fn(&Lin) -> Option<Lin>) -> Option<Av> {
        match self {
            Av::S(l) => Some(Av::S(f(l)?)),
            Av::V([a, b]) => Some(Av::V([f(a)?, f(b)?])),
        }
    }
}

fn max_slot(e: &DynExpr, depth: usize) -> Option<usize> {
    if depth > MAX_DEPTH {
        return None;
    }
    let d = depth + 1;
    let m2 = |a: &DynExpr, b: &DynExpr| max_slot(a, d).max(max_slot(b, d));
    match &e.kind {
        DynKind::Const(_) | DynKind::SelfPos => None,
        DynKind::Neighbour(k) => Some(*k),
        DynKind::Vec(a, b)
        | DynKind::Add(a, b)
        | DynKind::Sub(a, b)
        | DynKind::Mul(a, b)
        | DynKind::Div(a, b)
        | DynKind::Dot(a, b) => m2(a, b),
        DynKind::Comp(a, _)
        | DynKind::Neg(a)
        | DynKind::Pow(a, _)
        | DynKind::Func(_, a)
        | DynKind::Norm(a) => max_slot(a, d),
    }
}

fn lin(e: &DynExpr, n: usize, depth: usize) -> Option<Av> {
    if depth > MAX_DEPTH {
        return None;
    }
    let d = depth + 1;
    match &e.kind {
        DynKind::Const(c) => Some(Av::S(Lin::constant(*c, n))),
        DynKind::SelfPos => Some(Av::V([Lin::unit(0, n), Lin::unit(1, n)])),
        DynKind::Neighbour(k) => {
            let i = 2 + 2 * k;
            Some(Av::V([Lin::unit(i, n), Lin::unit(i + 1, n)]))
        }
        DynKind::Vec(a, b) => match (lin(a, n, d)?, lin(b, n, d)?) {
            (Av::S(a), Av::S(b)) => Some(Av::V([a, b])),
            _ => None,
        },
        DynKind::Comp(a, c) => match lin(a, n, d)? {
            Av::V(v) => Some(Av::S(v[usize::from(*c & 1)].clone())),
            Av::S(_) => None,
        },
        DynKind::Neg(a) => lin(a, n, d)?.map(|l| Some(l.map(|v| -v))),
        DynKind::Add(a, b) | DynKind::Sub(a, b) => {
            let (a, b) = (lin(a, n, d)?, lin(b, n, d)?);
            if a.is_vec() != b.is_vec() {
                return None;
            }
            let sub = matches!(e.kind, DynKind::Sub(..));
            a.zip(&b, |x, y| {
                Some(if sub {
                    x.zip(y, |p, q| p - q)
                } else {
                    x.zip(y, |p, q| p + q)
                })
            })
        }
        DynKind::Mul(a, b) => {
            let (a, b) = (lin(a, n, d)?, lin(b, n, d)?);
            a.zip(&b, |x, y| x.mul(y))
        }
        DynKind::Div(a, b) => {
            let (a, b) = (lin(a, n, d)?, lin(b, n, d)?);
            a.zip(&b, |x, y| {
                let k = y.as_const()?;
                if k == 0.0 || !k.is_finite() {
                    return None;
                }
                Some(x.map(|v| v / k))
            })
        }
        DynKind::Pow(a, p) => {
            let a = lin(a, n, d)?;
            a.map(|l| match (*p, l.as_const()) {
                (0, _) => Some(Lin::constant(1.0, n)),
                (1, _) => Some(l.clone()),
                (p, Some(c)) => Some(Lin::constant(c.powi(p), n)),
                _ => None,
            })
        }
        DynKind::Func(f, a) => {
            let a = lin(a, n, d)?;
            a.map(|l| l.as_const().map(|c| Lin::constant(apply(*f, c), n)))
        }
        DynKind::Norm(a) => match lin(a, n, d)? {
            Av::V([x, y]) => Some(Av::S(Lin::constant(x.as_const()?.hypot(y.as_const()?), n))),
            Av::S(_) => None,
        },
        DynKind::Dot(a, b) => match (lin(a, n, d)?, lin(b, n, d)?) {
            (Av::V([a0, a1]), Av::V([b0, b1])) => {
                let p0 = a0.mul(&b0)?;
                let p1 = a1.mul(&b1)?;
                Some(Av::S(p0.zip(&p1, |p, q| p + q)))
            }
            _ => None,
        },
    }
}

fn apply(f: Func, c: f64) -> f64 {
    match f {
        Func::Sin => c.sin(),
        Func::Cos => c.cos(),
        Func::Tan => c.tan(),
        Func::Exp => c.exp(),
        Func::Log => c.ln(),
        Func::Sqrt => c.sqrt(),
        Func::Tanh => c.tanh(),
        Func::Abs => c.abs(),
    }
}

/// Whether `expr` is (structurally) affine in its inputs, with finite coefficients.
pub fn is_affine(expr: &DynExpr) -> bool {
    affine_form(expr, 0).is_some()
}

/// The affine form of `expr` for an agent with `n_neighbours` slots (the `B` list has one
/// matrix per slot, at least `n_neighbours`, more if the expression names a higher slot), or
/// `None` when `expr` is not recognised as affine, is not a vector, or a coefficient is not
/// finite (a constant subexpression such as `log(-1)`).
pub fn affine_form(expr: &DynExpr, n_neighbours: usize) -> Option<AffineForm> {
    let slots = max_slot(expr, 0).map_or(0, |k| k + 1).max(n_neighbours);
    let n = 2 + 2 * slots;
    let Av::V([r0, r1]) = lin(expr, n, 0)? else {
        return None;
    };
    let all = r0.g.iter().chain(&r1.g).chain([&r0.c, &r1.c]);
    if !all.into_iter().all(|v| v.is_finite()) {
        return None;
    }
    let block = |i: usize| -> [[f64; 2]; 2] {
        let at = |r: &Lin, j: usize| r.g.get(j).copied().unwrap_or(0.0);
        [[at(&r0, i), at(&r0, i + 1)], [at(&r1, i), at(&r1, i + 1)]]
    };
    let a = block(0);
    let b = (0..slots).map(|k| block(2 + 2 * k)).collect();
    Some((a, b, [r0.c, r1.c]))
}
