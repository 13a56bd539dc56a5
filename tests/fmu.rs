//! FMU plants (docs/fmi.md): the test FMUs built by scripts/build-test-fmus.sh,
//! Fig. 2 left with FMU plants bit for bit the built-in run in both modes, and every bad
//! input of the issue. Compiled with the cargo feature `fmi` (tests/tests.rs).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::util::{run, run_ok};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// target/fmus/, built once per test binary by the script (so a clean clone works).
pub(crate) fn fmus() -> &'static Path {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(|| {
        let out = repo().join("target/fmus");
        let status = std::process::Command::new("bash")
            .arg(repo().join("scripts/build-test-fmus.sh"))
            .arg(&out)
            .status()
            .expect("running scripts/build-test-fmus.sh");
        assert!(
            status.success(),
            "scripts/build-test-fmus.sh failed: {status}"
        );
        out
    })
}

/// A one-node open-loop topology with the FMU plant keys `plant` (inside the braces).
fn one_node(dir: &Path, name: &str, plant: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let text = format!(
        "[simulation]\nh = 0.01\nt_end = 1.0\n[graph]\nnodes = 1\nedges = []\n[[node]]\nid = 1\nplant = {{ model = \"fmu\", {plant} }}\n"
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn fmu(name: &str) -> String {
    fmus().join(name).display().to_string()
}

#[test]
fn fmu_fig2_left_is_the_built_in_run_bit_for_bit_in_both_modes() {
    fmus();
    let tmp = tempfile::tempdir().unwrap();
    let out = |m: &str| tmp.path().join(m).display().to_string();
    let steps = "3000";
    run_ok(&[
        "run",
        "topologies/fig2-left.toml",
        "--in-process",
        "--steps",
        steps,
        "--out",
        &out("builtin"),
        "-q",
    ]);
    let example = repo()
        .join("examples/fmu/fig2-left.toml")
        .display()
        .to_string();
    run_ok(&[
        "run",
        &example,
        "--in-process",
        "--steps",
        steps,
        "--out",
        &out("in"),
        "-q",
    ]);
    run_ok(&[
        "run",
        &example,
        "--steps",
        steps,
        "--out",
        &out("multi"),
        "-q",
    ]);
    let read = |m: &str| std::fs::read(tmp.path().join(m).join("trajectory.csv")).unwrap();
    let builtin = read("builtin");
    assert!(builtin.len() > 10_000);
    assert!(
        read("in") == builtin,
        "FMU in-process run differs from built-in fig2-left"
    );
    assert!(
        read("multi") == builtin,
        "FMU multi-process run differs from built-in fig2-left"
    );
}

#[test]
fn fmu_with_u_plus_d_on_one_input_agrees_with_the_built_in_plant() {
    // Without `disturbance`, the FMU's input receives u + d: the sum is rounded once more
    // than in the built-in expression, so the run agrees to rounding, not bit for bit.
    fmus();
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join("examples/fmu/fig2-left.toml"))
        .unwrap()
        .replace("disturbance = \"d\", ", "")
        .replace("../../target/fmus/", &format!("{}/", fmus().display()));
    let topo = tmp.path().join("sum.toml");
    std::fs::write(&topo, text).unwrap();
    let out = |m: &str| tmp.path().join(m);
    let steps = "1000";
    run_ok(&[
        "run",
        "topologies/fig2-left.toml",
        "--in-process",
        "--steps",
        steps,
        "--out",
        &out("b").display().to_string(),
        "-q",
    ]);
    run_ok(&[
        "run",
        &topo.display().to_string(),
        "--in-process",
        "--steps",
        steps,
        "--out",
        &out("s").display().to_string(),
        "-q",
    ]);
    let (hb, rb) = crate::util::read_csv(&out("b"));
    let (hs, rs) = crate::util::read_csv(&out("s"));
    assert_eq!(hb, hs);
    let mut worst: f64 = 0.0;
    for (a, b) in rb.iter().zip(&rs) {
        for (x, y) in a.iter().zip(b) {
            worst = worst.max((x - y).abs());
        }
    }
    // Measured: 8.9e-16 over these 1000 steps, 5.6e-15 over the whole 100 s (docs/fmi.md).
    assert!(worst < 1e-12, "largest difference {worst:e}");
}

#[test]
fn fmu_bad_inputs_exit_2_naming_the_problem() {
    fmus();
    let tmp = tempfile::tempdir().unwrap();
    let vdp2 = fmu("vdp2.fmu");
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "missing",
            format!(
                "path = \"{}\", input = \"u\", output = \"y\"",
                fmu("nope.fmu")
            ),
            "nope.fmu: No such file",
        ),
        (
            "not-a-zip",
            format!(
                "path = \"{}\", input = \"u\", output = \"y\"",
                fmu("not-a-zip.fmu")
            ),
            "is not an FMU: not a zip archive",
        ),
        (
            "no-md",
            format!(
                "path = \"{}\", input = \"u\", output = \"y\"",
                fmu("no-model-description.fmu")
            ),
            "it has no modelDescription.xml",
        ),
        (
            "fmi1",
            format!(
                "path = \"{}\", input = \"u\", output = \"y\"",
                fmu("fmi1.fmu")
            ),
            "FMI version \"1.0\" is not supported",
        ),
        (
            "scheduled",
            format!(
                "path = \"{}\", input = \"u\", output = \"y\"",
                fmu("scheduled.fmu")
            ),
            "FMU kind ScheduledExecution is not supported",
        ),
        (
            "no-binary",
            format!(
                "path = \"{}\", input = \"u\", output = \"y\"",
                fmu("no-binary.fmu")
            ),
            "no binary for this platform: expected binaries/linux64/vdp2.so",
        ),
        (
            "no-input",
            format!("path = \"{vdp2}\", input = \"w\", output = \"y\""),
            "`input = \"w\"`: the FMU has no variable `w` (its input variables: u, d)",
        ),
        (
            "no-output",
            format!("path = \"{vdp2}\", input = \"u\", output = \"z\""),
            "`output = \"z\"`: the FMU has no variable `z`",
        ),
        (
            "causality",
            format!("path = \"{vdp2}\", input = \"y\", output = \"y\""),
            "variable `y` has causality \"output\", expected \"input\"",
        ),
        (
            "out-causality",
            format!("path = \"{vdp2}\", input = \"u\", output = \"x2\""),
            "variable `x2` has causality \"local\", expected \"output\"",
        ),
        (
            "parameter",
            format!(
                "path = \"{vdp2}\", input = \"u\", output = \"y\", parameters = {{ nu = 1.0 }}"
            ),
            "`parameters.nu = \"nu\"`: the FMU has no variable `nu`",
        ),
        (
            "x0",
            format!("path = \"{vdp2}\", input = \"u\", output = \"y\", x0 = [1.0, 2.0, 3.0]"),
            "node[1].plant.x0: expected 2 numbers",
        ),
        (
            "events-key",
            format!("path = \"{vdp2}\", input = \"u\", output = \"y\", events = \"handle\""),
            "node[1].plant.events: expected \"ignore\"",
        ),
        (
            "no-path",
            "input = \"u\", output = \"y\"".to_string(),
            "node[1].plant.path: missing `path`",
        ),
    ];
    for (name, plant, expected) in cases {
        let topo = one_node(tmp.path(), name, &plant);
        for mode in [&[][..], &["--in-process"][..]] {
            let mut args = vec![
                "run".to_string(),
                topo.display().to_string(),
                "-q".into(),
                "--out".into(),
            ];
            args.push(tmp.path().join(format!("out-{name}")).display().to_string());
            args.extend(mode.iter().map(|s| s.to_string()));
            let ran = run(&args);
            let err = ran.stderr();
            assert_eq!(
                ran.code(),
                Some(2),
                "{name} {mode:?}: expected exit 2, stderr:\n{err}"
            );
            assert!(
                err.contains(expected),
                "{name} {mode:?}: expected `{expected}` in:\n{err}"
            );
            assert!(!err.contains("panicked"), "{name}: {err}");
        }
    }
    // `events = "ignore"` runs the FMU that declares an event indicator.
    let topo = one_node(
        tmp.path(),
        "ignored",
        &format!(
            "path = \"{}\", input = \"u\", output = \"y\", events = \"ignore\"",
            fmu("events.fmu")
        ),
    );
    run_ok(&[
        "run",
        &topo.display().to_string(),
        "-q",
        "--in-process",
        "--out",
        &tmp.path().join("ignored").display().to_string(),
    ]);
}

