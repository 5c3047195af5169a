//! `mitlc tba`: lower a task (from a spec file) or a formula (from the command line) to a timed
//! Büchi automaton and print it.

use mitlc::diag::Diagnostic;
use mitlc::mitl::formula::Formula;
use mitlc::mitl::{export, lower_within, Budget, Tba, TbaLimits};
use mitlc::rational::{self, Q};
use std::time::Instant;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Emit {
    Text,
    Dot,
    Json,
    Uppaal,
    /// TChecker's file format, for `tck-liveness` (see `mitlc::mitl::export::tchecker`).
    Tchecker,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Input `.mitlsys` file (lowers the task of each agent, or of `--agent`).
    pub file: Option<std::path::PathBuf>,
    /// Only this agent's task (FILE mode; a usage error with `--formula`).
    #[arg(long, conflicts_with = "formula")]
    pub agent: Option<String>,
    /// Lower this formula instead of a file; its propositions are its atoms, sorted.
    #[arg(long, conflicts_with = "file")]
    pub formula: Option<String>,
    /// Transition time T for `--formula` (a decimal or `a/b`; default 1).
    #[arg(long, requires = "formula")]
    pub step: Option<String>,
    /// The automaton alone in this form (the older name of `--format`'s forms; `--emit json`
    /// prints the automaton's JSON without the envelope, docs/tba-json.md).
    #[arg(long, value_enum, conflicts_with = "format")]
    pub emit: Option<Emit>,
    /// Print locations, edges, clocks and build time (to stdout when no output form is given,
    /// else to stderr).
    #[arg(long)]
    pub stats: bool,
    /// Output form, as on every command: `text`, `json` (one envelope on stdout, docs/json.md,
    /// whose `result` lists the automata, each as in docs/tba-json.md, and every diagnostic),
    /// or an export of the automaton: `dot`, `uppaal`, `tchecker` (the same as `--emit`).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Override `limits { max_seconds }` (a finite positive number; default 60 with
    /// `--formula`): bounds the construction, from the start of the run.
    #[arg(long, value_parser = super::common::parse_seconds, value_name = "SECONDS")]
    pub max_seconds: Option<f64>,
    /// Override `limits { max_memory }`: bytes, or with a unit K, M, G, T (`4G`); bounds the
    /// automaton's estimated size.
    #[arg(long, value_parser = super::common::parse_memory, value_name = "BYTES")]
    pub max_memory: Option<u64>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Text,
    Json,
    Dot,
    Uppaal,
    /// TChecker's file format, for `tck-liveness`.
    Tchecker,
}

impl Args {
    /// The export the options ask for: `--emit`, or `--format` when it names one (`None`
    /// for the default text without `--emit`, and for the envelope).
    fn export(&self) -> Option<Emit> {
        self.emit.or(match self.format {
            Format::Dot => Some(Emit::Dot),
            Format::Uppaal => Some(Emit::Uppaal),
            Format::Tchecker => Some(Emit::Tchecker),
            Format::Text | Format::Json => None,
        })
    }
}

/// One automaton in the envelope's `result`.
#[derive(serde::Serialize)]
struct Built {
    agent: Option<String>,
    automaton: serde_json::Value,
}

fn parse_q(s: &str) -> Option<Q> {
    match s.split_once('/') {
        Some((n, d)) => {
            let n = rational::parse_decimal(n.trim())?;
            let d = rational::parse_decimal(d.trim())?;
            rational::div(&n, &d)
        }
        None => rational::parse_decimal(s.trim()),
    }
}

struct Job {
    agent: Option<String>,
    formula: Formula,
    props: Vec<String>,
    step: Q,
    limits: TbaLimits,
    budget: Budget,
}

fn print_diags(name: &str, src: &str, diags: &[Diagnostic]) {
    eprint!("{}", mitlc::render::render(name, src, diags, false));
}

/// The envelope of `--format json` (docs/json.md).
fn envelope(
    name: &str,
    status: &str,
    code: i32,
    diags: &[Diagnostic],
    built: Option<Vec<Built>>,
) -> i32 {
    super::common::print_file_envelope("tba", name, status, code, diags, built)
}

/// An automaton built, for its agent (`None` for `--formula`), with its build time.
type Lowered = (Option<String>, Tba, std::time::Duration);

