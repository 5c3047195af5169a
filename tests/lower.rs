//! `mitlc lower` through the real binary: the paper example's transitions, the JSON export,
//! and the errors.

use std::process::Command;

fn mitlc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mitlc"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run mitlc")
}

#[test]
fn a_feasible_transition_of_the_paper_example_is_reported_with_its_bounds() {
    let out = mitlc(&[
        "lower",
        "specs/paper_example.mitlsys",
        "--agent",
        "a1",
        "--dir",
        "S",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("outcome: feasible"));
    // L = 3 and L̄ = √5 are the closed forms for the paper's coupling (docs/dynamics.md).
    assert!(stdout.contains("L = 3, L̄ = 2.2361"), "{stdout}");
    insta::assert_snapshot!(stdout);
}

#[test]
fn connectivity_blocks_a2_going_south_and_says_so() {
    let out = mitlc(&[
        "lower",
        "specs/paper_example.mitlsys",
        "--agent",
        "a2",
        "--dir",
        "4",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("E0542"), "{stderr}");
    insta::assert_snapshot!(stderr);
}

#[test]
fn the_json_export_is_the_complete_instance() {
    let out = mitlc(&[
        "lower",
        "specs/paper_example.mitlsys",
        "--agent",
        "a3",
        "--cell",
        "5,-6",
        "--dir",
        "NW",
        "--neighbours",
        "0,5;-4,-2",
        "--emit",
        "json",
    ]);
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    // f alone, in the spec's syntax, the neighbours by name and their positions by slot.
    assert_eq!(
        v["dynamics"]["f"],
        serde_json::json!("((((-2.0) * x) + a1) + a2)"),
        "{v}"
    );
    assert_eq!(
        v["dynamics"]["neighbours"].as_array().map(|a| a.len()),
        Some(2)
    );
    assert_eq!(v["horizon"], serde_json::json!(24));
}

#[test]
fn usage_errors_exit_2_and_spec_errors_exit_1() {
    assert_eq!(
        mitlc(&[
            "lower",
            "specs/paper_example.mitlsys",
            "--agent",
            "zz",
            "--dir",
            "N"
        ])
        .status
        .code(),
        Some(2)
    );
    assert_eq!(
        mitlc(&[
            "lower",
            "specs/paper_example.mitlsys",
            "--agent",
            "a1",
            "--dir",
            "up"
        ])
        .status
        .code(),
        Some(2)
    );
    assert_eq!(
        mitlc(&[
            "lower",
            "specs/paper_example.mitlsys",
            "--agent",
            "a1",
            "--cell",
            "0;5",
            "--dir",
            "N"
        ])
        .status
        .code(),
        Some(2)
    );
    // (0, 5) → N leaves the workspace.
    let out = mitlc(&[
        "lower",
        "specs/paper_example.mitlsys",
        "--agent",
        "a1",
        "--dir",
        "N",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("E0531")
            || String::from_utf8_lossy(&out.stderr).contains("outside")
    );
}
