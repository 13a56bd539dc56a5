//! Isolation and security: runs do not see each other (two at once give the bytes
//! of a run alone; reruns give the same bytes), a run's shared memory is its user's only
//! (owner-only directories and files; a probe as user `nobody` can neither read nor write
//! them), and a process that does not hold the run's secret cannot join it.

use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use cosync_core::network::Network;
use cosync_core::schedule::Plan;
use cosync_runtime::barrier::{BarrierClient, BarrierHost, OpenError};
use cosync_runtime::plane::ServiceSpec;
use cosync_runtime::protocol::{AgentConfig, Hello, InputWiring, PROTOCOL_VERSION, RunInfo, Start};
use cosync_runtime::transport::RunLocation;

use crate::util::{self, assert_same_bytes, coordinator, read_summary, topology};

/// How long any coordinator of these tests may take before the test gives up (never hang).
const WATCHDOG: Duration = Duration::from_secs(60);

// ---------------------------------------------------------------------------------------------
// Processes.

/// A child process that is stopped on every exit path of the test, failed assertions
/// included: a coordinator gets SIGINT (so that it stops its participants and removes its
/// files) and SIGKILL if it has not exited 5 s later.
struct Guard {
    child: Option<Child>,
    what: String,
}

impl Guard {
    fn spawn(mut cmd: Command, what: &str) -> Self {
        let child = cmd
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
        Self {
            child: Some(child),
            what: what.to_string(),
        }
    }

    fn pid(&self) -> u32 {
        self.child.as_ref().expect("running").id()
    }

    fn running(&mut self) -> bool {
        self.child
            .as_mut()
            .is_some_and(|c| c.try_wait().ok().flatten().is_none())
    }

    fn signal(&self, signal: rustix::process::Signal) {
        if let Some(c) = &self.child
            && let Some(pid) = rustix::process::Pid::from_raw(c.id() as i32)
        {
            let _ = rustix::process::kill_process(pid, signal);
        }
    }

    /// Waits for the exit (at most [`WATCHDOG`]); returns the status and stderr.
    fn wait(&mut self) -> (ExitStatus, String) {
        let mut child = self.child.take().expect("still running");
        let deadline = Instant::now() + WATCHDOG;
        // Drain stderr while waiting, so that a chatty child cannot block on a full pipe.
        let reader = child.stderr.take().map(|mut e| {
            std::thread::spawn(move || {
                let mut s = String::new();
                let _ = e.read_to_string(&mut s);
                s
            })
        });
        let status = loop {
            if let Some(s) = child.try_wait().expect("try_wait") {
                break s;
            }
            if Instant::now() >= deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!("{} (pid {}) hangs: killed it", self.what, child.id());
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let stderr = reader
            .map(|r| r.join().unwrap_or_default())
            .unwrap_or_default();
        (status, stderr)
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        let Some(mut child) = self.child.take() else {
            return;
        };
        if child.try_wait().ok().flatten().is_some() {
            return;
        }
        if let Some(pid) = rustix::process::Pid::from_raw(child.id() as i32) {
            let _ = rustix::process::kill_process(pid, rustix::process::Signal::INT);
        }
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if child.try_wait().ok().flatten().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = child.kill();
        let _ = child.wait();
    }
}

/// `coordinator run TOPOLOGY --out OUT -q ARGS`, stdout discarded, stderr piped.
fn start_run(topo: &Path, out: &Path, args: &[&str]) -> Guard {
    let mut cmd = coordinator();
    cmd.arg("run")
        .arg(topo)
        .arg("--out")
        .arg(out)
        .arg("-q")
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    Guard::spawn(cmd, &format!("coordinator run {}", topo.display()))
}

fn assert_completed(g: &mut Guard) {
    let what = g.what.clone();
    let (status, stderr) = g.wait();
    assert!(status.success(), "{what}: {status}\n{stderr}");
}

// ---------------------------------------------------------------------------------------------
// Shared memory of a live run.

fn uid() -> u32 {
    rustix::process::getuid().as_raw()
}

fn base() -> PathBuf {
    PathBuf::from(format!("/dev/shm/cosync-{}", uid()))
}

/// A long run of fig2-left (8 participants), started and waited for until it is set up and
/// has recorded step 0: every shared-memory file of the run exists by then.
struct LiveRun {
    guard: Guard,
    id: String,
    dir: PathBuf,
    out: PathBuf,
    _tmp: tempfile::TempDir,
}

impl LiveRun {
    fn start() -> Self {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let mut guard = start_run(
            &topology("fig2-left"),
            &out,
            &["--steps", "2000000", "--record-every", "1000"],
        );
        let pid = guard.pid();
        let deadline = Instant::now() + WATCHDOG;
        let id = loop {
            let rows = std::fs::read_to_string(out.join("trajectory.csv"))
                .map_or(0, |t| t.lines().count());
            if rows >= 2
                && let Some(id) = util::run_dir_with_pid(&base(), pid)
            {
                break id;
            }
            if !guard.running() {
                let (status, stderr) = guard.wait();
                panic!("the long run ended early ({status}):\n{stderr}");
            }
            assert!(
                Instant::now() < deadline,
                "the long run did not get going within {WATCHDOG:?}"
            );
            std::thread::sleep(Duration::from_millis(10));
        };
        Self {
            guard,
            dir: base().join(&id),
            id,
            out,
            _tmp: tmp,
        }
    }