#[test]
fn fmu_faults_mid_run_stop_the_run_naming_participant_step_stage_and_t() {
    fmus();
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        (
            "error",
            "vdp2.fmu",
            1.0,
            "fmi2GetDerivatives returned Error at t = 0.5",
        ),
        (
            "nan",
            "vdp3.fmu",
            2.0,
            "d/dt x1 is NaN at step 49 (t = 0.5), stage 4",
        ),
        ("segfault", "vdp2.fmu", 3.0, "node1 (plant at node 1"),
    ];
    for (name, file, fault, expected) in cases {
        let topo = one_node(
            tmp.path(),
            name,
            &format!(
                "path = \"{}\", input = \"u\", output = \"y\", parameters = {{ fault = {fault}, fault_time = 0.5 }}",
                fmu(file)
            ),
        );
        for mode in [&[][..], &["--in-process"][..]] {
            let mut args = vec![
                "run".to_string(),
                topo.display().to_string(),
                "-q".into(),
                "--out".into(),
            ];
            args.push(tmp.path().join(format!("out-{name}")).display().to_string());
            args.extend(mode.iter().map(|s| s.to_string()));
            let ran = run(&args);
            let err = ran.stderr();
            assert_eq!(ran.code(), Some(1), "{name} {mode:?}: stderr:\n{err}");
            if mode.is_empty() {
                assert!(
                    err.contains(expected),
                    "{name}: expected `{expected}` in:\n{err}"
                );
                assert!(
                    err.contains("step 49, stage 4") && err.contains("t = 0.5"),
                    "{name}: {err}"
                );
            }
            if name == "segfault" && mode.is_empty() {
                assert!(err.contains("SIGSEGV"), "{err}");
            }
            assert!(!err.contains("panicked"), "{name}: {err}");
        }
    }
}

