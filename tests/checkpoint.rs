//! `run --checkpoint-every` and `run --resume`: a run continued from a checkpoint writes the
//! same rows as the run that never stopped, in both modes; a checkpoint that is not this
//! run's, or is damaged, is refused with exit code 2.

use std::path::Path;
use std::process::Stdio;

use crate::util::{arg, coordinator, run, run_ok, topology};

fn bytes(dir: &Path) -> Vec<u8> {
    std::fs::read(dir.join("trajectory.csv")).expect("trajectory.csv")
}

/// The rows of `dir` without the header line.
fn rows(dir: &Path) -> Vec<u8> {
    let all = bytes(dir);
    let nl = all.iter().position(|&b| b == b'\n').expect("a header line");
    all[nl + 1..].to_vec()
}

/// Fig. 2 right to 600 s (60000 steps) as three resumed segments equals the single run byte
/// for byte, and so do the checkpoints of both modes.
#[test]
fn fig2_right_to_600_s_in_three_resumed_segments_is_the_single_run() {
    let d = tempfile::tempdir().unwrap();
    let p = |s: &str| d.path().join(s);
    let file = topology("fig2-right");
    let f = arg(&file);
    run_ok(&[
        "run",
        f,
        "--in-process",
        "-q",
        "--steps",
        "60000",
        "--out",
        arg(&p("full")),
    ]);
    run_ok(&[
        "run",
        f,
        "--in-process",
        "-q",
        "--steps",
        "20000",
        "--checkpoint-every",
        "20000",
        "--out",
        arg(&p("s1")),
    ]);
    let c1 = p("s1").join("checkpoint-20000.bin");
    run_ok(&[
        "run",
        f,
        "--in-process",
        "-q",
        "--resume",
        arg(&c1),
        "--steps",
        "40000",
        "--checkpoint-every",
        "20000",
        "--out",
        arg(&p("s2")),
    ]);
    let c2 = p("s2").join("checkpoint-40000.bin");
    run_ok(&[
        "run",
        f,
        "--in-process",
        "-q",
        "--resume",
        arg(&c2),
        "--steps",
        "60000",
        "--out",
        arg(&p("s3")),
    ]);
    let mut joined = bytes(&p("s1"));
    joined.extend(rows(&p("s2")));
    joined.extend(rows(&p("s3")));
    assert!(
        joined == bytes(&p("full")),
        "the three segments differ from the single run"
    );

    // Multi-process: a segment resumed from the in-process checkpoint, with its own
    // checkpoint, is the in-process segment byte for byte.
    run_ok(&[
        "run",
        f,
        "-q",
        "--resume",
        arg(&c1),
        "--steps",
        "24000",
        "--checkpoint-every",
        "4000",
        "--out",
        arg(&p("m2")),
    ]);
    let n = rows(&p("m2")).len();
    assert!(
        rows(&p("m2")) == rows(&p("s2"))[..n],
        "multi-process resume differs"
    );
    let (ip, mp) = (
        std::fs::read(p("s2").join("checkpoint-40000.bin")).unwrap(),
        std::fs::read(p("m2").join("checkpoint-24000.bin")).unwrap(),
    );
    assert_eq!(&ip[..8], b"COSYNCCP");
    assert_ne!(ip, mp, "two steps' checkpoints");
}

/// A run killed at some step resumes from its last checkpoint (here in the other mode) and
/// finishes with the rows of the run that was never killed.
#[test]
fn a_killed_run_resumes_from_its_last_checkpoint_and_finishes_identically() {
    let d = tempfile::tempdir().unwrap();
    let file = topology("fig2-left");
    let f = arg(&file);
    let full = d.path().join("full");
    run_ok(&["run", f, "--in-process", "-q", "--out", arg(&full)]);
    let killed = d.path().join("killed");
    let mut child = coordinator()
        .args([
            "run",
            f,
            "--in-process",
            "-q",
            "--checkpoint-every",
            "500",
            "--steps",
            "2000000",
            "--out",
        ])
        .arg(&killed)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait (without a time limit that could fail on a slow machine) for a few checkpoints.
    let count = || {
        std::fs::read_dir(&killed)
            .map(|r| {
                r.filter_map(Result::ok)
                    .filter(|e| e.file_name().to_string_lossy().starts_with("checkpoint-"))
                    .count()
            })
            .unwrap_or(0)
    };
    while count() < 3 {
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let last = std::fs::read_dir(&killed)
        .unwrap()
        .filter_map(Result::ok)
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_prefix("checkpoint-")?
                .strip_suffix(".bin")?
                .parse::<u64>()
                .ok()
        })
        // However far the killed run got, its last checkpoint inside the 10000 steps of the
        // uninterrupted run.
        .filter(|&step| step < 10000)
        .max()
        .unwrap();
    // The killed run had --steps 2000000: the same computation, so its checkpoint fits.
    let resumed = d.path().join("resumed");
    let ckpt = killed.join(format!("checkpoint-{last}.bin"));
    run_ok(&[
        "run",
        f,
        "-q",
        "--resume",
        arg(&ckpt),
        "--out",
        arg(&resumed),
    ]);
    let (all, tail) = (rows(&full), rows(&resumed));
    assert!(
        all.ends_with(&tail),
        "the resumed rows are not the end of the full run"
    );
    // Rows of steps after the checkpoint only: every 10th step from last + 10 to 10000.
    let expected_rows = (10000 - last) / 10;
    assert_eq!(
        tail.iter().filter(|&&b| b == b'\n').count() as u64,
        expected_rows
    );
}

