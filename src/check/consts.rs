//! Constant expressions: exact rationals as long as possible, reals (f64) otherwise.

use super::{Checker, LetState};
use crate::ast::{BinOp, Expr, ExprKind};
use crate::diag::Diagnostic;
use crate::rational::{self, Q};
use crate::span::Span;
use num_traits::{Signed, ToPrimitive, Zero};

/// A constant value. `Real` carries the span of what made it inexact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CVal {
    Exact(Q),
    Real(f64, Span),
}

impl CVal {
    pub fn to_f64(self) -> f64 {
        match self {
            CVal::Exact(q) => rational::to_f64(&q),
            CVal::Real(v, _) => v,
        }
    }

    fn why(self) -> Option<Span> {
        match self {
            CVal::Exact(_) => None,
            CVal::Real(_, s) => Some(s),
        }
    }
}

/// Elementary functions of constants and dynamics.
pub const FUNCS: [&str; 8] = ["sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "abs"];

/// Largest exponent magnitude accepted by `^`.
pub const MAX_EXPONENT: i64 = 1000;

fn real_fn(name: &str, v: f64) -> f64 {
    match name {
        "sin" => v.sin(),
        "cos" => v.cos(),
        "tan" => v.tan(),
        "exp" => v.exp(),
        "log" => v.ln(),
        "sqrt" => v.sqrt(),
        "tanh" => v.tanh(),
        _ => v.abs(),
    }
}

impl<'a> Checker<'a> {
    /// Evaluates a constant expression. `None` means an error was reported (here or where the
    /// failing name is defined).
    pub fn eval_const(&mut self, e: &Expr) -> Option<CVal> {
        let v = self.eval_inner(e)?;
        if let CVal::Real(x, _) = v {
            if !x.is_finite() {
                self.err(
                    Diagnostic::error("E0328", "this constant is not a finite number")
                        .at(e.span, format!("evaluates to {x}"))
                        .with_help("check the arguments of `log`, `sqrt`, `/` and `^`"),
                );
                return None;
            }
        }
        Some(v)
    }

    fn eval_inner(&mut self, e: &Expr) -> Option<CVal> {
        match &e.kind {
            ExprKind::Num(q) => Some(CVal::Exact(*q)),
            ExprKind::Name(n) => self.const_name(n, e.span),
            ExprKind::Neg(a) => Some(match self.eval_inner(a)? {
                CVal::Exact(q) => CVal::Exact(-q),
                CVal::Real(v, s) => CVal::Real(-v, s),
            }),
            ExprKind::Bin(op, a, b) => {
                let (va, vb) = (self.eval_inner(a), self.eval_inner(b));
                let (va, vb) = (va?, vb?);
                self.const_bin(*op, va, vb, e.span, b.span)
            }
            ExprKind::Call(f, args) => {
                let vals: Vec<Option<CVal>> = args.iter().map(|a| self.eval_inner(a)).collect();
                let name = f.name.as_str();
                if FUNCS.contains(&name) {
                    if args.len() != 1 {
                        self.err(arity(name, 1, args.len(), f.span, e.span));
                        return None;
                    }
                    let v = vals.into_iter().next().flatten()?;
                    if name == "abs" {
                        if let CVal::Exact(q) = v {
                            return Some(CVal::Exact(q.abs()));
                        }
                    }
                    let r = real_fn(name, v.to_f64());
                    return Some(CVal::Real(r, v.why().unwrap_or(f.span)));
                }
                if name == "norm" || name == "dot" {
                    self.err(
                        Diagnostic::error("E0204", format!("`{name}` needs vector arguments"))
                            .at(e.span, "constants are scalars")
                            .with_note("vectors exist only in dynamics"),
                    );
                    return None;
                }
                self.err(unknown_function(name, f.span, true));
                None
            }
            ExprKind::Tuple(_) => {
                self.err(
                    Diagnostic::error("E0218", "a constant must be a number, not a vector")
                        .at(e.span, "a vector")
                        .with_note("vectors `(A, B)` exist only in dynamics, `start` and regions"),
                );
                None
            }
            ExprKind::Comp(a, _) => {
                let _ = self.eval_inner(a);
                self.err(
                    Diagnostic::error("E0205", "`.x`/`.y` of a scalar")
                        .at(e.span, "constants are scalars and have no components"),
                );
                None
            }
        }
    }

    pub(super) fn const_name(&mut self, n: &str, span: Span) -> Option<CVal> {
        if let Some(idx) = self.let_index.get(n).copied() {
            return self.eval_let(idx, span);
        }
        match n {
            "pi" => return Some(CVal::Real(std::f64::consts::PI, span)),
            "rh" => {
                if self.standalone {
                    self.err(
                        Diagnostic::error("E0101", "unknown name `rh`")
                            .at(span, "there is no workspace here")
                            .with_note("`rh` is defined by the hex side of a spec's workspace"),
                    );
                    return None;
                }
                if self.hex_side_in_progress {
                    self.err(
                        Diagnostic::error("E0121", "`hex_side` depends on `rh`")
                            .at(span, "`rh` is √3/2 · hex_side")
                            .with_help("give `hex_side` without `rh`"),
                    );
                    return None;
                }
                return self.rh.map(|v| CVal::Real(v, span));
            }
            "x" | "u" => {
                let what = if n == "x" {
                    "the agent's position"
                } else {
                    "the agent's input"
                };
                self.err(
                    Diagnostic::error("E0124", format!("`{n}` is not a constant"))
                        .at(span, format!("`{n}` is {what}, known only in `dynamics`"))
                        .with_help("only numbers, `let` constants, `rh` and `pi` may appear here"),
                );
                return None;
            }
            _ => {}
        }
        if let Some(&ai) = self.agent_index.get(n) {
            let mut d = Diagnostic::error("E0124", format!("`{n}` is not a constant"))
                .at(span, "an agent's position, known only in `dynamics`");
            if let Some(a) = self.agent_items.get(ai) {
                d = d.with_label(a.name.span, "agent defined here");
            }
            self.err(d);
            return None;
        }
        if let Some(&ri) = self.region_index.get(n) {
            let mut d = Diagnostic::error("E0124", format!("`{n}` is not a constant"))
                .at(span, "a region, not a number");
            if let Some(r) = self.region_items.get(ri) {
                d = d.with_label(r.name.span, "region defined here");
            }
            self.err(d);
            return None;
        }
        let mut d =
            Diagnostic::error("E0101", format!("unknown name `{n}`")).at(span, "not defined");
        let cands: Vec<&str> = self
            .let_items
            .iter()
            .map(|l| l.name.name.as_str())
            .chain(["rh", "pi"])
            .collect();
        if let Some(s) = crate::suggest::suggest(n, cands) {
            d = d.with_help(format!("did you mean `{s}`?"));
        } else {
            d = d.with_help("define it with `let NAME = VALUE;`");
        }
        self.err(d);
        None
    }

    fn eval_let(&mut self, idx: usize, use_span: Span) -> Option<CVal> {
        let item = self.let_items.get(idx).copied()?;
        if let Some(u) = self.let_used.get_mut(idx) {
            *u = true;
        }
        match self.let_state.get(idx).cloned().unwrap_or(LetState::Failed) {
            LetState::Done(v) => Some(v),
            LetState::Failed => None,
            LetState::InProgress => {
                self.err(
                    Diagnostic::error(
                        "E0121",
                        format!(
                            "constant `{}` is defined in terms of itself",
                            item.name.name
                        ),
                    )
                    .at(use_span, "used here while it is being defined")
                    .with_label(item.name.span, "defined here"),
                );
                if let Some(s) = self.let_state.get_mut(idx) {
                    *s = LetState::Failed;
                }
                None
            }
            LetState::Todo => {
                if self.def_depth >= super::MAX_DEF_DEPTH {
                    self.err(super::too_deep(item.name.span, use_span));
                    if let Some(s) = self.let_state.get_mut(idx) {
                        *s = LetState::Failed;
                    }
                    return None;
                }
                if let Some(s) = self.let_state.get_mut(idx) {
                    *s = LetState::InProgress;
                }
                self.def_depth += 1;
                let v = self.eval_const(&item.value);
                self.def_depth -= 1;
                let new = match (v, self.let_state.get(idx)) {
                    (_, Some(LetState::Failed)) => LetState::Failed,
                    (Some(v), _) => LetState::Done(v),
                    (None, _) => LetState::Failed,
                };
                let out = match &new {
                    LetState::Done(v) => Some(*v),
                    _ => None,
                };
                if let Some(s) = self.let_state.get_mut(idx) {
                    *s = new;
                }
                out
            }
        }
    }

    fn const_bin(&mut self, op: BinOp, a: CVal, b: CVal, span: Span, rhs: Span) -> Option<CVal> {
        if op == BinOp::Pow {
            return self.const_pow(a, b, span, rhs);
        }
        let zero_div = match b {
            CVal::Exact(q) => q.is_zero(),
            CVal::Real(v, _) => v == 0.0,
        };
        if op == BinOp::Div && zero_div {
            self.err(
                Diagnostic::error("E0326", "division by zero")
                    .at(rhs, "this is zero")
                    .with_label(span, "in this division"),
            );
            return None;
        }
        if let (CVal::Exact(x), CVal::Exact(y)) = (a, b) {
            if let Some(r) = exact_op(op, &x, &y) {
                return Some(CVal::Exact(r));
            }
        }
        let why = a.why().or(b.why()).unwrap_or(span);
        let (x, y) = (a.to_f64(), b.to_f64());
        let r = match op {
            BinOp::Add => x + y,
            BinOp::Sub => x - y,
            BinOp::Mul => x * y,
            _ => x / y,
        };
        Some(CVal::Real(r, why))
    }

    /// The exponent of `^` as an integer, or an error.
    pub fn exponent(&mut self, b: CVal, rhs: Span) -> Option<i32> {
        let n = match b {
            CVal::Exact(q) if q.is_integer() => q.to_integer().to_i64(),
            _ => None,
        };
        match n {
            Some(n) if n.abs() <= MAX_EXPONENT => i32::try_from(n).ok(),
            Some(_) => {
                self.err(
                    Diagnostic::error("E0329", "exponent too large")
                        .at(rhs, format!("at most {MAX_EXPONENT} in magnitude")),
                );
                None
            }
            None => {
                self.err(
                    Diagnostic::error("E0329", "the exponent of `^` must be an exact integer")
                        .at(rhs, "not an integer")
                        .with_help("use `sqrt` or `exp(y * log(x))` for other powers"),
                );
                None
            }
        }
    }

    fn const_pow(&mut self, a: CVal, b: CVal, span: Span, rhs: Span) -> Option<CVal> {
        let n = self.exponent(b, rhs)?;
        if let CVal::Exact(x) = a {
            if x.is_zero() && n < 0 {
                self.err(
                    Diagnostic::error("E0326", "division by zero")
                        .at(span, "zero to a negative power"),
                );
                return None;
            }
            if let Some(r) = checked_pow(&x, n) {
                return Some(CVal::Exact(r));
            }
        }
        let why = a.why().unwrap_or(span);
        Some(CVal::Real(a.to_f64().powi(n), why))
    }

    /// An exact value or an error E0305 saying what needs it.
    pub fn need_exact(&mut self, v: CVal, span: Span, what: &str) -> Option<Q> {
        match v {
            CVal::Exact(q) => Some(q),
            CVal::Real(x, why) => {
                let mut d = Diagnostic::error("E0305", format!("{what} must be an exact rational"))
                    .at(span, format!("≈ {x}, not exact"))
                    .with_note(
                        "`rh`, `pi`, the functions and overflowing arithmetic give real numbers",
                    )
                    .with_help("write it with numbers and `+ - * / ^` only");
                if why != span {
                    d = d.with_label(why, "this makes it real");
                }
                self.err(d);
                None
            }
        }
    }
}

/// Operands beyond this magnitude (numerator or denominator) are not combined exactly: with
/// both operands below 2⁶², no intermediate of `Ratio<i128>` arithmetic can overflow or reach
/// `i128::MIN` (whose negation would panic inside `num-rational`). The value becomes real.
const EXACT_OPERAND: i128 = 1 << 62;

fn small(x: &Q) -> bool {
    x.numer().unsigned_abs() < EXACT_OPERAND as u128 && *x.denom() < EXACT_OPERAND && *x.denom() > 0
}

/// `x op y` exactly, `None` when an operand is too large (or the divisor is zero).
pub fn exact_op(op: BinOp, x: &Q, y: &Q) -> Option<Q> {
    if !small(x) || !small(y) {
        return None;
    }
    match op {
        BinOp::Add => rational::add(x, y),
        BinOp::Sub => rational::sub(x, y),
        BinOp::Mul => rational::mul(x, y),
        BinOp::Div => rational::div(x, y),
        BinOp::Pow => None,
    }
}

/// `x^n` exactly, `None` on overflow.
pub fn checked_pow(x: &Q, n: i32) -> Option<Q> {
    let mut base = if n < 0 {
        exact_op(BinOp::Div, &rational::q(1), x)?
    } else {
        *x
    };
    let mut k = n.unsigned_abs();
    let mut acc = rational::q(1);
    while k > 0 {
        if k & 1 == 1 {
            acc = exact_op(BinOp::Mul, &acc, &base)?;
        }
        k >>= 1;
        if k > 0 {
            base = exact_op(BinOp::Mul, &base, &base)?;
        }
    }
    Some(acc)
}

pub fn arity(name: &str, want: usize, got: usize, fspan: Span, span: Span) -> Diagnostic {
    Diagnostic::error(
        "E0203",
        format!(
            "`{name}` takes {want} argument{}, found {got}",
            if want == 1 { "" } else { "s" }
        ),
    )
    .at(
        span,
        format!("{got} argument{}", if got == 1 { "" } else { "s" }),
    )
    .with_label(fspan, "this function")
}

pub fn unknown_function(name: &str, span: Span, constant: bool) -> Diagnostic {
    let mut all: Vec<&str> = FUNCS.to_vec();
    if !constant {
        all.extend(["norm", "dot"]);
    }
    let mut d = Diagnostic::error("E0123", format!("unknown function `{name}`"))
        .at(span, "not a function")
        .with_note(format!("the functions are {}", all.join(", ")));
    if name == "diag" {
        d = d
            .with_note("`diag(A, B)` is only the value of `Q`, `R` or `P` in a `controller` block");
    } else if let Some(s) = crate::suggest::suggest(name, all.iter().copied()) {
        d = d.with_help(format!("did you mean `{s}`?"));
    }
    d
}
