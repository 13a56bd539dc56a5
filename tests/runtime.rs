//! Hardening of the multi-process runtime: the stage-timeout range, orphan
//! shared-memory segments, no world-accessible file while runs start, the same blame for a
//! simultaneous failure on every rerun, Ctrl-C while a participant is stopped, and an agent
//! whose exit is noticed although a child of it holds its stdout.

use std::io::Read;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::util::{
    arg, children_of, coordinator, read_summary, run, run_dir_with_pid, topology, walk,
};

/// How long any single coordinator may take before the test gives up on it (never hang).
const WATCHDOG: Duration = Duration::from_secs(90);

fn uid() -> u32 {
    std::fs::metadata("/proc/self").expect("/proc/self").uid()
}

fn assert_mentions(text: &str, what: &str) {
    assert!(text.contains(what), "{what:?} is not mentioned in:\n{text}");
}

/// A coordinator in the background, killed if the test fails before it ends.
struct Bg {
    child: Option<Child>,
    pid: u32,
}

impl Bg {
    fn start(args: &[&str], shm: Option<&Path>) -> Self {
        let mut cmd = coordinator();
        cmd.args(args).stdout(Stdio::null()).stderr(Stdio::piped());
        if let Some(dir) = shm {
            cmd.env("COSYNC_SHM_DIR", dir);
        }
        let child = cmd.spawn().expect("start the coordinator");
        Self {
            pid: child.id(),
            child: Some(child),
        }
    }

