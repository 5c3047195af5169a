//! Small constructors for typed [`DynExpr`] values (tests, benchmarks, and stages that need
//! expressions without going through the parser). Types are computed by the rules of
//! [`DynExpr`]; spans are empty.
//!
//! ```
//! use mitlc::dynamics::build::*;
//! // −2x + x₁ + x₂ − sin(x − x₁)^2, the paper's agent 1.
//! let f = sub(add(add(mul(cst(-2.0), x()), nbr(0)), nbr(1)), pow(sin(sub(x(), nbr(0))), 2));
//! assert_eq!(f.ty, mitlc::model::Ty::Vec2);
//! ```

use crate::model::{DynExpr, DynKind, Func, Ty};
use crate::span::Span;

fn node(kind: DynKind, ty: Ty) -> DynExpr {
    DynExpr {
        kind,
        ty,
        span: Span::default(),
    }
}

fn wider(a: &DynExpr, b: &DynExpr) -> Ty {
    if a.ty == Ty::Vec2 || b.ty == Ty::Vec2 {
        Ty::Vec2
    } else {
        Ty::Scalar
    }
}

pub fn cst(c: f64) -> DynExpr {
    node(DynKind::Const(c), Ty::Scalar)
}

/// The agent's own position.
pub fn x() -> DynExpr {
    node(DynKind::SelfPos, Ty::Vec2)
}

/// Neighbour slot `k`.
pub fn nbr(k: usize) -> DynExpr {
    node(DynKind::Neighbour(k), Ty::Vec2)
}

/// `(a, b)`.
pub fn vec2(a: DynExpr, b: DynExpr) -> DynExpr {
    node(DynKind::Vec(Box::new(a), Box::new(b)), Ty::Vec2)
}

/// A constant vector.
pub fn cvec(a: f64, b: f64) -> DynExpr {
    vec2(cst(a), cst(b))
}

pub fn comp(a: DynExpr, c: u8) -> DynExpr {
    node(DynKind::Comp(Box::new(a), c), Ty::Scalar)
}

pub fn neg(a: DynExpr) -> DynExpr {
    let t = a.ty;
    node(DynKind::Neg(Box::new(a)), t)
}

pub fn add(a: DynExpr, b: DynExpr) -> DynExpr {
    let t = wider(&a, &b);
    node(DynKind::Add(Box::new(a), Box::new(b)), t)
}

pub fn sub(a: DynExpr, b: DynExpr) -> DynExpr {
    let t = wider(&a, &b);
    node(DynKind::Sub(Box::new(a), Box::new(b)), t)
}

pub fn mul(a: DynExpr, b: DynExpr) -> DynExpr {
    let t = wider(&a, &b);
    node(DynKind::Mul(Box::new(a), Box::new(b)), t)
}

pub fn div(a: DynExpr, b: DynExpr) -> DynExpr {
    let t = a.ty;
    node(DynKind::Div(Box::new(a), Box::new(b)), t)
}

pub fn pow(a: DynExpr, n: i32) -> DynExpr {
    let t = a.ty;
    node(DynKind::Pow(Box::new(a), n), t)
}

pub fn func(f: Func, a: DynExpr) -> DynExpr {
    let t = a.ty;
    node(DynKind::Func(f, Box::new(a)), t)
}

pub fn sin(a: DynExpr) -> DynExpr {
    func(Func::Sin, a)
}

pub fn cos(a: DynExpr) -> DynExpr {
    func(Func::Cos, a)
}

pub fn tan(a: DynExpr) -> DynExpr {
    func(Func::Tan, a)
}

pub fn exp(a: DynExpr) -> DynExpr {
    func(Func::Exp, a)
}

pub fn log(a: DynExpr) -> DynExpr {
    func(Func::Log, a)
}

pub fn sqrt(a: DynExpr) -> DynExpr {
    func(Func::Sqrt, a)
}

pub fn tanh(a: DynExpr) -> DynExpr {
    func(Func::Tanh, a)
}

pub fn abs(a: DynExpr) -> DynExpr {
    func(Func::Abs, a)
}

pub fn norm(a: DynExpr) -> DynExpr {
    node(DynKind::Norm(Box::new(a)), Ty::Scalar)
}

pub fn dot(a: DynExpr, b: DynExpr) -> DynExpr {
    node(DynKind::Dot(Box::new(a), Box::new(b)), Ty::Scalar)
}

/// `Σ_k w_k·(x_k − x)` over the given slots (consensus).
pub fn consensus(slots: &[usize], w: f64) -> DynExpr {
    slots
        .iter()
        .map(|&k| mul(cst(w), sub(nbr(k), x())))
        .reduce(add)
        .unwrap_or_else(|| mul(cst(0.0), x()))
}

/// `A·x + Σ_k B_k·x_k + c` written with components, for matrices given as rows.
pub fn affine(a: [[f64; 2]; 2], bs: &[[[f64; 2]; 2]], c: [f64; 2]) -> DynExpr {
    let row = |r: usize| {
        let mut e = cst(c[r]);
        for (k, m) in std::iter::once(&a).chain(bs).enumerate() {
            let v = if k == 0 { x() } else { nbr(k - 1) };
            for (col, coef) in m[r].iter().enumerate() {
                e = add(e, mul(cst(*coef), comp(v.clone(), col as u8)));
            }
        }
        e
    };
    vec2(row(0), row(1))
}

/// The paper's agent dynamics `−2x + x₁ + x₂ − sin(x − x₁)^2` (agents 1 and 2 of Sec. V).
pub fn paper_coupled() -> DynExpr {
    sub(
        add(add(mul(cst(-2.0), x()), nbr(0)), nbr(1)),
        pow(sin(sub(x(), nbr(0))), 2),
    )
}

/// The paper's agent 3: `−2x + x₁ + x₂`.
pub fn paper_linear() -> DynExpr {
    add(add(mul(cst(-2.0), x()), nbr(0)), nbr(1))
}
