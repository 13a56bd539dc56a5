//! FMU plants (issue #14, docs/fmi.md): the test FMUs built by scripts/build-test-fmus.sh,
//! Fig. 2 left with FMU plants bit for bit the built-in run in both modes, and every bad
//! input of the issue. Compiled with the cargo feature `fmi` (tests/tests.rs).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::util::{run, run_ok};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// target/fmus/, built once per test binary by the script (so a clean clone works).
fn fmus() -> &'static Path {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(|| {
        let out = repo().join("target/fmus");
        let status = std::process::Command::new("bash")
            .arg(repo().join("scripts/build-test-fmus.sh"))
            .arg(&out)
            .status()
            .expect("running scripts/build-test-fmus.sh");
        assert!(status.success(), "scripts/build-test-fmus.sh failed: {status}");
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
    run_ok(&["run", "topologies/fig2-left.toml", "--in-process", "--steps", steps, "--out", &out("builtin"), "-q"]);
    let example = repo().join("examples/fmu/fig2-left.toml").display().to_string();
    run_ok(&["run", &example, "--in-process", "--steps", steps, "--out", &out("in"), "-q"]);
    run_ok(&["run", &example, "--steps", steps, "--out", &out("multi"), "-q"]);
    let read = |m: &str| std::fs::read(tmp.path().join(m).join("trajectory.csv")).unwrap();
    let builtin = read("builtin");
    assert!(builtin.len() > 10_000);
    assert!(read("in") == builtin, "FMU in-process run differs from built-in fig2-left");
    assert!(read("multi") == builtin, "FMU multi-process run differs from built-in fig2-left");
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
    run_ok(&["run", "topologies/fig2-left.toml", "--in-process", "--steps", steps, "--out", &out("b").display().to_string(), "-q"]);
    run_ok(&["run", &topo.display().to_string(), "--in-process", "--steps", steps, "--out", &out("s").display().to_string(), "-q"]);
    let (hb, rb) = crate::util::read_csv(&out("b"));
    let (hs, rs) = crate::util::read_csv(&out("s"));
    assert_eq!(hb, hs);
    let mut worst: f64 = 0.0;
    for (a, b) in rb.iter().zip(&rs) {
        for (x, y) in a.iter().zip(b) {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(worst < 1e-9, "largest difference {worst:e}");
}

#[test]
fn fmu_bad_inputs_exit_2_naming_the_problem() {
    fmus();
    let tmp = tempfile::tempdir().unwrap();
    let vdp2 = fmu("vdp2.fmu");
    let cases: Vec<(&str, String, &str)> = vec![
        ("missing", format!("path = \"{}\", input = \"u\", output = \"y\"", fmu("nope.fmu")), "nope.fmu: No such file"),
        ("not-a-zip", format!("path = \"{}\", input = \"u\", output = \"y\"", fmu("not-a-zip.fmu")), "is not an FMU: not a zip archive"),
        ("no-md", format!("path = \"{}\", input = \"u\", output = \"y\"", fmu("no-model-description.fmu")), "it has no modelDescription.xml"),
        ("fmi1", format!("path = \"{}\", input = \"u\", output = \"y\"", fmu("fmi1.fmu")), "FMI version \"1.0\" is not supported"),
        ("scheduled", format!("path = \"{}\", input = \"u\", output = \"y\"", fmu("scheduled.fmu")), "FMU kind ScheduledExecution is not supported"),
        ("no-binary", format!("path = \"{}\", input = \"u\", output = \"y\"", fmu("no-binary.fmu")), "no binary for this platform: expected binaries/x86_64-linux/vdp2.so"),
        ("events", format!("path = \"{}\", input = \"u\", output = \"y\"", fmu("events.fmu")), "declares 1 event indicator(s)"),
        ("no-input", format!("path = \"{vdp2}\", input = \"w\", output = \"y\""), "`input = \"w\"`: the FMU has no variable `w` (its input variables: u, d)"),
        ("no-output", format!("path = \"{vdp2}\", input = \"u\", output = \"z\""), "`output = \"z\"`: the FMU has no variable `z`"),
        ("causality", format!("path = \"{vdp2}\", input = \"y\", output = \"y\""), "variable `y` has causality \"output\", expected \"input\""),
        ("out-causality", format!("path = \"{vdp2}\", input = \"u\", output = \"x2\""), "variable `x2` has causality \"local\", expected \"output\""),
        ("parameter", format!("path = \"{vdp2}\", input = \"u\", output = \"y\", parameters = {{ nu = 1.0 }}"), "`parameters.nu = \"nu\"`: the FMU has no variable `nu`"),
        ("x0", format!("path = \"{vdp2}\", input = \"u\", output = \"y\", x0 = [1.0, 2.0, 3.0]"), "node[1].plant.x0: expected 2 numbers"),
        ("events-key", format!("path = \"{vdp2}\", input = \"u\", output = \"y\", events = \"handle\""), "node[1].plant.events: expected \"ignore\""),
        ("uniform", format!("path = \"{vdp2}\", input = \"u\", output = \"y\", x0 = {{ uniform = [0.0, 1.0] }}"), "node[1].plant.x0: expected an explicit array"),
        ("no-path", "input = \"u\", output = \"y\"".to_string(), "node[1].plant.path: missing `path`"),
    ];
    for (name, plant, expected) in cases {
        let topo = one_node(tmp.path(), name, &plant);
        for mode in [&[][..], &["--in-process"][..]] {
            let mut args = vec!["run".to_string(), topo.display().to_string(), "-q".into(), "--out".into()];
            args.push(tmp.path().join(format!("out-{name}")).display().to_string());
            args.extend(mode.iter().map(|s| s.to_string()));
            let ran = run(&args);
            let err = ran.stderr();
            assert_eq!(ran.code(), Some(2), "{name} {mode:?}: expected exit 2, stderr:\n{err}");
            assert!(err.contains(expected), "{name} {mode:?}: expected `{expected}` in:\n{err}");
            assert!(!err.contains("panicked"), "{name}: {err}");
        }
    }
    // `events = "ignore"` runs the FMU that declares an event indicator.
    let topo = one_node(
        tmp.path(),
        "ignored",
        &format!("path = \"{}\", input = \"u\", output = \"y\", events = \"ignore\"", fmu("events.fmu")),
    );
    run_ok(&["run", &topo.display().to_string(), "-q", "--in-process", "--out", &tmp.path().join("ignored").display().to_string()]);
}

#[test]
fn fmu_faults_mid_run_stop_the_run_naming_participant_step_stage_and_t() {
    fmus();
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        ("error", "vdp2.fmu", 1.0, "fmi2GetDerivatives returned Error at t = 0.5"),
        ("nan", "vdp3.fmu", 2.0, "d/dt x1 is NaN at step 49 (t = 0.5), stage 4"),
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
            let mut args = vec!["run".to_string(), topo.display().to_string(), "-q".into(), "--out".into()];
            args.push(tmp.path().join(format!("out-{name}")).display().to_string());
            args.extend(mode.iter().map(|s| s.to_string()));
            let ran = run(&args);
            let err = ran.stderr();
            assert_eq!(ran.code(), Some(1), "{name} {mode:?}: stderr:\n{err}");
            if mode.is_empty() {
                assert!(err.contains(expected), "{name}: expected `{expected}` in:\n{err}");
                assert!(err.contains("step 49, stage 4") && err.contains("t = 0.5"), "{name}: {err}");
            }
            if name == "segfault" && mode.is_empty() {
                assert!(err.contains("SIGSEGV"), "{err}");
            }
            assert!(!err.contains("panicked"), "{name}: {err}");
        }
    }
}
