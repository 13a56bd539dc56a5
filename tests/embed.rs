//! The runner's API from another program: `embed-example` (examples/embed-example) runs a
//! topology through `cosync_runner::run` and leaves what `coordinator run` leaves.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Command, Stdio};

use crate::util::{arg, examples, read_summary, run_ok, topology};

/// Every file under `dir`, by its path relative to `dir`.
fn files(dir: &Path) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                todo.push(p.clone());
            }
            found.insert(p.strip_prefix(dir).unwrap().display().to_string());
        }
    }
    found
}

#[test]
fn embed_example_writes_the_files_and_trajectory_bytes_of_coordinator_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (by_cli, by_api) = (tmp.path().join("cli"), tmp.path().join("api"));
    let fig2 = topology("fig2-left");
    // 300 steps of the paper's Fig. 2 left scenario, multi-process both times.
    let shorter = "simulation.t_end=3";
    run_ok(&[
        "run",
        arg(&fig2),
        "-q",
        "--out",
        arg(&by_cli),
        "--set",
        shorter,
    ]);
    let ran = Command::new(&examples().embed_example)
        .args([arg(&fig2), arg(&by_api), shorter])
        .env_remove("COSYNC_BIN_DIR")
        .stdin(Stdio::null())
        .output()
        .expect("run embed-example");
    assert!(
        ran.status.success(),
        "embed-example failed ({}):\n{}",
        ran.status,
        String::from_utf8_lossy(&ran.stderr)
    );
    assert_eq!(files(&by_cli), files(&by_api));
    let trajectory = |dir: &Path| std::fs::read(dir.join("trajectory.csv")).unwrap();
    let (cli, api) = (trajectory(&by_cli), trajectory(&by_api));
    assert!(
        cli == api,
        "trajectory.csv differs between coordinator run and the API"
    );
    assert_eq!(read_summary(&by_api)["status"], "completed");
    assert_eq!(read_summary(&by_api)["mode"], "multi-process");
    let rows = cli.iter().filter(|&&b| b == b'\n').count();
    assert!(rows > 10, "{rows} lines");
}
