//! Runs split across hosts. A "host" is a `coordinator host` daemon in its own
//! network namespace (a veth pair with per-test addresses 10.213.x.0/30) and its own mount
//! namespace with a private /dev/shm, so its participants cannot share memory with the
//! coordinator's. Root only: `needs_root_…`, ignored by default (CI runs them in its second
//! pass). The placement checks without daemons run everywhere.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::util::{arg, assert_same_bytes, children_of, run, topology};

const COORDINATOR: &str = env!("CARGO_BIN_EXE_coordinator");

/// A network namespace joined to this one by a veth pair; removed (with the veth) on drop.
struct Netns {
    name: String,
    /// The namespace side's address.
    addr: String,
}

impl Netns {
    fn new(tag: &str) -> Self {
        let x = free_subnet();
        let name = format!("cosync-{tag}-{x}");
        let (outer, inner) = (format!("cvo{x}{tag}"), format!("cvi{x}{tag}"));
        let ip = |args: &[&str]| {
            let st = Command::new("ip").args(args).status().expect("ip");
            assert!(st.success(), "ip {args:?} failed");
        };
        let ns = Self {
            name: name.clone(),
            addr: format!("10.213.{x}.2"),
        };
        ip(&["netns", "add", &name]);
        ip(&[
            "link", "add", &outer, "type", "veth", "peer", "name", &inner,
        ]);
        ip(&["link", "set", &inner, "netns", &name]);
        ip(&["addr", "add", &format!("10.213.{x}.1/30"), "dev", &outer]);
        ip(&["link", "set", &outer, "up"]);
        ip(&[
            "-n",
            &name,
            "addr",
            "add",
            &format!("10.213.{x}.2/30"),
            "dev",
            &inner,
        ]);
        ip(&["-n", &name, "link", "set", &inner, "up"]);
        ip(&["-n", &name, "link", "set", "lo", "up"]);
        ns
    }

    /// The namespace's identity as /proc/PID/ns/net shows it (`net:[inode]`).
    fn id(&self) -> String {
        let out = Command::new("ip")
            .args(["netns", "exec", &self.name, "readlink", "/proc/self/ns/net"])
            .output()
            .expect("readlink");
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        // Deleting the namespace deletes the veth pair with it.
        let _ = Command::new("ip")
            .args(["netns", "del", &self.name])
            .status();
    }
}