    /// Rows in trajectory.csv so far (header excluded).
    fn rows(&self) -> usize {
        std::fs::read_to_string(self.out.join("trajectory.csv"))
            .map_or(0, |t| t.lines().count().saturating_sub(1))
    }

    /// `/dev/shm/cosync_<id>_*`: iceoryx2's segments of this run.
    fn segments(&self) -> Vec<PathBuf> {
        let prefix = format!("cosync_{}_", self.id);
        let mut found: Vec<PathBuf> = std::fs::read_dir("/dev/shm")
            .expect("/dev/shm")
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
            .map(|e| e.path())
            .collect();
        found.sort();
        found
    }

    /// Stops the run with SIGINT: exit code 130, a summary that says "interrupted" and no
    /// participant at fault.
    fn interrupt(mut self) {
        self.guard.signal(rustix::process::Signal::INT);
        let (status, stderr) = self.guard.wait();
        assert_eq!(status.code(), Some(130), "stderr:\n{stderr}");
        let summary = read_summary(&self.out);
        assert_eq!(summary["status"], "interrupted", "{summary:#}");
        assert!(
            summary.get("failed_participant").is_none() && summary.get("error").is_none(),
            "{summary:#}"
        );
        assert!(
            !self.dir.exists() && self.segments().is_empty(),
            "run {} left files behind",
            self.id
        );
    }
}

/// `rwx` form of the permission bits, for messages.
fn mode_of(meta: &std::fs::Metadata) -> String {
    format!("{:04o}", meta.permissions().mode() & 0o7777)
}

// ---------------------------------------------------------------------------------------------
// Runs do not see each other.

#[test]
fn two_runs_at_once_give_the_bytes_of_a_run_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let topo = topology("fig2-left");
    let steps = ["--steps", "1000"];
    let alone = tmp.path().join("alone");
    assert_completed(&mut start_run(&topo, &alone, &steps));

    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let mut first = start_run(&topo, &a, &steps);
    let mut second = start_run(&topo, &b, &steps);
    assert_completed(&mut first);
    assert_completed(&mut second);
    assert_same_bytes(&alone.join("trajectory.csv"), &a.join("trajectory.csv"));
    assert_same_bytes(&alone.join("trajectory.csv"), &b.join("trajectory.csv"));
    for dir in [&alone, &a, &b] {
        let s = read_summary(dir);
        assert_eq!(s["status"], "completed", "{s:#}");
        assert_eq!(s["mode"], "multi-process", "{s:#}");
    }
}

#[test]
fn reruns_are_byte_identical() {
    // Edge controllers (Theorem 2): two rounds per stage, 13 processes.
    let tmp = tempfile::tempdir().unwrap();
    let topo = topology("fig2-right");
    let steps = ["--steps", "400", "--record-every", "1"];
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    assert_completed(&mut start_run(&topo, &a, &steps));
    assert_completed(&mut start_run(&topo, &b, &steps));
    assert_same_bytes(&a.join("trajectory.csv"), &b.join("trajectory.csv"));
}

// ---------------------------------------------------------------------------------------------
// A run's files are its user's only.

