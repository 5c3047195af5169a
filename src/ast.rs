//! The syntax tree of a `.mitlsys` file, as written, with byte spans. Built by
//! [`crate::syntax::parse`], consumed by [`crate::check`].

use crate::rational::Q;
use crate::span::Span;

/// A name as written.
#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Default)]
pub struct File {
    pub items: Vec<Item>,
}

// Items are few and short-lived; boxing them would only add noise.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    Let(LetItem),
    Block(Block),
    Region(RegionItem),
    Agent(AgentItem),
}

#[derive(Clone, Debug, PartialEq)]
pub struct LetItem {
    pub name: Ident,
    pub value: Expr,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum BlockKind {
    Workspace,
    Timing,
    Controller,
    Limits,
}

impl BlockKind {
    pub fn name(self) -> &'static str {
        match self {
            BlockKind::Workspace => "workspace",
            BlockKind::Timing => "timing",
            BlockKind::Controller => "controller",
            BlockKind::Limits => "limits",
        }
    }
}

/// `workspace { ... }`, `timing { ... }`, `controller { ... }` or `limits { ... }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    pub kind: BlockKind,
    /// The keyword.
    pub kw_span: Span,
    pub entries: Vec<Entry>,
    pub span: Span,
}

/// `key = value;`
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    pub key: Ident,
    pub value: Value,
    pub span: Span,
}

#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Expr(Expr),
    /// `[A, B] x [C, D]`.
    Box2([Expr; 4], Span),
    /// `nominal` or `lipschitz`.
    Word(Ident),
}

impl Value {
    pub fn span(&self) -> Span {
        match self {
            Value::Expr(e) => e.span,
            Value::Box2(_, s) => *s,
            Value::Word(w) => w.span,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct RegionItem {
    pub name: Ident,
    pub region: Region,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct AgentItem {
    pub name: Ident,
    pub stmts: Vec<AgentStmt>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum AgentStmt {
    Entry(Entry),
    Label {
        name: Ident,
        region: Region,
        span: Span,
    },
    Task {
        formula: Formula,
        /// The whole statement.
        span: Span,
    },
    Controller(Block),
}

/// A point `(X, Y)` in a region.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub x: Expr,
    pub y: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    pub kind: RegionKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum RegionKind {
    Cells(Vec<Point>),
    Box([Expr; 4]),
    Disk { center: Point, radius: Expr },
    Polygon(Vec<Point>),
    Name(Ident),
    Union(Vec<Region>),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

impl BinOp {
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// A number literal, exact.
    Num(Q),
    Name(String),
    Call(Ident, Vec<Expr>),
    /// `(E1, E2, ...)` with at least two elements (one element is a parenthesized expression).
    Tuple(Vec<Expr>),
    Neg(Box<Expr>),
    Bin(BinOp, Box<Expr>, Box<Expr>),
    /// `E.x` (0) or `E.y` (1).
    Comp(Box<Expr>, u8),
}

/// An interval bound: a constant expression or `inf`.
#[derive(Clone, Debug, PartialEq)]
pub enum Bound {
    Inf(Span),
    Expr(Expr),
}

impl Bound {
    pub fn span(&self) -> Span {
        match self {
            Bound::Inf(s) => *s,
            Bound::Expr(e) => e.span,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Interval {
    pub lo: Bound,
    pub lo_closed: bool,
    pub hi: Bound,
    pub hi_closed: bool,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Formula {
    pub kind: FormulaKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum FormulaKind {
    True,
    False,
    Prop(String),
    Not(Box<Formula>),
    And(Box<Formula>, Box<Formula>),
    Or(Box<Formula>, Box<Formula>),
    Implies(Box<Formula>, Box<Formula>),
    /// The span of the operator keyword comes with the optional interval.
    Next(Span, Option<Interval>, Box<Formula>),
    Eventually(Span, Option<Interval>, Box<Formula>),
    Always(Span, Option<Interval>, Box<Formula>),
    Until(Span, Option<Interval>, Box<Formula>, Box<Formula>),
}
