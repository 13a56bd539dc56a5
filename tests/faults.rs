//! Faults: cosync never hangs, always says who and where, keeps every result
//! computed so far, and leaves the machine clean. Each test injects one fault into a real
//! multi-process run of the real binaries: a participant killed or stopped, the coordinator
//! killed or interrupted, a model that blows up, an agent that fails at start.

use std::ffi::OsString;
use std::io::Read;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::util::{arg, coordinator, read_csv, read_summary, run_dir_with_pid, topology, walk};

/// Steps of a run that is surely still going when the fault is injected.
const LONG_STEPS: &str = "2000000";
/// How long any single coordinator may take before the test gives up on it (never hang).
const WATCHDOG: Duration = Duration::from_secs(60);

// ---------------------------------------------------------------------------------------------
// Processes, from /proc.

/// One participant process as found under /proc.
#[derive(Clone, Debug)]
struct Proc {
    pid: u32,
    /// Start time (clock ticks since boot), so that a recycled pid is not mistaken for it.
    start: u64,
    /// `plant-agent`, `exosystem-agent`, `edge-agent` (the file name of argv[0]).
    program: String,
    /// The participant's name, from its stderr log `.../logs/<name>.stderr`.
    name: String,
}

/// (state, ppid, start time) from `/proc/<pid>/stat`.
fn stat(pid: u32) -> Option<(String, u32, u64)> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &text[text.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // fields[0] is field 3 (state), fields[1] field 4 (ppid), fields[19] field 22 (start).
    Some((
        fields.first()?.to_string(),
        fields.get(1)?.parse().ok()?,
        fields.get(19)?.parse().ok()?,
    ))
}

/// Every child process of `parent`, by scanning /proc/*/stat.
fn children_of(parent: u32) -> Vec<Proc> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return found;
    };
    for e in entries.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let Some((_, ppid, start)) = stat(pid) else {
            continue;
        };
        if ppid != parent {
            continue;
        }
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let argv0 = cmdline.split(|&b| b == 0).next().unwrap_or_default();
        let program = Path::new(&*String::from_utf8_lossy(argv0))
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let name = std::fs::read_link(format!("/proc/{pid}/fd/2"))
            .ok()
            .and_then(|p| {
                let file = p.file_name()?.to_str()?.to_string();
                file.strip_suffix(".stderr").map(str::to_string)
            })
            .unwrap_or_default();
        found.push(Proc {
            pid,
            start,
            program,
            name,
        });
    }
    found.sort_by_key(|p| p.pid);
    found
}

/// Whether the process is still running (a zombie has exited; a recycled pid is another
/// process).
fn alive(p: &Proc) -> bool {
    stat(p.pid).is_some_and(|(state, _, start)| start == p.start && state != "Z" && state != "X")
}

fn send(pid: u32, signal: rustix::process::Signal) {
    let pid = rustix::process::Pid::from_raw(pid as i32).expect("a pid is positive");
    rustix::process::kill_process(pid, signal).expect("send a signal");
}

// ---------------------------------------------------------------------------------------------
// Shared memory.

fn uid() -> u32 {
    std::fs::metadata("/proc/self").expect("/proc/self").uid()
}

/// `<root>/cosync-<uid>`: where run directories live (root is /dev/shm unless COSYNC_SHM_DIR).
fn base_under(root: &Path) -> PathBuf {
    root.join(format!("cosync-{}", uid()))
}

/// Every file of run `id` still there: `/dev/shm/cosync_<id>_*` and anything in `base` whose
/// path mentions the id.
fn leftovers(base: &Path, id: &str) -> Vec<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir("/dev/shm")
        .map(|rd| {
            rd.flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with(&format!("cosync_{id}_")))
                })
                .collect()
        })
        .unwrap_or_default();
    let mut inside = Vec::new();
    walk(base, &mut inside);
    found.extend(
        inside
            .into_iter()
            .filter(|p| p.to_string_lossy().contains(id)),
    );
    found
}

// ---------------------------------------------------------------------------------------------
// Running the coordinator.

/// A coordinator started in the background; killed (with its participants, by their parent
/// death signal) if the test fails before it ends.
struct Running {
    child: Option<Child>,
    pid: u32,
    out: PathBuf,
    base: PathBuf,
}

