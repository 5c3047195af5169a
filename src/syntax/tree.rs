//! pest pairs to the AST.

use super::Rule;
use crate::ast::*;
use crate::diag::Diagnostic;
use crate::rational;
use crate::span::Span;
use pest::iterators::Pair;
use pest::pratt_parser::{Assoc, Op, PrattParser};
use std::cell::RefCell;
use std::sync::OnceLock;

/// The diagnostic for a parse tree that does not have the shape the grammar promises (a bug).
pub fn internal(start: usize, end: usize) -> Diagnostic {
    Diagnostic::error("E0001", "internal error: unexpected parse tree")
        .at(Span::new(start, end), "here")
        .with_note("this is a bug in mitlc; please report it with the input")
}

fn pratt() -> &'static PrattParser<Rule> {
    static P: OnceLock<PrattParser<Rule>> = OnceLock::new();
    P.get_or_init(|| {
        PrattParser::new()
            .op(Op::infix(Rule::add, Assoc::Left) | Op::infix(Rule::sub, Assoc::Left))
            .op(Op::infix(Rule::mul, Assoc::Left) | Op::infix(Rule::div, Assoc::Left))
            .op(Op::prefix(Rule::neg))
            .op(Op::infix(Rule::pow, Assoc::Right))
            .op(Op::postfix(Rule::comp))
    })
}

/// Token rules that carry no content.
fn is_token(r: Rule) -> bool {
    use Rule::*;
    matches!(
        r,
        semi | eq
            | comma
            | lbrace
            | rbrace
            | lparen
            | rparen
            | lbrack
            | rbrack
            | times
            | bar
            | kw_let
            | kw_workspace
            | kw_timing
            | kw_controller
            | kw_limits
            | kw_region
            | kw_agent
            | kw_label
            | kw_task
            | kw_cells
            | kw_box
            | kw_disk
            | kw_polygon
            | kw_center
            | kw_radius
    )
}

pub struct Builder {
    base: usize,
    errors: RefCell<Vec<Diagnostic>>,
}

impl Builder {
    pub fn new(base: usize) -> Builder {
        Builder {
            base,
            errors: RefCell::new(Vec::new()),
        }
    }

    pub fn into_errors(self) -> Vec<Diagnostic> {
        self.errors.into_inner()
    }

    fn span(&self, p: &Pair<Rule>) -> Span {
        let s = p.as_span();
        Span::new(self.base + s.start(), self.base + s.end())
    }

    fn fail<T>(&self, p: &Pair<Rule>) -> Option<T> {
        let s = self.span(p);
        self.errors.borrow_mut().push(internal(s.start, s.end));
        None
    }

