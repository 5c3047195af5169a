//! Dynamics: typing into `model::DynExpr` and the form `f(x, x̄) + u`.

use super::consts::{self, CVal, FUNCS};
use super::Checker;
use crate::ast::{BinOp, Expr, ExprKind, Ident};
use crate::diag::Diagnostic;
use crate::model::{DynExpr, DynKind, Func, Ty};
use crate::span::Span;

fn ty_name(t: Ty) -> &'static str {
    match t {
        Ty::Scalar => "a scalar",
        Ty::Vec2 => "a vector",
    }
}

fn func(name: &str) -> Option<Func> {
    Some(match name {
        "sin" => Func::Sin,
        "cos" => Func::Cos,
        "tan" => Func::Tan,
        "exp" => Func::Exp,
        "log" => Func::Log,
        "sqrt" => Func::Sqrt,
        "tanh" => Func::Tanh,
        "abs" => Func::Abs,
        _ => return None,
    })
}

/// Spans of every `u` in an expression.
fn inputs(e: &Expr, out: &mut Vec<Span>) {
    match &e.kind {
        ExprKind::Name(n) if n == "u" => out.push(e.span),
        ExprKind::Num(_) | ExprKind::Name(_) => {}
        ExprKind::Call(_, args) | ExprKind::Tuple(args) => {
            for a in args {
                inputs(a, out)
            }
        }
        ExprKind::Neg(a) | ExprKind::Comp(a, _) => inputs(a, out),
        ExprKind::Bin(_, a, b) => {
            inputs(a, out);
            inputs(b, out)
        }
    }
}

/// The top-level terms of a sum, with their signs (`true` for `+`).
fn terms<'e>(e: &'e Expr, plus: bool, out: &mut Vec<(bool, &'e Expr)>) {
    match &e.kind {
        ExprKind::Bin(BinOp::Add, a, b) => {
            terms(a, plus, out);
            terms(b, plus, out)
        }
        ExprKind::Bin(BinOp::Sub, a, b) => {
            terms(a, plus, out);
            terms(b, !plus, out)
        }
        ExprKind::Neg(a) => terms(a, !plus, out),
        _ => out.push((plus, e)),
    }
}

/// Deepest nesting of operators accepted in a dynamics expression (E0220): later stages walk
/// the expression recursively.
pub const MAX_DYN_DEPTH: usize = 200;

fn depth(e: &Expr) -> usize {
    1 + match &e.kind {
        ExprKind::Num(_) | ExprKind::Name(_) => 0,
        ExprKind::Call(_, args) | ExprKind::Tuple(args) => {
            args.iter().map(depth).max().unwrap_or(0)
        }
        ExprKind::Neg(a) | ExprKind::Comp(a, _) => depth(a),
        ExprKind::Bin(_, a, b) => depth(a).max(depth(b)),
    }
}

fn is_u(e: &Expr) -> bool {
    matches!(&e.kind, ExprKind::Name(n) if n == "u")
}

/// Whether an expression is a scalar constant (no position, no input, no vector syntax).
fn is_scalar_const(e: &Expr, cx: &Checker) -> bool {
    match &e.kind {
        ExprKind::Num(_) => true,
        ExprKind::Name(n) => {
            cx.let_index.contains_key(n)
                || ((n == "rh" || n == "pi") && !cx.agent_index.contains_key(n))
        }
        ExprKind::Call(f, args) => {
            FUNCS.contains(&f.name.as_str())
                && args.len() == 1
                && args.iter().all(|a| is_scalar_const(a, cx))
        }
        ExprKind::Tuple(_) | ExprKind::Comp(..) => false,
        ExprKind::Neg(a) => is_scalar_const(a, cx),
        ExprKind::Bin(_, a, b) => is_scalar_const(a, cx) && is_scalar_const(b, cx),
    }
}

/// The drift of dynamics without terms besides `u`: the zero vector.
fn zero_drift(span: Span) -> DynExpr {
    let zero = |span| DynExpr {
        kind: DynKind::Const(0.0),
        ty: Ty::Scalar,
        span,
    };
    DynExpr {
        kind: DynKind::Vec(Box::new(zero(span)), Box::new(zero(span))),
        ty: Ty::Vec2,
        span,
    }
}

