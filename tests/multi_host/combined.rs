//! Runs that combine other hosts with the experiment features: an adaptive method with
//! `[[event]]`s, an adaptive run checkpointed and resumed, and FMU plants with events beside
//! scheduled events, each with participants on a host daemon in its own namespace. The
//! scheduled changes travel in the participants' configurations (the relay hands them to the
//! daemon), a resume's states and first step too, and the decisions go down as in any split
//! run: each gives the one-host run's bytes (trajectory.csv, steps.csv, the counters, the
//! events) and the in-process run's.

use std::path::{Path, PathBuf};

use super::attempts::{ran_on_b, three_ways};
use super::{Daemon, Netns, fig2_left_split, gen_key};
use crate::util::{arg, assert_same_bytes, read_summary, run_ok};

/// dopri5 at tolerances of 1e-8.
const DOPRI5: [&str; 6] = [
    "--set",
    "simulation.method=dopri5",
    "--set",
    "simulation.rtol=1e-8",
    "--set",
    "simulation.atol=1e-8",
];

fn hosts(daemon: &Daemon) -> String {
    format!(
        "\n[hosts]\nb = {{ connect = \"{}\", key_file = \"b.key\" }}\n",
        daemon.endpoint
    )
}

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
        .lines()
        .map(str::to_string)
        .collect()
}

/// steps.csv's attempts: (t, h, accepted).
fn attempts(dir: &Path) -> Vec<(f64, f64, bool)> {
    lines(&dir.join("steps.csv"))
        .iter()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[1].parse().unwrap(), f[3] == "1")
        })
        .collect()
}

fn rejected(dir: &Path) -> u64 {
    read_summary(dir)["adaptive"]["rejected_steps"]
        .as_u64()
        .unwrap_or(0)
}

/// The summary entries a split run must share with the one-host and the in-process run.
fn assert_same_summaries(name: &str, split: &Path, others: &[&PathBuf]) {
    let s = read_summary(split);
    for other in others {
        let o = read_summary(other);
        for key in ["adaptive", "events", "element_events"] {
            assert_eq!(s[key], o[key], "{name}: {key} of {}", other.display());
        }
    }
}

/// (a) fig2-left with dopri5 (rejected steps), nodes 2 and 4 on b, with a coupling gain set
/// at t = 0.73 (edge 2 joins node 2 on b to node 3 here), every node's adaptation gain γ set
/// at t = 1.05, and an impulse on node 2's x1 (on b) at t = 1.37.
#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_dopri5_with_scheduled_events_split_across_hosts_gives_the_one_host_bytes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let ns = Netns::new("ev");
    let daemon = Daemon::start(&ns, "b", &key, &[]);
    let topo = fig2_left_split(dir.path(), &hosts(&daemon), &[2, 4]);
    let mut text = std::fs::read_to_string(&topo).unwrap();
    text.push_str(
        r#"
[[event]]
t = 0.73
action = "set"
key = "graph.edges[2].weight"
value = 2.0

[[event]]
t = 1.05
action = "set"
key = "node_defaults.controller.gamma"
value = 2.5

[[event]]
t = 1.37
action = "set-state"
participant = "node2"
state = "x1"
add = 1.5
"#,
    );
    std::fs::write(&topo, text).unwrap();
    let mut extra = vec!["--steps", "200"];
    extra.extend(DOPRI5);
    let three = three_ways(dir.path(), "events", &topo, &extra);
    for other in [&three.one_host, &three.in_process] {
        assert_same_bytes(&three.split.join("steps.csv"), &other.join("steps.csv"));
    }
    assert_same_summaries(
        "events",
        &three.split,
        &[&three.one_host, &three.in_process],
    );
    let s = read_summary(&three.split);
    assert_eq!(s["events"].as_array().map(Vec::len), Some(3), "{s}");
    assert!(rejected(&three.split) > 0, "no step was rejected: {s}");
    // An accepted step ends exactly at each event's time and the next one starts there.
    let steps = attempts(&three.split);
    for k in [73u32, 105, 137] {
        let te = f64::from(k) * 0.01;
        let ends = steps.iter().any(|a| a.2 && a.0 + a.1 == te);
        let starts = steps.iter().any(|a| a.0 == te);
        assert!(ends && starts, "no step ends at t = {te}: {steps:?}");
    }
    // The events changed the run: without them the rows from t = 0.8 on differ.
    let plain = dir.path().join("plain");
    let one_host_topo = dir.path().join("events-one-host.toml");
    let unscheduled = std::fs::read_to_string(&one_host_topo)
        .unwrap()
        .split("\n[[event]]")
        .next()
        .unwrap()
        .to_string();
    let plain_topo = dir.path().join("plain.toml");
    std::fs::write(&plain_topo, unscheduled).unwrap();
    let mut args = vec![
        "run",
        arg(&plain_topo),
        "-q",
        "--in-process",
        "--out",
        arg(&plain),
    ];
    args.extend(&extra);
    run_ok(&args);
    let (with, without) = (
        lines(&three.split.join("trajectory.csv")),
        lines(&plain.join("trajectory.csv")),
    );
    assert_eq!(
        with.iter().zip(&without).position(|(a, b)| a != b),
        Some(9),
        "the first row that differs (line r is the row at t = r / 10)"
    );
    assert_eq!(
        ran_on_b(&three.split, &ns),
        ["exo2", "exo4", "node2", "node4"]
    );
}

