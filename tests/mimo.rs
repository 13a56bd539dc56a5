//! q-dimensional outputs. A q = 2 network whose plants, exosystems and
//! controllers are block-diagonal copies of two q = 1 networks computes, channel by channel,
//! exactly (bit for bit) the two q = 1 runs, in process and multi-process; the two q = 2
//! scenarios of `topologies/` synchronize with V (W) non-increasing, and both run modes write
//! the same bytes; a network whose plants differ in q is bad input.

use std::path::Path;

use crate::util::{
    arg, assert_same_bytes, column, read_csv, read_summary, run, run_ok, summary_f64, topology,
};

/// Four nodes; edges 1-2, 2-3, 3-4, 4-1, 1-3 (edge 1 a lag, edge 2 a static controller).
const GRAPH: &str = r#"
[simulation]
h = 0.01
t_end = 3.0
record_every = 1
seed = 1

[graph]
nodes = 4
edges = [
  { from = 1, to = 2 },
  { from = 2, to = 3, weight = 0.5 },
  { from = 3, to = 4 },
  { from = 4, to = 1, weight = 2.0 },
  { from = 1, to = 3 },
]

[node_defaults]
controller = { mode = "internal-model", gain = 1.0 }
"#;

/// Channel 1's plant x0, exosystem w0 (harmonic, m = 2) and edge-1 η0 per node.
const X_A: [[f64; 2]; 4] = [[0.3, -1.1], [1.7, 0.25], [-0.9, 0.6], [0.05, -1.4]];
const W_A: [[f64; 2]; 4] = [[0.5, -0.2], [-0.7, 0.9], [0.1, 0.3], [1.2, -0.4]];
/// Channel 2's plant x0 and exosystem w0 (constant, m = 1).
const X_B: [[f64; 2]; 4] = [[-0.6, 0.8], [1.1, -0.35], [0.45, 1.3], [-1.25, -0.15]];
const W_B: [f64; 4] = [0.4, -0.8, 0.25, 0.6];
const ETA: [f64; 2] = [0.7, -0.3];

const PHI: &str = r#"phi = { kind = "cubic", c3 = 0.3333333333333333, c1 = -1.0 }"#;