/// fig2-left's graph, controllers and exosystems with every plant the FMU `file`, from the
/// FMU's own start values (no x0).
fn all_nodes(dir: &Path, name: &str, file: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("examples/fmu/fig2-left.toml")).unwrap();
    let mut text = text
        .replace("vdp3.fmu", "vdp2.fmu")
        .replace("vdp2.fmu", file)
        .replace("../../target/fmus/", &format!("{}/", fmus().display()));
    while let Some(at) = text.find(", x0 = [") {
        let end = at + text[at..].find(']').unwrap() + 1;
        text.replace_range(at..end, "");
    }
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Max over nodes and records of |y_a - y_b|.
fn y_deviation(a: &Path, b: &Path) -> f64 {
    let (ha, ra) = crate::util::read_csv(a);
    let (hb, rb) = crate::util::read_csv(b);
    assert_eq!(ra.len(), rb.len());
    let mut worst: f64 = 0.0;
    for i in 1..=4 {
        let col = |h: &[String]| h.iter().position(|c| *c == format!("node{i}.y")).unwrap();
        let (ca, cb) = (col(&ha), col(&hb));
        for (x, y) in ra.iter().zip(&rb) {
            worst = worst.max((x[ca] - y[cb]).abs());
        }
    }
    worst
}

#[test]
fn fmu_co_simulation_is_stepped_with_held_inputs_warned_and_first_order_off_the_me_run() {
    fmus();
    let tmp = tempfile::tempdir().unwrap();
    let me = all_nodes(tmp.path(), "me", "vdp2.fmu");
    let cs = all_nodes(tmp.path(), "cs", "vdp2cs.fmu");
    let out = |m: &str| tmp.path().join(m);
    let run_at = |topo: &Path, h: &str, dir: &str, mode: &[&str]| {
        let mut args = vec!["run".to_string(), topo.display().to_string()];
        args.extend([
            "--set".into(),
            format!("simulation.h={h}"),
            "--set".into(),
            "simulation.t_end=20.0".into(),
        ]);
        args.extend(["--out".into(), out(dir).display().to_string()]);
        args.extend(mode.iter().map(|s| s.to_string()));
        run_ok(&args)
    };
    let (_, warned) = run_at(&cs, "0.01", "cs", &["--in-process"]);
    assert!(
        warned.contains("is a Co-Simulation FMU: it is stepped once per step with its inputs held over the step, so it is not stage-exact"),
        "{warned}"
    );
    run_at(&cs, "0.01", "cs-multi", &[]);
    let read = |m: &str| std::fs::read(out(m).join("trajectory.csv")).unwrap();
    assert!(
        read("cs") == read("cs-multi"),
        "CS FMU: in-process and multi-process differ"
    );
    run_at(&me, "0.01", "me", &["--in-process"]);
    run_at(
        &me,
        "0.005",
        "me5",
        &["--in-process", "--record-every", "20"],
    );
    run_at(
        &cs,
        "0.005",
        "cs5",
        &["--in-process", "--record-every", "20"],
    );
    // Measured (docs/fmi.md): 1.17e-2 at h = 0.01, 5.8e-3 at h = 0.005 over t ≤ 100 (max |y| ≈ 2.2).
    let d10 = y_deviation(&out("me"), &out("cs"));
    let d5 = y_deviation(&out("me5"), &out("cs5"));
    assert!(d10 > 1e-4 && d10 < 5e-2, "deviation at h = 0.01: {d10:e}");
    let ratio = d10 / d5;
    assert!(
        (1.6..2.5).contains(&ratio),
        "not first order: {d10:e} at h = 0.01, {d5:e} at h = 0.005"
    );
}

