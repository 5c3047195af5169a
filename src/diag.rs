//! The one diagnostic type of mitlc.
//!
//! Every stage reports user-facing problems as [`Diagnostic`] values. They are rendered in
//! exactly one place (`render.rs`, with ariadne, byte offsets) and serialized to JSON with serde.
//! Codes are stable: `E....` for errors, `W....` for warnings; each has `docs/errors/CODE.md`,
//! which `mitlc explain CODE` prints.
//!
//! Code ranges by stage:
//! - `E00xx` parse, `E01xx` names, `E02xx` types and the form of the dynamics,
//!   `E03xx` values (numbers, intervals, timing, workspace, regions, settings), `W00xx` check warnings;
//! - `E04xx`/`W04xx` MITL lowering and TBA;
//! - `E05xx` dynamics bounds and ROCP;
//! - `E06xx` synthesis, search limits and infeasibility explanations.

use crate::span::Span;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Error,
    Warning,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Label {
    pub span: Span,
    pub message: String,
}

impl Label {
    pub fn new(span: Span, message: impl Into<String>) -> Label {
        Label {
            span,
            message: message.into(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Diagnostic {
    /// Stable code, e.g. `E0101`.
    pub code: &'static str,
    pub severity: Severity,
    /// One line, lower case start, no trailing period.
    pub message: String,
    /// The place the diagnostic is about. `None` only when there is no place in the text
    /// (for example a limit given on the command line).
    pub primary: Option<Label>,
    /// Other places involved (the first definition of a duplicate, the setting that binds, ...).
    pub secondary: Vec<Label>,
    /// Facts with numbers.
    pub notes: Vec<String>,
    /// What to change, where the tool can say.
    pub help: Option<String>,
}

impl Diagnostic {
    pub fn error(code: &'static str, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            code,
            severity: Severity::Error,
            message: message.into(),
            primary: None,
            secondary: Vec::new(),
            notes: Vec::new(),
            help: None,
        }
    }

    pub fn warning(code: &'static str, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(code, message)
        }
    }

    /// Sets the primary label.
    pub fn at(mut self, span: Span, label: impl Into<String>) -> Diagnostic {
        self.primary = Some(Label::new(span, label));
        self
    }

    /// Adds a secondary label.
    pub fn with_label(mut self, span: Span, label: impl Into<String>) -> Diagnostic {
        self.secondary.push(Label::new(span, label));
        self
    }

    pub fn with_note(mut self, note: impl Into<String>) -> Diagnostic {
        self.notes.push(note.into());
        self
    }

    pub fn with_help(mut self, help: impl Into<String>) -> Diagnostic {
        self.help = Some(help.into());
        self
    }

    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

/// Diagnostics in a stable order: by primary span start, then code.
pub fn sort(diags: &mut [Diagnostic]) {
    diags.sort_by(|a, b| {
        let ka = a.primary.as_ref().map(|l| (l.span.start, l.span.end));
        let kb = b.primary.as_ref().map(|l| (l.span.start, l.span.end));
        ka.cmp(&kb)
            .then(a.code.cmp(b.code))
            .then(a.message.cmp(&b.message))
    });
}

pub fn has_errors(diags: &[Diagnostic]) -> bool {
    diags.iter().any(Diagnostic::is_error)
}
