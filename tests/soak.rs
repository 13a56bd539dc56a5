//! Soak tests, ignored by default because they run for minutes; not run by CI.
//! Run them on a release build (LTO off keeps the build short):
//!
//! ```text
//! CARGO_PROFILE_RELEASE_LTO=false cargo test --release --test tests soak_ -- --ignored --nocapture
//! ```
//!
//! - `soak_million_steps_have_flat_rss`: 10^6 steps of fig2-left multi-process
//!   (`COSYNC_SOAK_STEPS` overrides), sampling VmRSS of the coordinator and of every
//!   participant from /proc/<pid>/status about every 200 ms; after a warm-up (the first fifth
//!   of the samples) no process may grow by more than a small bound.
//! - `soak_kill_loop_leaves_nothing`: 50 SIGKILLs (`COSYNC_SOAK_KILLS` overrides; seed
//!   `COSYNC_SOAK_SEED`, default 11; `COSYNC_SOAK_BIN` runs another coordinator build) of short fig2-left runs: half of the coordinator at a
//!   random time from the first instant to past the run's typical end (one in eight of all
//!   within its first 30 ms, the start-up), a quarter of a random participant, and a quarter
//!   aimed at the clean-up (the coordinator killed as soon as its participants start to exit
//!   at the end). Then one more run in the same base directory. Afterwards no process of any
//!   of those runs is left, no segment and no directory of any of them, and every results folder
//!   is complete or says where it stopped (see [`check_folder`]).
//!
//! docs/failures.md ("Soak tests") has the last measured numbers.

use std::io::Read;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use crate::util::{arg, children_of, coordinator, read_csv, topology};

fn env_u64(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("{name}={v:?} is not a whole number")),
        Err(_) => default,
    }
}

/// A `kB` field of /proc/<pid>/status, if the process is there.
fn status_kb(pid: u32, field: &str) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    text.lines()
        .find(|l| l.starts_with(field))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// Start time of a process (field 22 of its stat), so that a recycled pid is not mistaken for it.
fn start_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    stat[stat.rfind(')')? + 1..]
        .split_whitespace()
        .nth(19)?
        .parse()
        .ok()
}

fn running(pid: u32, start: Option<u64>) -> bool {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return false;
    };
    let state = stat
        .rfind(')')
        .and_then(|i| stat[i + 1..].split_whitespace().next());
    !matches!(state, Some("Z" | "X")) && (start.is_none() || start_time(pid) == start)
}

fn kill(pid: u32) {
    if let Some(p) = rustix::process::Pid::from_raw(pid as i32) {
        let _ = rustix::process::kill_process(p, rustix::process::Signal::KILL);
    }
}

/// A coordinator in the background; killed if the test fails while it runs.
struct Bg(Option<Child>);

impl Bg {
    fn pid(&self) -> u32 {
        self.0.as_ref().map_or(0, Child::id)
    }

    fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.0.as_mut().and_then(|c| c.try_wait().ok().flatten())
    }

    fn wait(mut self, limit: Duration) -> (std::process::ExitStatus, String) {
        let mut child = self.0.take().expect("running");
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().expect("try_wait") {
                break s;
            }
            if t0.elapsed() > limit {
                let _ = child.kill();
                let _ = child.wait();
                panic!("coordinator {} did not end within {limit:?}", child.id());
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            let _ = e.read_to_string(&mut err);
        }
        (status, err)
    }
}

