//! Runs of the four paper scenarios: the multi-process runtime reproduces the in-process
//! reference bit for bit, and the in-process reference shows the paper's claims.

use std::collections::BTreeSet;
use std::path::Path;

use crate::util::{
    arg, assert_pids_gone, assert_same_bytes, column, read_csv, read_summary, run_ok, run_ok_ran,
    summary_f64, summary_pids, summary_u64, topology,
};

/// The paper's step size, as every scenario file sets it.
const H: f64 = 0.01;

/// `max_i |y_i - ȳ|` of one row, computed the way docs/model.md#metrics defines it (nodes in order).
fn sync_error(header: &[String], row: &[f64]) -> f64 {
    let ys: Vec<f64> = (1..)
        .map_while(|i| header.iter().position(|c| *c == format!("node{i}.y")))
        .map(|c| row[c])
        .collect();
    assert!(!ys.is_empty(), "no node<i>.y columns in {header:?}");
    let mut mean = 0.0;
    for &y in &ys {
        mean += y;
    }
    mean /= ys.len() as f64;
    ys.iter().map(|&y| (y - mean).abs()).fold(0.0, f64::max)
}

/// `max_i |x_{i,1} - mean|` of one row.
fn x1_spread(header: &[String], row: &[f64]) -> f64 {
    let xs: Vec<f64> = (1..=4)
        .map(|i| row[column(header, &format!("node{i}.x1"))])
        .collect();
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    xs.iter().map(|&x| (x - mean).abs()).fold(0.0, f64::max)
}

fn assert_header(header: &[String], columns: &[&str]) {
    assert_eq!(
        header.first().map(String::as_str),
        Some("t"),
        "header {header:?}"
    );
    let distinct: BTreeSet<&String> = header.iter().collect();
    assert_eq!(
        distinct.len(),
        header.len(),
        "duplicate column names in {header:?}"
    );
    for c in columns {
        column(header, c);
    }
}

/// Row r is step r * record_every (the last row is the last step), at t = k·h written as a
/// person writes it: the decimal k·h, which reads back to the f64 nearest it — for h = 1/n,
/// `k as f64 / n as f64` (one correctly rounded division) — and is within one ulp of the
/// integrator's `k as f64 * h`.
fn assert_row_times(rows: &[Vec<f64>], steps: u64, record_every: u64, h: f64) {
    let mut ks: Vec<u64> = (0..=steps).step_by(record_every as usize).collect();
    if ks.last() != Some(&steps) {
        ks.push(steps);
    }
    assert_eq!(
        rows.len(),
        ks.len(),
        "{} rows for {steps} steps recorded every {record_every}",
        rows.len()
    );
    for (r, (row, &k)) in rows.iter().zip(&ks).enumerate() {
        let t = k as f64 * h;
        assert!(
            row[0] == t || row[0] == t.next_up() || row[0] == t.next_down(),
            "row {r} (step {k}): t = {:?}, expected {t:?} within one ulp",
            row[0]
        );
        let n = (1.0 / h).round();
        if (1.0 / n) == h {
            let nearest = k as f64 / n;
            assert!(
                row[0].to_bits() == nearest.to_bits(),
                "row {r} (step {k}): t = {:?}, expected the decimal k·h = {nearest:?}",
                row[0]
            );
        }
    }
}

