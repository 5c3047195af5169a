//! Why-no-plan tests (docs/semantics.md §10): every `tests/synth/*.mitlsys` is a well-formed spec
//! without a plan, named after the code that explains it. Each runs through the real binary
//! (`mitlc synth FILE`); the snapshot holds the exit status and the rendered diagnostics. The
//! test asserts the named code, exit status 1, an empty stdout, and that `--format json`
//! carries the same diagnostics (codes, messages, notes and help) as the text form.

use std::process::Command;

fn synth(dir: &std::path::Path, file: &std::ffi::OsStr, json: bool) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mitlc"));
    c.arg("synth").arg(file).arg("--quiet").current_dir(dir);
    if json {
        c.args(["--format", "json"]);
    }
    c.output().expect("run mitlc")
}

#[test]
fn every_infeasible_spec_is_explained() {
    insta::glob!("synth/*.mitlsys", |path| {
        let dir = path.parent().expect("synth dir");
        let file = path.file_name().expect("file name");
        let code = file.to_string_lossy()[..5].to_string();

        let out = synth(dir, file, false);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains(&format!("[{code}]")),
            "{} is not explained by {code}:\n{stderr}",
            path.display()
        );
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert!(
            out.stdout.is_empty(),
            "a plan was printed for {}",
            path.display()
        );

        let js = synth(dir, file, true);
        assert_eq!(js.status.code(), Some(1));
        let v: serde_json::Value =
            serde_json::from_slice(&js.stdout).expect("--format json prints one JSON object");
        let diags = v["diagnostics"].as_array().expect("diagnostics array");
        assert!(diags.iter().any(|d| d["code"] == code.as_str()));
        for d in diags {
            let c = d["code"].as_str().expect("code");
            assert!(
                stderr.contains(&format!("[{c}]")),
                "{c} only in the JSON form"
            );
            let msg = d["message"].as_str().expect("message");
            assert!(
                stderr.contains(msg),
                "message `{msg}` only in the JSON form"
            );
            for n in d["notes"].as_array().expect("notes") {
                let n = n.as_str().expect("note");
                assert!(stderr.contains(n), "note `{n}` only in the JSON form");
            }
            if let Some(h) = d["help"].as_str() {
                assert!(stderr.contains(h), "help `{h}` only in the JSON form");
            }
        }

        let snap = format!("exit status: {:?}\n{}", out.status.code(), stderr);
        insta::assert_snapshot!(snap);
    });
}

#[test]
fn explanations_do_not_depend_on_the_thread_count() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/synth");
    for name in [
        "E0608_umax_too_small.mitlsys",
        "E0608_paper_lipschitz.mitlsys",
        "E0609_coupled_agents_pulled_apart.mitlsys",
    ] {
        let outs: Vec<Vec<u8>> = ["1", "2", "4"]
            .iter()
            .map(|t| {
                let o = Command::new(env!("CARGO_BIN_EXE_mitlc"))
                    .args(["synth", name, "--quiet"])
                    .current_dir(&dir)
                    .env("RAYON_NUM_THREADS", t)
                    .output()
                    .expect("run mitlc");
                assert_eq!(o.status.code(), Some(1));
                o.stderr
            })
            .collect();
        assert!(
            outs.windows(2).all(|w| w[0] == w[1]),
            "{name}: the explanation differs between thread counts"
        );
    }
}

// ---- the focus of the explanation in `--format json` ------------------------------------------

