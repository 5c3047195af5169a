//! The module graph is layered: no two files of `src/` import each other; and the core does no
//! I/O (no printing, environment, files or standard streams outside `src/cli/` and `main.rs`).
//!
//! Every path a file names (`crate::a::b::Item`, `super::b::Item`, `self::b`, or a bare
//! `b::Item` after `use`) is resolved to the file of the longest module prefix it names; a
//! name a `mod.rs` re-exports from one of its children (`pub use child::{Item, ...}`) resolves
//! to the module it comes from. A `mod.rs` and its own children count as one module split
//! into files (the children implement the parent's types, the parent declares, re-exports and
//! dispatches to them), so a `mod.rs` naming its descendants is not counted; every other pair
//! of files is. Comments and string literals are ignored.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Module path (`["rocp", "scp"]`) → file, for every `.rs` file under `src/` except
/// `main.rs` (the binary's root, not a module of the library: it and `lib.rs` would both be
/// the empty path).
fn modules(src: &Path) -> BTreeMap<Vec<String>, PathBuf> {
    let mut out = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).expect("read src").flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            if p.extension().is_none_or(|x| x != "rs") || p == src.join("main.rs") {
                continue;
            }
            let rel = p.strip_prefix(src).expect("under src");
            let mut parts: Vec<String> = rel
                .iter()
                .map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string())
                .collect();
            if parts
                .last()
                .is_some_and(|l| l == "mod" || l == "lib" || l == "main")
            {
                parts.pop();
            }
            out.insert(parts, p);
        }
    }
    out
}