#[test]
fn fmu_check_reads_the_model_descriptions_and_check_fmu_evaluates() {
    fmus();
    let example = repo()
        .join("examples/fmu/fig2-left.toml")
        .display()
        .to_string();
    // Exit 1: the theory cannot establish Theorem 1 for plants that differ (2.0 vs 3.0 FMU).
    let ran = run(&["check", &example]);
    assert!(
        ran.code() == Some(1) || ran.code() == Some(0),
        "{}",
        ran.stderr()
    );
    let report = ran.stdout();
    assert!(report.contains("node 1: FMU ") && report.contains("FMI 2.0, kinds ModelExchange; binary binaries/linux64/vdp2.so present; 2 state(s) x1, x2; inputs u, d; outputs y"), "{report}");
    assert!(
        report.contains("node 4: FMU ")
            && report.contains(
                "FMI 3.0, kinds ModelExchange; binary binaries/x86_64-linux/vdp3.so present"
            ),
        "{report}"
    );
    let tmp = tempfile::tempdir().unwrap();
    let bad = one_node(
        tmp.path(),
        "bad",
        &format!(
            "path = \"{}\", input = \"w\", output = \"y\"",
            fmu("vdp3.fmu")
        ),
    );
    let ran = run(&["check", &bad.display().to_string()]);
    assert_eq!(ran.code(), Some(2), "{}", ran.stderr());
    assert!(
        ran.stderr().contains("bad.toml:9:")
            && ran.stderr().contains("the FMU has no variable `w`"),
        "{}",
        ran.stderr()
    );

    for file in ["vdp2.fmu", "vdp3.fmu"] {
        let (out, _) = run_ok(&["check-fmu", &fmu(file)]);
        assert!(
            out.contains("ok    one stage at t = 0, u = 0: derivatives [0.0, -2.0], y = 0"),
            "{out}"
        );
        assert!(
            out.contains("pass: runs as `plant = { model = \"fmu\""),
            "{out}"
        );
    }
    let ran = run(&[
        "check-fmu",
        &fmu("vdp3.fmu"),
        "--param",
        "fault=1",
        "--param",
        "fault_time=0",
    ]);
    assert_eq!(ran.code(), Some(1));
    assert!(ran.stdout().contains("FAIL  evaluating at t = 0, u = 0: fmi3GetContinuousStateDerivatives returned Error at t = 0"), "{}", ran.stdout());
    let ran = run(&[
        "check-fmu",
        &fmu("vdp2.fmu"),
        "--param",
        "fault=2",
        "--param",
        "fault_time=0",
    ]);
    assert_eq!(ran.code(), Some(1));
    assert!(
        ran.stdout()
            .contains("FAIL  evaluating at t = 0, u = 0: non-finite values"),
        "{}",
        ran.stdout()
    );
    for (file, expected) in [
        ("not-a-zip.fmu", "not a zip archive"),
        ("no-binary.fmu", "no binary for this platform"),
        ("fmi1.fmu", "FMI version \"1.0\" is not supported"),
        (
            "vdp2cs.fmu",
            "a Co-Simulation FMU: check-fmu evaluates Model Exchange FMUs",
        ),
    ] {
        let ran = run(&["check-fmu", &fmu(file)]);
        assert_eq!(ran.code(), Some(2), "{file}: {}", ran.stderr());
        assert!(ran.stderr().contains(expected), "{file}: {}", ran.stderr());
    }
}