    /// The content children of a pair (tokens filtered out).
    fn kids<'a>(&self, p: Pair<'a, Rule>) -> Vec<Pair<'a, Rule>> {
        p.into_inner().filter(|c| !is_token(c.as_rule())).collect()
    }

    fn ident(&self, p: Pair<Rule>) -> Ident {
        Ident {
            name: p.as_str().to_string(),
            span: self.span(&p),
        }
    }

    pub fn item(&self, p: Pair<Rule>) -> Option<Item> {
        let span = self.span(&p);
        let rule = p.as_rule();
        match rule {
            Rule::let_item => {
                let mut k = self.kids(p).into_iter();
                let (Some(n), Some(e)) = (k.next(), k.next()) else {
                    return self.fail_span(span);
                };
                Some(Item::Let(LetItem {
                    name: self.ident(n),
                    value: self.expr(e)?,
                    span,
                }))
            }
            Rule::workspace_block
            | Rule::timing_block
            | Rule::controller_block
            | Rule::limits_block => {
                let kind = match rule {
                    Rule::workspace_block => BlockKind::Workspace,
                    Rule::timing_block => BlockKind::Timing,
                    Rule::controller_block => BlockKind::Controller,
                    _ => BlockKind::Limits,
                };
                Some(Item::Block(self.block(kind, p)?))
            }
            Rule::region_item => {
                let mut k = self.kids(p).into_iter();
                let (Some(n), Some(r)) = (k.next(), k.next()) else {
                    return self.fail_span(span);
                };
                Some(Item::Region(RegionItem {
                    name: self.ident(n),
                    region: self.region(r)?,
                    span,
                }))
            }
            Rule::agent_item => {
                let mut k = self.kids(p).into_iter();
                let Some(n) = k.next() else {
                    return self.fail_span(span);
                };
                let name = self.ident(n);
                let mut stmts = Vec::new();
                let mut ok = true;
                for s in k {
                    match self.agent_stmt(s) {
                        Some(st) => stmts.push(st),
                        None => ok = false,
                    }
                }
                ok.then_some(Item::Agent(AgentItem { name, stmts, span }))
            }
            _ => self.fail(&p),
        }
    }

    fn fail_span<T>(&self, s: Span) -> Option<T> {
        self.errors.borrow_mut().push(internal(s.start, s.end));
        None
    }

    /// `KEYWORD { entries }` (the keyword pair is the first child).
    fn block(&self, kind: BlockKind, p: Pair<Rule>) -> Option<Block> {
        let span = self.span(&p);
        let mut inner = p.into_inner();
        let kw = inner.next()?;
        let kw_span = self.span(&kw);
        let body = inner.find(|c| c.as_rule() == Rule::block)?;
        let mut entries = Vec::new();
        let mut ok = true;
        for e in self.kids(body) {
            match self.entry(e) {
                Some(en) => entries.push(en),
                None => ok = false,
            }
        }
        ok.then_some(Block {
            kind,
            kw_span,
            entries,
            span,
        })
    }

    fn entry(&self, p: Pair<Rule>) -> Option<Entry> {
        let span = self.span(&p);
        let mut k = self.kids(p).into_iter();
        let (Some(key), Some(v)) = (k.next(), k.next()) else {
            return self.fail_span(span);
        };
        let key = self.ident(key);
        let value = match v.as_rule() {
            Rule::box2 => {
                let s = self.span(&v);
                let es = self.exprs(v)?;
                let arr: [Expr; 4] = es.try_into().ok()?;
                Value::Box2(arr, s)
            }
            Rule::word_value => Value::Word(self.ident(v)),
            Rule::expr => Value::Expr(self.expr(v)?),
            _ => return self.fail(&v),
        };
        Some(Entry { key, value, span })
    }

    fn exprs(&self, p: Pair<Rule>) -> Option<Vec<Expr>> {
        let mut out = Vec::new();
        let mut ok = true;
        for c in self.kids(p) {
            match self.expr(c) {
                Some(e) => out.push(e),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    fn agent_stmt(&self, p: Pair<Rule>) -> Option<AgentStmt> {
        let span = self.span(&p);
        match p.as_rule() {
            Rule::entry => Some(AgentStmt::Entry(self.entry(p)?)),
            Rule::label_stmt => {
                let mut k = self.kids(p).into_iter();
                let (Some(n), Some(r)) = (k.next(), k.next()) else {
                    return self.fail_span(span);
                };
                Some(AgentStmt::Label {
                    name: self.ident(n),
                    region: self.region(r)?,
                    span,
                })
            }
            Rule::task_stmt => {
                let f = self.kids(p).into_iter().next()?;
                Some(AgentStmt::Task {
                    formula: self.formula(f)?,
                    span,
                })
            }
            Rule::agent_controller => {
                Some(AgentStmt::Controller(self.block(BlockKind::Controller, p)?))
            }
            _ => self.fail(&p),
        }
    }

    // ---- regions ---------------------------------------------------------------------------

    fn region(&self, p: Pair<Rule>) -> Option<Region> {
        let span = self.span(&p);
        match p.as_rule() {
            Rule::region => {
                let mut parts = Vec::new();
                for c in self.kids(p) {
                    parts.push(self.region(c)?);
                }
                if parts.len() == 1 {
                    let mut r = parts.pop()?;
                    r.span = span;
                    Some(r)
                } else {
                    Some(Region {
                        kind: RegionKind::Union(parts),
                        span,
                    })
                }
            }
            Rule::cells => Some(Region {
                kind: RegionKind::Cells(self.points(p)?),
                span,
            }),
            Rule::polygon => Some(Region {
                kind: RegionKind::Polygon(self.points(p)?),
                span,
            }),
            Rule::box_region => {
                let es = self.exprs(p)?;
                let arr: [Expr; 4] = es.try_into().ok()?;
                Some(Region {
                    kind: RegionKind::Box(arr),
                    span,
                })
            }
            Rule::disk => {
                let mut k = self.kids(p).into_iter();
                let (Some(c), Some(r)) = (k.next(), k.next()) else {
                    return self.fail_span(span);
                };
                Some(Region {
                    kind: RegionKind::Disk {
                        center: self.point(c)?,
                        radius: self.expr(r)?,
                    },
                    span,
                })
            }
            Rule::region_name => {
                let n = p.into_inner().next()?;
                Some(Region {
                    kind: RegionKind::Name(self.ident(n)),
                    span,
                })
            }
            _ => self.fail(&p),
        }
    }

    fn points(&self, p: Pair<Rule>) -> Option<Vec<Point>> {
        let mut out = Vec::new();
        for c in self.kids(p) {
            out.push(self.point(c)?);
        }
        Some(out)
    }

    fn point(&self, p: Pair<Rule>) -> Option<Point> {
        let span = self.span(&p);
        let mut es = self.exprs(p)?.into_iter();
        let (Some(x), Some(y)) = (es.next(), es.next()) else {
            return self.fail_span(span);
        };
        Some(Point { x, y, span })
    }

    // ---- expressions -----------------------------------------------------------------------

    pub fn expr(&self, p: Pair<Rule>) -> Option<Expr> {
        if p.as_rule() != Rule::expr {
            return self.fail(&p);
        }
        pratt()
            .map_primary(|q| self.primary(q))
            .map_prefix(|op, rhs| {
                let rhs = rhs?;
                let s = self.span(&op).join(rhs.span);
                Some(Expr {
                    kind: ExprKind::Neg(Box::new(rhs)),
                    span: s,
                })
            })
            .map_postfix(|lhs, op| {
                let lhs = lhs?;
                let s = lhs.span.join(self.span(&op));
                let c = if op.as_str().ends_with('x') { 0 } else { 1 };
                Some(Expr {
                    kind: ExprKind::Comp(Box::new(lhs), c),
                    span: s,
                })
            })
            .map_infix(|lhs, op, rhs| {
                let (lhs, rhs) = (lhs?, rhs?);
                let bop = match op.as_rule() {
                    Rule::add => BinOp::Add,
                    Rule::sub => BinOp::Sub,
                    Rule::mul => BinOp::Mul,
                    Rule::div => BinOp::Div,
                    _ => BinOp::Pow,
                };
                let s = lhs.span.join(rhs.span);
                Some(Expr {
                    kind: ExprKind::Bin(bop, Box::new(lhs), Box::new(rhs)),
                    span: s,
                })
            })
            .parse(p.into_inner())
    }

    fn primary(&self, p: Pair<Rule>) -> Option<Expr> {
        let span = self.span(&p);
        match p.as_rule() {
            Rule::number => {
                match rational::parse_decimal(p.as_str()) {
                    Some(v) => Some(Expr {
                        kind: ExprKind::Num(v),
                        span,
                    }),
                    None => {
                        self.errors.borrow_mut().push(
                        Diagnostic::error(
                            "E0003",
                            format!("number `{}` cannot be represented exactly", p.as_str()),
                        )
                        .at(span, "too large or too precise")
                        .with_note("numbers are exact rationals with 128-bit numerator and denominator")
                        .with_help("write it with fewer digits, or use a `let` with arithmetic"),
                    );
                        None
                    }
                }
            }
            Rule::name => Some(Expr {
                kind: ExprKind::Name(p.as_str().to_string()),
                span,
            }),
            Rule::call => {
                let mut k = self.kids(p).into_iter();
                let f = k.next()?;
                let f = self.ident(f);
                let mut args = Vec::new();
                let mut ok = true;
                for a in k {
                    match self.expr(a) {
                        Some(e) => args.push(e),
                        None => ok = false,
                    }
                }
                ok.then_some(Expr {
                    kind: ExprKind::Call(f, args),
                    span,
                })
            }
            Rule::tuple => {
                let mut es = self.exprs(p)?;
                if es.len() == 1 {
                    let mut e = es.pop()?;
                    e.span = span;
                    Some(e)
                } else {
                    Some(Expr {
                        kind: ExprKind::Tuple(es),
                        span,
                    })
                }
            }
            _ => self.fail(&p),
        }
    }

    // ---- formulas --------------------------------------------------------------------------

    pub fn formula(&self, p: Pair<Rule>) -> Option<Formula> {
        let span = self.span(&p);
        match p.as_rule() {
            Rule::formula | Rule::f_paren => {
                let c = self.kids(p).into_iter().next()?;
                let mut f = self.formula(c)?;
                if f.span.start > span.start || f.span.end < span.end {
                    // Keep the parentheses in the span of a parenthesized formula.
                    f.span = span;
                }
                Some(f)
            }
            Rule::f_imp => {
                let mut k = p.into_inner();
                let a = self.formula(k.next()?)?;
                match (k.next(), k.next()) {
                    (Some(_op), Some(b)) => {
                        let b = self.formula(b)?;
                        Some(Formula {
                            kind: FormulaKind::Implies(Box::new(a), Box::new(b)),
                            span,
                        })
                    }
                    _ => Some(a),
                }
            }
            Rule::f_or | Rule::f_and => {
                let is_or = p.as_rule() == Rule::f_or;
                let mut acc: Option<Formula> = None;
                for c in p.into_inner() {
                    if matches!(c.as_rule(), Rule::or_op | Rule::and_op) {
                        continue;
                    }
                    let f = self.formula(c)?;
                    acc = Some(match acc {
                        None => f,
                        Some(a) => {
                            let s = a.span.join(f.span);
                            let kind = if is_or {
                                FormulaKind::Or(Box::new(a), Box::new(f))
                            } else {
                                FormulaKind::And(Box::new(a), Box::new(f))
                            };
                            Formula { kind, span: s }
                        }
                    });
                }
                acc
            }
            Rule::f_until => {
                let mut k = p.into_inner();
                let a = self.formula(k.next()?)?;
                let Some(op) = k.next() else { return Some(a) };
                let op_span = self.span(&op);
                let mut iv = None;
                let mut rhs = None;
                for c in k {
                    match c.as_rule() {
                        Rule::interval => iv = Some(self.interval(c)?),
                        _ => rhs = Some(self.formula(c)?),
                    }
                }
                let b = rhs?;
                Some(Formula {
                    kind: FormulaKind::Until(op_span, iv, Box::new(a), Box::new(b)),
                    span,
                })
            }
            Rule::f_unary => {
                let mut k = p.into_inner();
                let first = k.next()?;
                match first.as_rule() {
                    Rule::not_op => {
                        let a = self.formula(k.next()?)?;
                        Some(Formula {
                            kind: FormulaKind::Not(Box::new(a)),
                            span,
                        })
                    }
                    Rule::ev_op | Rule::al_op | Rule::nx_op => {
                        let op_span = self.span(&first);
                        let mut iv = None;
                        let mut sub = None;
                        for c in k {
                            match c.as_rule() {
                                Rule::interval => iv = Some(self.interval(c)?),
                                _ => sub = Some(Box::new(self.formula(c)?)),
                            }
                        }
                        let sub = sub?;
                        let kind = match first.as_rule() {
                            Rule::ev_op => FormulaKind::Eventually(op_span, iv, sub),
                            Rule::al_op => FormulaKind::Always(op_span, iv, sub),
                            _ => FormulaKind::Next(op_span, iv, sub),
                        };
                        Some(Formula { kind, span })
                    }
                    _ => self.formula(first),
                }
            }
            Rule::kw_true => Some(Formula {
                kind: FormulaKind::True,
                span,
            }),
            Rule::kw_false => Some(Formula {
                kind: FormulaKind::False,
                span,
            }),
            Rule::prop => Some(Formula {
                kind: FormulaKind::Prop(p.as_str().to_string()),
                span,
            }),
            _ => self.fail(&p),
        }
    }

    fn interval(&self, p: Pair<Rule>) -> Option<Interval> {
        let span = self.span(&p);
        let mut lo_closed = true;
        let mut hi_closed = true;
        let mut bounds = Vec::new();
        for c in p.into_inner() {
            match c.as_rule() {
                Rule::lo_closed => lo_closed = true,
                Rule::lo_open => lo_closed = false,
                Rule::hi_closed => hi_closed = true,
                Rule::hi_open => hi_closed = false,
                Rule::bound => {
                    let b = c.into_inner().next()?;
                    bounds.push(match b.as_rule() {
                        Rule::inf => Bound::Inf(self.span(&b)),
                        _ => Bound::Expr(self.expr(b)?),
                    });
                }
                _ => {}
            }
        }
        let mut it = bounds.into_iter();
        let (Some(lo), Some(hi)) = (it.next(), it.next()) else {
            return self.fail_span(span);
        };
        Some(Interval {
            lo,
            lo_closed,
            hi,
            hi_closed,
            span,
        })
    }
}
