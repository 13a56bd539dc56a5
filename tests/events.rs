//! `[[event]]`: scheduled changes applied at a step boundary, identically in both run modes;
//! `check` judges each interval between events on its own.

use std::path::{Path, PathBuf};

use crate::util::{arg, assert_same_bytes, read_summary, run, run_ok};

fn events_topology(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("topologies/events")
        .join(format!("{name}.toml"))
}

fn lines(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("trajectory.csv"))
        .expect("trajectory.csv")
        .lines()
        .map(str::to_string)
        .collect()
}

fn sync_at(dir: &Path, t: &str) -> f64 {
    read_summary(dir)["sync_error_at"][t]
        .as_f64()
        .unwrap_or_else(|| panic!("sync_error_at.{t} in {}", dir.display()))
}

/// Fig. 2 left with edge 2 removed at t = 30 and restored at t = 60: both modes give the same
/// bytes; the rows before the removal are those of the run without events, the rows from it
/// on are not; summary.json lists both events.
#[test]
fn edge_failure_is_identical_in_both_modes_and_starts_at_its_step() {
    let file = events_topology("fig2-left-edge-failure");
    let (ip, mp, base) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    run_ok(&[
        "run",
        arg(&file),
        "--in-process",
        "-q",
        "--out",
        arg(ip.path()),
    ]);
    run_ok(&["run", arg(&file), "-q", "--out", arg(mp.path())]);
    assert_same_bytes(
        &ip.path().join("trajectory.csv"),
        &mp.path().join("trajectory.csv"),
    );
    let plain = crate::util::topology("fig2-left");
    run_ok(&[
        "run",
        arg(&plain),
        "--in-process",
        "-q",
        "--out",
        arg(base.path()),
    ]);
    let (with, without) = (lines(ip.path()), lines(base.path()));
    // Line 0 is the header, line r is step 10 r: step 3000 (t = 30) is line 300.
    let first_diff = with.iter().zip(&without).position(|(a, b)| a != b);
    assert_eq!(first_diff, Some(301), "the first row that differs");
    let summary = read_summary(mp.path());
    let events = summary["events"]
        .as_array()
        .expect("events in summary.json");
    assert_eq!(events.len(), 2, "{events:?}");
    assert_eq!(events[0]["action"], "remove-edge 2");
    assert_eq!(events[0]["step"], 3000);
    assert_eq!(events[1]["action"], "restore-edge 2");
    assert_eq!(events[1]["t"], 60.0);
    // Every figure marks the events.
    run_ok(&["plot", arg(mp.path())]);
    for stem in ["sync_error", "x1", "gains"] {
        let svg = std::fs::read_to_string(mp.path().join(format!("plots/{stem}.svg"))).unwrap();
        assert!(
            svg.contains("remove-edge 2") && svg.contains("restore-edge 2"),
            "{stem}.svg has no event markers"
        );
    }
    // G1 without edge 2 is still connected: the run still synchronizes.
    assert!(
        sync_at(ip.path(), "100") < 1e-3,
        "{}",
        sync_at(ip.path(), "100")
    );
}

/// A cut that disconnects node 1 at t = 30: `check` says the second interval breaks
/// connectivity (exit 1), the run warns, and the synchronization error stops decaying.
#[test]
fn a_cut_is_warned_by_check_and_the_sync_error_grows_after_it() {
    let file = events_topology("fig2-left-cut");
    let checked = run(&["check", arg(&file)]);
    assert_eq!(checked.code(), Some(1), "{}", checked.stderr());
    let out = checked.stdout();
    assert!(
        out.contains("interval 1 (t in [0, 30) s), before any event: the hypotheses hold"),
        "{out}"
    );
    assert!(
        out.contains("interval 2 (t in [30, 100) s), after remove-edge 1 at t = 30, remove-edge 5 at t = 30: breaks:")
            && out.contains("the graph is not connected"),
        "{out}"
    );
    let dir = tempfile::tempdir().unwrap();
    let (_, err) = run_ok(&["run", arg(&file), "--in-process", "--out", arg(dir.path())]);
    assert!(err.contains("warning: interval 2"), "{err}");
    let (e50, e100) = (sync_at(dir.path(), "50"), sync_at(dir.path(), "100"));
    assert!(
        e100 > e50 && e100 > 1e-2,
        "sync error at 50: {e50}, at 100: {e100}"
    );
}

