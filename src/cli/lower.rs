//! `mitlc lower FILE --agent A --cell Q,R --dir N`: one transition lowered to its ROCP
//! (docs/semantics.md §6), solved, and printed: dimensions, constraints, tightening radii, the sound
//! bounds M, L, L̄ of the dynamics over the transition's local domain, and the solution.
//! `--emit json` exports the complete instance and its solution (schema in docs/rocp-json.md);
//! `--timings` prints the solve time on stderr.

use mitlc::check;
use mitlc::diag::{self, Diagnostic};
use mitlc::dynamics::{self, Compiled};
use mitlc::geometry::{Dir, Hex};
use mitlc::render;
use mitlc::rocp;
use std::fmt::Write;
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Emit {
    Text,
    Json,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The spec (`.mitlsys`).
    pub file: PathBuf,
    /// The agent, by name.
    #[arg(long)]
    pub agent: String,
    /// The source cell, axial coordinates `Q,R` (default: the agent's start cell).
    #[arg(long, value_name = "Q,R", allow_hyphen_values = true)]
    pub cell: Option<String>,
    /// The direction: N, NE, SE, S, SW, NW or the paper's index 1..6.
    #[arg(long)]
    pub dir: String,
    /// The neighbours' cells in `Agent::neighbours` order, `Q,R;Q,R;...` (default: their start
    /// cells). The agent starts at its cell's centre and the neighbours at theirs.
    #[arg(long, value_name = "Q,R;...", allow_hyphen_values = true)]
    pub neighbours: Option<String>,
    /// Start from the agents' start positions instead of the cell centres (the k = 0 ROCP);
    /// with `--cell`, that cell must be the agent's start cell (a usage error otherwise).
    #[arg(long)]
    pub from_start: bool,
    #[arg(long, value_enum, default_value_t = Emit::Text)]
    pub emit: Emit,
    /// `json`: one envelope on stdout (docs/json.md): `result` is `{"instance", "outcome",
    /// "report"}` (the instance as `--emit json` prints it, `feasible`, `infeasible` or
    /// `solver_failure`, and the text report), with every diagnostic.
    #[arg(long, value_enum, default_value_t = Format::Text, conflicts_with = "emit")]
    pub format: Format,
    /// Print the solve time and the SCP iterations on stderr (not deterministic).
    #[arg(long)]
    pub timings: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Text,
    Json,
}

#[derive(serde::Serialize)]
struct Solved {
    instance: serde_json::Value,
    outcome: &'static str,
    report: String,
}

fn envelope(name: &str, status: &str, code: i32, diags: &[Diagnostic], r: Option<Solved>) -> i32 {
    super::common::print_file_envelope("lower", name, status, code, diags, r)
}

fn parse_cell(s: &str) -> Option<Hex> {
    let (q, r) = s
        .trim()
        .trim_matches(|c| c == '(' || c == ')')
        .split_once(',')?;
    Some(Hex::new(q.trim().parse().ok()?, r.trim().parse().ok()?))
}

fn parse_dir(s: &str) -> Option<Dir> {
    Dir::from_name(s.trim()).or_else(|| s.trim().parse::<u8>().ok().and_then(Dir::from_index))
}

pub fn run(args: &Args) -> i32 {
    let color = std::io::stderr().is_terminal();
    let json = args.format == Format::Json;
    let (name, src, model) = match load(args, color) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let tr = match transition(args, &model) {
        Ok(t) => t,
        Err(code) => return code,
    };
    let i = tr.agent;
    let ag = &model.agents[i];
    let compiled: Vec<Compiled> = model.agents.iter().map(Compiled::for_agent).collect();
    let fail = |d: Diagnostic| {
        if json {
            return envelope(&name, "error", 1, &[d], None);
        }
        eprint!(
            "{}",
            render::render(&name, &src, std::slice::from_ref(&d), color)
        );
        1
    };
    let (cell, dir, x0) = (tr.cell, tr.dir, tr.x0);
    let tight =
        match mitlc::synth::oracle::tightening(&model, &compiled, i, cell, dir, &tr.context, x0, 0)
        {
            Ok(t) => t,
            Err(e) => {
                return fail(
                    Diagnostic::error(
                        "E0501",
                        format!(
                            "no sound bound of the dynamics of `{}` for the robust tightening: {e}",
                            ag.name
                        ),
                    )
                    .at(ag.dynamics.span, "these dynamics"),
                )
            }
        };
    let p = match rocp::build(&model, i, x0, cell, dir, 0, &tr.nbr_pos, tight) {
        Ok(p) => p,
        Err(d) => return fail(d),
    };
    let names: Vec<&str> = ag
        .neighbours
        .iter()
        .map(|&j| model.agents[j].name.as_str())
        .collect();
    // f alone (the input enters as `+ u`), in the spec's syntax.
    let dyn_text = ag.dynamics.coupling.to_text(&names);
    let t0 = std::time::Instant::now();
    let outcome = rocp::solve(&p, &compiled[i], None);
    if args.timings {
        let it = match &outcome {
            rocp::Outcome::Feasible(s) => s.iterations,
            rocp::Outcome::Infeasible(inf) => inf.iterations,
            rocp::Outcome::SolverFailure { iterations, .. } => *iterations,
        };
        eprintln!(
            "timings: solve {:.3} ms ({it} SCP iterations, diagnosis included)",
            t0.elapsed().as_secs_f64() * 1e3
        );
    }
    match args.emit {
        Emit::Json => print_instance(&p, &dyn_text, &names, &outcome),
        Emit::Text => {
            let s = header(
                ag,
                &names,
                &dyn_text,
                &compiled[i],
                &model,
                cell,
                dir,
                &tr.context,
            );
            let solved = Solution {
                name: &name,
                src: &src,
                color,
                json,
            };
            solved.report(&model, i, &p, &dyn_text, s, outcome)
        }
    }
}

