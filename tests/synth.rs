//! `mitlc synth` end to end: every spec in `specs/` through the real binary, the paper
//! example's plan and picture snapshot-tested, every plan re-checked independently of the
//! search, and the output independent of the thread count.

use mitlc::mitl::word::LassoWord;
use mitlc::synth::{self, SynthOutcome};
use std::path::Path;
use std::process::Command;

fn mitlc(args: &[&str], threads: Option<&str>) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mitlc"));
    c.args(args).current_dir(env!("CARGO_MANIFEST_DIR"));
    if let Some(t) = threads {
        c.env("RAYON_NUM_THREADS", t);
    }
    c.output().expect("run mitlc")
}

fn model(path: &str) -> mitlc::model::Model {
    let src =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).expect("spec");
    let out = mitlc::check::check(&src);
    out.model.expect("spec checks")
}

#[test]
fn the_paper_example_gives_a_validated_plan_and_its_picture() {
    let dir = std::env::temp_dir().join(format!("mitlc-synth-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let svg = dir.join("paper.svg");
    let out = mitlc(
        &[
            "synth",
            "specs/paper_example.mitlsys",
            "--svg",
            svg.to_str().expect("utf-8 path"),
        ],
        None,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(stdout.contains("validation: passed"), "{stdout}");
    for task in [
        "F[15, 27] red holds",
        "F[7.5, 22] green holds",
        "F[0, 19] grey holds",
    ] {
        assert!(stdout.contains(task), "{task} not in {stdout}");
    }
    assert!(!stdout.contains("FAIL"), "{stdout}");
    insta::assert_snapshot!("paper_example_plan", stdout);
    let picture = std::fs::read_to_string(&svg).expect("svg written");
    assert!(picture.starts_with("<svg") && picture.trim_end().ends_with("</svg>"));
    insta::assert_snapshot!("paper_example_svg", picture);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_spec_gives_a_validated_plan_or_exits_1() {
    insta::glob!("../specs", "*.mitlsys", |path| {
        let rel = format!(
            "specs/{}",
            path.file_name().and_then(|f| f.to_str()).expect("name")
        );
        let out = mitlc(&["synth", &rel, "--quiet"], None);
        let stdout = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let infeasible = rel.contains("unreachable");
        if infeasible {
            assert_eq!(out.status.code(), Some(1), "{rel}: {stderr}");
            assert!(stdout.is_empty());
        } else {
            assert_eq!(out.status.code(), Some(0), "{rel}: {stderr}");
            assert!(stdout.contains("validation: passed"), "{rel}: {stdout}");
        }
    });
}

#[test]
fn every_plan_is_rechecked_independently_of_the_search() {
    for spec in [
        "specs/paper_example.mitlsys",
        "specs/surveillance.mitlsys",
        "specs/ball_delivery.mitlsys",
        "specs/request_response_fine.mitlsys",
    ] {
        let m = model(spec);
        let res = synth::synth(&m, &Default::default(), &mitlc::progress::Silent);
        let SynthOutcome::Validated {
            plan, validation, ..
        } = &res.outcome
        else {
            panic!("{spec}: no validated plan: {:?}", res.outcome);
        };
        // Adjacent cells, times μ·T, each transition enabled by the ROCP in its context, each
        // task true on its word by the evaluator of Definition 4.
        let enabled =
            |k: &mitlc::abstraction::TransitionKey| res.decided.get(k).is_some_and(|r| r.enabled);
        let holds = |i: usize, w: &LassoWord| match &m.agents[i].task {
            Some(t) => mitlc::mitl::eval::holds(&t.formula, w),
            None => true,
        };
        if let Err(e) = mitlc::search::recheck(plan, &m, &enabled, &holds) {
            panic!("{spec}: {e}");
        }
        // The executed trajectories visit the planned cells at every t_k.
        assert!(validation.passed());
        for (i, run) in plan.agents.iter().enumerate() {
            let w = validation.words[i]
                .as_ref()
                .expect("word read off the trajectory");
            assert_eq!(w.len(), run.cells.len());
            assert_eq!(w.loop_start, run.loop_start);
        }
    }
}

/// Fine time (docs/search.md): at `step = 0.5` the agent's relaxed product is over
/// `RELAXED_FIRST` states, so the subsumption search plans it, the plan is validated, and the
/// output does not depend on the thread count; under `--optimal` subsumption is not used.
#[test]
fn a_fine_time_spec_is_planned_by_subsumption() {
    let spec = "specs/request_response_fine.mitlsys";
    let one = mitlc(&["synth", spec, "--format", "json"], Some("1"));
    let two = mitlc(&["synth", spec, "--format", "json"], Some("2"));
    assert_eq!(one.status.code(), Some(0));
    assert!(
        one.stdout == two.stdout,
        "JSON plans differ between 1 and 2 threads"
    );
    let env: serde_json::Value = serde_json::from_slice(&one.stdout).expect("json");
    let v = &env["result"];
    assert_eq!(v["validation"]["passed"], serde_json::Value::Bool(true));
    assert_eq!(v["search"]["subsumption"], 1);
    assert_eq!(v["search"]["exact"], 0);
    let m = model(spec);
    let opts = synth::SynthOptions {
        optimal: true,
        max_states: Some(50_000),
        ..Default::default()
    };
    let res = synth::synth(&m, &opts, &mitlc::progress::Silent);
    assert!(
        !matches!(res.outcome, SynthOutcome::Validated { .. }),
        "--optimal within 50,000 states: the exact search alone cannot plan it"
    );
}

#[test]
fn output_is_identical_whatever_the_thread_count() {
    let one = mitlc(
        &["synth", "specs/paper_example.mitlsys", "--format", "json"],
        Some("1"),
    );
    let two = mitlc(
        &["synth", "specs/paper_example.mitlsys", "--format", "json"],
        Some("2"),
    );
    assert_eq!(one.status.code(), Some(0));
    assert!(
        one.stdout == two.stdout,
        "JSON plans differ between 1 and 2 threads"
    );
    let env: serde_json::Value = serde_json::from_slice(&one.stdout).expect("json");
    assert_eq!(env["status"], "ok");
    let v = &env["result"];
    assert_eq!(v["validation"]["passed"], serde_json::Value::Bool(true));
    assert_eq!(v["agents"].as_array().map(|a| a.len()), Some(3));
    // Inputs per transition and sample, and the trajectory at every integration step.
    let a0 = &v["agents"][0];
    let transitions = a0["steps"].as_array().map(|s| s.len()).unwrap_or(0);
    assert_eq!(a0["inputs"].as_array().map(|s| s.len()), Some(transitions));
    assert_eq!(a0["inputs"][0].as_array().map(|s| s.len()), Some(24));
    assert!(a0["trajectory"].as_array().map(|s| s.len()).unwrap_or(0) > transitions * 24 * 10);
}

#[test]
fn a_deadline_unreachable_on_the_geometry_is_explained_with_its_numbers() {
    let out = mitlc(&["synth", "specs/deadline_unreachable.mitlsys"], None);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("[E0605]"), "{stderr}");
    // The numbers, independently: hex distance from the start cell to the goal cell on the
    // unobstructed grid, times T, against the window's end.
    let m = model("specs/deadline_unreachable.mitlsys");
    let rover = &m.agents[0];
    let goal = rover.props[0].cells[0];
    let k = rover.start_cell.distance(goal);
    let earliest = mitlc::rational::to_f64(&m.timing.step) * f64::from(k);
    assert_eq!((k, earliest), (5, 10.0));
    assert!(
        stderr.contains(&format!("is {k} steps from the start cell")),
        "{stderr}"
    );
    assert!(
        stderr.contains("the earliest arrival is at 10, after the window [0, 6] closes"),
        "{stderr}"
    );
    assert!(
        stderr.contains("the window would have to end at 10 or later"),
        "{stderr}"
    );
    insta::assert_snapshot!(stderr);
}

#[test]
fn timings_count_one_mpc_solve_per_agent_and_simulated_sample() {
    // `--timings` reports the validation's MPC solves: one per agent at every sample the
    // validation simulates, which the JSON result gives as each agent's trajectory (ten
    // integration steps per sample here). stdout is the same with and without `--timings`.
    let with = mitlc(
        &[
            "synth",
            "specs/paper_example.mitlsys",
            "--format",
            "json",
            "--timings",
        ],
        None,
    );
    let without = mitlc(
        &["synth", "specs/paper_example.mitlsys", "--format", "json"],
        None,
    );
    assert_eq!(with.stdout, without.stdout);
    let v: serde_json::Value = serde_json::from_slice(&with.stdout).expect("json");
    let r = &v["result"];
    // The sampling period is printed exactly, as a decimal string.
    let h: f64 = r["sample"]
        .as_str()
        .and_then(|t| t.parse().ok())
        .expect("sample");
    let per_sample = h / r["validation"]["integration_step"].as_f64().expect("step");
    let samples: f64 = r["agents"]
        .as_array()
        .expect("agents")
        .iter()
        .map(|a| (a["trajectory"].as_array().expect("trajectory").len() - 1) as f64 / per_sample)
        .sum();
    let err = String::from_utf8_lossy(&with.stderr);
    let line = err
        .lines()
        .find(|l| l.starts_with("mpc: "))
        .unwrap_or_else(|| panic!("no mpc line: {err}"));
    let count: f64 = line
        .trim_start_matches("mpc: ")
        .split(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .expect("a count");
    assert!(
        samples > 0.0 && count == samples.round(),
        "{line}: {samples} samples"
    );
    assert!(
        line.contains(" median ") && line.contains(" p95 "),
        "{line}"
    );
}
