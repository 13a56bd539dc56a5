//! `coordinator check`: the real binary on the shipped topologies. Exit code 0 when every
//! hypothesis of the covering result holds, 1 when one fails, 2 for bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// `coordinator check FILE`: (exit code, stdout, stderr).
fn check(file: &Path) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_coordinator"))
        .arg("check")
        .arg(file)
        .env_remove("COSYNC_LOG")
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|e| panic!("cannot start the coordinator: {e}"));
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn topologies() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("topologies")
}

#[test]
fn check_baseline_static_fails_strong_coupling() {
    let (code, out, err) = check(&topologies().join("baseline-static.toml"));
    assert_eq!(code, Some(1), "stdout:\n{out}\nstderr:\n{err}");
    assert!(
        out.lines()
            .any(|l| l.contains("λ2 = 0.398860 < σ = 1") && l.contains("fails")),
        "{out}"
    );
    assert!(out.contains("internal model missing"), "{out}");
    assert!(
        out.contains("not established: 2 hypotheses do not hold"),
        "{out}"
    );
}

/// The whole report, as a reader sees it: every verdict reads correctly on its own (a fact
/// that is not met but not needed never says "fails" next to "all hypotheses hold"; "no
/// result applies" is not "does not apply").
#[test]
fn check_report_snapshots() {
    for name in [
        "fig2-right",
        "baseline-static",
        "baseline-no-control",
        "fig3-left",
    ] {
        let (code, out, err) = check(&topologies().join(format!("{name}.toml")));
        assert!(matches!(code, Some(0 | 1)), "{name}: {code:?}\n{err}");
        insta::assert_snapshot!(format!("check_{name}"), out);
    }
}

/// The shipped custom-plant example: four identical custom plants (one without `x0`) with
/// `sigma = 1.0` are one plant with σ = 1, and Theorem 1 holds.
#[test]
fn check_custom_plant_example_holds() {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/custom-plant/topology.toml");
    let (code, out, err) = check(&example);
    assert_eq!(code, Some(0), "stdout:\n{out}\nstderr:\n{err}");
    assert!(
        out.lines()
            .any(|l| l.starts_with("  nodes 1–4: custom agent")
                && l.contains("σ = 1 (the topology's `sigma`")),
        "{out}"
    );
    assert!(
        out.contains("result: Theorem 1 (eq. (ContrAtNode)): all hypotheses hold"),
        "{out}"
    );
    assert!(!out.contains("plants differ"), "{out}");
}

#[test]
fn check_fig2_left_theorem1_holds() {
    let (code, out, err) = check(&topologies().join("fig2-left.toml"));
    assert_eq!(code, Some(0), "stdout:\n{out}\nstderr:\n{err}");
    assert!(
        out.lines()
            .any(|l| l.starts_with("result: Theorem 1") && l.contains("all hypotheses hold")),
        "{out}"
    );
    assert!(out.contains("λ2 = 0.398860"), "{out}");
    assert!(out.contains("H = (B⁺ ⊗ I)R (5×6"), "{out}");
    assert!(!out.contains("fails:"), "{out}");
}

#[test]
fn check_every_shipped_topology_parses() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(topologies())
        .expect("topologies/")
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 14, "{files:?}");
    for f in &files {
        let (code, out, err) = check(f);
        assert!(
            matches!(code, Some(0 | 1)),
            "{}: exit {code:?}\nstdout:\n{out}\nstderr:\n{err}",
            f.display()
        );
        assert!(out.contains("\nresult: "), "{}:\n{out}", f.display());
    }
}

#[test]
fn check_bad_input_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = check(&dir.path().join("missing.toml"));
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("cannot read"), "{err}");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[simulation]\nh = -1\n").unwrap();
    let (code, out, err) = check(&bad);
    assert_eq!(code, Some(2), "{err}");
    assert!(out.is_empty() && err.contains("bad.toml"), "{out}\n{err}");
}
