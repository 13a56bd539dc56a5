//! Plug in your own agent: the Rust example (`examples/custom-plant`, written
//! against `cosync::sdk`) and the Python example (`examples/python-agent`, written against the
//! `cosync` package in `python/`, which runs the same SDK code) give the same numbers bit for
//! bit, multi-process and in-process; SDK versions of built-in models give the built-ins' numbers bit for
//! bit; `coordinator check-agent` passes both examples and fails faulty agents with a precise
//! reason; and in a full run each faulty agent stops the run with an error naming it, within
//! the stage timeout, leaving no process behind.
//!
//! The example binaries are built here with `cargo build -p custom-plant` (once per test
//! binary), so no manual build is needed. The Python tests (`needs_python` in their names,
//! ignored by default; `.ci/run` runs them) need a Python where maturin and the package
//! (`pip install ./python`) are installed: `$COSYNC_PYTHON`, else
//! the repository's `target/venv-cosync/bin/python` (what `.ci/run` creates). Without one they
//! fail, saying how to make one.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use crate::util::{arg, assert_same_bytes, column, coordinator, examples, read_csv, read_summary};

// ---------------------------------------------------------------------------------------------
// The agents.

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

const VENV_HELP: &str = "python3 -m venv target/venv-cosync && target/venv-cosync/bin/pip install maturin ./python && export COSYNC_PYTHON=$PWD/target/venv-cosync/bin/python (or run .ci/run)";

static PYTHON: OnceLock<PathBuf> = OnceLock::new();

/// The Python of the Python tests: `$COSYNC_PYTHON`, else `target/venv-cosync/bin/python`
/// of this repository. It must import the installed `cosync` (from site-packages, not from
/// the source tree), else the test fails saying how to fix it. (Its build id is not the
/// test build's: test builds carry fault injection, which is another build id.)
pub(crate) fn python() -> &'static Path {
    PYTHON.get_or_init(|| {
        let py = std::env::var_os("COSYNC_PYTHON")
            .map(PathBuf::from)
            .unwrap_or_else(|| root().join("target/venv-cosync/bin/python"));
        let probe = "import cosync; print(cosync.__file__)";
        let out = Command::new(&py)
            .args(["-c", probe])
            .current_dir(std::env::temp_dir())
            .stdin(Stdio::null())
            .output();
        match out {
            Ok(out) if out.status.success() => {
                let file = String::from_utf8_lossy(&out.stdout).trim().to_string();
                assert!(
                    file.contains("site-packages"),
                    "{} imports cosync from {file}, not from an installed package: {VENV_HELP}",
                    py.display()
                );
                py
            }
            Ok(out) => panic!(
                "this test needs a Python with the cosync package installed; {} says:\n{}\nTo make one: {VENV_HELP}",
                py.display(),
                String::from_utf8_lossy(&out.stderr).trim()
            ),
            Err(e) => panic!(
                "this test needs a Python with the cosync package installed; cannot run {}: {e}\nTo make one: {VENV_HELP}",
                py.display()
            ),
        }
    })
}

pub(crate) fn python_dir() -> PathBuf {
    root().join("examples/python-agent")
}

/// The coordinator with `args`, the Python agent's interpreter and extra environment.
fn run_coordinator(args: &[&str], env: &[(&str, &str)]) -> (Output, Duration) {
    let mut cmd = coordinator();
    cmd.args(args).stdout(Stdio::piped()).stderr(Stdio::piped());
    // The Python tests resolve it first; the agents' wrapper reads it.
    if let Some(py) = PYTHON.get() {
        cmd.env("COSYNC_PYTHON", py);
    }
    for (k, v) in env {
        cmd.env(k, v);
    }
    let started = Instant::now();
    let out = cmd.output().expect("run the coordinator");
    (out, started.elapsed())
}

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn run_ok(args: &[&str]) {
    let (out, _) = run_coordinator(args, &[]);
    let (stdout, stderr) = text(&out);
    assert!(
        out.status.success(),
        "`coordinator {}` failed ({}):\n{stderr}\n{stdout}",
        args.join(" "),
        out.status
    );
}

/// The Rust example's topology, as written: its bare `command = "custom-plant"` is found
/// beside the coordinator, where `cargo build -p custom-plant` put it.
pub(crate) fn rust_topology(_dir: &Path) -> PathBuf {
    let exe = &examples().custom_plant;
    let beside = Path::new(env!("CARGO_BIN_EXE_coordinator")).with_file_name("custom-plant");
    assert_eq!(
        exe.canonicalize().ok(),
        beside.canonicalize().ok(),
        "custom-plant is not beside the coordinator"
    );
    root().join("examples/custom-plant/topology.toml")
}

// ---------------------------------------------------------------------------------------------
// The examples run, and agree.

#[test]
fn rust_example_runs_multi_process_and_synchronizes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let topology = rust_topology(dir.path());
    run_ok(&["run", arg(&topology), "-q", "--out", arg(&out)]);
    let summary = read_summary(&out);
    assert_eq!(summary["status"], "completed", "{summary}");
    assert_eq!(summary["processes"], 8, "4 plants and 4 exosystems");
    let (header, rows) = read_csv(&out);
    for c in [
        "node1.v",
        "node1.w",
        "node1.xi1",
        "node1.k",
        "node1.y",
        "node1.u",
        "node1.rho",
        "node3.xi2",
        "exo4.d",
    ] {
        column(&header, c);
    }
    // Node 4 has no x0 in the topology: the agent's own initial state, then the controller's.
    let first = &rows[0];
    let at = |c: &str| first[column(&header, c)];
    assert_eq!(
        [at("node4.v"), at("node4.w"), at("node4.k")],
        [-1.0, 1.0, 0.0]
    );
    assert_eq!([at("node1.v"), at("node1.w")], [1.0, 0.5]);
    // Theorem 1 synchronizes the outputs although λ2 = 0.5 < σ = 1.
    let sync = summary["sync_error_final"].as_f64().unwrap();
    assert!(sync < 1e-3, "final sync error {sync}");
    let k = rows.last().unwrap()[column(&header, "node1.k")];
    assert!(k > 0.0, "the adaptive gain grew: k = {k}");
}

