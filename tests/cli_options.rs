//! Options of `coordinator run` a user varies a run with: `-q`, `--seed`, `--set`, `--help`,
//! and the human-readable `t` column.

use crate::util::{arg, read_summary, run, topology};

/// `-q` prints nothing but errors: no check warnings (baseline-static fails strong coupling,
/// so `run` would warn), no summary line, in both modes.
#[test]
fn quiet_prints_nothing_on_success() {
    let dir = tempfile::tempdir().unwrap();
    for (k, mode) in [&[][..], &["--in-process"][..]].iter().enumerate() {
        let out = dir.path().join(format!("out{k}"));
        let file = topology("baseline-static");
        let mut args = vec!["run", arg(&file), "--steps", "20", "-q", "--out", arg(&out)];
        args.extend(mode.iter());
        let ran = run(&args);
        assert_eq!(ran.code(), Some(0), "{}", ran.stderr());
        assert_eq!(ran.stdout(), "", "{args:?}");
        assert_eq!(ran.stderr(), "", "{args:?}");
        assert_eq!(read_summary(&out)["status"], "completed");
        // Without -q the same run warns and prints its summary line.
        let loud: Vec<&str> = args.iter().copied().filter(|a| *a != "-q").collect();
        let ran = run(&loud);
        assert!(ran.stderr().contains("warning: "), "{}", ran.stderr());
        assert!(
            ran.stdout().contains("baseline-static ("),
            "{}",
            ran.stdout()
        );
    }
    // Errors still come through.
    let ran = run(&["run", "does-not-exist.toml", "-q"]);
    assert_eq!(ran.code(), Some(2));
    assert!(ran.stderr().starts_with("error: "), "{}", ran.stderr());
}

/// `t` in trajectory.csv reads as a person writes it (`50.3`, not `50.300000000000004`, which
/// is `5030.0 * 0.01` in f64), in both modes, byte for byte the same.
#[test]
fn trajectory_times_read_as_written() {
    let dir = tempfile::tempdir().unwrap();
    let file = topology("fig2-left");
    let mut texts = Vec::new();
    for (k, mode) in [&[][..], &["--in-process"][..]].iter().enumerate() {
        let out = dir.path().join(format!("out{k}"));
        let mut args = vec![
            "run",
            arg(&file),
            "--steps",
            "5031",
            "-q",
            "--out",
            arg(&out),
        ];
        args.extend(mode.iter());
        let ran = run(&args);
        assert_eq!(ran.code(), Some(0), "{}", ran.stderr());
        texts.push(std::fs::read_to_string(out.join("trajectory.csv")).unwrap());
    }
    assert_eq!(texts[0], texts[1], "multi-process and in-process differ");
    let times: Vec<&str> = texts[0]
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(
        times.len(),
        5031 / 10 + 2,
        "records every 10 steps and the last"
    );
    assert!(times.contains(&"50.3"), "{:?}", &times[500..506]);
    assert_eq!(times[0], "0");
    assert_eq!(*times.last().unwrap(), "50.31");
    for (r, t) in times.iter().enumerate().take(times.len() - 1) {
        // Step 10 r: the decimal 10 r / 100, written without a spurious tail.
        let k = 10 * r as u64;
        let expected = format!("{}.{:02}", k / 100, k % 100);
        let expected = expected.trim_end_matches('0').trim_end_matches('.');
        assert_eq!(*t, expected, "row {r}");
    }
}

/// `--seed N` replaces the topology's seed (other initial states), `--set` any key; both are
/// validated like the file and recorded in the summary.
#[test]
fn seed_and_set_override_the_topology() {
    let dir = tempfile::tempdir().unwrap();
    let file = topology("fig2-left");
    let first_row = |out: &std::path::Path| {
        let text = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
        text.lines().nth(1).unwrap().to_string()
    };
    let base = dir.path().join("base");
    let ran = run(&[
        "run",
        arg(&file),
        "--in-process",
        "--steps",
        "4",
        "-q",
        "--out",
        arg(&base),
    ]);
    assert_eq!(ran.code(), Some(0), "{}", ran.stderr());
    let seeded = dir.path().join("seeded");
    let ran = run(&[
        "run",
        arg(&file),
        "--in-process",
        "--steps",
        "4",
        "-q",
        "--out",
        arg(&seeded),
        "--seed",
        "12345",
        "--set",
        "simulation.h=0.005",
        "--set",
        "node_defaults.controller.gamma=2",
    ]);
    assert_eq!(ran.code(), Some(0), "{}", ran.stderr());
    let s = read_summary(&seeded);
    assert_eq!(s["seed"], 12345, "{s}");
    assert_eq!(s["h"], 0.005, "{s}");
    assert_ne!(
        first_row(&base),
        first_row(&seeded),
        "a new seed draws other initial states"
    );
    // The same seed through --set gives the same bytes.
    let set = dir.path().join("set");
    let ran = run(&[
        "run",
        arg(&file),
        "--in-process",
        "--steps",
        "4",
        "-q",
        "--out",
        arg(&set),
        "--set",
        "simulation.seed=12345",
        "--set",
        "simulation.h=0.005",
        "--set",
        "node_defaults.controller.gamma=2",
    ]);
    assert_eq!(ran.code(), Some(0), "{}", ran.stderr());
    assert_eq!(
        std::fs::read(seeded.join("trajectory.csv")).unwrap(),
        std::fs::read(set.join("trajectory.csv")).unwrap()
    );
    // Bad paths and values: exit 2, naming the path; nothing written.
    let bad = dir.path().join("bad");
    for (set, needle) in [
        (
            "node[9].plant.nu=1",
            "--set node[9].plant.nu=1: the topology has no `node[9]`",
        ),
        (
            "simulation.h=-1",
            "simulation.h: expected a finite number > 0, found -1 (from --set simulation.h=-1)",
        ),
        ("simulation", "expected key.path=value"),
    ] {
        let ran = run(&[
            "run",
            arg(&file),
            "--in-process",
            "-q",
            "--out",
            arg(&bad),
            "--set",
            set,
        ]);
        assert_eq!(ran.code(), Some(2), "{set}: {}", ran.stderr());
        assert!(ran.stderr().contains(needle), "{set}: {}", ran.stderr());
        assert!(!bad.exists(), "{set}");
    }
}

/// `run --help` lists the exit codes.
#[test]
fn run_help_lists_exit_codes() {
    let ran = run(&["run", "--help"]);
    assert_eq!(ran.code(), Some(0));
    let out = ran.stdout();
    for code in ["0 ", "1 ", "2 ", "130 "] {
        assert!(
            out.lines().any(|l| l.trim_start().starts_with(code)),
            "{code}: {out}"
        );
    }
    assert!(
        out.contains("--set <KEY.PATH=VALUE>") && out.contains("--seed <N>"),
        "{out}"
    );
}
