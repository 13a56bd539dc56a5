//! Numbers in machine-readable results read as a person writes them: every float of
//! summary.json and sweep.csv is the shortest decimal of its f64, and every time on the step
//! grid is written as trajectory.csv writes its `t` (`55.8`, not `55.800000000000004`).
//! `util::read_summary` makes the same checks on every summary the suite reads.

use crate::util::{
    arg, assert_numbers_are_shortest, coordinator, read_summary, run_ok, summary_f64, summary_u64,
    topology,
};
use std::process::Stdio;

/// The `t` column of trajectory.csv, as text.
fn csv_times(dir: &std::path::Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().to_string())
        .collect()
}

/// The literal text of a top-level key of summary.json.
fn literal(dir: &std::path::Path, key: &str) -> String {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let at = text
        .find(&format!("\"{key}\": "))
        .unwrap_or_else(|| panic!("no {key} in\n{text}"));
    let rest = &text[at + key.len() + 4..];
    rest[..rest.find([',', '\n']).unwrap()].to_string()
}

#[test]
fn summary_times_are_trajectory_times_and_steps_per_s_is_the_loop_rate() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("in");
    run_ok(&[
        "run",
        arg(&topology("fig2-left")),
        "--in-process",
        "-q",
        "--out",
        arg(&out),
    ]);
    let s = read_summary(&out);
    let times = csv_times(&out);
    // Fig. 2 left settles below 1e-3 at a record: the summary holds that record's `t`
    // exactly as the CSV writes it.
    let t = literal(&out, "settles_below_1e-3");
    assert!(
        times.contains(&t),
        "settles_below_1e-3 = {t} is no `t` of trajectory.csv"
    );
    assert_eq!(literal(&out, "t_end"), "100.0");
    // In process there is no setup: the loop rate is steps over wall time.
    let steps = summary_u64(&s, "steps_completed") as f64;
    assert_eq!(
        summary_f64(&s, "steps_per_s"),
        steps / summary_f64(&s, "wall_s")
    );

    let out = d.path().join("multi");
    run_ok(&[
        "run",
        arg(&topology("fig2-left")),
        "--steps",
        "300",
        "-q",
        "--out",
        arg(&out),
    ]);
    let s = read_summary(&out);
    let loop_s = summary_f64(&s, "wall_s") - summary_f64(&s, "setup_s");
    assert!(loop_s > 0.0, "{s}");
    assert_eq!(summary_f64(&s, "steps_per_s"), 300.0 / loop_s);
}

#[test]
fn a_failed_runs_time_is_a_grid_time() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    // The f64 product 139.0 * 0.01 is not 1.39.
    assert_ne!(format!("{}", 139.0 * 0.01), "1.39");
    let ran = coordinator()
        .env("COSYNC_FAULT", "node2:panic@139")
        .args(["run", "--steps", "200", "-q", "--out", arg(&out)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert_eq!(
        ran.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&ran.stderr)
    );
    // The panic at step 139's first stage ends the run in step 138's last stage, at
    // t = 139 h.
    let s = read_summary(&out);
    assert_eq!(s["failed_at"]["stage"], 4, "{s}");
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(text.contains("\"t\": 1.39\n"), "{text}");
    assert!(text.contains("(t = 1.39)"), "the message's t: {text}");
}

#[test]
fn sweep_csv_numbers_are_shortest_and_times_on_the_grid() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("sweep");
    run_ok(&[
        "sweep",
        arg(&topology("fig2-left")),
        "--set",
        "node_defaults.controller.gamma=1,2",
        "--in-process",
        "-q",
        "--out",
        arg(&out),
    ]);
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert_numbers_are_shortest(&csv, "sweep.csv");
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "settles_below_1e-3")
        .expect("a settling-time column");
    for (row, line) in csv.lines().skip(1).enumerate() {
        let t = line.split(',').nth(col).unwrap();
        let case = line.split(',').next().unwrap();
        let times = csv_times(&out.join(case));
        let t_f64: f64 = t.parse().unwrap();
        assert!(
            times.iter().any(|x| x.parse::<f64>().unwrap() == t_f64),
            "row {row}: settles_below_1e-3 = {t} is no `t` of {case}/trajectory.csv"
        );
        // The case's own summary passes the checks too.
        read_summary(&out.join(case));
    }
}