/// FMPy (PyPI `fmpy`, in the venv .ci/run makes) validates the five test FMUs (three Van der
/// Pol, two q = 2 Lur'e) and simulates the Van der Pol ME ones open-loop with CVode at relative tolerance 1e-10; cosync's single-node
/// open-loop run (RK4, h = 0.01) agrees with it to 1e-7 (measured: 2.1e-8, the same at
/// h = 0.001, so the residual is CVode's, not RK4's).
#[test]
#[ignore = "needs Python with fmpy: run by .ci/run's second pass"]
fn needs_python_fmpy_validates_the_fmus_and_agrees_with_the_open_loop_run() {
    let tmp = tempfile::tempdir().unwrap();
    let csv = tmp.path().join("fmpy.csv");
    fmpy_check(&csv, false);
    let topo = one_node(
        tmp.path(),
        "open-loop",
        &format!(
            "path = \"{}\", input = \"u\", output = \"y\"",
            fmu("vdp2.fmu")
        ),
    );
    let text = std::fs::read_to_string(&topo)
        .unwrap()
        .replace("t_end = 1.0", "t_end = 10.0\nrecord_every = 1");
    std::fs::write(&topo, text).unwrap();
    let dir = tmp.path().join("run");
    run_ok(&[
        "run",
        &topo.display().to_string(),
        "--in-process",
        "-q",
        "--out",
        &dir.display().to_string(),
    ]);
    let (header, rows) = crate::util::read_csv(&dir);
    let y = header.iter().position(|c| c == "node1.y").unwrap();
    let fmpy: Vec<Vec<f64>> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(fmpy.len(), rows.len());
    let mut worst: f64 = 0.0;
    for (a, b) in rows.iter().zip(&fmpy) {
        assert!(
            (a[0] - b[0]).abs() < 1e-12,
            "times differ: {} vs {}",
            a[0],
            b[0]
        );
        worst = worst.max((a[y] - b[1]).abs()).max((a[y] - b[2]).abs());
    }
    assert!(worst < 1e-7, "cosync vs FMPy: largest |Δy| {worst:e}");
}

/// Runs tests/fmus/fmpy_check.py (FMPy validates the test FMUs, the vdp ones or with `events`
/// the time- and state-event ones, and writes its CVode runs to `csv`); panics with its output
/// if it fails.
pub(crate) fn fmpy_check(csv: &Path, events: bool) {
    if events {
        fmpy_run(csv, Some("--events"), 4);
    } else {
        fmpy_run(csv, None, 5);
    }
}

/// Runs tests/fmus/fmpy_check.py with `flag` into `csv`; asserts that FMPy validated
/// `checked` FMUs with no problem.
pub(crate) fn fmpy_run(csv: &Path, flag: Option<&str>, checked: usize) {
    fmus();
    let py = std::env::var_os("COSYNC_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("target/venv-cosync/bin/python"));
    let mut cmd = std::process::Command::new(&py);
    cmd.arg(repo().join("tests/fmus/fmpy_check.py"))
        .arg(fmus())
        .arg(csv);
    cmd.args(flag);
    let out = cmd.output().unwrap_or_else(|e| {
        panic!(
            "cannot run {}: {e} (pip install fmpy into it, or run .ci/run)",
            py.display()
        )
    });
    let said =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "FMPy check failed:\n{said}");
    assert_eq!(said.matches(": 0 problem(s)").count(), checked, "{said}");
}

