//! Issue #13: runs split across hosts. A "host" is a `coordinator host` daemon in its own
//! network namespace (a veth pair with per-test addresses 10.213.x.0/30) and its own mount
//! namespace with a private /dev/shm, so its participants cannot share memory with the
//! coordinator's. Root only: `needs_root_…`, ignored by default (CI runs them in its second
//! pass). The placement checks without daemons run everywhere.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::util::{arg, assert_same_bytes, run, topology};

const COORDINATOR: &str = env!("CARGO_BIN_EXE_coordinator");

/// A network namespace joined to this one by a veth pair; removed (with the veth) on drop.
struct Netns {
    name: String,
    /// The namespace side's address.
    addr: String,
}

impl Netns {
    fn new(tag: &str) -> Self {
        let x = 1 + (std::process::id() as usize * 7 + tag.len() * 31 + nanos()) % 250;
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
    let split = dir.path().join("split");
    let local = dir.path().join("local");
    let r = run(&[
        "run",
        arg(&topo),
        "--steps",
        "5000",
        "-q",
        "--out",
        arg(&split),
    ]);
    assert_eq!(r.code(), Some(0), "{}", r.stderr());
    let r = run(&[
        "run",
        arg(&topo),
        "--in-process",
        "--steps",
        "5000",
        "-q",
        "--out",
        arg(&local),
    ]);
    assert_eq!(r.code(), Some(0), "{}", r.stderr());
    assert_same_bytes(&split.join("trajectory.csv"), &local.join("trajectory.csv"));
    // The relays' counters: samples crossed, the participants ran in the other namespace.
    let here = std::fs::read_link("/proc/self/ns/net")
        .expect("own netns")
        .display()
        .to_string();
    let there = ns.id();
    assert_ne!(here, there);
    for name in ["node3", "exo3", "node4", "exo4"] {
        let c: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(split.join("logs").join(format!("{name}.zenoh.json")))
                .unwrap_or_else(|e| panic!("{name}'s counters: {e}")),
        )
        .expect("counters json");
        assert_eq!(c["host"], "b");
        assert_eq!(c["remote_netns"].as_str(), Some(there.as_str()), "{c}");
        assert!(c["samples_received"].as_u64().unwrap_or(0) >= 5000, "{c}");
    }
    let summary = crate::util::read_summary(&split);
    let b = &summary["hosts"]["b"];
    assert!(b["samples_sent"].as_u64().unwrap_or(0) > 0, "{summary}");
    assert!(b["samples_received"].as_u64().unwrap_or(0) > 0, "{summary}");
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
