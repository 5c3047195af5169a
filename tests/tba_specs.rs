//! `mitlc tba` on every spec in `specs/`: the automata of all tasks, as text and as DOT,
//! through the real binary, snapshot-tested; and `--formula` with `--emit json`.

use std::process::Command;

fn mitlc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mitlc"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run mitlc")
}

#[test]
fn the_tasks_of_every_spec_as_text_and_dot() {
    insta::glob!("../specs", "*.mitlsys", |path| {
        let rel = format!(
            "specs/{}",
            path.file_name().and_then(|f| f.to_str()).expect("name")
        );
        for emit in ["text", "dot"] {
            let out = mitlc(&["tba", &rel, "--emit", emit]);
            let stdout = String::from_utf8_lossy(&out.stdout);
            assert_eq!(
                out.status.code(),
                Some(0),
                "{rel}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            if emit == "dot" {
                assert!(stdout.contains("digraph"), "{stdout}");
            }
            insta::assert_snapshot!(format!("{emit}"), stdout);
        }
    });
}

#[test]
fn a_standalone_formula_exports_as_json_with_its_delta() {
    let out = mitlc(&[
        "tba",
        "--formula",
        "G[0, inf) (p -> F[0, 5] q)",
        "--step",
        "2.5",
        "--emit",
        "json",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(v["props"], serde_json::json!(["p", "q"]), "{v}");
    let s = v.to_string();
    assert!(
        s.contains("2.5"),
        "δ = gcd(2.5, 5) = 2.5 must be in the export: {s}"
    );
}
