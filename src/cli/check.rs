//! `mitlc check FILE...`: parse and check specs, print a summary (stdout) or diagnostics
//! (stderr). Exit 0 when every file is clean (warnings allowed), 1 when a file has an error,
//! 2 on a usage or I/O error.

use mitlc::check::{self, Summary};
use mitlc::diag::{self, Diagnostic};
use mitlc::render;
use serde::Serialize;
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Text,
    Json,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Spec files (`.mitlsys`).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Output format: text (summary on stdout, diagnostics on stderr) or json (one object per
    /// file on stdout: {"file", "diagnostics", "summary"}; an array of them for several files).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

#[derive(Serialize)]
struct JsonOut<'a> {
    file: String,
    diagnostics: &'a [Diagnostic],
    summary: Option<Summary>,
}

pub fn run(args: &Args) -> i32 {
    let color = std::io::stderr().is_terminal();
    let mut status = 0;
    let mut io_error = false;
    let mut json: Vec<serde_json::Value> = Vec::new();
    let several = args.files.len() > 1;
    for path in &args.files {
        let name = path.display().to_string();
        let src = match std::fs::read_to_string(path) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("mitlc check: cannot read `{name}`: {e}");
                io_error = true;
                continue;
            }
        };
        let mut out = check::check(&src);
        if let Some(m) = &out.model {
            let tasks = check::check_tasks(m);
            // A minimal unsatisfiable subset of a conjunction reported empty (E0610), after
            // the diagnostics sorted below.
            let subsets = mitlc::explain::unsatisfiable_tasks(m, &tasks);
            if diag::has_errors(&tasks) {
                out.model = None;
            }
            out.diagnostics.extend(tasks);
            diag::sort(&mut out.diagnostics);
            out.diagnostics.extend(subsets);
        }
        let summary = out.model.as_ref().map(Summary::of);
        if diag::has_errors(&out.diagnostics) {
            status = 1;
        }
        match args.format {
            Format::Text => {
                if !out.diagnostics.is_empty() {
                    eprint!("{}", render::render(&name, &src, &out.diagnostics, color));
                }
                if let Some(s) = &summary {
                    if several {
                        println!("== {name}");
                    }
                    print!("{}", s.to_text());
                }
            }
            Format::Json => {
                let o = JsonOut {
                    file: name,
                    diagnostics: &out.diagnostics,
                    summary,
                };
                match serde_json::to_value(&o) {
                    Ok(v) => json.push(v),
                    Err(e) => {
                        eprintln!("mitlc check: internal error: cannot serialize: {e}");
                        io_error = true;
                    }
                }
            }
        }
    }
    if args.format == Format::Json {
        let v = if several {
            serde_json::Value::Array(json)
        } else {
            json.pop().unwrap_or(serde_json::Value::Null)
        };
        match serde_json::to_string_pretty(&v) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("mitlc check: internal error: cannot serialize: {e}");
                io_error = true;
            }
        }
    }
    if io_error {
        2
    } else {
        status
    }
}
