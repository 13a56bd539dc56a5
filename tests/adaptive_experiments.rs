//! The adaptive methods with the experiment features (docs/experiments.md): a run resumed
//! from a checkpoint takes the steps the uninterrupted run took (trajectory.csv, steps.csv
//! and the counters, byte for byte, in both modes, a checkpoint of one mode resuming in the
//! other), and `[[event]]`s end a step exactly at their time, in both modes alike.

use std::path::{Path, PathBuf};

use crate::util::{arg, assert_same_bytes, read_summary, run, run_ok, topology};

/// `dopri5` at tolerances of 1e-8 after the arguments `before`: from fig2-left's first step
/// of 0.1 (`simulation.h=0.1`) the first step and some later ones (before and after t = 1)
/// are rejected.
fn dopri5(before: &[&'static str]) -> Vec<&'static str> {
    let mut a = before.to_vec();
    a.extend([
        "--set",
        "simulation.method=dopri5",
        "--set",
        "simulation.rtol=1e-8",
        "--set",
        "simulation.atol=1e-8",
    ]);
    a
}

fn go(file: &Path, out: &Path, extra: &[&str], in_process: bool) {
    let mut args: Vec<&str> = vec!["run", arg(file), "-q", "--out", arg(out)];
    args.extend(extra);
    if in_process {
        args.push("--in-process");
    }
    run_ok(&args);
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
}

/// A CSV's lines after its header.
fn body(path: &Path) -> Vec<u8> {
    let all = read(path);
    let nl = all.iter().position(|&b| b == b'\n').expect("a header line");
    all[nl + 1..].to_vec()
}

/// steps.csv's attempts: (t, h, accepted).
fn attempts(dir: &Path) -> Vec<(f64, f64, bool)> {
    let text = String::from_utf8(read(&dir.join("steps.csv"))).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[1].parse().unwrap(), f[3] == "1")
        })
        .collect()
}

/// The second segment (`second`, resumed at the first's checkpoint) joined to the first
/// (`first`) is `full`: its rows, its attempts, and the second's counters are the whole run's.
fn assert_joined(first: &Path, second: &Path, full: &Path, what: &str) {
    for file in ["trajectory.csv", "steps.csv"] {
        let mut joined = read(&first.join(file));
        joined.extend(body(&second.join(file)));
        assert!(
            joined == read(&full.join(file)),
            "{what}: {file} of the two segments differs from the uninterrupted run's"
        );
    }
    let counters = |d: &Path| read_summary(d)["adaptive"].clone();
    assert_eq!(counters(second), counters(full), "{what}: end.adaptive");
}

#[test]
fn dopri5_resumed_from_a_checkpoint_is_the_uninterrupted_run_in_both_modes() {
    let d = tempfile::tempdir().unwrap();
    let p = |s: &str| d.path().join(s);
    let left = topology("fig2-left");
    let steps = |n: &'static str| {
        // Rows every 0.5.
        let mut a = dopri5(&[
            "--set",
            "simulation.h=0.1",
            "--set",
            "simulation.record_every=5",
        ]);
        a.extend(["--steps", n]);
        a
    };
    // The uninterrupted run with the same checkpoints: with dense output its steps end on
    // them.
    let mut whole = steps("20");
    whole.extend(["--checkpoint-every", "10"]);
    go(&left, &p("full"), &whole, true);
    go(&left, &p("full-mp"), &whole, false);
    assert_same_bytes(
        &p("full").join("steps.csv"),
        &p("full-mp").join("steps.csv"),
    );
    let mut first = steps("10");
    first.extend(["--checkpoint-every", "10"]);
    go(&left, &p("s1"), &first, true);
    go(&left, &p("m1"), &first, false);
    let (c_ip, c_mp) = (
        p("s1").join("checkpoint-10.bin"),
        p("m1").join("checkpoint-10.bin"),
    );
    assert_same_bytes(&c_ip, &c_mp);
    assert_eq!(&read(&c_ip)[8..12], &3u32.to_le_bytes(), "format version 3");
    // Each mode resumes each mode's checkpoint.
    for (name, checkpoint, in_process) in [
        ("s2", &c_ip, true),
        ("m2", &c_ip, false),
        ("x2", &c_mp, true),
    ] {
        let mut second = steps("20");
        second.extend(["--resume", arg(checkpoint)]);
        go(&left, &p(name), &second, in_process);
        assert_joined(&p("s1"), &p(name), &p("full"), name);
    }
    // Rejected steps on both sides of the checkpoint, so the controller's state across it
    // (its wanted step, its counters) is what made the second segment's steps.
    let all = attempts(&p("full"));
    let rejected_after = |t0: f64| all.iter().filter(|a| !a.2 && a.0 >= t0).count();
    assert!(rejected_after(0.0) > rejected_after(1.0), "{all:?}");
    assert!(rejected_after(1.0) > 0, "{all:?}");
    // A fixed-step run's checkpoint is still version 1.
    go(
        &left,
        &p("rk4"),
        &["--steps", "20", "--checkpoint-every", "10"],
        true,
    );
    assert_eq!(
        &read(&p("rk4").join("checkpoint-10.bin"))[8..12],
        &1u32.to_le_bytes()
    );
    // The tolerances and the rows (which the steps end on) are part of the computation: a
    // checkpoint resumes only its own.
    let out = p("other");
    for change in [["--set", "simulation.rtol=1e-7"], ["--record-every", "10"]] {
        let mut args = vec!["run", arg(&left), "-q", "--in-process", "--out", arg(&out)];
        args.extend(steps("20"));
        args.extend(change);
        args.extend(["--resume", arg(&c_ip)]);
        let ran = run(&args);
        assert_eq!(ran.code(), Some(2), "{change:?}: {}", ran.stderr());
        assert!(
            ran.stderr().contains("the checkpoint is of another run"),
            "{change:?}: {}",
            ran.stderr()
        );
    }
}

