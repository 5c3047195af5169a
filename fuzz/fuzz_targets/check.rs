//! `cargo +nightly fuzz run check` (from `fuzz/`): the checker on arbitrary UTF-8 must return
//! a model or at least one error, and never panic. Not run in CI.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(src) = std::str::from_utf8(data) {
        let out = mitlc::check::check(src);
        assert!(out.model.is_some() || mitlc::diag::has_errors(&out.diagnostics));
        if let Ok(f) = mitlc::check::parse_formula(src) {
            let _ = f.to_string();
        }
    }
});
