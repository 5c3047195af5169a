//! `mitlc synth FILE`: check, lower, abstract, search, execute and validate; print the plan
//! (stdout) or why there is none (stderr). Exit 0 with a validated plan, 1 when there is no
//! plan (invalid spec, no accepting run, a limit reached), 2 on usage, I/O or internal errors,
//! 130 on Ctrl-C. `--format json` prints one envelope (docs/json.md) with every diagnostic,
//! the check's warnings included, and the plan as its `result` (without a plan, what the
//! explanation is about).

use super::common;
use mitlc::check;
use mitlc::diag::{self, Diagnostic};
use mitlc::emit::NoPlanReport;
use mitlc::render;
use mitlc::synth::{self, SynthOptions, SynthOutcome};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Text,
    Json,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The spec (`.mitlsys`); `-` reads standard input.
    pub file: PathBuf,
    /// Output format: text tables, or one JSON envelope (docs/json.md) whose `result` is the
    /// whole plan, or without a plan what the explanation is about (schemas in
    /// docs/plan-json.md).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Also write a picture of the plan to this file (workspace, labelled cells, trajectories,
    /// the order of the steps, an animation in time), or, without a plan, of what the
    /// explanation is about (atomically: a failed or interrupted run leaves no partial file).
    #[arg(long, value_name = "FILE")]
    pub svg: Option<PathBuf>,
    /// No progress display.
    #[arg(long, short)]
    pub quiet: bool,
    /// Print the wall-clock time of each stage, the run's counts and the validation's MPC
    /// solve times (count, median, p95) on stderr (not deterministic).
    #[arg(long)]
    pub timings: bool,
    /// Override `limits { max_states }` (a whole number from 1).
    #[arg(long, value_parser = common::parse_states, value_name = "N")]
    pub max_states: Option<u64>,
    /// Override `limits { max_seconds }` (a finite positive number).
    #[arg(long, value_parser = common::parse_seconds, value_name = "SECONDS")]
    pub max_seconds: Option<f64>,
    /// Override `limits { max_validation_retries }`.
    #[arg(long, value_parser = common::parse_retries, value_name = "N")]
    pub max_validation_retries: Option<u32>,
    /// Override `limits { max_memory }`: bytes, or with a unit K, M, G, T (`4G`).
    #[arg(long, value_parser = common::parse_memory, value_name = "BYTES")]
    pub max_memory: Option<u64>,
    /// Search coupled agents for the preferred plan (earliest loop start, then shortest cycle,
    /// then smallest moves) by the exact joint search, instead of the default decomposed
    /// search; exponential in the coupled agents with slack (docs/search.md).
    #[arg(long)]
    pub optimal: bool,
}

const INTERNAL: [&str; 3] = ["E0600", "E0650", "E0651"];

/// The diagnostics of a run and how it ends, for either format.
struct Out<'a> {
    args: &'a Args,
    name: String,
    text: String,
    color: bool,
}

impl Out<'_> {
    /// Ends the run without a plan: the diagnostics rendered on stderr, or the envelope.
    fn fail(&self, status: &str, diags: &[Diagnostic], code: i32) -> i32 {
        self.fail_with(status, diags, code, None)
    }

    /// [`Out::fail`], with `result` as the envelope's result (status `no_plan`).
    fn fail_with(
        &self,
        status: &str,
        diags: &[Diagnostic],
        code: i32,
        result: Option<&NoPlanReport>,
    ) -> i32 {
        match self.args.format {
            Format::Json => self.envelope(status, diags, code, result),
            Format::Text => {
                if !diags.is_empty() {
                    eprint!(
                        "{}",
                        render::render(&self.name, &self.text, diags, self.color)
                    );
                }
                code
            }
        }
    }

    fn envelope<R: serde::Serialize>(
        &self,
        status: &str,
        diags: &[Diagnostic],
        code: i32,
        r: Option<R>,
    ) -> i32 {
        common::print_file_envelope("synth", &self.name, status, code, diags, r)
    }
}

/// The limits given on the command line, for the checker.
fn overrides(args: &Args) -> check::Overrides {
    let mut ov = common::overrides();
    ov.max_states = args.max_states.map(|v| (v, "--max-states"));
    ov.max_seconds = args.max_seconds.map(|v| (v, "--max-seconds"));
    ov.max_validation_retries = args
        .max_validation_retries
        .map(|v| (v, "--max-validation-retries"));
    ov.max_memory = args.max_memory.map(|v| (v, "--max-memory"));
    ov
}