/// The spec read and checked; `Err`: the exit status when it cannot be, or is invalid.
fn load(args: &Args, color: bool) -> Result<(String, String, mitlc::model::Model), i32> {
    let json = args.format == Format::Json;
    let input = match super::common::read_input(&args.file) {
        Ok(i) => i,
        Err(d) => {
            if json {
                return Err(envelope(
                    &args.file.display().to_string(),
                    "io_error",
                    2,
                    &[*d],
                    None,
                ));
            }
            eprintln!("mitlc lower: {}", d.message);
            return Err(2);
        }
    };
    let (name, src) = (input.name, input.text);
    if let Some(d) = input.encoding {
        if json {
            return Err(envelope(&name, "invalid", 1, &[d], None));
        }
        eprint!("{}", render::render(&name, &src, &[d], color));
        return Err(1);
    }
    let out = check::check_with(&src, &super::common::overrides());
    if diag::has_errors(&out.diagnostics) {
        if json {
            return Err(envelope(&name, "invalid", 1, &out.diagnostics, None));
        }
        eprint!("{}", render::render(&name, &src, &out.diagnostics, color));
        return Err(1);
    }
    let Some(model) = out.model else {
        return Err(1);
    };
    Ok((name, src, model))
}

/// The transition the command line names, and where its ROCP starts.
struct Transition {
    agent: usize,
    cell: Hex,
    dir: Dir,
    /// The neighbours' cells, in `Agent::neighbours` order.
    context: Vec<Hex>,
    /// The agent's and the neighbours' initial positions.
    x0: [f64; 2],
    nbr_pos: Vec<[f64; 2]>,
}

/// The transition of `--agent`, `--cell`, `--dir`, `--neighbours`, `--from-start`; `Err`: the
/// exit status of a usage error (reported).
fn transition(args: &Args, model: &mitlc::model::Model) -> Result<Transition, i32> {
    let Some(i) = model.agents.iter().position(|a| a.name == args.agent) else {
        let names: Vec<&str> = model.agents.iter().map(|a| a.name.as_str()).collect();
        eprintln!(
            "mitlc lower: no agent `{}` (the agents are {})",
            args.agent,
            names.join(", ")
        );
        return Err(2);
    };
    let ag = &model.agents[i];
    let cell = match &args.cell {
        None => ag.start_cell,
        Some(s) => match parse_cell(s) {
            Some(h) => h,
            None => {
                eprintln!("mitlc lower: `--cell {s}` is not `Q,R` with integers Q and R");
                return Err(2);
            }
        },
    };
    if args.from_start && cell != ag.start_cell {
        eprintln!(
            "mitlc lower: `--from-start` starts `{}` at its start position, in cell {}; `--cell {}` names another cell (give one of the two, or `--cell` with the start cell)",
            ag.name,
            ag.start_cell,
            args.cell.as_deref().unwrap_or_default()
        );
        return Err(2);
    }
    let Some(dir) = parse_dir(&args.dir) else {
        eprintln!(
            "mitlc lower: `--dir {}` is not one of N, NE, SE, S, SW, NW or 1..6",
            args.dir
        );
        return Err(2);
    };
    let context: Vec<Hex> = match &args.neighbours {
        None => ag
            .neighbours
            .iter()
            .map(|&j| model.agents[j].start_cell)
            .collect(),
        Some(s) => {
            let cells: Option<Vec<Hex>> = s
                .split(';')
                .filter(|x| !x.trim().is_empty())
                .map(parse_cell)
                .collect();
            match cells {
                Some(c) if c.len() == ag.neighbours.len() => c,
                _ => {
                    eprintln!(
                        "mitlc lower: `--neighbours` needs {} cells `Q,R` separated by `;` (the neighbours of `{}` in order: {})",
                        ag.neighbours.len(),
                        ag.name,
                        ag.neighbours.iter().map(|&j| model.agents[j].name.as_str()).collect::<Vec<_>>().join(", ")
                    );
                    return Err(2);
                }
            }
        }
    };
    let (x0, nbr_pos): ([f64; 2], Vec<[f64; 2]>) = if args.from_start {
        (ag.start, model.neighbour_starts(i))
    } else {
        (
            model.grid.center(cell),
            context.iter().map(|c| model.grid.center(*c)).collect(),
        )
    };
    Ok(Transition {
        agent: i,
        cell,
        dir,
        context,
        x0,
        nbr_pos,
    })
}

