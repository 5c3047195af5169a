//! Parsing: `.mitlsys` text to the AST (`crate::ast`), with byte spans. (stub: front end)

use crate::diag::Diagnostic;
use crate::mitl::formula::Formula;
use crate::span::Span;

/// Parses a standalone MITL formula (as given to `mitlc tba --formula`). Propositions are any
/// identifiers; interval bounds are constant expressions.
pub fn parse_formula(src: &str) -> Result<Formula, Vec<Diagnostic>> {
    Err(vec![Diagnostic::error(
        "E0001",
        "formula parser not built yet",
    )
    .at(Span::new(0, src.len()), "here")])
}