/// A search limit given on the command line is named in its diagnostic (E0603).
fn cite_flags(mut d: Diagnostic, args: &Args) -> Diagnostic {
    if d.code != "E0603" {
        return d;
    }
    let flag = if d.message.contains("state limit") {
        args.max_states
            .map(|v| format!("`max_states` is {v}, set on the command line by `--max-states`"))
    } else if d.message.contains("memory limit") {
        args.max_memory.map(|v| {
            format!(
                "`max_memory` is {}, set on the command line by `--max-memory`",
                mitlc::model::show_bytes(v)
            )
        })
    } else if d.message.contains("time limit") {
        args.max_seconds
            .map(|v| format!("`max_seconds` is {v} s, set on the command line by `--max-seconds`"))
    } else {
        None
    };
    if let Some(n) = flag {
        d = d.with_note(n);
        if let Some(h) = &mut d.help {
            h.push_str(" or on the command line");
        }
    }
    d
}

pub fn run(args: &Args) -> i32 {
    // `max_seconds` bounds the whole run, from here: the tasks' checks below included.
    let start = std::time::Instant::now();
    let color = std::io::stderr().is_terminal();
    let out = match open(args, color) {
        Ok(out) => out,
        Err(code) => return code,
    };
    let (model, diags) = match checked_model(&out, start) {
        Ok(x) => x,
        Err(code) => return code,
    };
    // The progress display: on stderr when it is a terminal, never quiet or in JSON mode.
    let display = super::progress::Display::start(
        !args.quiet && args.format == Format::Text && std::io::stderr().is_terminal(),
    );
    let progress = super::progress::observer(&display);
    // The command line's limits are in the model (with their origin in the checker's
    // diagnostics); only the search strategy is an option of the run.
    let opts = SynthOptions {
        optimal: args.optimal,
        started: Some(start),
        ..SynthOptions::default()
    };
    let res = synth::synth(&model, &opts, progress);
    // The explanation when there is no plan: a stage of the run, under its limits and timed.
    let t0 = std::time::Instant::now();
    let explanation = match &res.outcome {
        SynthOutcome::NoPlan { outcome, .. } => Some(mitlc::explain::explain_no_plan_observed(
            &model, outcome, &res, progress,
        )),
        _ => None,
    };
    let (explained, focus) = match explanation {
        Some(e) => (e.diagnostics, e.focus),
        None => (Vec::new(), mitlc::explain::Focus::default()),
    };
    if let Some(d) = display {
        d.finish();
    }
    let t_explain = t0.elapsed().as_secs_f64();
    if args.timings {
        print_timings(&res, t_explain);
    }
    let ended =
        |status: &str, found: Vec<Diagnostic>| no_plan(&out, &model, &focus, &diags, status, found);
    match &res.outcome {
        SynthOutcome::Validated {
            plan,
            validation,
            invalidated,
        } => print_plan(
            &out,
            &model,
            &res.stats,
            plan,
            validation,
            invalidated,
            &diags,
        ),
        SynthOutcome::NoPlan { .. } => ended("no_plan", explained),
        SynthOutcome::Limit { diagnostic } => ended("limit", vec![diagnostic.clone()]),
        SynthOutcome::Error { diagnostics } => ended("error", diagnostics.clone()),
    }
}

/// The input read; `Err`: the exit status when it cannot be.
fn open(args: &Args, color: bool) -> Result<Out<'_>, i32> {
    let input = match common::read_input(&args.file) {
        Ok(i) => i,
        Err(d) => {
            let out = Out {
                args,
                name: args.file.display().to_string(),
                text: String::new(),
                color,
            };
            if args.format == Format::Text {
                eprintln!("mitlc synth: {}", d.message);
                return Err(2);
            }
            return Err(out.fail("io_error", &[*d], 2));
        }
    };
    let out = Out {
        args,
        name: input.name,
        text: input.text,
        color,
    };
    if let Some(d) = input.encoding {
        return Err(out.fail("invalid", &[d], 1));
    }
    Ok(out)
}