pub fn run(args: &Args) -> i32 {
    let start = Instant::now();
    let json = args.format == Format::Json;
    if json && args.stats {
        eprintln!("mitlc tba: `--stats` does not go with `--format json` (the envelope has no room for it)");
        return 2;
    }
    let jobs = match (&args.file, &args.formula) {
        (None, None) => {
            eprintln!("mitlc tba: give a FILE or --formula \"...\"");
            return 2;
        }
        (Some(_), Some(_)) => {
            eprintln!("mitlc tba: give either a FILE or --formula, not both");
            return 2;
        }
        (None, Some(text)) => formula_job(args, text, start),
        (Some(path), None) => file_jobs(args, path, start),
    };
    // The check's warnings (FILE mode), for the envelope.
    let Jobs {
        name,
        src,
        jobs,
        warnings,
    } = match jobs {
        Ok(j) => j,
        Err(code) => return code,
    };

    let mut built: Vec<Lowered> = Vec::new();
    let mut failed = false;
    let mut diags = warnings;
    for j in jobs {
        let t0 = Instant::now();
        match lower_within(&j.formula, &j.props, &j.step, &j.limits, &j.budget) {
            Ok(t) => built.push((j.agent, t, t0.elapsed())),
            Err(d) => {
                if !json {
                    print_diags(&name, &src, &[d]);
                } else {
                    diags.push(d);
                }
                failed = true;
            }
        }
    }
    if json {
        let result: Vec<Built> = built
            .iter()
            .map(|(a, t, _)| Built {
                agent: a.clone(),
                automaton: serde_json::from_str(&export::json(t))
                    .unwrap_or(serde_json::Value::Null),
            })
            .collect();
        let (status, code) = if failed { ("error", 1) } else { ("ok", 0) };
        return envelope(&name, status, code, &diags, Some(result));
    }
    let emit = args
        .export()
        .or(if args.stats { None } else { Some(Emit::Text) });
    if let Some(emit) = emit {
        match exported(emit, &built) {
            Ok(out) => print!("{out}"),
            Err(code) => return code,
        }
    }
    if args.stats {
        print_stats(args, &built);
    }
    if failed {
        1
    } else {
        0
    }
}

/// What to lower: the input's name and text (for the diagnostics), the automata to build, and
/// the check's warnings (FILE mode).
struct Jobs {
    name: String,
    src: String,
    jobs: Vec<Job>,
    warnings: Vec<Diagnostic>,
}

/// `--formula`: the formula parsed, its atoms as its propositions; `Err`: the exit status.
fn formula_job(args: &Args, text: &str, start: Instant) -> Result<Jobs, i32> {
    let json = args.format == Format::Json;
    let step = match &args.step {
        None => rational::q(1),
        Some(s) => match parse_q(s) {
            Some(q) if q > rational::q(0) => q,
            _ => {
                eprintln!("mitlc tba: --step must be a positive number, got `{s}`");
                return Err(2);
            }
        },
    };
    let formula = match mitlc::check::parse_formula(text) {
        Ok(f) => f,
        Err(d) => {
            if json {
                return Err(envelope("<formula>", "invalid", 1, &d, None));
            }
            print_diags("<formula>", text, &d);
            return Err(1);
        }
    };
    let mut props: Vec<String> = formula.props().iter().map(|(p, _)| p.to_string()).collect();
    props.sort();
    props.dedup();
    let max_memory = args
        .max_memory
        .or(super::common::overrides().default_max_memory)
        .unwrap_or(mitlc::check::DEFAULT_MAX_MEMORY);
    let job = Job {
        agent: None,
        formula,
        props,
        step,
        limits: TbaLimits::default(),
        budget: Budget::new(start, args.max_seconds.unwrap_or(60.0), max_memory),
    };
    Ok(Jobs {
        name: "<formula>".to_string(),
        src: text.to_string(),
        jobs: vec![job],
        warnings: Vec::new(),
    })
}

