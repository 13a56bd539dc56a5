//! FMUs as blocks in a topology (`[[block]] kind = "fmu"`, docs/fmi.md "FMUs as blocks"): a
//! source → gain → lag → sensor chain of test FMUs (tests/fmus/blocks.c) drives two
//! integrator plants; both run modes give the same bytes (FMI 2.0 and 3.0), the same chain of
//! built-in blocks agrees, and bad FMU blocks exit 2 naming the file, line and variable.
//! Compiled with the cargo feature `fmi` (tests/tests.rs).

use std::path::Path;

use crate::fmu::fmus;
use crate::util::{arg, assert_same_bytes, column, read_csv, run, run_ok};

/// Two integrators `ẋ = u` on a plain edge (no controllers: the network adds nothing to u),
/// node 1 driven by the chain's end, node 2 by the lag; `{chain}` holds the blocks.
fn network(chain: &str) -> String {
    format!(
        r#"name = "fmu-chain"
[simulation]
h = 0.01
t_end = 2.0
record_every = 1
[graph]
nodes = 2
edges = [{{ from = 1, to = 2, weight = 1.0 }}]
[node_defaults]
plant = {{ model = "equations", states = ["x"], f = ["u"], y = "x", x0 = [0.0] }}
{chain}
[[connection]]
from = "meas.y"
to = "node1.u"

[[connection]]
from = "filt.y"
to = "node2.u"
"#
    )
}

/// The chain as FMU blocks of FMI version `v` ("2" or "3").
fn fmu_chain(v: &str) -> String {
    let f = |name: &str| fmus().join(format!("{name}{v}.fmu")).display().to_string();
    format!(
        r#"
[[block]]
name = "src"
kind = "fmu"
path = "{}"
outputs = ["y"]
parameters = {{ amplitude = 1.5, omega = 2.0 }}

[[block]]
name = "amp"
kind = "fmu"
path = "{}"
inputs = ["u"]
outputs = ["y"]
parameters = {{ k = 3.0 }}

[[block]]
name = "filt"
kind = "fmu"
path = "{}"
inputs = ["u"]
outputs = ["y"]
parameters = {{ tau = 0.5 }}

[[block]]
name = "meas"
kind = "fmu"
path = "{}"
inputs = ["u"]
outputs = ["y"]
parameters = {{ offset = 0.1 }}

[[connection]]
from = "src.y"
to = "amp.u"

[[connection]]
from = "amp.y"
to = "filt.u"

[[connection]]
from = "filt.y"
to = "meas.u"
"#,
        f("source"),
        f("gain"),
        f("lag"),
        f("sensor")
    )
}

/// The same chain of built-in blocks: the sensor's `u + offset` as a sum with a constant
/// (a step from 0.1 to 0.1), the lag's start value 0.25 as the FMU's.
const BUILT_IN_CHAIN: &str = r#"
[[block]]
name = "src"
kind = "sine"
amplitude = 1.5
omega = 2.0

[[block]]
name = "amp"
kind = "gain"
k = 3.0

[[block]]
name = "filt"
kind = "lag"
tau = 0.5
x0 = [0.25]

[[block]]
name = "offset"
kind = "step"
at = 0.0
before = 0.1
after = 0.1

[[block]]
name = "meas"
kind = "sum"
weights = [1.0, 1.0]

[[connection]]
from = "src.y"
to = "amp.u"

[[connection]]
from = "amp.y"
to = "filt.u"

[[connection]]
from = "filt.y"
to = "meas.u1"

[[connection]]
from = "offset.y"
to = "meas.u2"
"#;

fn go(t: &Path, out: &Path, in_process: bool) {
    let mut args = vec!["run", arg(t), "-q", "--out", arg(out)];
    if in_process {
        args.push("--in-process");
    }
    run_ok(&args);
}

/// The columns both chains record.
const COLUMNS: [&str; 8] = [
    "src.y", "amp.y", "filt.x", "filt.y", "meas.y", "node1.x", "node2.x", "node1.u",
];

