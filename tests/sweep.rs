//! `coordinator sweep`: the cartesian product of values, each case exactly a single run (byte
//! for byte), sweep.csv with a row per case (failed ones with their error), reruns that keep
//! finished cases.

use crate::util::{arg, assert_same_bytes, run, run_ok, topology};

/// γ × 5 seeds of Fig. 2 left, in-process with --jobs 2: each case's trajectory is the single
/// run's; a rerun runs nothing again.
#[test]
fn a_gamma_by_seed_sweep_is_ten_single_runs() {
    let d = tempfile::tempdir().unwrap();
    let file = topology("fig2-left");
    let out = d.path().join("sweep");
    let (stdout, _) = run_ok(&[
        "sweep",
        arg(&file),
        "--set",
        "node_defaults.controller.gamma=0.5,2",
        "--seeds",
        "1..5",
        "--jobs",
        "2",
        "--in-process",
        "-q",
        "--out",
        arg(&out),
    ]);
    assert!(
        stdout.contains("10 cases: 10 completed (0 already done), 0 failed"),
        "{stdout}"
    );
    for gamma in ["0.5", "2"] {
        for seed in 1..=5 {
            let single = d.path().join(format!("single-{gamma}-{seed}"));
            run_ok(&[
                "run",
                arg(&file),
                "--in-process",
                "-q",
                "--seed",
                &seed.to_string(),
                "--set",
                &format!("node_defaults.controller.gamma={gamma}"),
                "--out",
                arg(&single),
            ]);
            assert_same_bytes(
                &single.join("trajectory.csv"),
                &out.join(format!("gamma={gamma},seed={seed}"))
                    .join("trajectory.csv"),
            );
        }
    }
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 11, "{csv}");
    assert!(
        lines[0].starts_with(
            "case,node_defaults.controller.gamma,seed,status,wall_s,sync_error_at_10,"
        ),
        "{}",
        lines[0]
    );
    assert!(
        lines[0].contains("sync_error_final")
            && lines[0].contains("lyapunov_max_increase")
            && lines[0].contains("gain_final.node1.k"),
        "{}",
        lines[0]
    );
    assert!(
        lines[1].starts_with("\"gamma=0.5,seed=1\",0.5,1,completed,"),
        "{}",
        lines[1]
    );
    let before = std::fs::metadata(out.join("gamma=2,seed=5/trajectory.csv"))
        .unwrap()
        .modified()
        .unwrap();
    let (again, _) = run_ok(&[
        "sweep",
        arg(&file),
        "--set",
        "node_defaults.controller.gamma=0.5,2",
        "--seeds",
        "1..5",
        "--jobs",
        "2",
        "--in-process",
        "-q",
        "--out",
        arg(&out),
    ]);
    assert!(again.contains("(10 already done)"), "{again}");
    let after = std::fs::metadata(out.join("gamma=2,seed=5/trajectory.csv"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(before, after, "a finished case was run again");
    assert_eq!(
        std::fs::read_to_string(out.join("sweep.csv"))
            .unwrap()
            .lines()
            .count(),
        11
    );
    // `plot` on the sweep: each metric against γ, never against the seed; the seeds are
    // replicates (a band between their quartiles, a point each), and a case that never
    // settled is marked and counted, not dropped.
    let (plotted, _) = run_ok(&["plot", arg(&out)]);
    assert!(plotted.contains("sweep figures"), "{plotted}");
    let plots: Vec<String> = std::fs::read_dir(out.join("plots"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!plots.iter().any(|p| p.contains("-vs-seed")), "{plots:?}");
    for stem in [
        "sync_error_final-vs-node_defaults_controller_gamma",
        "lyapunov_max_increase-vs-node_defaults_controller_gamma",
        "gain_final_node1_k-vs-node_defaults_controller_gamma",
    ] {
        let svg = std::fs::read_to_string(out.join(format!("plots/{stem}.svg")))
            .unwrap_or_else(|e| panic!("{stem}.svg: {e}\n{plotted}"));
        assert_eq!(
            svg.matches("<circle").count(),
            10 + 1,
            "{stem}.svg: a point per case"
        );
        assert!(svg.contains("over 5 seeds") && svg.contains("25–75 % of the seeds"));
        assert!(
            svg.contains("<polygon"),
            "{stem}.svg: no interquartile band"
        );
    }
    // In 100 s of fig2-left no case gets below 10⁻⁶: each is counted at its γ.
    let never = std::fs::read_to_string(
        out.join("plots/settles_below_1e-6-vs-node_defaults_controller_gamma.svg"),
    )
    .unwrap_or_else(|e| panic!("settles_below_1e-6: {e}\n{plotted}"));
    let texts = crate::plots::svg_texts(&never);
    assert!(
        texts.join(" ").contains("10 never settled"),
        "settles_below_1e-6.svg: {texts:?}"
    );
    assert_eq!(
        texts.iter().filter(|t| *t == "5/5").count(),
        2,
        "settles_below_1e-6.svg: {texts:?}"
    );
}

/// A case that fails while running is a row with its error; a case that is not valid stops
/// the sweep before anything runs (exit 2, nothing created).
#[test]
fn failed_cases_are_rows_and_invalid_cases_stop_before_any_run() {
    let d = tempfile::tempdir().unwrap();
    let file = topology("fig2-left");
    let out = d.path().join("sweep");
    run_ok(&[
        "sweep",
        arg(&file),
        "--set",
        "node_defaults.controller.gamma=1,1e300",
        "--steps",
        "200",
        "--in-process",
        "-q",
        "--out",
        arg(&out),
    ]);
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let failed = csv
        .lines()
        .find(|l| l.starts_with("gamma=1e300"))
        .expect(&csv);
    assert!(
        failed.contains(",failed,") && failed.contains("is inf at step 0"),
        "{failed}"
    );
    assert!(
        csv.lines().any(|l| l.starts_with("gamma=1,1,completed,")),
        "{csv}"
    );
    let bad = d.path().join("bad");
    let ran = run(&[
        "sweep",
        arg(&file),
        "--set",
        "node_defaults.controller.gamma=1,-1",
        "--in-process",
        "--out",
        arg(&bad),
    ]);
    assert_eq!(ran.code(), Some(2), "{}", ran.stderr());
    assert!(
        ran.stderr().contains("case gamma=-1:") && ran.stderr().contains("fig2-left.toml:"),
        "{}",
        ran.stderr()
    );
    assert!(!bad.exists(), "a sweep that was refused created its folder");
}
