//! Bad input never panics: `check::check` on every prefix (at every char boundary) of every
//! spec, and on deterministic random byte-level mutations of them, returns either a model or
//! at least one error diagnostic, and never panics; `mitlc synth` with small limits on
//! mutants ends with exit status 0, 1 or 2 and never panics, and writes its picture (`--svg`)
//! whenever it reached synthesis.

use mitlc::check::check;
use mitlc::diag::has_errors;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

fn specs() -> Vec<(String, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("specs");
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).expect("specs/") {
        let p = e.expect("entry").path();
        if p.extension().and_then(|x| x.to_str()) == Some("mitlsys") {
            out.push((
                p.display().to_string(),
                std::fs::read_to_string(&p).expect("read"),
            ));
        }
    }
    out.sort();
    assert!(!out.is_empty());
    out
}

fn assert_sane(name: &str, what: &str, src: &str) {
    let r = catch_unwind(AssertUnwindSafe(|| check(src)));
    match r {
        Ok(out) => assert!(
            out.model.is_some() || has_errors(&out.diagnostics),
            "{name} {what}: no model and no error"
        ),
        Err(_) => panic!("{name} {what}: check panicked on:\n{src}"),
    }
}

#[test]
fn every_prefix_of_every_spec() {
    for (name, src) in specs() {
        for (i, _) in src.char_indices().chain([(src.len(), ' ')]) {
            assert_sane(&name, &format!("prefix {i}"), &src[..i]);
        }
    }
}

/// xorshift64*: deterministic, seeded.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const PIECES: [&[u8]; 24] = [
    b";",
    b"{",
    b"}",
    b"(",
    b")",
    b"[",
    b"]",
    b",",
    b"=",
    b"-",
    b"0",
    b"1e999",
    b"inf",
    b"x",
    b"u",
    b"&&",
    b"U",
    b"F",
    b"\xe2\x97\x87",
    b"/*",
    b"\xff",
    b" ",
    b"rh",
    b"agent a {",
];

/// One to four byte-level edits of `src`: deletions, inserted pieces, random bytes, copies.
fn mutate(src: &str, rng: &mut Rng) -> Vec<u8> {
    let mut b = src.as_bytes().to_vec();
    for _ in 0..1 + rng.below(4) {
        let at = rng.below(b.len() + 1);
        match rng.below(4) {
            0 if !b.is_empty() => {
                let end = (at + 1 + rng.below(8)).min(b.len());
                b.drain(at.min(end)..end);
            }
            1 => {
                let piece = PIECES[rng.below(PIECES.len())];
                b.splice(at..at, piece.iter().copied());
            }
            2 if at < b.len() => b[at] = (rng.next() & 0xff) as u8,
            _ => {
                if !b.is_empty() {
                    let from = rng.below(b.len());
                    let end = (from + rng.below(16)).min(b.len());
                    let chunk: Vec<u8> = b[from..end].to_vec();
                    b.splice(at..at, chunk);
                }
            }
        }
    }
    b
}

#[test]
fn random_mutations_of_every_spec() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let specs = specs();
    let per_spec = 2000 / specs.len();
    for (name, src) in &specs {
        for k in 0..per_spec {
            let b = mutate(src, &mut rng);
            let text = String::from_utf8_lossy(&b).into_owned();
            assert_sane(name, &format!("mutation {k}"), &text);
        }
    }
}

