//! mitlc: compiler, checker and synthesizer for teams of robots with coupled dynamics and
//! MITL tasks. See `ARCHITECTURE.md` for the stages and their interfaces.
//!
//! The library does no I/O: it takes texts and returns values and diagnostics. The binary
//! (`src/main.rs`, `src/cli/`) reads files and prints.

pub mod diag;
pub mod fx;
pub mod geometry;
pub mod model;
pub mod progress;
pub mod rational;
pub mod render;
pub mod span;
pub mod subsume;
pub mod suggest;

pub mod ast;
pub mod check;
pub mod fmt;
pub mod lsp;
pub mod syntax;

pub mod abstraction;
pub mod dynamics;
pub mod emit;
pub mod explain;
pub mod mitl;
pub mod rocp;
pub mod search;
pub mod synth;
pub mod validate;
