//! Issue 12, "Limits that hold": one test per row of the issue's table, through the binary,
//! asserting the exit status, the diagnostic code and the key words of the message. Large
//! inputs are generated here; the heavy ones are `#[ignore]`d (figures in docs/PERFORMANCE.md).
//! The automaton's rows (E0402 names the cap hit; `max_seconds` and `max_memory` bound the
//! construction and the emptiness check of `check` and `tba`) are in their own section; the
//! end-to-end `max_seconds` budget of `synth` belongs to other work.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_mitlc");

mod limits_common;
use limits_common::{automaton_spec, team, temp, LONG_TO_BUILD, TINY};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn paper() -> String {
    std::fs::read_to_string(root().join("specs/paper_example.mitlsys")).expect("paper example")
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("run mitlc")
}

fn run_path(cmd: &str, p: &Path, extra: &[&str]) -> Output {
    Command::new(BIN)
        .arg(cmd)
        .arg(p)
        .args(extra)
        .output()
        .expect("run mitlc")
}

/// Runs `mitlc CMD FILE EXTRA…` and returns its output with the time from the start to the
/// first byte it writes on stderr: when the run reported its diagnostics. (A run stopped at a
/// limit exits after that by tearing down its memory, hundreds of MB for the automaton tests,
/// which takes the kernel tens of milliseconds more and is no part of the limit.)
fn run_to_diagnostic(cmd: &str, p: &Path, extra: &[&str]) -> (Output, f64) {
    use std::io::Read;
    let t0 = std::time::Instant::now();
    let mut child = Command::new(BIN)
        .arg(cmd)
        .arg(p)
        .args(extra)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run mitlc");
    let mut out = child.stdout.take().expect("stdout");
    let reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = out.read_to_end(&mut v);
        v
    });
    let mut err = child.stderr.take().expect("stderr");
    let mut stderr = vec![0u8; 1];
    let n = err.read(&mut stderr).unwrap_or(0);
    let secs = t0.elapsed().as_secs_f64();
    stderr.truncate(n);
    let _ = err.read_to_end(&mut stderr);
    let status = child.wait().expect("wait");
    let stdout = reader.join().unwrap_or_default();
    (
        Output {
            status,
            stdout,
            stderr,
        },
        secs,
    )
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).expect("one JSON object on stdout")
}

/// Codes of the rendered diagnostics, in order.
fn codes(text: &str) -> Vec<String> {
    text.lines()
        .filter_map(|l| l.strip_prefix('['))
        .filter_map(|l| l.split_once(']'))
        .map(|(c, _)| c.to_string())
        .collect()
}

// ---- sample = 3e-5 / 3e-9 -----------------------------------------------------------------

#[test]
fn a_sampling_period_of_3e_5_or_3e_9_is_refused_before_allocating() {
    let _shared = beside_other_untimed_runs();
    for h in ["3e-5", "3e-9"] {
        let src = paper().replace("sample = 0.125;", &format!("sample = {h};"));
        assert!(
            src.contains(h),
            "the paper example's sample was not replaced"
        );
        let p = temp(&format!("sample_{h}.mitlsys"), src.as_bytes());
        for cmd in ["check", "synth"] {
            let o = run_path(cmd, &p, &[]);
            let e = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "{cmd} {h}: {e}");
            assert!(e.contains("[E0340]"), "{cmd} {h}: {e}");
            assert!(e.contains("samples per step"), "{e}");
            assert!(e.contains("at most 10000"), "{e}");
            assert!(o.stdout.is_empty() || cmd == "check");
        }
    }
}

#[test]
fn the_sampling_memory_is_checked_against_max_memory() {
    let _shared = beside_other_untimed_runs();
    // 24,000 samples per step is under the bound but one ROCP needs about 560 MiB.
    let src = paper()
        .replace("sample = 0.125;", "sample = 0.000125;")
        .replace("timing {", "limits { max_memory = 1e8; }\ntiming {");
    let p = temp("sample_memory.mitlsys", src.as_bytes());
    let o = run_path("check", &p, &[]);
    let e = stderr(&o);
    // 3 / 0.000125 = 24000 > 10000: the bound first.
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("[E0340]"), "{e}");
    let src = paper()
        .replace("sample = 0.125;", "sample = 0.0003;")
        .replace("timing {", "limits { max_memory = 1e8; }\ntiming {");
    let p = temp("sample_memory2.mitlsys", src.as_bytes());
    let o = run_path("check", &p, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("[E0339]"), "{e}");
    assert!(e.contains("10000 samples per step"), "{e}");
    assert!(
        e.contains("the limit `max_memory` is 95.4 MiB, set in the spec"),
        "{e}"
    );
}

// ---- max_cells = 2^64 - 1 on a 10^4 × 10^4 workspace, hex side 0.01 --------------------------