/// A subnet 10.213.x.0/30 that no test of this binary holds and no interface uses.
fn free_subnet() -> usize {
    static TAKEN: std::sync::Mutex<Vec<usize>> = std::sync::Mutex::new(Vec::new());
    let mut taken = TAKEN.lock().unwrap_or_else(|e| e.into_inner());
    let used = Command::new("ip")
        .args(["-o", "addr"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    let start = std::process::id() as usize + nanos();
    (0..250)
        .map(|k| 1 + (start + k) % 250)
        .find(|x| !taken.contains(x) && !used.contains(&format!("10.213.{x}.")))
        .inspect(|x| taken.push(*x))
        .expect("a free 10.213.x.0/30 subnet")
}

fn nanos() -> usize {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos() as usize)
}

/// A host daemon in `ns` with a private /dev/shm; killed on drop.
struct Daemon {
    child: Child,
    endpoint: String,
}

impl Daemon {
    fn start(ns: &Netns, name: &str, key: &Path, extra: &[&str]) -> Self {
        let endpoint = format!("tcp/{}:7447", ns.addr);
        let mut script = format!(
            "mount -t tmpfs tmpfs /dev/shm && exec {COORDINATOR} host --listen {endpoint} --key-file {} --name {name} --log-dir /dev/shm/logs",
            key.display()
        );
        for e in extra {
            script.push(' ');
            script.push_str(e);
        }
        let child = Command::new("ip")
            .args([
                "netns", "exec", &ns.name, "unshare", "--mount", "sh", "-c", &script,
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("starting the host daemon");
        // Listening once its port answers.
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            let probe = Command::new("ip")
                .args([
                    "netns",
                    "exec",
                    &ns.name,
                    "sh",
                    "-c",
                    "ss -ltn | grep -q ':7447 '",
                ])
                .status();
            if probe.is_ok_and(|s| s.success()) {
                break;
            }
            assert!(
                Instant::now() < deadline,
                "the host daemon did not start listening"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        Self { child, endpoint }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn gen_key(dir: &Path, name: &str) -> PathBuf {
    let key = dir.join(format!("{name}.key"));
    let r = run(&["host", "--gen-key", arg(&key)]);
    assert_eq!(r.code(), Some(0), "{}", r.stderr());
    key
}

/// fig2-left with `placement` (extra lines per node id) and a `[hosts]` table.
fn fig2_left_split(dir: &Path, hosts: &str, on_b: &[usize]) -> PathBuf {
    let mut text = std::fs::read_to_string(topology("fig2-left")).expect("fig2-left");
    for id in on_b {
        text = text.replace(
            &format!("[[node]]\nid = {id}\n"),
            &format!("[[node]]\nid = {id}\nhost = \"b\"\n"),
        );
    }
    text.push_str(hosts);
    let path = dir.join("split.toml");
    std::fs::write(&path, text).expect("writing the topology");
    path
}

#[test]
fn check_shows_the_placement_and_the_samples_crossing_hosts() {
    let dir = tempfile::tempdir().expect("tempdir");
    let topo = fig2_left_split(
        dir.path(),
        "\n[hosts]\nb = { connect = \"tcp/127.0.0.1:7447\", key_file = \"b.key\" }\n",
        &[3, 4],
    );
    let r = run(&["check", arg(&topo)]);
    let out = r.stdout();
    assert!(out.contains("host b (tcp/127.0.0.1:7447"), "{out}");
    assert!(
        out.contains("node3, exo3, node4, exo4") || out.contains("exo3"),
        "{out}"
    );
    assert!(out.contains("samples crossing hosts per stage:"), "{out}");
    let r = run(&["check", arg(&topo), "--host", "b=tcp/127.0.0.1:9000"]);
    assert!(r.stdout().contains("tcp/127.0.0.1:9000"), "{}", r.stdout());
}

#[test]
fn an_unknown_host_is_refused_with_its_position() {
    let dir = tempfile::tempdir().expect("tempdir");
    let topo = fig2_left_split(
        dir.path(),
        "\n[hosts]\nc = { connect = \"tcp/127.0.0.1:7447\", key_file = \"c.key\" }\n",
        &[3],
    );
    let r = run(&["check", arg(&topo)]);
    assert_eq!(r.code(), Some(2), "{}", r.stderr());
    let err = r.stderr();
    assert!(
        err.contains("split.toml:")
            && err.contains("node[3].host")
            && err.contains("unknown host `b`"),
        "{err}"
    );
    let topo = fig2_left_split(
        dir.path(),
        "\n[hosts]\nb = { connect = \"udp/1.2.3.4:1\", key_file = \"b.key\" }\n",
        &[3],
    );
    let r = run(&["check", arg(&topo)]);
    assert_eq!(r.code(), Some(2), "{}", r.stderr());
    assert!(r.stderr().contains("hosts.b.connect"), "{}", r.stderr());
}

#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_fig2_left_split_across_a_namespace_is_byte_identical() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let ns = Netns::new("f2");
    let daemon = Daemon::start(&ns, "b", &key, &[]);
    let topo = fig2_left_split(
        dir.path(),
        &format!(
            "\n[hosts]\nb = {{ connect = \"{}\", key_file = \"b.key\" }}\n",
            daemon.endpoint
        ),
        &[3, 4],
    );
    let split = split_matches_in_process(dir.path(), &topo, 5000);
    // The relay's counters: the participants ran in the other namespace, and what crossed
    // is exactly what `check` counts per stage, once per stage, in one exchange per round.
    let here = std::fs::read_link("/proc/self/ns/net")
        .expect("own netns")
        .display()
        .to_string();
    let there = ns.id();
    assert_ne!(here, there);
    let summary = crate::util::read_summary(&split);
    let b = &summary["hosts"]["b"];
    let names: Vec<&String> = b["participants"]
        .as_object()
        .expect("participants")
        .keys()
        .collect();
    assert_eq!(names, ["exo3", "exo4", "node3", "node4"], "{summary}");
    for name in names {
        assert_eq!(
            b["participants"][name]["netns"].as_str(),
            Some(there.as_str()),
            "{summary}"
        );
    }
    let check = run(&["check", topo.to_str().unwrap()]);
    let crossing = crossings_per_stage(&check.stdout());
    let count = |k: &str| b[k].as_u64().unwrap_or_else(|| panic!("{k}: {summary}"));
    // Every stage of 5,000 steps and the final evaluation publishes each output once.
    let stages = 4 * 5000 + 1;
    assert_eq!(
        count("samples_sent") + count("samples_received"),
        crossing * stages,
        "{summary}"
    );
    assert!(count("samples_sent") > 0 && count("samples_received") > 0);
    // One record per participant of b per recorded row.
    let rows = std::fs::read_to_string(split.join("trajectory.csv"))
        .expect("trajectory")
        .lines()
        .count() as u64
        - 1;
    assert_eq!(count("records_received"), 4 * rows, "{summary}");
    // One exchange per round b takes part in: at most the rounds of a stage, per stage
    // (plus the prime and the exit), never one per participant.
    let rounds = summary["rounds_per_stage"]
        .as_u64()
        .expect("rounds_per_stage");
    assert!(count("exchanges") <= rounds * stages + 2, "{summary}");
}

/// `check`'s "samples crossing hosts per stage: N".
fn crossings_per_stage(check: &str) -> u64 {
    let line = check
        .lines()
        .find_map(|l| l.trim().strip_prefix("samples crossing hosts per stage: "))
        .unwrap_or_else(|| panic!("no crossing count in {check}"));
    line.split(':')
        .next()
        .unwrap()
        .trim()
        .parse()
        .expect("a count")
}

#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_a_coordinator_without_the_key_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let forged = gen_key(dir.path(), "forged");
    let ns = Netns::new("fk");
    let daemon = Daemon::start(&ns, "b", &key, &[]);
    let topo = fig2_left_split(
        dir.path(),
        &format!(
            "\n[hosts]\nb = {{ connect = \"{}\", key_file = \"{}\" }}\n",
            daemon.endpoint,
            forged.display()
        ),
        &[3],
    );
    let out = dir.path().join("out");
    let r = run(&["run", arg(&topo), "--steps", "50", "-q", "--out", arg(&out)]);
    assert_ne!(r.code(), Some(0));
    let log = std::fs::read_to_string(out.join("logs").join("node3.stderr")).unwrap_or_default();
    assert!(
        r.stderr().contains("does not hold this host's key")
            || log.contains("does not hold this host's key"),
        "{}\n{log}",
        r.stderr()
    );
}

/// Runs `topo` as placed (multi-process, across the hosts) and `--in-process` for `steps`
/// steps into `dir`, asserts that both `trajectory.csv` are byte-identical, and returns the
/// placed run's results folder.
fn split_matches_in_process(dir: &Path, topo: &Path, steps: u64) -> PathBuf {
    let split = dir.join("split");
    let local = dir.join("local");
    let steps = steps.to_string();
    for (out, mode) in [(&split, None), (&local, Some("--in-process"))] {
        let mut args = vec!["run", arg(topo), "--steps", &steps, "-q", "--out", arg(out)];
        args.extend(mode);
        let r = run(&args);
        assert_eq!(r.code(), Some(0), "{}", r.stderr());
    }
    assert_same_bytes(&split.join("trajectory.csv"), &local.join("trajectory.csv"));
    split
}

/// A long split run of fig2-left in the background, once it is past its start.
fn long_split_run(dir: &Path, daemon: &Daemon, out: &Path) -> (Child, PathBuf) {
    let topo = fig2_left_split(
        dir,
        &format!(
            "\n[hosts]\nb = {{ connect = \"{}\", key_file = \"b.key\" }}\n",
            daemon.endpoint
        ),
        &[3, 4],
    );
    let child = crate::util::coordinator()
        .args([
            "run",
            arg(&topo),
            "--steps",
            "1000000",
            "-q",
            "--out",
            arg(out),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("coordinator");
    // Running once the participants on b are computing: rows reach the trajectory.
    let deadline = Instant::now() + Duration::from_secs(60);
    let rows =
        || std::fs::read_to_string(out.join("trajectory.csv")).map_or(0, |t| t.lines().count());
    while rows() < 3 {
        assert!(Instant::now() < deadline, "the split run did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    (child, topo)
}

/// Waits for `child` to exit within `bound`; returns how long it took and its stderr.
fn exits_within(mut child: Child, bound: Duration) -> (Duration, i32, String) {
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            let mut err = String::new();
            use std::io::Read;
            if let Some(mut e) = child.stderr.take() {
                let _ = e.read_to_string(&mut err);
            }
            return (t0.elapsed(), status.code().unwrap_or(-1), err);
        }
        if t0.elapsed() > bound + Duration::from_secs(10) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the coordinator did not stop within {bound:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_a_killed_host_stops_the_run_within_two_seconds_naming_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let ns = Netns::new("hk");
    let mut daemon = Daemon::start(&ns, "b", &key, &[]);
    let out = dir.path().join("out");
    let (child, _) = long_split_run(dir.path(), &daemon, &out);
    let _ = daemon.child.kill();
    let (took, code, err) = exits_within(child, Duration::from_secs(2));
    eprintln!("the killed host stopped the run in {took:?}: {err}");
    assert!(took < Duration::from_secs(2), "took {took:?}: {err}");
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("host b") && err.contains("step") && err.contains("stage"),
        "{err}"
    );
    // Every completed record is kept.
    let summary = crate::util::read_summary(&out);
    assert_eq!(summary["status"], "failed", "{summary}");
    let rows = std::fs::read_to_string(out.join("trajectory.csv"))
        .unwrap()
        .lines()
        .count() as u64;
    assert!(
        rows > 1 && summary["records_on_disk"].as_u64() == Some(rows - 1),
        "{summary}"
    );
}

#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_a_silent_host_is_named_before_the_stage_timeout() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let ns = Netns::new("hs");
    let daemon = Daemon::start(&ns, "b", &key, &[]);
    let out = dir.path().join("out");
    let (child, _) = long_split_run(dir.path(), &daemon, &out);
    let pid = daemon.child.id() as i32;
    let _ = Command::new("kill")
        .args(["-STOP", &pid.to_string()])
        .status();
    let (took, code, err) = exits_within(child, Duration::from_secs(10));
    let _ = Command::new("kill")
        .args(["-CONT", &pid.to_string()])
        .status();
    assert!(
        took < Duration::from_secs(10),
        "took {took:?} (the stage timeout is 10 s): {err}"
    );
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("host b") && err.contains("step"), "{err}");
}

#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_a_killed_coordinator_frees_the_host_within_two_seconds_for_the_next_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let ns = Netns::new("ck");
    let daemon = Daemon::start(&ns, "b", &key, &[]);
    let out = dir.path().join("out");
    let (mut child, topo) = long_split_run(dir.path(), &daemon, &out);
    let host_pid = daemon.child.id();
    assert_eq!(
        children_of(host_pid).len(),
        4,
        "node3, exo3, node4, exo4 run on b"
    );
    let _ = child.kill();
    let t0 = Instant::now();
    let _ = child.wait();
    while !children_of(host_pid).is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(2),
            "the host's participants outlived the coordinator by 2 s: {:?}",
            children_of(host_pid)
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // The host takes the next run.
    let again = dir.path().join("again");
    let r = run(&[
        "run",
        arg(&topo),
        "--steps",
        "200",
        "-q",
        "--out",
        arg(&again),
    ]);
    assert_eq!(r.code(), Some(0), "{}", r.stderr());
}

#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_a_host_runs_custom_commands_only_from_its_allow_list() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let plant = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/debug/custom-plant");
    if !plant.exists() {
        let st = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
            .args(["build", "-p", "custom-plant"])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .status()
            .expect("cargo build");
        assert!(st.success());
    }
    let custom = format!(
        "[[node]]\nid = 3\nhost = \"b\"\nplant = {{ model = \"custom\", command = \"{}\", params = {{ a = 0.7, b = 0.8, eps = 0.08, current = 0.5 }}, sigma = 1.0, x0 = [1.0, 0.5] }}\n",
        plant.display()
    );
    let write = |endpoint: &str| {
        let mut text = std::fs::read_to_string(topology("fig2-left")).expect("fig2-left");
        text = text.replace("[[node]]\nid = 3\n", &custom);
        text.push_str(&format!(
            "\n[hosts]\nb = {{ connect = \"{endpoint}\", key_file = \"b.key\" }}\n"
        ));
        let p = dir.path().join("custom.toml");
        std::fs::write(&p, text).unwrap();
        p
    };
    {
        let ns = Netns::new("al");
        let daemon = Daemon::start(&ns, "b", &key, &[]);
        let topo = write(&daemon.endpoint);
        let out = dir.path().join("refused");
        let r = run(&["run", arg(&topo), "--steps", "20", "-q", "--out", arg(&out)]);
        assert_ne!(r.code(), Some(0));
        let log = std::fs::read_to_string(out.join("logs/host-b.stderr")).unwrap_or_default();
        assert!(
            log.contains("is not allowed on host b"),
            "{}\n{log}",
            r.stderr()
        );
    }
    let ns = Netns::new("am");
    let allow = plant.display().to_string();
    let daemon = Daemon::start(&ns, "b", &key, &["--allow", &allow]);
    let topo = write(&daemon.endpoint);
    let split = dir.path().join("allowed");
    let local = dir.path().join("local");
    let r = run(&[
        "run",
        arg(&topo),
        "--steps",
        "300",
        "-q",
        "--out",
        arg(&split),
    ]);
    assert_eq!(r.code(), Some(0), "{}", r.stderr());
    let mut local_text = std::fs::read_to_string(&topo).unwrap();
    local_text = local_text.replace("host = \"b\"\n", "");
    let local_topo = dir.path().join("custom-local.toml");
    std::fs::write(&local_topo, local_text).unwrap();
    let r = run(&[
        "run",
        arg(&local_topo),
        "--steps",
        "300",
        "-q",
        "--out",
        arg(&local),
    ]);
    assert_eq!(r.code(), Some(0), "{}", r.stderr());
    assert_same_bytes(&split.join("trajectory.csv"), &local.join("trajectory.csv"));
}

#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_cor2_on_three_hosts_is_byte_identical() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key_b = gen_key(dir.path(), "b");
    let key_c = gen_key(dir.path(), "c");
    let (ns_b, ns_c) = (Netns::new("cb"), Netns::new("cc"));
    let b = Daemon::start(&ns_b, "b", &key_b, &[]);
    let c = Daemon::start(&ns_c, "c", &key_c, &[]);
    let mut text = std::fs::read_to_string(topology("cor2")).expect("cor2");
    for (id, host) in [(4, "b"), (5, "b"), (6, "c")] {
        let entry = format!("[[edge]]\nid = {id}\n");
        assert!(
            text.contains(&entry),
            "cor2 has an [[edge]] entry for edge {id}"
        );
        text = text.replace(&entry, &format!("{entry}host = \"{host}\"\n"));
    }
    text.push_str(&format!(
        "\n[hosts]\nb = {{ connect = \"{}\", key_file = \"b.key\" }}\nc = {{ connect = \"{}\", key_file = \"c.key\" }}\n",
        b.endpoint, c.endpoint
    ));
    let topo = dir.path().join("cor2-split.toml");
    std::fs::write(&topo, text).unwrap();
    let split = split_matches_in_process(dir.path(), &topo, 5000);
    let summary = crate::util::read_summary(&split);
    for (host, ns, edges) in [
        ("b", &ns_b, vec!["edge4", "edge5"]),
        ("c", &ns_c, vec!["edge6"]),
    ] {
        let h = &summary["hosts"][host];
        assert!(h["samples_sent"].as_u64().unwrap_or(0) > 0, "{summary}");
        assert!(h["samples_received"].as_u64().unwrap_or(0) > 0, "{summary}");
        let names: Vec<&String> = h["participants"]
            .as_object()
            .expect("participants")
            .keys()
            .collect();
        assert_eq!(names, edges, "{summary}");
        for e in &edges {
            assert_eq!(
                h["participants"][e]["netns"].as_str(),
                Some(ns.id().as_str()),
                "{summary}"
            );
        }
    }
}

#[test]
fn bench_cross_host_measures_split_runs_identical_to_in_process() {
    let r = run(&[
        "bench",
        "--cross-host",
        "--cross-host-ring",
        "4",
        "--steps",
        "20",
        "--repeats",
        "1",
    ]);
    assert_eq!(r.code(), Some(0), "{}\n{}", r.stdout(), r.stderr());
    let out = r.stdout();
    assert!(out.contains("fig2-left, nodes 3-4 on b"), "{out}");
    assert!(out.contains("ring-4, nodes 3-4 on b"), "{out}");
    assert_eq!(out.matches("| yes").count(), 2, "{out}");
}
