//! Runs split across hosts. A "host" is a `coordinator host` daemon in its own
//! network namespace (a veth pair with per-test addresses 10.213.x.0/30) and its own mount
//! namespace with a private /dev/shm, so its participants cannot share memory with the
//! coordinator's. Root only: `needs_root_…`, ignored by default (CI runs them in its second
//! pass). The placement checks without daemons run everywhere.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::util::{arg, assert_same_bytes, children_of, run, topology};

mod attempts;
mod blocks;
mod combined;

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

/// A host daemon in `ns` with a private /dev/shm; killed on drop. Its log directory (the
/// participants' stderr, its status file) and its own stderr are in `logs`.
struct Daemon {
    child: Child,
    endpoint: String,
    name: String,
    logs: tempfile::TempDir,
}

impl Daemon {
    fn start(ns: &Netns, name: &str, key: &Path, extra: &[&str]) -> Self {
        let endpoint = format!("tcp/{}:7447", ns.addr);
        let logs = tempfile::tempdir().expect("tempdir");
        let mut script = format!(
            "mount -t tmpfs tmpfs /dev/shm && exec {COORDINATOR} host --listen {endpoint} --key-file {} --name {name} --log-dir {} 2>{}",
            key.display(),
            logs.path().join("logs").display(),
            logs.path().join("daemon.stderr").display()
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
            .stderr(Stdio::null())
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
        Self {
            child,
            endpoint,
            name: name.to_string(),
            logs,
        }
    }

    /// What the daemon wrote on stderr so far.
    fn log(&self) -> String {
        std::fs::read_to_string(self.logs.path().join("daemon.stderr")).unwrap_or_default()
    }

    /// The status board and the log once the daemon has recorded the end of its last session,
    /// which it does after the coordinator already has its results; fails after 30 s.
    fn once_the_session_ended(&self) -> (String, String) {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let (status, log) = (self.status(), self.log());
            if status.contains("completed") && log.contains("run completed") {
                return (status, log);
            }
            assert!(
                Instant::now() < deadline,
                "the daemon never recorded the session's end:\n{status}\n{log}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// `coordinator host --status` of this daemon.
    fn status(&self) -> String {
        let logs = self.logs.path().join("logs");
        let r = run(&[
            "host",
            "--status",
            "--name",
            &self.name,
            "--log-dir",
            arg(&logs),
        ]);
        assert_eq!(r.code(), Some(0), "{}", r.stderr());
        r.stdout()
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
    let topo = fig2_left_on_b(dir.path(), &daemon.endpoint);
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

/// Fig. 2 left with nodes 3 and 4 (and their exosystems) on host `b` at `endpoint`, whose key
/// is `b.key` in `dir`.
fn fig2_left_on_b(dir: &Path, endpoint: &str) -> PathBuf {
    fig2_left_split(
        dir,
        &format!("\n[hosts]\nb = {{ connect = \"{endpoint}\", key_file = \"b.key\" }}\n"),
        &[3, 4],
    )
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
    let topo = fig2_left_on_b(dir, &daemon.endpoint);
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
    // Every completed record is kept, and the summary blames what the message blames: the
    // host's relay.
    let summary = crate::util::read_summary(&out);
    assert_eq!(summary["status"], "failed", "{summary}");
    assert_eq!(summary["failed_participant"], "host-b", "{summary}");
    assert!(err.contains("host-b"), "{err}");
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

/// Words every message of the protocol has in the clear if it is not sealed: message
/// names, configuration and sample fields, the run secret's field.
const CLEAR: [&str; 7] = [
    "Command",
    "samples",
    "Hello",
    "secret",
    "configs",
    "participant",
    "Start",
];

/// What a stranger saw: how many frames on each session key, the first and the latest
/// ones (to replay), and how many held a word of [`CLEAR`].
#[derive(Default, Clone)]
struct Seen {
    frames: u64,
    first: Vec<(String, Vec<u8>)>,
    latest: std::collections::VecDeque<(String, Vec<u8>)>,
    in_clear: u64,
}

/// A Zenoh client that holds no key: it connects to a daemon's port, as anyone who can reach
/// it may, records what it is sent on any key, and publishes what it likes.
struct Stranger {
    session: cosync_multihost::zenoh_link::zenoh::Session,
    seen: std::sync::Arc<std::sync::Mutex<Seen>>,
    _subscriber: cosync_multihost::zenoh_link::zenoh::pubsub::Subscriber<()>,
}

impl Stranger {
    fn connect(endpoint: &str) -> Self {
        use cosync_multihost::zenoh_link::zenoh::Wait;
        let mut c = cosync_multihost::zenoh_link::zenoh::Config::default();
        for (k, v) in [
            ("mode", "\"client\"".to_string()),
            ("connect/endpoints", format!("[\"{endpoint}\"]")),
            ("scouting/multicast/enabled", "false".to_string()),
        ] {
            c.insert_json5(k, &v).expect("zenoh config");
        }
        let session = cosync_multihost::zenoh_link::zenoh::open(c)
            .wait()
            .expect("the stranger connects");
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Seen::default()));
        let into = seen.clone();
        let subscriber = session
            .declare_subscriber("**")
            .callback(move |s| {
                let key = s.key_expr().as_str().to_string();
                if !(key.ends_with("/down") || key.ends_with("/up")) {
                    return;
                }
                let bytes = s.payload().to_bytes().into_owned();
                let clear = CLEAR
                    .iter()
                    .any(|w| bytes.windows(w.len()).any(|b| b == w.as_bytes()));
                let mut seen = into.lock().unwrap();
                seen.frames += 1;
                seen.in_clear += u64::from(clear);
                if seen.first.len() < 20 {
                    seen.first.push((key, bytes));
                } else {
                    seen.latest.push_back((key, bytes));
                    if seen.latest.len() > 20 {
                        seen.latest.pop_front();
                    }
                }
            })
            .wait()
            .expect("subscribing to everything");
        Self {
            session,
            seen,
            _subscriber: subscriber,
        }
    }

    fn put(&self, key: &str, bytes: Vec<u8>) {
        use cosync_multihost::zenoh_link::zenoh::Wait;
        let _ = self
            .session
            .put(key, bytes)
            .congestion_control(cosync_multihost::zenoh_link::zenoh::qos::CongestionControl::Block)
            .wait();
    }

    /// Declares a liveliness token on `key` and withdraws it at once: what a side sees when
    /// the other's session closes.
    fn fake_withdrawal(&self, key: &str) {
        use cosync_multihost::zenoh_link::zenoh::Wait;
        if let Ok(token) = self.session.liveliness().declare_token(key).wait() {
            std::thread::sleep(Duration::from_millis(20));
            let _ = token.undeclare().wait();
        }
    }

    fn seen(&self) -> Seen {
        self.seen.lock().unwrap().clone()
    }
}

/// A relay's `Open` as a stranger can make one: the frame's first byte and 32 bytes.
fn open_frame(fill: u8) -> Vec<u8> {
    let mut f = vec![0xC1];
    f.extend_from_slice(&[fill; 32]);
    f
}

/// A 32-hex-digit session id from a counter.
fn session_id(k: u64) -> String {
    format!("{k:032x}")
}

#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_a_stranger_on_the_port_learns_nothing_and_changes_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let ns = Netns::new("st");
    let daemon = Daemon::start(&ns, "b", &key, &[]);
    let stranger = Stranger::connect(&daemon.endpoint);
    let topo = fig2_left_on_b(dir.path(), &daemon.endpoint);
    let split = dir.path().join("split");
    let mut child = crate::util::coordinator()
        .args([
            "run",
            arg(&topo),
            "--steps",
            "200",
            "-q",
            "--out",
            arg(&split),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("coordinator");
    // As soon as the session's keys show, and until the run ends: `Stop` as the old protocol
    // spelled it, garbage, every frame seen so far replayed on its own key, a handshake
    // restarted, forged challenges, and the liveliness tokens of both sides withdrawn.
    let deadline = Instant::now() + Duration::from_secs(300);
    let mut attacks = 0;
    while child.try_wait().expect("try_wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let (_, _, err) = exits_within(child, Duration::from_secs(1));
            panic!("the split run did not end: {err}\ndaemon: {}", daemon.log());
        }
        let seen = stranger.seen();
        let Some(down) = seen
            .first
            .iter()
            .map(|(k, _)| k.clone())
            .find(|k| k.ends_with("/down"))
        else {
            std::thread::sleep(Duration::from_millis(5));
            continue;
        };
        let base = down.trim_end_matches("/down").to_string();
        let up = format!("{base}/up");
        for k in [&down, &up] {
            stranger.put(k, b"\"Stop\"".to_vec());
            stranger.put(k, vec![0xC4; 64]);
            stranger.put(k, open_frame(attacks as u8));
            let mut challenge = vec![0xC2];
            challenge.extend_from_slice(&[9; 96]);
            stranger.put(k, challenge);
        }
        for (k, bytes) in seen.first.iter().chain(&seen.latest) {
            stranger.put(k, bytes.clone());
        }
        stranger.fake_withdrawal(&format!("{base}/alive"));
        stranger.fake_withdrawal("cosync/v2/b/alive");
        attacks += 1;
        std::thread::sleep(Duration::from_millis(100));
    }
    let (_, code, err) = exits_within(child, Duration::from_secs(1));
    assert_eq!(
        code,
        0,
        "the disturbed run failed: {err}\ndaemon: {}",
        daemon.log()
    );
    assert!(
        attacks > 0,
        "the run ended before the stranger saw its keys"
    );
    let local = dir.path().join("local");
    let r = run(&[
        "run",
        arg(&topo),
        "--steps",
        "200",
        "-q",
        "--in-process",
        "--out",
        arg(&local),
    ]);
    assert_eq!(r.code(), Some(0), "{}", r.stderr());
    assert_same_bytes(&split.join("trajectory.csv"), &local.join("trajectory.csv"));
    // It saw the traffic, and none of it in the clear: no message name, no configuration,
    // no secret, no sample (its own frames carry none of these words either).
    let seen = stranger.seen();
    assert!(seen.frames > 100, "the stranger saw {} frames", seen.frames);
    assert_eq!(seen.in_clear, 0, "{} frames in the clear", seen.in_clear);
    // Both sides counted what they ignored, and the daemon says so.
    let summary = crate::util::read_summary(&split);
    let ignored = summary["hosts"]["b"]["frames_ignored"]
        .as_u64()
        .unwrap_or(0);
    assert!(ignored > 0, "{summary}");
    let (status, log) = daemon.once_the_session_ended();
    assert!(status.contains("host b: listening on"), "{status}");
    assert!(log.contains("opened by a holder of the key"), "{log}");
}

#[test]
#[ignore = "needs root: network namespaces (CI's second pass)"]
fn needs_root_a_split_runs_shared_memory_on_the_host_is_owner_only() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let ns = Netns::new("sm");
    let daemon = Daemon::start(&ns, "b", &key, &[]);
    let out = dir.path().join("out");
    let (mut child, _) = long_split_run(dir.path(), &daemon, &out);
    // The daemon's private /dev/shm, as its participants see it, while they run (the
    // directory itself is the usual sticky 1777).
    let found = Command::new("nsenter")
        .args([
            "-t",
            &daemon.child.id().to_string(),
            "-m",
            "find",
            "/dev/shm",
            "-mindepth",
            "1",
            "-perm",
            "/o=rwx",
        ])
        .output()
        .expect("nsenter find");
    let listed = Command::new("nsenter")
        .args([
            "-t",
            &daemon.child.id().to_string(),
            "-m",
            "find",
            "/dev/shm",
            "-name",
            "*global_mgmt",
        ])
        .output()
        .expect("nsenter find");
    let _ = child.kill();
    let _ = child.wait();
    assert!(
        found.status.success(),
        "{}",
        String::from_utf8_lossy(&found.stderr)
    );
    let counters = String::from_utf8_lossy(&listed.stdout).to_string();
    assert!(
        counters.contains("global_mgmt"),
        "the host's run has a node counter: {counters:?}"
    );
    let open = String::from_utf8_lossy(&found.stdout).to_string();
    assert!(
        open.trim().is_empty(),
        "accessible to others on the host: {open}"
    );
}

/// Another user writing into every file of the host's shared memory it can open, as fast as
/// it can, for the whole time: 20 split runs in a row all complete with the bytes of the
/// in-process run, and not one file of theirs (node counter, connection, data or service
/// segment) is ever writable by that user.
///
/// The writer opens without `O_CREAT` (`dd conv=nocreat`): the shell's `1<>` creates a file
/// that was removed between `find` and the write, which then belongs to the writer and reads
/// as a successful write into the run's memory although the run never had such a file.
#[test]
#[ignore = "needs root: network namespaces and another user (CI's second pass)"]
fn needs_root_split_runs_pass_while_nobody_writes_into_the_hosts_shared_memory() {
    use std::os::unix::process::CommandExt;
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let ns = Netns::new("nb");
    let daemon = Daemon::start(&ns, "b", &key, &[]);
    let topo = fig2_left_on_b(dir.path(), &daemon.endpoint);
    // The writer lives in the daemon's mount namespace (its private /dev/shm) as `nobody`;
    // `dd conv=notrunc,nocreat` writes a byte at the start of each existing file it can open.
    let mut writer = Command::new("nsenter")
        .args([
            "-t",
            &daemon.child.id().to_string(),
            "-m",
            "setpriv",
            "--reuid=65534",
            "--regid=65534",
            "--clear-groups",
            "sh",
            "-c",
            "while :; do for f in $(find /dev/shm -type f 2>/dev/null); do printf x | dd of=\"$f\" conv=notrunc,nocreat status=none 2>/dev/null && echo \"wrote $f\"; done; done",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .expect("the nobody writer");
    let local = dir.path().join("local");
    let r = run(&[
        "run",
        arg(&topo),
        "--steps",
        "200",
        "-q",
        "--in-process",
        "--out",
        arg(&local),
    ]);
    assert_eq!(r.code(), Some(0), "{}", r.stderr());
    let mut failed = Vec::new();
    for k in 0..20 {
        let out = dir.path().join(format!("split{k}"));
        let r = run(&[
            "run",
            arg(&topo),
            "--steps",
            "200",
            "-q",
            "--out",
            arg(&out),
        ]);
        if r.code() != Some(0) {
            failed.push(format!("run {k}: exit {:?}: {}", r.code(), r.stderr()));
            continue;
        }
        assert_same_bytes(&out.join("trajectory.csv"), &local.join("trajectory.csv"));
    }
    let _ = rustix::process::kill_process_group(
        rustix::process::Pid::from_raw(writer.id() as i32).expect("pid"),
        rustix::process::Signal::KILL,
    );
    let _ = writer.wait();
    let mut wrote = String::new();
    if let Some(mut o) = writer.stdout.take() {
        use std::io::Read;
        let _ = o.read_to_string(&mut wrote);
    }
    assert!(
        failed.is_empty(),
        "{} of 20 split runs failed: {failed:#?}",
        failed.len()
    );
    // No file of the runs was writable by another user at any moment: not the node counter
    // (made owner-only before any node exists), not a segment iceoryx2 made.
    assert!(
        wrote.trim().is_empty(),
        "nobody wrote into the host's shared memory:\n{wrote}"
    );
}

/// A free TCP port on the loopback interface.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn threads_of(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("Threads:"))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no thread count for pid {pid}: {status}"))
}

/// The daemon's board as `--status` prints it: `handshakes answered: N, shed …: M, …`.
fn answered(status: &str) -> u64 {
    let n = |label: &str| -> u64 {
        status
            .split(label)
            .nth(1)
            .and_then(|t| t.split(|c: char| !c.is_ascii_digit()).next())
            .and_then(|t| t.parse().ok())
            .unwrap_or(0)
    };
    n("handshakes answered: ") + n("shed (sessions full): ")
}

#[test]
fn an_open_flood_is_answered_without_threads_or_sessions() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = gen_key(dir.path(), "b");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let logs = dir.path().join("logs");
    let stderr = std::fs::File::create(dir.path().join("daemon.stderr")).expect("stderr file");
    let mut daemon = crate::util::coordinator()
        .args([
            "host",
            "--listen",
            &endpoint,
            "--key-file",
            arg(&key),
            "--name",
            "b",
            "--log-dir",
            arg(&logs),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .expect("the daemon");
    struct Reap<'a>(&'a mut Child);
    impl Drop for Reap<'_> {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let pid = daemon.id();
    let _reap = Reap(&mut daemon);
    let addr = endpoint.trim_start_matches("tcp/").to_string();
    let deadline = Instant::now() + Duration::from_secs(20);
    while std::net::TcpStream::connect(&addr).is_err() {
        assert!(Instant::now() < deadline, "the daemon did not listen");
        std::thread::sleep(Duration::from_millis(50));
    }
    let status = || {
        let r = run(&["host", "--status", "--name", "b", "--log-dir", arg(&logs)]);
        assert_eq!(r.code(), Some(0), "{}", r.stderr());
        r.stdout()
    };
    let stranger = Stranger::connect(&endpoint);
    // The count once a peer is connected and a first handshake answered (Zenoh's pools
    // exist then), against which the flood must add nothing.
    stranger.put(
        &format!("cosync/v2/b/{}/down", session_id(u64::MAX)),
        open_frame(1),
    );
    while answered(&status()) < 1 {
        assert!(
            Instant::now() < deadline,
            "no answer to one Open: {}",
            status()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let before = threads_of(pid);
    let flood: u64 = 20_000;
    let t0 = Instant::now();
    let mut most = before;
    for k in 0..flood {
        stranger.put(
            &format!("cosync/v2/b/{}/down", session_id(k)),
            open_frame(k as u8),
        );
        if k % 1000 == 0 {
            most = most.max(threads_of(pid));
        }
    }
    let sent = Instant::now();
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        most = most.max(threads_of(pid));
        let s = status();
        if answered(&s) > flood {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the flood was not worked off: {s}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let s = status();
    eprintln!(
        "threads: {before} before, at most {most} during a flood of {flood} Opens (sent in {:?}, worked off {:?} later)",
        t0.elapsed() - sent.elapsed(),
        sent.elapsed()
    );
    assert!(
        most <= before,
        "threads grew from {before} to {most} under the flood"
    );
    assert!(s.contains("no live sessions"), "{s}");
}
