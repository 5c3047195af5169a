//! Syntax errors in the language's words: pest's expected rules become "`;`", "an expression",
//! "a formula", ..., with the statement they belong to where that helps.

use super::lex;
use super::Rule;
use crate::diag::Diagnostic;
use crate::span::Span;
use pest::error::{Error, ErrorVariant, InputLocation};
use std::collections::BTreeSet;

/// The keywords of the language (docs/language.md), which cannot be names.
pub const KEYWORDS: [&str; 33] = [
    "let",
    "workspace",
    "timing",
    "controller",
    "limits",
    "region",
    "agent",
    "start",
    "sensing",
    "umax",
    "label",
    "dynamics",
    "task",
    "cells",
    "box",
    "disk",
    "polygon",
    "center",
    "radius",
    "diag",
    "nominal",
    "lipschitz",
    "true",
    "false",
    "inf",
    "F",
    "G",
    "X",
    "U",
    "eventually",
    "always",
    "next",
    "until",
];

const ITEMS: &str =
    "an item (`let`, `workspace`, `timing`, `controller`, `limits`, `region` or `agent`)";

/// Absolute byte position of a pest error in the whole text.
pub fn error_pos(base: usize, e: &Error<Rule>) -> usize {
    base + match e.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    }
}

#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug)]
enum Expect {
    Semi,
    Eq,
    Comma,
    LBrace,
    RBrace,
    LParen,
    RParen,
    LBrack,
    RBrack,
    Times,
    Item,
    Statement,
    Entry,
    Name,
    Key,
    Expr,
    Formula,
    Interval,
    Bound,
    HiBracket,
    Region,
    Center,
    Radius,
    Point,
    Box2,
    Component,
    End,
    Operator,
    FormulaOperator,
}

impl Expect {
    fn text(self) -> &'static str {
        match self {
            Expect::Semi => "`;`",
            Expect::Eq => "`=`",
            Expect::Comma => "`,`",
            Expect::LBrace => "`{`",
            Expect::RBrace => "`}`",
            Expect::LParen => "`(`",
            Expect::RParen => "`)`",
            Expect::LBrack => "`[`",
            Expect::RBrack => "`]`",
            Expect::Times => "`x`",
            Expect::Item => ITEMS,
            Expect::Statement => "a statement (`start`, `sensing`, `umax`, `label`, `dynamics`, `task` or `controller`)",
            Expect::Entry => "a setting `KEY = VALUE;`",
            Expect::Name => "a name",
            Expect::Key => "a key",
            Expect::Expr => "an expression",
            Expect::Formula => "a formula",
            Expect::Interval => "an interval",
            Expect::Bound => "an interval bound (a constant or `inf`)",
            Expect::HiBracket => "`]` or `)`",
            Expect::Region => "a region (`cells`, `box`, `disk`, `polygon` or a region name)",
            Expect::Center => "`center`",
            Expect::Radius => "`radius`",
            Expect::Point => "a point `(X, Y)`",
            Expect::Box2 => "`[XMIN, XMAX] x [YMIN, YMAX]`",
            Expect::Component => "`x` or `y`",
            Expect::End => "the end of the input",
            Expect::Operator => "an operator",
            Expect::FormulaOperator => "a formula operator",
        }
    }
}

fn classify(r: Rule, in_agent: bool) -> Option<Expect> {
    use Rule::*;
    Some(match r {
        semi => Expect::Semi,
        eq => Expect::Eq,
        comma => Expect::Comma,
        lbrace => Expect::LBrace,
        rbrace => Expect::RBrace,
        lparen => Expect::LParen,
        rparen => Expect::RParen,
        lbrack => Expect::LBrack,
        rbrack => Expect::RBrack,
        times => Expect::Times,
        kw_let | kw_workspace | kw_timing | kw_limits | kw_region | kw_agent | let_item
        | workspace_block | timing_block | controller_block | limits_block | region_item
        | agent_item => Expect::Item,
        kw_controller => {
            if in_agent {
                Expect::Statement
            } else {
                Expect::Item
            }
        }
        kw_label | kw_task | label_stmt | task_stmt | agent_controller => Expect::Statement,
        entry => {
            if in_agent {
                Expect::Statement
            } else {
                Expect::Entry
            }
        }
        word => Expect::Key,
        ident => Expect::Name,
        expr | number | call | tuple | name | neg => Expect::Expr,
        add | sub | mul | div | pow | comp => Expect::Operator,
        comp_name => Expect::Component,
        formula | f_imp | f_or | f_and | f_until | f_unary | f_paren | prop | kw_true
        | kw_false | not_op | ev_op | al_op | nx_op => Expect::Formula,
        imp_op | or_op | and_op | until_op => Expect::FormulaOperator,
        interval | lo_closed | lo_open => Expect::Interval,
        bound | inf => Expect::Bound,
        hi_closed | hi_open => Expect::HiBracket,
        region | cells | kw_cells | box_region | kw_box | disk | kw_disk | polygon | kw_polygon
        | region_name | bar => Expect::Region,
        kw_center => Expect::Center,
        kw_radius => Expect::Radius,
        point => Expect::Point,
        box2 | word_value => Expect::Box2,
        EOI => Expect::End,
        _ => return None,
    })
}