#[test]
fn a_live_runs_files_are_owner_only() {
    let run = LiveRun::start();
    let me = uid();
    let mut bad = Vec::new();

    for (dir, what) in [
        (base(), "the per-user base directory"),
        (run.dir.clone(), "the run directory"),
    ] {
        let meta =
            std::fs::symlink_metadata(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        if !meta.is_dir() || meta.uid() != me || meta.permissions().mode() & 0o777 != 0o700 {
            bad.push(format!(
                "{what} {}: {} uid {}, expected a directory of mode 0700 owned by uid {me}",
                dir.display(),
                mode_of(&meta),
                meta.uid()
            ));
        }
    }

    // Everything under the run directory. iceoryx2 makes its own directories in there
    // (nodes/, services/) 0750: reachable only through the 0700 run directory, and without
    // any bit for others.
    let mut inside = Vec::new();
    util::walk(&run.dir, &mut inside);
    assert!(
        inside.iter().any(|p| p.ends_with("barrier")),
        "no barrier in {}: {inside:?}",
        run.dir.display()
    );
    for p in &inside {
        let meta = std::fs::symlink_metadata(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let mode = meta.permissions().mode();
        let leak = if meta.is_dir() {
            mode & 0o007
        } else {
            mode & 0o077
        };
        if meta.uid() != me || leak != 0 || meta.file_type().is_symlink() {
            bad.push(format!(
                "{}: {} uid {}",
                p.display(),
                mode_of(&meta),
                meta.uid()
            ));
        }
    }

    // iceoryx2's segments in /dev/shm: every one owner-only (iceoryx2 makes its node counter
    // segment world-writable; the coordinator takes those bits off).
    let segments = run.segments();
    assert!(
        segments
            .iter()
            .any(|p| p.to_string_lossy().ends_with(".data")),
        "no iceoryx2 data segment of run {} in /dev/shm: {segments:?}",
        run.id
    );
    for p in &segments {
        let meta = std::fs::symlink_metadata(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        if !meta.is_file() || meta.uid() != me || meta.permissions().mode() & 0o077 != 0 {
            bad.push(format!(
                "{}: {} uid {}",
                p.display(),
                mode_of(&meta),
                meta.uid()
            ));
        }
    }
    eprintln!(
        "run {}: {} entries under {} and {} segments in /dev/shm checked",
        run.id,
        inside.len(),
        run.dir.display(),
        segments.len()
    );
    assert!(
        bad.is_empty(),
        "entries of run {} that others may use:\n  {}",
        run.id,
        bad.join("\n  ")
    );
    run.interrupt();
}

/// How to run a command as user `nobody` (uid/gid 65534), if this process may and can.
fn as_nobody() -> Result<Vec<String>, String> {
    if uid() != 0 {
        return Err(format!("the tests run as uid {}, not root", uid()));
    }
    let on_path = |name: &str| {
        std::env::var_os("PATH").and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|d| d.join(name))
                .find(|p| p.is_file())
        })
    };
    if let Some(p) = on_path("setpriv") {
        return Ok(vec![
            p.display().to_string(),
            "--reuid=65534".into(),
            "--regid=65534".into(),
            "--clear-groups".into(),
            "--".into(),
        ]);
    }
    if let Some(p) = on_path("runuser") {
        return Ok(vec![
            p.display().to_string(),
            "-u".into(),
            "nobody".into(),
            "--".into(),
        ]);
    }
    Err("neither setpriv nor runuser is installed".into())
}

/// For every path: `read PATH` if it opened for reading, `write PATH` if it opened for writing
/// (without creating or changing anything), `list PATH` if a directory could be listed,
/// `create PATH` if a file could be created in it.
const PROBE: &str = r#"
for f in "$@"; do
  if [ -d "$f" ]; then
    if ls "$f" >/dev/null 2>&1; then echo "list $f"; fi
    if ( : > "$f/.probe" ) 2>/dev/null; then echo "create $f"; rm -f "$f/.probe"; fi
  else
    if dd if="$f" of=/dev/null bs=1 count=1 status=none 2>/dev/null; then echo "read $f"; fi
    if dd if=/dev/null of="$f" conv=notrunc,nocreat status=none 2>/dev/null; then echo "write $f"; fi
  fi
done
echo done
"#;