fn list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// One of the two q = 1 networks (`channel` 0: harmonic disturbances and A = [[0, 1], [-1, 0]];
/// 1: constant disturbances and A = [[0, 2], [-2, -0.1]]), or (`channel` = None) the q = 2
/// network whose every model is the block-diagonal copy of both.
fn network(channel: Option<usize>) -> String {
    let mut s = String::from(GRAPH);
    for i in 0..4 {
        let (plant, exo) = match channel {
            Some(0) => (
                format!(
                    r#"{{ model = "lure", a = [[0.0, 1.0], [-1.0, 0.0]], b = [0.0, 1.0], c = [0.0, 1.0], {PHI}, x0 = {} }}"#,
                    list(&X_A[i])
                ),
                format!(
                    r#"{{ model = "harmonic", omega = 1.0, w0 = {} }}"#,
                    list(&W_A[i])
                ),
            ),
            Some(_) => (
                format!(
                    r#"{{ model = "lure", a = [[0.0, 2.0], [-2.0, -0.1]], b = [0.0, 1.0], c = [0.0, 1.0], {PHI}, x0 = {} }}"#,
                    list(&X_B[i])
                ),
                format!(r#"{{ model = "constant", w0 = [{:?}] }}"#, W_B[i]),
            ),
            None => {
                let x: Vec<f64> = X_A[i].iter().chain(&X_B[i]).copied().collect();
                let w = [W_A[i][0], W_A[i][1], W_B[i]];
                (
                    format!(
                        r#"{{ model = "lure", a = [[0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 2.0], [0.0, 0.0, -2.0, -0.1]], b = [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]], c = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]], {PHI}, x0 = {} }}"#,
                        list(&x)
                    ),
                    format!(
                        r#"{{ model = "linear", s = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]], r = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], w0 = {} }}"#,
                        list(&w)
                    ),
                )
            }
        };
        s.push_str(&format!(
            "\n[[node]]\nid = {}\nplant = {plant}\nexosystem = {exo}\n",
            i + 1
        ));
    }
    let eta = match channel {
        Some(c) => list(&ETA[c..=c]),
        None => list(&ETA),
    };
    s.push_str(&format!(
        "\n[[edge]]\nid = 1\ndynamics = {{ model = \"lag\", eta0 = {eta} }}\n\n[[edge]]\nid = 2\ncontroller = {{ mode = \"static\", gain = 0.5 }}\n"
    ));
    s
}

fn run_dir(topo: &Path, out: &Path, in_process: bool) {
    let mut args = vec!["run", arg(topo), "-q", "--out", arg(out)];
    if in_process {
        args.push("--in-process");
    } else {
        args.extend(["--stage-timeout", "60"]);
    }
    run_ok(&args);
}

/// The q = 2 column of a q = 1 column: `y` → `y<c>`, `x<k>` → `x<k + 2c>` (channel 1's
/// states follow channel 0's), `xi<k>` → `xi<k + 2c>` (its ξ follows the harmonic's two),
/// `w<k>` likewise, and every other quantity (`u`, `rho`, `d`, `eta`, `v`, `varrho`) its
/// channel's numbered name.
fn mimo_name(name: &str, channel: usize) -> String {
    let (who, what) = name.split_once('.').expect("participant.quantity");
    let shifted =
        |base: &str, k: &str| format!("{base}{}", k.parse::<usize>().unwrap() + 2 * channel);
    let q2 = match what {
        w if w.starts_with("xi") => shifted("xi", &w[2..]),
        w if w.starts_with('x') => shifted("x", &w[1..]),
        w if w.starts_with('w') => shifted("w", &w[1..]),
        w => format!("{w}{}", channel + 1),
    };
    format!("{who}.{q2}")
}

#[test]
fn a_block_diagonal_q2_network_is_its_two_q1_networks_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: String| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let (ta, tb, tm) = (
        write("channel1.toml", network(Some(0))),
        write("channel2.toml", network(Some(1))),
        write("mimo.toml", network(None)),
    );
    let outs: Vec<_> = (0..4).map(|_| tempfile::tempdir().unwrap()).collect();
    run_dir(&ta, outs[0].path(), true);
    run_dir(&tb, outs[1].path(), true);
    run_dir(&tm, outs[2].path(), true);
    run_dir(&tm, outs[3].path(), false);
    assert_same_bytes(
        &outs[2].path().join("trajectory.csv"),
        &outs[3].path().join("trajectory.csv"),
    );
    assert_eq!(read_summary(outs[3].path())["mode"], "multi-process");

    let (hm, rm) = read_csv(outs[2].path());
    for (c, out) in outs[..2].iter().enumerate() {
        let (h1, r1) = read_csv(out.path());
        assert_eq!(r1.len(), rm.len());
        assert_eq!(r1.len(), 301);
        for (k, name) in h1.iter().enumerate().skip(1) {
            let km = column(&hm, &mimo_name(name, c));
            for (row, (a, b)) in r1.iter().zip(&rm).enumerate() {
                assert_eq!(
                    a[k].to_bits(),
                    b[km].to_bits(),
                    "row {row}: channel {} column {name} = {} but the q = 2 run's {} = {}",
                    c + 1,
                    a[k],
                    hm[km],
                    b[km]
                );
            }
        }
        // Every q = 2 column is some channel's: the widths add up (less the shared `t`).
        assert!(h1.len() > 10);
    }
    let (h1, _) = read_csv(outs[0].path());
    let (h2, _) = read_csv(outs[1].path());
    assert_eq!(hm.len(), h1.len() + h2.len() - 1, "{hm:?}");
}

/// Multi-process and in-process runs of a q = 2 scenario over `steps` steps write the same
/// bytes.
fn both_modes_agree(name: &str, steps: &str) {
    let topo = topology(name);
    let (mp, ip) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    for (out, extra) in [(&mp, "--stage-timeout"), (&ip, "--in-process")] {
        let mut args = vec!["run", arg(&topo), "--steps", steps, "-q", "--out"];
        args.push(arg(out.path()));
        args.push(extra);
        if extra == "--stage-timeout" {
            args.push("60");
        }
        run_ok(&args);
    }
    assert_same_bytes(
        &mp.path().join("trajectory.csv"),
        &ip.path().join("trajectory.csv"),
    );
    assert_eq!(read_summary(mp.path())["mode"], "multi-process");
}

