//! Reproducing the paper: the claims of docs/scenarios.md (the figures, Cors. 1–2, the baselines)
//! as measured numbers, the Lyapunov function of docs/model.md#lyapunov-functions never increasing, the figures of
//! `coordinator plot`, and every scenario once more multi-process at a short horizon.
//!
//! Long horizons run in-process (the multi-process runtime computes the same bytes, which the
//! short multi-process runs below and `runs.rs` check), with records only as dense as each
//! claim needs.

use std::path::{Path, PathBuf};

use crate::util::{
    arg, assert_same_bytes, column, read_csv, read_summary, run_ok, summary_f64, topology,
};

/// The paper's step size, as every scenario file sets it.
const H: f64 = 0.01;

/// The topology file of scenario `name` in `topologies/`. A missing file is a failure, never
/// a skip: renaming or deleting a scenario makes every claim that names it fail (see
/// `scenario_lookup_fails_when_a_file_is_renamed`).
pub(crate) fn scenario(name: &str) -> PathBuf {
    scenario_in(&topology(name).with_file_name(""), name)
}

/// [`scenario`] in another directory (the test of the lookup uses a copy of `topologies/`).
fn scenario_in(dir: &Path, name: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    assert!(
        path.is_file(),
        "scenario file {} does not exist, so its claim cannot be checked",
        path.display()
    );
    path
}

/// Every scenario this file's claims name.
const SCENARIOS: [&str; 11] = [
    "fig2-left",
    "fig2-right",
    "fig3-left",
    "fig3-right",
    "cor1",
    "cor2",
    "baseline-static",
    "baseline-adaptive",
    "baseline-static-undisturbed",
    "chua-network",
    "lure-example",
];

#[test]
fn every_scenario_the_suite_names_exists() {
    for name in SCENARIOS {
        let path = scenario(name);
        assert!(
            std::fs::metadata(&path).unwrap().len() > 0,
            "{} is empty",
            path.display()
        );
    }
}

/// The lookup on a copy of `topologies/` in which `fig2-left.toml` is renamed: it panics, so
/// every claim of Fig. 2 left would fail rather than pass unchecked.
#[test]
fn scenario_lookup_fails_when_a_file_is_renamed() {
    let copy = tempfile::tempdir().unwrap();
    let source = topology("fig2-left").with_file_name("");
    for entry in std::fs::read_dir(&source).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            std::fs::copy(&path, copy.path().join(path.file_name().unwrap())).unwrap();
        }
    }
    // Before the rename the lookup finds it; after it, the lookup panics naming the file.
    assert_eq!(
        scenario_in(copy.path(), "fig2-left"),
        copy.path().join("fig2-left.toml")
    );
    std::fs::rename(
        copy.path().join("fig2-left.toml"),
        copy.path().join("fig2-left-renamed.toml"),
    )
    .unwrap();
    let failed = std::panic::catch_unwind(|| scenario_in(copy.path(), "fig2-left"))
        .expect_err("the lookup of a renamed scenario must panic");
    let message = failed.downcast_ref::<String>().cloned().unwrap_or_default();
    assert!(
        message.contains("fig2-left.toml") && message.contains("does not exist"),
        "{message}"
    );
}

/// Runs `topology` in-process up to `t_end` (with h = 0.01), recording every `record_every`
/// steps, into `out`; returns the summary.
fn run_in_process(topology: &Path, t_end: f64, record_every: u64, out: &Path) -> serde_json::Value {
    let steps = ((t_end / H).round() as u64).to_string();
    let every = record_every.to_string();
    run_ok(&[
        "run",
        arg(topology),
        "--in-process",
        "--steps",
        &steps,
        "--record-every",
        &every,
        "-q",
        "--out",
        arg(out),
    ]);
    let s = read_summary(out);
    assert_eq!(s["status"], "completed", "{s:#}");
    s
}