/// Characters that can start or continue some token of the language.
fn is_known_char(c: char) -> bool {
    c.is_ascii_alphanumeric()
        || c.is_whitespace()
        || "_;=,{}()[]|+-*/^.!&<>".contains(c)
        || "¬◇□○∧∨→∞×·\u{FEFF}".contains(c)
}

/// What is at `pos`, for "found ...".
fn found(src: &str, pos: usize) -> (String, Span) {
    let Some(rest) = src.get(pos..) else {
        return (
            "the end of the file".into(),
            Span::new(src.len(), src.len()),
        );
    };
    let Some(c) = rest.chars().next() else {
        return ("the end of the file".into(), Span::new(pos, pos));
    };
    if let Some(w) = lex::word_at(src, pos) {
        return (format!("`{w}`"), Span::new(pos, pos + w.len()));
    }
    if c.is_ascii_digit() {
        let n = rest
            .find(|ch: char| !(ch.is_ascii_alphanumeric() || ch == '.'))
            .unwrap_or(rest.len());
        return (format!("`{}`", &rest[..n]), Span::new(pos, pos + n));
    }
    let len = c.len_utf8();
    for op in ["&&", "||", "->"] {
        if rest.starts_with(op) {
            return (format!("`{op}`"), Span::new(pos, pos + 2));
        }
    }
    (format!("`{c}`"), Span::new(pos, pos + len))
}

/// The end of the last token before `pos` (skipping whitespace and comments backwards, roughly).
fn prev_token_end(src: &str, lower: usize, pos: usize) -> usize {
    let b = src.as_bytes();
    let mut i = pos.min(b.len());
    // Walk back over whitespace; comments on their own lines are skipped line by line.
    loop {
        while i > lower && (b[i - 1] as char).is_ascii_whitespace() {
            i -= 1;
        }
        // A `//` comment ending at i: find the line start and check for `//`.
        let line_start = src[..i].rfind('\n').map(|k| k + 1).unwrap_or(0).max(lower);
        match src[line_start..i].find("//") {
            Some(k) if line_start + k < i && line_start + k >= lower => {
                let new_i = line_start + k;
                if new_i == i {
                    break;
                }
                i = new_i;
            }
            _ => break,
        }
    }
    while i > 0 && !src.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The `inf` or `∞` at `pos` or just before it (the parser stops after `inf`, which it reads
/// as the start of a call).
fn infinity_at(src: &str, item_start: usize, pos: usize) -> Option<Span> {
    let rest = src.get(pos..)?;
    if rest.starts_with('∞') {
        return Some(Span::new(pos, pos + '∞'.len_utf8()));
    }
    if lex::word_at(src, pos) == Some("inf") {
        return Some(Span::new(pos, pos + 3));
    }
    let end = prev_token_end(src, item_start, pos);
    let start = end.checked_sub(3)?;
    // `start` may fall inside a character (then the three bytes are not `inf`).
    let before_ok = !src
        .get(..start)?
        .chars()
        .next_back()
        .is_some_and(|c| c.is_alphanumeric() || c == '_');
    (src.get(start..end) == Some("inf") && before_ok).then(|| Span::new(start, end))
}

/// "the value of `sensing`", from the statement that contains `pos` in the item at `start`.
fn statement_context(src: &str, start: usize, pos: usize) -> Option<String> {
    let text = src.get(start..pos)?;
    let cut = text.rfind([';', '{', '}']).map(|k| k + 1).unwrap_or(0);
    let stmt = text[cut..].trim_start();
    let mut words = stmt.split(|c: char| c.is_whitespace() || c == '=');
    let w1 = words.find(|w| !w.is_empty())?;
    let eq_pos = stmt.find('=')?;
    let head: Vec<&str> = stmt[..eq_pos].split_whitespace().collect();
    match (w1, head.as_slice()) {
        ("let", [_, name]) => Some(format!("the value of `{name}`")),
        ("label", [_, name]) => Some(format!("the region of label `{name}`")),
        ("region", [_, name]) => Some(format!("the definition of region `{name}`")),
        ("task", [_]) => Some("the task formula".into()),
        (_, [key]) if key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') => {
            Some(format!("the value of `{key}`"))
        }
        _ => None,
    }
}

fn join_or(items: &[&str]) -> String {
    match items {
        [] => String::new(),
        [a] => a.to_string(),
        [init @ .., last] => format!("{} or {}", init.join(", "), last),
    }
}

/// Whether the item at `start` is an agent block (for "statement" vs "setting").
fn in_agent(src: &str, start: usize) -> bool {
    lex::word_at(src, start) == Some("agent")
}

/// One syntax error. `base` is where the parsed text starts in `src`, `item_start` where the
/// item being parsed starts.
pub fn syntax_error(src: &str, base: usize, item_start: usize, e: &Error<Rule>) -> Diagnostic {
    let pos = error_pos(base, e).min(src.len());
    let mut expected = expected_of(src, item_start, e);
    let (found_text, found_span) = found(src, pos);
    let at = At {
        src,
        pos,
        item_start,
        found_text,
        found_span,
    };

    if let Some(d) = unknown_char(&at)
        .or_else(|| infinity(&at, &expected))
        .or_else(|| keyword_as_name(&at, &expected))
        .or_else(|| unknown_item(&at, &expected))
    {
        return d;
    }
    let list = expected_list(&mut expected);
    if let Some(d) = end_of_input(&at, &list) {
        return d;
    }
    if expected.contains(&Expect::Semi) {
        return missing_semi(&at, &list);
    }
    unexpected(&at, &expected, &list)
}

/// Where a syntax error is and what was found there: what the steps of [`syntax_error`] share.
struct At<'a> {
    src: &'a str,
    pos: usize,
    item_start: usize,
    found_text: String,
    found_span: Span,
}

