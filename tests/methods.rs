//! `[simulation] method`: every fixed-step method other than the default runs the same bytes
//! multi-process as in process, computes with an SDK plant exactly what it computes with the
//! built-in plant of the same equations (both modes), passes `check-agent`, and resumes only
//! from a checkpoint of its own method. (Each method's order of convergence:
//! shared/core/tests/convergence.rs; the tableaux: shared/core/src/method.rs.)

use std::path::Path;

use crate::agents::{built_in_vdp, g1_topology};
use crate::util::{arg, assert_same_bytes, examples, run, run_ok, topology};

/// The methods besides the default `rk4`, with their stages per step.
const OTHERS: [(&str, u64); 3] = [("euler", 1), ("heun", 2), ("rk3", 3)];

fn trajectory(dir: &Path) -> Vec<u8> {
    std::fs::read(dir.join("trajectory.csv")).expect("trajectory.csv")
}

#[test]
fn every_method_runs_multi_process_as_in_process() {
    let d = tempfile::tempdir().unwrap();
    let left = topology("fig2-left");
    let go = |method: &str, mode: &[&str], out: &Path| {
        let set = format!("simulation.method={method}");
        let mut args = vec!["run", arg(&left), "-q", "--steps", "200", "--set", &set];
        args.extend_from_slice(mode);
        args.extend(["--out", arg(out)]);
        run_ok(&args);
    };
    let rk4 = d.path().join("rk4");
    go("rk4", &["--in-process"], &rk4);
    for (method, _) in OTHERS {
        let (mp, ip) = (d.path().join(method), d.path().join(format!("{method}-ip")));
        go(method, &[], &mp);
        go(method, &["--in-process"], &ip);
        assert_same_bytes(&mp.join("trajectory.csv"), &ip.join("trajectory.csv"));
        assert_ne!(
            trajectory(&mp),
            trajectory(&rk4),
            "{method} computed rk4's numbers"
        );
    }
}

#[test]
fn an_sdk_plant_runs_every_method_as_the_built_in_plant() {
    let exe = examples().vdp_plant.display().to_string();
    let custom = |_: usize, x0: &str| {
        format!(r#"{{ model = "custom", command = {exe:?}, params = {{ nu = 1.0 }}, x0 = {x0} }}"#)
    };
    let control = r#"{ mode = "full", gamma = 1.0 }"#;
    let d = tempfile::tempdir().unwrap();
    let (tb, tc) = (d.path().join("b.toml"), d.path().join("c.toml"));
    std::fs::write(&tb, g1_topology(built_in_vdp, "", control)).unwrap();
    std::fs::write(&tc, g1_topology(custom, "", control)).unwrap();
    for (method, _) in OTHERS {
        let set = format!("simulation.method={method}");
        let out = |name: &str| d.path().join(format!("{method}-{name}"));
        let runs = [
            (&tb, out("built-in"), false),
            (&tc, out("sdk"), false),
            (&tc, out("sdk-in-process"), true),
        ];
        for (t, o, in_process) in &runs {
            let mut args = vec!["run", arg(t), "-q", "--steps", "300", "--set", &set];
            if *in_process {
                args.push("--in-process");
            }
            args.extend(["--out", arg(o)]);
            run_ok(&args);
        }
        let built_in = runs[0].1.join("trajectory.csv");
        assert_same_bytes(&built_in, &runs[1].1.join("trajectory.csv"));
        assert_same_bytes(&built_in, &runs[2].1.join("trajectory.csv"));
    }
}

#[test]
fn check_agent_passes_an_sdk_agent_with_every_method() {
    let exe = examples().vdp_plant.display().to_string();
    for (method, stages) in OTHERS {
        let ran = run(&[
            "check-agent",
            "--timeout",
            "2",
            "--method",
            method,
            "--",
            &exe,
        ]);
        let out = format!("{}{}", ran.stdout(), ran.stderr());
        assert_eq!(ran.code(), Some(0), "{method}:\n{out}");
        let evaluations = format!(
            "ok    stages: {} stage evaluations over 3 steps answered",
            3 * stages + 1
        );
        for line in [
            evaluations.as_str(),
            "ok    determinism: a second identical run gave the same numbers bit for bit",
            "pass: the agent follows protocol 1",
        ] {
            assert!(out.contains(line), "{method}: no {line:?} in\n{out}");
        }
    }
    let ran = run(&["check-agent", "--method", "rk45", "--", &exe]);
    assert_eq!(ran.code(), Some(2), "{}", ran.stderr());
    assert!(
        ran.stderr().contains("unknown method `rk45`"),
        "{}",
        ran.stderr()
    );
}

/// A checkpoint names the method of its run: the same run resumes byte-identically, the
/// same topology with another method is refused as another run.
#[test]
fn a_checkpoint_resumes_only_a_run_of_its_method() {
    let d = tempfile::tempdir().unwrap();
    let left = topology("fig2-left");
    let heun = "simulation.method=heun";
    let (full, resumed) = (d.path().join("full"), d.path().join("resumed"));
    run_ok(&[
        "run",
        arg(&left),
        "--in-process",
        "-q",
        "--steps",
        "100",
        "--set",
        heun,
        "--checkpoint-every",
        "50",
        "--out",
        arg(&full),
    ]);
    let checkpoint = full.join("checkpoint-50.bin");
    run_ok(&[
        "run",
        arg(&left),
        "-q",
        "--steps",
        "100",
        "--set",
        heun,
        "--resume",
        arg(&checkpoint),
        "--out",
        arg(&resumed),
    ]);
    let rows = |dir: &Path| {
        let all = trajectory(dir);
        let nl = all.iter().position(|&b| b == b'\n').expect("a header");
        all[nl + 1..].to_vec()
    };
    assert!(
        rows(&full).ends_with(&rows(&resumed)),
        "the resumed rows are not the end of the full run"
    );
    let ran = run(&[
        "run",
        arg(&left),
        "--in-process",
        "-q",
        "--steps",
        "100",
        "--resume",
        arg(&checkpoint),
        "--out",
        arg(&d.path().join("rk4")),
    ]);
    assert_eq!(ran.code(), Some(2), "{}", ran.stderr());
    assert!(
        ran.stderr().contains("the checkpoint is of another run"),
        "{}",
        ran.stderr()
    );
}