/// FILE mode: the spec read and checked, the task of each agent (or of `--agent`); `Err`: the
/// exit status.
fn file_jobs(args: &Args, path: &std::path::Path, start: Instant) -> Result<Jobs, i32> {
    let json = args.format == Format::Json;
    let input = match super::common::read_input(path) {
        Ok(i) => i,
        Err(d) => {
            if json {
                return Err(envelope(
                    &path.display().to_string(),
                    "io_error",
                    2,
                    &[*d],
                    None,
                ));
            }
            eprintln!("mitlc tba: {}", d.message);
            return Err(2);
        }
    };
    let (name, src) = (input.name, input.text);
    if let Some(d) = input.encoding {
        if json {
            return Err(envelope(&name, "invalid", 1, &[d], None));
        }
        print_diags(&name, &src, &[d]);
        return Err(1);
    }
    let mut ov = super::common::overrides();
    ov.max_seconds = args.max_seconds.map(|v| (v, "--max-seconds"));
    ov.max_memory = args.max_memory.map(|v| (v, "--max-memory"));
    let out = mitlc::check::check_with(&src, &ov);
    let Some(model) = out.model else {
        if json {
            return Err(envelope(&name, "invalid", 1, &out.diagnostics, None));
        }
        print_diags(&name, &src, &out.diagnostics);
        return Err(1);
    };
    let warnings = out.diagnostics;
    let limits = TbaLimits {
        max_locations: model.limits.max_tba_locations.value,
        max_formula_size: model.limits.max_formula_size.value,
    };
    let budget = Budget::new(
        start,
        model.limits.max_seconds.value,
        model.limits.max_memory.value,
    );
    let mut jobs = Vec::new();
    for a in &model.agents {
        if args.agent.as_ref().is_some_and(|n| n != &a.name) {
            continue;
        }
        if let Some(t) = &a.task {
            jobs.push(Job {
                agent: Some(a.name.clone()),
                formula: t.formula.clone(),
                props: a.props.iter().map(|p| p.name.clone()).collect(),
                step: model.timing.step,
                limits: limits.clone(),
                budget,
            });
        }
    }
    if let Some(n) = &args.agent {
        if !model.agents.iter().any(|a| &a.name == n) {
            let names: Vec<&str> = model.agents.iter().map(|a| a.name.as_str()).collect();
            eprintln!("mitlc tba: no agent `{n}` (agents: {})", names.join(", "));
            return Err(2);
        }
    }
    if jobs.is_empty() {
        eprintln!("mitlc tba: no task to lower");
        return Err(1);
    }
    Ok(Jobs {
        name,
        src,
        jobs,
        warnings,
    })
}

/// The automata `built` in the form `emit`; `Err`: the exit status when the form holds one
/// automaton and there are more.
fn exported(emit: Emit, built: &[Lowered]) -> Result<String, i32> {
    let mut out = String::new();
    match emit {
        Emit::Json => {
            let items: Vec<String> = built
                .iter()
                .map(|(a, t, _)| {
                    let body = export::json(t);
                    match a {
                        Some(a) => format!(
                            "{{\"agent\": {}, \"automaton\": {}}}",
                            serde_json::to_string(a).unwrap_or_default(),
                            body
                        ),
                        None => body,
                    }
                })
                .collect();
            if built.len() == 1 && built[0].0.is_none() {
                out.push_str(&items[0]);
            } else {
                out.push('[');
                out.push_str(&items.join(",\n"));
                out.push(']');
            }
            out.push('\n');
        }
        _ => {
            let single = matches!(emit, Emit::Uppaal | Emit::Tchecker);
            if single && built.len() > 1 {
                eprintln!(
                    "mitlc tba: {} output holds one automaton; choose one with --agent",
                    if emit == Emit::Uppaal {
                        "UPPAAL"
                    } else {
                        "TChecker"
                    }
                );
                return Err(2);
            }
            for (a, t, _) in built {
                if let (Some(a), false) = (a, single) {
                    out.push_str(&format!("// agent {a}\n"));
                }
                out.push_str(&match emit {
                    Emit::Text => export::text(t),
                    Emit::Dot => export::dot(t),
                    Emit::Tchecker => export::tchecker(t),
                    _ => export::uppaal(t),
                });
            }
        }
    }
    Ok(out)
}

/// `--stats`: the size and build time of each automaton, on stdout, or on stderr when an
/// export is on stdout.
fn print_stats(args: &Args, built: &[Lowered]) {
    let mut s = String::new();
    for (a, t, dt) in built {
        let st = export::stats(t);
        s.push_str(&format!(
            "{}locations {}, edges {}, clocks {}, acceptance sets {}, delta {}, build time {:.3} ms\n",
            a.as_ref().map(|a| format!("agent {a}: ")).unwrap_or_default(),
            st.locations,
            st.edges,
            st.clocks,
            st.acceptance_sets,
            st.delta,
            dt.as_secs_f64() * 1e3
        ));
    }
    if args.export().is_some() {
        eprint!("{s}");
    } else {
        print!("{s}");
    }
}