/// The scenario's full horizon in process: both channels synchronize and the proof's
/// Lyapunov function (V or W, in its ⊗ I_q form) never grows beyond integration error.
fn synchronizes(name: &str, lyapunov: &str) {
    let topo = topology(name);
    let out = tempfile::tempdir().unwrap();
    run_ok(&[
        "run",
        arg(&topo),
        "--in-process",
        "-q",
        "--out",
        arg(out.path()),
    ]);
    let s = read_summary(out.path());
    assert_eq!(s["status"], "completed", "{s:#}");
    let (header, rows) = read_csv(out.path());
    for ch in 1..=2 {
        column(&header, &format!("node6.y{ch}"));
        column(&header, &format!("node1.u{ch}"));
    }
    // max_i ‖y_i - ȳ‖ at the first and the last record.
    let err = |row: &[f64]| {
        let y: Vec<[f64; 2]> = (1..=6)
            .map(|i| [1, 2].map(|c| row[column(&header, &format!("node{i}.y{c}"))]))
            .collect();
        let mean = [0, 1].map(|c| y.iter().map(|v| v[c]).sum::<f64>() / 6.0);
        y.iter()
            .map(|v| ((v[0] - mean[0]).powi(2) + (v[1] - mean[1]).powi(2)).sqrt())
            .fold(0.0, f64::max)
    };
    let (first, last) = (err(&rows[0]), err(rows.last().unwrap()));
    assert!(first > 0.5, "initial sync error {first}");
    assert!(last < 0.05 * first, "sync error {first} → {last}");
    let final_err = summary_f64(&s, "sync_error_final");
    assert!(
        (final_err - last).abs() <= 1e-12 * (1.0 + last),
        "{final_err} vs {last}"
    );
    let l = &s["lyapunov"];
    assert_eq!(l["kind"], lyapunov, "{s:#}");
    let inc = l["max_increase"].as_f64().unwrap();
    let v0 = l["initial"].as_f64().unwrap();
    assert!(inc <= 1e-6 * v0, "{lyapunov} grows by {inc} (V(0) = {v0})");
    assert!(l["final"].as_f64().unwrap() < v0);
    // The figures show every channel: one panel per channel of y (and u, ρ, d).
    run_ok(&["plot", arg(out.path())]);
    for fig in ["y", "error", "control", "disturbance"] {
        let svg = std::fs::read_to_string(out.path().join(format!("plots/{fig}.svg"))).unwrap();
        assert!(svg.contains(",₂"), "{fig}.svg has no channel-2 panel");
    }
}

#[test]
fn mimo_theorem1_synchronizes_with_v_non_increasing() {
    synchronizes("mimo-theorem1", "theorem1");
}

#[test]
fn mimo_theorem2_synchronizes_with_w_non_increasing() {
    synchronizes("mimo-theorem2", "theorem2");
}

#[test]
fn mimo_scenarios_are_byte_identical_in_both_run_modes() {
    both_modes_agree("mimo-theorem1", "200");
    both_modes_agree("mimo-theorem2", "100");
}

#[test]
fn plants_of_different_output_dimensions_are_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    // Node 3 gets a q = 1 plant.
    let mut lines: Vec<String> = network(None).lines().map(String::from).collect();
    let at = lines.iter().position(|l| l == "id = 3").unwrap() + 1;
    assert!(lines[at].starts_with("plant = "));
    lines[at] = r#"plant = { model = "van-der-pol", x0 = [0.0, 1.0] }"#.into();
    let text = lines.join("\n");
    let p = dir.path().join("mixed.toml");
    std::fs::write(&p, &text).unwrap();
    let ran = run(&["check", arg(&p)]);
    assert_eq!(ran.code(), Some(2), "{}", ran.stderr());
    let err = ran.stderr();
    assert!(err.contains("mixed.toml:"), "{err}");
    assert!(err.contains("node[3].plant"), "{err}");
}

/// The agents of `topologies/mimo-theorem1.toml` with explicit initial states, each plant
/// the built-in `lure` (`custom = None`) or the SDK's `LureQ2` executable at `custom`.
fn theorem1_agents(custom: Option<&Path>) -> String {
    let file = std::fs::read_to_string(topology("mimo-theorem1")).unwrap();
    let builtin = file
        .lines()
        .find(|l| l.starts_with("plant = "))
        .unwrap()
        .replace("x0 = { uniform = [-2.0, 2.0] }", "x0 = X0");
    let mut text: String = file
        .lines()
        .filter(|l| !l.starts_with("plant = "))
        .map(|l| format!("{l}\n"))
        .collect();
    text = text.replace("t_end = 30.0", "t_end = 2.0");
    for i in 0..6 {
        let x0: Vec<f64> = (0..4)
            .map(|k| ((i * 4 + k) as f64 * 0.37).sin() * 1.5)
            .collect();
        let plant = match custom {
            None => builtin.replace("X0", &list(&x0)),
            Some(exe) => format!(
                r#"plant = {{ model = "custom", command = "{}", outputs = 2, x0 = {} }}"#,
                exe.display(),
                list(&x0)
            ),
        };
        text.push_str(&format!("\n[[node]]\nid = {}\n{plant}\n", i + 1));
    }
    text
}

