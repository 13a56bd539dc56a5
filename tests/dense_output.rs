//! Rows between an adaptive method's step ends (docs/methods.md, "Rows on the grid, from the
//! continuous extension"): row evaluations in lock step give the in-process bytes, the rows
//! agree with a tight reference to the method's tolerance, `dense_output = false` lands on
//! every row, and `record_dt` is `record_every · h`.

use std::path::Path;

use crate::util::{arg, assert_same_bytes, read_csv, read_summary, run, run_ok, topology};

fn go(t: &Path, out: &Path, extra: &[&str], in_process: bool) {
    let mut args: Vec<&str> = vec!["run", arg(t), "-q", "--out", arg(out)];
    args.extend(extra);
    if in_process {
        args.push("--in-process");
    }
    run_ok(&args);
}

/// fig2-left for `steps` grid steps with rows every 0.01 (every grid step), denser than the
/// steps an adaptive method takes at rtol = atol = `tol`.
fn dense(method: &str, steps: &str, tol: &str) -> Vec<String> {
    [
        "--steps",
        steps,
        "--set",
        "simulation.record_every=1",
        "--set",
        &format!("simulation.method={method}"),
        "--set",
        &format!("simulation.rtol={tol}"),
        "--set",
        &format!("simulation.atol={tol}"),
    ]
    .map(String::from)
    .to_vec()
}

/// The accepted steps' end times of a run, from its steps.csv.
fn step_ends(dir: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join("steps.csv")).unwrap();
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[3] == "1").then(|| f[0].parse::<f64>().unwrap() + f[1].parse::<f64>().unwrap())
        })
        .collect()
}

#[test]
fn rows_inside_steps_are_interpolated_in_lock_step_and_agree_with_a_tight_reference() {
    let d = tempfile::tempdir().unwrap();
    let p = |s: &str| d.path().join(s);
    let left = topology("fig2-left");
    // RK4 at h = 1e-4, every 100th step recorded: the same rows, 1e-13 off the solution.
    go(
        &left,
        &p("ref"),
        &[
            "--steps",
            "30000",
            "--set",
            "simulation.h=0.0001",
            "--set",
            "simulation.record_every=100",
        ],
        true,
    );
    let (_, reference) = read_csv(&p("ref"));
    for (method, tol, tolerance) in [("dopri5", "1e-7", 1e-5), ("bs32", "1e-5", 1e-2)] {
        let args = dense(method, "300", tol);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (mp, ip) = (p(method), p(&format!("{method}-ip")));
        go(&left, &mp, &args, false);
        go(&left, &ip, &args, true);
        for f in ["trajectory.csv", "steps.csv"] {
            assert_same_bytes(&mp.join(f), &ip.join(f));
        }
        assert_eq!(
            read_summary(&mp)["adaptive"],
            read_summary(&ip)["adaptive"],
            "{method}"
        );
        // Most rows lie strictly inside a step: those are row evaluations.
        let (_, rows) = read_csv(&mp);
        assert_eq!(rows.len(), 301, "{method}: a row every 0.01 to t = 3");
        let ends = step_ends(&mp);
        let inside = (rows.iter())
            .filter(|r| r[0] > 0.0 && !ends.iter().any(|&e| (e - r[0]).abs() <= 1e-12))
            .count();
        assert!(
            inside > 200 && ends.len() < 150,
            "{method}: {inside} of 300 rows inside {} steps",
            ends.len()
        );
        // Every value of every row is the solution's to within the tolerance's scale.
        let mut worst: f64 = 0.0;
        for (row, want) in rows.iter().zip(&reference) {
            assert_eq!(row[0], want[0], "{method}: the same rows");
            for (a, b) in row[1..].iter().zip(&want[1..]) {
                worst = worst.max((a - b).abs());
            }
        }
        eprintln!(
            "{method}: {inside} of 300 rows inside {} steps, {worst:e} off",
            ends.len()
        );
        assert!(
            worst < tolerance && worst > 0.0,
            "{method}: rows {worst:e} off the reference"
        );
    }
}

