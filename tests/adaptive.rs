//! The adaptive methods `bs32` and `dopri5` (docs/methods.md): runs that reject steps give
//! the same bytes multi-process as in-process, an SDK plant computes exactly what the
//! built-in plant of the same equations computes (a Python plant too), a tight `dopri5` agrees
//! with a tight RK4, and what adaptive runs cannot do yet is refused with exit code 2.

use std::path::Path;

use crate::agents::{built_in_vdp, g1_topology};
use crate::util::{arg, assert_same_bytes, examples, read_summary, run, run_ok, topology};

const ADAPTIVE: [&str; 2] = ["bs32", "dopri5"];

/// fig2-left to t = 2 with a first step of 0.1 and tight tolerances: the first steps are
/// too large and are rejected.
pub(crate) fn tight(method: &str) -> Vec<String> {
    [
        "--steps",
        "20",
        "--set",
        "simulation.h=0.1",
        "--set",
        "simulation.record_every=1",
        "--set",
        &format!("simulation.method={method}"),
        "--set",
        "simulation.rtol=1e-8",
        "--set",
        "simulation.atol=1e-8",
    ]
    .map(String::from)
    .to_vec()
}

fn go(t: &Path, out: &Path, extra: &[String], in_process: bool) {
    let mut args: Vec<&str> = vec!["run", arg(t), "-q", "--out", arg(out)];
    args.extend(extra.iter().map(String::as_str));
    if in_process {
        args.push("--in-process");
    }
    run_ok(&args);
}

#[test]
fn adaptive_runs_with_rejected_steps_give_the_same_bytes_in_both_modes() {
    let d = tempfile::tempdir().unwrap();
    let left = topology("fig2-left");
    for method in ADAPTIVE {
        let (mp, ip) = (d.path().join(method), d.path().join(format!("{method}-ip")));
        go(&left, &mp, &tight(method), false);
        go(&left, &ip, &tight(method), true);
        assert_same_bytes(&mp.join("trajectory.csv"), &ip.join("trajectory.csv"));
        let (s, si) = (read_summary(&mp), read_summary(&ip));
        let steps = &s["adaptive"];
        assert_eq!(steps, &si["adaptive"], "{method}");
        assert!(
            steps["rejected_steps"].as_u64().unwrap() > 0,
            "{method}: {s}"
        );
        assert!(
            steps["accepted_steps"].as_u64().unwrap() >= 20,
            "{method}: {s}"
        );
        let (small, large) = (steps["h_smallest"].as_f64(), steps["h_largest"].as_f64());
        assert!(small.unwrap() <= large.unwrap(), "{method}: {s}");
        assert!(
            large.unwrap() <= 0.1,
            "{method}: a step passed a row's time: {s}"
        );
        // Rows stay on the grid of the fixed-step methods: t = 0, 0.1, …, 2.
        let text = std::fs::read_to_string(mp.join("trajectory.csv")).unwrap();
        let times: Vec<&str> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap())
            .collect();
        assert_eq!(times.len(), 21, "{method}");
        assert_eq!(
            (times[0], times[1], times[20]),
            ("0", "0.1", "2"),
            "{method}"
        );
        // steps.csv: every attempt in both modes alike, its rows agreeing with the counters,
        // each accepted step starting where the previous accepted one ended.
        assert_same_bytes(&mp.join("steps.csv"), &ip.join("steps.csv"));
        let log = std::fs::read_to_string(mp.join("steps.csv")).unwrap();
        let mut lines = log.lines();
        assert_eq!(lines.next(), Some("t,h,error,accepted"), "{method}");
        let attempts: Vec<(f64, f64, f64, bool)> = lines
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                let num = |i: usize| f[i].parse::<f64>().unwrap();
                (num(0), num(1), num(2), f[3] == "1")
            })
            .collect();
        let accepted: Vec<_> = attempts.iter().filter(|a| a.3).collect();
        assert_eq!(
            (
                accepted.len() as u64,
                (attempts.len() - accepted.len()) as u64
            ),
            (
                steps["accepted_steps"].as_u64().unwrap(),
                steps["rejected_steps"].as_u64().unwrap()
            ),
            "{method}"
        );
        assert!(
            attempts.iter().all(|a| a.3 == (a.2 <= 1.0)),
            "{method}: accepted exactly when the error norm is at most 1"
        );
        for pair in accepted.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            assert!(
                (a.0 + a.1 - b.0).abs() < 1e-12,
                "{method}: {a:?} then {b:?}"
            );
        }
        let end = accepted.last().map(|a| a.0 + a.1).unwrap();
        assert!(
            (end - 2.0).abs() < 1e-12,
            "{method}: the steps end at {end}"
        );
        // `plot` draws h(t) and the error norms from it.
        let (stdout, _) = run_ok(&["plot", arg(&mp)]);
        assert!(stdout.contains("step_size"), "{method}: {stdout}");
        let svg = std::fs::read_to_string(mp.join("plots/step_size.svg")).unwrap();
        assert!(
            svg.contains(&format!(
                "{} accepted, {} rejected",
                accepted.len(),
                attempts.len() - accepted.len()
            )),
            "{method}: step_size.svg has not the counts"
        );
    }
    // A fixed-step run writes none, and `plot` says why it draws no h(t).
    let fixed = d.path().join("rk4");
    go(&left, &fixed, &["--steps".into(), "20".into()], false);
    assert!(!fixed.join("steps.csv").exists());
    let (stdout, _) = run_ok(&["plot", arg(&fixed)]);
    assert!(
        stdout.contains("step_size.png: a fixed-step method"),
        "{stdout}"
    );
}

