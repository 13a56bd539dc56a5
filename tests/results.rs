//! The result files never claim more than the run did: `summary.json` says `"running"` from
//! the start and is replaced atomically, an earlier run's results are moved to `previous/`,
//! two runs never share an output directory, an interrupted run says where it stopped, a
//! full disk leaves whole rows and their true count, and output directories that cannot be
//! one are refused.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use rustix::process::{Pid, Signal, kill_process};

use crate::util::{arg, coordinator, read_csv, read_summary, run, show, topology};

/// How long a background run may take to reach a state before the test fails. Runs reach
/// it in well under a second; this only bounds a test that would otherwise hang.
const WATCHDOG: Duration = Duration::from_secs(120);

/// A coordinator running in the background; killed and reaped on drop.
struct Background {
    child: Option<Child>,
    pid: u32,
    out: PathBuf,
}

impl Background {
    /// `coordinator run --out OUT ARGS` (the embedded fig2-left unless ARGS name a file),
    /// long enough to run until it is stopped.
    fn start(out: &Path, args: &[&str]) -> Self {
        let mut cmd = coordinator();
        cmd.arg("run")
            .args(args)
            .arg("--out")
            .arg(out)
            .args(["--steps", "100000000", "--record-every", "100"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        let child = cmd.spawn().expect("start the coordinator");
        Self {
            pid: child.id(),
            child: Some(child),
            out: out.to_path_buf(),
        }
    }

    /// Waits until `ready` holds, failing if the run ends first.
    fn wait_until(&mut self, what: &str, ready: impl Fn(&Path) -> bool) {
        let deadline = Instant::now() + WATCHDOG;
        while !ready(&self.out) {
            let child = self.child.as_mut().expect("running");
            if let Ok(Some(status)) = child.try_wait() {
                let mut err = String::new();
                if let Some(mut e) = child.stderr.take() {
                    let _ = e.read_to_string(&mut err);
                }
                panic!("the run ended ({status}) before {what}:\n{err}");
            }
            assert!(Instant::now() < deadline, "no {what} after {WATCHDOG:?}");
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits until `summary.json` says this run is running.
    fn wait_running(&mut self) {
        let pid = self.pid;
        self.wait_until("summary.json saying \"running\"", move |out| {
            std::fs::read_to_string(out.join("summary.json"))
                .ok()
                .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                .is_some_and(|s| s["status"] == "running" && s["pid"] == pid)
        });
    }

    /// Waits until trajectory.csv has `rows` records.
    fn wait_rows(&mut self, rows: usize) {
        self.wait_until("records in trajectory.csv", move |out| {
            std::fs::read_to_string(out.join("trajectory.csv"))
                .is_ok_and(|t| t.lines().count() > rows)
        });
    }

    fn signal(&self, signal: Signal) {
        let pid = Pid::from_raw(self.pid as i32).expect("pid > 0");
        kill_process(pid, signal).expect("signal the coordinator");
    }

    /// Waits for the exit; returns the status and stderr.
    fn wait(mut self) -> (ExitStatus, String) {
        let mut child = self.child.take().expect("running");
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            let _ = e.read_to_string(&mut err);
        }
        let status = child.wait().expect("wait for the coordinator");
        (status, err)
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        if let Some(c) = self.child.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The summary's `interrupted_at` is the step boundary the run stopped at.
fn assert_interrupted_at(summary: &serde_json::Value) {
    assert_eq!(summary["status"], "interrupted", "{summary:#}");
    let at = &summary["interrupted_at"];
    let k = summary["steps_completed"]
        .as_u64()
        .expect("steps_completed");
    assert!(k > 0, "{summary:#}");
    assert_eq!(at["step"].as_u64(), Some(k), "{summary:#}");
    // Times are written in their grid form (step 2374 at h = 0.01 is 23.74, not the product
    // 23.740000000000002), so compare with the two-decimal rounding of k h.
    let grid_t: f64 = format!("{:.2}", k as f64 * 0.01).parse().expect("a number");
    assert_eq!(at["t"].as_f64(), Some(grid_t), "{summary:#}");
}

/// A second run into a directory a run is using is refused at once, naming the first run's
/// pid, and touches nothing; the first run goes on, and SIGINT stops it with `interrupted_at`.
#[test]
fn a_second_run_into_a_busy_directory_is_refused_naming_the_first() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let mut first = Background::start(&out, &["--in-process"]);
    first.wait_running();
    first.wait_rows(2);
    let lock = std::fs::read_to_string(out.join(".lock")).expect("the lock file");
    assert_eq!(lock.trim(), first.pid.to_string());

    let args = ["run", "--in-process", "--steps", "10", "--out", arg(&out)];
    let second = run(&args);
    let err = second.stderr();
    assert_eq!(second.code(), Some(2), "`{}`:\n{err}", show(&args));
    assert!(
        err.contains(&format!("coordinator pid {}", first.pid)),
        "the refusal names the first run's pid {}:\n{err}",
        first.pid
    );
    assert!(err.contains(&out.display().to_string()), "{err}");
    // The second run wrote nothing and moved nothing.
    let summary = read_summary(&out);
    assert_eq!(summary["pid"], first.pid, "{summary:#}");
    assert_eq!(summary["status"], "running", "{summary:#}");
    assert!(!out.join("previous").exists());

    first.signal(Signal::INT);
    let (status, err) = first.wait();
    assert_eq!(status.code(), Some(130), "{err}");
    let summary = read_summary(&out);
    assert_interrupted_at(&summary);
    let (_, rows) = read_csv(&out);
    assert_eq!(summary["records_on_disk"].as_u64(), Some(rows.len() as u64));
    assert!(
        !out.join(".lock").exists(),
        "the lock file is removed at the end"
    );

    // The directory is free again.
    let again = run(&args);
    assert_eq!(again.code(), Some(0), "{}", again.stderr());
}

/// SIGTERM to a multi-process run: `interrupted_at` says where it stopped.
#[test]
fn sigterm_summary_has_interrupted_at() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let mut run = Background::start(&out, &[]);
    run.wait_running();
    run.wait_rows(2);
    run.signal(Signal::TERM);
    let (status, err) = run.wait();
    assert_eq!(status.code(), Some(130), "{err}");
    let summary = read_summary(&out);
    assert_interrupted_at(&summary);
    assert_eq!(summary["mode"], "multi-process");
}

/// A run killed outright leaves `"status": "running"` (never an earlier run's
/// "completed"), the earlier results sit in `previous/`, and a user's own file stays.
#[test]
fn a_killed_run_says_running_and_the_earlier_results_are_in_previous() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let short = ["run", "--in-process", "--steps", "200", "--out", arg(&out)];
    let done = run(&short);
    assert_eq!(done.code(), Some(0), "{}", done.stderr());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let (_, first_rows) = read_csv(&out);

    let mut killed = Background::start(&out, &["--in-process"]);
    killed.wait_running();
    killed.wait_rows(1);
    killed.signal(Signal::KILL);
    let (status, err) = killed.wait();
    assert_eq!(status.code(), None, "killed: {err}");
    assert!(
        err.contains("moved the previous run's results") && err.contains("previous"),
        "the run says it moved the earlier results:\n{err}"
    );
    let summary = read_summary(&out);
    assert_eq!(summary["status"], "running", "{summary:#}");
    assert_eq!(summary["mode"], "in-process", "{summary:#}");
    assert!(summary["started"].as_str().is_some(), "{summary:#}");
    let before = read_summary(&out.join("previous"));
    assert_eq!(before["status"], "completed", "{before:#}");
    assert_eq!(before["steps"], 200, "{before:#}");
    assert_eq!(read_csv(&out.join("previous")).1, first_rows);
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );

    // The next run moves the killed run's files aside in turn, quietly with -q.
    let mut quiet = short.to_vec();
    quiet.push("-q");
    let next = run(&quiet);
    assert_eq!(next.code(), Some(0), "{}", next.stderr());
    assert!(!next.stderr().contains("moved"), "-q: {}", next.stderr());
    assert_eq!(read_summary(&out)["status"], "completed");
    assert_eq!(read_summary(&out.join("previous"))["status"], "running");
    assert!(out.join("notes.txt").exists());
}

/// Output directories that cannot be one are refused before anything runs (exit code 2),
/// naming `--out` or the topology's `simulation.output_dir` with its line.
#[test]
fn output_directories_that_cannot_be_one_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "not a directory").unwrap();
    let refused = |args: &[&str], want: &[&str]| {
        let ran = run(args);
        let err = ran.stderr();
        assert_eq!(ran.code(), Some(2), "`{}`:\n{err}", show(args));
        for w in want {
            assert!(err.contains(w), "`{}`: no {w:?} in\n{err}", show(args));
        }
        assert!(!err.contains("panicked"), "{err}");
    };
    for bad in ["/", "..", "../..", "/tmp/.."] {
        refused(
            &["run", "--in-process", "--steps", "1", "--out", bad],
            &["--out", "expected a directory of its own"],
        );
    }
    // An empty value is refused by the argument parser already.
    refused(
        &["run", "--in-process", "--steps", "1", "--out", ""],
        &["--out"],
    );
    refused(
        &["run", "--in-process", "--steps", "1", "--out", arg(&file)],
        &["--out", "is a file"],
    );
    assert_eq!(
        std::fs::read_to_string(&file).unwrap(),
        "not a directory",
        "the file is untouched"
    );

    // The topology's output_dir: its spelling when parsed (check too), a file when run.
    let text = std::fs::read_to_string(topology("fig2-left")).unwrap();
    let with_out = |dir: &str| {
        let edited = text.replacen(
            "[simulation]\n",
            &format!("[simulation]\noutput_dir = {dir:?}\n"),
            1,
        );
        assert_ne!(edited, text, "fig2-left.toml has a [simulation] table");
        let line = edited
            .lines()
            .position(|l| l.starts_with("output_dir"))
            .unwrap()
            + 1;
        let path = tmp.path().join(format!("out-{line}-{}.toml", dir.len()));
        std::fs::write(&path, edited).unwrap();
        (path, line)
    };
    for bad in ["/", "..", ""] {
        let (path, line) = with_out(bad);
        let at = format!("{}:{line}:", path.display());
        refused(
            &["run", arg(&path), "--in-process", "--steps", "1"],
            &[&at, "simulation.output_dir"],
        );
        refused(&["check", arg(&path)], &[&at, "simulation.output_dir"]);
    }
    let (path, line) = with_out(&file.display().to_string());
    refused(
        &["run", arg(&path), "--in-process", "--steps", "1"],
        &[
            &format!("{}:{line}:", path.display()),
            "simulation.output_dir",
            "is a file",
        ],
    );
}