impl<'a> Checker<'a> {
    /// Checks `dynamics = e` of agent `i` and returns the drift `f`.
    pub fn dynamics(&mut self, i: usize, e: &Expr) -> Option<DynExpr> {
        if !self.dyn_depth_ok(e) {
            return None;
        }
        let mut us = Vec::new();
        inputs(e, &mut us);
        let mut ts = Vec::new();
        terms(e, true, &mut ts);
        let mut ok = self.input_count_ok(e, &us);
        let rest = self.input_terms(ts, us.len(), &mut ok);
        // The drift: the remaining terms.
        let f = self
            .drift(i, rest, &mut ok)
            .unwrap_or_else(|| zero_drift(e.span));
        if ok && f.ty != Ty::Vec2 {
            self.err(
                Diagnostic::error(
                    "E0207",
                    "the drift `f` of the dynamics is a scalar, not a vector",
                )
                .at(f.span, "a scalar")
                .with_note("ẋ ∈ R²: every term of the dynamics is a 2-vector")
                .with_help("make a vector with `(A, B)`"),
            );
            ok = false;
        }
        ok.then_some(f)
    }

    /// Whether the dynamics are nested shallowly enough (E0220 if not).
    fn dyn_depth_ok(&mut self, e: &Expr) -> bool {
        let d = depth(e);
        if d > MAX_DYN_DEPTH {
            self.err(
                Diagnostic::error("E0220", "the dynamics expression is nested too deeply")
                    .at(e.span, format!("{d} levels"))
                    .with_note(format!("at most {MAX_DYN_DEPTH} levels of operators"))
                    .with_help("name parts of it with `let`, or simplify it"),
            );
            return false;
        }
        true
    }

    /// Whether the input `u` (found at `us`) appears exactly once (E0208, E0209 if not).
    fn input_count_ok(&mut self, e: &Expr, us: &[Span]) -> bool {
        match us.len() {
            0 => {
                self.err(
                    Diagnostic::error("E0208", "the dynamics do not contain the input `u`")
                        .at(e.span, "no `u` here")
                        .with_note("dynamics have the form ẋ = f(x, neighbours) + u (eq. 1)")
                        .with_help("add `+ u`"),
                );
                false
            }
            1 => true,
            _ => {
                let mut d = Diagnostic::error("E0209", "the input `u` appears more than once")
                    .at(us[1], "again here")
                    .with_label(us[0], "first `u`")
                    .with_note(
                        "dynamics have the form ẋ = f(x, neighbours) + u: `u` once, with unit gain",
                    );
                for s in us.iter().skip(2) {
                    d = d.with_label(*s, "and here");
                }
                self.err(d);
                false
            }
        }
    }

    /// The terms without `u`; the terms with it are checked to be `+ u` alone (E0210–E0212,
    /// only when `u` appears once: `n_inputs` is how many times). Clears `ok` on an error.
    fn input_terms<'e>(
        &mut self,
        ts: Vec<(bool, &'e Expr)>,
        n_inputs: usize,
        ok: &mut bool,
    ) -> Vec<(bool, &'e Expr)> {
        let mut rest: Vec<(bool, &Expr)> = Vec::new();
        for (plus, t) in ts {
            let mut tu = Vec::new();
            inputs(t, &mut tu);
            if tu.is_empty() {
                rest.push((plus, t));
                continue;
            }
            if n_inputs != 1 {
                continue;
            }
            if is_u(t) {
                if !plus {
                    self.err(
                        Diagnostic::error("E0211", "the input `u` is subtracted")
                            .at(t.span, "`u` with a minus sign")
                            .with_note("dynamics have the form ẋ = f(x, neighbours) + u")
                            .with_help("write `+ u`; the sign of the input is part of the model"),
                    );
                    *ok = false;
                }
                continue;
            }
            let gain = match &t.kind {
                ExprKind::Bin(BinOp::Mul, a, b) => is_u(a) || is_u(b),
                ExprKind::Bin(BinOp::Div, a, _) => is_u(a),
                _ => false,
            };
            if gain {
                self.err(
                    Diagnostic::error("E0210", "the input `u` has a gain")
                        .at(t.span, "`u` multiplied or divided")
                        .with_note(
                            "dynamics have the form ẋ = f(x, neighbours) + u: unit gain on `u`",
                        )
                        .with_help("scale `umax` instead of the input"),
                );
            } else {
                self.err(
                    Diagnostic::error("E0212", "the input `u` must be a term of its own")
                        .at(tu[0], "`u` inside a larger expression")
                        .with_label(t.span, "this term")
                        .with_note("dynamics have the form ẋ = f(x, neighbours) + u: `u` is added, not transformed")
                        .with_help("move `u` out as `... + u`"),
                );
            }
            *ok = false;
        }
        rest
    }