/// `--emit json`: the instance and its solution (docs/rocp-json.md) on stdout.
fn print_instance(
    p: &rocp::Problem,
    dyn_text: &str,
    names: &[&str],
    outcome: &rocp::Outcome,
) -> i32 {
    let mut v = rocp::instance_json(p, dyn_text);
    // The names `f` uses for the neighbours, with their slots in `neighbours`.
    let slots: serde_json::Map<String, serde_json::Value> = names
        .iter()
        .enumerate()
        .map(|(k, n)| (n.to_string(), serde_json::json!(k)))
        .collect();
    v["dynamics"]["neighbour_slots"] = serde_json::Value::Object(slots);
    v["solution"] = rocp::report::solution_json(outcome);
    match serde_json::to_string_pretty(&v) {
        Ok(s) => println!("{s}"),
        Err(e) => {
            eprintln!("mitlc lower: internal error: {e}");
            return 2;
        }
    }
    0
}

/// Where the text report goes: the input (for the diagnostics) and the output form.
struct Solution<'a> {
    name: &'a str,
    src: &'a str,
    color: bool,
    json: bool,
}

impl Solution<'_> {
    /// The text report (`head`, then the solution), with the diagnostic of an infeasible or
    /// failed solve: on stdout and stderr, or in the envelope; the exit status.
    fn report(
        &self,
        model: &mitlc::model::Model,
        i: usize,
        p: &rocp::Problem,
        dyn_text: &str,
        mut s: String,
        outcome: rocp::Outcome,
    ) -> i32 {
        s.push_str(&rocp::report_text(p, &outcome));
        let (what, code, diag) = match outcome {
            rocp::Outcome::Feasible(_) => ("feasible", 0, None),
            rocp::Outcome::Infeasible(inf) => (
                "infeasible",
                1,
                Some(rocp::explain_infeasible(model, i, p, &inf)),
            ),
            rocp::Outcome::SolverFailure { status, iterations } => (
                "solver_failure",
                2,
                Some(rocp::report::explain_solver_failure(
                    model, i, p, &status, iterations,
                )),
            ),
        };
        let diags: Vec<Diagnostic> = diag.into_iter().collect();
        if self.json {
            let solved = Solved {
                instance: rocp::instance_json(p, dyn_text),
                outcome: what,
                report: s,
            };
            let status = if code == 0 { "ok" } else { what };
            return envelope(self.name, status, code, &diags, Some(solved));
        }
        print!("{s}");
        if !diags.is_empty() {
            eprint!(
                "{}",
                render::render(self.name, self.src, &diags, self.color)
            );
        }
        code
    }
}

/// The first lines of the text report: the dynamics and their sound bounds over the local
/// domain of the transition.
#[allow(clippy::too_many_arguments)]
fn header(
    ag: &mitlc::model::Agent,
    names: &[&str],
    dyn_text: &str,
    f: &Compiled,
    model: &mitlc::model::Model,
    cell: Hex,
    dir: Dir,
    context: &[Hex],
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "agent `{}`: dynamics f(x, {}) + u with f = {}",
        ag.name,
        names.join(", "),
        dyn_text
    );
    let (xd, nd) = dynamics::local_domains(&model.grid, cell, dir, context);
    match dynamics::bounds(f, xd, &nd) {
        Ok(b) => {
            let _ = writeln!(
                s,
                "bounds over the local domain (sound, interval arithmetic): M = {}, L = {}, L̄ = {}",
                rocp::report::sig(b.m, 5),
                rocp::report::sig(b.l, 5),
                rocp::report::sig(b.lbar, 5)
            );
        }
        Err(e) => {
            let _ = writeln!(s, "bounds over the local domain: none ({e:?})");
        }
    }
    s
}