/// `settles_below_<tol>` must be a time ≤ `by`, and the final sync error below `tol`.
fn assert_settles(s: &serde_json::Value, tol: &str, by: f64) {
    let key = format!("settles_below_{tol}");
    let t = s[&key].as_f64().unwrap_or_else(|| {
        panic!(
            "{}: the sync error never stays below {tol} (sync_error_final = {}):\n{s:#}",
            s["topology"], s["sync_error_final"]
        )
    });
    assert!(
        t <= by,
        "{}: the sync error stays below {tol} only from t = {t}, not by t = {by}:\n{s:#}",
        s["topology"]
    );
    let limit: f64 = tol.parse().expect("tolerance");
    let last = summary_f64(s, "sync_error_final");
    assert!(last < limit, "{}: final sync error {last}", s["topology"]);
}

/// A claim "sync error < tol by t = by", run in-process to `by`.
fn claim_settles(name: &str, tol: &str, by: f64) -> serde_json::Value {
    let topo = scenario(name);
    let out = tempfile::tempdir().unwrap();
    // Records every 1 s: enough to see that the error stays down.
    let s = run_in_process(&topo, by, 100, out.path());
    assert_settles(&s, tol, by);
    s
}

fn x1_spread(s: &serde_json::Value) -> f64 {
    summary_f64(s, "x1_spread_final")
}

#[test]
fn fig2_left_outputs_synchronize_but_states_do_not() {
    let s = claim_settles("fig2-left", "1e-6", 250.0);
    assert!(x1_spread(&s) > 0.1, "x_{{i,1}} synchronized too:\n{s:#}");
    let gains = s["gains_final"].as_object().expect("gains_final");
    assert_eq!(gains.len(), 4, "{s:#}");
    assert!(gains.values().all(|k| k.as_f64().is_some_and(|k| k > 0.0)));
    assert_eq!(s["lyapunov"]["kind"], "theorem1", "{s:#}");
}

#[test]
fn fig2_right_outputs_synchronize_but_states_do_not() {
    let s = claim_settles("fig2-right", "1e-3", 400.0);
    assert!(x1_spread(&s) > 0.1, "x_{{i,1}} synchronized too:\n{s:#}");
    assert_eq!(s["lyapunov"]["kind"], "theorem2", "{s:#}");
    assert_eq!(s["gains_final"].as_object().map(|g| g.len()), Some(5));
}

#[test]
fn fig3_left_dynamic_edges_synchronize() {
    claim_settles("fig3-left", "1e-6", 120.0);
}

#[test]
fn fig3_right_dynamic_edges_with_internal_models_synchronize() {
    claim_settles("fig3-right", "1e-6", 250.0);
}

#[test]
fn cor1_adaptive_dynamic_edges_synchronize() {
    claim_settles("cor1", "1e-6", 150.0);
}

#[test]
fn cor2_adaptive_dynamic_edges_with_internal_models_synchronize() {
    claim_settles("cor2", "1e-6", 250.0);
}

#[test]
fn static_coupling_without_disturbances_synchronizes() {
    // λ2 = 0.4 < σ = 1: the strong coupling condition fails, yet static coupling synchronizes
    // the undisturbed oscillators (the condition is sufficient, not necessary).
    claim_settles("baseline-static-undisturbed", "1e-6", 300.0);
}

/// With disturbances and no internal model, the outputs never synchronize: on every 10 s
/// window of [50, 300] the largest recorded sync error exceeds 0.05.
fn never_synchronizes(name: &str) {
    let topo = scenario(name);
    let out = tempfile::tempdir().unwrap();
    // Records every 0.5 s.
    run_in_process(&topo, 300.0, 50, out.path());
    let (header, rows) = read_csv(out.path());
    let ys: Vec<usize> = (1..=4)
        .map(|i| column(&header, &format!("node{i}.y")))
        .collect();
    let sync = |row: &[f64]| {
        let mean = ys.iter().map(|&c| row[c]).sum::<f64>() / ys.len() as f64;
        ys.iter()
            .map(|&c| (row[c] - mean).abs())
            .fold(0.0, f64::max)
    };
    for w in 0..25 {
        let (a, b) = (50.0 + 10.0 * w as f64, 60.0 + 10.0 * w as f64);
        let in_window: Vec<f64> = rows
            .iter()
            .filter(|r| r[0] >= a - 1e-9 && r[0] <= b + 1e-9)
            .map(|r| sync(r))
            .collect();
        assert!(
            in_window.len() >= 10,
            "{name}: only {} records in [{a}, {b}]",
            in_window.len()
        );
        let max = in_window.iter().copied().fold(0.0, f64::max);
        assert!(
            max > 0.05,
            "{name}: the sync error stays below 0.05 on [{a}, {b}] (max {max})"
        );
    }
}