/// What pest expected at the error, in the language's words.
fn expected_of(src: &str, item_start: usize, e: &Error<Rule>) -> BTreeSet<Expect> {
    let agent = in_agent(src, item_start);
    let mut expected: BTreeSet<Expect> = BTreeSet::new();
    if let ErrorVariant::ParsingError { positives, .. } = &e.variant {
        for r in positives {
            if let Some(x) = classify(*r, agent) {
                expected.insert(x);
            }
        }
    }
    expected
}

/// Unknown character.
fn unknown_char(at: &At) -> Option<Diagnostic> {
    let c = at.src.get(at.pos..).and_then(|r| r.chars().next())?;
    (!is_known_char(c)).then(|| {
        Diagnostic::error("E0004", format!("unexpected character `{c}`"))
            .at(at.found_span, "not part of the language")
            .with_note("comments start with `//` or `/*`")
    })
}

/// `inf` or `∞` where a value is expected: only interval bounds of formulas may be infinite.
fn infinity(at: &At, expected: &BTreeSet<Expect>) -> Option<Diagnostic> {
    let in_formula = [
        Expect::Bound,
        Expect::Interval,
        Expect::HiBracket,
        Expect::Formula,
        Expect::FormulaOperator,
    ]
    .iter()
    .any(|x| expected.contains(x));
    // (Where a name is expected, `inf` is a keyword used as a name: E0006 below.)
    if in_formula || expected.contains(&Expect::Name) {
        return None;
    }
    let span = infinity_at(at.src, at.item_start, at.pos)?;
    let mut d = Diagnostic::error("E0010", "a finite number is required here, not infinity")
        .at(span, "infinite")
        .with_note("`inf` and `∞` may only close an interval of a formula, as in `F[0, inf) p`");
    if let Some(c) = statement_context(at.src, at.item_start, span.start) {
        d = d.with_help(format!("give {c} as a finite number"));
    }
    Some(d)
}

/// A keyword where a name is expected.
fn keyword_as_name(at: &At, expected: &BTreeSet<Expect>) -> Option<Diagnostic> {
    if !expected.contains(&Expect::Name) {
        return None;
    }
    let w = lex::word_at(at.src, at.pos)?;
    KEYWORDS.contains(&w).then(|| {
        Diagnostic::error(
            "E0006",
            format!("`{w}` is a keyword and cannot be used as a name"),
        )
        .at(at.found_span, "keyword")
        .with_help(format!("choose another name, e.g. `{w}_1`"))
    })
}

