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

/// A minimal XML reader: checks that tags balance and returns the element paths in order.
fn xml_elements(xml: &str) -> Result<Vec<String>, String> {
    let mut stack: Vec<String> = Vec::new();
    let mut paths = Vec::new();
    let mut rest = xml;
    while let Some(i) = rest.find('<') {
        let text = &rest[..i];
        if text.contains('<') || text.contains('>') || (text.contains('&') && !text.contains(';')) {
            return Err(format!("unescaped text {text:?}"));
        }
        let j = rest[i..].find('>').ok_or("unclosed tag")? + i;
        let tag = &rest[i + 1..j];
        rest = &rest[j + 1..];
        if tag.starts_with('?') || tag.starts_with('!') {
            continue;
        }
        if let Some(name) = tag.strip_prefix('/') {
            match stack.pop() {
                Some(open) if open == name => {}
                other => return Err(format!("</{name}> closes {other:?}")),
            }
        } else {
            let name = tag
                .split_whitespace()
                .next()
                .unwrap_or("")
                .trim_end_matches('/')
                .to_string();
            stack.push(name.clone());
            paths.push(stack.join("/"));
            if tag.ends_with('/') {
                stack.pop();
            }
        }
    }
    if stack.is_empty() {
        Ok(paths)
    } else {
        Err(format!("unclosed {stack:?}"))
    }
}

/// UPPAAL's flat-1_2 DTD: `nta` holds an optional `declaration`, one or more `template`s
/// (each with `name`, optional `declaration`, `location`s, `init`, `transition`s), and `system`.
/// Checked for the task of every agent of every spec (UPPAAL itself is not available here).
#[test]
fn the_uppaal_export_of_every_task_is_a_well_formed_network() {
    for spec in [
        "paper_example",
        "ball_delivery",
        "surveillance",
        "deadline_unreachable",
    ] {
        let path = format!("specs/{spec}.mitlsys");
        let src = std::fs::read_to_string(path.clone()).expect("spec");
        let model = mitlc::check::check(&src).model.expect("checks");
        for ag in model.agents.iter().filter(|a| a.task.is_some()) {
            let out = mitlc(&["tba", &path, "--agent", &ag.name, "--emit", "uppaal"]);
            assert_eq!(out.status.code(), Some(0));
            let xml = String::from_utf8_lossy(&out.stdout);
            assert!(xml.starts_with("<?xml") && xml.contains("<!DOCTYPE nta"));
            let paths = xml_elements(&xml).unwrap_or_else(|e| panic!("{spec}/{}: {e}", ag.name));
            let top: Vec<&str> = paths
                .iter()
                .filter(|p| p.matches('/').count() == 1)
                .map(|p| p.as_str())
                .collect();
            assert_eq!(top.first(), Some(&"nta/declaration"));
            assert!(
                top.contains(&"nta/template") && top.contains(&"nta/system"),
                "{top:?}"
            );
            let t = |p: &str| paths.iter().any(|x| x == p);
            assert!(t("nta/template/name") && t("nta/template/location") && t("nta/template/init"));
            assert!(t("nta/template/transition/source") && t("nta/template/transition/target"));
            // Every transition refers to declared locations.
            let ids: Vec<&str> = xml
                .match_indices("<location id=\"")
                .map(|(i, _)| &xml[i + 14..])
                .map(|s| &s[..s.find('"').unwrap_or(0)])
                .collect();
            for (i, _) in xml.match_indices(" ref=\"") {
                let r = &xml[i + 6..];
                let r = &r[..r.find('"').unwrap_or(0)];
                assert!(
                    ids.contains(&r),
                    "{spec}/{}: ref {r} to no location",
                    ag.name
                );
            }
        }
    }
}