/// Multi-process and in-process runs of one scenario over 5000 steps write the same bytes.
fn multi_process_matches_in_process(name: &str, processes: u64, columns: &[&str]) {
    const STEPS: u64 = 5000;
    let topo = topology(name);
    let mp = tempfile::tempdir().unwrap();
    let ip = tempfile::tempdir().unwrap();
    let steps = STEPS.to_string();
    let ran = run_ok_ran(&[
        "run",
        arg(&topo),
        "--steps",
        &steps,
        "--stage-timeout",
        "60",
        "-q",
        "--out",
        arg(mp.path()),
    ]);
    run_ok(&[
        "run",
        arg(&topo),
        "--in-process",
        "--steps",
        &steps,
        "-q",
        "--out",
        arg(ip.path()),
    ]);

    assert_same_bytes(
        &mp.path().join("trajectory.csv"),
        &ip.path().join("trajectory.csv"),
    );

    let s = read_summary(mp.path());
    let r = read_summary(ip.path());
    assert_eq!(s["mode"], "multi-process", "{s:#}");
    assert_eq!(r["mode"], "in-process", "{r:#}");
    for summary in [&s, &r] {
        assert_eq!(summary["status"], "completed", "{summary:#}");
        assert_eq!(summary_u64(summary, "steps"), STEPS);
        assert_eq!(summary_f64(summary, "h"), H);
        assert_eq!(summary_f64(summary, "t_end"), STEPS as f64 * H);
        assert_eq!(
            summary_u64(summary, "participants"),
            processes,
            "{summary:#}"
        );
    }
    assert_eq!(s["sync_error_final"], r["sync_error_final"]);
    assert_eq!(s["lambda2"], r["lambda2"]);
    assert_eq!(summary_u64(&s, "processes"), processes, "{s:#}");

    let pids = summary_pids(&s);
    assert_eq!(pids.len() as u64, processes, "pids {pids:?}");
    let distinct: BTreeSet<u32> = pids.iter().copied().collect();
    assert_eq!(
        distinct.len(),
        pids.len(),
        "pids are not distinct: {pids:?}"
    );
    assert!(
        !pids.contains(&std::process::id()),
        "pids {pids:?} include the test process"
    );
    assert!(
        !pids.contains(&ran.pid),
        "pids {pids:?} include the coordinator ({})",
        ran.pid
    );
    assert!(!pids.contains(&0), "pids {pids:?}");
    assert_pids_gone(&pids);

    let (header, rows) = read_csv(mp.path());
    assert_header(&header, columns);
    let record_every = summary_u64(&s, "record_every");
    assert_row_times(&rows, STEPS, record_every, H);
    assert_eq!(summary_u64(&s, "records"), rows.len() as u64);
}

#[test]
fn fig2_left_multi_process_matches_in_process() {
    multi_process_matches_in_process(
        "fig2-left",
        8,
        &[
            "node1.x1",
            "node1.x2",
            "node1.y",
            "node1.u",
            "node1.xi1",
            "node1.k",
            "exo4.w2",
        ],
    );
}

#[test]
fn fig2_right_multi_process_matches_in_process() {
    multi_process_matches_in_process(
        "fig2-right",
        13,
        &[
            "node4.y",
            "exo3.w1",
            "exo3.w2",
            "edge2.zeta1",
            "edge2.kappa",
            "edge5.zeta6",
        ],
    );
}

#[test]
fn fig3_left_multi_process_matches_in_process() {
    multi_process_matches_in_process(
        "fig3-left",
        10,
        &["node1.y", "edge1.eta", "edge5.eta", "edge5.v"],
    );
}

#[test]
fn fig3_right_multi_process_matches_in_process() {
    multi_process_matches_in_process(
        "fig3-right",
        14,
        &["node1.xi1", "node4.xi2", "exo4.w2", "edge6.eta", "edge6.v"],
    );
}

/// The paper's claims over the files' full horizon (t_end = 100, h = 0.01), in-process.
fn long_horizon(name: &str, tol: f64, x1_not_synchronized: bool) {
    let out = tempfile::tempdir().unwrap();
    run_ok(&[
        "run",
        arg(&topology(name)),
        "--in-process",
        "-q",
        "--out",
        arg(out.path()),
    ]);
    let s = read_summary(out.path());
    assert_eq!(s["status"], "completed", "{s:#}");
    assert_eq!(s["mode"], "in-process", "{s:#}");
    let h = summary_f64(&s, "h");
    assert_eq!(h, H);
    let steps = summary_u64(&s, "steps");
    assert_eq!(steps, 10_000, "t_end = 100 at h = 0.01");
    assert_eq!(summary_f64(&s, "t_end"), 100.0);
    let record_every = summary_u64(&s, "record_every");
    assert_eq!(record_every, 10);

    let (header, rows) = read_csv(out.path());
    assert_eq!(rows.len() as u64, steps / record_every + 1);
    assert_row_times(&rows, steps, record_every, h);
    for (r, row) in rows.iter().enumerate() {
        assert!(
            row.iter().all(|v| v.is_finite()),
            "row {r} holds a non-finite value: {row:?}"
        );
    }
    assert_eq!(summary_u64(&s, "records"), rows.len() as u64);

    let last = rows.last().unwrap();
    let final_sync = summary_f64(&s, "sync_error_final");
    let recomputed = sync_error(&header, last);
    assert!(
        recomputed.to_bits() == final_sync.to_bits(),
        "summary sync_error_final = {final_sync:?}, the last row gives {recomputed:?}"
    );
    assert!(
        final_sync < tol,
        "{name}: sync error at t = 100 is {final_sync:e}, expected < {tol:e}"
    );
    if x1_not_synchronized {
        // Paper Fig. 2: the outputs synchronize but the first states do not.
        let spread = x1_spread(&header, last);
        assert!(
            spread > 0.5,
            "{name}: x_{{i,1}} spread at t = 100 is only {spread}"
        );
    }
}