impl Drop for Bg {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The coordinator under test; `COSYNC_SOAK_BIN` runs another build instead (to show what an
/// older build leaves).
fn soak_coordinator() -> std::process::Command {
    match std::env::var_os("COSYNC_SOAK_BIN") {
        Some(bin) => {
            let mut cmd = std::process::Command::new(bin);
            cmd.env_remove("COSYNC_BIN_DIR").stdin(Stdio::null());
            cmd
        }
        None => coordinator(),
    }
}

fn start(args: &[&str], shm: &Path) -> Bg {
    let child = soak_coordinator()
        .args(args)
        .env("COSYNC_SHM_DIR", shm)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the coordinator");
    Bg(Some(child))
}

/// Median of a slice of kB values.
fn median(v: &[u64]) -> u64 {
    let mut v = v.to_vec();
    v.sort_unstable();
    v[v.len() / 2]
}

/// 10^6 steps of fig2-left multi-process: after warm-up the RSS of the coordinator and of
/// every participant stays flat (the median of the last fifth of the samples exceeds that of
/// the second fifth by less than the bounds below).
#[test]
#[ignore = "soak: minutes on a release build; see the module documentation"]
fn soak_million_steps_have_flat_rss() {
    /// Growth allowed after warm-up, in kB.
    const COORDINATOR_KB: u64 = 1024;
    const PARTICIPANT_KB: u64 = 256;
    let steps = env_u64("COSYNC_SOAK_STEPS", 1_000_000);
    let shm = tempfile::tempdir_in("/dev/shm").unwrap();
    let out = tempfile::tempdir().unwrap();
    let steps_s = steps.to_string();
    let t0 = Instant::now();
    let mut bg = start(
        &[
            "run",
            arg(&topology("fig2-left")),
            "--steps",
            &steps_s,
            "-q",
            "--out",
            arg(out.path()),
        ],
        shm.path(),
    );
    let coord = bg.pid();
    let mut pids: Vec<u32> = Vec::new();
    // samples[p] = VmRSS of process p (0 = coordinator) at each sampling time.
    let mut samples: Vec<Vec<u64>> = Vec::new();
    while bg.exited().is_none() {
        if pids.len() < 8 {
            pids = children_of(coord);
            if pids.len() == 8 {
                samples = vec![Vec::new(); 9];
            }
        } else {
            let all: Vec<Option<u64>> = std::iter::once(coord)
                .chain(pids.iter().copied())
                .map(|p| status_kb(p, "VmRSS:"))
                .collect();
            if all.iter().all(Option::is_some) {
                for (s, v) in samples.iter_mut().zip(all) {
                    s.push(v.unwrap_or(0));
                }
            }
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let (status, err) = bg.wait(Duration::from_secs(60));
    let took = t0.elapsed();
    assert!(status.success(), "{status}: {err}");
    let n = samples.first().map_or(0, Vec::len);
    assert!(n >= 25, "only {n} RSS samples in {took:?}: run longer");
    let fifth = n / 5;
    let mut report = Vec::new();
    let mut too_much = Vec::new();
    for (i, s) in samples.iter().enumerate() {
        let early = median(&s[fifth..2 * fifth]);
        let late = median(&s[n - fifth..]);
        let max = *s[fifth..].iter().max().unwrap_or(&0);
        let who = if i == 0 {
            "coordinator".to_string()
        } else {
            format!("participant pid {}", pids[i - 1])
        };
        let bound = if i == 0 {
            COORDINATOR_KB
        } else {
            PARTICIPANT_KB
        };
        report.push(format!(
            "{who}: {early} kB after warm-up, {late} kB at the end, max {max} kB"
        ));
        if late.saturating_sub(early) >= bound {
            too_much.push(format!("{who} grew by {} kB", late - early));
        }
    }
    eprintln!(
        "{steps} steps of fig2-left in {:.1} s, {n} samples:\n  {}",
        took.as_secs_f64(),
        report.join("\n  ")
    );
    let (_, rows) = read_csv(out.path());
    assert_eq!(rows.len() as u64, steps / 10 + 1, "records of the run");
    assert!(too_much.is_empty(), "RSS not flat: {too_much:?}");
}

/// splitmix64: a seeded generator, so a failing kill sequence can be replayed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n`.
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}

/// Run ids of every entry in `base` (`<id>`, `.<id>.creating-<pid>`, `.<id>.removing-<pid>`).
fn ids_in(base: &Path) -> Vec<String> {
    std::fs::read_dir(base)
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| {
                    let name = e.file_name().to_string_lossy().into_owned();
                    let id = name.trim_start_matches('.').get(..16)?.to_string();
                    id.bytes().all(|b| b.is_ascii_hexdigit()).then_some(id)
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Every entry of `base` and every `/dev/shm/cosync_<id>_*` of the given ids.
fn leftovers(base: &Path, ids: &std::collections::BTreeSet<String>) -> Vec<String> {
    let mut left: Vec<String> = std::fs::read_dir(base)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.path().display().to_string())
                .collect()
        })
        .unwrap_or_default();
    if let Ok(rd) = std::fs::read_dir("/dev/shm") {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name
                .get(7..23)
                .is_some_and(|id| name.starts_with("cosync_") && ids.contains(id))
            {
                left.push(e.path().display().to_string());
            }
        }
    }
    left
}

/// What a results folder of a killed run says. `Err` when it is neither complete nor says
/// where it stopped.
fn check_folder(out: &Path, require_summary: bool) -> Result<&'static str, String> {
    let summary_path = out.join("summary.json");
    let csv = out.join("trajectory.csv");
    if !summary_path.exists() {
        if !csv.exists() {
            // Killed before the run wrote anything.
            return Ok("nothing written");
        }
        return if require_summary {
            Err(format!("{} without summary.json", csv.display()))
        } else {
            Ok("trajectory without summary")
        };
    }
    let text = std::fs::read_to_string(&summary_path).map_err(|e| e.to_string())?;
    let summary: serde_json::Value = match serde_json::from_str(&text) {
        Ok(v) => v,
        // A build that writes summary.json in place (rather than write-then-rename,
        // which comes with `"status": "running"` from the start) leaves it torn when killed
        // during the write: counted, not failed, for such a build only.
        Err(_) if !require_summary => return Ok("torn summary.json (written in place)"),
        Err(e) => {
            return Err(format!(
                "{}: not JSON ({e}): {text:?}",
                summary_path.display()
            ));
        }
    };
    match summary["status"].as_str() {
        Some("completed") => {
            let (_, rows) = read_csv(out);
            if summary["records"].as_u64() != Some(rows.len() as u64) {
                return Err(format!(
                    "completed with {} records but {} rows",
                    summary["records"],
                    rows.len()
                ));
            }
            Ok("completed")
        }
        Some("failed") | Some("interrupted") => {
            if summary["steps_completed"].as_u64().is_none() {
                return Err(format!("no steps_completed: {summary:#}"));
            }
            Ok("failed, says where")
        }
        Some("running") => Ok("running (killed), says so"),
        other => Err(format!("status {other:?}: {summary:#}")),
    }
}