#[test]
fn fmu_segfault_leaves_no_process_run_directory_or_extracted_fmu_behind() {
    fmus();
    let tmp = tempfile::tempdir().unwrap();
    let private = tmp.path().join("tmpdir");
    std::fs::create_dir(&private).unwrap();
    let topo = one_node(
        tmp.path(),
        "segv",
        &format!(
            "path = \"{}\", input = \"u\", output = \"y\", parameters = {{ fault = 3.0, fault_time = 0.5 }}",
            fmu("vdp3.fmu")
        ),
    );
    for mode in [&[][..], &["--in-process"][..]] {
        let out = tmp.path().join("out");
        let child = crate::util::coordinator()
            .args([
                "run",
                crate::util::arg(&topo),
                "-q",
                "--out",
                crate::util::arg(&out),
            ])
            .args(mode)
            // The FMU is extracted under TMPDIR (and removed once it is initialized).
            .env("TMPDIR", &private)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let pid = child.id();
        let output = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{mode:?}: {err}");
        if mode.is_empty() {
            assert!(
                err.contains("node1 (plant at node 1") && err.contains("killed by SIGSEGV"),
                "{err}"
            );
            let agent: u32 = err
                .split("pid ")
                .nth(1)
                .and_then(|s| s.split(')').next())
                .and_then(|s| s.parse().ok())
                .unwrap_or_else(|| panic!("no agent pid in: {err}"));
            assert!(
                !crate::util::pid_exists(agent),
                "agent {agent} still exists"
            );
        }
        let left: Vec<_> = std::fs::read_dir(&private)
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .collect();
        assert!(left.is_empty(), "{mode:?}: left behind in TMPDIR: {left:?}");
        let dirs: Vec<String> = crate::util::run_dirs()
            .into_iter()
            .filter(|n| crate::util::run_dir_pid(n) == Some(pid))
            .collect();
        assert!(dirs.is_empty(), "{mode:?}: run directories left: {dirs:?}");
    }
}

/// topologies/mimo-theorem1.toml (q = 2) with explicit plant initial states, and the
/// same network with every plant the q = 2 Lur'e test FMU `file` (tests/fmus/lure2.c).
fn mimo_pair(dir: &Path, file: &str) -> (PathBuf, PathBuf) {
    let x0 = "x0 = [1.5, -0.5, -1.0, 0.7]";
    let text = std::fs::read_to_string(repo().join("topologies/mimo-theorem1.toml"))
        .unwrap()
        .replace("x0 = { uniform = [-2.0, 2.0] }", x0);
    let plant = text
        .lines()
        .find(|l| l.starts_with("plant = { model = \"lure\""))
        .expect("mimo-theorem1's plant line");
    let fmu_text = text.replace(
        plant,
        &format!(
            "plant = {{ model = \"fmu\", path = \"{}\", input = [\"u1\", \"u2\"], disturbance = [\"d1\", \"d2\"], output = [\"y1\", \"y2\"], {x0} }}",
            fmu(file)
        ),
    );
    let (b, f) = (dir.join("builtin.toml"), dir.join("fmu.toml"));
    std::fs::write(&b, text).unwrap();
    std::fs::write(&f, fmu_text).unwrap();
    (b, f)
}