    /// The sum of the terms without `u` (`None` if there is none). Clears `ok` on an error.
    fn drift(&mut self, i: usize, rest: Vec<(bool, &Expr)>, ok: &mut bool) -> Option<DynExpr> {
        let mut f: Option<DynExpr> = None;
        for (plus, t) in rest {
            let te = self.dyn_expr(i, t);
            let Some(te) = te else {
                *ok = false;
                continue;
            };
            let acc = match f.take() {
                None if plus => {
                    f = Some(te);
                    continue;
                }
                None => {
                    let span = te.span;
                    f = Some(DynExpr {
                        ty: te.ty,
                        kind: DynKind::Neg(Box::new(te)),
                        span,
                    });
                    continue;
                }
                Some(acc) => acc,
            };
            if acc.ty != te.ty {
                self.err(
                    Diagnostic::error(
                        "E0201",
                        format!(
                            "cannot {} {} and {}",
                            if plus { "add" } else { "subtract" },
                            ty_name(acc.ty),
                            ty_name(te.ty)
                        ),
                    )
                    .at(acc.span.join(te.span), "in this sum")
                    .with_label(acc.span, ty_name(acc.ty))
                    .with_label(te.span, ty_name(te.ty))
                    .with_help("make a vector with `(A, B)`, or take a component with `.x`/`.y`"),
                );
                *ok = false;
                f = Some(acc);
                continue;
            }
            let span = acc.span.join(te.span);
            let ty = acc.ty;
            let kind = if plus {
                DynKind::Add(Box::new(acc), Box::new(te))
            } else {
                DynKind::Sub(Box::new(acc), Box::new(te))
            };
            f = Some(DynExpr { kind, ty, span });
        }
        f
    }

    fn dyn_expr(&mut self, i: usize, e: &Expr) -> Option<DynExpr> {
        if is_scalar_const(e, self) {
            let v = self.eval_const(e)?;
            return Some(DynExpr {
                kind: DynKind::Const(v.to_f64()),
                ty: Ty::Scalar,
                span: e.span,
            });
        }
        let span = e.span;
        let mk = |kind, ty| Some(DynExpr { kind, ty, span });
        match &e.kind {
            ExprKind::Num(q) => mk(DynKind::Const(CVal::Exact(*q).to_f64()), Ty::Scalar),
            ExprKind::Name(n) => self.dyn_name(i, n, span),
            ExprKind::Neg(a) => {
                let a = self.dyn_expr(i, a)?;
                let ty = a.ty;
                mk(DynKind::Neg(Box::new(a)), ty)
            }
            ExprKind::Tuple(parts) => self.dyn_tuple(i, parts, span),
            ExprKind::Comp(a, c) => {
                let a = self.dyn_expr(i, a)?;
                if a.ty != Ty::Vec2 {
                    self.err(
                        Diagnostic::error("E0205", "`.x`/`.y` of a scalar")
                            .at(span, "components exist only for vectors")
                            .with_label(a.span, "a scalar"),
                    );
                    return None;
                }
                mk(DynKind::Comp(Box::new(a), *c), Ty::Scalar)
            }
            ExprKind::Bin(BinOp::Pow, a, b) => {
                let base = self.dyn_expr(i, a);
                if !is_scalar_const(b, self) {
                    self.err(
                        Diagnostic::error(
                            "E0213",
                            "the exponent of `^` must be a constant integer",
                        )
                        .at(b.span, "not a constant")
                        .with_help("use `exp(y * log(x))` for a variable power"),
                    );
                    return None;
                }
                let v = self.eval_const(b)?;
                let n = self.exponent(v, b.span)?;
                let base = base?;
                let ty = base.ty;
                mk(DynKind::Pow(Box::new(base), n), ty)
            }
            ExprKind::Bin(op, a, b) => {
                let (a, b) = (self.dyn_expr(i, a), self.dyn_expr(i, b));
                self.dyn_bin(*op, a?, b?, span)
            }
            ExprKind::Call(f, args) => self.dyn_call(i, f, args, span),
        }
    }