    /// Waits at most [`WATCHDOG`]; returns (exit code, stderr, time taken).
    fn wait(&mut self) -> (Option<i32>, String, Duration) {
        let t0 = Instant::now();
        let mut child = self.child.take().expect("still running");
        let status = loop {
            if let Some(s) = child.try_wait().expect("try_wait") {
                break s;
            }
            if t0.elapsed() > WATCHDOG {
                let _ = child.kill();
                let _ = child.wait();
                panic!("the coordinator (pid {}) hangs: killed it", self.pid);
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            let _ = e.read_to_string(&mut err);
        }
        (status.code(), err, t0.elapsed())
    }

    fn running(&mut self) -> bool {
        self.child
            .as_mut()
            .is_some_and(|c| c.try_wait().ok().flatten().is_none())
    }
}

impl Drop for Bg {
    fn drop(&mut self) {
        if let Some(c) = self.child.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn send(pid: u32, signal: rustix::process::Signal) {
    let pid = rustix::process::Pid::from_raw(pid as i32).expect("a pid is positive");
    rustix::process::kill_process(pid, signal).expect("send a signal");
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        !stat
            .rfind(')')
            .and_then(|i| stat[i + 1..].split_whitespace().next())
            .is_some_and(|s| s == "Z" || s == "X")
    })
}

/// Asserts none of `pids` runs any more (up to 3 s for the kernel to catch up).
fn assert_gone(pids: &[u32]) {
    let deadline = Instant::now() + Duration::from_secs(3);
    while pids.iter().any(|&p| alive(p)) {
        assert!(
            Instant::now() < deadline,
            "still running: {:?}",
            pids.iter().filter(|&&p| alive(p)).collect::<Vec<_>>()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// `/dev/shm/cosync_<id>_*` of run `id`.
fn segments_of(id: &str) -> Vec<PathBuf> {
    let prefix = format!("cosync_{id}_");
    std::fs::read_dir("/dev/shm")
        .expect("/dev/shm")
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .map(|e| e.path())
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Defect 4: the stage timeout.

/// Every out-of-range `--stage-timeout` (and check-agent's `--timeout`) is bad input, exit 2,
/// naming the option and the accepted range; before, NaN, infinity, 1e300 and negative values
/// panicked (exit 101) converting to a `Duration` and 0 was accepted.
#[test]
fn out_of_range_stage_timeout_is_bad_input_not_a_panic() {
    let out = tempfile::tempdir().unwrap();
    for v in [
        "nan", "inf", "-inf", "1e300", "-1", "0", "0.0005", "86401", "ten",
    ] {
        let opt = format!("--stage-timeout={v}");
        let ran = run(&["run", &opt, "--steps", "2", "-q", "--out", arg(out.path())]);
        let err = ran.stderr();
        assert_eq!(ran.code(), Some(2), "{opt}: stderr:\n{err}");
        assert!(!err.contains("panicked"), "{opt}: {err}");
        assert_mentions(&err, "--stage-timeout");
        assert_mentions(&err, "expected a number of seconds");
        let opt = format!("--timeout={v}");
        let ran = run(&["check-agent", &opt, "--", "true"]);
        assert_eq!(ran.code(), Some(2), "{opt}: stderr:\n{}", ran.stderr());
        assert!(!ran.stderr().contains("panicked"), "{}", ran.stderr());
    }
    assert!(
        !out.path().join("summary.json").exists(),
        "nothing is run on bad input"
    );
    // The limits themselves are accepted.
    for v in ["0.001", "86400"] {
        let opt = format!("--stage-timeout={v}");
        let ran = run(&[
            "run",
            &opt,
            "--in-process",
            "--steps",
            "2",
            "-q",
            "--out",
            arg(out.path()),
        ]);
        assert_eq!(ran.code(), Some(0), "{opt}: stderr:\n{}", ran.stderr());
    }
}

/// `stage_timeout_s` out of range in a file: exit 2 with file:line:column and the field
/// (1e20 panicked before; the catalogue in tests/bad-topologies has the same cases).
#[test]
fn out_of_range_stage_timeout_in_a_file_names_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    for (v, want) in [
        ("1e20", "found 1e20"),
        ("86400.5", "found 86400.5"),
        ("nan", "expected a finite number > 0"),
        ("inf", "expected a finite number > 0"),
        ("0.0001", "from 0.001 to 86400"),
    ] {
        let topo = dir.path().join("t.toml");
        std::fs::write(
            &topo,
            format!(
                "[simulation]\nh = 0.01\nt_end = 0.1\nstage_timeout_s = {v}\n\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n\n[node_defaults]\nplant = {{ model = \"van-der-pol\", x0 = [0.1, 0.2] }}\n"
            ),
        )
        .unwrap();
        let ran = run(&["run", arg(&topo), "-q", "--out", arg(&dir.path().join("o"))]);
        let err = ran.stderr();
        assert_eq!(ran.code(), Some(2), "{v}: stderr:\n{err}");
        assert_mentions(&err, &format!("{}:4:19", topo.display()));
        assert_mentions(&err, "simulation.stage_timeout_s");
        assert_mentions(&err, want);
    }
}

// ---------------------------------------------------------------------------------------------
// Defect 5: orphan segments.

/// Sets a file's modification time `age` into the past.
fn age_file(path: &Path, age: Duration) {
    let t = std::time::SystemTime::now() - age;
    std::fs::File::options()
        .write(true)
        .open(path)
        .and_then(|f| f.set_modified(t))
        .unwrap_or_else(|e| panic!("setting the mtime of {}: {e}", path.display()));
}

/// Segments of a run whose directory is gone (a coordinator killed while removing its run,
/// or a build that removed the directory first) are removed by the next run, saying so —
/// unless a live process still has them open, or they are only seconds old. Before, dead-run
/// clean-up looked only at run directories and such segments stayed for good.
#[test]
fn next_run_removes_orphan_segments_but_not_ones_in_use() {
    // Any coordinator of this user that starts meanwhile (another test's) may remove the fake
    // orphan first — that is the feature too, but then this run has nothing to say: try again
    // with new ids, up to three times.
    // Every attempt asserts what the segments look like afterwards (orphans gone, the held and
    // the young one kept); the note is asserted when this run was the one that removed them.
    let mut noted = false;
    for attempt in 0..3u64 {
        if orphans_removed_by_the_next_run(attempt) {
            noted = true;
            break;
        }
    }
    if !noted {
        eprintln!(
            "the orphans were removed by concurrent coordinators in all three attempts; the \
             segments' end state was asserted each time"
        );
    }
}

/// One try of the test above; false if another coordinator removed the orphan first.
fn orphans_removed_by_the_next_run(attempt: u64) -> bool {
    let shm = tempfile::tempdir_in("/dev/shm").unwrap();
    let rand = (u64::from(std::process::id()) * 0x9e37_79b9) ^ 0x5eed_0000_0000_0000;
    let ids: Vec<String> = (0..3)
        .map(|i| format!("{:016x}", rand + 3 * attempt + i))
        .collect();
    let make = |id: &str, what: &str| {
        let p = PathBuf::from(format!("/dev/shm/cosync_{id}_{what}.data"));
        std::fs::write(&p, b"left over").unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
        p
    };
    // ids[0]: an orphan, old. ids[1]: old but held open by this test (a live run of another
    // base directory). ids[2]: an orphan seconds old (a run just starting elsewhere).
    let orphan = [make(&ids[0], "a"), make(&ids[0], "b")];
    let held = make(&ids[1], "a");
    let young = make(&ids[2], "a");
    for p in orphan.iter().chain([&held]) {
        age_file(p, Duration::from_secs(120));
    }
    let keep_open = std::fs::File::open(&held).unwrap();

    let out = tempfile::tempdir().unwrap();
    let ran = {
        let mut cmd = coordinator();
        cmd.args([
            "run",
            arg(&topology("fig2-left")),
            "--steps",
            "20",
            "-q",
            "--out",
            arg(out.path()),
        ])
        .env("COSYNC_SHM_DIR", shm.path())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
        cmd.output().expect("run the coordinator")
    };
    let err = String::from_utf8_lossy(&ran.stderr).into_owned();
    let left: Vec<bool> = [&orphan[0], &orphan[1], &held, &young]
        .iter()
        .map(|p| p.exists())
        .collect();
    drop(keep_open);
    for p in orphan.iter().chain([&held, &young]) {
        let _ = std::fs::remove_file(p);
    }
    assert_eq!(ran.status.code(), Some(0), "stderr:\n{err}");
    assert_eq!(
        left,
        [false, false, true, true],
        "orphan a, orphan b, held open, young still there? stderr:\n{err}"
    );
    assert!(!err.contains(&ids[1]) && !err.contains(&ids[2]), "{err}");
    let note = format!(
        "removed 2 orphan shared-memory segment(s) of dead run {}",
        ids[0]
    );
    if !err.contains(&note) {
        eprintln!("attempt {attempt}: the orphans were removed, not by this run:\n{err}");
        return false;
    }
    let summary = read_summary(out.path());
    let notes = summary["removed_dead_runs"].to_string();
    assert!(notes.contains(&ids[0]), "{summary:#}");
    true
}

// ---------------------------------------------------------------------------------------------
// Defect 6: no world-accessible file.

/// Watches `/dev/shm` and the run directories of `base` for files of its runs with any group
/// or other permission bit, until `stop`; returns what it saw (path, mode).
fn watch_modes(base: PathBuf, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<Vec<String>> {
    std::thread::spawn(move || {
        let mut seen = Vec::new();
        let mut ids: std::collections::BTreeSet<String> = Default::default();
        let mut scans = 0u64;
        while !stop.load(Ordering::Relaxed) {
            scans += 1;
            if let Ok(rd) = std::fs::read_dir(&base) {
                for e in rd.flatten() {
                    let name = e.file_name().to_string_lossy().into_owned();
                    // `<id>` and `.<id>.creating-<pid>` / `.<id>.removing-<pid>`.
                    let id = name.trim_start_matches('.');
                    if id.len() >= 16 && id[..16].bytes().all(|b| b.is_ascii_hexdigit()) {
                        ids.insert(id[..16].to_string());
                    }
                }
            }
            let mut paths = Vec::new();
            walk(&base, &mut paths);
            if let Ok(rd) = std::fs::read_dir("/dev/shm") {
                paths.extend(rd.flatten().map(|e| e.path()).filter(|p| {
                    let n = p.file_name().unwrap_or_default().to_string_lossy();
                    n.get(7..23)
                        .is_some_and(|id| n.starts_with("cosync_") && ids.contains(id))
                }));
            }
            for p in paths {
                let Ok(m) = std::fs::symlink_metadata(&p) else {
                    continue;
                };
                let mode = m.mode() & 0o777;
                // Directories inside the run's own 0700 directory may keep iceoryx2's modes;
                // every file, and the run directories themselves, must be owner-only.
                let inside = p.parent() != Some(base.as_path()) && p.starts_with(&base);
                if mode & 0o077 != 0 && !(m.is_dir() && inside) {
                    seen.push(format!("{} {mode:o}", p.display()));
                }
            }
        }
        seen.push(format!("scans: {scans}"));
        seen
    })
}

/// While runs start, run and end, no file of theirs is ever accessible to another user: not
/// iceoryx2's node counter either, which iceoryx2 0.10 creates 0666 (the coordinator made it
/// owner-only only afterwards, and a descriptor another user opened in between stayed
/// writable). A watcher thread scans the runs' files as fast as it can through several runs.
#[test]
fn no_file_of_a_run_is_ever_world_accessible() {
    let shm = tempfile::tempdir_in("/dev/shm").unwrap();
    let base = shm.path().join(format!("cosync-{}", uid()));
    let stop = Arc::new(AtomicBool::new(false));
    let watcher = watch_modes(base.clone(), stop.clone());
    let mut failures = Vec::new();
    for i in 0..6 {
        let out = tempfile::tempdir().unwrap();
        let mut bg = Bg::start(
            &[
                "run",
                arg(&topology("fig2-left")),
                "--steps",
                "50",
                "-q",
                "--out",
                arg(out.path()),
            ],
            Some(shm.path()),
        );
        let (code, err, _) = bg.wait();
        if code != Some(0) {
            failures.push(format!("run {i}: {code:?}: {err}"));
        }
    }
    stop.store(true, Ordering::Relaxed);
    let mut seen = watcher.join().expect("watcher");
    let scans = seen.pop().unwrap_or_default();
    eprintln!("{scans} of the runs' files during 6 runs");
    assert!(failures.is_empty(), "{failures:#?}");
    assert!(
        seen.is_empty(),
        "world- or group-accessible files seen ({}), e.g. {:?}",
        seen.len(),
        &seen[..seen.len().min(5)]
    );
}

// ---------------------------------------------------------------------------------------------
// Deterministic blame.

/// Four identical Lur'e plants ẋ = x + x³ starting at 2: all reach infinity in the same
/// stage of the same step (their coupling is zero, their states equal).
const ALL_BLOW_UP: &str = r#"
name = "all-blow-up"

[simulation]
h = 0.01
t_end = 10.0

[graph]
nodes = 4
edges = [{ from = 1, to = 2 }, { from = 2, to = 3 }, { from = 3, to = 4 }, { from = 4, to = 1 }]

[node_defaults]
plant = { model = "lure", a = [[1.0]], b = [1.0], c = [1.0], phi = { kind = "cubic", c3 = -1.0, c1 = 0.0 }, x0 = [2.0] }
"#;

/// When several participants fail in the same stage, the one named is the lowest of them, on
/// every rerun and in both modes (before, whichever reached the barrier first).
#[test]
fn simultaneous_failures_blame_the_lowest_participant_on_every_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let topo = dir.path().join("all-blow-up.toml");
    std::fs::write(&topo, ALL_BLOW_UP).unwrap();
    let mut blamed = Vec::new();
    let mut at = Vec::new();
    for (i, mode) in ["--in-process", "", "", ""].iter().enumerate() {
        let out = dir.path().join(format!("out{i}"));
        let mut args = vec!["run", arg(&topo), "-q", "--out", arg(&out)];
        if !mode.is_empty() {
            args.push(mode);
        }
        let ran = run(&args);
        assert_eq!(ran.code(), Some(1), "stderr:\n{}", ran.stderr());
        let summary = read_summary(&out);
        assert_eq!(summary["status"], "failed", "{summary:#}");
        blamed.push(summary["failed_participant"].clone());
        // The step and stage (the in-process reference has no rounds).
        at.push((
            summary["failed_at"]["step"].clone(),
            summary["failed_at"]["stage"].clone(),
        ));
        assert_mentions(&ran.stderr(), "node1");
    }
    assert!(
        blamed.iter().all(|b| b == "node1"),
        "blamed (in-process, then three multi-process runs): {blamed:?}"
    );
    assert!(at.windows(2).all(|w| w[0] == w[1]), "failed_at: {at:?}");
}

// ---------------------------------------------------------------------------------------------
// Ctrl-C while a participant is stopped.

/// SIGINT while a participant is stopped (SIGSTOP): the coordinator stops within a second or
/// so, exit 130, instead of waiting out the whole stage timeout (60 s here); everything is
/// killed and removed.
#[test]
fn sigint_while_a_participant_is_stopped_ends_the_run_promptly() {
    let shm = tempfile::tempdir_in("/dev/shm").unwrap();
    let out = tempfile::tempdir().unwrap();
    let mut bg = Bg::start(
        &[
            "run",
            arg(&topology("fig2-left")),
            "--steps",
            "2000000",
            "--record-every",
            "100",
            "--stage-timeout",
            "60",
            "-q",
            "--out",
            arg(out.path()),
        ],
        Some(shm.path()),
    );
    let base = shm.path().join(format!("cosync-{}", uid()));
    let deadline = Instant::now() + WATCHDOG;
    let csv = out.path().join("trajectory.csv");
    let id = loop {
        let rows = std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count());
        if rows > 2
            && let Some(id) = run_dir_with_pid(&base, bg.pid)
        {
            break id;
        }
        assert!(bg.running(), "the coordinator ended early");
        assert!(Instant::now() < deadline, "no rows after {WATCHDOG:?}");
        std::thread::sleep(Duration::from_millis(10));
    };
    let procs = children_of(bg.pid);
    assert_eq!(procs.len(), 8, "{procs:?}");
    send(procs[0], rustix::process::Signal::STOP);
    // Let the run reach the round that waits for the stopped participant.
    std::thread::sleep(Duration::from_millis(200));
    let t0 = Instant::now();
    send(bg.pid, rustix::process::Signal::INT);
    let (code, err, _) = bg.wait();
    let took = t0.elapsed();
    eprintln!("SIGINT with a stopped participant: exit after {took:?}");
    assert_eq!(code, Some(130), "stderr:\n{err}");
    assert!(
        took < Duration::from_secs(10),
        "took {took:?} with a 60 s stage timeout"
    );
    assert_mentions(&err, "interrupted");
    assert_gone(&procs);
    assert!(segments_of(&id).is_empty(), "{:?}", segments_of(&id));
    assert!(!base.join(&id).exists());
    let summary = read_summary(out.path());
    assert_eq!(summary["status"], "interrupted", "{summary:#}");
}

// ---------------------------------------------------------------------------------------------
// An agent whose child holds its stdout.

/// An agent that exits at once with code 3 but leaves a child holding its stdout (so the pipe
/// never ends): the coordinator notices the exit itself, names the code at once — before, it
/// waited for the end of stdout until the handshake timeout — and kills the child too.
#[test]
fn agent_exit_is_noticed_although_its_child_holds_stdout() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("agent-with-child.sh");
    let pidfile = dir.path().join("child.pid");
    std::fs::write(
        &script,
        format!(
            "#!/bin/sh\nsleep 300 &\necho $! > {}\necho 'agent: error: leaving my child behind' >&2\nexit 3\n",
            pidfile.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    let topo = dir.path().join("t.toml");
    std::fs::write(
        &topo,
        format!(
            "name = \"child-holds-stdout\"\n[simulation]\nh = 0.01\nt_end = 1.0\n\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n\n[[node]]\nid = 1\nplant = {{ model = \"custom\", command = \"{}\" }}\n\n[[node]]\nid = 2\nplant = {{ model = \"van-der-pol\", x0 = [1.0, 0.0] }}\n",
            script.display()
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let mut bg = Bg::start(&["run", arg(&topo), "-q", "--out", arg(&out)], None);
    let (code, err, took) = bg.wait();
    eprintln!("agent exiting with a child holding stdout: noticed after {took:?}");
    assert_eq!(code, Some(1), "stderr:\n{err}");
    assert_mentions(&err, "node1");
    assert_mentions(&err, "exited with code 3");
    assert_mentions(&err, "leaving my child behind");
    // The handshake timeout is 10 s: an exit seen only there would take that long.
    assert!(took < Duration::from_secs(6), "took {took:?}");
    let child: u32 = std::fs::read_to_string(&pidfile)
        .expect("the agent wrote its child's pid")
        .trim()
        .parse()
        .expect("a pid");
    assert_gone(&[child]);
    let summary = read_summary(&out);
    assert_eq!(summary["failed_participant"], "node1", "{summary:#}");
}