/// Non-comment lines of a topology, with every `command = "..."` blanked.
fn equations(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(str::trim)
        .filter(|l| {
            !l.is_empty()
                && !l.starts_with('#')
                && !l.starts_with("name")
                && !l.starts_with("description")
        })
        .map(|l| match (l.find("command = \""), l.find("\", params")) {
            (Some(a), Some(b)) => format!("{}command = _{}", &l[..a], &l[b + 1..]),
            _ => l.to_string(),
        })
        .collect()
}

#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_example_matches_the_rust_example_bit_for_bit() {
    python();
    let dir = tempfile::tempdir().unwrap();
    let py_topology = python_dir().join("topology.toml");
    let rs_topology = rust_topology(dir.path());
    assert_eq!(
        equations(&rs_topology),
        equations(&py_topology),
        "the two example topologies must differ only in their commands"
    );
    let (rs, py) = (dir.path().join("rust"), dir.path().join("python"));
    let steps = "3000";
    run_ok(&[
        "run",
        arg(&rs_topology),
        "-q",
        "--steps",
        steps,
        "--out",
        arg(&rs),
    ]);
    run_ok(&[
        "run",
        arg(&py_topology),
        "-q",
        "--steps",
        steps,
        "--out",
        arg(&py),
    ]);
    let ((h1, r1), (h2, r2)) = (read_csv(&rs), read_csv(&py));
    assert_eq!(h1, h2);
    assert_eq!(r1.len(), r2.len());
    let mut max = 0.0f64;
    let mut values = 0;
    for (a, b) in r1.iter().zip(&r2) {
        for (x, y) in a.iter().zip(b) {
            max = max.max((x - y).abs());
            values += 1;
        }
    }
    eprintln!("Python vs Rust: max abs difference {max:e} over {values} values");
    assert!(max <= 1e-12, "max abs difference {max:e}");
    // The same operations in the same IEEE-754 order: not just close, identical.
    assert_same_bytes(&rs.join("trajectory.csv"), &py.join("trajectory.csv"));
}

/// Graph G1 of the paper with Theorem 1 controllers, explicit initial states, and the plant
/// and edge-default lines given.
pub(crate) fn g1_topology(
    plant: impl Fn(usize, &str) -> String,
    edges: &str,
    controller: &str,
) -> String {
    let x0 = ["[1.2, -0.7]", "[-2.1, 0.4]", "[0.3, 2.5]", "[-0.9, -1.6]"];
    let exo = [
        r#"{ model = "constant", w0 = [0.8] }"#,
        r#"{ model = "constant", w0 = [-1.1] }"#,
        r#"{ model = "harmonic", omega = 1.0, w0 = [0.5, -1.0] }"#,
        r#"{ model = "harmonic", omega = 1.0, w0 = [1.4, 0.2] }"#,
    ];
    let mut t = format!(
        r#"[simulation]
h = 0.01
t_end = 20.0
record_every = 5

[graph]
nodes = 4
edges = [
  {{ from = 2, to = 1, weight = 0.09 }},
  {{ from = 3, to = 2, weight = 0.81 }},
  {{ from = 4, to = 2, weight = 0.36 }},
  {{ from = 4, to = 3, weight = 0.09 }},
  {{ from = 4, to = 1, weight = 0.36 }},
]

[node_defaults]
controller = {controller}

{edges}
"#
    );
    for i in 0..4 {
        t.push_str(&format!(
            "[[node]]\nid = {}\nplant = {}\nexosystem = {}\n\n",
            i + 1,
            plant(i, x0[i]),
            exo[i]
        ));
    }
    t
}