/// (b) fig2-left with dopri5 (rows every 0.5, rejected steps before and after t = 1), nodes 2
/// and 4 on b: the split run checkpointed every 10 grid steps writes the one-host run's
/// checkpoints, and the split run resumed from the middle one (t = 1) continues as the
/// uninterrupted one-host and in-process runs did.
#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_dopri5_resumed_split_across_hosts_is_the_uninterrupted_one_host_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |s: &str| dir.path().join(s);
    let key = gen_key(dir.path(), "b");
    let ns = Netns::new("ck");
    let daemon = Daemon::start(&ns, "b", &key, &[]);
    let topo = fig2_left_split(dir.path(), &hosts(&daemon), &[2, 4]);
    let one_host = p("one-host.toml");
    std::fs::write(
        &one_host,
        std::fs::read_to_string(&topo)
            .unwrap()
            .replace("host = \"b\"\n", ""),
    )
    .unwrap();
    let mut common = vec![
        "--steps",
        "20",
        "--set",
        "simulation.h=0.1",
        "--set",
        "simulation.record_every=5",
    ];
    common.extend(DOPRI5);
    let go = |t: &Path, out: &Path, more: &[&str]| {
        let mut args = vec!["run", arg(t), "-q", "--out", arg(out)];
        args.extend(&common);
        args.extend(more);
        let t0 = std::time::Instant::now();
        run_ok(&args);
        eprintln!(
            "{}: ran in {:.2} s",
            out.file_name().unwrap_or_default().to_string_lossy(),
            t0.elapsed().as_secs_f64()
        );
    };
    let every = ["--checkpoint-every", "10"];
    go(&one_host, &p("full"), &every);
    // With dense output the steps end on the checkpoint rows: the in-process run takes the
    // same checkpoints.
    go(
        &one_host,
        &p("full-ip"),
        &["--checkpoint-every", "10", "--in-process"],
    );
    go(&topo, &p("split"), &every);
    for f in ["trajectory.csv", "steps.csv"] {
        assert_same_bytes(&p("split").join(f), &p("full").join(f));
        assert_same_bytes(&p("split").join(f), &p("full-ip").join(f));
    }
    for c in ["checkpoint-10.bin", "checkpoint-20.bin"] {
        assert_same_bytes(&p("split").join(c), &p("full").join(c));
    }
    let middle = p("split").join("checkpoint-10.bin");
    go(&topo, &p("resumed"), &["--resume", arg(&middle)]);
    // Line 0 is the header, line r the row at t = (r - 1) / 2: the resumed run writes the
    // rows after t = 1.
    let full = lines(&p("full").join("trajectory.csv"));
    assert_eq!(
        lines(&p("resumed").join("trajectory.csv"))[1..],
        full[4..],
        "rows after t = 1"
    );
    let tail = |d: &Path| lines(&d.join("steps.csv"))[1..].to_vec();
    let (all, resumed) = (tail(&p("full")), tail(&p("resumed")));
    assert!(!resumed.is_empty());
    assert_eq!(
        resumed[..],
        all[all.len() - resumed.len()..],
        "steps.csv after t = 1"
    );
    assert_eq!(
        read_summary(&p("resumed"))["adaptive"],
        read_summary(&p("full"))["adaptive"]
    );
    // Rejected steps on both sides of the checkpoint: the controller's state carried across
    // it (its wanted step, its counters) made the resumed run's steps.
    let steps = attempts(&p("full"));
    let rejected_after = |t0: f64| steps.iter().filter(|a| !a.2 && a.0 >= t0).count();
    assert!(rejected_after(0.0) > rejected_after(1.0), "{steps:?}");
    assert!(rejected_after(1.0) > 0, "{steps:?}");
    assert_eq!(
        ran_on_b(&p("resumed"), &ns),
        ["exo2", "exo4", "node2", "node4"]
    );
}