/// `set` (an exosystem frequency) and `set-state` (an impulse) in both modes, byte-identical.
#[test]
fn set_and_set_state_are_identical_in_both_modes() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(events_topology("fig2-left-edge-failure")).unwrap()
        + "\n[[event]]\nt = 12.0\naction = \"set\"\nkey = \"node[3].exosystem.omega\"\nvalue = 2.0\n\
           \n[[event]]\nt = 8.0\naction = \"set-state\"\nparticipant = \"node2\"\nstate = \"x1\"\nadd = 1.5\n\
           \n[[event]]\nt = 8.0\naction = \"set\"\nkey = \"node_defaults.controller.gamma\"\nvalue = 3\n";
    let file = dir.path().join("events.toml");
    std::fs::write(&file, text).unwrap();
    let (ip, mp) = (dir.path().join("ip"), dir.path().join("mp"));
    for (out, mode) in [(&ip, Some("--in-process")), (&mp, None)] {
        let mut args = vec![
            "run",
            arg(&file),
            "-q",
            "--steps",
            "2000",
            "--out",
            arg(out),
        ];
        args.extend(mode);
        run_ok(&args);
    }
    assert_same_bytes(&ip.join("trajectory.csv"), &mp.join("trajectory.csv"));
    let rows = lines(&ip);
    // The impulse shows in the row of step 800 (line 81): node2.x1 jumped by about 1.5.
    let header: Vec<&str> = rows[0].split(',').collect();
    let c = header.iter().position(|h| *h == "node2.x1").unwrap();
    let x = |line: usize| -> f64 { rows[line].split(',').nth(c).unwrap().parse().unwrap() };
    assert!((x(81) - x(80) - 1.5).abs() < 0.2, "{} → {}", x(80), x(81));
    let events = read_summary(&ip)["events"].as_array().unwrap().len();
    assert_eq!(events, 3, "the events before the run's end");
}

/// Bad events: a time off the step grid, a state that does not exist, a `set` of an unknown
/// key: exit 2, located in the file.
#[test]
fn bad_events_exit_2_with_their_place() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(crate::util::topology("fig2-left")).unwrap();
    let cases = [
        (
            "[[event]]\nt = 30.005\naction = \"remove-edge\"\nedge = 2\n",
            "event[1].t: an event's t must be a whole number of steps",
        ),
        (
            "[[event]]\nt = 3\naction = \"remove-edge\"\nedge = 9\n",
            "event[1].edge: expected an edge id from 1 to 5",
        ),
        (
            "[[event]]\nt = 3\naction = \"set-state\"\nparticipant = \"node2\"\nstate = \"q\"\nvalue = 1\n",
            "node2 has no state `q`",
        ),
        (
            "[[event]]\nt = 3\naction = \"set\"\nkey = \"node[3].exosystem.omegax\"\nvalue = 1\n",
            "unknown key `omegax`",
        ),
        (
            "[[event]]\nt = 3\naction = \"explode\"\n",
            "event[1].action: expected",
        ),
    ];
    for (k, (event, expected)) in cases.iter().enumerate() {
        let file = dir.path().join(format!("bad{k}.toml"));
        std::fs::write(&file, format!("{base}\n{event}")).unwrap();
        let ran = run(&[
            "run",
            arg(&file),
            "--in-process",
            "-q",
            "--out",
            arg(&dir.path().join("out")),
        ]);
        let err = ran.stderr();
        assert_eq!(ran.code(), Some(2), "{event}: {err}");
        assert!(err.contains(expected), "{event}: {err}");
        assert!(err.contains(&format!("bad{k}.toml:")), "{event}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