#[test]
fn a_q2_sdk_plant_matches_the_builtin_lure_plant_bit_for_bit() {
    let exe = &crate::util::examples().lure_q2_plant;
    let dir = tempfile::tempdir().unwrap();
    let (tb, tc) = (dir.path().join("builtin.toml"), dir.path().join("sdk.toml"));
    std::fs::write(&tb, theorem1_agents(None)).unwrap();
    std::fs::write(&tc, theorem1_agents(Some(exe))).unwrap();
    let outs: Vec<_> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    run_dir(&tb, outs[0].path(), true);
    run_dir(&tc, outs[1].path(), false);
    run_dir(&tc, outs[2].path(), true);
    let (header, rows) = read_csv(outs[0].path());
    column(&header, "node6.y2");
    assert_eq!(rows.len(), 21);
    for out in &outs[1..] {
        assert_same_bytes(
            &outs[0].path().join("trajectory.csv"),
            &out.path().join("trajectory.csv"),
        );
    }
}

#[test]
fn a_custom_plant_declaring_other_outputs_than_the_network_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let text = theorem1_agents(Some(Path::new("/bin/true"))).replacen("outputs = 2, ", "", 1);
    let p = dir.path().join("q.toml");
    std::fs::write(&p, text).unwrap();
    let ran = run(&["check", arg(&p)]);
    assert_eq!(ran.code(), Some(2), "{}", ran.stderr());
    assert!(ran.stderr().contains("q.toml:"), "{}", ran.stderr());
    assert!(ran.stderr().contains("q = 1"), "{}", ran.stderr());
}

/// The q = 2 Lur'e plant in Python (examples/python-agent/lure_q2.py) against the built-in:
/// the same bytes, multi-process and with the Python agent serving an in-process run.
#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_q2_lure_plant_matches_the_builtin_bit_for_bit() {
    let py = crate::agents::python();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/python-agent/lure_q2.py");
    let dir = tempfile::tempdir().unwrap();
    let (tb, tp) = (
        dir.path().join("builtin.toml"),
        dir.path().join("python.toml"),
    );
    std::fs::write(&tb, theorem1_agents(None)).unwrap();
    let text = theorem1_agents(Some(py)).replace(
        "outputs = 2,",
        &format!("args = [\"{}\"], outputs = 2,", script.display()),
    );
    std::fs::write(&tp, text).unwrap();
    let (ob, op, oi) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    run_dir(&tb, ob.path(), true);
    run_dir(&tp, op.path(), false);
    run_dir(&tp, oi.path(), true);
    for python in [&op, &oi] {
        assert_same_bytes(
            &ob.path().join("trajectory.csv"),
            &python.path().join("trajectory.csv"),
        );
    }
}

/// `check` on q = 2: the Lur'e conditions as matrix equations and H by block rows; a P that
/// does not satisfy `P B_p = Cᵀ` (an n×q equation) fails.
#[test]
fn check_states_the_matrix_lure_conditions_and_h_block_rows() {
    let ran = run(&["check", arg(&topology("mimo-theorem2"))]);
    let out = ran.stdout();
    assert_eq!(ran.code(), Some(0), "{out}\n{}", ran.stderr());
    assert!(out.contains("lure (n = 4, q = 2)"), "{out}");
    assert!(out.contains("(PB = Cᵀ holds)"), "{out}");
    assert!(out.contains("H = (B⁺ ⊗ I)R (16×24"), "{out}");
    assert!(out.contains("H_8.2"), "{out}");
    assert!(out.contains("result: Theorem 2"), "{out}");
    let dir = tempfile::tempdir().unwrap();
    let bad = std::fs::read_to_string(topology("mimo-theorem1"))
        .unwrap()
        .replace("[0.0, 0.0, 0.0, 1.0]], x0", "[0.0, 0.0, 0.0, 2.0]], x0");
    let p = dir.path().join("bad-p.toml");
    std::fs::write(&p, bad).unwrap();
    let ran = run(&["check", arg(&p)]);
    let out = ran.stdout();
    assert!(out.contains("(PB ≠ Cᵀ fails)"), "{out}");
}