pub(crate) fn built_in_vdp(_: usize, x0: &str) -> String {
    format!(r#"{{ model = "van-der-pol", nu = 1.0, x0 = {x0} }}"#)
}

/// Runs two topologies multi-process and expects the same trajectory bytes.
fn same_numbers(a: &str, b: &str) {
    let dir = tempfile::tempdir().unwrap();
    let (ta, tb) = (dir.path().join("a.toml"), dir.path().join("b.toml"));
    std::fs::write(&ta, a).unwrap();
    std::fs::write(&tb, b).unwrap();
    let (oa, ob) = (dir.path().join("a"), dir.path().join("b"));
    run_ok(&["run", arg(&ta), "-q", "--out", arg(&oa)]);
    run_ok(&["run", arg(&tb), "-q", "--out", arg(&ob)]);
    assert_same_bytes(&oa.join("trajectory.csv"), &ob.join("trajectory.csv"));
}

#[test]
fn sdk_plant_gives_the_built_in_plants_numbers_bit_for_bit() {
    let exe = examples().vdp_plant.display().to_string();
    let custom = |_: usize, x0: &str| {
        format!(r#"{{ model = "custom", command = {exe:?}, params = {{ nu = 1.0 }}, x0 = {x0} }}"#)
    };
    let control = r#"{ mode = "full", gamma = 1.0 }"#;
    same_numbers(
        &g1_topology(built_in_vdp, "", control),
        &g1_topology(custom, "", control),
    );
}

#[test]
fn sdk_edge_gives_the_built_in_edges_numbers_bit_for_bit() {
    let exe = examples().lag_edge.display().to_string();
    // Prop. 2: node internal models with gain 0, dynamic (lag) edges.
    let control = r#"{ mode = "internal-model", gain = 0.0 }"#;
    same_numbers(
        &g1_topology(
            built_in_vdp,
            "[edge_defaults]\ndynamics = { model = \"lag\", eta0 = [0.1] }",
            control,
        ),
        &g1_topology(
            built_in_vdp,
            &format!(
                "[edge_defaults]\ncustom = {{ command = {exe:?}, feedthrough = true, x0 = [0.1] }}"
            ),
            control,
        ),
    );
}

// ---------------------------------------------------------------------------------------------
// check-agent.

fn check_agent(args: &[&str]) -> (Option<i32>, String) {
    let mut all = vec!["check-agent", "--timeout", "2"];
    all.extend_from_slice(args);
    let (out, _) = run_coordinator(&all, &[]);
    let (stdout, stderr) = text(&out);
    (out.status.code(), format!("{stdout}{stderr}"))
}

fn run_agent_sh() -> String {
    python_dir().join("run-agent.sh").display().to_string()
}

#[test]
fn check_agent_passes_the_rust_agents() {
    let e = examples();
    for (what, args) in [
        ("custom-plant", vec!["--", arg(&e.custom_plant)]),
        ("vdp-plant", vec!["--", arg(&e.vdp_plant)]),
        (
            "lag-edge",
            vec!["--edge", "--feedthrough", "--", arg(&e.lag_edge)],
        ),
    ] {
        let (code, out) = check_agent(&args);
        assert_eq!(code, Some(0), "{what}:\n{out}");
        for line in [
            "ok    handshake: protocol 1",
            "ok    dimensions:",
            "ok    stages: 13 stage evaluations over 3 steps answered",
            "ok    determinism: a second identical run gave the same numbers bit for bit",
            "pass: the agent follows protocol 1",
        ] {
            assert!(out.contains(line), "{what}: no {line:?} in\n{out}");
        }
    }
}

#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_check_agent_passes_the_python_agent() {
    python();
    let (code, out) = check_agent(&["--", &run_agent_sh()]);
    assert_eq!(code, Some(0), "{out}");
    assert!(
        out.contains("4 states [v, w, xi1, k], output [y], signals [u, rho]"),
        "{out}"
    );
    assert!(
        out.contains("ok    feedthrough: the output of step 1, stage 2 did not change when only that stage's input on port 2 (y from node2) changed"),
        "{out}"
    );
}

/// (fault, what check-agent must say). The protocol is the Rust participant loop's, so a
/// Python agent's faults are its model's: it crashes, raises, hangs or miscounts.
const CHECK_FAULTS: &[(&str, &[&str])] = &[
    (
        "crash",
        &[
            "FAIL  the agent closed its stdout before its hello (it exited with code 3)",
            "crashing at start",
        ],
    ),
    ("hang", &["FAIL  the agent did not answer", "within 2.0 s"]),
    (
        "dimension",
        &[
            "Faulty.f returned 1 values, expected 2",
            "exited with code 1",
        ],
    ),
    ("raise", &["ZeroDivisionError", "exited with code 1"]),
];

#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_check_agent_fails_faulty_agents_with_a_precise_reason() {
    python();
    let agent = run_agent_sh();
    for (fault, expect) in CHECK_FAULTS {
        let started = Instant::now();
        let (code, out) = check_agent(&["--", &agent, "--fault", fault]);
        assert_eq!(code, Some(1), "--fault {fault}:\n{out}");
        for e in *expect {
            assert!(out.contains(e), "--fault {fault}: no {e:?} in\n{out}");
        }
        assert!(
            out.contains("fail: the agent does not follow protocol 1"),
            "{out}"
        );
        assert!(
            started.elapsed() < Duration::from_secs(15),
            "--fault {fault} took {:?}",
            started.elapsed()
        );
    }
}

#[test]
fn check_agent_fails_rust_agents_with_a_wrong_configuration() {
    let e = examples();
    // The SDK refuses a topology declaration that disagrees with the model.
    let (code, out) = check_agent(&["--edge", "--", arg(&e.lag_edge)]);
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("(it exited with code 2)"), "{out}");
    assert!(out.contains("set `feedthrough = true`"), "{out}");
    // A plant agent checked as an edge.
    let (code, out) = check_agent(&["--edge", "--", arg(&e.custom_plant)]);
    assert_eq!(code, Some(1), "{out}");
    assert!(
        out.contains("this executable runs plant participants; the configuration is for an edge"),
        "{out}"
    );
    // Bad params are refused by name.
    let (code, out) = check_agent(&[
        "--params",
        r#"{"epsilon": 0.1}"#,
        "--",
        arg(&e.custom_plant),
    ]);
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("unknown key `epsilon`"), "{out}");
    // No such program; bad usage.
    let (code, out) = check_agent(&["--", "/nonexistent/agent"]);
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("cannot start `/nonexistent/agent`"), "{out}");
    let (code, out) = check_agent(&["--params", "[1]", "--", arg(&e.custom_plant)]);
    assert_eq!(code, Some(2), "{out}");
}

// ---------------------------------------------------------------------------------------------
// Faulty agents in a full run.

