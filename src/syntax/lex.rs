//! Lexical helpers around the pest parser: the pre-scan (comments, nesting depth), skipping
//! trivia, and resynchronization after a syntax error.

use crate::diag::Diagnostic;
use crate::span::Span;

/// Deepest bracket nesting accepted; deeper texts are rejected before parsing (E0008), so that
/// no stage recurses without bound.
pub const MAX_DEPTH: usize = 64;

/// Most operators in one statement (between `;`, `{` and `}`); more is rejected (E0009) so
/// that no stage recurses without bound.
pub const MAX_OPERATORS: usize = 4000;

/// Item keywords at which the parser resynchronizes.
const ITEM_KEYWORDS: [&str; 7] = [
    "let",
    "workspace",
    "timing",
    "controller",
    "limits",
    "region",
    "agent",
];

/// Rejects an unterminated block comment (E0002) and too deep nesting (E0008).
#[allow(clippy::result_large_err)]
pub fn prescan(src: &str) -> Result<(), Diagnostic> {
    let b = src.as_bytes();
    let mut i = 0;
    let mut depth = 0usize;
    let mut ops = 0usize;
    let mut stmt_start = 0usize;
    while i < b.len() {
        if ops > MAX_OPERATORS {
            let stmt_start = stmt_start + src.get(stmt_start..).map(skip_trivia).unwrap_or(0);
            return Err(Diagnostic::error(
                "E0009",
                format!("more than {MAX_OPERATORS} operators in one statement"),
            )
            .at(
                Span::new(i.saturating_sub(1), i),
                format!("operator number {}", MAX_OPERATORS + 1),
            )
            .with_label(
                Span::new(stmt_start, (stmt_start + 1).min(i)),
                "in the statement that starts here",
            )
            .with_help("split it with `let` constants or named regions, or simplify it"));
        }
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                match src.get(i + 2..).and_then(|r| r.find("*/")) {
                    Some(k) => {
                        i = i + 2 + k + 2;
                        continue;
                    }
                    None => {
                        return Err(Diagnostic::error("E0002", "unterminated block comment")
                            .at(Span::new(i, i + 2), "this comment is never closed")
                            .with_help("close it with `*/`"));
                    }
                }
            }
            b';' | b'{' | b'}' => {
                ops = 0;
                stmt_start = i + 1;
                if b[i] == b'{' {
                    depth += 1;
                } else if b[i] == b'}' {
                    depth = depth.saturating_sub(1);
                }
            }
            b'!' | b'-' | b'+' | b'*' | b'/' | b'^' | b'&' | b'|' => ops += 1,
            0xE2 | 0xC2 => ops += 1, // ¬ ◇ □ ○ → ∧ ∨ · (multi-byte operators)
            b'F' | b'G' | b'X' | b'U' | b'e' | b'a' | b'n'
                if i == 0 || !is_ident_byte(b[i - 1]) =>
            {
                let w = word_at(src, i).unwrap_or("");
                if matches!(
                    w,
                    "F" | "G" | "X" | "U" | "eventually" | "always" | "next" | "until"
                ) {
                    ops += 1;
                }
                i += w.len().max(1);
                continue;
            }
            b'(' | b'[' => {
                depth += 1;
                if depth > MAX_DEPTH {
                    return Err(Diagnostic::error(
                        "E0008",
                        format!("brackets nested more than {MAX_DEPTH} deep"),
                    )
                    .at(Span::new(i, i + 1), "too deep")
                    .with_help("split the expression with `let` constants or simplify it"));
                }
            }
            b')' | b']' => depth = depth.saturating_sub(1),
            _ => {}
        }
        i += 1;
    }
    Ok(())
}

/// Length of the whitespace and comments at the start of `s`.
pub fn skip_trivia(s: &str) -> usize {
    let b = s.as_bytes();
    let mut i = 0;
    loop {
        if i >= b.len() {
            return i;
        }
        match b[i] {
            b' ' | b'\t' | b'\r' | b'\n' | 0x0b | 0x0c => i += 1,
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                match s.get(i + 2..).and_then(|r| r.find("*/")) {
                    Some(k) => i = i + 2 + k + 2,
                    None => return b.len(),
                }
            }
            _ => {
                if s[i..].starts_with('\u{FEFF}') {
                    i += '\u{FEFF}'.len_utf8();
                } else {
                    return i;
                }
            }
        }
    }
}

fn is_ident_byte(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// The word (identifier-like) starting at `i`, if any.
pub fn word_at(src: &str, i: usize) -> Option<&str> {
    let b = src.as_bytes();
    if i >= b.len() || !(b[i].is_ascii_alphabetic() || b[i] == b'_') {
        return None;
    }
    let mut j = i;
    while j < b.len() && is_ident_byte(b[j]) {
        j += 1;
    }
    src.get(i..j)
}

/// Where to resume after a syntax error in the item starting at `item_start`, the error being
/// at `err`: the first item keyword after the item start at brace depth 0 and not before the
/// error; failing that, the first item keyword other than `controller` at the start of a line
/// after the error. `None`: nothing left to parse.
pub fn resync(src: &str, item_start: usize, err: usize) -> Option<usize> {
    let b = src.as_bytes();
    let mut i = item_start;
    let mut depth: i64 = 0;
    let mut line_start = false;
    let mut fallback = None;
    while i < b.len() {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        if c == b'/' && b.get(i + 1) == Some(&b'*') {
            match src.get(i + 2..).and_then(|r| r.find("*/")) {
                Some(k) => {
                    i = i + 2 + k + 2;
                    continue;
                }
                None => return None,
            }
        }
        match c {
            b'{' => depth += 1,
            b'}' => depth -= 1,
            b'\n' => line_start = true,
            b' ' | b'\t' | b'\r' => {}
            _ => {
                let boundary = i == 0 || !is_ident_byte(b[i - 1]);
                if boundary && i > item_start && i >= err {
                    if let Some(w) = word_at(src, i) {
                        if ITEM_KEYWORDS.contains(&w) {
                            if depth <= 0 {
                                return Some(i);
                            }
                            if line_start && w != "controller" && fallback.is_none() {
                                fallback = Some(i);
                            }
                        }
                        line_start = false;
                        i += w.len();
                        continue;
                    }
                }
                line_start = false;
            }
        }
        i += 1;
    }
    fallback
}

/// The end of the broken statement that starts at `start` (the error being at `err`), inside a
/// block whose text ends at `end`: just after the first `;` at the statement's own brace depth
/// after the error, just after a nested block that closes there, or at the `}` that closes the
/// enclosing block. `None` when there is none before `end`.
pub fn skip_statement(src: &str, start: usize, err: usize, end: usize) -> Option<usize> {
    let b = src.as_bytes();
    let end = end.min(b.len());
    let mut i = start;
    let mut depth: i64 = 0;
    while i < end {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < end && b[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        if c == b'/' && b.get(i + 1) == Some(&b'*') {
            let k = src.get(i + 2..)?.find("*/")?;
            i = i + 2 + k + 2;
            continue;
        }
        match c {
            b'{' => depth += 1,
            b'}' => {
                depth -= 1;
                if depth < 0 {
                    return Some(i);
                }
                if depth == 0 && i >= err {
                    return Some(i + 1);
                }
            }
            b';' if depth == 0 && i >= err => return Some(i + 1),
            _ => {}
        }
        i += 1;
    }
    None
}
