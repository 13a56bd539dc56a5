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
