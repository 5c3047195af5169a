//! `mitlc tba` (stub).

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Input file.
    pub file: Option<std::path::PathBuf>,
}

pub fn run(_args: &Args) -> i32 {
    eprintln!("mitlc tba: not built yet");
    2
}
