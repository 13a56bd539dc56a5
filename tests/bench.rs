//! `coordinator bench`: it runs (small N), reports what it promises, and the stress mode's
//! checks for lost, duplicated or stale samples do fail when a sample is dropped or repeated.

use std::process::Stdio;

fn bench(args: &[&str], fault: Option<&str>) -> (Option<i32>, String, String) {
    let mut cmd = crate::util::coordinator();
    cmd.arg("bench")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    match fault {
        Some(f) => cmd.env("COSYNC_FAULT", f),
        None => cmd.env_remove("COSYNC_FAULT"),
    };
    let out = cmd.output().expect("run coordinator bench");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bench_reports_every_measure_for_small_cases() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let (code, stdout, stderr) = bench(
        &[
            "--graph",
            "ring,star",
            "--control",
            "static,theorem2",
            "--n",
            "3,4",
            "--steps",
            "30",
            "--repeats",
            "1",
            "--json",
            json.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(code, Some(0), "stdout:\n{stdout}\nstderr:\n{stderr}");
    assert!(stdout.starts_with("machine: "), "{stdout}");
    assert!(stdout.contains("fit: µs per step"), "{stdout}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let cases = doc["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 8, "2 graphs × 2 controls × 2 sizes");
    for c in cases {
        let name = c["name"].as_str().unwrap();
        assert_eq!(c["identical_to_in_process"], true, "{name}");
        for key in [
            "setup_s",
            "multi_steps_per_s",
            "in_process_steps_per_s",
            "stage_p50_us",
            "stage_p99_us",
            "stage_max_us",
            "cpu_s_per_wall_s",
            "multi_over_in_process",
            "stage_over_floor",
            "stage_over_lower_floor",
        ] {
            let v = c[key]
                .as_f64()
                .unwrap_or_else(|| panic!("{name}: {key} missing"));
            assert!(v.is_finite() && v > 0.0, "{name}: {key} = {v}");
        }
        assert!(c["peak_rss_participant_kb"].as_u64().unwrap() > 0, "{name}");
        // PSS shares the pages every participant maps (binary, libc) among them: positive,
        // and below the sum of their RSS.
        let pss = c["pss_total_kb"].as_u64().unwrap();
        assert!(
            pss > 0 && pss < c["peak_rss_total_kb"].as_u64().unwrap(),
            "{name}: pss {pss}"
        );
        // The setup phases of the repeat with the median setup add up to that setup time.
        let phases = &c["setup_phases"];
        let sum: f64 = ["spawn_s", "hello_s", "connect_s", "prime_s"]
            .iter()
            .map(|k| phases[k].as_f64().unwrap_or_else(|| panic!("{name}: {k}")))
            .inspect(|v| assert!(*v >= 0.0, "{name}: {phases}"))
            .sum();
        let setup = c["setup_s"].as_f64().unwrap();
        assert!(
            (sum - setup).abs() < 1e-6,
            "{name}: {phases} vs setup_s {setup}"
        );
        assert!(c["floor"]["rounds_per_s"].as_f64().unwrap() > 0.0, "{name}");
        assert!(
            c["chain_floor"]["rounds_per_s"].as_f64().unwrap() > 0.0,
            "{name}"
        );
        // The ratio against the lower floor is at least the one against the same pattern.
        let (same, lower) = (
            c["stage_over_floor"].as_f64().unwrap(),
            c["stage_over_lower_floor"].as_f64().unwrap(),
        );
        assert!(lower >= same, "{name}: {lower} < {same}");
        let rounds = c["rounds_per_stage"].as_u64().unwrap();
        // Edge controllers have direct feedthrough: two rounds per stage; node coupling one.
        assert_eq!(
            rounds,
            if name.contains("theorem2") { 2 } else { 1 },
            "{name}"
        );
    }
}

#[test]
fn stress_run_matches_the_reference() {
    let (code, stdout, stderr) = bench(&["--stress", "--n", "4", "--steps", "400"], None);
    assert_eq!(code, Some(0), "stdout:\n{stdout}\nstderr:\n{stderr}");
    assert!(
        stdout.contains("compared with the in-process run: identical"),
        "{stdout}"
    );
}

#[test]
fn stress_detects_a_dropped_sample() {
    let (code, stdout, stderr) = bench(
        &["--stress", "--n", "4", "--steps", "50"],
        Some("node2:drop@5"),
    );
    assert_eq!(code, Some(1), "stdout:\n{stdout}\nstderr:\n{stderr}");
    // A reader either finds the sample missing, or (if node2 already published its next
    // stage in the same round) finds the next stage's sample where step 5, stage 1 belongs.
    assert!(
        stderr.contains("no sample from node2 for step 5, stage 1")
            || (stderr.contains("stale or foreign sample from node2")
                && stderr.contains("step 5 stage 1, got")),
        "{stderr}"
    );
}

/// On publish–subscribe a repeated sample waits in the reader's queue, so the reader of the
/// next stage finds it.
#[test]
fn stress_detects_a_repeated_sample() {
    let (code, stdout, stderr) = bench(
        &[
            "--stress",
            "--n",
            "4",
            "--steps",
            "50",
            "--data-plane",
            "pubsub",
        ],
        Some("node3:repeat@7"),
    );
    assert_eq!(code, Some(1), "stdout:\n{stdout}\nstderr:\n{stderr}");
    assert!(
        stderr.contains("stale or foreign sample from node3"),
        "{stderr}"
    );
    assert!(
        stderr.contains("step 7 stage 2"),
        "the reader expected stage 2 and got stage 1 again: {stderr}"
    );
}

/// On the blackboard a repeated publication shifts the writer's entry parity, so one of its
/// readers finds a value of step 7 where another belongs: the reader of step 6's last stage
/// (overwritten by the repeat), of step 7's first (overwritten by the next stage) or of its
/// second (the repeat again), whichever reads at the wrong moment.
#[test]
fn stress_detects_a_repeated_sample_on_the_blackboard() {
    let (code, stdout, stderr) = bench(
        &[
            "--stress",
            "--n",
            "4",
            "--steps",
            "50",
            "--data-plane",
            "blackboard",
        ],
        Some("node3:repeat@7"),
    );
    assert_eq!(code, Some(1), "stdout:\n{stdout}\nstderr:\n{stderr}");
    assert!(
        stderr.contains("stale or foreign sample from node3") && stderr.contains("step 7 stage"),
        "{stderr}"
    );
}