/// `mitlc synth FILE --quiet --format json --svg OUT` on `tests/synth/FILE`: the envelope and
/// the picture of the same run.
fn json_and_picture(file: &str) -> (serde_json::Value, String) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/synth");
    let tmp = std::env::temp_dir().join(format!("mitlc-focus-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).expect("temp dir");
    let svg = tmp.join(format!("{file}.svg"));
    let o = Command::new(env!("CARGO_BIN_EXE_mitlc"))
        .args(["synth", file, "--quiet", "--format", "json", "--svg"])
        .arg(&svg)
        .current_dir(&dir)
        .output()
        .expect("run mitlc");
    assert_eq!(o.status.code(), Some(1), "{file}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    assert_eq!(v["status"], "no_plan", "{file}");
    assert_eq!(v["result"]["schema"], "mitlc-no-plan/1", "{file}");
    let picture = std::fs::read_to_string(&svg).expect("the picture");
    (v, picture)
}

/// The `<title>`s inside the picture's group `<g id="ID" ...>`.
fn titles(svg: &str, id: &str) -> Vec<String> {
    let Some(start) = svg.find(&format!(r#"<g id="{id}""#)) else {
        return Vec::new();
    };
    let end = start + svg[start..].find("</g>").expect("group closed");
    svg[start..end]
        .split("<title>")
        .skip(1)
        .map(|t| t[..t.find("</title>").expect("title closed")].to_string())
        .collect()
}

/// `[q, r]` of a cell written `(q, r)` at the start of `s`, and the rest of `s`.
fn cell_at(s: &str) -> ([i64; 2], &str) {
    let s = s.strip_prefix('(').expect("a cell");
    let close = s.find(')').expect("cell closed");
    let (q, r) = s[..close].split_once(", ").expect("q, r");
    (
        [q.parse().expect("q"), r.parse().expect("r")],
        &s[close + 1..],
    )
}

fn cells(v: &serde_json::Value) -> Vec<[i64; 2]> {
    v.as_array()
        .expect("cells")
        .iter()
        .map(|c| [c[0].as_i64().expect("q"), c[1].as_i64().expect("r")])
        .collect()
}

#[test]
fn the_json_focus_of_a_geometric_explanation_is_what_the_diagnostic_names_and_the_picture_draws() {
    let file = "E0605_deadline_before_earliest_arrival.mitlsys";
    let (v, svg) = json_and_picture(file);
    let f = &v["result"]["focus"];
    let d = &v["diagnostics"][0];
    assert_eq!(d["code"], "E0605");
    assert!(d["message"].as_str().expect("message").contains("`rover`"));
    assert_eq!(f["agents"], serde_json::json!(["rover"]));
    assert_eq!(f["blocked"], serde_json::json!([]));

    // The conjunct is the task the diagnostic points at; its cells are those of `goal`
    // (`label goal = cells (5, 0)` in the spec), as the picture outlines them.
    let src = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/synth")
            .join(file),
    )
    .expect("spec");
    let span = &d["primary"]["span"];
    let at = |k: &str| span[k].as_u64().expect("offset") as usize;
    let conjunct = f["conjunct"]["text"].as_str().expect("conjunct text");
    assert_eq!(conjunct, "F[0, 6] goal");
    assert!(src[at("start")..at("end")].contains(conjunct));
    let goal = cells(&f["conjunct"]["cells"]);
    assert_eq!(goal, vec![[5, 0]]);
    let drawn: Vec<[i64; 2]> = titles(&svg, "conjunct")
        .iter()
        .map(|t| {
            let (c, rest) = cell_at(t);
            assert_eq!(rest, format!(": a cell of `{conjunct}`"));
            c
        })
        .collect();
    assert_eq!(drawn, goal);

    // The step that decides is the one at which the window closes (the diagnostic's label),
    // and the cells reachable then are those the picture fills, in the same order: every cell
    // within that many steps of the start cell (0, 0) (one move per step on a hexagonal grid
    // with triangles), 3s(s+1)+1 of them on this large workspace, the goal not among them.
    let time = f["reachable"]["time"].as_str().expect("time");
    let step = f["reachable"]["step"].as_i64().expect("step");
    assert_eq!((step, time), (3, "6"), "T = 2");
    let labels: Vec<&str> = d["secondary"]
        .as_array()
        .expect("labels")
        .iter()
        .filter_map(|l| l["message"].as_str())
        .collect();
    assert!(
        labels.contains(&format!("the window closes at {time}").as_str()),
        "{labels:?}"
    );
    let reach = cells(&f["reachable"]["cells"]);
    let drawn: Vec<[i64; 2]> = titles(&svg, "reachable")
        .iter()
        .map(|t| {
            let (c, rest) = cell_at(t);
            assert_eq!(
                rest,
                format!(": can be occupied at step {step} (time {time})")
            );
            c
        })
        .collect();
    assert_eq!(drawn, reach);
    let distance = |[q, r]: [i64; 2]| (q.abs() + r.abs() + (q + r).abs()) / 2;
    assert!(reach.iter().all(|&c| distance(c) <= step), "{reach:?}");
    assert_eq!(reach.len() as i64, 3 * step * (step + 1) + 1);
    assert!(!reach.contains(&[5, 0]));
}

/// A transition named by an E0608 note, `` `a1` from (0, 5) to (1, 4) (SE), with `a2` at
/// (-4, -2): why ``, as (agent, cell, dir, context).
type Named = (String, [i64; 2], String, Vec<(String, [i64; 2])>);

fn named_in_note(note: &str) -> Option<Named> {
    let s = note.strip_prefix("needed and blocked: `")?;
    let (what, _why) = s.split_once(": ")?;
    let (agent, rest) = what.split_once("` from ")?;
    let (cell, rest) = cell_at(rest);
    let (_target, rest) = cell_at(rest.strip_prefix(" to ")?);
    let rest = rest.strip_prefix(" (")?;
    let (dir, rest) = rest.split_once(')')?;
    let mut context = Vec::new();
    if let Some(with) = rest.strip_prefix(", with ") {
        for part in with.split("), ") {
            let (name, at) = part.strip_prefix('`')?.split_once("` at ")?;
            let at = if at.ends_with(')') {
                at.to_string()
            } else {
                format!("{at})")
            };
            context.push((name.to_string(), cell_at(&at).0));
        }
    }
    Some((agent.to_string(), cell, dir.to_string(), context))
}

#[test]
fn the_json_focus_of_a_dynamics_explanation_lists_the_needed_blocked_transitions_it_names() {
    for (file, count) in [
        ("E0608_umax_too_small.mitlsys", 6),
        ("E0608_paper_lipschitz.mitlsys", 8),
    ] {
        let (v, svg) = json_and_picture(file);
        let f = &v["result"]["focus"];
        let d = &v["diagnostics"][0];
        assert_eq!(d["code"], "E0608", "{file}");
        assert_eq!(f["conjunct"], serde_json::Value::Null);
        assert_eq!(f["reachable"], serde_json::Value::Null);
        let focus: Vec<Named> = f["blocked"]
            .as_array()
            .expect("blocked")
            .iter()
            .map(|b| {
                assert_eq!(b["initial"], false, "{file}");
                let context = b["context"]
                    .as_array()
                    .expect("context")
                    .iter()
                    .map(|n| {
                        let c = cells(&serde_json::json!([n["cell"]]))[0];
                        (n["agent"].as_str().expect("agent").to_string(), c)
                    })
                    .collect();
                (
                    b["agent"].as_str().expect("agent").to_string(),
                    cells(&serde_json::json!([b["cell"]]))[0],
                    b["dir"].as_str().expect("dir").to_string(),
                    context,
                )
            })
            .collect();
        // As many as the diagnostic counts ("N of the M transitions ... are needed"); the
        // ones its notes list (the first few, then "and K more") in the same order.
        let notes: Vec<&str> = d["notes"]
            .as_array()
            .expect("notes")
            .iter()
            .filter_map(|n| n.as_str())
            .collect();
        let counted = notes
            .iter()
            .find(|n| n.contains("transitions the ROCP decided and blocked are needed"))
            .and_then(|n| n.split_once(" of the "))
            .map(|(n, _)| n.parse::<usize>().expect("a count"));
        assert_eq!(counted, Some(count), "{file}: {notes:?}");
        assert_eq!(focus.len(), count, "{file}");
        let listed: Vec<Named> = notes.iter().filter_map(|n| named_in_note(n)).collect();
        assert!(!listed.is_empty(), "{file}");
        assert_eq!(listed[..], focus[..listed.len()], "{file}");
        let more = notes
            .iter()
            .find_map(|n| {
                n.strip_prefix("and ")?
                    .strip_suffix(" more needed transitions")
            })
            .map(|k| k.parse::<usize>().expect("a count"))
            .unwrap_or(0);
        assert_eq!(listed.len() + more, count, "{file}");
        // The context: where each of the agent's neighbours is (the paper's agents have two).
        if file.contains("paper") {
            assert!(focus.iter().all(|t| t.3.len() == 2), "{file}");
        }
        // The picture draws the same transitions, in the same order.
        let drawn = titles(&svg, "blocked");
        let expected: Vec<String> = focus
            .iter()
            .map(|(a, [q, r], dir, _)| format!("{a} from ({q}, {r}) towards {dir}: blocked"))
            .collect();
        assert_eq!(drawn, expected, "{file}");
    }
}