/// 50 SIGKILLs at random times and phases of short runs; nothing of any run is left after the
/// next run, and every results folder is complete or says where it stopped.
#[test]
#[ignore = "soak: minutes; see the module documentation"]
fn soak_kill_loop_leaves_nothing() {
    let kills = env_u64("COSYNC_SOAK_KILLS", 50);
    let mut rng = Rng(env_u64("COSYNC_SOAK_SEED", 11));
    let shm = tempfile::tempdir_in("/dev/shm").unwrap();
    let base = shm.path().join(format!(
        "cosync-{}",
        std::fs::metadata("/proc/self").unwrap().uid()
    ));
    let work = tempfile::tempdir().unwrap();
    let topo = topology("fig2-left");
    let run_args = |out: &PathBuf, steps: &str| -> Vec<String> {
        [
            "run",
            arg(&topo),
            "--steps",
            steps,
            "--record-every",
            "10",
            "-q",
            "--out",
            arg(out),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };

    // Calibration: how long a whole run takes here, and whether this build writes
    // summary.json (status "running") from the start.
    let out = work.path().join("calibration");
    let args = run_args(&out, "2000");
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let t0 = Instant::now();
    let mut bg = start(&refs, shm.path());
    let mut early_summary = false;
    while bg.exited().is_none() {
        if std::fs::read_to_string(out.join("summary.json")).is_ok_and(|t| t.contains("running")) {
            early_summary = true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let (status, err) = bg.wait(Duration::from_secs(60));
    assert!(status.success(), "calibration run: {status}: {err}");
    let whole = t0.elapsed();
    eprintln!(
        "calibration: 2000 steps in {:.3} s; summary.json from the start: {early_summary}",
        whole.as_secs_f64()
    );

    let mut ids = std::collections::BTreeSet::new();
    let mut procs: Vec<(u32, Option<u64>)> = Vec::new();
    let mut outcomes: std::collections::BTreeMap<String, usize> = Default::default();
    let mut failures = Vec::new();
    let mut outs = Vec::new();
    // "removed … dead run …" notes of every run: what the runs cleaned up after each other.
    let mut notes = 0;
    for i in 0..kills {
        let out = work.path().join(format!("run{i:03}"));
        let steps = (200 + rng.below(1800)).to_string();
        let args = run_args(&out, &steps);
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        // Anywhere from the first instant to a little past the typical end of a run.
        let at = Duration::from_micros(rng.below(whole.as_micros() as u64 * 12 / 10));
        // One kill in four goes to a participant; one in four is aimed at the clean-up: the
        // coordinator is killed as soon as its participants start to go at the end.
        // One in eight is aimed at the start-up (within its first 30 ms).
        let choice = rng.below(8);
        let victim_participant = choice < 2;
        let at_cleanup = (2..4).contains(&choice);
        let at = if choice == 4 {
            Duration::from_micros(rng.below(30_000))
        } else {
            at
        };
        let t = Instant::now();
        let mut bg = start(&refs, shm.path());
        let coord = bg.pid();
        let mut seen: Vec<u32> = Vec::new();
        let mut ending = false;
        while (at_cleanup || t.elapsed() < at) && bg.exited().is_none() {
            let now = children_of(coord);
            for &p in &now {
                if !seen.contains(&p) {
                    seen.push(p);
                    procs.push((p, start_time(p)));
                }
            }
            ids.extend(ids_in(&base));
            if at_cleanup && seen.len() == 8 && now.len() < 8 {
                ending = true;
                break;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        ids.extend(ids_in(&base));
        let kids = children_of(coord);
        for &p in &kids {
            if !seen.contains(&p) {
                procs.push((p, start_time(p)));
            }
        }
        let phase = if bg.exited().is_some() {
            "after its end"
        } else if victim_participant && !kids.is_empty() {
            let p = kids[rng.below(kids.len() as u64) as usize];
            kill(p);
            "a participant"
        } else if ending {
            kill(coord);
            "the coordinator during its clean-up"
        } else {
            kill(coord);
            if kids.len() < 8 {
                "the coordinator at start-up or clean-up"
            } else {
                "the coordinator while stepping"
            }
        };
        *outcomes.entry(phase.to_string()).or_default() += 1;
        let (status, err) = bg.wait(Duration::from_secs(60));
        notes += err
            .lines()
            .filter(|l| l.starts_with("note: removed"))
            .count();
        if phase == "a participant" && status.code() != Some(1) && !status.success() {
            failures.push(format!("run {i}: a participant killed: {status}: {err}"));
        }
        outs.push(out);
    }

    // The next run removes whatever the dead runs left.
    let out = work.path().join("after");
    let args = run_args(&out, "100");
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let (status, err) = start(&refs, shm.path()).wait(Duration::from_secs(60));
    assert!(status.success(), "the run after the kills: {status}: {err}");
    notes += err
        .lines()
        .filter(|l| l.starts_with("note: removed"))
        .count();

    // Participants of a killed coordinator die with it (parent-death signal): give them time.
    let deadline = Instant::now() + Duration::from_secs(10);
    while procs.iter().any(|&(p, s)| running(p, s)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let alive: Vec<u32> = procs
        .iter()
        .filter(|&&(p, s)| running(p, s))
        .map(|&(p, _)| p)
        .collect();
    let left = leftovers(&base, &ids);
    let mut folders: std::collections::BTreeMap<&str, usize> = Default::default();
    for o in &outs {
        match check_folder(o, early_summary) {
            Ok(what) => *folders.entry(what).or_default() += 1,
            Err(e) => failures.push(e),
        }
    }
    eprintln!(
        "{kills} kills (seed {}): {outcomes:?}; {} runs seen, {} participant processes; \
         the runs removed {notes} dead run(s) left by the kills; folders: {folders:?}",
        env_u64("COSYNC_SOAK_SEED", 11),
        ids.len(),
        procs.len()
    );
    assert!(alive.is_empty(), "processes left: {alive:?}");
    assert!(
        left.is_empty(),
        "left ({}), e.g. {:?}",
        left.len(),
        &left[..left.len().min(5)]
    );
    assert!(failures.is_empty(), "{failures:#?}");
}
