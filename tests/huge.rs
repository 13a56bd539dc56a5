//! Huge or hostile topology input: a FIFO, a device, a file over the size
//! limit and invalid UTF-8 are refused at once with exit code 2; a large ring is checked in
//! O(N + E) memory; `--steps` and `--record-every` are range-checked like the file's values.

use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::util::{arg, coordinator, run, show, topology};

/// A ring of `n` Van der Pol oscillators with adaptive node controllers (Theorem 1, d ≡ 0),
/// one edge per line; with `theorem2`, disturbances and Theorem 2 edge controllers instead.
fn ring(n: usize, theorem2: bool) -> String {
    let mut s = format!(
        "name = \"ring{n}\"\n[simulation]\nh = 0.01\nt_end = 0.02\n[graph]\nnodes = {n}\nedges = [\n"
    );
    for i in 1..=n {
        s.push_str(&format!("  {{ from = {i}, to = {} }},\n", i % n + 1));
    }
    s.push_str("]\n[node_defaults]\n");
    s.push_str("plant = { model = \"van-der-pol\", nu = 1.0, x0 = { uniform = [-3.0, 3.0] } }\n");
    if theorem2 {
        s.push_str("exosystem = { model = \"constant\", w0 = { uniform = [-3.0, 3.0] } }\n");
        s.push_str("[edge_defaults]\ncontroller = { mode = \"full\", delta = 1.0 }\n");
    } else {
        s.push_str("controller = { mode = \"adaptive\", gamma = 1.0 }\n");
    }
    s
}

fn write(dir: &Path, name: &str, text: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Asserts exit code 2 and that stderr contains every one of `want`.
fn refused(args: &[&str], want: &[&str]) -> String {
    let ran = run(args);
    let err = ran.stderr();
    assert_eq!(
        ran.code(),
        Some(2),
        "`{}` should exit 2:\n{err}\n{}",
        show(args),
        ran.stdout()
    );
    for w in want {
        assert!(err.contains(w), "`{}`: no {w:?} in:\n{err}", show(args));
    }
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn a_fifo_topology_is_refused_without_waiting_for_a_writer() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe.toml");
    rustix::fs::mkfifoat(
        rustix::fs::CWD,
        &fifo,
        rustix::fs::Mode::from_raw_mode(0o600),
    )
    .unwrap_or_else(|e| panic!("mkfifo {}: {e}", fifo.display()));
    // Should the coordinator block on the FIFO (the defect), a writer opens it after a while
    // and closes it at once, so the test ends (and fails on the message) instead of hanging.
    let done = Arc::new(AtomicBool::new(false));
    let unblock = {
        let (done, fifo) = (done.clone(), fifo.clone());
        std::thread::spawn(move || {
            let patience = std::time::Instant::now() + std::time::Duration::from_secs(30);
            while !done.load(Ordering::SeqCst) {
                if std::time::Instant::now() >= patience {
                    let w = std::fs::OpenOptions::new()
                        .write(true)
                        .custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32)
                        .open(&fifo);
                    if w.is_ok() {
                        return;
                    }
                }
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
        })
    };
    for cmd in ["check", "run"] {
        refused(
            &[cmd, arg(&fifo)],
            &["pipe.toml", "FIFO", "expected a regular file"],
        );
    }
    done.store(true, Ordering::SeqCst);
    unblock.join().unwrap();
}

#[test]
fn devices_and_directories_are_refused() {
    refused(
        &["check", "/dev/zero"],
        &["/dev/zero", "a character device", "expected a regular file"],
    );
    refused(&["run", "/dev/urandom"], &["a character device"]);
    let dir = tempfile::tempdir().unwrap();
    refused(&["check", arg(dir.path())], &["a directory"]);
}

#[test]
fn a_file_over_the_size_limit_is_refused_naming_the_limit_and_the_override() {
    let dir = tempfile::tempdir().unwrap();
    // Over the default limit of 16 MiB (a sparse file: nothing is written).
    let big = dir.path().join("big.toml");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(16 * 1024 * 1024 + 1).unwrap();
    drop(f);
    refused(
        &["check", arg(&big)],
        &[
            "big.toml",
            "16777217 bytes",
            "limit of 16777216 bytes",
            "--max-topology-bytes",
            "COSYNC_MAX_TOPOLOGY_BYTES",
        ],
    );
    // The flag lowers (or raises) the limit, for `check` and `run`.
    let fig = topology("fig2-left");
    let size = std::fs::metadata(&fig).unwrap().len();
    let small = (size - 1).to_string();
    for cmd in ["check", "run"] {
        refused(
            &[cmd, arg(&fig), "--max-topology-bytes", &small],
            &[&format!("limit of {small} bytes")],
        );
    }
    let exact = size.to_string();
    let ok = run(&["check", arg(&fig), "--max-topology-bytes", &exact]);
    assert_eq!(ok.code(), Some(0), "{}", ok.stderr());
    // So does the environment variable; a bad value is bad input too.
    for (value, want) in [
        (small.as_str(), format!("limit of {small} bytes")),
        (
            "lots",
            "COSYNC_MAX_TOPOLOGY_BYTES=lots: expected a whole number".to_string(),
        ),
    ] {
        let out = coordinator()
            .args(["check", arg(&fig)])
            .env("COSYNC_MAX_TOPOLOGY_BYTES", value)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(&want), "no {want:?} in {err}");
    }
}