#[test]
fn without_dense_output_every_row_is_the_end_of_an_accepted_step() {
    let d = tempfile::tempdir().unwrap();
    let left = topology("fig2-left");
    // Rows every 0.05 to t = 2, looser tolerances: the steps want to be longer than a row.
    let mut args = dense("dopri5", "200", "1e-5");
    args.extend(["--set", "simulation.record_every=5"].map(String::from));
    let with: Vec<&str> = args.iter().map(String::as_str).collect();
    let dense_out = d.path().join("dense");
    go(&left, &dense_out, &with, true);
    args.extend(["--set", "simulation.dense_output=false"].map(String::from));
    let without: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = d.path().join("landing");
    go(&left, &out, &without, true);
    let is_end = |ends: &[f64], t: f64| ends.iter().any(|e| (e - t).abs() <= 1e-12);
    let (_, rows) = read_csv(&out);
    assert_eq!(rows.len(), 41);
    let ends = step_ends(&out);
    for r in rows.iter().skip(1) {
        assert!(
            is_end(&ends, r[0]),
            "row t = {} is no step's end: {ends:?}",
            r[0]
        );
    }
    // The default, dense output, takes fewer steps over the same rows, passing some.
    let dense_ends = step_ends(&dense_out);
    assert!(dense_ends.len() < ends.len(), "{dense_ends:?} {ends:?}");
    let (_, dense_rows) = read_csv(&dense_out);
    assert!(dense_rows.iter().any(|r| !is_end(&dense_ends, r[0])));
}

#[test]
fn record_dt_is_record_every_times_h_and_bad_rows_settings_exit_2() {
    let d = tempfile::tempdir().unwrap();
    // fig2-left without its `record_every = 10`.
    let text = std::fs::read_to_string(topology("fig2-left")).unwrap();
    let left = d.path().join("fig2-left.toml");
    std::fs::write(&left, text.replace("record_every = 10\n", "")).unwrap();
    for method in ["rk4", "dopri5"] {
        let (a, b) = (
            d.path().join(format!("{method}-dt")),
            d.path().join(format!("{method}-every")),
        );
        let m = format!("simulation.method={method}");
        go(
            &left,
            &a,
            &[
                "--steps",
                "100",
                "--set",
                &m,
                "--set",
                "simulation.record_dt=0.05",
            ],
            true,
        );
        go(
            &left,
            &b,
            &[
                "--steps",
                "100",
                "--set",
                &m,
                "--set",
                "simulation.record_every=5",
            ],
            true,
        );
        assert_same_bytes(&a.join("trajectory.csv"), &b.join("trajectory.csv"));
        assert_eq!(
            read_csv(&a).1.len(),
            21,
            "{method}: rows every 0.05 to t = 1"
        );
    }
    // Both, saying the same interval: the run of either.
    let both = d.path().join("both");
    go(
        &left,
        &both,
        &[
            "--steps",
            "100",
            "--set",
            "simulation.record_dt=0.05",
            "--set",
            "simulation.record_every=5",
        ],
        true,
    );
    assert_same_bytes(
        &both.join("trajectory.csv"),
        &d.path().join("rk4-every").join("trajectory.csv"),
    );
    let out = d.path().join("bad");
    for (set, field, says) in [
        (
            vec!["simulation.record_dt=0.015"],
            "simulation.record_dt",
            "expected a multiple of h = 0.01",
        ),
        (
            vec!["simulation.record_dt=0.1", "simulation.record_every=5"],
            "simulation.record_dt",
            "is 10 steps of h = 0.01, but record_every = 5",
        ),
        (
            vec!["simulation.dense_output=false"],
            "simulation.dense_output",
            "`rk4` records at its own steps",
        ),
    ] {
        let mut args = vec!["run", arg(&left), "-q", "--out", arg(&out)];
        for s in &set {
            args.extend(["--set", s]);
        }
        let ran = run(&args);
        assert_eq!(ran.code(), Some(2), "{set:?}: {}", ran.stderr());
        let err = ran.stderr();
        assert!(err.contains(field) && err.contains(says), "{set:?}: {err}");
    }
}