#[test]
fn fmu_mimo_q2_lure_is_the_built_in_run_bit_for_bit_in_both_modes() {
    fmus();
    let tmp = tempfile::tempdir().unwrap();
    let (builtin, fmu2) = mimo_pair(tmp.path(), "lure2.fmu");
    let fmu3 = tmp.path().join("fmu3.toml");
    std::fs::write(
        &fmu3,
        std::fs::read_to_string(&fmu2)
            .unwrap()
            .replace("lure2.fmu", "lure3.fmu"),
    )
    .unwrap();
    let go = |topo: &Path, out: &str, in_process: bool| {
        let out = tmp.path().join(out).display().to_string();
        let topo = topo.display().to_string();
        let mut args = vec!["run", &topo, "--steps", "300", "--out", &out, "-q"];
        if in_process {
            args.push("--in-process");
        }
        run_ok(&args);
        std::fs::read(tmp.path().join(&out).join("trajectory.csv")).unwrap()
    };
    let reference = go(&builtin, "builtin", true);
    assert!(reference.len() > 10_000);
    let header =
        String::from_utf8_lossy(&reference[..reference.iter().position(|&b| b == b'\n').unwrap()])
            .into_owned();
    assert!(
        header.contains("node6.y2") && header.contains("node1.x4"),
        "{header}"
    );
    assert!(
        go(&fmu2, "in", true) == reference,
        "q = 2 FMU (FMI 2.0) in-process run differs from the built-in Lur'e run"
    );
    assert!(
        go(&fmu2, "multi", false) == reference,
        "q = 2 FMU (FMI 2.0) multi-process run differs from the built-in Lur'e run"
    );
    assert!(
        go(&fmu3, "in3", true) == reference,
        "q = 2 FMU (FMI 3.0) in-process run differs from the built-in Lur'e run"
    );
}

#[test]
fn fmu_mimo_q2_bad_inputs_exit_2_naming_the_field() {
    fmus();
    let tmp = tempfile::tempdir().unwrap();
    let (_, good) = mimo_pair(tmp.path(), "lure2.fmu");
    let good = std::fs::read_to_string(good).unwrap();
    let cs = good
        .replace(&fmu("lure2.fmu"), &fmu("vdp2cs.fmu"))
        .replace("[\"u1\", \"u2\"]", "[\"u\", \"u\"]")
        .replace("[\"d1\", \"d2\"]", "[\"d\", \"d\"]")
        .replace("[\"y1\", \"y2\"]", "[\"y\", \"y\"]")
        .replace("x0 = [1.5, -0.5, -1.0, 0.7]", "x0 = [1.0]");
    let cases = [
        (
            "short-input",
            good.replace("input = [\"u1\", \"u2\"]", "input = [\"u1\"]"),
            "node_defaults.plant.input: expected 2 variable name(s), one per output channel as `output` has, found 1",
        ),
        (
            "scalar-disturbance",
            good.replace("disturbance = [\"d1\", \"d2\"]", "disturbance = \"d1\""),
            "node_defaults.plant.disturbance: expected 2 variable name(s)",
        ),
        (
            "empty-output",
            good.replace("output = [\"y1\", \"y2\"]", "output = []"),
            "node_defaults.plant.output: expected a variable name or a non-empty array",
        ),
        (
            "output-is-an-input",
            good.replace("output = [\"y1\", \"y2\"]", "output = [\"y1\", \"u2\"]"),
            "`output = \"u2\"`: variable `u2` has causality \"input\", expected \"output\"",
        ),
        (
            "co-simulation",
            cs,
            "a Co-Simulation FMU with q = 2 outputs",
        ),
    ];
    for (name, text, want) in cases {
        let topo = tmp.path().join(format!("{name}.toml"));
        std::fs::write(&topo, text).unwrap();
        let topo = topo.display().to_string();
        let ran = run(&["check", &topo]);
        let err = ran.stderr();
        assert_eq!(
            ran.code(),
            Some(2),
            "{name}: expected exit 2, stderr:\n{err}"
        );
        assert!(err.contains(want), "{name}: stderr lacks {want:?}:\n{err}");
        assert!(
            err.contains(&format!("{name}.toml:40:")),
            "{name}: stderr lacks file:line:\n{err}"
        );
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
}

/// Fig. 2 left with FMU plants written as a user would: `x0 = { uniform = … }` (the state
/// count read from the FMU), the FMUs at absolute paths, `vdp3.fmu` replaced by `with`.
fn example_with(dir: &Path, name: &str, with: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("examples/fmu/fig2-left.toml")).unwrap();
    let mut out = String::new();
    for line in text.lines() {
        let line = match (line.find("x0 = ["), line.rfind("] }")) {
            (Some(a), Some(_)) if line.starts_with("plant = ") => {
                format!("{}x0 = {{ uniform = [-3.0, 3.0] }} }}", &line[..a])
            }
            _ => line.to_string(),
        };
        let line = line
            .replace("../../target/fmus/vdp2.fmu", &fmu("vdp2.fmu"))
            .replace("../../target/fmus/vdp3.fmu", with);
        out.push_str(&line);
        out.push('\n');
    }
    assert_eq!(
        out.matches("x0 = { uniform = [-3.0, 3.0] } }").count(),
        4,
        "{out}"
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, out).unwrap();
    path
}