#[test]
fn static_coupling_with_disturbances_never_synchronizes() {
    never_synchronizes("baseline-static");
}

#[test]
fn adaptive_gain_without_internal_model_never_synchronizes() {
    never_synchronizes("baseline-adaptive");
}

/// A copy of a scenario file with `h` and `t_end` replaced, in `dir`.
pub(crate) fn with_step(name: &str, h: f64, t_end: f64, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(scenario(name)).unwrap();
    let mut replaced = (false, false);
    let lines: Vec<String> = text
        .lines()
        .map(|line| {
            let key = line.split('=').next().unwrap_or("").trim();
            if key == "h" && !replaced.0 {
                replaced.0 = true;
                format!("h = {h:?}")
            } else if key == "t_end" && !replaced.1 {
                replaced.1 = true;
                format!("t_end = {t_end:?}")
            } else {
                line.to_string()
            }
        })
        .collect();
    assert!(
        replaced.0 && replaced.1,
        "{name}.toml has no `h =` or `t_end =` line"
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    path
}

/// `lyapunov.csv` as (t, V) pairs.
fn read_lyapunov(dir: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(dir.join("lyapunov.csv")).expect("lyapunov.csv");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,V"));
    lines
        .map(|l| {
            let (t, v) = l.split_once(',').expect("two fields");
            (t.parse().unwrap(), v.parse().unwrap())
        })
        .collect()
}

/// With h = 1e-3 over 20 s, V (or W) never grows by more than 1e-8 between records.
fn lyapunov_never_increases(name: &str, kind: &str) {
    let dir = tempfile::tempdir().unwrap();
    let topo = with_step(name, 0.001, 20.0, dir.path());
    let out = dir.path().join("out");
    run_ok(&[
        "run",
        arg(&topo),
        "--in-process",
        "--record-every",
        "10",
        "-q",
        "--out",
        arg(&out),
    ]);
    let s = read_summary(&out);
    assert_eq!(s["status"], "completed", "{s:#}");
    let l = &s["lyapunov"];
    assert_eq!(l["kind"], kind, "{s:#}");
    let v = read_lyapunov(&out);
    assert_eq!(v.len(), 2001, "records of V");
    for w in v.windows(2) {
        let (a, b) = (w[0], w[1]);
        assert!(
            b.1 - a.1 <= 1e-8,
            "{name}: V grows from {} at t = {} to {} at t = {} (+{:e})",
            a.1,
            a.0,
            b.1,
            b.0,
            b.1 - a.1
        );
    }
    let max_increase = summary_f64(l, "max_increase");
    assert!(max_increase <= 1e-8, "{s:#}");
    assert_eq!(summary_f64(l, "initial"), v[0].1);
    assert_eq!(summary_f64(l, "final"), v[v.len() - 1].1);
    assert!(v[v.len() - 1].1 < v[0].1, "V did not decrease at all");
    let sigma = summary_f64(l, "sigma");
    assert_eq!(sigma, 1.0, "Van der Pol with ν = 1");
    let k_star = summary_f64(l, "k_star");
    let lambda2 = summary_f64(&s, "lambda2");
    assert!((k_star - 2.0 * sigma / lambda2).abs() < 1e-12, "{s:#}");
}

#[test]
fn fig2_left_lyapunov_function_never_increases() {
    lyapunov_never_increases("fig2-left", "theorem1");
}

#[test]
fn fig2_right_lyapunov_function_never_increases() {
    lyapunov_never_increases("fig2-right", "theorem2");
}

/// `coordinator plot DIR` writes exactly `expected` figures, each a PNG > 1 KB and an SVG.
fn assert_plots(dir: &Path, expected: &[&str], absent: &[&str]) {
    let (stdout, _) = run_ok(&["plot", arg(dir)]);
    assert!(stdout.contains("figures"), "{stdout}");
    let plots = dir.join("plots");
    for stem in expected {
        let png = plots.join(format!("{stem}.png"));
        let bytes = std::fs::read(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
        assert!(
            bytes.len() > 1024,
            "{}: {} bytes",
            png.display(),
            bytes.len()
        );
        assert_eq!(
            &bytes[..8],
            b"\x89PNG\r\n\x1a\n",
            "{} is no PNG",
            png.display()
        );
        let svg = plots.join(format!("{stem}.svg"));
        let text =
            std::fs::read_to_string(&svg).unwrap_or_else(|e| panic!("{}: {e}", svg.display()));
        assert!(text.contains("<svg"), "{} holds no <svg", svg.display());
        assert!(
            text.contains("t [s]"),
            "{} has no time axis label",
            svg.display()
        );
    }
    for stem in absent {
        assert!(
            !plots.join(format!("{stem}.png")).exists(),
            "{stem}.png drawn for a run without it"
        );
    }
}

#[test]
fn plots_of_node_controllers_show_gains_and_lyapunov_function() {
    let out = tempfile::tempdir().unwrap();
    run_in_process(&scenario("fig2-left"), 20.0, 25, out.path());
    assert_plots(
        out.path(),
        &["x1", "y", "gains", "sync_error", "lyapunov"],
        &["eta"],
    );
}

#[test]
fn plots_of_dynamic_edges_show_eta() {
    let out = tempfile::tempdir().unwrap();
    run_in_process(&scenario("fig3-left"), 20.0, 25, out.path());
    assert_plots(
        out.path(),
        &["x1", "y", "eta", "sync_error"],
        &["gains", "lyapunov"],
    );
}

#[test]
fn plot_without_a_run_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let ran = crate::util::run(&["plot", arg(dir.path())]);
    assert_eq!(ran.code(), Some(2), "{}", ran.stderr());
    assert!(ran.stderr().contains("trajectory.csv"), "{}", ran.stderr());
}

/// Every scenario multi-process for 300 steps: the same bytes as in-process, and the same
/// metrics (Lyapunov function included).
#[test]
fn every_scenario_runs_multi_process() {
    // Every scenario but the two heavy ones (chua-network, lure-example), which other tests
    // run multi-process.
    let names = &SCENARIOS[..9];
    assert_eq!(names.last(), Some(&"baseline-static-undisturbed"));
    for &name in names {
        let topo = scenario(name);
        let mp = tempfile::tempdir().unwrap();
        let ip = tempfile::tempdir().unwrap();
        for (dir, extra) in [(&mp, None), (&ip, Some("--in-process"))] {
            let mut args = vec!["run", arg(&topo), "--steps", "300", "-q", "--out"];
            args.push(arg(dir.path()));
            args.extend(extra);
            run_ok(&args);
        }
        assert_same_bytes(
            &mp.path().join("trajectory.csv"),
            &ip.path().join("trajectory.csv"),
        );
        let (s, r) = (read_summary(mp.path()), read_summary(ip.path()));
        assert_eq!(s["mode"], "multi-process", "{name}: {s:#}");
        assert_eq!(s["status"], "completed", "{name}: {s:#}");
        for key in [
            "sync_error_final",
            "x1_spread_final",
            "gains_final",
            "lyapunov",
        ] {
            assert_eq!(s[key], r[key], "{name}: {key}");
        }
        if !s["lyapunov"].is_null() {
            assert_same_bytes(
                &mp.path().join("lyapunov.csv"),
                &ip.path().join("lyapunov.csv"),
            );
        }
    }
}