#[test]
fn invalid_utf8_is_located_by_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read(topology("fig2-left")).unwrap();
    let line3 = text
        .iter()
        .enumerate()
        .filter(|(_, b)| **b == b'\n')
        .nth(1)
        .map(|(k, _)| k + 1)
        .unwrap();
    let mut bad = text.clone();
    // Line 3, after 4 characters: column 5.
    bad.splice(line3 + 4..line3 + 4, [0xff, 0xfe]);
    let p = write(dir.path(), "latin.toml", &bad);
    refused(
        &["check", arg(&p)],
        &[
            "latin.toml:3:5: invalid UTF-8",
            "0xff",
            "expected UTF-8 text",
        ],
    );
}

#[test]
fn steps_and_record_every_on_the_command_line_are_range_checked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let fig = topology("fig2-left");
    let too_many = ((1u64 << 53) + 1).to_string();
    for (flag, value) in [
        ("--record-every", "0"),
        ("--steps", too_many.as_str()),
        ("--steps", "0"),
    ] {
        let args = [
            "run",
            arg(&fig),
            "--in-process",
            "--out",
            arg(&out),
            flag,
            value,
        ];
        refused(&args, &[flag, value]);
        assert!(!out.exists(), "`{}` wrote {}", show(&args), out.display());
    }
}

/// A 20,000-node ring (debug builds are slow; a 100,000-node ring is left to release builds):
/// `check` finishes with its verdict, λ2 from the sparse solver.
#[test]
fn check_of_a_20000_node_ring_completes() {
    let dir = tempfile::tempdir().unwrap();
    let n = 20_000;
    let p = write(dir.path(), "ring.toml", ring(n, false).as_bytes());
    let ran = run(&["check", arg(&p)]);
    let out = ran.stdout();
    assert_eq!(ran.code(), Some(0), "{out}\n{}", ran.stderr());
    assert!(
        out.contains("graph: 20000 nodes, 20000 edges, connected; λ2 = 0.000000"),
        "{out}"
    );
    assert!(out.contains("all hypotheses hold"), "{out}");
    assert!(out.lines().count() < 20, "{out}");
}

/// A network of more than 1,000 nodes with Theorem 2's internal model is refused up front:
/// H = (B⁺ ⊗ I)R is dense.
#[test]
fn theorem2_internal_model_above_the_dense_limit_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "t2.toml", ring(1001, true).as_bytes());
    for cmd in ["check", "run"] {
        refused(
            &[cmd, arg(&p), "--in-process"][..if cmd == "run" { 3 } else { 2 }],
            &[
                "edge_defaults.controller.mode",
                "H = (B⁺ ⊗ I)R",
                "1000 nodes",
                "1001",
            ],
        );
    }
}

/// The in-process reference runs a 20,000-node ring in O(N + E) memory.
#[test]
fn in_process_run_of_a_20000_node_ring() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "ring.toml", ring(20_000, false).as_bytes());
    let out = dir.path().join("out");
    let ran = run(&[
        "run",
        arg(&p),
        "--in-process",
        "--steps",
        "1",
        "--out",
        arg(&out),
        "-q",
    ]);
    assert_eq!(ran.code(), Some(0), "{}", ran.stderr());
    assert!(out.join("summary.json").exists());
}
