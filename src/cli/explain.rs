//! `mitlc explain CODE`: prints the long explanation of a diagnostic code
//! (`docs/errors/CODE.md`, embedded at build time by `build.rs`).

include!(concat!(env!("OUT_DIR"), "/error_docs.rs"));

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A diagnostic code, e.g. E0101 or W0001.
    pub code: String,
}

/// The explanation of a code, if there is one.
pub fn lookup(code: &str) -> Option<&'static str> {
    let code = code.trim().to_ascii_uppercase();
    ERROR_DOCS
        .iter()
        .find(|(c, _)| *c == code)
        .map(|(_, text)| *text)
}

pub fn run(args: &Args) -> i32 {
    match lookup(&args.code) {
        Some(text) => {
            print!("{text}");
            if !text.ends_with('\n') {
                println!();
            }
            0
        }
        None => {
            eprintln!(
                "mitlc explain: unknown code `{}` (codes look like E0101 or W0001; {} are documented)",
                args.code,
                ERROR_DOCS.len()
            );
            2
        }
    }
}