/// `mitlc synth` with small limits on mutants of every spec (the raw bytes, so invalid UTF-8
/// too): no panic (an internal error), and no exit status but 0, 1 or 2 (2 only for an
/// internal solver or stage error reported as a diagnostic, never for a panic).
#[test]
fn synth_with_small_limits_on_mutants() {
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    let dir = std::env::temp_dir().join(format!("mitlc-no-panic-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut ran = 0;
    // Mutants that check and so reach the synthesis stages (a plan, or an E06xx diagnostic).
    let mut reached = 0;
    for (name, src) in &specs() {
        for k in 0..24 {
            let b = mutate(src, &mut rng);
            let p = dir.join(format!("m{ran}.mitlsys"));
            std::fs::write(&p, &b).expect("write mutant");
            // With a picture: of the plan, or of what the explanation is about.
            let svg = dir.join(format!("m{ran}.svg"));
            let out = std::process::Command::new(env!("CARGO_BIN_EXE_mitlc"))
                .arg("synth")
                .arg(&p)
                .args(["--quiet", "--max-states", "2000", "--max-seconds", "2"])
                .args(["--max-validation-retries", "1", "--max-memory", "512M"])
                .arg("--svg")
                .arg(&svg)
                .output()
                .expect("run mitlc");
            let stderr = String::from_utf8_lossy(&out.stderr);
            let code = out.status.code();
            assert!(
                matches!(code, Some(0..=2)),
                "{name} mutant {k}: exit {code:?}\n{stderr}"
            );
            assert!(
                !stderr.contains("internal error (this is a bug"),
                "{name} mutant {k} panicked:\n{stderr}\n{}",
                String::from_utf8_lossy(&b)
            );
            if code == Some(0) || stderr.contains("[E06") {
                reached += 1;
                // A run that reached synthesis ends with its picture, whole.
                let pic = std::fs::read_to_string(&svg).unwrap_or_default();
                assert!(
                    pic.starts_with("<svg") && pic.trim_end().ends_with("</svg>"),
                    "{name} mutant {k}: no picture\n{stderr}"
                );
            }
            if code == Some(2) {
                assert!(
                    stderr.contains("[E06"),
                    "{name} mutant {k}: exit 2 without a diagnostic\n{stderr}"
                );
            }
            ran += 1;
        }
    }
    assert!(ran >= 24);
    assert!(
        reached >= 4,
        "only {reached} of {ran} mutants reached synthesis"
    );
    eprintln!("{reached} of {ran} mutants reached synthesis");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn deep_and_long_inputs() {
    let base = "workspace { bounds = [-10, 10] x [-10, 10]; hex_side = 1; }\n\
                timing { step = 3; sample = 0.5; }\n";
    let deep_not = format!(
        "{base}agent a {{ start = (0, 0); sensing = 5; umax = 10; label p = cells (1, 0); dynamics = -x + u; task = {}p; }}",
        "!".repeat(20_000)
    );
    assert_sane("deep", "negations", &deep_not);
    let long_sum = format!(
        "{base}agent a {{ start = (0, 0); sensing = 5; umax = 10; dynamics = {}u; }}",
        "x + ".repeat(20_000)
    );
    assert_sane("long", "sum", &long_sum);
    // Just under the operator limit (E0009): deep recursion in the parser and the checker,
    // which run on a thread with a large stack.
    let near_limit = format!(
        "{base}agent a {{ start = (0, 0); sensing = 5; umax = 10; label p = cells (1, 0); dynamics = -x + u; task = {}p; }}",
        "!".repeat(3990)
    );
    assert_sane("deep", "negations under the limit", &near_limit);
    let implications = format!(
        "{base}agent a {{ start = (0, 0); sensing = 5; umax = 10; label p = cells (1, 0); dynamics = -x + u; task = {}p; }}",
        "p -> ".repeat(3990)
    );
    assert_sane("deep", "implications", &implications);
    let powers = format!("let a = 1{};", " ^ 1".repeat(3990));
    assert_sane("deep", "powers", &powers);
    let formula = format!("{}p", "F ".repeat(3990));
    assert!(std::panic::catch_unwind(|| mitlc::check::parse_formula(&formula)).is_ok());
    let parens = format!("let a = {}1{};", "(".repeat(100_000), ")".repeat(100_000));
    assert_sane("deep", "parens", &parens);
    let many_lets: String = (0..5000)
        .map(|i| format!("let c{i} = c{} + 1;\n", i + 1))
        .collect();
    assert_sane("chain", "lets", &many_lets);
}
