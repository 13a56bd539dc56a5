//! Computes `COSYNC_BUILD_ID`: a hash of this crate's and the core's sources and the version.
//! The built-in agent executables and the coordinator all link this crate, so equal ids mean a separate
//! `plant-agent` beside the coordinator was built from the same model and protocol code; the
//! coordinator skips one whose id differs (a stale build) and runs the agent itself.

use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            files(&path, out);
        } else {
            out.push(path);
        }
    }
}

fn main() {
    // This crate and the core it builds on: together they are the model and protocol code a
    // built-in agent runs.
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let root = manifest
        .parent()
        .expect("shared/runtime has a parent")
        .to_path_buf();
    let mut all = Vec::new();
    for krate in ["core", "runtime"] {
        println!("cargo:rerun-if-changed=../{krate}/src");
        println!("cargo:rerun-if-changed=../{krate}/Cargo.toml");
        files(&root.join(krate).join("src"), &mut all);
        all.push(root.join(krate).join("Cargo.toml"));
    }
    all.sort();
    // FNV-1a, 64 bits: stable across Rust versions (std's hashers are not).
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let mut feed = |bytes: &[u8]| {
        for &b in bytes {
            hash ^= u64::from(b);
            hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    feed(
        std::env::var("CARGO_PKG_VERSION")
            .unwrap_or_default()
            .as_bytes(),
    );
    // A build with test-only fault injection is another build: its agents are never taken
    // for those of a normal build beside them.
    if std::env::var_os("CARGO_FEATURE_FAULT_INJECTION").is_some() {
        feed(b"fault-injection");
    }
    for path in &all {
        let rel = path.strip_prefix(&root).unwrap_or(path);
        feed(rel.to_string_lossy().as_bytes());
        feed(&[0]);
        feed(&std::fs::read(path).unwrap_or_default());
        feed(&[0]);
    }
    println!("cargo:rustc-env=COSYNC_BUILD_ID={hash:016x}");
}
