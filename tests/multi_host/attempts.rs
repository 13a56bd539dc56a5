//! Runs stepped attempt by attempt across hosts (docs/protocol.md §5a, docs/multi-host.md):
//! an adaptive method that rejects steps, and FMU plants with time and state events, with
//! some participants on a host daemon in its own namespace. The relay carries the remote
//! participants' error parts, next event times and crossings up and the coordinator's
//! decisions down, so the split run takes the steps a one-host run takes: the same
//! trajectory.csv, steps.csv and summary counters as the one-host and the in-process run.

use std::path::{Path, PathBuf};

use super::{Daemon, Netns, fig2_left_split, gen_key};
use crate::util::{arg, assert_same_bytes, read_summary, run};

/// The three runs of one topology: split across the hosts as placed, on one host (the
/// placement removed) and `--in-process`, each with `extra` arguments; their folders.
pub(super) struct Three {
    pub(super) split: PathBuf,
    pub(super) one_host: PathBuf,
    pub(super) in_process: PathBuf,
}

pub(super) fn three_ways(dir: &Path, name: &str, topo: &Path, extra: &[&str]) -> Three {
    let text = std::fs::read_to_string(topo).expect("topology");
    let local = dir.join(format!("{name}-one-host.toml"));
    let unplaced = text.replace("host = \"b\"\n", "");
    assert_ne!(unplaced, text, "{name}: nothing is placed on b");
    std::fs::write(&local, unplaced).unwrap();
    let three = Three {
        split: dir.join(format!("{name}-split")),
        one_host: dir.join(format!("{name}-one-host")),
        in_process: dir.join(format!("{name}-in-process")),
    };
    for (t, out, mode) in [
        (topo, &three.split, None),
        (&local, &three.one_host, None),
        (&local, &three.in_process, Some("--in-process")),
    ] {
        let mut args = vec!["run", arg(t), "-q", "--out", arg(out)];
        args.extend(extra);
        args.extend(mode);
        let t0 = std::time::Instant::now();
        let r = run(&args);
        assert_eq!(r.code(), Some(0), "{name}: {args:?}\n{}", r.stderr());
        eprintln!(
            "{name}: {} ran in {:.2} s",
            out.file_name().unwrap_or_default().to_string_lossy(),
            t0.elapsed().as_secs_f64()
        );
    }
    for other in [&three.one_host, &three.in_process] {
        assert_same_bytes(
            &three.split.join("trajectory.csv"),
            &other.join("trajectory.csv"),
        );
    }
    three
}

/// The participants host b ran, as the relay's counters name them, each in `ns`.
pub(super) fn ran_on_b(split: &Path, ns: &Netns) -> Vec<String> {
    let summary = read_summary(split);
    let b = &summary["hosts"]["b"];
    let there = ns.id();
    let names: Vec<String> = b["participants"]
        .as_object()
        .unwrap_or_else(|| panic!("no participants on b: {summary}"))
        .keys()
        .cloned()
        .collect();
    for name in &names {
        assert_eq!(
            b["participants"][name]["netns"].as_str(),
            Some(there.as_str()),
            "{summary}"
        );
    }
    assert!(b["exchanges"].as_u64().unwrap_or(0) > 0, "{summary}");
    names
}