#[test]
fn an_fmu_chain_drives_the_network_the_same_in_both_modes_and_as_built_in_blocks() {
    let d = tempfile::tempdir().unwrap();
    let built_in = d.path().join("built-in.toml");
    std::fs::write(&built_in, network(BUILT_IN_CHAIN)).unwrap();
    go(&built_in, &d.path().join("built-in"), false);
    let (hb, rows_b) = read_csv(&d.path().join("built-in"));
    for v in ["2", "3"] {
        let t = d.path().join(format!("fmu{v}.toml"));
        std::fs::write(&t, network(&fmu_chain(v))).unwrap();
        let (mp, ip) = (
            d.path().join(format!("mp{v}")),
            d.path().join(format!("ip{v}")),
        );
        go(&t, &mp, false);
        go(&t, &ip, true);
        assert_same_bytes(&mp.join("trajectory.csv"), &ip.join("trajectory.csv"));
        let (h, rows) = read_csv(&mp);
        assert_eq!(rows.len(), 201, "FMI {v}");
        assert_eq!(rows.len(), rows_b.len());
        let mut worst = 0.0f64;
        for name in COLUMNS {
            let (c, cb) = (column(&h, name), column(&hb, name));
            for (k, (r, rb)) in rows.iter().zip(&rows_b).enumerate() {
                // The FMUs compute what the built-in blocks do in the same operations; only
                // the sine is C's (libm) against Rust's, so agreement is to rounding.
                let diff = (r[c] - rb[cb]).abs();
                assert!(
                    diff <= 1e-12 * (1.0 + rb[cb].abs()),
                    "FMI {v}, row {k}, {name}: FMU {} vs built-in {}",
                    r[c],
                    rb[cb]
                );
                worst = worst.max(diff);
            }
        }
        eprintln!("FMI {v}: largest difference to the built-in chain {worst:e}");
        // `check` lists the FMU blocks with their connectors (it exits 1: open-loop
        // integrators do not synchronise, which the paper's result judges).
        let report = run(&["check", arg(&t)]).stdout();
        assert!(
            report.contains(&format!(
                "amp (FMU {}, inputs u, outputs y)",
                fmus().join(format!("gain{v}.fmu")).display()
            )),
            "{report}"
        );
        // The chain computes: at t = 0 the lag holds its start value and the sensor adds 0.1.
        let (t0, meas, filt) = (&rows[0], column(&h, "meas.y"), column(&h, "filt.x"));
        assert_eq!(t0[filt], 0.25);
        assert_eq!(t0[meas], 0.25 + 0.1);
        let (src, amp) = (column(&h, "src.y"), column(&h, "amp.y"));
        let tc = column(&h, "t");
        for r in &rows {
            assert!((r[src] - 1.5 * (2.0 * r[tc]).sin()).abs() < 1e-14);
            assert_eq!(r[amp], 3.0 * r[src]);
        }
        // node 1 integrates the sensor's output: it moved.
        assert!(rows[200][column(&h, "node1.x")].abs() > 0.1);
    }
}

/// The line (1-based) of the first occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> usize {
    let at = text
        .find(needle)
        .unwrap_or_else(|| panic!("{needle:?} in the topology"));
    text[..at].lines().count() + usize::from(text[..at].ends_with('\n'))
}