/// Needs root (to become `nobody`) and `setpriv` or `runuser`: ignored by a plain
/// `cargo test`, run by `.ci/run` (`-- --ignored needs_`), and a failure, not a skip, when run
/// without them.
#[test]
#[ignore = "needs root and the nobody user; .ci/run runs it"]
fn another_user_can_neither_read_nor_write_a_live_run_needs_root() {
    let prefix = as_nobody().unwrap_or_else(|why| {
        panic!("this test needs root and setpriv or runuser to probe a run as `nobody`: {why}")
    });
    // A file anyone may read and write: the probe must report both, or it proves nothing.
    let control = tempfile::Builder::new()
        .prefix("cosync-probe-")
        .tempfile_in("/tmp")
        .unwrap();
    std::fs::set_permissions(control.path(), std::fs::Permissions::from_mode(0o666)).unwrap();
    let control = control.path().to_path_buf();

    let run = LiveRun::start();
    let segments = run.segments();
    let pick = |suffix: &str| {
        segments
            .iter()
            .find(|p| p.to_string_lossy().ends_with(suffix))
            .cloned()
            .unwrap_or_else(|| panic!("no `*{suffix}` segment of run {}: {segments:?}", run.id))
    };
    let mut targets = vec![
        run.dir.join("barrier"),
        run.dir.join("services"),
        run.dir.clone(),
        base(),
        pick(".data"),
        pick(".dynamic"),
        pick(".connection"),
    ];
    // iceoryx2's node counter, created world-writable by iceoryx2 0.10.
    targets.extend(
        segments
            .iter()
            .filter(|p| p.to_string_lossy().ends_with(".global_mgmt"))
            .cloned(),
    );
    let mut cmd = Command::new(&prefix[0]);
    cmd.args(&prefix[1..])
        .args(["/bin/sh", "-c", PROBE, "probe"])
        .arg(&control)
        .args(&targets)
        .stdin(Stdio::null())
        .current_dir("/");
    let probe = cmd.output().expect("run the probe");
    let stdout = String::from_utf8_lossy(&probe.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&probe.stderr).into_owned();
    if !probe.status.success() || !stdout.contains("done") {
        run.interrupt();
        panic!(
            "the probe as nobody did not run ({}), so nothing was checked: {stderr}",
            probe.status
        );
    }
    let control = control.display().to_string();
    assert!(
        stdout.contains(&format!("read {control}")) && stdout.contains(&format!("write {control}")),
        "the probe cannot even use a file of mode 0666, so it proves nothing:\n{stdout}{stderr}"
    );
    let allowed: Vec<&str> = stdout
        .lines()
        .filter(|l| *l != "done" && !l.ends_with(&control))
        .collect();
    eprintln!(
        "probe as nobody: {} paths of run {} denied",
        targets.len(),
        run.id
    );
    assert!(
        allowed.is_empty(),
        "user nobody could use run {}'s files:\n  {}",
        run.id,
        allowed.join("\n  ")
    );
    // The run did not notice.
    assert!(run.rows() >= 1);
    run.interrupt();
}

// ---------------------------------------------------------------------------------------------
// Without the secret, no one joins.

#[test]
fn barrier_refuses_a_wrong_secret() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("barrier");
    let secret = [0x0123_4567_89ab_cdef, 0xfedc_ba98_7654_3210];
    let _host = BarrierHost::create(&path, 3, secret).unwrap();
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600, "the barrier segment is owner-only");

    for wrong in [
        [secret[0], secret[1] ^ 1],
        [secret[0] ^ (1 << 63), secret[1]],
        [0, 0],
    ] {
        match BarrierClient::open(&path, wrong, 0) {
            Err(OpenError::WrongRun { path: p }) => assert_eq!(p, path.display().to_string()),
            Err(e) => panic!("expected WrongRun for secret {wrong:x?}, got {e}"),
            Ok(_) => panic!("a wrong secret {wrong:x?} opened the barrier"),
        }
    }
    assert!(matches!(
        BarrierClient::open(&path, secret, 3),
        Err(OpenError::Index {
            index: 3,
            participants: 3
        })
    ));
    BarrierClient::open(&path, secret, 2).expect("the right secret opens it");

    // Something that is not a barrier at all: too short, or the right size without the magic.
    let short = dir.path().join("short");
    std::fs::write(&short, [0u8; 16]).unwrap();
    assert!(matches!(
        BarrierClient::open(&short, secret, 0),
        Err(OpenError::WrongRun { .. })
    ));
    let blank = dir.path().join("blank");
    std::fs::write(
        &blank,
        vec![0u8; std::fs::metadata(&path).unwrap().len() as usize],
    )
    .unwrap();
    assert!(matches!(
        BarrierClient::open(&blank, secret, 0),
        Err(OpenError::WrongRun { .. })
    ));
}