/// Node 1 is the Python agent with `args`, node 2 a built-in Van der Pol, edge 1 a dynamic
/// edge (level 1, so that an agent that waits for the same stage's inputs before publishing
/// its outputs deadlocks the run instead of racing).
fn fault_topology(dir: &Path, args: &[&str]) -> PathBuf {
    let args: Vec<String> = args.iter().map(|a| format!("{a:?}")).collect();
    let text = format!(
        r#"[simulation]
h = 0.01
t_end = 2.0

[graph]
nodes = 2
edges = [{{ from = 1, to = 2, weight = 0.5 }}]

[node_defaults]
controller = {{ mode = "full", gamma = 1.0 }}

[[node]]
id = 1
plant = {{ model = "custom", command = {:?}, args = [{}], x0 = [1.0, 0.5] }}
exosystem = {{ model = "constant", w0 = [0.3] }}

[[node]]
id = 2
plant = {{ model = "van-der-pol", nu = 1.0, x0 = [0.5, -0.5] }}
exosystem = {{ model = "constant", w0 = [-0.2] }}

[[edge]]
id = 1
dynamics = {{ model = "integrator", eta0 = [0.0] }}
"#,
        run_agent_sh(),
        args.join(", ")
    );
    let path = dir.join("fault.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Pids of live processes whose environment holds `marker`.
fn processes_with(marker: &str) -> Vec<u32> {
    let needle = marker.as_bytes();
    std::fs::read_dir("/proc")
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
                .filter(|pid| {
                    let stat =
                        std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
                    let zombie = stat
                        .rfind(')')
                        .is_some_and(|i| stat[i + 1..].trim_start().starts_with('Z'));
                    !zombie
                        && std::fs::read(format!("/proc/{pid}/environ"))
                            .is_ok_and(|env| env.windows(needle.len()).any(|w| w == needle))
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Runs the fault topology; returns (exit code, stderr, summary, wall time).
fn fault_run(args: &[&str]) -> (Option<i32>, String, serde_json::Value, Duration) {
    let dir = tempfile::tempdir().unwrap();
    let topology = fault_topology(dir.path(), args);
    let out = dir.path().join("out");
    let marker = format!(
        "COSYNC_AGENTS_TEST_MARKER=fault-{}-{}-{}",
        args.join("-"),
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos()
    );
    let (key, value) = marker.split_once('=').unwrap();
    let (ran, wall) = run_coordinator(
        &[
            "run",
            arg(&topology),
            "-q",
            "--stage-timeout",
            "2",
            "--out",
            arg(&out),
        ],
        &[(key, value)],
    );
    let (_, stderr) = text(&ran);
    // Every process of the run — coordinator, agents, the wrapper's exec'd Python — carries
    // the marker in its environment: none may be left.
    let deadline = Instant::now() + Duration::from_secs(3);
    loop {
        let left = processes_with(&marker);
        if left.is_empty() {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "processes of the run are still alive after the coordinator exited: {left:?}\n{stderr}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let summary = read_summary(&out);
    (ran.status.code(), stderr, summary, wall)
}

#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_honest_python_agent_completes_the_fault_topology() {
    python();
    let (code, stderr, summary, _) = fault_run(&[]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(summary["status"], "completed");
}

/// A faulty agent stops the run with exit code 1 and an error naming node1 and saying what
/// went wrong, within the stage timeout (2 s) plus setup.
fn faulty_agent_stops_the_run(fault: &str, expect: &[&str]) {
    python();
    let (code, stderr, summary, wall) = fault_run(&["--fault", fault]);
    assert_eq!(
        code,
        Some(1),
        "--fault {fault}: exit code; stderr:\n{stderr}"
    );
    assert!(
        stderr.contains("node1"),
        "--fault {fault}: the error names no node1:\n{stderr}"
    );
    for e in expect {
        assert!(
            stderr.contains(e),
            "--fault {fault}: no {e:?} in stderr:\n{stderr}"
        );
    }
    assert_eq!(summary["status"], "failed", "{summary}");
    assert!(
        summary["error"]
            .as_str()
            .is_some_and(|e| e.contains("node1")),
        "{summary}"
    );
    assert!(
        wall < Duration::from_secs(10),
        "--fault {fault}: the run took {wall:?} to stop (stage timeout 2 s)"
    );
}

#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_agent_whose_model_miscounts_stops_the_run() {
    faulty_agent_stops_the_run("dimension", &["Faulty.f returned 1 values, expected 2"]);
}

#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_agent_crashing_at_start_stops_the_run() {
    faulty_agent_stops_the_run("crash", &["code 3", "crashing at start"]);
}

#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_agent_that_never_answers_stops_the_run_at_the_timeout() {
    faulty_agent_stops_the_run("hang", &["2.0 s"]);
}

#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_agent_whose_model_raises_stops_the_run_with_its_traceback() {
    faulty_agent_stops_the_run("raise", &["ZeroDivisionError", "Faulty.f failed"]);
}

// ---------------------------------------------------------------------------------------------
// The cosync package.

/// The package's own unit tests (python/tests), against the installed package.
#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_package_unit_tests_pass() {
    let out = Command::new(python())
        .args(["-m", "unittest", "discover", "-v", "-s"])
        .arg(root().join("python/tests"))
        .current_dir(std::env::temp_dir())
        .stdin(Stdio::null())
        .output()
        .expect("run python -m unittest");
    let (stdout, stderr) = text(&out);
    assert!(
        out.status.success(),
        "python -m unittest failed:\n{stderr}{stdout}"
    );
    let ran = stderr
        .lines()
        .find_map(|l| {
            l.strip_prefix("Ran ")?
                .split(' ')
                .next()?
                .parse::<u32>()
                .ok()
        })
        .unwrap_or(0);
    assert!(ran >= 12, "the unit tests ran {ran} tests:\n{stderr}");
    eprintln!("cosync package tests: {ran} passed");
}

/// `pip install ./python` (offline: no dependencies, the venv's maturin, the extension built
/// from cargo's cache) into a fresh directory, then the example's 30-line plant, started with only that directory on the
/// path, runs at every node of the 4-node example network and gives the Rust example's
/// numbers byte for byte.
#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_pip_install_then_a_30_line_plant_runs_in_a_4_node_network() {
    let py = python();
    let dir = tempfile::tempdir().unwrap();
    let site = dir.path().join("site");
    let out = Command::new(py)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "--target",
        ])
        .arg(&site)
        .arg(root().join("python"))
        .env("PATH", with_python_bin(py))
        .stdin(Stdio::null())
        .output()
        .expect("run pip");
    assert!(
        out.status.success(),
        "pip install ./python failed (maturin must be installed in the venv: {VENV_HELP}):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The agents import the package just installed, not the venv's copy or the source tree.
    let out = Command::new(py)
        .args(["-c", "import cosync; print(cosync.__file__)"])
        .env("PYTHONPATH", &site)
        .current_dir(dir.path())
        .output()
        .unwrap();
    let file = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    assert!(file.starts_with(&site), "cosync came from {file:?}");

    let source = std::fs::read_to_string(python_dir().join("fitzhugh_nagumo.py")).unwrap();
    let code_lines = source.lines().filter(|l| !l.trim().is_empty()).count();
    assert!(
        code_lines <= 32,
        "the example plant has {code_lines} non-blank lines"
    );
    let plant = dir.path().join("plant.py");
    std::fs::write(&plant, &source).unwrap();
    let toml = std::fs::read_to_string(python_dir().join("topology.toml"))
        .unwrap()
        .replace(
            "command = \"./run-agent.sh\"",
            &format!(
                "command = {:?}, args = [{:?}]",
                py.display().to_string(),
                plant.display().to_string()
            ),
        );
    let nodes = toml
        .lines()
        .filter(|l| !l.starts_with('#') && l.contains("args = ["))
        .count();
    assert_eq!(nodes, 4, "{toml}");
    let topology = dir.path().join("python.toml");
    std::fs::write(&topology, toml).unwrap();
    let rs_topology = rust_topology(dir.path());
    let (rs, pyout) = (dir.path().join("rust"), dir.path().join("python"));
    let steps = "1000";
    run_ok(&[
        "run",
        arg(&rs_topology),
        "-q",
        "--steps",
        steps,
        "--out",
        arg(&rs),
    ]);
    let site_env = site.display().to_string();
    let (ran, _) = run_coordinator(
        &[
            "run",
            arg(&topology),
            "-q",
            "--steps",
            steps,
            "--out",
            arg(&pyout),
        ],
        &[("PYTHONPATH", &site_env)],
    );
    let (stdout, stderr) = text(&ran);
    assert!(ran.status.success(), "{stderr}\n{stdout}");
    let summary = read_summary(&pyout);
    assert_eq!(summary["status"], "completed", "{summary}");
    assert_eq!(summary["processes"], 8, "4 Python plants and 4 exosystems");
    assert_same_bytes(&rs.join("trajectory.csv"), &pyout.join("trajectory.csv"));
}