/// An unknown word where an item is expected.
fn unknown_item(at: &At, expected: &BTreeSet<Expect>) -> Option<Diagnostic> {
    if !(expected.contains(&Expect::Item) && at.pos == at.item_start) {
        return None;
    }
    let w = lex::word_at(at.src, at.pos)?;
    let mut d = Diagnostic::error("E0007", format!("unknown item `{w}`"))
        .at(at.found_span, "not an item")
        .with_note("a file is a sequence of items: `let`, `workspace`, `timing`, `controller`, `limits`, `region` and `agent`");
    let items = [
        "let",
        "workspace",
        "timing",
        "controller",
        "limits",
        "region",
        "agent",
    ];
    if let Some(s) = crate::suggest::suggest(w, items.iter().copied()) {
        d = d.with_help(format!("did you mean `{s}`?"));
    }
    Some(d)
}

/// The expected alternatives to list, with those another one covers dropped.
fn expected_list(expected: &mut BTreeSet<Expect>) -> Vec<&'static str> {
    if expected.contains(&Expect::Statement) {
        expected.remove(&Expect::Key);
    }
    if expected.contains(&Expect::Expr) {
        // Names, calls and parenthesized expressions are expressions.
        for x in [Expect::LParen, Expect::Name, Expect::Key] {
            expected.remove(&x);
        }
    }
    // Drop operator alternatives when something structural is expected as well.
    let structural = expected
        .iter()
        .any(|x| !matches!(x, Expect::Operator | Expect::FormulaOperator));
    expected
        .iter()
        .filter(|x| !structural || !matches!(x, Expect::Operator | Expect::FormulaOperator))
        .map(|x| x.text())
        .collect()
}

/// The input ends inside an item.
fn end_of_input(at: &At, list: &[&str]) -> Option<Diagnostic> {
    let (src, pos, item_start) = (at.src, at.pos, at.item_start);
    let at_end = pos >= src.len() || src[pos..].trim().is_empty();
    if !(at_end && item_start < src.len()) {
        return None;
    }
    let mut d = Diagnostic::error(
        "E0005",
        format!("unexpected end of input: expected {}", join_or(list)),
    )
    .at(
        Span::new(src.len().saturating_sub(1).max(item_start), src.len()),
        "the input ends here",
    );
    if let Some(w) = lex::word_at(src, item_start) {
        d = d.with_label(
            Span::new(item_start, item_start + w.len()),
            format!("in this `{w}` item"),
        );
    }
    Some(d)
}

/// A missing `;` (pointed at after the previous token).
fn missing_semi(at: &At, list: &[&str]) -> Diagnostic {
    let (src, pos, item_start) = (at.src, at.pos, at.item_start);
    let ctx = statement_context(src, item_start, pos);
    let end = prev_token_end(src, item_start, pos);
    let mut prev_start = end;
    while prev_start > 0 && !src.is_char_boundary(prev_start - 1) {
        prev_start -= 1;
    }
    let prev_start = prev_start.saturating_sub(1);
    let msg = match ctx {
        Some(c) => format!("expected `;` after {c}"),
        None => "expected `;`".to_string(),
    };
    let mut d = Diagnostic::error("E0001", msg)
        .at(Span::new(prev_start, end), "expected `;` after this")
        .with_label(at.found_span, format!("found {}", at.found_text));
    let others: Vec<&str> = list.iter().copied().filter(|s| *s != "`;`").collect();
    if !others.is_empty() {
        d = d.with_note(format!("or {} here", join_or(&others)));
    }
    d
}

/// Anything else: what was expected and what was found.
fn unexpected(at: &At, expected: &BTreeSet<Expect>, list: &[&str]) -> Diagnostic {
    let (src, pos, item_start, found_text) = (at.src, at.pos, at.item_start, &at.found_text);
    let msg = if list.is_empty() {
        format!("unexpected {found_text}")
    } else {
        format!("expected {}, found {found_text}", join_or(list))
    };
    let mut d = Diagnostic::error("E0001", msg).at(at.found_span, "unexpected here");
    let item_kw = lex::word_at(src, pos)
        .is_some_and(|w| ["let", "workspace", "timing", "limits", "region", "agent"].contains(&w));
    if expected.contains(&Expect::RBrace) && item_kw && pos > item_start {
        if let Some(w) = lex::word_at(src, item_start) {
            d = d
                .with_label(
                    Span::new(item_start, item_start + w.len()),
                    format!("this `{w}` block is not closed"),
                )
                .with_help("add `}` at the end of the block");
        }
    }
    if expected.contains(&Expect::Formula) && found_text == "`=`" {
        d = d.with_help("`=` is not a formula operator; equality of positions is not supported");
    }
    d
}