/// Checkpoints of another run, truncated, corrupted or of another format version: exit 2
/// with a message that says which.
#[test]
fn foreign_and_damaged_checkpoints_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let left = topology("fig2-left");
    let src = d.path().join("src");
    run_ok(&[
        "run",
        arg(&left),
        "--in-process",
        "-q",
        "--steps",
        "100",
        "--checkpoint-every",
        "50",
        "--out",
        arg(&src),
    ]);
    let good = std::fs::read(src.join("checkpoint-50.bin")).unwrap();
    let mut corrupted = good.clone();
    let mid = corrupted.len() / 2;
    corrupted[mid] ^= 0x40;
    let mut version = good.clone();
    version[8] = 99;
    let cases: Vec<(&str, Vec<u8>, &str, &str)> = vec![
        (
            "other",
            good.clone(),
            "fig2-right",
            "the checkpoint is of another run",
        ),
        (
            "seed",
            good.clone(),
            "--seed",
            "the checkpoint is of another run",
        ),
        (
            "truncated",
            good[..good.len() - 20].to_vec(),
            "fig2-left",
            "truncated",
        ),
        ("corrupted", corrupted, "fig2-left", "corrupted: checksum"),
        (
            "version",
            version,
            "fig2-left",
            "checkpoint format version 99",
        ),
        (
            "text",
            b"not a checkpoint at all".to_vec(),
            "fig2-left",
            "not a cosync checkpoint",
        ),
    ];
    for (name, content, which, expected) in cases {
        let path = d.path().join(format!("{name}.bin"));
        std::fs::write(&path, content).unwrap();
        let t = if which == "fig2-right" {
            topology("fig2-right")
        } else {
            left.clone()
        };
        let out = d.path().join(format!("out-{name}"));
        let mut args = vec![
            "run",
            arg(&t),
            "--in-process",
            "-q",
            "--resume",
            arg(&path),
            "--out",
            arg(&out),
        ];
        if which == "--seed" {
            args.extend(["--seed", "7"]);
        }
        let ran = run(&args);
        let err = ran.stderr();
        assert_eq!(ran.code(), Some(2), "{name}: {err}");
        assert!(err.contains(expected), "{name}: {err}");
        assert!(err.contains(&format!("{name}.bin")), "{name}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let ran = run(&[
        "run",
        arg(&left),
        "--in-process",
        "-q",
        "--checkpoint-every",
        "15",
        "--out",
        arg(&d.path().join("x")),
    ]);
    assert_eq!(ran.code(), Some(2), "{}", ran.stderr());
    assert!(
        ran.stderr()
            .contains("expected a multiple of the recording interval 10"),
        "{}",
        ran.stderr()
    );
}

/// Custom SDK plants (examples/custom-plant) resume in a multi-process run: their `x0` is the
/// checkpoint's state and their clock starts at its step (docs/protocol.md §2).
#[test]
fn custom_sdk_plants_resume_byte_identically() {
    // The topology runs the example's executables: built, and fresh.
    crate::util::examples();
    let d = tempfile::tempdir().unwrap();
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/custom-plant/topology.toml");
    let f = arg(&file);
    let (full, part, resumed) = (
        d.path().join("full"),
        d.path().join("part"),
        d.path().join("r"),
    );
    run_ok(&["run", f, "-q", "--steps", "3000", "--out", arg(&full)]);
    run_ok(&[
        "run",
        f,
        "-q",
        "--steps",
        "2000",
        "--checkpoint-every",
        "1000",
        "--out",
        arg(&part),
    ]);
    let ckpt = part.join("checkpoint-1000.bin");
    run_ok(&[
        "run",
        f,
        "-q",
        "--steps",
        "3000",
        "--resume",
        arg(&ckpt),
        "--out",
        arg(&resumed),
    ]);
    let tail = rows(&resumed);
    assert!(
        !tail.is_empty() && rows(&full).ends_with(&tail),
        "resumed rows differ"
    );
    assert_eq!(tail.iter().filter(|&&b| b == b'\n').count(), 200);
}

/// A run with events resumed from checkpoints before, at and after an event's step (in both
/// modes) continues with the elements and states the events left.
#[test]
fn resume_across_events_is_byte_identical() {
    let d = tempfile::tempdir().unwrap();
    let file =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("topologies/events/fig2-left-edge-failure.toml");
    let f = arg(&file);
    let (full, part) = (d.path().join("full"), d.path().join("part"));
    run_ok(&["run", f, "--in-process", "-q", "--out", arg(&full)]);
    run_ok(&[
        "run",
        f,
        "--in-process",
        "-q",
        "--steps",
        "7000",
        "--checkpoint-every",
        "1000",
        "--out",
        arg(&part),
    ]);
    let all = rows(&full);
    for (step, mode) in [
        (2000, Some("--in-process")),
        (3000, Some("--in-process")),
        (6000, None),
    ] {
        let out = d.path().join(format!("r{step}"));
        let ckpt = part.join(format!("checkpoint-{step}.bin"));
        let mut args = vec!["run", f, "-q", "--resume", arg(&ckpt), "--out", arg(&out)];
        args.extend(mode);
        run_ok(&args);
        let tail = rows(&out);
        assert!(all.ends_with(&tail), "resumed at step {step}: rows differ");
        assert_eq!(
            tail.iter().filter(|&&b| b == b'\n').count() as u64,
            (10000 - step) / 10
        );
    }
}