/// Unmounts a tmpfs on drop.
struct Mount(PathBuf);

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg(&self.0).status();
    }
}

/// A full disk (a 64 KiB tmpfs): the run fails naming the file and the errno, the CSV holds
/// whole rows only, and the summary and the message give the number really on disk.
#[test]
#[ignore = "needs root (mounts a tmpfs); .ci/run runs it"]
fn needs_root_a_full_disk_keeps_whole_rows_and_says_how_many() {
    assert!(
        rustix::process::geteuid().is_root(),
        "this test mounts a tmpfs and must run as root"
    );
    for mode in [&["--in-process"][..], &[]] {
        let tmp = tempfile::tempdir().unwrap();
        let mnt = tmp.path().join("mnt");
        std::fs::create_dir(&mnt).unwrap();
        let status = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
            .arg(&mnt)
            .status()
            .expect("run mount");
        assert!(status.success(), "mount -t tmpfs failed: {status}");
        let _mount = Mount(mnt.clone());
        let out = mnt.join("out");
        let mut args = vec![
            "run",
            "--steps",
            "20000",
            "--record-every",
            "1",
            "--out",
            arg(&out),
        ];
        args.extend(mode);
        let ran = run(&args);
        let err = ran.stderr();
        assert_eq!(ran.code(), Some(1), "`{}`:\n{err}", show(&args));
        assert!(err.contains("trajectory.csv"), "names the file:\n{err}");
        assert!(err.contains("os error 28"), "names the errno:\n{err}");
        let summary = read_summary(&out);
        assert_eq!(summary["status"], "failed", "{summary:#}");
        let (_, rows) = read_csv(&out);
        let on_disk = rows.len() as u64;
        assert!(on_disk > 10, "{on_disk} rows");
        assert_eq!(
            summary["records_on_disk"].as_u64(),
            Some(on_disk),
            "{summary:#}"
        );
        let last_t = rows.last().unwrap()[0];
        assert!(
            err.contains(&format!("{on_disk} records up to t = {last_t} are in")),
            "the message gives the rows on disk ({on_disk}, last t = {last_t}):\n{err}"
        );
        assert!(summary["error"].as_str().unwrap().contains("os error 28"));
        // docs/failures.md: `failed_at` is the step whose record could not be written.
        assert!(
            summary["failed_at"]["step"].as_u64().is_some(),
            "no failed_at: {summary:#}"
        );
    }
}