#[test]
fn a_huge_grid_with_max_cells_lifted_is_refused_by_the_memory_limit() {
    let _shared = beside_other_untimed_runs();
    let src = paper()
        .replace(
            "timing {",
            "limits { max_cells = 18446744073709551615; }\ntiming {",
        )
        .replace(
            "bounds = [-10, 10] x [-10, 10];",
            "bounds = [-5000, 5000] x [-5000, 5000];",
        )
        .replace("hex_side = 1;", "hex_side = 0.01;");
    assert!(src.contains("hex_side = 0.01;") && src.contains("[-5000, 5000]"));
    let p = temp("huge_grid.mitlsys", src.as_bytes());
    let o = run_path("check", &p, &["--max-memory", "2G"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert_eq!(codes(&e).first().map(String::as_str), Some("E0339"), "{e}");
    assert!(e.contains("the grid of about 384900859117 cells"), "{e}");
    assert!(e.contains("TiB, more than the memory limit"), "{e}");
    assert!(
        e.contains("the limit `max_memory` is 2.0 GiB, set on the command line by `--max-memory`"),
        "{e}"
    );
}

// ---- 47,000 agents that all see each other ---------------------------------------------------

#[test]
#[ignore = "heavy: 47,000 agents (7 MB); figures in docs/PERFORMANCE.md"]
fn forty_seven_thousand_agents_that_all_see_each_other_end_in_a_diagnostic() {
    let _shared = beside_other_untimed_runs();
    let p = temp("close_47000.mitlsys", team(47_000, true).as_bytes());
    let o = run_path("check", &p, &["--max-memory", "4G"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{}", &e[..e.len().min(2000)]);
    assert!(e.contains("[E0339]") && e.contains("the neighbour lists"));
}

#[test]
#[ignore = "heavy: 1k, 10k and 50k agents; figures in docs/PERFORMANCE.md"]
fn large_teams_check() {
    let _shared = beside_other_untimed_runs();
    for n in [1000, 10_000, 50_000] {
        let p = temp(&format!("team_{n}.mitlsys"), team(n, false).as_bytes());
        let o = run_path("check", &p, &["--format", "json"]);
        assert_eq!(o.status.code(), Some(0), "{n} agents");
        let v = json(&o);
        assert_eq!(v["status"], "ok");
        assert_eq!(
            v["result"][0]["summary"]["agents"].as_array().map(Vec::len),
            Some(n)
        );
    }
}

// ---- 3,000 / 10,000 warnings -------------------------------------------------------------------

fn warnings(n: usize) {
    // n unused constants: one W0004 each, every one rendered with its line.
    let mut src: String = (0..n).map(|i| format!("let c{i} = {i};\n")).collect();
    src.push_str(TINY);
    let p = temp(&format!("warn_{n}.mitlsys"), src.as_bytes());
    let o = run_path("check", &p, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{}", &e[..e.len().min(2000)]);
    let w = codes(&e).iter().filter(|c| *c == "W0004").count();
    // The n constants and TINY's own `unused`.
    assert_eq!(w, n + 1);
    assert!(e.contains(&format!("constant `c{}` is never used", n - 1)));
    let o = run_path("check", &p, &["--format", "json"]);
    assert_eq!(
        json(&o)["diagnostics"].as_array().map(Vec::len),
        Some(n + 1)
    );
}

#[test]
fn agents_in_one_cell_each_get_one_warning() {
    let _shared = beside_other_untimed_runs();
    // 3,000 agents in one cell: W0003 for each after the first, paired with the previous one.
    let p = temp("one_cell_3000.mitlsys", team(3000, true).as_bytes());
    let o = run_path("check", &p, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{}", &e[..e.len().min(2000)]);
    assert_eq!(codes(&e).iter().filter(|c| *c == "W0003").count(), 2999);
    assert!(e.contains("agents `a2998` and `a2999` start in the same cell"));
}

#[test]
fn three_thousand_warnings_are_all_rendered() {
    let _shared = beside_other_untimed_runs();
    warnings(3000);
}

#[test]
#[ignore = "heavy: 10,000 warnings; figures in docs/PERFORMANCE.md"]
fn ten_thousand_warnings_are_all_rendered() {
    let _shared = beside_other_untimed_runs();
    warnings(10_000);
}

// ---- --max-states 100; --max-seconds 0, nan, 1e400, -1 ----------------------------------------

#[test]
fn the_state_limit_given_on_the_command_line_is_the_one_reported() {
    let _shared = beside_other_untimed_runs();
    let p = temp("tiny_states.mitlsys", TINY.as_bytes());
    let o = run_path("synth", &p, &["--max-states", "1"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("[E0603]"), "{e}");
    assert!(
        e.contains("the limit is 1\n") || e.contains("the limit is 1 "),
        "{e}"
    );
    assert!(!e.contains("1000000"), "{e}");
    assert!(
        e.contains("set on the command line by `--max-states`"),
        "{e}"
    );
}

#[test]
fn command_line_limits_are_validated_like_spec_values() {
    let _shared = beside_other_untimed_runs();
    let p = temp("tiny_flags.mitlsys", TINY.as_bytes());
    let p = p.to_str().expect("utf-8 path");
    for (flag, v, words) in [
        ("--max-seconds", "0", "must be positive"),
        ("--max-seconds", "-1", "must be positive"),
        ("--max-seconds", "nan", "not a number"),
        ("--max-seconds", "1e400", "not finite"),
        ("--max-seconds", "inf", "not finite"),
        ("--max-states", "0", "whole number from 1"),
        ("--max-states", "1.5", "whole number from 1"),
        ("--max-validation-retries", "-1", "whole number from 0"),
        ("--max-memory", "0", "at least"),
        ("--max-memory", "12Q", "unknown unit"),
    ] {
        let arg = format!("{flag}={v}");
        let o = run(&["synth", p, &arg]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{arg}: {e}");
        assert!(e.contains(flag) && e.contains(words), "{arg}: {e}");
        assert!(o.stdout.is_empty());
    }
}

// ---- dynamics x / (x - x) ------------------------------------------------------------------------

#[test]
fn nan_dynamics_are_a_dynamics_diagnostic_not_a_solver_failure() {
    let _shared = beside_other_untimed_runs();
    let src = TINY.replace("dynamics = -0.1 * x + u;", "dynamics = x / (x - x) + u;");
    let p = temp("nan_dyn.mitlsys", src.as_bytes());
    for cmd in ["check", "synth"] {
        let o = run_path(cmd, &p, &[]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{cmd}: {e}");
        assert!(e.contains("[E0221]"), "{cmd}: {e}");
        assert!(!e.contains("[E0607]"), "{e}");
        assert!(e.contains("not finite at its start"), "{e}");
        // The primary label is on the division.
        assert!(e.contains("x / (x - x)"), "{e}");
    }
}

// ---- non-UTF-8 bytes -------------------------------------------------------------------------------

#[test]
fn non_utf8_input_is_a_diagnostic_with_its_byte_offset() {
    let _shared = beside_other_untimed_runs();
    let mut bytes = TINY.as_bytes().to_vec();
    bytes.splice(0..0, b"// D\xfcsseldorf\n".iter().copied());
    let p = temp("latin1.mitlsys", &bytes);
    for cmd in ["check", "synth"] {
        let o = run_path(cmd, &p, &[]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{cmd}: {e}");
        assert!(e.contains("[E0011]"), "{e}");
        assert!(e.contains("not valid UTF-8: byte 4 (0xFC)"), "{e}");
    }
    let o = run_path("check", &p, &["--format", "json"]);
    let v = json(&o);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(v["status"], "invalid");
    assert_eq!(v["diagnostics"][0]["code"], "E0011");
    assert_eq!(v["diagnostics"][0]["primary"]["span"]["start"], 4);
}

// ---- CR-only line endings ----------------------------------------------------------------------------

#[test]
fn a_carriage_return_alone_is_a_line_break() {
    let _shared = beside_other_untimed_runs();
    let lf = temp("lf.mitlsys", paper().as_bytes());
    let cr = temp("cr.mitlsys", paper().replace('\n', "\r").as_bytes());
    let a = run_path("check", &lf, &[]);
    let b = run_path("check", &cr, &[]);
    assert_eq!(b.status.code(), Some(0), "{}", stderr(&b));
    assert!(!a.stdout.is_empty());
    assert_eq!(a.stdout, b.stdout);
    // And a diagnostic in a CR-only file points at the right line.
    let bad = TINY.replace("umax = 5;", "umax = -5;").replace('\n', "\r");
    let p = temp("cr_bad.mitlsys", bad.as_bytes());
    let o = run_path("check", &p, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("cr_bad.mitlsys:7:"), "{e}");
}

// ---- umax = inf; sensing = ∞; ------------------------------------------------------------------------

#[test]
fn infinity_where_a_number_is_required_says_so() {
    let _shared = beside_other_untimed_runs();
    for (from, to, key) in [
        ("umax = 5;", "umax = inf;", "umax"),
        ("sensing = 3;", "sensing = ∞;", "sensing"),
    ] {
        let p = temp(
            &format!("inf_{key}.mitlsys"),
            TINY.replace(from, to).as_bytes(),
        );
        let o = run_path("check", &p, &[]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert_eq!(codes(&e), ["E0010"], "{e}");
        assert!(e.contains("a finite number is required here"), "{e}");
        assert!(
            e.contains(&format!("give the value of `{key}` as a finite number")),
            "{e}"
        );
    }
}

// ---- start outside the workspace ------------------------------------------------------------------------

#[test]
fn a_start_outside_the_workspace_is_the_only_error_reported() {
    let _shared = beside_other_untimed_runs();
    // a1 is moved out; a2 and a3 are coupled to it: no knock-on "not a neighbour" errors.
    let src = paper();
    let start = src.find("start = (0,").expect("a1's start");
    let end = start + src[start..].find(';').expect("end of start");
    let moved = format!("{}start = (0, 40){}", &src[..start], &src[end..]);
    let p = temp("outside.mitlsys", moved.as_bytes());
    let o = run_path("check", &p, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    let c = codes(&e);
    assert_eq!(c.first().map(String::as_str), Some("E0316"), "{e}");
    assert!(!c.iter().any(|c| c == "E0118"), "{e}");
    assert!(e.contains("the start lies outside the workspace"), "{e}");
}

// ---- tba --formula F --agent X; lower --from-start --cell ------------------------------------------------

#[test]
fn tba_agent_with_formula_is_a_usage_error() {
    let _shared = beside_other_untimed_runs();
    let o = run(&["tba", "--formula", "F p", "--agent", "a1"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("--agent") && e.contains("--formula"), "{e}");
    assert!(o.stdout.is_empty());
}

#[test]
fn lower_from_start_with_another_cell_is_a_usage_error() {
    let _shared = beside_other_untimed_runs();
    let p = root().join("specs/paper_example.mitlsys");
    let o = run_path(
        "lower",
        &p,
        &[
            "--agent",
            "a1",
            "--dir",
            "S",
            "--from-start",
            "--cell",
            "0,0",
        ],
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("`--from-start`") && e.contains("`--cell 0,0` names another cell"),
        "{e}"
    );
    assert!(!e.contains("E0541"), "{e}");
    // With the start cell itself it runs.
    let o = run_path(
        "lower",
        &p,
        &[
            "--agent",
            "a1",
            "--dir",
            "S",
            "--from-start",
            "--cell",
            "0,5",
        ],
    );
    assert_ne!(o.status.code(), Some(2), "{}", stderr(&o));
}

// ---- check --format json missing.mitlsys; several files ---------------------------------------------------

#[test]
fn check_json_reports_a_missing_file_in_the_envelope() {
    let _shared = beside_other_untimed_runs();
    let o = run(&["check", "--format", "json", "/nonexistent/missing.mitlsys"]);
    assert_eq!(o.status.code(), Some(2));
    let v = json(&o);
    assert_eq!(v["command"], "check");
    assert_eq!(v["status"], "io_error");
    assert_eq!(v["exit_code"], 2);
    assert_eq!(v["diagnostics"][0]["code"], "E0012");
    assert_eq!(v["diagnostics"][0]["file"], "/nonexistent/missing.mitlsys");
    assert!(v["diagnostics"][0]["message"]
        .as_str()
        .unwrap_or("")
        .contains("cannot read"));
    assert_eq!(v["result"][0]["status"], "io_error");

    let good = root().join("specs/paper_example.mitlsys");
    let good = good.to_str().expect("path");
    let o = run(&[
        "check",
        "--format",
        "json",
        good,
        "/nonexistent/missing.mitlsys",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let v = json(&o);
    let files: Vec<&str> = v["result"]
        .as_array()
        .expect("result array")
        .iter()
        .map(|r| r["file"].as_str().unwrap_or(""))
        .collect();
    assert_eq!(files, [good, "/nonexistent/missing.mitlsys"]);
    assert_eq!(v["result"][0]["status"], "ok");
    assert!(v["result"][0]["summary"].is_object());
}

#[test]
fn dash_reads_standard_input() {
    let _shared = beside_other_untimed_runs();
    let mut child = Command::new(BIN)
        .args(["check", "--format", "json", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("spawn");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(TINY.as_bytes())
        .expect("write stdin");
    let o = child.wait_with_output().expect("wait");
    assert_eq!(o.status.code(), Some(0));
    let v = json(&o);
    assert_eq!(v["result"][0]["file"], "<stdin>");
    assert_eq!(v["diagnostics"][0]["code"], "W0004");
    assert_eq!(v["diagnostics"][0]["file"], "<stdin>");
}

// ---- synth --format json with warnings --------------------------------------------------------------------

#[test]
fn synth_json_has_one_shape_with_the_warnings_on_success_and_failure() {
    let _shared = beside_other_untimed_runs();
    let p = temp("tiny_json.mitlsys", TINY.as_bytes());
    let ok = run_path("synth", &p, &["--format", "json"]);
    let lim = run_path("synth", &p, &["--format", "json", "--max-states", "1"]);
    assert_eq!(ok.status.code(), Some(0));
    assert_eq!(lim.status.code(), Some(1));
    assert!(
        ok.stderr.is_empty() && lim.stderr.is_empty(),
        "{}",
        stderr(&ok)
    );
    let (a, b) = (json(&ok), json(&lim));
    let keys = |v: &serde_json::Value| -> Vec<String> {
        v.as_object().expect("object").keys().cloned().collect()
    };
    assert_eq!(keys(&a), keys(&b));
    assert_eq!(
        (a["status"].as_str(), b["status"].as_str()),
        (Some("ok"), Some("limit"))
    );
    assert_eq!(a["diagnostics"][0]["code"], "W0004");
    assert_eq!(a["diagnostics"][0]["severity"], "warning");
    let bc: Vec<&str> = b["diagnostics"]
        .as_array()
        .expect("diagnostics")
        .iter()
        .map(|d| d["code"].as_str().unwrap_or(""))
        .collect();
    assert_eq!(bc, ["W0004", "E0603"]);
    assert_eq!(a["result"]["schema"], "mitlc-plan/1");
    assert!(b["result"].is_null());
}

// ---- output files and Ctrl-C ----------------------------------------------------------------------------------

#[test]
fn the_svg_is_written_whole_or_not_at_all() {
    let _shared = beside_other_untimed_runs();
    let p = temp("tiny_svg.mitlsys", TINY.as_bytes());
    let svg = p.with_file_name("plan.svg");
    let o = run_path("synth", &p, &["--svg", svg.to_str().expect("path")]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&svg).expect("svg written");
    assert!(text.trim_end().ends_with("</svg>"));
    let dir = std::fs::read_dir(svg.parent().expect("dir")).expect("list");
    assert!(
        !dir.flatten()
            .any(|e| e.file_name().to_string_lossy().ends_with(".tmp")),
        "a temporary file is left"
    );
    // Into a directory that does not exist: exit 2, no plan on stdout, no file.
    let bad = p.with_file_name("no-such-dir/plan.svg");
    let o = run_path("synth", &p, &["--svg", bad.to_str().expect("path")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(o.stdout.is_empty());
    assert!(stderr(&o).contains("cannot write"));
    assert!(!bad.exists());
}

#[test]
fn ctrl_c_ends_a_long_synth_with_exit_130_and_no_output() {
    let _shared = beside_other_untimed_runs();
    // The paper example sampled at 0.01 runs for minutes.
    let src = paper().replace("sample = 0.125;", "sample = 0.01;");
    let p = temp("long.mitlsys", src.as_bytes());
    let svg = p.with_file_name("long.svg");
    let mut child = Command::new(BIN)
        .arg("synth")
        .arg(&p)
        .args(["--quiet", "--svg"])
        .arg(&svg)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    std::thread::sleep(std::time::Duration::from_millis(1500));
    // SAFETY: sending a signal to our own child.
    let r = unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    assert_eq!(r, 0);
    // It ends at once; the bound only keeps a broken build from hanging the suite.
    let mut waited = 0;
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        waited += 1;
        if waited > 600 {
            let _ = child.kill();
            panic!("synth did not end after SIGINT");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let o = child.wait_with_output().expect("output");
    assert_eq!(status.code(), Some(130), "{}", stderr(&o));
    assert!(o.stdout.is_empty());
    assert!(!svg.exists());
}

// ---- the envelope on tba and explain --------------------------------------------------------------------------

#[test]
fn tba_and_explain_print_the_same_envelope() {
    let _shared = beside_other_untimed_runs();
    let p = root().join("specs/paper_example.mitlsys");
    let o = run_path("tba", &p, &["--format", "json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(
        (v["command"].as_str(), v["status"].as_str()),
        (Some("tba"), Some("ok"))
    );
    let agents: Vec<&str> = v["result"]
        .as_array()
        .expect("result")
        .iter()
        .map(|r| r["agent"].as_str().unwrap_or(""))
        .collect();
    assert_eq!(agents, ["a1", "a2", "a3"]);
    assert!(v["result"][0]["automaton"]["locations"].is_array());

    let bad = temp(
        "tba_bad.mitlsys",
        TINY.replace("umax = 5;", "umax = inf;").as_bytes(),
    );
    let o = run_path("tba", &bad, &["--format", "json"]);
    assert_eq!(o.status.code(), Some(1));
    let v = json(&o);
    assert_eq!(v["status"], "invalid");
    assert_eq!(v["diagnostics"][0]["code"], "E0010");

    let o = run(&["explain", "E0339", "--format", "json"]);
    assert_eq!(o.status.code(), Some(0));
    let v = json(&o);
    assert_eq!(v["result"]["code"], "E0339");
    assert!(v["result"]["text"]
        .as_str()
        .unwrap_or("")
        .starts_with("# E0339: memory limit"));
    let o = run(&["explain", "E9999", "--format", "json"]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(json(&o)["status"], "usage");
}

#[test]
fn lower_prints_the_envelope_with_the_outcome() {
    let _shared = beside_other_untimed_runs();
    let p = root().join("specs/paper_example.mitlsys");
    let o = run_path(
        "lower",
        &p,
        &["--agent", "a1", "--dir", "S", "--format", "json"],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(
        (v["command"].as_str(), v["status"].as_str()),
        (Some("lower"), Some("ok"))
    );
    assert_eq!(v["result"]["outcome"], "feasible");
    assert_eq!(v["result"]["instance"]["agent"], 0);
    // The text report is the one `lower` prints without `--format json`.
    let text = run_path("lower", &p, &["--agent", "a1", "--dir", "S"]);
    assert_eq!(
        v["result"]["report"].as_str().map(str::as_bytes),
        Some(&text.stdout[..])
    );
    // a2 going south is blocked by connectivity: exit 1 and its explanation in the envelope.
    let o = run_path(
        "lower",
        &p,
        &["--agent", "a2", "--dir", "S", "--format", "json"],
    );
    assert_eq!(o.status.code(), Some(1));
    let v = json(&o);
    assert_eq!(v["status"], "infeasible");
    assert_eq!(v["result"]["outcome"], "infeasible");
    assert!(v["diagnostics"][0]["code"]
        .as_str()
        .is_some_and(|c| c.starts_with("E05")));
}

#[test]
#[ignore = "heavy: 60,000 regions (2.5 MB); figures in docs/PERFORMANCE.md"]
fn sixty_thousand_unused_regions_render_in_text_mode() {
    let _shared = beside_other_untimed_runs();
    let mut src = String::from(
        "workspace { bounds = [-40, 40] x [-40, 40]; hex_side = 1; }\ntiming { step = 2; sample = 0.5; }\n",
    );
    for i in 0..60_000 {
        let (x, y) = ((i % 70) as i64 - 35, ((i / 70) % 70) as i64 - 35);
        src.push_str(&format!(
            "region r{i} = box [{x}, {}] x [{y}, {}];\n",
            x + 1,
            y + 1
        ));
    }
    src.push_str("agent a { start = (0, 0); sensing = 3; umax = 5; label goal = r1; dynamics = -x + u; task = F[0, 10] goal; }\n");
    let p = temp("regions_60k.mitlsys", src.as_bytes());
    let o = run_path("check", &p, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(codes(&e).iter().filter(|c| *c == "W0005").count(), 59_999);
}

#[test]
fn max_seconds_bounds_the_closed_loop_validation_too() {
    let _one = one_timed_run_at_a_time();
    // The paper example sampled at h = 0.01 (300 samples per step): its validation alone took
    // 558 s. Under `--max-seconds 6` the run ends with the time limit's diagnostic, which
    // names the stage, within 10 % of the setting (the deadline is checked at every sample,
    // and one sample's solves at this horizon, N = 300, take up to a few tenths of a second).
    let src = paper().replace("sample = 0.125;", "sample = 0.01;");
    assert!(src.contains("sample = 0.01;"));
    let p = temp("paper_h001.mitlsys", src.as_bytes());
    let t0 = std::time::Instant::now();
    let o = run_path("synth", &p, &["--max-seconds", "6"]);
    let secs = t0.elapsed().as_secs_f64();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("[E0603]") && e.contains("time limit"), "{e}");
    assert!(
        e.contains("closed-loop validation") || e.contains("search time limit"),
        "{e}"
    );
    assert!(secs <= 6.6, "{secs} s for a limit of 6 s");
}

// ---- max_seconds in each of synth's stages (issue 12: one budget for the whole run) --------
// The validation stage is `max_seconds_bounds_the_closed_loop_validation_too` above. Each run
// ends with the time limit's diagnostic, naming its stage, within 10 % of the setting.

/// Runs `synth` on `src` with `--max-seconds SECONDS`: the exit status, stderr and wall time.
fn synth_timed(name: &str, src: &str, seconds: &str, extra: &[&str]) -> (Option<i32>, String, f64) {
    let p = temp(name, src.as_bytes());
    let t0 = std::time::Instant::now();
    let mut args = vec!["--quiet", "--max-seconds", seconds];
    args.extend_from_slice(extra);
    let o = run_path("synth", &p, &args);
    (o.status.code(), stderr(&o), t0.elapsed().as_secs_f64())
}

#[test]
fn max_seconds_bounds_the_search_stage() {
    let _one = one_timed_run_at_a_time();
    // One agent on a 200 × 200 workspace that must be at a cell 60 steps away between 400
    // and 404: the product has millions of states (cells × clock values), searched long
    // before any ROCP is decided.
    let src = TINY
        .replace("[-4, 4] x [-4, 4]", "[-100, 100] x [-100, 100]")
        .replace("cells (1, 0)", "cells (60, 0)")
        .replace("F[0, 10] goal", "F[400, 404] goal");
    assert!(src.contains("F[400, 404] goal") && src.contains("(60, 0)"));
    let (code, e, secs) = synth_timed(
        "big_search.mitlsys",
        &src,
        "3",
        &["--max-states", "100000000"],
    );
    assert_eq!(code, Some(1), "{e}");
    assert!(
        e.contains("[E0603]") && e.contains("search time limit reached"),
        "{e}"
    );
    assert!(
        e.contains("set on the command line by `--max-seconds`"),
        "{e}"
    );
    assert!((3.0..=3.3).contains(&secs), "{secs} s for a limit of 3 s");
}

#[test]
fn max_seconds_bounds_the_rocp_decisions() {
    let _one = one_timed_run_at_a_time();
    // The 5 × 5 formation sampled at h = 0.003125 (320 samples per step): its candidate plan
    // has 88 transitions, decided by the ROCP in most of a second after a search of a few
    // hundredths (at h = 0.00625 they took 0.37–0.40 s by 2026-12-24, too close to the 0.2 s
    // floor below). How long they take depends on the machine, so a first run (`--timings`, its
    // validation stopped at 5 s) measures the search-and-ROCP stage; the second run is given
    // half of it, which falls inside the ROCP decisions, and must stop there, within 10 %.
    let src = std::fs::read_to_string(root().join("specs/formation_5x5.mitlsys"))
        .expect("spec")
        .replace("sample = 0.25;", "sample = 0.003125;");
    assert!(src.contains("sample = 0.003125;"));
    let stage = "while the ROCP decided the transitions of a candidate plan";
    let (code, e, secs) = synth_timed("formation_probe.mitlsys", &src, "5", &["--timings"]);
    assert_eq!(code, Some(1), "{e}");
    let search: f64 = e
        .split("search (with ROCPs) ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|t| t.parse().ok())
        .expect("the timings line");
    let (limit, code, e, secs) = if e.contains(stage) {
        // A slow machine: the probe itself stopped while the ROCPs were decided.
        (5.0, code, e, secs)
    } else {
        let limit = (search / 2.0 * 100.0).round() / 100.0;
        assert!(limit >= 0.2, "the ROCP decisions took only {search} s");
        let (code, e, secs) = synth_timed("formation_half.mitlsys", &src, &limit.to_string(), &[]);
        (limit, code, e, secs)
    };
    assert_eq!(code, Some(1), "{e}");
    assert!(
        e.contains("[E0603]") && e.contains("time limit reached"),
        "{e}"
    );
    assert!(e.contains(stage), "the stage: {e}");
    assert!(secs <= 1.1 * limit, "{secs} s for a limit of {limit} s");
}

#[test]
fn max_seconds_bounds_the_explanation_stage() {
    let _one = one_timed_run_at_a_time();
    // No plan: the tightening of `robustness = lipschitz` blocks every move. Synthesis ends
    // within a few hundredths of a second; the explanation (minimal set of needed blocked
    // transitions, each one's binding constraint) takes most of the run. How long depends on
    // the machine, so a first run (`--timings`) measures it; the second run is given the
    // search's time plus half the explanation's, and must stop inside the explanation, within
    // 10 %.
    let src = std::fs::read_to_string(root().join("tests/synth/E0608_paper_lipschitz.mitlsys"))
        .expect("spec");
    let (code, e, _) = synth_timed("lipschitz_probe.mitlsys", &src, "60", &["--timings"]);
    assert_eq!(code, Some(1), "{e}");
    let stage_secs = |name: &str| -> f64 {
        e.split(&format!("{name} "))
            .nth(1)
            .and_then(|t| t.split(' ').next())
            .and_then(|t| t.parse().ok())
            .expect("the timings line")
    };
    let (search, explanation) = (stage_secs("search (with ROCPs)"), stage_secs("explanation"));
    let limit = ((search + explanation / 2.0) * 100.0).round() / 100.0;
    assert!(limit >= 0.2, "the explanation took only {explanation} s");
    let (code, e, secs) = synth_timed("lipschitz.mitlsys", &src, &limit.to_string(), &[]);
    assert_eq!(code, Some(1), "{e}");
    assert!(e.contains("[E0608]"), "{e}");
    assert!(
        e.contains("time limit") && e.contains("`max_seconds`"),
        "the explanation says where it stopped: {e}"
    );
    assert!(secs <= 1.1 * limit, "{secs} s for a limit of {limit} s");
}

// ---- the automaton's limits: E0402 names the cap hit; max_seconds and max_memory bound
// ---- `check` and `tba` (construction and emptiness check) ---------------------------------

/// The tests of this file share one lock: a test that times a run against `max_seconds`
/// holds it alone, every other test holds it with the others. So a timed run never runs beside
/// another process of these tests (on a small machine it would end late by their contention,
/// not by the limit), and the untimed tests still run in parallel.
static RUNS: std::sync::RwLock<()> = std::sync::RwLock::new(());

fn one_timed_run_at_a_time() -> std::sync::RwLockWriteGuard<'static, ()> {
    RUNS.write().unwrap_or_else(|e| e.into_inner())
}

fn beside_other_untimed_runs() -> std::sync::RwLockReadGuard<'static, ()> {
    RUNS.read().unwrap_or_else(|e| e.into_inner())
}

/// `mitlc tba FILE --stats` on the spec: exit status and stderr.
fn tba_with(name: &str, src: &str, extra: &[&str]) -> (Option<i32>, String) {
    let p = temp(name, src.as_bytes());
    let mut args = vec!["--stats"];
    args.extend_from_slice(extra);
    let o = run_path("tba", &p, &args);
    (o.status.code(), stderr(&o))
}

#[test]
fn e0402_names_the_cap_that_was_hit_and_raising_it_changes_the_outcome() {
    let _one = one_timed_run_at_a_time();
    // `G (p -> F[1, 30] q)` with T = 1: 32 locations, 993 edges. Each of the caps, all
    // proportional to `max_tba_locations`, is named in the help when it is the one hit.
    let task = "G (p -> F[1, 30] q)";
    let limit = |n: u32| automaton_spec("1", &format!("max_tba_locations = {n};"), task);
    let (code, e) = tba_with("e0402_locations.mitlsys", &limit(10), &[]);
    assert_eq!(code, Some(1), "{e}");
    assert!(
        e.contains("[E0402]") && e.contains("more than 10 locations"),
        "{e}"
    );
    assert!(
        e.contains("the cap hit is `max_tba_locations` = 10 locations"),
        "{e}"
    );
    let (code, e) = tba_with("e0402_edges.mitlsys", &limit(20), &[]);
    assert_eq!(code, Some(1), "{e}");
    assert!(
        e.contains("[E0402]") && e.contains("320 candidate edges"),
        "{e}"
    );
    assert!(
        e.contains("the cap hit is 320 candidate edges (16 × `max_tba_locations` = 20)"),
        "{e}"
    );
    let (code, e) = tba_with("e0402_raised.mitlsys", &limit(100), &[]);
    assert_eq!(code, Some(0), "{e}");
    assert!(!e.contains("E0402"), "{e}");
    // The expansion-step cap (at least 65536 steps): two conjoined windows of 9 copies each.
    let task = "G (p -> F[3, 12] q) && G (r -> F[3, 12] s)";
    let limit = |n: u32| automaton_spec("1", &format!("max_tba_locations = {n};"), task);
    let (code, e) = tba_with("e0402_expansion.mitlsys", &limit(10_000), &[]);
    assert_eq!(code, Some(1), "{e}");
    assert!(
        e.contains("[E0402]") && e.contains("too many edge combinations"),
        "{e}"
    );
    assert!(
        e.contains("the cap hit is 100000 expansion steps (10 × `max_tba_locations` = 10000"),
        "{e}"
    );
    let (code, e) = tba_with("e0402_expansion_raised.mitlsys", &limit(100_000), &[]);
    assert_eq!(code, Some(0), "{e}");
}

/// Two conjoined windows of 38 copies each, under `max_tba_locations` high enough that no
/// size cap stops the construction for minutes.
#[test]
fn max_seconds_bounds_the_construction_of_tba() {
    let _one = one_timed_run_at_a_time();
    let src = automaton_spec("1", "max_tba_locations = 100000000;", LONG_TO_BUILD);
    let t0 = std::time::Instant::now();
    let (code, e) = tba_with("long_tba.mitlsys", &src, &["--max-seconds", "2"]);
    let secs = t0.elapsed().as_secs_f64();
    assert_eq!(code, Some(1), "{e}");
    assert!(e.contains("[E0603]") && e.contains("time limit"), "{e}");
    assert!(
        e.contains("in the construction of the task's automaton"),
        "{e}"
    );
    assert!(e.contains("`max_seconds` = 2 s"), "{e}");
    assert!(secs <= 2.2, "{secs} s for a limit of 2 s");
}

#[test]
fn max_seconds_bounds_the_emptiness_check_of_check() {
    let _one = one_timed_run_at_a_time();
    // The emptiness check of this task explores millions of states (2.3 s to the default
    // state budget; about 12 s to the budget of this `max_tba_locations`).
    let src = automaton_spec(
        "0.125",
        "max_tba_locations = 100000000; max_seconds = 2;",
        "F[1000000, inf) p && G[0, 1000000] !p",
    );
    let p = temp("long_check.mitlsys", src.as_bytes());
    let (o, secs) = run_to_diagnostic("check", &p, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("[E0603]") && e.contains("time limit"), "{e}");
    assert!(
        e.contains("in the emptiness check of the task's automaton"),
        "{e}"
    );
    // The setting in force is pointed at in the spec.
    assert!(e.contains("the limit in force, set here"), "{e}");
    assert!(secs <= 2.2, "{secs} s for a limit of 2 s");
    // The flag overrides the spec's setting and ends the check the same way.
    let (o, secs) = run_to_diagnostic("check", &p, &["--max-seconds", "1"]);
    let e = stderr(&o);
    assert!(
        e.contains("[E0603]") && e.contains("`max_seconds` = 1 s"),
        "{e}"
    );
    assert!(secs <= 2.2, "{secs} s for a limit of 2 s");
}

#[test]
fn max_seconds_bounds_the_automaton_stages_of_synth() {
    let _one = one_timed_run_at_a_time();
    // `synth` checks every task for emptiness before any ROCP is solved, then builds the
    // search automata: both under the run's `max_seconds`, counted from the start of the
    // command. The task of `max_seconds_bounds_the_emptiness_check_of_check` takes seconds.
    let src = automaton_spec(
        "0.125",
        "max_tba_locations = 100000000; max_seconds = 2;",
        "F[1000000, inf) p && G[0, 1000000] !p",
    );
    let p = temp("long_synth_check.mitlsys", src.as_bytes());
    let (o, secs) = run_to_diagnostic("synth", &p, &["--quiet"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("[E0603]") && e.contains("time limit"), "{e}");
    assert!(e.contains("of the task's automaton"), "the stage: {e}");
    assert!(secs <= 2.2, "{secs} s for a limit of 2 s");
}

#[test]
fn max_memory_bounds_the_automaton_and_its_emptiness_check() {
    let _one = one_timed_run_at_a_time();
    // The construction stops at the memory estimate (E0402 naming `max_memory`); the
    // emptiness check does not decide (W0401 naming it). Peak resident memory is measured
    // in docs/PERFORMANCE.md (under the setting).
    let src = automaton_spec("1", "max_tba_locations = 100000000;", LONG_TO_BUILD);
    let (code, e) = tba_with("mem_tba.mitlsys", &src, &["--max-memory", "32M"]);
    assert_eq!(code, Some(1), "{e}");
    assert!(e.contains("[E0402]") && e.contains("`max_memory`"), "{e}");
    assert!(e.contains("the cap hit is `max_memory`"), "{e}");
    assert!(e.contains("estimated"), "{e}");
    let src = automaton_spec(
        "0.125",
        "max_tba_locations = 100000000;",
        "F[1000000, inf) p && G[0, 1000000] !p",
    );
    let p = temp("mem_check.mitlsys", src.as_bytes());
    let o = run_path("check", &p, &["--max-memory", "32M"]);
    let e = stderr(&o);
    assert!(e.contains("[W0401]") && e.contains("memory limit"), "{e}");
    assert!(e.contains("exceeds `max_memory`"), "{e}");
}

#[test]
fn max_validation_retries_ends_the_refinement_by_validation_with_e0652() {
    let _shared = beside_other_untimed_runs();
    // The paper example with ε = r_h / 4 and back-off 0.01: the neighbours' motion pushes the
    // agents out of their corridors in closed loop, so plans fail validation one after another
    // (11 rounds to E0608 without the limit). Under a small setting the run ends with the
    // limit's diagnostic after exactly that many retries, the failure counted.
    let src = paper()
        .replace("terminal = 0.4; ", "terminal = 0.2165;")
        .replace("backoff = 0.15; ", "backoff = 0.01;");
    assert!(src.contains("terminal = 0.2165;") && src.contains("backoff = 0.01;"));
    let p = temp("paper_tight.mitlsys", src.as_bytes());
    for (setting, message) in [
        ("0", "failed once; the limit is 0 retries"),
        ("2", "failed 3 times; the limit is 2 retries"),
    ] {
        let o = run_path(
            "synth",
            &p,
            &["--quiet", "--max-validation-retries", setting],
        );
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(e.contains("[E0652]") && e.contains(message), "{e}");
        assert!(
            e.contains("left the corridor"),
            "the last failure is named: {e}"
        );
    }
}

#[test]
fn max_seconds_stops_a_slow_rocp_diagnosis_inside_it() {
    let _one = one_timed_run_at_a_time();
    // u_max = 20 against a drift of about 30: the explanation diagnoses the needed blocked
    // transitions (relaxations and a bisection over infeasible ROCPs). Every SCP run looks at
    // the deadline before each convex subproblem, so a diagnosis still running at the limit
    // stops there: the run ends within 10 % of it (it ended at 1.97 s under a 1 s limit and
    // at 4.6 s under 4 s when only the start of each diagnosis looked at the deadline), and
    // the diagnoses cut short are counted as not diagnosed, not reported with partial numbers.
    // The limit must fall inside the explanation, wherever this machine puts it now: an
    // unlimited run first gives the end of the search and the end of the run (on a quiet
    // machine 0.34 s and 1.5 s; with clarabel alone 1.6 s and 3.6 s), and the limit is their
    // midpoint. A fixed limit was load-dependent: under load the search alone outlasted it.
    let src =
        std::fs::read_to_string(root().join("tests/synth/E0608_paper_umax_too_small.mitlsys"))
            .expect("spec");
    let unlimited = run_path(
        "synth",
        &temp("umax_small_unlimited.mitlsys", src.as_bytes()),
        &["--quiet", "--timings"],
    );
    let timings = stderr(&unlimited);
    let seconds_after = |key: &str| -> f64 {
        let at = timings.find(key).map(|i| i + key.len()).expect("timings");
        let rest = &timings[at..];
        rest[..rest.find(' ').expect("unit")]
            .parse()
            .expect("seconds")
    };
    let (search, total) = (
        seconds_after("search (with ROCPs) "),
        seconds_after("total "),
    );
    let limit = ((search + total) * 5.0).round() / 10.0;
    assert!(search < limit && limit < total, "{timings}");
    let (code, e, secs) = synth_timed("umax_small_limited.mitlsys", &src, &limit.to_string(), &[]);
    assert_eq!(code, Some(1), "{e}");
    assert!(e.contains("[E0608]"), "{e}");
    assert!(
        e.contains(&format!("were not diagnosed: the time limit of {limit} s")),
        "{e}"
    );
    assert!(secs <= 1.1 * limit, "{secs} s for a limit of {limit} s");
}