/// An edge in Python (`cosync.Edge`): the built-in `lag` dynamic edge, 15 lines, passes
/// `check-agent --edge --feedthrough` and gives the built-in's numbers bit for bit on graph G1
/// (feedthrough, so each edge runs an output round after its endpoints).
#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_edge_gives_the_built_in_lag_edges_numbers_bit_for_bit() {
    let py = python().display().to_string();
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("lag_edge.py");
    std::fs::write(
        &script,
        r#"import cosync

class Lag(cosync.Edge):
    """eta' = -eta + varrho, v = eta + varrho (shared/core/src/models/dynamic_edge.rs)."""
    state_names = ["eta"]
    initial_state = [0.0]
    feedthrough = True

    def h(self, x, varrho):
        return x[0] + varrho

    def f(self, t, x, varrho):
        return [-x[0] + varrho]

cosync.serve_edge(Lag)
"#,
    )
    .unwrap();
    let script = script.display().to_string();
    let (code, out) = check_agent(&["--edge", "--feedthrough", "--", &py, &script]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("pass: the agent follows protocol 1"), "{out}");
    let control = r#"{ mode = "internal-model", gain = 0.0 }"#;
    same_numbers(
        &g1_topology(
            built_in_vdp,
            "[edge_defaults]\ndynamics = { model = \"lag\", eta0 = [0.1] }",
            control,
        ),
        &g1_topology(
            built_in_vdp,
            &format!(
                "[edge_defaults]\ncustom = {{ command = {py:?}, args = [{script:?}], feedthrough = true, x0 = [0.1] }}"
            ),
            control,
        ),
    );
}

/// docs/python.md shows the Python example as it is (from its import on).
#[test]
fn docs_show_the_python_example_verbatim() {
    let example = std::fs::read_to_string(python_dir().join("fitzhugh_nagumo.py")).unwrap();
    let code = &example[example.find("import cosync\n").expect("the import")..];
    let docs = std::fs::read_to_string(root().join("docs/python.md")).unwrap();
    assert!(
        docs.contains(code),
        "docs/python.md does not show examples/python-agent/fitzhugh_nagumo.py as it is:\n{code}"
    );
}