impl Drop for Running {
    fn drop(&mut self) {
        if let Some(c) = self.child.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// How a background coordinator ended.
struct Ended {
    status: ExitStatus,
    stderr: String,
    /// From the fault to the coordinator's exit.
    took: Duration,
}

impl Running {
    /// Starts `coordinator run TOPOLOGY --out OUT -q ARGS` with `env` added.
    fn start(topo: &Path, out: &Path, args: &[&str], env: &[(&str, OsString)]) -> Self {
        let mut cmd = coordinator();
        cmd.arg("run")
            .arg(topo)
            .arg("--out")
            .arg(out)
            .arg("-q")
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        let mut base = PathBuf::from("/dev/shm");
        for (k, v) in env {
            cmd.env(k, v);
            if *k == "COSYNC_SHM_DIR" {
                base = PathBuf::from(v);
            }
        }
        let child = cmd.spawn().expect("start the coordinator");
        Self {
            pid: child.id(),
            child: Some(child),
            out: out.to_path_buf(),
            base: base_under(&base),
        }
    }

    /// Starts a long run of fig2-left (4 plants, 4 exosystems) recording every 100 steps.
    fn long(out: &Path, extra: &[&str], env: &[(&str, OsString)]) -> Self {
        let mut args = vec!["--steps", LONG_STEPS, "--record-every", "100"];
        args.extend(extra);
        Self::start(&topology("fig2-left"), out, &args, env)
    }

    /// Waits until trajectory.csv holds at least `rows` rows, then returns the run's id and
    /// its participants.
    fn wait_for_rows(&mut self, rows: usize) -> (String, Vec<Proc>) {
        let deadline = Instant::now() + WATCHDOG;
        let path = self.out.join("trajectory.csv");
        let mut id = None;
        loop {
            if id.is_none() {
                id = run_dir_with_pid(&self.base, self.pid);
            }
            let lines = std::fs::read_to_string(&path).map_or(0, |t| t.lines().count());
            if lines > rows && id.is_some() {
                break;
            }
            if let Some(status) = self
                .child
                .as_mut()
                .and_then(|c| c.try_wait().ok().flatten())
            {
                let mut err = String::new();
                if let Some(mut e) = self.child.as_mut().and_then(|c| c.stderr.take()) {
                    let _ = e.read_to_string(&mut err);
                }
                panic!("the coordinator ended early ({status}):\n{err}");
            }
            assert!(
                Instant::now() < deadline,
                "no {rows} rows in {} after {WATCHDOG:?}",
                path.display()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        let procs = children_of(self.pid);
        assert_eq!(
            procs.len(),
            8,
            "fig2-left runs 8 participant processes: {procs:?}"
        );
        (id.expect("run id"), procs)
    }

    /// Waits (at most [`WATCHDOG`]) for the coordinator to exit; `took` counts from `since`.
    fn wait(&mut self, since: Instant) -> Ended {
        let mut child = self.child.take().expect("still running");
        let deadline = Instant::now() + WATCHDOG;
        let status = loop {
            if let Some(s) = child.try_wait().expect("try_wait") {
                break s;
            }
            if Instant::now() >= deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!("the coordinator (pid {}) hangs: killed it", self.pid);
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        let took = since.elapsed();
        let mut stderr = String::new();
        if let Some(mut e) = child.stderr.take() {
            let _ = e.read_to_string(&mut stderr);
        }
        Ended {
            status,
            stderr,
            took,
        }
    }
}

fn find<'a>(procs: &'a [Proc], name: &str) -> &'a Proc {
    procs
        .iter()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("no participant {name} among {procs:?}"))
}

fn assert_mentions(text: &str, what: &str) {
    assert!(text.contains(what), "{what:?} is not mentioned in:\n{text}");
}

/// Asserts that none of `procs` is running (waiting up to 2 s for the kernel to catch up).
fn assert_gone(procs: &[Proc]) {
    let deadline = Instant::now() + Duration::from_secs(2);
    loop {
        let left: Vec<&Proc> = procs.iter().filter(|p| alive(p)).collect();
        if left.is_empty() {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "participant processes are still running: {left:?}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Asserts that run `id` left no file in shared memory.
fn assert_no_files(base: &Path, id: &str) {
    let left = leftovers(base, id);
    assert!(
        left.is_empty(),
        "run {id} left {} shared-memory entries, e.g. {:?}",
        left.len(),
        &left[..left.len().min(5)]
    );
}

/// trajectory.csv holds whole lines, and as many rows as the summary says; returns the rows.
fn assert_whole_results(out: &Path, summary: &serde_json::Value) -> Vec<Vec<f64>> {
    // read_csv checks the final newline, the width of every row and that every field parses.
    let (_, rows) = read_csv(out);
    assert_eq!(
        summary["records"].as_u64(),
        Some(rows.len() as u64),
        "summary.records vs trajectory.csv: {summary:#}"
    );
    rows
}

/// No participant wrote anything to stderr (empty logs are removed).
fn assert_no_logs(out: &Path) {
    let logs: Vec<String> = std::fs::read_dir(out.join("logs"))
        .map(|rd| {
            rd.flatten()
                .map(|e| {
                    let text = std::fs::read_to_string(e.path()).unwrap_or_default();
                    format!("{}: {text}", e.path().display())
                })
                .collect()
        })
        .unwrap_or_default();
    assert!(
        logs.is_empty(),
        "participants complained:\n{}",
        logs.join("\n")
    );
}

fn steps_completed(summary: &serde_json::Value) -> u64 {
    summary["steps_completed"]
        .as_u64()
        .unwrap_or_else(|| panic!("summary.steps_completed: {summary:#}"))
}

// ---------------------------------------------------------------------------------------------
// The faults.

/// A participant killed outright mid-run: the coordinator stops within a second, names it and
/// where the run was, kills and reaps the others, keeps the results and removes every file.
#[test]
fn killed_participant_stops_the_run_naming_it() {
    let out = tempfile::tempdir().unwrap();
    let mut run = Running::long(out.path(), &[], &[]);
    let (id, procs) = run.wait_for_rows(2);
    let victim = find(&procs, "node3").clone();
    assert_eq!(victim.program, "plant-agent", "{victim:?}");

    let t0 = Instant::now();
    send(victim.pid, rustix::process::Signal::KILL);
    let end = run.wait(t0);
    eprintln!(
        "SIGKILL of node3: the coordinator exited after {:.3} s",
        end.took.as_secs_f64()
    );
    assert_eq!(end.status.code(), Some(1), "stderr:\n{}", end.stderr);
    assert!(
        end.took < Duration::from_secs(5),
        "the coordinator took {:?} to notice",
        end.took
    );
    let e = &end.stderr;
    assert_mentions(e, "node3 (plant at node 3");
    assert_mentions(e, &format!("pid {}", victim.pid));
    assert_mentions(e, "SIGKILL");
    assert_mentions(e, "step ");
    assert_mentions(e, "stage ");
    assert_mentions(e, "(t = ");

    assert_gone(&procs);
    assert_no_files(&run.base, &id);

    let summary = read_summary(out.path());
    assert_eq!(summary["status"], "failed", "{summary:#}");
    assert_mentions(summary["error"].as_str().unwrap_or_default(), "node3");
    assert_eq!(summary["failed_participant"], "node3", "{summary:#}");
    let k = steps_completed(&summary);
    assert!(
        k >= 100,
        "two records were written, so at least 100 steps: {summary:#}"
    );
    assert_eq!(
        summary["failed_at"]["step"].as_u64(),
        Some(k),
        "{summary:#}"
    );
    let rows = assert_whole_results(out.path(), &summary);
    assert!(rows.len() >= 2, "{} rows", rows.len());
    let last_t = rows.last().expect("rows")[0];
    assert!(
        last_t <= k as f64 * 0.01 + 1e-9,
        "last row t = {last_t}, {k} steps"
    );
}

/// A participant that stops answering (SIGSTOP) is a timeout after --stage-timeout: the
/// coordinator names it as stopped, kills it and stops cleanly.
#[test]
fn stopped_participant_times_out_naming_it() {
    let out = tempfile::tempdir().unwrap();
    let mut run = Running::long(out.path(), &["--stage-timeout", "1"], &[]);
    let (id, procs) = run.wait_for_rows(2);
    let victim = find(&procs, "exo2").clone();
    assert_eq!(victim.program, "exosystem-agent", "{victim:?}");

    let t0 = Instant::now();
    send(victim.pid, rustix::process::Signal::STOP);
    let end = run.wait(t0);
    eprintln!(
        "SIGSTOP of exo2 with --stage-timeout 1: the coordinator exited after {:.3} s",
        end.took.as_secs_f64()
    );
    assert_eq!(end.status.code(), Some(1), "stderr:\n{}", end.stderr);
    assert!(
        end.took < Duration::from_secs(6),
        "the coordinator took {:?} with a 1 s stage timeout",
        end.took
    );
    let e = &end.stderr;
    assert_mentions(e, "timeout");
    assert_mentions(
        e,
        &format!("exo2 (exosystem of node 2, pid {}, stopped)", victim.pid),
    );
    assert_mentions(e, "step ");

    // The stopped process too: killing it is the coordinator's job.
    assert_gone(&procs);
    assert_no_files(&run.base, &id);

    let summary = read_summary(out.path());
    assert_eq!(summary["status"], "failed", "{summary:#}");
    assert_eq!(summary["failed_participant"], "exo2", "{summary:#}");
    assert_mentions(summary["error"].as_str().unwrap_or_default(), "timeout");
    assert!(steps_completed(&summary) >= 100, "{summary:#}");
    assert_whole_results(out.path(), &summary);
}

/// A killed coordinator takes its participants with it, and the next run removes what the
/// dead run left in shared memory, saying so.
///
/// Both runs use their own base directory (COSYNC_SHM_DIR), so that no run of another test
/// finds the dead run first.
#[test]
fn killed_coordinator_takes_its_participants_and_the_next_run_cleans_up() {
    let shm = tempfile::tempdir_in("/dev/shm").unwrap();
    let env = [("COSYNC_SHM_DIR", shm.path().as_os_str().to_owned())];
    let out = tempfile::tempdir().unwrap();
    let mut run = Running::long(out.path(), &[], &env);
    let (id, procs) = run.wait_for_rows(2);

    let t0 = Instant::now();
    send(run.pid, rustix::process::Signal::KILL);
    let end = run.wait(t0);
    assert_eq!(end.status.code(), None, "killed: {:?}", end.status);
    let deadline = t0 + Duration::from_secs(10);
    while procs.iter().any(alive) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    let took = t0.elapsed();
    eprintln!(
        "SIGKILL of the coordinator: its participants exited after {:.3} s",
        took.as_secs_f64()
    );
    let left: Vec<&Proc> = procs.iter().filter(|p| alive(p)).collect();
    assert!(left.is_empty(), "still running after {took:?}: {left:?}");
    assert!(took < Duration::from_secs(5), "participants took {took:?}");

    // The dead run's files are still there ...
    let dead_dir = run.base.join(&id);
    assert!(dead_dir.exists(), "{} is gone already", dead_dir.display());

    // ... until the next run starts.
    let out2 = tempfile::tempdir().unwrap();
    let mut next = Running::start(
        &topology("fig2-left"),
        out2.path(),
        &["--steps", "100"],
        &env,
    );
    let end = next.wait(Instant::now());
    assert_eq!(end.status.code(), Some(0), "stderr:\n{}", end.stderr);
    // `-q` prints nothing but errors: the note is in the summary, not on stderr.
    assert!(end.stderr.is_empty(), "stderr:\n{}", end.stderr);
    assert!(!dead_dir.exists(), "{} is still there", dead_dir.display());
    assert_no_files(&run.base, &id);
    let summary = read_summary(out2.path());
    assert_eq!(summary["status"], "completed", "{summary:#}");
    // Exactly one dead run directory (this base holds no other); orphan segments of other
    // tests' runs in other base directories may be noted besides.
    let dead_runs: Vec<&str> = summary["removed_dead_runs"]
        .as_array()
        .map(|a| a.iter().filter_map(|v| v.as_str()).collect())
        .unwrap_or_default();
    assert_eq!(
        dead_runs
            .iter()
            .filter(|l| l.contains("removed the shared-memory files of dead run"))
            .collect::<Vec<_>>(),
        vec![
            &format!(
                "removed the shared-memory files of dead run {id} (coordinator pid {} is gone)",
                run.pid
            )
            .as_str()
        ],
        "{summary:#}"
    );
    assert_mentions(
        summary["removed_dead_runs"][0].as_str().unwrap_or_default(),
        &format!("removed the shared-memory files of dead run {id}"),
    );
    // The second run left nothing either.
    let runs: Vec<String> = std::fs::read_dir(&run.base)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    assert!(runs.is_empty(), "left in {}: {runs:?}", run.base.display());
}

/// SIGINT or SIGTERM to the coordinator alone: it stops at the next step boundary, the
/// participants leave quietly, and everything computed so far is kept.
fn interrupt(signal: rustix::process::Signal, what: &str) {
    let out = tempfile::tempdir().unwrap();
    let mut run = Running::long(out.path(), &[], &[]);
    let (id, procs) = run.wait_for_rows(2);

    let t0 = Instant::now();
    send(run.pid, signal);
    let end = run.wait(t0);
    eprintln!(
        "{what} to the coordinator: it exited after {:.3} s",
        end.took.as_secs_f64()
    );
    assert_eq!(end.status.code(), Some(130), "stderr:\n{}", end.stderr);
    assert!(end.took < Duration::from_secs(5), "took {:?}", end.took);
    assert_mentions(&end.stderr, "interrupted");

    assert_gone(&procs);
    assert_no_files(&run.base, &id);
    // Participants left on the stop flag, without complaint.
    assert_no_logs(out.path());

    let summary = read_summary(out.path());
    assert_eq!(summary["status"], "interrupted", "{summary:#}");
    assert!(summary.get("error").is_none(), "{summary:#}");
    let k = steps_completed(&summary);
    let rows = assert_whole_results(out.path(), &summary);
    assert!(rows.len() >= 2, "{} rows", rows.len());
    // Stopped at a step boundary: the last row is the last recorded step before it.
    let last_t = rows.last().expect("rows")[0];
    assert_eq!(last_t, ((k - 1) / 100 * 100) as f64 * 0.01, "{summary:#}");
}

#[test]
fn sigint_stops_at_a_step_boundary() {
    interrupt(rustix::process::Signal::INT, "SIGINT");
}

#[test]
fn sigterm_stops_at_a_step_boundary() {
    interrupt(rustix::process::Signal::TERM, "SIGTERM");
}

/// Two Lur'e plants ẋ = x + x³ (φ(y) = -y³): node 1 starts at 2 and reaches infinity near
/// t = 0.11; node 2 starts at its equilibrium 0.
const BLOW_UP: &str = r#"
name = "blow-up"

[simulation]
h = 0.01
t_end = 10.0

[graph]
nodes = 2
edges = [{ from = 1, to = 2 }]

[[node]]
id = 1
plant = { model = "lure", a = [[1.0]], b = [1.0], c = [1.0], phi = { kind = "cubic", c3 = -1.0, c1 = 0.0 }, x0 = [2.0] }

[[node]]
id = 2
plant = { model = "lure", a = [[1.0]], b = [1.0], c = [1.0], phi = { kind = "cubic", c3 = -1.0, c1 = 0.0 }, x0 = [0.0] }
"#;

/// A value that is no longer finite stops both run modes at the same place, naming the
/// participant, the variable, the step and the time; the rows before it are kept, the same
/// in both modes.
#[test]
fn non_finite_value_stops_both_modes_naming_participant_variable_step_and_time() {
    let dir = tempfile::tempdir().unwrap();
    let topo = dir.path().join("blow-up.toml");
    std::fs::write(&topo, BLOW_UP).unwrap();
    let mut summaries = Vec::new();
    for mode in ["in-process", "multi-process"] {
        let out = dir.path().join(mode);
        let extra: &[&str] = if mode == "in-process" {
            &["--in-process"]
        } else {
            &[]
        };
        let mut run = Running::start(&topo, &out, extra, &[]);
        let end = run.wait(Instant::now());
        assert_eq!(
            end.status.code(),
            Some(1),
            "{mode}: stderr:\n{}",
            end.stderr
        );
        let e = &end.stderr;
        assert_mentions(e, "node1");
        assert_mentions(e, "x1 is inf");
        assert_mentions(e, "at step ");
        assert_mentions(e, "(t = ");
        let summary = read_summary(&out);
        assert_eq!(summary["status"], "failed", "{mode}: {summary:#}");
        assert_eq!(summary["mode"], mode, "{summary:#}");
        assert_eq!(summary["failed_participant"], "node1", "{summary:#}");
        let k = steps_completed(&summary);
        assert!((5..100).contains(&k), "{mode}: {summary:#}");
        assert_eq!(
            summary["failed_at"]["step"].as_u64(),
            Some(k),
            "{summary:#}"
        );
        let rows = assert_whole_results(&out, &summary);
        // Rows of steps 0..=k: step k's stage 1 was still finite.
        assert_eq!(rows.len() as u64, k + 1, "{mode}: {summary:#}");
        assert!(rows.iter().flatten().all(|v| v.is_finite()), "{mode}");
        if mode == "multi-process" {
            assert_no_logs_but(&out, "node1");
            assert_mentions(
                &std::fs::read_to_string(out.join("logs/node1.stderr")).unwrap(),
                "x1 is inf",
            );
        }
        summaries.push(summary);
    }
    assert_eq!(
        summaries[0]["steps_completed"],
        summaries[1]["steps_completed"]
    );
    assert_eq!(
        summaries[0]["failed_at"]["stage"],
        summaries[1]["failed_at"]["stage"]
    );
    crate::util::assert_same_bytes(
        &dir.path().join("in-process/trajectory.csv"),
        &dir.path().join("multi-process/trajectory.csv"),
    );
}

/// Only `name` left a (non-empty) log.
fn assert_no_logs_but(out: &Path, name: &str) {
    let logs: Vec<String> = std::fs::read_dir(out.join("logs"))
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    assert_eq!(
        logs,
        vec![format!("{name}.stderr")],
        "logs in {}",
        out.display()
    );
}

/// A two-node network whose node 1 is the custom agent `command`.
fn custom_topology(dir: &Path, command: &str) -> PathBuf {
    let topo = dir.join("custom.toml");
    std::fs::write(
        &topo,
        format!(
            r#"
name = "custom-at-start"

[simulation]
h = 0.01
t_end = 1.0

[graph]
nodes = 2
edges = [{{ from = 1, to = 2 }}]

[[node]]
id = 1
plant = {{ model = "custom", command = "{command}" }}

[[node]]
id = 2
plant = {{ model = "van-der-pol", x0 = [1.0, 0.0] }}
"#
        ),
    )
    .unwrap();
    topo
}

/// An agent that exits at once with an error: the run fails at start with the end of its
/// stderr and its exit code, and nothing is left running.
#[test]
fn participant_failing_at_start_is_reported_with_its_stderr_and_exit_code() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("bad-agent.sh");
    std::fs::write(
        &script,
        "#!/bin/sh\necho \"starting up\" >&2\necho \"bad parameter nu\" >&2\nexit 3\n",
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    let topo = custom_topology(dir.path(), "./bad-agent.sh");
    let out = dir.path().join("out");

    let mut run = Running::start(&topo, &out, &[], &[]);
    let end = run.wait(Instant::now());
    assert_eq!(end.status.code(), Some(1), "stderr:\n{}", end.stderr);
    let e = &end.stderr;
    assert_mentions(e, "node1 (plant at node 1");
    assert_mentions(e, "failed at start");
    assert_mentions(e, "exited with code 3");
    assert_mentions(e, "bad parameter nu");

    let summary = read_summary(&out);
    assert_eq!(summary["status"], "failed", "{summary:#}");
    assert_eq!(summary["failed_participant"], "node1", "{summary:#}");
    assert_eq!(steps_completed(&summary), 0, "{summary:#}");
    assert_mentions(
        summary["error"].as_str().unwrap_or_default(),
        "exited with code 3",
    );
    // Both processes were started and both are gone; so is the run's directory.
    let pids: Vec<u32> = summary["pids"]
        .as_array()
        .unwrap_or_else(|| panic!("summary.pids: {summary:#}"))
        .iter()
        .map(|p| p.as_u64().expect("pid") as u32)
        .collect();
    assert_eq!(pids.len(), 2, "{summary:#}");
    for pid in pids {
        assert!(
            stat(pid).is_none_or(|(state, ppid, _)| state == "Z" || ppid != run.pid),
            "participant {pid} is still running"
        );
    }
    assert_eq!(
        run_dir_with_pid(&run.base, run.pid),
        None,
        "the run directory is left"
    );
    assert_no_logs_but(&out, "node1");
}

/// A command that does not exist, or is not executable, is bad input (exit code 2) found
/// before anything is spawned.
#[test]
fn missing_or_non_executable_command_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("not-executable.sh");
    std::fs::write(&plain, "#!/bin/sh\nexit 0\n").unwrap();
    std::fs::set_permissions(&plain, std::fs::Permissions::from_mode(0o644)).unwrap();
    for (command, why) in [
        ("./no-such-agent", "does not exist"),
        ("./not-executable.sh", "is not an executable file"),
    ] {
        let topo = custom_topology(dir.path(), command);
        let out = dir.path().join("out");
        let mut run = Running::start(&topo, &out, &[], &[]);
        let end = run.wait(Instant::now());
        assert_eq!(
            end.status.code(),
            Some(2),
            "{command}: stderr:\n{}",
            end.stderr
        );
        assert_mentions(&end.stderr, &format!("{}:", arg(&topo)));
        // Named as resolved against the topology file's directory.
        let resolved = dir.path().join(command.trim_start_matches("./"));
        assert_mentions(&end.stderr, arg(&resolved));
        assert_mentions(&end.stderr, why);
        assert!(
            !out.exists(),
            "{command}: something was written to {}",
            out.display()
        );
    }
}