/// (c) An FMU plant with events at node 1 and a built-in Van der Pol at node 3, both on b,
/// and the state-event FMU at node 2 here, coupled by integrator edges; node 3's ν is set
/// to 2 at t = 0.69 and its x1 gets an impulse at t = 1.98 (the scheduled changes are b's
/// participant's). With the time-event FMU, RK4 and dopri5; with the step-event FMU, RK4.
#[cfg(feature = "fmi")]
#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_fmu_events_with_scheduled_events_split_across_hosts_give_the_one_host_bytes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let fmus = crate::fmu::fmus();
    let ns = Netns::new("fs");
    let daemon = Daemon::start(&ns, "b", &key, &["--allow", "fmu-agent"]);
    for (name, remote, extra) in [
        ("rk4", "timed2.fmu", ""),
        (
            "dopri5",
            "timed2.fmu",
            "method = \"dopri5\"\nrtol = 1e-8\natol = 1e-8\n",
        ),
        ("rk4-step-events", "hyst2.fmu", ""),
    ] {
        let topo = fmu_trio(dir.path(), name, fmus, &daemon, remote, extra);
        let three = three_ways(dir.path(), name, &topo, &[]);
        assert_same_summaries(name, &three.split, &[&three.one_host, &three.in_process]);
        let s = read_summary(&three.split);
        assert_eq!(s["events"].as_array().map(Vec::len), Some(2), "{name}: {s}");
        let list = s["element_events"].as_array().cloned().unwrap_or_default();
        let at = |who: &str| -> Vec<f64> {
            (list.iter())
                .filter(|e| e["participant"] == who)
                .map(|e| e["t"].as_f64().unwrap())
                .collect()
        };
        if remote == "timed2.fmu" {
            assert_eq!(at("node1"), [1.3, 2.7], "{name}: {s}");
        } else {
            assert!(!at("node1").is_empty(), "{name}: no step event: {s}");
        }
        assert!(!at("node2").is_empty(), "{name}: no state event: {s}");
        if name == "dopri5" {
            for other in [&three.one_host, &three.in_process] {
                assert_same_bytes(&three.split.join("steps.csv"), &other.join("steps.csv"));
            }
            let starts: Vec<f64> = attempts(&three.split).iter().map(|a| a.0).collect();
            for k in [23u32, 66] {
                let te = f64::from(k) * 0.03;
                assert!(starts.contains(&te), "{name}: no step starts at t = {te}");
            }
        }
        assert_eq!(ran_on_b(&three.split, &ns), ["node1", "node3"], "{name}");
    }
}

/// The three-node network of the test above, `remote` at node 1, `extra` lines in
/// `[simulation]`.
#[cfg(feature = "fmi")]
fn fmu_trio(
    dir: &Path,
    name: &str,
    fmus: &Path,
    daemon: &Daemon,
    remote: &str,
    extra: &str,
) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let plant = |fmu: &str| {
        format!(
            "plant = {{ model = \"fmu\", path = \"{}\", input = \"u\", output = \"y\" }}",
            fmus.join(fmu).display()
        )
    };
    std::fs::write(
        &path,
        format!(
            r#"[simulation]
h = 0.03
t_end = 3.99
record_every = 1
{extra}
[graph]
nodes = 3
edges = [{{ from = 2, to = 1 }}, {{ from = 3, to = 2 }}]
[edge_defaults]
dynamics = {{ model = "integrator", eta0 = [0.0] }}
[[node]]
id = 1
host = "b"
{}
[[node]]
id = 2
{}
[[node]]
id = 3
host = "b"
plant = {{ model = "van-der-pol", nu = 1.0, x0 = [1.0, 0.5] }}
[[event]]
t = 0.69
action = "set"
key = "node[3].plant.nu"
value = 2.0
[[event]]
t = 1.98
action = "set-state"
participant = "node3"
state = "x1"
add = 0.5
{}"#,
            plant(remote),
            plant("relay2.fmu"),
            hosts(daemon),
        ),
    )
    .unwrap();
    path
}