/// A custom plant's `x0` of the wrong length is bad input (exit code 2), reported against the
/// field the user wrote, counting the plant's own states only (not the node controller's).
#[test]
fn custom_plant_x0_of_wrong_length_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let exe = &examples().custom_plant;
    let topology = dir.path().join("wrong-x0.toml");
    std::fs::write(
        &topology,
        format!(
            "[simulation]\nh = 0.01\nt_end = 0.1\n\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n\n[node_defaults]\nplant = {{ model = \"van-der-pol\", x0 = [0.1, 0.2] }}\ncontroller = {{ mode = \"full\" }}\nexosystem = {{ model = \"constant\", w0 = [0.1] }}\n\n[[node]]\nid = 2\nplant = {{ model = \"custom\", command = {:?}, x0 = [1.0, 0.5, 0.0] }}\n",
            exe.display().to_string()
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let ran = crate::util::run(&["run", arg(&topology), "--out", arg(&out)]);
    let err = ran.stderr();
    assert_eq!(ran.code(), Some(2), "{err}");
    assert!(
        err.contains("error: ")
            && err.contains("wrong-x0.toml:16:39: ")
            && err.contains(
                "node[2].plant.x0: expected 2 numbers (the states `v`, `w` of this plant), found 3"
            ),
        "{err}"
    );
    assert!(!out.join("summary.json").exists(), "{err}");
}

/// The σ a topology states for a custom plant must be the agent's own (its hello carries
/// `Plant::sigma()`): a different one is bad input. `check-agent` reports the agent's σ.
#[test]
fn custom_plant_sigma_must_match_the_agent() {
    let dir = tempfile::tempdir().unwrap();
    let exe = &examples().custom_plant;
    let topology = dir.path().join("sigma.toml");
    let write = |sigma: &str| {
        std::fs::write(
            &topology,
            format!(
                "[simulation]\nh = 0.01\nt_end = 0.05\n\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n\n[node_defaults]\nplant = {{ model = \"custom\", command = {:?}, sigma = {sigma} }}\ncontroller = {{ mode = \"adaptive\" }}\n",
                exe.display().to_string()
            ),
        )
        .unwrap();
    };
    write("2.0");
    let out = dir.path().join("out");
    let ran = crate::util::run(&["run", arg(&topology), "-q", "--out", arg(&out)]);
    let err = ran.stderr();
    assert_eq!(ran.code(), Some(2), "{err}");
    assert!(
        err.contains("sigma.toml:10:")
            && err.contains("node[1].plant.sigma: the topology states σ = 2, but the agent's own σ (its hello, Plant::sigma()) is 1"),
        "{err}"
    );
    write("1.0");
    let ran = crate::util::run(&["run", arg(&topology), "-q", "--out", arg(&out)]);
    assert_eq!(ran.code(), Some(0), "{}", ran.stderr());
    let ran = crate::util::run(&["check-agent", "--", arg(exe)]);
    assert!(
        ran.stdout().contains("ok    σ = 1 stated by the agent"),
        "{}",
        ran.stdout()
    );
}

/// An agent written against docs/protocol.md alone (here a shell script) whose hello declares
/// other states than the topology's `x0` has: bad input (exit code 2), against the field.
#[test]
fn custom_agent_hello_with_other_states_than_x0_is_bad_input() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let agent = dir.path().join("one-state.sh");
    std::fs::write(
        &agent,
        "#!/bin/sh\nread config\nsecret=$(printf '%s' \"$config\" | sed 's/.*\"secret\":\"\\([0-9a-f]*\\)\".*/\\1/')\nprintf '{\"protocol\":1,\"secret\":\"%s\",\"name\":\"node1\",\"states\":[\"a\"],\"outputs\":[\"y\"],\"signals\":[\"u\"],\"feedthrough\":[],\"x0\":[0.0]}\\n' \"$secret\"\nread start\n",
    )
    .unwrap();
    std::fs::set_permissions(&agent, std::fs::Permissions::from_mode(0o755)).unwrap();
    let topology = dir.path().join("states.toml");
    std::fs::write(
        &topology,
        "[simulation]\nh = 0.01\nt_end = 0.05\n\n[graph]\nnodes = 2\nedges = [{ from = 1, to = 2 }]\n\n[node_defaults]\nplant = { model = \"van-der-pol\", x0 = [0.1, 0.2] }\n\n[[node]]\nid = 1\nplant = { model = \"custom\", command = \"./one-state.sh\", x0 = [1.0, 2.0] }\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let ran = crate::util::run(&["run", arg(&topology), "-q", "--out", arg(&out)]);
    let err = ran.stderr();
    assert_eq!(ran.code(), Some(2), "{err}");
    assert!(
        err.contains("states.toml:14:")
            && err.contains(
                "node[1].plant.x0: expected 1 number (the agent declares the states a), found 2"
            ),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------------
// Custom plants in-process: the plants' executable runs the whole network in its process.

/// `run --in-process` with `topology`, `extra` arguments: exit code and stderr.
fn run_in_process(topology: &Path, out: &Path, extra: &[&str]) -> (Option<i32>, String) {
    let mut args = vec![
        "run",
        arg(topology),
        "-q",
        "--in-process",
        "--out",
        arg(out),
    ];
    args.extend_from_slice(extra);
    let (o, _) = run_coordinator(&args, &[]);
    (o.status.code(), text(&o).1)
}

#[test]
fn rust_example_in_process_gives_the_multi_process_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let topology = rust_topology(dir.path());
    let (mp, ip) = (dir.path().join("multi"), dir.path().join("in"));
    run_ok(&[
        "run",
        arg(&topology),
        "-q",
        "--steps",
        "3000",
        "--out",
        arg(&mp),
    ]);
    let (code, stderr) = run_in_process(&topology, &ip, &["--steps", "3000"]);
    assert_eq!(code, Some(0), "{stderr}");
    let summary = read_summary(&ip);
    assert_eq!(summary["mode"], "in-process", "{summary}");
    assert_eq!(summary["status"], "completed", "{summary}");
    assert_eq!(summary["steps_completed"], 3000, "{summary}");
    assert_same_bytes(&mp.join("trajectory.csv"), &ip.join("trajectory.csv"));
    // Node 4 has no x0: the agent's own initial state, as in the multi-process run.
    let (header, rows) = read_csv(&ip);
    assert_eq!(rows[0][column(&header, "node4.v")], -1.0);
}

#[test]
fn sdk_plant_in_process_gives_the_built_in_plants_bytes() {
    let exe = examples().vdp_plant.display().to_string();
    let custom = |_: usize, x0: &str| {
        format!(r#"{{ model = "custom", command = {exe:?}, params = {{ nu = 1.0 }}, x0 = {x0} }}"#)
    };
    let control = r#"{ mode = "full", gamma = 1.0 }"#;
    let dir = tempfile::tempdir().unwrap();
    let (tb, tc) = (dir.path().join("b.toml"), dir.path().join("c.toml"));
    std::fs::write(&tb, g1_topology(built_in_vdp, "", control)).unwrap();
    std::fs::write(&tc, g1_topology(custom, "", control)).unwrap();
    let (ob, oc) = (dir.path().join("b"), dir.path().join("c"));
    for (t, o) in [(&tb, &ob), (&tc, &oc)] {
        let (code, stderr) = run_in_process(t, o, &[]);
        assert_eq!(code, Some(0), "{stderr}");
    }
    assert_same_bytes(&ob.join("trajectory.csv"), &oc.join("trajectory.csv"));
}

#[test]
fn in_process_refuses_what_one_sdk_executable_cannot_run() {
    let dir = tempfile::tempdir().unwrap();
    let (fhn, vdp, lag) = (
        examples().custom_plant.display().to_string(),
        examples().vdp_plant.display().to_string(),
        examples().lag_edge.display().to_string(),
    );
    let script = |name: &str, body: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, format!("#!/bin/sh\n{body}\n")).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
        path.display().to_string()
    };
    let not_sdk = script(
        "other-agent",
        "read line; echo 'error: this is no cosync::sdk agent' >&2; exit 2",
    );
    let control = r#"{ mode = "full", gamma = 1.0 }"#;
    let plant = |exe: String, params: &'static str| {
        move |_: usize, x0: &str| {
            format!(r#"{{ model = "custom", command = {exe:?}, params = {params}, x0 = {x0} }}"#)
        }
    };
    let two = |i: usize, x0: &str| {
        let exe = if i == 1 { &vdp } else { &fhn };
        format!(r#"{{ model = "custom", command = {exe:?}, params = {{}}, x0 = {x0} }}"#)
    };
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "two",
            g1_topology(two, "", control),
            vec![
                "node[2].plant.command",
                "node[1].plant.command",
                "another executable",
            ],
        ),
        (
            "edge",
            g1_topology(
                built_in_vdp,
                &format!("[edge_defaults]\ncustom = {{ command = {lag:?}, feedthrough = true }}"),
                r#"{ mode = "internal-model", gain = 0.0 }"#,
            ),
            vec!["custom edge", "multi-process only", "custom.command"],
        ),
        (
            "not-sdk",
            g1_topology(plant(not_sdk, "{}"), "", control),
            vec![
                "exited with code 2",
                "this is no cosync::sdk agent",
                "without --in-process",
            ],
        ),
        (
            "params",
            g1_topology(plant(fhn.clone(), "{ epsilon = 1.0 }"), "", control),
            vec!["node1: error: params: unknown key `epsilon`"],
        ),
    ];
    for (name, topology, expect) in cases {
        let (t, o) = (
            dir.path().join(format!("{name}.toml")),
            dir.path().join(name),
        );
        std::fs::write(&t, topology).unwrap();
        let (code, stderr) = run_in_process(&t, &o, &[]);
        assert_eq!(code, Some(2), "{name}: {stderr}");
        for e in expect {
            assert!(stderr.contains(e), "{name}: no {e:?} in:\n{stderr}");
        }
        assert!(
            !o.join("trajectory.csv").exists(),
            "{name}: results written"
        );
    }
}

