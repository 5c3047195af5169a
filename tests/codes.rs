//! Every diagnostic code that appears as a string literal in `src/**/*.rs` ("E0101", "W0001")
//! has `docs/errors/CODE.md` (starting `# CODE: `), and `mitlc explain CODE` prints it.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

fn rs_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).expect("read dir") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            rs_files(&p, out);
        } else if p.extension().and_then(|x| x.to_str()) == Some("rs") {
            out.push(p);
        }
    }
}

/// Codes in string literals: `"` then E or W then four digits then `"`.
fn codes_in(text: &str) -> Vec<String> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    for i in 0..b.len().saturating_sub(6) {
        if b[i] == b'"'
            && (b[i + 1] == b'E' || b[i + 1] == b'W')
            && b[i + 2..i + 6].iter().all(u8::is_ascii_digit)
            && b[i + 6] == b'"'
        {
            out.push(text[i + 1..i + 6].to_string());
        }
    }
    out
}

fn all_codes() -> BTreeSet<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rs_files(&root.join("src"), &mut files);
    let mut codes = BTreeSet::new();
    for f in files {
        let text = std::fs::read_to_string(&f).expect("read source");
        codes.extend(codes_in(&text));
    }
    codes
}

#[test]
fn scanner_finds_codes() {
    assert_eq!(
        codes_in(r#"error("E0101", x) "W0001" "E12" E0102"#),
        ["E0101", "W0001"]
    );
    let codes = all_codes();
    assert!(
        codes.contains("E0001") && codes.contains("E0304"),
        "{codes:?}"
    );
}

#[test]
fn every_code_has_a_doc_and_explain_prints_it() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut missing = Vec::new();
    for code in all_codes() {
        let doc = root.join("docs/errors").join(format!("{code}.md"));
        let Ok(text) = std::fs::read_to_string(&doc) else {
            missing.push(code);
            continue;
        };
        assert!(
            text.starts_with(&format!("# {code}: ")),
            "{} must start with `# {code}: `",
            doc.display()
        );
        let out = Command::new(env!("CARGO_BIN_EXE_mitlc"))
            .args(["explain", &code])
            .output()
            .expect("run mitlc explain");
        assert_eq!(out.status.code(), Some(0), "mitlc explain {code}");
        assert_eq!(
            String::from_utf8_lossy(&out.stdout).trim_end(),
            text.trim_end()
        );
    }
    assert!(
        missing.is_empty(),
        "codes without docs/errors/CODE.md: {missing:?}"
    );
}

#[test]
fn explain_rejects_unknown_codes() {
    let out = Command::new(env!("CARGO_BIN_EXE_mitlc"))
        .args(["explain", "E9999"])
        .output()
        .expect("run mitlc explain");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown code"));
}
