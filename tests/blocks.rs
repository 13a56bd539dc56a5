//! `[[block]]` and `[[connection]]` (docs/blocks.md): blocks run as participants in lock step
//! with the network, so both run modes give the same bytes; each block computes what its kind
//! says, checked on the recorded columns; a network without blocks is today's; bad blocks and
//! connections exit 2 naming the file, line and field.

use std::path::{Path, PathBuf};

use crate::util::{arg, assert_same_bytes, column, read_csv, run, run_ok, topology};

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/blocks/fig2-left-blocks.toml")
}

fn go(t: &Path, out: &Path, extra: &[&str], in_process: bool) {
    let mut args: Vec<&str> = vec!["run", arg(t), "-q", "--out", arg(out)];
    args.extend(extra);
    if in_process {
        args.push("--in-process");
    }
    run_ok(&args);
}

const EVERY_STEP: [&str; 4] = ["--steps", "300", "--set", "simulation.record_every=1"];

#[test]
fn fig2_left_with_a_saturated_input_and_a_delayed_edge_is_the_same_in_both_modes() {
    let d = tempfile::tempdir().unwrap();
    let (mp, ip) = (d.path().join("mp"), d.path().join("ip"));
    go(&example(), &mp, &EVERY_STEP, false);
    go(&example(), &ip, &EVERY_STEP, true);
    assert_same_bytes(&mp.join("trajectory.csv"), &ip.join("trajectory.csv"));

    let (h, rows) = read_csv(&mp);
    assert_eq!(rows.len(), 301);
    let c = |name: &str| column(&h, name);
    let (t, push, sat, late) = (c("t"), c("push.y"), c("sat1.y"), c("late.y"));
    let (y1, y2, y4, rho1) = (c("node1.y"), c("node2.y"), c("node4.y"), c("node1.rho"));
    let mut clipped = 0;
    for (k, r) in rows.iter().enumerate() {
        // The sine source and the saturation: exactly what their kinds compute.
        let sine = 2.0 * (0.5 * r[t]).sin();
        assert!(
            (r[push] - sine).abs() < 1e-14,
            "row {k}: push.y {}",
            r[push]
        );
        assert_eq!(r[sat], r[push].clamp(-0.5, 0.5), "row {k}: sat1.y");
        clipped += usize::from(r[push].abs() > 0.5);
        // The delay: node 2's output of the step before (0 before the first step).
        let expected = if k == 0 { 0.0 } else { rows[k - 1][y2] };
        assert_eq!(r[late], expected, "row {k}: late.y");
        // Node 1's ρ reads the delayed y_2 over edge 1 (a_12 = 0.09) and y_4 over edge 5
        // (a_14 = 0.36), in neighbour order: the same operations as the node's, bit for bit.
        let rho = 0.09 * (r[late] - r[y1]) + 0.36 * (r[y4] - r[y1]);
        assert_eq!(r[rho1], rho, "row {k}: node1.rho");
    }
    assert!(
        clipped > 50,
        "the saturation never clipped ({clipped} rows)"
    );

    // One panel per block in blocks.png.
    let (out, _) = run_ok(&["plot", arg(&mp)]);
    assert!(out.contains("blocks"), "{out}");
    let svg = std::fs::read_to_string(mp.join("plots/blocks.svg")).unwrap();
    for name in ["push.y", "sat1.y", "late.y"] {
        assert!(svg.contains(name), "{name} not in blocks.svg");
    }
}

/// The example without its `[[block]]`/`[[connection]]` entries.
fn without_blocks(text: &str) -> String {
    let start = text
        .find("\n# Blocks")
        .expect("the example's blocks section");
    text[..start].to_string()
}