#[test]
fn fig2_left_outputs_synchronize_by_t100() {
    long_horizon("fig2-left", 1e-2, true);
}

#[test]
fn fig2_right_outputs_synchronize_by_t100() {
    long_horizon("fig2-right", 0.2, true);
}

#[test]
fn fig3_left_outputs_synchronize_by_t100() {
    long_horizon("fig3-left", 1e-2, false);
}

#[test]
fn fig3_right_outputs_synchronize_by_t100() {
    long_horizon("fig3-right", 1e-2, false);
}

#[test]
fn in_process_default_run_is_deterministic() {
    let dirs: Vec<_> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    for d in &dirs[..2] {
        run_ok(&[
            "run",
            "--in-process",
            "--steps",
            "200",
            "-q",
            "--out",
            arg(d.path()),
        ]);
    }
    let traj = |d: &Path| d.join("trajectory.csv");
    assert_same_bytes(&traj(dirs[0].path()), &traj(dirs[1].path()));
    // The embedded default is topologies/fig2-left.toml.
    run_ok(&[
        "run",
        arg(&topology("fig2-left")),
        "--in-process",
        "--steps",
        "200",
        "-q",
        "--out",
        arg(dirs[2].path()),
    ]);
    assert_same_bytes(&traj(dirs[0].path()), &traj(dirs[2].path()));
    let s = read_summary(dirs[0].path());
    assert_eq!(s["topology"], "fig2-left", "{s:#}");
    assert_eq!(summary_u64(&s, "steps"), 200);
}

#[test]
fn default_scenario_runs_multi_process() {
    let mp = tempfile::tempdir().unwrap();
    let ip = tempfile::tempdir().unwrap();
    let (stdout, _) = run_ok(&[
        "run",
        "--steps",
        "300",
        "--stage-timeout",
        "60",
        "--out",
        arg(mp.path()),
    ]);
    assert!(stdout.contains("fig2-left"), "stdout: {stdout}");
    let s = read_summary(mp.path());
    assert_eq!(s["mode"], "multi-process", "{s:#}");
    assert_eq!(s["status"], "completed", "{s:#}");
    assert_eq!(s["topology"], "fig2-left", "{s:#}");
    assert_eq!(summary_u64(&s, "processes"), 8, "{s:#}");
    assert_eq!(summary_u64(&s, "steps"), 300);
    let pids = summary_pids(&s);
    assert_eq!(pids.len(), 8, "{pids:?}");
    assert_pids_gone(&pids);
    let (header, rows) = read_csv(mp.path());
    assert_header(&header, &["node1.y", "exo1.w1"]);
    assert_row_times(&rows, 300, summary_u64(&s, "record_every"), H);

    run_ok(&[
        "run",
        "--in-process",
        "--steps",
        "300",
        "-q",
        "--out",
        arg(ip.path()),
    ]);
    assert_same_bytes(
        &mp.path().join("trajectory.csv"),
        &ip.path().join("trajectory.csv"),
    );
}

/// The last step is recorded even when record_every does not divide the step count, in both
/// modes alike.
#[test]
fn record_every_not_dividing_steps() {
    let mp = tempfile::tempdir().unwrap();
    let ip = tempfile::tempdir().unwrap();
    let common = ["--steps", "205", "--record-every", "7", "-q"];
    let topo = topology("fig3-right");
    let mut a = vec![
        "run",
        arg(&topo),
        "--stage-timeout",
        "60",
        "--out",
        arg(mp.path()),
    ];
    a.extend(common);
    run_ok(&a);
    let mut b = vec!["run", arg(&topo), "--in-process", "--out", arg(ip.path())];
    b.extend(common);
    run_ok(&b);
    assert_same_bytes(
        &mp.path().join("trajectory.csv"),
        &ip.path().join("trajectory.csv"),
    );
    let (_, rows) = read_csv(ip.path());
    // Steps 0, 7, ..., 203 and 205.
    assert_row_times(&rows, 205, 7, H);
    assert_eq!(rows.len(), 31);
    for dir in [mp.path(), ip.path()] {
        let s = read_summary(dir);
        assert_eq!(summary_u64(&s, "record_every"), 7);
        assert_eq!(summary_u64(&s, "records"), 31, "{s:#}");
        assert_eq!(summary_f64(&s, "t_end"), 205.0 * H);
    }
}