/// fig2-left to t = 2 with a first step of 0.1 and tolerances of 1e-8 (the first steps are
/// rejected), nodes 2 and 4 with their exosystems on b: the host's participants are not a
/// contiguous range of the participant order the norm is summed in.
#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_adaptive_runs_split_across_two_hosts_take_the_one_host_steps() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let ns = Netns::new("ad");
    let daemon = Daemon::start(&ns, "b", &key, &[]);
    let topo = fig2_left_split(
        dir.path(),
        &format!(
            "\n[hosts]\nb = {{ connect = \"{}\", key_file = \"b.key\" }}\n",
            daemon.endpoint
        ),
        &[2, 4],
    );
    for method in ["bs32", "dopri5"] {
        let extra = crate::adaptive::tight(method);
        let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
        let three = three_ways(dir.path(), method, &topo, &extra);
        for other in [&three.one_host, &three.in_process] {
            assert_same_bytes(&three.split.join("steps.csv"), &other.join("steps.csv"));
        }
        let (s, one, ip) = (
            read_summary(&three.split),
            read_summary(&three.one_host),
            read_summary(&three.in_process),
        );
        let counters = &s["adaptive"];
        assert_eq!(counters, &one["adaptive"], "{method}: split vs one host");
        assert_eq!(counters, &ip["adaptive"], "{method}: split vs in-process");
        assert!(
            counters["rejected_steps"].as_u64().unwrap_or(0) > 0,
            "{method}: no step was rejected: {s}"
        );
        assert!(
            counters["accepted_steps"].as_u64().unwrap_or(0) >= 20,
            "{method}: {s}"
        );
        assert_eq!(
            ran_on_b(&three.split, &ns),
            ["exo2", "exo4", "node2", "node4"],
            "{method}"
        );
        // One exchange per round b takes part in and one per decide, never one per
        // participant: every participant has a derivative round in every stage, and a stage
        // has `rounds_per_stage` rounds.
        let attempts = std::fs::read_to_string(three.split.join("steps.csv"))
            .expect("steps.csv")
            .lines()
            .count() as u64
            - 1;
        let stages = if method == "bs32" { 4 } else { 7 };
        let rounds = s["rounds_per_stage"].as_u64().expect("rounds_per_stage");
        let exchanges = s["hosts"]["b"]["exchanges"].as_u64().expect("exchanges");
        // And per row inside a step (a row evaluation): its decide and its stage's rounds.
        let rows = interpolated_rows(&three.split);
        let (least, most) = (
            attempts * (stages + 1) + 2 + rows * 2,
            attempts * (stages * rounds + 1) + rounds + 2 + rows * (rounds + 1),
        );
        eprintln!(
            "{method}: {attempts} attempts, {rows} row evaluations, {exchanges} exchanges with host b (rounds per stage: {rounds})"
        );
        assert!(
            (least..=most).contains(&exchanges),
            "{method}: {exchanges} exchanges for {attempts} attempts, expected {least}..={most}: {s}"
        );
    }
}