#[test]
fn a_network_without_blocks_is_todays_and_an_unconnected_block_changes_nothing() {
    let d = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(example()).unwrap();
    let bare = d.path().join("bare.toml");
    std::fs::write(&bare, without_blocks(&text)).unwrap();
    // A source whose output nobody reads: one more participant, the same network.
    let lone = d.path().join("lone.toml");
    std::fs::write(
        &lone,
        format!(
            "{}\n[[block]]\nname = \"idle\"\nkind = \"sine\"\nomega = 3.0\n",
            without_blocks(&text)
        ),
    )
    .unwrap();
    for in_process in [false, true] {
        let mode = if in_process { "ip" } else { "mp" };
        let p = |s: &str| d.path().join(format!("{s}-{mode}"));
        let steps = ["--steps", "300"];
        go(&topology("fig2-left"), &p("today"), &steps, in_process);
        go(&bare, &p("bare"), &steps, in_process);
        go(&lone, &p("lone"), &steps, in_process);
        let (a, b) = (p("today"), p("bare"));
        // fig2-left's name is in neither file: only the trajectories are compared.
        assert_same_bytes(&a.join("trajectory.csv"), &b.join("trajectory.csv"));
        let (ht, today) = read_csv(&p("today"));
        let (hl, lone_rows) = read_csv(&p("lone"));
        assert_eq!(hl.len(), ht.len() + 1, "{hl:?}");
        assert_eq!(hl.last().map(String::as_str), Some("idle.y"));
        for (r, (x, y)) in today.iter().zip(&lone_rows).enumerate() {
            assert_eq!(x[..], y[..ht.len()], "row {r} ({mode})");
        }
    }
}

/// Two integrator plants `ẋ = u`, `y = x` on a plain edge, no controllers (so the network
/// adds nothing to u): node 1 is driven by a step of height 1, node 2 by a lag of node 1's
/// output plus a gain and a sum, so their states have closed forms.
const INTEGRATORS: &str = r#"
name = "integrators"
[simulation]
h = 0.01
t_end = 3.0
record_every = 1
[graph]
nodes = 2
edges = [{ from = 1, to = 2, weight = 1.0 }]
[node_defaults]
plant = { model = "equations", states = ["x"], f = ["u"], y = "x", x0 = [0.0] }

[[block]]
name = "one"
kind = "step"
at = 0.0

[[block]]
name = "slow"
kind = "lag"
tau = 0.5
k = 2.0

[[block]]
name = "twice"
kind = "gain"
k = 2.0

[[block]]
name = "diff"
kind = "sum"
weights = [1.0, -1.0]

[[connection]]
from = "one.y"
to = "node1.u"

[[connection]]
from = "one.y"
to = "slow.u"

[[connection]]
from = "slow.y"
to = "twice.u"

[[connection]]
from = "twice.y"
to = "diff.u1"

[[connection]]
from = "node1.y"
to = "diff.u2"

[[connection]]
from = "diff.y"
to = "node2.u"
"#;

#[test]
fn blocks_drive_plants_as_their_closed_forms_say() {
    let d = tempfile::tempdir().unwrap();
    let t = d.path().join("integrators.toml");
    std::fs::write(&t, INTEGRATORS).unwrap();
    let (mp, ip) = (d.path().join("mp"), d.path().join("ip"));
    go(&t, &mp, &[], false);
    go(&t, &ip, &[], true);
    assert_same_bytes(&mp.join("trajectory.csv"), &ip.join("trajectory.csv"));
    let (h, rows) = read_csv(&mp);
    let c = |name: &str| column(&h, name);
    let (tc, x1, u1, slow, x2) = (
        c("t"),
        c("node1.x"),
        c("node1.u"),
        c("slow.x"),
        c("node2.x"),
    );
    for r in &rows {
        let t = r[tc];
        // ẋ1 = 1: x1 = t (RK4 is exact on it up to rounding).
        assert!((r[x1] - t).abs() < 1e-12, "t = {t}: x1 = {}", r[x1]);
        assert_eq!(r[u1], 1.0);
        // ṡ = (2·1 − s)/0.5: s = 2 (1 − e^{−2t}) (RK4's error at h = 0.01 is ~1e-10).
        let s = 2.0 * (1.0 - (-2.0 * t).exp());
        assert!((r[slow] - s).abs() < 1e-9, "t = {t}: slow.x = {}", r[slow]);
        // ẋ2 = 2 s − x1 = 4 (1 − e^{−2t}) − t: x2 = 4t + 2 (e^{−2t} − 1) − t²/2.
        let x = 4.0 * t + 2.0 * ((-2.0 * t).exp() - 1.0) - t * t / 2.0;
        assert!((r[x2] - x).abs() < 1e-9, "t = {t}: x2 = {} vs {x}", r[x2]);
    }
}

