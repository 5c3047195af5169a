//! End-to-end `synth` times: every spec in `specs/` (3 runs each, median reported), the paper
//! example on larger workspaces (40×40, 80×80: only the `bounds` line changes), and more
//! agents (groups of three paper-like agents placed farther apart than the sensing radius, so
//! each group is its own component of the neighbour graph), plus one case of 6 agents in a
//! single connected component. The scaling cases run with `max_seconds = 60`. Then the
//! fine-time aims of `benches/fine_time/`.
//! Run: `cargo bench --bench synth` (release profile; `SYNTH_BENCH_PAPER=1`: the paper example
//! and its scaling cases only; `SYNTH_BENCH_FINE=1`: the fine-time aims only). Prints a table;
//! no assertions.

use mitlc::synth::{synth, SynthOptions, SynthOutcome, SynthResult};
use std::time::Instant;

const REPS: usize = 3;
/// A case whose first run takes longer than this is run once only (keeps the bench short).
const SLOW_SECONDS: f64 = 20.0;

struct Row {
    name: String,
    outcome: String,
    runs: usize,
    tba: f64,
    compile: f64,
    search: f64,
    validation: f64,
    total: f64,
    wall: f64,
    /// The validation's MPC solves and their median time (ms).
    mpc_solves: usize,
    mpc_median: f64,
    rocps: u64,
    states: u64,
    rounds: u32,
}