/// Every recorded column at the rows both runs write.
fn rows(dir: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn a_tight_dopri5_agrees_with_rk4_at_a_tiny_step() {
    let d = tempfile::tempdir().unwrap();
    let left = topology("fig2-left");
    let (rk4, dp) = (d.path().join("rk4"), d.path().join("dopri5"));
    let reference = ["--steps", "50000", "--set", "simulation.h=0.0001"];
    let mut args: Vec<String> = reference.map(String::from).to_vec();
    args.extend(["--set", "simulation.record_every=1000"].map(String::from));
    go(&left, &rk4, &args, true);
    let tol = [
        "--steps",
        "500",
        "--set",
        "simulation.method=dopri5",
        "--set",
        "simulation.rtol=1e-10",
        "--set",
        "simulation.atol=1e-10",
    ];
    go(&left, &dp, &tol.map(String::from), true);
    let (a, b) = (rows(&rk4), rows(&dp));
    assert_eq!(a.len(), 51);
    assert_eq!(a.len(), b.len());
    let mut worst = 0.0f64;
    for (ra, rb) in a.iter().zip(&b) {
        assert_eq!(ra[0], rb[0], "the same row times");
        for (x, y) in ra.iter().zip(rb).skip(1) {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(worst < 1e-8, "dopri5 is {worst} off RK4 at h = 1e-4");
    assert!(worst > 0.0, "two methods, two computations");
}

#[test]
fn an_sdk_plant_runs_the_adaptive_methods_as_the_built_in_plant() {
    let exe = examples().vdp_plant.display().to_string();
    let custom = |_: usize, x0: &str| {
        format!(r#"{{ model = "custom", command = {exe:?}, params = {{ nu = 1.0 }}, x0 = {x0} }}"#)
    };
    let control = r#"{ mode = "full", gamma = 1.0 }"#;
    let d = tempfile::tempdir().unwrap();
    let (tb, tc) = (d.path().join("b.toml"), d.path().join("c.toml"));
    std::fs::write(&tb, g1_topology(built_in_vdp, "", control)).unwrap();
    std::fs::write(&tc, g1_topology(custom, "", control)).unwrap();
    for method in ADAPTIVE {
        let set = [
            "--steps",
            "300",
            "--set",
            &format!("simulation.method={method}"),
            "--set",
            "simulation.rtol=1e-7",
        ]
        .map(String::from);
        let out = |name: &str| d.path().join(format!("{method}-{name}"));
        let (b, c, ci) = (out("built-in"), out("sdk"), out("sdk-in-process"));
        go(&tb, &b, &set, false);
        go(&tc, &c, &set, false);
        go(&tc, &ci, &set, true);
        assert_same_bytes(&b.join("trajectory.csv"), &c.join("trajectory.csv"));
        assert_same_bytes(&b.join("trajectory.csv"), &ci.join("trajectory.csv"));
        let steps = &read_summary(&b)["adaptive"];
        assert!(steps["accepted_steps"].as_u64().unwrap() > 0, "{method}");
        assert_eq!(steps, &read_summary(&c)["adaptive"], "{method}");
        // In-process, the SDK plant's executable runs the network: the same counters and
        // attempts as the multi-process run.
        assert_eq!(steps, &read_summary(&ci)["adaptive"], "{method}");
        assert_same_bytes(&c.join("steps.csv"), &ci.join("steps.csv"));
    }
}

#[test]
fn a_tolerance_of_a_fixed_step_method_is_refused_with_exit_code_2() {
    let d = tempfile::tempdir().unwrap();
    let left = topology("fig2-left");
    let out = d.path().join("x");
    // A tolerance of a fixed-step method is a mistake in the topology, located.
    let ran = run(&[
        "run",
        arg(&left),
        "-q",
        "--in-process",
        "--out",
        arg(&out),
        "--set",
        "simulation.rtol=1e-6",
    ]);
    assert_eq!(ran.code(), Some(2), "{}", ran.stderr());
    assert!(
        ran.stderr().contains("simulation.rtol") && ran.stderr().contains("adaptive"),
        "{}",
        ran.stderr()
    );
}

/// The Python package speaks protocol 1: it refuses an adaptive run's configuration itself,
/// and the run ends with exit code 2 and its reason.
/// A Python plant runs on the Rust participant loop, so it runs the adaptive methods too, with
/// the bytes of the Rust SDK plant of the same equations, multi-process and in-process.
#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_a_python_plant_runs_the_adaptive_methods_as_the_rust_sdk_plant() {
    crate::agents::python();
    let d = tempfile::tempdir().unwrap();
    let py = crate::agents::python_dir().join("topology.toml");
    let rs = crate::agents::rust_topology(d.path());
    for method in ADAPTIVE {
        let set = [
            "--steps",
            "300",
            "--set",
            &format!("simulation.method={method}"),
            "--set",
            "simulation.rtol=1e-7",
        ]
        .map(String::from);
        let out = |name: &str| d.path().join(format!("{method}-{name}"));
        let (r, p, pi) = (out("rust"), out("python"), out("python-in-process"));
        go(&rs, &r, &set, false);
        go(&py, &p, &set, false);
        go(&py, &pi, &set, true);
        assert_same_bytes(&r.join("trajectory.csv"), &p.join("trajectory.csv"));
        assert_same_bytes(&r.join("trajectory.csv"), &pi.join("trajectory.csv"));
        let steps = &read_summary(&r)["adaptive"];
        assert!(steps["accepted_steps"].as_u64().unwrap() > 0, "{method}");
        assert_eq!(steps, &read_summary(&p)["adaptive"], "{method}");
    }
}