/// A topology that is [`INTEGRATORS`] with `edit` applied; its `run` must exit 2 with every
/// one of `wanted` in its stderr.
fn refused(edit: &dyn Fn(&str) -> String, wanted: &[&str]) {
    let d = tempfile::tempdir().unwrap();
    let t = d.path().join("bad.toml");
    std::fs::write(&t, edit(INTEGRATORS)).unwrap();
    let out = d.path().join("out");
    let ran = run(&["run", arg(&t), "-q", "--out", arg(&out)]);
    let err = ran.stderr();
    assert_eq!(ran.code(), Some(2), "{err}");
    for w in wanted {
        assert!(err.contains(w), "{w:?} not in:\n{err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_blocks_and_connections_exit_2_naming_the_file_line_and_field() {
    let append = |extra: &'static str| move |t: &str| format!("{t}\n{extra}");
    let swap = |a: &'static str, b: &'static str| move |t: &str| t.replacen(a, b, 1);
    refused(
        &swap("kind = \"gain\"", "kind = \"gian\""),
        &["bad.toml:", "block[3].kind", "unknown block kind `gian`"],
    );
    refused(
        &swap("kind = \"lag\"\ntau = 0.5", "kind = \"lag\""),
        &["block[2].tau", "missing `tau`"],
    );
    refused(
        &swap("tau = 0.5", "tau = -0.5"),
        &["block[2].tau", "expected a finite number > 0"],
    );
    refused(
        &swap(
            "kind = \"gain\"\nk = 2.0",
            "kind = \"gain\"\nk = 2.0\nlo = 1.0",
        ),
        &["block[3].lo", "does not apply to a `gain` block"],
    );
    refused(
        &swap("name = \"twice\"", "name = \"node2\""),
        &["block[3].name", "network participant"],
    );
    refused(
        &swap("name = \"twice\"", "name = \"slow\""),
        &["block[3].name", "exists already"],
    );
    refused(
        &swap("from = \"slow.y\"", "from = \"slwo.y\""),
        &[
            "connection[3].from",
            "no block or network participant named `slwo`",
        ],
    );
    refused(
        &swap("to = \"diff.u2\"", "to = \"diff.u3\""),
        &["connection[5].to", "no input `u3`", "`u1`, `u2`"],
    );
    refused(
        &swap("to = \"diff.u2\"", "to = \"diff.u1\""),
        &["connection[5].to", "driven already"],
    );
    refused(
        &swap(
            "from = \"twice.y\"\nto = \"diff.u1\"",
            "from = \"twice.y\"\nto = \"node1.u\"",
        ),
        &["block[4]", "input `diff.u1` is not connected"],
    );
    refused(
        &swap("to = \"node2.u\"", "to = \"node3.u\""),
        &["connection[6].to", "no `node3`", "2 nodes"],
    );
    refused(
        &swap("to = \"node2.u\"", "to = \"edge1.v\""),
        &["connection[6].to", "has no element"],
    );
    refused(
        &swap("to = \"node2.u\"", "to = \"edge1.y3\""),
        &["connection[6].to", "joins nodes 1 and 2"],
    );
    refused(
        &swap(
            "from = \"one.y\"\nto = \"slow.u\"",
            "from = \"one.z\"\nto = \"slow.u\"",
        ),
        &["connection[2].from", "no output `z`"],
    );
    refused(
        &append("[[block]]\nname = \"late\"\nkind = \"delay\"\nsteps = 0\n"),
        &["block[5].steps", "expected an integer in 1..=1048576"],
    );
    refused(
        &|t: &str| {
            t.replacen(
                "record_every = 1",
                "record_every = 1\nmethod = \"dopri5\"",
                1,
            ) + "[[block]]\nname = \"late\"\nkind = \"delay\"\nsteps = 1\n[[connection]]\nfrom = \"one.y\"\nto = \"late.u\"\n"
        },
        &[
            "block[5].steps",
            "needs a fixed step",
            "`dopri5` is adaptive",
        ],
    );
    refused(
        &append(
            "[[block]]\nname = \"t\"\nkind = \"table\"\nt = [0.0, 1.0, 1.0]\ny = [1.0, 2.0, 3.0]\n",
        ),
        &["block[5].t[3]", "strictly increasing"],
    );
    refused(
        &append("[[connection]]\nfrom = \"one.y\"\nto = \"one.u\"\n"),
        &["connection[7].to", "no inputs", "source"],
    );
}

#[test]
fn a_loop_of_feedthrough_blocks_is_refused_naming_it() {
    let d = tempfile::tempdir().unwrap();
    let t = d.path().join("loop.toml");
    let text = INTEGRATORS.replacen(
        "from = \"node1.y\"\nto = \"diff.u2\"",
        "from = \"back.y\"\nto = \"diff.u2\"",
        1,
    ) + "[[block]]\nname = \"back\"\nkind = \"gain\"\nk = 0.5\n[[connection]]\nfrom = \"diff.y\"\nto = \"back.u\"\n";
    std::fs::write(&t, text).unwrap();
    for cmd in ["run", "check"] {
        let out = d.path().join("out");
        let ran = if cmd == "run" {
            run(&[cmd, arg(&t), "-q", "--out", arg(&out)])
        } else {
            run(&[cmd, arg(&t)])
        };
        let err = ran.stderr() + &ran.stdout();
        assert_eq!(ran.code(), Some(2), "{cmd}: {err}");
        assert!(err.contains("diff") && err.contains("back"), "{cmd}: {err}");
    }
}

#[test]
fn an_sdk_plant_driven_by_blocks_is_the_built_in_plant_bit_for_bit() {
    let exe = crate::util::examples().vdp_plant.display().to_string();
    let d = tempfile::tempdir().unwrap();
    let p = |s: &str| d.path().join(s);
    go(&example(), &p("built-in"), &EVERY_STEP, false);
    // The SDK plant at every node, from the built-in run's drawn initial states.
    let (h, rows) = read_csv(&p("built-in"));
    let mut text = std::fs::read_to_string(example()).unwrap();
    for i in 1..=4 {
        let x = |k: usize| rows[0][column(&h, &format!("node{i}.x{k}"))];
        let entry = format!("[[node]]\nid = {i}\n");
        assert!(text.contains(&entry), "{entry}");
        let plant = format!(
            "{entry}plant = {{ model = \"custom\", command = {exe:?}, params = {{ nu = 1.0 }}, x0 = [{:?}, {:?}] }}\n",
            x(1),
            x(2)
        );
        text = text.replacen(&entry, &plant, 1);
    }
    let t = p("sdk.toml");
    std::fs::write(&t, text).unwrap();
    go(&t, &p("sdk"), &EVERY_STEP, false);
    go(&t, &p("sdk-in-process"), &EVERY_STEP, true);
    let built_in = p("built-in").join("trajectory.csv");
    assert_same_bytes(&built_in, &p("sdk").join("trajectory.csv"));
    assert_same_bytes(&built_in, &p("sdk-in-process").join("trajectory.csv"));
}

#[test]
fn a_block_parameter_is_set_by_the_block_name_and_a_delay_refuses_checkpoints() {
    let d = tempfile::tempdir().unwrap();
    let p = |s: &str| d.path().join(s);
    let steps = ["--steps", "200", "--set", "simulation.record_every=1"];
    let with = |set: &'static str| {
        let mut a: Vec<&str> = steps.to_vec();
        a.extend(["--set", set]);
        a
    };
    go(&example(), &p("by-name"), &with("sat1.hi=0.25"), true);
    go(&example(), &p("by-index"), &with("block[2].hi=0.25"), true);
    assert_same_bytes(
        &p("by-name").join("trajectory.csv"),
        &p("by-index").join("trajectory.csv"),
    );
    let (h, rows) = read_csv(&p("by-name"));
    let (push, sat) = (column(&h, "push.y"), column(&h, "sat1.y"));
    assert!(rows.iter().all(|r| r[sat] == r[push].clamp(-0.5, 0.25)));
    assert!(rows.iter().any(|r| r[sat] == 0.25));

    let out = p("checkpointed");
    let ran = run(&[
        "run",
        arg(&example()),
        "-q",
        "--out",
        arg(&out),
        "--steps",
        "100",
        "--checkpoint-every",
        "50",
    ]);
    let err = ran.stderr();
    assert_eq!(ran.code(), Some(2), "{err}");
    assert!(
        err.contains("fig2-left-blocks.toml:") && err.contains("block `late`"),
        "{err}"
    );
    assert!(err.contains("--checkpoint-every and --resume"), "{err}");
}

#[test]
fn scheduled_changes_reach_a_block_and_adaptive_methods_run_blocks_in_lock_step() {
    let d = tempfile::tempdir().unwrap();
    let p = |s: &str| d.path().join(s);
    let t = p("events.toml");
    let text = std::fs::read_to_string(example()).unwrap()
        + "\n[[event]]\nt = 1.0\naction = \"set\"\nkey = \"sat1.hi\"\nvalue = 0.1\n";
    std::fs::write(&t, text).unwrap();
    let steps = ["--steps", "200", "--set", "simulation.record_every=1"];
    go(&t, &p("ev-mp"), &steps, false);
    go(&t, &p("ev-ip"), &steps, true);
    assert_same_bytes(
        &p("ev-mp").join("trajectory.csv"),
        &p("ev-ip").join("trajectory.csv"),
    );
    let (h, rows) = read_csv(&p("ev-mp"));
    let (tc, push, sat) = (column(&h, "t"), column(&h, "push.y"), column(&h, "sat1.y"));
    for r in &rows {
        let hi = if r[tc] < 1.0 - 1e-9 { 0.5 } else { 0.1 };
        assert_eq!(r[sat], r[push].clamp(-0.5, hi), "t = {}", r[tc]);
    }

    // dopri5 on the integrators: the same attempts in both modes, the closed form held.
    let ti = p("integrators.toml");
    std::fs::write(&ti, INTEGRATORS).unwrap();
    let adaptive = [
        "--set",
        "simulation.method=dopri5",
        "--set",
        "simulation.rtol=1e-9",
        "--set",
        "simulation.atol=1e-10",
    ];
    go(&ti, &p("dp-mp"), &adaptive, false);
    go(&ti, &p("dp-ip"), &adaptive, true);
    assert_same_bytes(
        &p("dp-mp").join("trajectory.csv"),
        &p("dp-ip").join("trajectory.csv"),
    );
    assert_same_bytes(&p("dp-mp").join("steps.csv"), &p("dp-ip").join("steps.csv"));
    let (h, rows) = read_csv(&p("dp-mp"));
    let (tc, x2) = (column(&h, "t"), column(&h, "node2.x"));
    for r in &rows {
        let t = r[tc];
        let x = 4.0 * t + 2.0 * ((-2.0 * t).exp() - 1.0) - t * t / 2.0;
        assert!((r[x2] - x).abs() < 1e-7, "t = {t}: x2 = {} vs {x}", r[x2]);
    }
}