/// Two FMU plants coupled by an integrator edge: node 1 the time-event FMU (switches at
/// t = 1.3 and 2.7) on b, node 2 the state-event FMU (x1 crossing 0) and the edge here. The
/// step ends at the earliest event of either host (the min-reduction over everyone), with
/// RK4 and with dopri5. Then the step-event FMU (a hysteresis relay switched when
/// `completedIntegratorStep` asks) on b: its flags travel up with the decide's answer.
#[cfg(feature = "fmi")]
#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_an_fmu_plant_with_events_on_another_host_gives_the_one_host_bytes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let fmus = crate::fmu::fmus();
    // FMU plants run `fmu-agent`, which a host runs only when it allows it.
    let refused = {
        let ns = Netns::new("fr");
        let daemon = Daemon::start(&ns, "b", &key, &[]);
        let topo = fmu_pair(
            dir.path(),
            "refused",
            fmus,
            &daemon.endpoint,
            "timed2.fmu",
            "",
        );
        let out = dir.path().join("refused");
        let r = run(&["run", arg(&topo), "-q", "--out", arg(&out)]);
        assert_ne!(r.code(), Some(0));
        std::fs::read_to_string(out.join("logs/host-b.stderr")).unwrap_or_default()
    };
    assert!(refused.contains("is not allowed on host b"), "{refused}");
    let ns = Netns::new("fe");
    let daemon = Daemon::start(&ns, "b", &key, &["--allow", "fmu-agent"]);
    for (name, remote, extra) in [
        ("rk4", "timed2.fmu", ""),
        (
            "dopri5",
            "timed2.fmu",
            "method = \"dopri5\"\nrtol = 1e-8\natol = 1e-8\n",
        ),
        // Step events: only the FMU knows, at the decide, that it asks for event mode.
        ("rk4-step-events", "hyst2.fmu", ""),
    ] {
        let topo = fmu_pair(dir.path(), name, fmus, &daemon.endpoint, remote, extra);
        let three = three_ways(dir.path(), name, &topo, &[]);
        let events = |d: &Path| read_summary(d)["element_events"].clone();
        let split = events(&three.split);
        assert_eq!(split, events(&three.one_host), "{name}: split vs one host");
        assert_eq!(
            split,
            events(&three.in_process),
            "{name}: split vs in-process"
        );
        let list = split.as_array().cloned().unwrap_or_default();
        let at = |who: &str| -> Vec<f64> {
            (list.iter())
                .filter(|e| e["participant"] == who)
                .map(|e| e["t"].as_f64().unwrap())
                .collect()
        };
        if remote == "timed2.fmu" {
            // b's time events cut the steps here; the local state event is located there too.
            assert_eq!(at("node1"), [1.3, 2.7], "{name}: {split}");
        } else {
            // b's step events reach the coordinator's element_events as one host's do.
            assert!(!at("node1").is_empty(), "{name}: no step event: {split}");
        }
        assert!(!at("node2").is_empty(), "{name}: no state event: {split}");
        if name == "dopri5" {
            assert_same_bytes(
                &three.split.join("steps.csv"),
                &three.one_host.join("steps.csv"),
            );
            let s = read_summary(&three.split);
            assert_eq!(
                s["adaptive"],
                read_summary(&three.one_host)["adaptive"],
                "{s}"
            );
        }
        assert_eq!(ran_on_b(&three.split, &ns), ["node1"], "{name}");
    }
    // Its discrete-state files would be written on b: checkpoints are refused, naming it.
    let topo = fmu_pair(
        dir.path(),
        "checkpoints",
        fmus,
        &daemon.endpoint,
        "timed2.fmu",
        "",
    );
    let out = dir.path().join("checkpoints");
    let r = run(&[
        "run",
        arg(&topo),
        "-q",
        "--checkpoint-every",
        "10",
        "--out",
        arg(&out),
    ]);
    let err = r.stderr();
    assert_eq!(r.code(), Some(2), "{err}");
    assert!(
        err.contains("node1") && err.contains("its discrete-state files would be on that machine"),
        "{err}"
    );
}

/// The two-FMU network of the test above, `remote` on b, `extra` lines in `[simulation]`.
#[cfg(feature = "fmi")]
fn fmu_pair(
    dir: &Path,
    name: &str,
    fmus: &Path,
    endpoint: &str,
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
            "[simulation]\nh = 0.03\nt_end = 3.99\nrecord_every = 1\n{extra}\n[graph]\nnodes = 2\nedges = [{{ from = 2, to = 1 }}]\n[edge_defaults]\ndynamics = {{ model = \"integrator\", eta0 = [0.0] }}\n[[node]]\nid = 1\nhost = \"b\"\n{}\n[[node]]\nid = 2\n{}\n[hosts]\nb = {{ connect = \"{endpoint}\", key_file = \"b.key\" }}\n",
            plant(remote),
            plant("relay2.fmu"),
        ),
    )
    .unwrap();
    path
}

/// The rows of a run's trajectory.csv that are no accepted step's end (after t = 0): its
/// row evaluations, each written from the continuous extension.
fn interpolated_rows(dir: &Path) -> u64 {
    let steps = std::fs::read_to_string(dir.join("steps.csv")).expect("steps.csv");
    let ends: Vec<f64> = (steps.lines().skip(1))
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[3] == "1").then(|| f[0].parse::<f64>().unwrap() + f[1].parse::<f64>().unwrap())
        })
        .collect();
    let rows = std::fs::read_to_string(dir.join("trajectory.csv")).expect("trajectory.csv");
    (rows.lines().skip(2))
        .map(|l| l.split(',').next().unwrap().parse::<f64>().unwrap())
        .filter(|t| {
            !ends
                .iter()
                .any(|e| (e - t).abs() <= 1e-12 * t.abs().max(1.0))
        })
        .count() as u64
}
