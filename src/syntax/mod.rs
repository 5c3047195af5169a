//! Parsing: `.mitlsys` text to the AST (`crate::ast`), with byte spans.
//!
//! The grammar is `grammar/mitlsys.pest`. The file is parsed item by item, so that one run
//! reports a syntax error in every item: after an error the parser skips to the next top-level
//! keyword (`let`, `workspace`, `timing`, `controller`, `limits`, `region`, `agent`) outside any
//! brace. Syntax errors are phrased in the language's words (see [`errors`]).

pub mod errors;
pub mod incremental;
mod lex;
mod shift;
mod tree;

use crate::ast;
use crate::diag::Diagnostic;
use pest::Parser;

#[derive(pest_derive::Parser)]
#[grammar = "../grammar/mitlsys.pest"]
pub(crate) struct MitlsysParser;

/// Parses a whole `.mitlsys` text. The file holds every item that parsed; the diagnostics are
/// the syntax errors (empty when the whole text parsed).
pub fn parse(src: &str) -> (ast::File, Vec<Diagnostic>) {
    // A carriage return alone ends a line (old Mac line endings): read as `\n`, which has
    // the same length, so every span is the same in the original text.
    let normalized;
    let src = if has_lone_cr(src) {
        normalized = lone_cr_to_lf(src);
        normalized.as_str()
    } else {
        src
    };
    let mut file = ast::File::default();
    let mut diags = Vec::new();
    if let Err(d) = lex::prescan(src) {
        diags.push(d);
        return (file, diags);
    }
    // The common case: the whole file parses in one go.
    if let Ok(pairs) = MitlsysParser::parse(Rule::file, src) {
        let b = tree::Builder::new(0);
        for pair in pairs {
            if pair.as_rule() != Rule::EOI {
                if let Some(item) = b.item(pair) {
                    file.items.push(item);
                }
            }
        }
        diags.extend(b.into_errors());
        return (file, diags);
    }
    // Item by item, to report an error in every broken item. Each item is parsed on the text
    // up to the next item keyword at brace depth 0, so the whole is linear in the file size.
    let mut pos = 0usize;
    while pos <= src.len() {
        let start = pos + src.get(pos..).map(lex::skip_trivia).unwrap_or(0);
        let end = lex::resync(src, start, start + 1).unwrap_or(src.len());
        let Some(rest) = src.get(pos..end) else { break };
        match MitlsysParser::parse(Rule::file_item, rest) {
            Ok(pairs) => {
                let mut progressed = false;
                let mut done = false;
                for pair in pairs {
                    match pair.as_rule() {
                        Rule::EOI => done = true,
                        _ => {
                            let b = tree::Builder::new(pos);
                            let end = pos + pair.as_span().end();
                            if let Some(item) = b.item(pair) {
                                file.items.push(item);
                            }
                            diags.extend(b.into_errors());
                            if end > pos {
                                pos = end;
                                progressed = true;
                            }
                        }
                    }
                }
                if done || !progressed {
                    break;
                }
            }
            Err(e) => {
                if let Some(next) = recover_block(src, start, end, &mut diags) {
                    if next > pos {
                        pos = next;
                        continue;
                    }
                }
                let d = errors::syntax_error(src, pos, start, &e);
                let err_pos = errors::error_pos(pos, &e);
                diags.push(d);
                match lex::resync(src, start, err_pos) {
                    Some(next) if next > pos => pos = next,
                    _ => break,
                }
            }
        }
    }
    (file, diags)
}

/// Statement-level recovery in a broken `agent` or settings block starting at `start` (the
/// item's text ends at `end`): parses the statements one by one, reports the error of each
/// broken one and skips to the end of that statement. Returns the position after the item,
/// or `None` when the block's head itself is broken (then the item is reported as a whole).
fn recover_block(
    src: &str,
    start: usize,
    end: usize,
    diags: &mut Vec<Diagnostic>,
) -> Option<usize> {
    let (head, stmt) = match lex::word_at(src, start)? {
        "agent" => (Rule::agent_head, Rule::agent_stmt_one),
        "workspace" | "timing" | "controller" | "limits" => (Rule::block_head, Rule::entry_one),
        _ => return None,
    };
    let text = src.get(start..end)?;
    let head_end = MitlsysParser::parse(head, text)
        .ok()?
        .last()
        .map(|p| p.as_span().end())?;
    let mut p = start + head_end;
    let before = diags.len();
    loop {
        let rest = src.get(p..end)?;
        match MitlsysParser::parse(stmt, rest) {
            Ok(mut pairs) => {
                let pair = pairs.next()?;
                let next = p + pair.as_span().end();
                if pair.as_rule() == Rule::rbrace {
                    return (diags.len() > before).then_some(next);
                }
                if next <= p {
                    return None;
                }
                p = next;
            }
            Err(e) => {
                let stmt_start = p + lex::skip_trivia(rest);
                diags.push(errors::syntax_error(src, p, start, &e));
                let err = errors::error_pos(p, &e);
                match lex::skip_statement(src, stmt_start, err, end) {
                    Some(q) if q > p => p = q,
                    _ => return Some(end),
                }
            }
        }
    }
}

/// Parses a standalone MITL formula to its syntax tree (the checker's `parse_formula` also
/// resolves and checks it).
pub fn parse_formula_ast(src: &str) -> Result<ast::Formula, Vec<Diagnostic>> {
    lex::prescan(src).map_err(|d| vec![d])?;
    match MitlsysParser::parse(Rule::formula_only, src) {
        Ok(mut pairs) => {
            let b = tree::Builder::new(0);
            let f = pairs
                .find(|p| p.as_rule() == Rule::formula)
                .and_then(|p| b.formula(p));
            let errs = b.into_errors();
            match f {
                Some(f) if errs.is_empty() => Ok(f),
                _ if !errs.is_empty() => Err(errs),
                _ => Err(vec![tree::internal(0, src.len())]),
            }
        }
        Err(e) => Err(vec![errors::syntax_error(src, 0, 0, &e)]),
    }
}

#[cfg(test)]
mod tests;

/// Whether `src` has a `\r` that is not followed by `\n`.
fn has_lone_cr(src: &str) -> bool {
    let b = src.as_bytes();
    b.iter()
        .enumerate()
        .any(|(i, &c)| c == b'\r' && b.get(i + 1) != Some(&b'\n'))
}

/// `src` with every lone `\r` replaced by `\n` (byte for byte: the offsets do not move).
pub fn lone_cr_to_lf(src: &str) -> String {
    let mut out = String::with_capacity(src.len());
    let mut it = src.chars().peekable();
    while let Some(c) = it.next() {
        if c == '\r' && it.peek() != Some(&'\n') {
            out.push('\n');
        } else {
            out.push(c);
        }
    }
    out
}