/// The FMI 2.0 chain with `edit` applied must be refused by `run` and by `check` with exit
/// 2, naming `bad.toml:<line of marker>` and every one of `wanted`.
fn refused(edit: &dyn Fn(&str) -> String, marker: &str, wanted: &[&str]) {
    let d = tempfile::tempdir().unwrap();
    let t = d.path().join("bad.toml");
    let text = edit(&network(&fmu_chain("2")));
    std::fs::write(&t, &text).unwrap();
    let line = format!("bad.toml:{}:", line_of(&text, marker));
    let out = d.path().join("out");
    for args in [
        vec!["run", arg(&t), "-q", "--out", arg(&out)],
        vec!["check", arg(&t)],
    ] {
        let ran = run(&args);
        let err = ran.stderr();
        assert_eq!(ran.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(&line), "{line:?} not in:\n{err}");
        for w in wanted {
            assert!(err.contains(w), "{w:?} not in:\n{err}");
        }
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(!out.exists(), "a refused run wrote {}", out.display());
}

#[test]
fn bad_fmu_blocks_exit_2_naming_the_file_line_and_variable() {
    let swap = |a: String, b: String| move |t: &str| t.replacen(&a, &b, 1);
    let s = |x: &str| x.to_string();
    // A connector the FMU does not have (the connection names it, so the core accepts it).
    refused(
        &|t: &str| {
            t.replacen(
                "outputs = [\"y\"]\nparameters = { amplitude",
                "outputs = [\"w\"]\nparameters = { amplitude",
                1,
            )
            .replacen("from = \"src.y\"", "from = \"src.w\"", 1)
        },
        "[\"w\"]",
        &[
            "block[1].outputs[1]",
            "source2.fmu",
            "output connector `w`",
            "no variable `w`",
        ],
    );
    // A connection into an FMU output: the block's inputs are the names it lists.
    refused(
        &swap(s("to = \"filt.u\""), s("to = \"amp.y\"")),
        "to = \"amp.y\"",
        &[
            "connection[2].to",
            "block `amp` has no input `y` (its inputs: `u`)",
        ],
    );
    // An FMU output listed as an input.
    refused(
        &|t: &str| {
            t.replacen(
                "inputs = [\"u\"]\noutputs = [\"y\"]\nparameters = { k",
                "inputs = [\"y\"]\noutputs = [\"yy\"]\nparameters = { k",
                1,
            )
            .replacen("to = \"amp.u\"", "to = \"amp.y\"", 1)
            .replacen("from = \"amp.y\"", "from = \"amp.yy\"", 1)
        },
        "[\"y\"]\noutputs = [\"yy\"]",
        &[
            "block[2].inputs[1]",
            "gain2.fmu",
            "variable `y` has causality \"output\", expected \"input\"",
        ],
    );
    // A non-real connector (the sensor's Integer input `count`).
    refused(
        &|t: &str| {
            t.replacen(
                "inputs = [\"u\"]\noutputs = [\"y\"]\nparameters = { offset",
                "inputs = [\"u\", \"count\"]\noutputs = [\"y\"]\nparameters = { offset",
                1,
            ) + "\n[[connection]]\nfrom = \"src.y\"\nto = \"meas.count\"\n"
        },
        "\"count\"]",
        &[
            "block[4].inputs[2]",
            "sensor2.fmu",
            "`count` is Integer, expected a real variable",
        ],
    );
    // A parameter that is not one.
    refused(
        &swap(s("{ k = 3.0 }"), s("{ kk = 3.0 }")),
        "{ kk",
        &["block[2].parameters.kk", "no variable `kk`"],
    );
    // A missing file.
    let gain = fmus().join("gain2.fmu").display().to_string();
    refused(
        &swap(gain.clone(), gain.replace("gain2", "nothere")),
        "nothere.fmu",
        &["block[2].path", "nothere.fmu"],
    );
    // An FMU with events (relay2's event indicator).
    refused(
        &swap(gain.clone(), gain.replace("gain2", "relay2")),
        "relay2.fmu",
        &[
            "block[2].path",
            "relay2.fmu",
            "event indicator",
            "cannot be a block yet",
        ],
    );
    // An x0 of the wrong length against the FMU's states.
    refused(
        &swap(
            s("parameters = { tau = 0.5 }"),
            s("parameters = { tau = 0.5 }\nx0 = [1.0, 2.0]"),
        ),
        "name = \"filt\"",
        &[
            "block[3].x0",
            "expected 1 number(s), the FMU's states (x)",
            "found 2",
        ],
    );
}

#[test]
fn a_loop_of_feedthrough_fmu_blocks_exits_2_in_both_modes() {
    // The gain reads the sensor, the sensor the gain: both feed through.
    let d = tempfile::tempdir().unwrap();
    let t = d.path().join("loop.toml");
    let text = network(&fmu_chain("2"))
        .replacen(
            "from = \"src.y\"\nto = \"amp.u\"",
            "from = \"meas.y\"\nto = \"amp.u\"",
            1,
        )
        .replacen(
            "from = \"filt.y\"\nto = \"meas.u\"",
            "from = \"amp.y\"\nto = \"meas.u\"",
            1,
        );
    std::fs::write(&t, &text).unwrap();
    // `check` finds it from the FMUs' output dependencies, before anything runs.
    let ran = run(&["check", arg(&t)]);
    assert_eq!(ran.code(), Some(2), "{}", ran.stderr());
    assert!(ran.stderr().contains("algebraic loop"), "{}", ran.stderr());
    for in_process in [false, true] {
        let out = d.path().join(format!("out-{in_process}"));
        let mut args = vec!["run", arg(&t), "-q", "--out", arg(&out)];
        if in_process {
            args.push("--in-process");
        }
        let ran = run(&args);
        let err = ran.stderr();
        assert_eq!(ran.code(), Some(2), "in_process = {in_process}: {err}");
        assert!(err.contains("algebraic loop"), "{err}");
        assert!(err.contains("amp") && err.contains("meas"), "{err}");
    }
}

#[test]
fn an_fmu_block_with_a_time_event_at_initialisation_exits_2_in_both_modes() {
    // timed2's time event shows only once the FMU is initialised: refused by its fmu-agent.
    let d = tempfile::tempdir().unwrap();
    let t = d.path().join("timed.toml");
    let gain = fmus().join("gain2.fmu").display().to_string();
    let text = network(&fmu_chain("2"))
        .replacen(&gain, &gain.replace("gain2", "timed2"), 1)
        .replacen("{ k = 3.0 }", "{ mu = 1.0 }", 1);
    std::fs::write(&t, &text).unwrap();
    for in_process in [false, true] {
        let out = d.path().join(format!("out-{in_process}"));
        let mut args = vec!["run", arg(&t), "-q", "--out", arg(&out)];
        if in_process {
            args.push("--in-process");
        }
        let ran = run(&args);
        let err = ran.stderr();
        assert_eq!(ran.code(), Some(2), "in_process = {in_process}: {err}");
        for w in [
            "timed2.fmu",
            "time event at t = 1.3",
            "cannot be a block yet",
        ] {
            assert!(err.contains(w), "{w:?} not in:\n{err}");
        }
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// A Co-Simulation FMU block keeps a state of its own that a checkpoint does not hold:
/// checkpoints are refused (exit 2, naming the block) rather than resumed inexactly.
#[test]
fn a_co_simulation_fmu_block_runs_but_refuses_checkpoints() {
    let d = tempfile::tempdir().unwrap();
    let text = network(&fmu_chain("2")).replacen("lag2.fmu", "lag2cs.fmu", 1);
    assert!(text.contains("lag2cs.fmu"));
    let t = d.path().join("cs.toml");
    std::fs::write(&t, text).unwrap();
    let out = d.path().join("plain");
    run_ok(&["run", arg(&t), "-q", "--out", arg(&out), "--steps", "20"]);
    let out = d.path().join("checkpointed");
    let ran = run(&[
        "run",
        arg(&t),
        "-q",
        "--out",
        arg(&out),
        "--steps",
        "20",
        "--checkpoint-every",
        "10",
    ]);
    let err = ran.stderr();
    assert_eq!(ran.code(), Some(2), "{err}");
    assert!(
        err.contains("cs.toml:") && err.contains("block `filt`") && err.contains("Co-Simulation"),
        "{err}"
    );
}