/// A participant executable started by a stray process with a forged configuration: the right
/// run id, barrier and iceoryx2 location of a live run, but not its secret (only the spawning
/// coordinator has it, on the pipes of its own children). It is refused at the barrier before
/// it touches the data plane, and the live run goes on undisturbed.
#[test]
fn a_participant_with_a_forged_configuration_cannot_join_a_live_run() {
    let run = LiveRun::start();
    let topo = topology("fig2-left");
    let text = std::fs::read_to_string(&topo).unwrap();
    let parsed = cosync_core::topology::parse(&text, "fig2-left.toml", None).unwrap();
    let network = Network::build(&parsed);
    let participant = network.participants[0].clone();
    let config = AgentConfig {
        control: None,
        protocol: PROTOCOL_VERSION,
        run: RunInfo {
            id: run.id.clone(),
            // 32 hex digits, but not the run's.
            secret: "00112233445566778899aabbccddeeff".into(),
            location: RunLocation {
                root: run.dir.display().to_string(),
                prefix: format!("cosync_{}_", run.id),
            },
            barrier: run.dir.join("barrier").display().to_string(),
            // The agent checks that its parent is the coordinator: here the parent is us.
            coordinator_pid: std::process::id(),
            wait_slice_s: 0.2,
        },
        index: 0,
        participant: participant.clone(),
        h: parsed.simulation.h,
        steps: 2_000_000,
        record_every: 1000,
        events: Vec::new(),
        first_step: 0,
        first_h: None,
        discrete_state: None,
        checkpoint: None,
    };
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_plant-agent"));
    cmd.stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut agent = Guard::spawn(cmd, "a forged plant-agent");
    let child = agent.child.as_mut().unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    writeln!(stdin, "{}", config.to_line()).unwrap();
    let mut line = String::new();
    stdout.read_line(&mut line).expect("the agent's hello");
    let hello = Hello::from_line(&line).unwrap_or_else(|e| panic!("not a hello ({e}): {line:?}"));
    assert_eq!(hello.secret, config.run.secret);
    let spec = |name: &str, len: usize| ServiceSpec {
        name: name.into(),
        len,
        max_publishers: 1,
        max_subscribers: 4,
        buffer: 4,
    };
    let start = Start {
        plan: Plan {
            level: 0,
            output_round: None,
            derivative_round: 1,
        },
        rounds: 1,
        method: Default::default(),
        output: spec(&format!("out/{}", participant.name), 1),
        // Wired as the live run wires it (an agent refuses a start that does not wire every
        // input port of its configuration, before it opens anything).
        inputs: participant
            .inputs
            .iter()
            .map(|&q| InputWiring {
                service: spec(&format!("out/{}", network.participants[q].name), 1),
                source: network.participants[q].name.clone(),
            })
            .collect(),
        records: spec("records", hello.states.len() + 1 + hello.signals.len()),
        data_plane: cosync_runtime::plane::DataPlaneKind::PubSub,
        events: false,
    };
    // The agent may already be gone by now; then this write fails, which is fine.
    let _ = writeln!(stdin, "{}", start.to_line());
    drop(stdin);
    let (status, stderr) = agent.wait();
    assert_eq!(
        status.code(),
        Some(1),
        "the forged agent: {status}\n{stderr}"
    );
    assert!(
        stderr.contains("belongs to another run (secret mismatch)"),
        "the forged agent's stderr:\n{stderr}"
    );

    // The live run goes on: more rows, then a clean interrupt with nobody at fault.
    let rows = run.rows();
    let deadline = Instant::now() + WATCHDOG;
    while run.rows() <= rows {
        assert!(
            Instant::now() < deadline,
            "the live run stopped recording after the forged agent"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    run.interrupt();
}

/// Pids of the processes whose parent is `parent`, from /proc.
fn children_of(parent: u32) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
                stat.rfind(')')
                    .and_then(|i| stat[i + 1..].split_whitespace().nth(1))
                    .and_then(|p| p.parse::<u32>().ok())
                    == Some(parent)
            })
        })
        .collect()
}

#[test]
fn participants_get_their_configuration_only_through_their_pipes() {
    // Nothing on stdin: a participant started by anyone but a coordinator has no
    // configuration, and stops.
    let out = Command::new(env!("CARGO_BIN_EXE_edge-agent"))
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("configuration is not valid"), "{stderr}");

    // The configuration (run id and secret travel together in it) is on no command line and
    // in no environment, where other processes could read it (/proc/<pid>/cmdline, environ).
    let run = LiveRun::start();
    let mut pids = children_of(run.guard.pid());
    assert_eq!(pids.len(), 8, "fig2-left has 8 participants: {pids:?}");
    pids.push(run.guard.pid());
    for pid in pids {
        for file in ["cmdline", "environ"] {
            let Ok(bytes) = std::fs::read(format!("/proc/{pid}/{file}")) else {
                continue;
            };
            let text = String::from_utf8_lossy(&bytes);
            assert!(
                !text.contains(&run.id),
                "the run id is in /proc/{pid}/{file}: {text:?}"
            );
        }
    }
    run.interrupt();
}