#[test]
fn fmu_uniform_states_identical_archives_and_check_fmus_suggested_line() {
    fmus();
    let tmp = tempfile::tempdir().unwrap();
    let out = |m: &str| tmp.path().join(m).display().to_string();
    // `uniform` draws the FMU plants' states from the plant streams, as fig2-left's built-in
    // plants: the same trajectory, byte for byte.
    let uniform = example_with(tmp.path(), "uniform", &fmu("vdp3.fmu"));
    for (name, file) in [
        ("builtin", "topologies/fig2-left.toml".to_string()),
        ("uniform", uniform.display().to_string()),
    ] {
        run_ok(&[
            "run",
            &file,
            "--in-process",
            "--steps",
            "300",
            "-q",
            "--out",
            &out(name),
        ]);
    }
    crate::util::assert_same_bytes(
        &tmp.path().join("builtin/trajectory.csv"),
        &tmp.path().join("uniform/trajectory.csv"),
    );
    // vdp2.fmu and vdp3.fmu are different archives: check cannot tell, it does not say
    // they differ.
    let ran = run(&["check", &uniform.display().to_string()]);
    assert_eq!(ran.code(), Some(1), "{}", ran.stderr());
    assert!(
        ran.stdout()
            .contains("  cannot tell: the plants may differ")
            && !ran.stdout().contains("plants differ"),
        "{}",
        ran.stdout()
    );
    // A copy of vdp2.fmu at another path is the same plant: every hypothesis holds, and the
    // run warns of nothing.
    let copy = tmp.path().join("copy-of-vdp2.fmu");
    std::fs::copy(fmu("vdp2.fmu"), &copy).unwrap();
    let same = example_with(tmp.path(), "same", &copy.display().to_string());
    let ran = run(&["check", &same.display().to_string()]);
    assert_eq!(ran.code(), Some(0), "{}\n{}", ran.stdout(), ran.stderr());
    assert!(
        ran.stdout().contains("all hypotheses hold") && !ran.stdout().contains("cannot tell"),
        "{}",
        ran.stdout()
    );
    let ran = run(&[
        "run",
        &same.display().to_string(),
        "--in-process",
        "--steps",
        "20",
        "--out",
        &out("same"),
    ]);
    assert_eq!(ran.code(), Some(0), "{}", ran.stderr());
    assert!(!ran.stderr().contains("not guaranteed"), "{}", ran.stderr());
    // check-fmu suggests every input and every parameter it lists, and the line runs.
    let (report, _) = run_ok(&["check-fmu", &fmu("vdp2.fmu")]);
    let line = report
        .lines()
        .find_map(|l| l.strip_prefix("pass: runs as `"))
        .and_then(|l| l.strip_suffix('`'))
        .unwrap_or_else(|| panic!("{report}"));
    let listed = |what: &str| -> Vec<String> {
        let at = report.find(&format!("; {what} ")).unwrap() + what.len() + 3;
        let rest = &report[at..];
        rest[..rest.find(';').unwrap()]
            .split(", ")
            .map(str::to_string)
            .collect()
    };
    for input in listed("inputs") {
        assert!(line.contains(&format!("\"{input}\"")), "{input}: {line}");
    }
    for p in listed("parameters") {
        assert!(line.contains(&format!("{p} = ")), "{p}: {line}");
    }
    let topo = tmp.path().join("suggested.toml");
    std::fs::write(
        &topo,
        format!(
            "[simulation]\nh = 0.01\nt_end = 0.1\n[graph]\nnodes = 1\nedges = []\n[[node]]\nid = 1\n{line}\n"
        ),
    )
    .unwrap();
    let ran = run(&["check", &topo.display().to_string()]);
    assert!(
        matches!(ran.code(), Some(0 | 1)),
        "{line}\n{}",
        ran.stderr()
    );
}
