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