fn outcome(r: &SynthResult) -> String {
    match &r.outcome {
        SynthOutcome::Validated { .. } => "validated".into(),
        SynthOutcome::NoPlan { .. } => "no plan".into(),
        SynthOutcome::Limit { diagnostic } => format!("limit ({})", diagnostic.code),
        SynthOutcome::Error { diagnostics } => {
            let codes: Vec<&str> = diagnostics.iter().map(|d| d.code).collect();
            format!("error ({})", codes.join(", "))
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn run(name: &str, src: &str, opts: &SynthOptions) -> Row {
    let checked = mitlc::check::check(src);
    let Some(model) = checked.model else {
        let codes: Vec<&str> = checked.diagnostics.iter().map(|d| d.code).collect();
        return Row {
            name: name.into(),
            outcome: format!("check failed ({})", codes.join(", ")),
            runs: 0,
            tba: f64::NAN,
            compile: f64::NAN,
            search: f64::NAN,
            validation: f64::NAN,
            total: f64::NAN,
            wall: f64::NAN,
            mpc_solves: 0,
            mpc_median: f64::NAN,
            rocps: 0,
            states: 0,
            rounds: 0,
        };
    };
    let mut results = Vec::new();
    let mut walls = Vec::new();
    for i in 0..REPS {
        let t = Instant::now();
        let r = synth(&model, opts, &mitlc::progress::Silent);
        let w = t.elapsed().as_secs_f64();
        results.push(r);
        walls.push(w);
        if i == 0 && w > SLOW_SECONDS {
            break;
        }
    }
    let m = |f: &dyn Fn(&SynthResult) -> f64| median(results.iter().map(f).collect());
    // Counters are deterministic: take them (and the outcome) from the first run.
    let first = &results[0];
    Row {
        name: name.into(),
        outcome: outcome(first),
        runs: results.len(),
        tba: m(&|r| r.timings.tba),
        compile: m(&|r| r.timings.compile),
        search: m(&|r| r.timings.search),
        validation: m(&|r| r.timings.validation),
        total: m(&|r| r.timings.total),
        wall: median(walls),
        mpc_solves: first.timings.mpc_solves,
        mpc_median: m(&|r| 1e3 * r.timings.mpc_median),
        rocps: first.stats.rocps_solved,
        states: first.stats.product_states,
        rounds: first.stats.rounds,
    }
}

fn print_header() {
    println!(
        "| case | outcome | runs | tba s | compile s | search s | validation s | total s | wall s | MPC solves | MPC median ms | ROCPs solved | product states | rounds |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
}

fn print_row(r: &Row) {
    println!(
        "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {:.3} | {} | {} | {} |",
        r.name,
        r.outcome,
        r.runs,
        r.tba,
        r.compile,
        r.search,
        r.validation,
        r.total,
        r.wall,
        r.mpc_solves,
        r.mpc_median,
        r.rocps,
        r.states,
        r.rounds
    );
}

/// The paper example with its `bounds` line replaced by `[-s, s] x [-s, s]`.
fn with_bounds(paper: &str, s: i32) -> String {
    paper
        .lines()
        .map(|l| {
            if l.trim_start().starts_with("bounds") {
                format!("  bounds = [-{s}, {s}] x [-{s}, {s}];")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Everything of the paper example before its first agent (workspace, timing, controller).
fn header(paper: &str, s: i32) -> String {
    let text = with_bounds(paper, s);
    let cut = text.find("\nagent ").unwrap_or(text.len());
    text[..cut].to_string()
}

/// Hex cell (q, r) to its centre, R = 1: x = 1.5 q, y = (q + 2 r) rh.
fn centre(q: i32, r: i32) -> (f64, f64) {
    (1.5 * q as f64, (q + 2 * r) as f64 * 3f64.sqrt() / 2.0)
}

/// Agents in groups of three with the paper's starts and windows; every task is a single cell
/// three steps from the start. `offsets` are the groups' cell offsets.
fn agents_spec(paper: &str, s: i32, offsets: &[(i32, i32)]) -> String {
    // (start cell, target cell 3 steps away, window) of the paper's three agents.
    let base = [
        ((0, 5), (0, 2), "F[15, 27]"),
        ((-4, -2), (-1, -3), "F[7.5, 22]"),
        ((5, -6), (2, -3), "F[0, 19]"),
    ];
    let mut agents = Vec::new();
    for (g, &(dq, dr)) in offsets.iter().enumerate() {
        for (k, &((sq, sr), (tq, tr), win)) in base.iter().enumerate() {
            agents.push((
                format!("a{}", 3 * g + k + 1),
                (sq + dq, sr + dr),
                (tq + dq, tr + dr),
                win,
            ));
        }
    }
    let sensing = 18.0;
    let mut out = header(paper, s);
    out.push('\n');
    for (i, (name, (sq, sr), (tq, tr), win)) in agents.iter().enumerate() {
        let (xi, yi) = centre(*sq, *sr);
        let nbrs: Vec<&str> = agents
            .iter()
            .enumerate()
            .filter(|&(j, (_, (q, r), _, _))| {
                let (xj, yj) = centre(*q, *r);
                j != i && ((xi - xj).powi(2) + (yi - yj).powi(2)).sqrt() <= sensing
            })
            .map(|(_, a)| a.0.as_str())
            .collect();
        let mut dynamics = "-2 * x".to_string();
        for n in &nbrs {
            dynamics.push_str(&format!(" + {n}"));
        }
        if let Some(first) = nbrs.first() {
            dynamics.push_str(&format!(" - sin(x - {first})^2"));
        }
        dynamics.push_str(" + u");
        out.push_str(&format!(
            "\nagent {name} {{\n  start = ({}, {} * rh);\n  sensing = {sensing};\n  umax = 60;\n  label goal_{name} = cells ({tq}, {tr});\n  dynamics = {dynamics};\n  task = {win} goal_{name};\n}}\n",
            1.5 * *sq as f64,
            sq + 2 * sr,
        ));
    }
    out
}

/// The `.mitlsys` files of a directory, sorted.
fn spec_files(dir: &str) -> Vec<std::path::PathBuf> {
    let mut specs: Vec<_> = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "mitlsys"))
                .collect()
        })
        .unwrap_or_default();
    specs.sort();
    specs
}

/// The fine-time aims of issue 24 (`benches/fine_time/`: their automata are too large for
/// the snapshots of `specs/`), each with its `step` and `sample` written in it.
fn fine_time() {
    println!("\n### benches/fine_time/ (default options)\n");
    print_header();
    for p in spec_files(concat!(env!("CARGO_MANIFEST_DIR"), "/benches/fine_time")) {
        let Ok(src) = std::fs::read_to_string(&p) else {
            continue;
        };
        let name = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        print_row(&run(&name, &src, &SynthOptions::default()));
    }
}

fn main() {
    if std::env::var_os("SYNTH_BENCH_FINE").is_some() {
        fine_time();
        return;
    }
    let specs = spec_files(concat!(env!("CARGO_MANIFEST_DIR"), "/specs"));

    // `SYNTH_BENCH_PAPER=1`: only the paper example and the cases built from it.
    let paper_only = std::env::var_os("SYNTH_BENCH_PAPER").is_some();
    println!("### specs/ (default options)\n");
    print_header();
    let mut paper = String::new();
    for p in &specs {
        let Ok(src) = std::fs::read_to_string(p) else {
            continue;
        };
        let name = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        if name == "paper_example" {
            paper = src.clone();
        } else if paper_only {
            continue;
        }
        print_row(&run(&name, &src, &SynthOptions::default()));
    }
    if !paper_only {
        fine_time();
    }
    if paper.is_empty() {
        println!("specs/paper_example.mitlsys not found: no scaling cases");
        return;
    }

    let limited = SynthOptions {
        max_seconds: Some(60.0),
        ..Default::default()
    };

    println!("\n### paper example, workspace size (max_seconds = 60)\n");
    print_header();
    for s in [10, 20, 40] {
        let name = format!("paper, {}×{}", 2 * s, 2 * s);
        print_row(&run(&name, &with_bounds(&paper, s), &limited));
    }

    // Groups: a cell offset (14, -7) moves a group by (21, 0), (0, 12) by (0, 20.8); groups
    // at (±21, ±20.8) are more than 26 apart at their closest agents (sensing radius 18).
    println!("\n### number of agents, workspace 64×64 (max_seconds = 60)\n");
    print_header();
    let cases: Vec<(&str, Vec<(i32, i32)>)> = vec![
        ("3 agents (1 group)", vec![(0, 0)]),
        ("6 agents (2 groups)", vec![(-14, 7), (14, -7)]),
        (
            "12 agents (4 groups)",
            vec![(-14, 19), (14, 5), (-14, -5), (14, -19)],
        ),
        // Groups 21 apart: agent 3 of the first group is 7.5 from agent 2 of the second, so
        // the six agents form one component of the neighbour graph.
        ("6 agents (1 component)", vec![(0, 0), (14, -7)]),
    ];
    for (name, offsets) in cases {
        let src = agents_spec(&paper, 32, &offsets);
        if std::env::var_os("SYNTH_BENCH_PRINT").is_some() {
            eprintln!("---- {name}\n{src}");
        }
        print_row(&run(name, &src, &limited));
    }
}