/// A custom plant whose derivative overflows (a stiff ε with h = 0.01) stops the in-process
/// run where it stops the multi-process one, naming the participant, variable, step and
/// stage, with the same rows before it.
#[test]
fn custom_plant_blowing_up_stops_both_modes_at_the_same_place() {
    let dir = tempfile::tempdir().unwrap();
    let stiff = std::fs::read_to_string(rust_topology(dir.path()))
        .unwrap()
        .replace("eps = 0.08", "eps = 1000.0");
    let topology = dir.path().join("stiff.toml");
    std::fs::write(&topology, stiff).unwrap();
    let (mp, ip) = (dir.path().join("multi"), dir.path().join("in"));
    let (o, _) = run_coordinator(&["run", arg(&topology), "-q", "--out", arg(&mp)], &[]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o).1);
    let (code, stderr) = run_in_process(&topology, &ip, &[]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("node1: d/dt v is inf at step "), "{stderr}");
    let (sm, si) = (read_summary(&mp), read_summary(&ip));
    for key in ["status", "steps_completed", "failed_participant"] {
        assert_eq!(sm[key], si[key], "{key}: {sm:#} vs {si:#}");
    }
    assert_eq!(si["status"], "failed");
    assert_eq!(sm["failed_at"]["step"], si["failed_at"]["step"]);
    assert_eq!(sm["failed_at"]["stage"], si["failed_at"]["stage"]);
    assert_same_bytes(&mp.join("trajectory.csv"), &ip.join("trajectory.csv"));
}