    /// A vector `(a, b)` of two scalars (E0214, E0206).
    fn dyn_tuple(&mut self, i: usize, parts: &[Expr], span: Span) -> Option<DynExpr> {
        let typed: Vec<Option<DynExpr>> = parts.iter().map(|p| self.dyn_expr(i, p)).collect();
        if parts.len() != 2 {
            self.err(
                Diagnostic::error(
                    "E0214",
                    format!("a vector has two components, found {}", parts.len()),
                )
                .at(span, "not a 2-vector")
                .with_note("positions are in R²"),
            );
            return None;
        }
        let mut it = typed.into_iter();
        let (a, b) = (it.next().flatten()?, it.next().flatten()?);
        let mut bad = false;
        for c in [&a, &b] {
            if c.ty != Ty::Scalar {
                self.err(
                    Diagnostic::error("E0206", "a component of a vector must be a scalar")
                        .at(c.span, "a vector")
                        .with_label(span, "in this vector")
                        .with_help("take a component with `.x`/`.y`, or `norm(...)`"),
                );
                bad = true;
            }
        }
        if bad {
            return None;
        }
        Some(DynExpr {
            kind: DynKind::Vec(Box::new(a), Box::new(b)),
            ty: Ty::Vec2,
            span,
        })
    }

    /// `a op b` for `+`, `-`, `*`, `/` (E0201, E0202).
    fn dyn_bin(&mut self, op: BinOp, a: DynExpr, b: DynExpr, span: Span) -> Option<DynExpr> {
        let mk = |kind, ty| Some(DynExpr { kind, ty, span });
        match op {
            BinOp::Add | BinOp::Sub => {
                if a.ty != b.ty {
                    self.err(
                        Diagnostic::error(
                            "E0201",
                            format!(
                                "cannot {} {} and {}",
                                if op == BinOp::Add { "add" } else { "subtract" },
                                ty_name(a.ty),
                                ty_name(b.ty)
                            ),
                        )
                        .at(span, "in this sum")
                        .with_label(a.span, ty_name(a.ty))
                        .with_label(b.span, ty_name(b.ty))
                        .with_help(
                            "make a vector with `(A, B)`, or take a component with `.x`/`.y`",
                        ),
                    );
                    return None;
                }
                let ty = a.ty;
                let kind = if op == BinOp::Add {
                    DynKind::Add(Box::new(a), Box::new(b))
                } else {
                    DynKind::Sub(Box::new(a), Box::new(b))
                };
                mk(kind, ty)
            }
            BinOp::Mul => {
                let ty = if a.ty == Ty::Vec2 || b.ty == Ty::Vec2 {
                    Ty::Vec2
                } else {
                    Ty::Scalar
                };
                mk(DynKind::Mul(Box::new(a), Box::new(b)), ty)
            }
            _ => {
                if a.ty == Ty::Scalar && b.ty == Ty::Vec2 {
                    self.err(
                        Diagnostic::error("E0202", "cannot divide a scalar by a vector")
                            .at(span, "scalar / vector")
                            .with_label(b.span, "a vector")
                            .with_help("divide componentwise with `(s / v.x, s / v.y)`"),
                    );
                    return None;
                }
                let ty = a.ty;
                mk(DynKind::Div(Box::new(a), Box::new(b)), ty)
            }
        }
    }