/// fig2-left with a weight set at t = 0.73 and an impulse on node2.x1 at t = 1.37 (neither
/// on a row: rows are every 0.1).
fn with_events(dir: &Path) -> PathBuf {
    let mut text = std::fs::read_to_string(topology("fig2-left")).unwrap();
    text.push_str(
        r#"
[[event]]
t = 0.73
action = "set"
key = "graph.edges[2].weight"
value = 2.0

[[event]]
t = 1.37
action = "set-state"
participant = "node2"
state = "x1"
add = 1.5
"#,
    );
    let file = dir.join("events.toml");
    std::fs::write(&file, text).unwrap();
    file
}

#[test]
fn dopri5_with_events_ends_a_step_at_each_and_both_modes_agree() {
    let d = tempfile::tempdir().unwrap();
    let p = |s: &str| d.path().join(s);
    let file = with_events(d.path());
    let set = dopri5(&["--steps", "200"]);
    go(&file, &p("ip"), &set, true);
    go(&file, &p("mp"), &set, false);
    for f in ["trajectory.csv", "steps.csv"] {
        assert_same_bytes(&p("ip").join(f), &p("mp").join(f));
    }
    assert_eq!(
        read_summary(&p("ip"))["adaptive"],
        read_summary(&p("mp"))["adaptive"]
    );
    // An accepted step ends exactly at each event's time (k·h, as the events' rows have it),
    // and the next attempt starts there.
    let steps = attempts(&p("ip"));
    for k in [73u32, 137] {
        let te = f64::from(k) * 0.01;
        let ends = steps.iter().any(|a| a.2 && a.0 + a.1 == te);
        let starts = steps.iter().any(|a| a.0 == te);
        assert!(ends && starts, "no step ends at t = {te}: {steps:?}");
    }
    // The events took effect where they are: rows to t = 0.7 are the eventless run's (the
    // steps before the row preceding the event are the same), the row at 0.8 is not.
    go(&topology("fig2-left"), &p("plain"), &set, true);
    let lines = |dir: &Path| {
        String::from_utf8(read(&dir.join("trajectory.csv")))
            .unwrap()
            .lines()
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    let (with, without) = (lines(&p("ip")), lines(&p("plain")));
    let first_diff = with.iter().zip(&without).position(|(a, b)| a != b);
    // Line 0 is the header, line r the row at t = r / 10.
    assert_eq!(first_diff, Some(9), "the first row that differs");
    // A checkpoint between the events resumes in the other mode across the second one. With
    // dense output the checkpointed run's steps end on its checkpoint rows (a checkpoint
    // holds states the method computed): its own bytes in both modes, which the resumed run
    // continues exactly.
    let mut first = set.to_vec();
    first.extend(["--checkpoint-every", "100"]);
    go(&file, &p("s1"), &first, true);
    go(&file, &p("s1-mp"), &first, false);
    assert_same_bytes(
        &p("s1").join("trajectory.csv"),
        &p("s1-mp").join("trajectory.csv"),
    );
    let mut second = set.to_vec();
    let c = p("s1").join("checkpoint-100.bin");
    second.extend(["--resume", arg(&c)]);
    go(&file, &p("s2"), &second, false);
    let full = lines(&p("s1"));
    assert_eq!(lines(&p("s2"))[1..], full[12..], "rows after t = 1");
    let tail = |dir: &Path| {
        let text = String::from_utf8(read(&dir.join("steps.csv"))).unwrap();
        text.lines().skip(1).map(str::to_string).collect::<Vec<_>>()
    };
    let (all, resumed) = (tail(&p("s1")), tail(&p("s2")));
    assert!(!resumed.is_empty());
    assert_eq!(
        resumed[..],
        all[all.len() - resumed.len()..],
        "steps.csv after t = 1"
    );
    assert_eq!(
        read_summary(&p("s2"))["adaptive"],
        read_summary(&p("s1"))["adaptive"]
    );
}