/// Ctrl-C during an in-process run of custom plants: the coordinator closes the agent's
/// stdin, the agent stops at the next step boundary and says so, the summary says
/// `interrupted` with the steps done, the rows so far are kept and the agent is gone.
#[test]
fn sigint_stops_an_in_process_run_of_custom_plants_at_a_step_boundary() {
    let dir = tempfile::tempdir().unwrap();
    let topology = rust_topology(dir.path());
    let out = dir.path().join("out");
    // Far more steps than the test waits for: it is interrupted long before its end.
    let mut child = coordinator()
        .args([
            "run",
            arg(&topology),
            "-q",
            "--in-process",
            "--out",
            arg(&out),
        ])
        .args(["--steps", "2000000000", "--record-every", "1000"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the coordinator");
    let pid = child.id();
    let deadline = Instant::now() + Duration::from_secs(120);
    let rows =
        || std::fs::read_to_string(out.join("trajectory.csv")).map_or(0, |t| t.lines().count());
    while rows() < 3 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the coordinator ended early"
        );
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("no rows after 120 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let agents = crate::util::children_of(pid);
    assert_eq!(agents.len(), 1, "one agent computes the run: {agents:?}");
    let pid_t = rustix::process::Pid::from_raw(pid as i32).expect("a pid");
    rustix::process::kill_process(pid_t, rustix::process::Signal::INT).expect("SIGINT");
    let ended = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("the coordinator did not stop after SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut stderr);
    }
    assert_eq!(ended.code(), Some(130), "{stderr}");
    crate::util::assert_pids_gone(&agents);
    let summary = read_summary(&out);
    assert_eq!(summary["status"], "interrupted", "{summary:#}");
    assert_eq!(summary["mode"], "in-process", "{summary:#}");
    let k = summary["steps_completed"]
        .as_u64()
        .expect("steps_completed");
    let (_, rows) = read_csv(&out);
    // Stopped at a step boundary: the last row is the last recorded step before it.
    let last_t = rows.last().expect("rows")[0];
    assert_eq!(last_t, ((k - 1) / 1000 * 1000) as f64 * 0.01, "{summary:#}");
}

/// A Python agent's run resumed from a checkpoint (`first_step` and `x0` of its
/// configuration, docs/protocol.md §2) writes the rows of the run that never stopped.
#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_resume_from_a_checkpoint_is_byte_identical() {
    python();
    let dir = tempfile::tempdir().unwrap();
    let topology = python_dir().join("topology.toml");
    let (full, part, resumed) = (
        dir.path().join("full"),
        dir.path().join("part"),
        dir.path().join("resumed"),
    );
    run_ok(&[
        "run",
        arg(&topology),
        "-q",
        "--steps",
        "3000",
        "--out",
        arg(&full),
    ]);
    run_ok(&[
        "run",
        arg(&topology),
        "-q",
        "--steps",
        "2000",
        "--checkpoint-every",
        "1000",
        "--out",
        arg(&part),
    ]);
    let ckpt = part.join("checkpoint-1000.bin");
    run_ok(&[
        "run",
        arg(&topology),
        "-q",
        "--steps",
        "3000",
        "--resume",
        arg(&ckpt),
        "--out",
        arg(&resumed),
    ]);
    let text = |d: &Path| std::fs::read_to_string(d.join("trajectory.csv")).unwrap();
    let (all, tail) = (text(&full), text(&resumed));
    let rows = tail.split_once('\n').map_or("", |(_, r)| r);
    assert!(
        !rows.is_empty() && all.ends_with(rows),
        "resumed rows differ"
    );
    assert_eq!(rows.lines().count(), 200);
}

/// The Python example's topology in `dir` (its wrapper by absolute path), every plant's
/// topology `sigma` replaced by `sigma`.
fn python_topology_with_sigma(dir: &Path, sigma: &str) -> PathBuf {
    let text = std::fs::read_to_string(python_dir().join("topology.toml")).unwrap();
    let wrapper = python_dir().join("run-agent.sh").display().to_string();
    let text = text
        .replace("\"./run-agent.sh\"", &format!("\"{wrapper}\""))
        .replace("sigma = 1.0", &format!("sigma = {sigma}"));
    let file = dir.join("python.toml");
    std::fs::write(&file, text).unwrap();
    file
}

/// Without `COSYNC_PYTHON`, and a `python3` that cannot import cosync, the Python
/// example's wrapper says what to set instead of a ModuleNotFoundError.
#[test]
fn python_agent_without_cosync_python_says_how_to_set_it() {
    let dir = tempfile::tempdir().unwrap();
    // A python3 first on PATH that has no cosync (whatever the machine's has).
    let bin = dir.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    let fake = bin.join("python3");
    std::fs::write(&fake, "#!/bin/sh\nexit 1\n").unwrap();
    std::fs::set_permissions(&fake, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let topology = python_topology_with_sigma(dir.path(), "1.0");
    let out = dir.path().join("out");
    let ran = coordinator()
        .env_remove("COSYNC_PYTHON")
        .env("PATH", &path)
        .args([
            "run",
            arg(&topology),
            "-q",
            "--steps",
            "5",
            "--out",
            arg(&out),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let (_, err) = text(&ran);
    assert_ne!(ran.status.code(), Some(0), "{err}");
    assert!(
        err.contains("COSYNC_PYTHON is not set") && err.contains("export COSYNC_PYTHON="),
        "{err}"
    );
    assert!(!err.contains("ModuleNotFoundError"), "{err}");
}

/// A Python plant declaring σ = 1 against a topology stating σ = 0.5 is refused, as a Rust
/// SDK plant is; with σ = 1 the Python plants serve `--in-process` (the coordinator starts
/// the script once and it runs the whole network on the SDK's in-process path), giving the
/// Rust example's multi-process bytes.
#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_sigma_is_checked_and_in_process_gives_the_rust_examples_bytes() {
    python();
    let dir = tempfile::tempdir().unwrap();
    let topology = python_topology_with_sigma(dir.path(), "0.5");
    let out = dir.path().join("sigma");
    let (o, _) = run_coordinator(
        &[
            "run",
            arg(&topology),
            "-q",
            "--steps",
            "5",
            "--out",
            arg(&out),
        ],
        &[],
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("the topology states σ = 0.5, but the agent's own σ"),
        "{err}"
    );
    let topology = python_topology_with_sigma(dir.path(), "1.0");
    let (code, err) = run_in_process(&topology, &dir.path().join("in"), &["--steps", "3000"]);
    assert_eq!(code, Some(0), "{err}");
    let rs = dir.path().join("rust");
    run_ok(&[
        "run",
        arg(&rust_topology(dir.path())),
        "-q",
        "--steps",
        "3000",
        "--out",
        arg(&rs),
    ]);
    assert_same_bytes(
        &rs.join("trajectory.csv"),
        &dir.path().join("in/trajectory.csv"),
    );
    let summary = read_summary(&dir.path().join("in"));
    assert_eq!(summary["mode"], "in-process", "{summary}");
}

/// `PATH` with the directory of `python` first: `pip install --no-build-isolation` runs the
/// venv's `maturin` by name.
fn with_python_bin(python: &Path) -> String {
    let bin = python.parent().map(Path::to_path_buf).unwrap_or_default();
    format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    )
}
