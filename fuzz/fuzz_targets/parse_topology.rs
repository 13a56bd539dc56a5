//! Fuzzes `cosync_core::topology::parse` with arbitrary UTF-8: it must never panic, and every
//! rejection must point inside the text with a non-empty field and message (the property of
//! `shared/core/tests/mutations.rs`, here driven by libFuzzer's coverage feedback).
//!
//! Run with `cargo +nightly fuzz run parse_topology` in `fuzz/` (docs/failures.md); seed the
//! corpus with the shipped scenarios for a faster start:
//! `cargo +nightly fuzz run parse_topology corpus ../topologies`.

#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    if let Err(e) = cosync_core::topology::parse(text, "fuzz.toml", Some("topologies")) {
        let lines: Vec<&str> = text.split('\n').collect();
        let loc = &e.location;
        assert!(loc.line >= 1 && loc.line <= lines.len(), "{e}");
        let width = lines[loc.line - 1].chars().count();
        assert!(loc.column >= 1 && loc.column <= width + 1, "{e}");
        assert!(!e.field.trim().is_empty(), "{e}");
        assert!(!e.message.trim().is_empty(), "{e}");
    }
});
