//! UI tests: every `tests/ui/*.mitlsys` is an invalid (or warned) spec named after the code it
//! raises. Each runs through the real binary (`mitlc check FILE`); the snapshot holds the exit
//! status and the rendered diagnostics, and the test asserts that the named code is raised.

use std::path::Path;
use std::process::Command;

#[test]
fn ui() {
    insta::glob!("ui/*.mitlsys", |path| {
        let dir = path.parent().expect("ui dir");
        let file = path.file_name().expect("file name");
        let out = Command::new(env!("CARGO_BIN_EXE_mitlc"))
            .arg("check")
            .arg(file)
            .current_dir(dir)
            .output()
            .expect("run mitlc");
        let stderr = String::from_utf8_lossy(&out.stderr);
        let code = file.to_string_lossy()[..5].to_string();
        assert!(
            stderr.contains(&format!("[{code}]")),
            "{} does not raise {code}:\n{stderr}",
            path.display()
        );
        let expected_status = if code.starts_with('E') { 1 } else { 0 };
        assert_eq!(out.status.code(), Some(expected_status), "{stderr}");
        let snap = format!("exit status: {:?}\n{}", out.status.code(), stderr);
        insta::assert_snapshot!(snap);
    });
}

#[test]
fn every_ui_file_tests_a_different_code() {
    let mut codes = std::collections::BTreeSet::new();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ui");
    for e in std::fs::read_dir(dir).expect("tests/ui") {
        let name = e.expect("entry").file_name().to_string_lossy().to_string();
        if name.ends_with(".mitlsys") {
            assert!(
                codes.insert(name[..5].to_string()),
                "two ui files for {}",
                &name[..5]
            );
        }
    }
    assert!(codes.len() >= 45, "only {} codes covered", codes.len());
}