/// The code of a file without comments and string literals (so that docs naming modules do
/// not count).
fn code_of(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let b = text.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && b.get(i + 2) == Some(&b'\'') {
            // A char literal such as '"' (lifetimes have no closing quote two bytes on).
            i += 3;
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

/// The paths of identifiers joined by `::` in `code` (`crate::a::b`, `super::x`, `a::b`).
fn paths(code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let chars: Vec<char> = code.chars().collect();
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut i = 0;
    while i < chars.len() {
        if !ident(chars[i]) || (i > 0 && (ident(chars[i - 1]) || chars[i - 1] == ':')) {
            i += 1;
            continue;
        }
        let mut segs = Vec::new();
        let mut j = i;
        loop {
            let s = j;
            while j < chars.len() && ident(chars[j]) {
                j += 1;
            }
            segs.push(chars[s..j].iter().collect::<String>());
            if j + 2 < chars.len() && chars[j] == ':' && chars[j + 1] == ':' && ident(chars[j + 2])
            {
                j += 2;
            } else {
                break;
            }
        }
        if segs.len() > 1 {
            out.push(segs);
        }
        i = j.max(i + 1);
    }
    out
}

/// The names a `mod.rs` (module `m`) re-exports from its children: name → child module.
fn reexports(m: &[String], code: &str) -> BTreeMap<String, Vec<String>> {
    let mut out = BTreeMap::new();
    for stmt in code.split(';') {
        let t = stmt.trim();
        let Some(rest) = t.strip_prefix("pub use ") else {
            continue;
        };
        let rest = rest.trim();
        let (head, names) = match rest.find("::{") {
            Some(k) => (&rest[..k], rest[k + 3..].trim_end_matches('}').to_string()),
            None => match rest.rfind("::") {
                Some(k) => (&rest[..k], rest[k + 2..].to_string()),
                None => continue,
            },
        };
        let head = head.trim_start_matches("self::");
        let child: Vec<String> = if let Some(abs) = head.strip_prefix("crate::") {
            abs.split("::").map(str::to_string).collect()
        } else if let Some(rel) = head.strip_prefix("super::") {
            let mut base = m[..m.len().saturating_sub(1)].to_vec();
            base.extend(rel.split("::").map(str::to_string));
            base
        } else {
            let mut base = m.to_vec();
            base.extend(head.split("::").map(str::to_string));
            base
        };
        if child.is_empty() {
            continue;
        }
        for n in names.split(',') {
            let n = n.trim().split(" as ").last().unwrap_or("").trim();
            if !n.is_empty() && !n.contains('{') {
                out.insert(n.to_string(), child.clone());
            }
        }
    }
    out
}

#[test]
fn no_two_source_files_import_each_other() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mods = modules(&src);
    let codes: BTreeMap<Vec<String>, String> = mods
        .iter()
        .map(|(m, p)| {
            let text = std::fs::read_to_string(p).expect("read a source file");
            (m.clone(), code_of(&text))
        })
        .collect();
    let reexp: BTreeMap<Vec<String>, BTreeMap<String, Vec<String>>> = codes
        .iter()
        .map(|(m, c)| (m.clone(), reexports(m, c)))
        .collect();
    // Resolves an absolute path to the module file it names.
    let resolve = |abs: &[String]| -> Option<Vec<String>> {
        let mut k = abs.len();
        while k > 0 {
            let pre = &abs[..k];
            if mods.contains_key(pre) {
                if let Some(next) = abs.get(k) {
                    if let Some(child) = reexp.get(pre).and_then(|r| r.get(next)) {
                        // The longest prefix of the source that is a module file.
                        let mut c = child.len();
                        while c > 0 && !mods.contains_key(&child[..c]) {
                            c -= 1;
                        }
                        if c > 0 {
                            return Some(child[..c].to_vec());
                        }
                    }
                }
                return Some(pre.to_vec());
            }
            k -= 1;
        }
        None
    };
    let mut edges: BTreeSet<(Vec<String>, Vec<String>)> = BTreeSet::new();
    for (m, code) in &codes {
        let is_mod_file = mods[m]
            .file_name()
            .is_some_and(|f| f == "mod.rs" || f == "lib.rs" || f == "main.rs");
        // The module a relative path starts from: the file's own module for `self`, its parent
        // for `super` (a `mod.rs` is its directory's module).
        let parent = |m: &[String]| m[..m.len().saturating_sub(1)].to_vec();
        for path in paths(code) {
            let abs: Vec<String> = match path[0].as_str() {
                "crate" => path[1..].to_vec(),
                "super" => {
                    let mut base = parent(m);
                    let mut rest = &path[1..];
                    while rest.first().is_some_and(|s| s == "super") {
                        base = parent(&base);
                        rest = &rest[1..];
                    }
                    base.into_iter().chain(rest.iter().cloned()).collect()
                }
                "self" => m.iter().cloned().chain(path[1..].iter().cloned()).collect(),
                // A child module named bare (`scp::run` inside rocp/mod.rs).
                first
                    if is_mod_file
                        && mods.contains_key(&[m.clone(), vec![first.into()]].concat()) =>
                {
                    m.iter().cloned().chain(path.iter().cloned()).collect()
                }
                _ => continue,
            };
            let Some(target) = resolve(&abs) else {
                continue;
            };
            if &target == m {
                continue;
            }
            // A module file naming its own descendants declares or re-exports them.
            if is_mod_file && target.starts_with(m) {
                continue;
            }
            edges.insert((m.clone(), target));
        }
    }
    let name = |m: &[String]| {
        mods.get(m)
            .and_then(|p| p.strip_prefix(&src).ok())
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    };
    let cycles: Vec<String> = edges
        .iter()
        .filter(|(a, b)| a < b && edges.contains(&(b.clone(), a.clone())))
        .map(|(a, b)| format!("{} <-> {}", name(a), name(b)))
        .collect();
    assert!(
        edges.len() > 50,
        "the scan found only {} imports: it is broken",
        edges.len()
    );
    assert!(
        cycles.is_empty(),
        "files that import each other: {cycles:#?}"
    );
}

/// What the core may not name: printing, the environment, files and the standard streams
/// (the CLI, `src/cli/` and `src/main.rs`, does the I/O; `ARCHITECTURE.md`).
const CORE_IO: [&str; 10] = [
    "println!",
    "eprintln!",
    "print!",
    "eprint!",
    "dbg!",
    "std::env",
    "env::var",
    "std::fs",
    "std::io::stdout",
    "std::io::stderr",
];

#[test]
fn the_core_prints_nothing_and_reads_no_environment_or_file() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut found = Vec::new();
    let mut core_files = 0;
    // `modules` leaves out `main.rs`; the rest of the CLI is `src/cli/`.
    for (m, p) in modules(&src) {
        if m.first().is_some_and(|c| c == "cli") {
            continue;
        }
        core_files += 1;
        let code = code_of(&std::fs::read_to_string(&p).expect("read a source file"));
        for what in CORE_IO {
            if code.contains(what) {
                found.push(format!("{}: {what}", p.display()));
            }
        }
    }
    assert!(
        core_files > 50,
        "the core's files were found ({core_files})"
    );
    assert!(found.is_empty(), "I/O in the core:\n{}", found.join("\n"));
}