/// The checked model and the check's diagnostics still to report (the warnings, in JSON
/// mode; in text mode they are on stderr now); `Err`: the exit status of an invalid spec.
fn checked_model(
    out: &Out<'_>,
    start: std::time::Instant,
) -> Result<(mitlc::model::Model, Vec<Diagnostic>), i32> {
    let args = out.args;
    let mut checked = check::check_with(&out.text, &overrides(args));
    if let Some(m) = &checked.model {
        // A task no timed word satisfies is explained before any ROCP is solved.
        let budget =
            mitlc::mitl::Budget::new(start, m.limits.max_seconds.value, m.limits.max_memory.value);
        checked
            .diagnostics
            .extend(check::check_tasks_within(m, &budget));
        diag::sort(&mut checked.diagnostics);
        // Class 1 with class 5: a minimal unsatisfiable subset of a conjunction, after the
        // E0410 it explains.
        let subsets = mitlc::explain::unsatisfiable_tasks_within(m, &checked.diagnostics, &budget);
        checked.diagnostics.extend(subsets);
    }
    let mut diags = checked.diagnostics;
    let model = match checked.model {
        Some(m) if !diag::has_errors(&diags) => m,
        _ => return Err(out.fail("invalid", &diags, 1)),
    };
    // Warnings of the check: on stderr now in text mode, in the envelope at the end in JSON.
    if args.format == Format::Text && !diags.is_empty() {
        eprint!(
            "{}",
            render::render(&out.name, &out.text, &diags, out.color)
        );
        diags.clear();
    }
    Ok((model, diags))
}

/// `--timings`: the wall-clock time of each stage and the run's counts, on stderr.
fn print_timings(res: &synth::SynthResult, t_explain: f64) {
    let t = &res.timings;
    eprintln!(
        "timings: tba {:.3} s, compile {:.3} s, search (with ROCPs) {:.3} s, validation {:.3} s, explanation {:.3} s, total {:.3} s",
        t.tba, t.compile, t.search, t.validation, t_explain, t.total + t_explain
    );
    if t.mpc_solves == 0 {
        eprintln!("mpc: no solves in the validation");
    } else {
        eprintln!(
            "mpc: {} solves in the validation, median {:.3} ms, p95 {:.3} ms",
            t.mpc_solves,
            1e3 * t.mpc_median,
            1e3 * t.mpc_p95
        );
    }
    let s = &res.stats;
    eprintln!(
        "counts: {} ROCPs solved, {} cache hits, {} blocked, {} solver failures, {} product states, {} rounds",
        s.rocps_solved, s.cache_hits, s.blocked, s.solver_failures, s.product_states, s.rounds
    );
}

/// A validated plan: the picture (`--svg`), then the plan on stdout (text or the envelope).
fn print_plan(
    out: &Out<'_>,
    model: &mitlc::model::Model,
    stats: &synth::SynthStats,
    plan: &mitlc::search::Plan,
    validation: &mitlc::validate::Validation,
    invalidated: &[synth::Invalidated],
    diags: &[Diagnostic],
) -> i32 {
    let report = synth::report::plan_report(model, plan, validation, invalidated, stats);
    // The picture first: if it cannot be written, the run fails with nothing on stdout.
    if let Some(path) = &out.args.svg {
        let svg = mitlc::emit::svg_timed(model, plan, &validation.trajectories, &validation.times);
        if let Err(e) = common::write_atomic(path, svg.as_bytes()) {
            eprintln!("mitlc synth: cannot write `{}`: {e}", path.display());
            return 2;
        }
    }
    match out.args.format {
        Format::Text => {
            let mut s = mitlc::emit::text(model, plan);
            s.push_str(&synth::report::validation_text(&report, stats));
            print!("{s}");
            0
        }
        Format::Json => out.envelope("ok", diags, 0, Some(&report)),
    }
}

/// A run without a plan (`status`: no plan, a limit, an error), with the diagnostics `found`:
/// the picture of what the explanation is about (`--svg`), before any output, then the check's
/// diagnostics and `found`.
fn no_plan(
    out: &Out<'_>,
    model: &mitlc::model::Model,
    focus: &mitlc::explain::Focus,
    diags: &[Diagnostic],
    status: &str,
    found: Vec<Diagnostic>,
) -> i32 {
    let args = out.args;
    // No plan: the picture of what the explanation is about, before any output.
    if let Some(path) = &args.svg {
        let caption = found
            .first()
            .map(|d| format!("{}: {}", d.code, d.message))
            .unwrap_or_default();
        let svg = mitlc::emit::svg_no_plan(model, &focus.view(caption));
        if let Err(e) = common::write_atomic(path, svg.as_bytes()) {
            eprintln!("mitlc synth: cannot write `{}`: {e}", path.display());
            return 2;
        }
    }
    let code = if found.iter().any(|d| INTERNAL.contains(&d.code)) {
        2
    } else {
        1
    };
    let mut all = diags.to_vec();
    all.extend(found.into_iter().map(|d| cite_flags(d, args)));
    // The envelope's result without a plan: what the explanation is about (docs/plan-json.md).
    let report = (status == "no_plan").then(|| NoPlanReport {
        schema: mitlc::emit::NO_PLAN_SCHEMA,
        focus: focus.report(model),
    });
    out.fail_with(status, &all, code, report.as_ref())
}