    /// A call `f(args)` of a known function (E0204 and the arity and unknown-function errors).
    fn dyn_call(&mut self, i: usize, f: &Ident, args: &[Expr], span: Span) -> Option<DynExpr> {
        let mk = |kind, ty| Some(DynExpr { kind, ty, span });
        let typed: Vec<Option<DynExpr>> = args.iter().map(|a| self.dyn_expr(i, a)).collect();
        let name = f.name.as_str();
        let want = match name {
            "dot" => 2,
            n if FUNCS.contains(&n) || n == "norm" => 1,
            _ => {
                self.err(consts::unknown_function(name, f.span, false));
                return None;
            }
        };
        if args.len() != want {
            self.err(consts::arity(name, want, args.len(), f.span, span));
            return None;
        }
        let typed: Option<Vec<DynExpr>> = typed.into_iter().collect();
        let mut typed = typed?;
        if name == "norm" || name == "dot" {
            let mut bad = false;
            for a in &typed {
                if a.ty != Ty::Vec2 {
                    self.err(
                        Diagnostic::error("E0204", format!("`{name}` takes vectors"))
                            .at(a.span, "a scalar")
                            .with_label(f.span, "this function"),
                    );
                    bad = true;
                }
            }
            if bad {
                return None;
            }
            if name == "norm" {
                let a = typed.pop()?;
                return mk(DynKind::Norm(Box::new(a)), Ty::Scalar);
            }
            let b = typed.pop()?;
            let a = typed.pop()?;
            return mk(DynKind::Dot(Box::new(a), Box::new(b)), Ty::Scalar);
        }
        let a = typed.pop()?;
        let ty = a.ty;
        mk(DynKind::Func(func(name)?, Box::new(a)), ty)
    }

    fn dyn_name(&mut self, i: usize, n: &str, span: Span) -> Option<DynExpr> {
        let mk = |kind| {
            Some(DynExpr {
                kind,
                ty: Ty::Vec2,
                span,
            })
        };
        if n == "x" {
            return mk(DynKind::SelfPos);
        }
        if n == "u" {
            // Reported by the form check.
            return None;
        }
        if let Some(&j) = self.agent_index.get(n) {
            if j == i {
                self.err(
                    Diagnostic::error("E0119", format!("agent `{n}` names itself in its dynamics"))
                        .at(span, "the agent's own position")
                        .with_help("write `x` for the agent's own position"),
                );
                return None;
            }
            if let Ok(slot) = self.facts[i].neighbours.binary_search(&j) {
                return mk(DynKind::Neighbour(slot));
            }
            let (fi, fj) = (&self.facts[i], &self.facts[j]);
            if fi.start_outside || fj.start_outside || self.neighbours_unknown {
                return None; // a knock-on of E0316/E0317 on a start, or of E0339
            }
            let (Some(pi), Some(pj), Some(ri), Some(rj)) =
                (fi.start, fj.start, fi.sensing, fj.sensing)
            else {
                return None; // an error was reported on the start or sensing radius
            };
            let d = ((pi[0] - pj[0]).powi(2) + (pi[1] - pj[1]).powi(2)).sqrt();
            let me = self.agent_items[i].name.name.clone();
            let mut diag = Diagnostic::error(
                "E0118",
                format!("agent `{me}` is coupled to `{n}`, which is not its neighbour"),
            )
            .at(span, "not a neighbour")
            .with_label(fj.start_span, format!("`{n}` starts here"))
            .with_label(fi.start_span, format!("`{me}` starts here"))
            .with_note(format!(
                "their starts are {d:.4} apart, more than the sensing radius {} (the smaller of {ri} and {rj})",
                ri.min(rj)
            ))
            .with_note("the dynamics may name only neighbours (Assumption 1)");
            diag = diag.with_help("move the starts closer or raise `sensing` of both agents");
            self.err(diag);
            return None;
        }
        if self.let_index.contains_key(n) || n == "rh" || n == "pi" {
            let v = self.eval_const(&Expr {
                kind: ExprKind::Name(n.to_string()),
                span,
            })?;
            return Some(DynExpr {
                kind: DynKind::Const(v.to_f64()),
                ty: Ty::Scalar,
                span,
            });
        }
        let mut d = Diagnostic::error("E0117", format!("unknown name `{n}` in dynamics"))
            .at(span, "not defined")
            .with_note("dynamics may use `x` (own position), `u` (input), neighbours by name and constants");
        let cands: Vec<&str> = self
            .agent_items
            .iter()
            .map(|a| a.name.name.as_str())
            .chain(self.let_items.iter().map(|l| l.name.name.as_str()))
            .chain(["x", "u", "rh", "pi"])
            .collect();
        if n == "y" {
            d = d.with_help("the position is `x`; its components are `x.x` and `x.y`");
        } else if let Some(s) = crate::suggest::suggest(n, cands) {
            d = d.with_help(format!("did you mean `{s}`?"));
        }
        self.err(d);
        None
    }
}
