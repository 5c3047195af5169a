//! Checking: AST to the typed model (`crate::model::Model`), or diagnostics. (stub: front end)

use crate::diag::Diagnostic;
use crate::model::Model;

/// The result of checking a source text: the model when there is no error, and every
/// diagnostic (errors and warnings) in source order.
#[derive(Debug)]
pub struct CheckOutput {
    pub model: Option<Model>,
    pub diagnostics: Vec<Diagnostic>,
}

/// Parses and checks a `.mitlsys` source text.
pub fn check(_src: &str) -> CheckOutput {
    CheckOutput {
        model: None,
        diagnostics: vec![Diagnostic::error("E0001", "checker not built yet")],
    }
}
