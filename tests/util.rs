//! Helpers shared by the integration tests: launching the coordinator, reading its result
//! files, and looking at the processes and shared-memory files a run leaves behind.

use std::collections::BTreeSet;
use std::ffi::OsStr;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Pids of every coordinator this test binary started (see [`run`]).
static SPAWNED: Mutex<Vec<u32>> = Mutex::new(Vec::new());

/// The coordinator, with the environment variables that redirect it removed.
pub fn coordinator() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_coordinator"));
    cmd.env_remove("COSYNC_BIN_DIR")
        .env_remove("COSYNC_SHM_DIR")
        .env_remove("COSYNC_LOG")
        .stdin(Stdio::null());
    cmd
}

/// One finished coordinator run.
pub struct Ran {
    /// The coordinator's pid.
    pub pid: u32,
    pub output: Output,
}

impl Ran {
    pub fn stdout(&self) -> String {
        String::from_utf8_lossy(&self.output.stdout).into_owned()
    }

    pub fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.output.stderr).into_owned()
    }

    pub fn code(&self) -> Option<i32> {
        self.output.status.code()
    }
}

/// Runs the coordinator with `args` to completion.
pub fn run<S: AsRef<OsStr>>(args: &[S]) -> Ran {
    let mut cmd = coordinator();
    cmd.args(args).stdout(Stdio::piped()).stderr(Stdio::piped());
    let child = cmd
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", env!("CARGO_BIN_EXE_coordinator")));
    let pid = child.id();
    SPAWNED.lock().unwrap_or_else(|e| e.into_inner()).push(pid);
    let output = child
        .wait_with_output()
        .unwrap_or_else(|e| panic!("waiting for the coordinator (pid {pid}): {e}"));
    Ran { pid, output }
}

/// The command line, for messages.
pub fn show<S: AsRef<OsStr>>(args: &[S]) -> String {
    let mut s = String::from("coordinator");
    for a in args {
        s.push(' ');
        s.push_str(&a.as_ref().to_string_lossy());
    }
    s
}

/// Runs the coordinator and asserts exit code 0; returns (stdout, stderr).
pub fn run_ok<S: AsRef<OsStr>>(args: &[S]) -> (String, String) {
    let ran = run_ok_ran(args);
    (ran.stdout(), ran.stderr())
}

/// [`run_ok`], keeping the pid.
pub fn run_ok_ran<S: AsRef<OsStr>>(args: &[S]) -> Ran {
    let ran = run(args);
    assert!(
        ran.output.status.success(),
        "`{}` failed ({}):\n--- stderr ---\n{}\n--- stdout ---\n{}",
        show(args),
        ran.output.status,
        ran.stderr(),
        ran.stdout()
    );
    ran
}

/// `dir/summary.json`, parsed.
pub fn read_summary(dir: &Path) -> serde_json::Value {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let summary: serde_json::Value = serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("{} is not JSON: {e}\n{text}", path.display()));
    assert_numbers_are_shortest(&text, &path.display().to_string());
    assert_times_are_on_the_grid(&summary, &path.display().to_string());
    summary
}

/// Every number literal of a JSON (or CSV) text: outside strings and words, maximal runs of
/// `-+.0-9eE` that start with a digit or `-`.
pub fn number_literals(text: &str) -> Vec<&str> {
    let bytes = text.as_bytes();
    let (mut out, mut i, mut in_string) = (Vec::new(), 0, false);
    while i < bytes.len() {
        let b = bytes[i];
        if in_string {
            match b {
                b'\\' => i += 1,
                b'"' => in_string = false,
                _ => {}
            }
            i += 1;
        } else if b == b'"' {
            in_string = true;
            i += 1;
        } else if b.is_ascii_alphabetic() || b == b'_' {
            // A word (a CSV header such as `settles_below_1e-3`, `null`): no number in it.
            while i < bytes.len()
                && (bytes[i].is_ascii_alphanumeric() || b"_-.".contains(&bytes[i]))
            {
                i += 1;
            }
        } else if b.is_ascii_digit() || b == b'-' {
            let start = i;
            while i < bytes.len()
                && matches!(bytes[i], b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E')
            {
                i += 1;
            }
            out.push(&text[start..i]);
        } else {
            i += 1;
        }
    }
    out
}

/// Every float literal of `text` is the shortest decimal that reads back to its f64 (what
/// `ryu` writes), so no number carries digits beyond those its f64 needs.
pub fn assert_numbers_are_shortest(text: &str, what: &str) {
    for lit in number_literals(text) {
        if !lit.contains(['.', 'e', 'E']) {
            assert!(
                lit.parse::<i128>().is_ok(),
                "{what}: `{lit}` is not a number"
            );
            continue;
        }
        let v: f64 = lit
            .parse()
            .unwrap_or_else(|e| panic!("{what}: `{lit}` is not a number: {e}"));
        let shortest = ryu::Buffer::new().format(v).to_string();
        assert_eq!(
            lit, shortest,
            "{what}: `{lit}` is not the shortest form of its f64"
        );
    }
}

/// A summary's times (`t_end`, `t_completed`, the settling times, `failed_at.t`,
/// `interrupted_at.t`, `events[].t`) read as trajectory.csv's `t` of the same grid point:
/// `55.8`, never `55.800000000000004`.
pub fn assert_times_are_on_the_grid(summary: &serde_json::Value, what: &str) {
    let Some(h) = summary["h"].as_f64() else {
        return;
    };
    let mut times: Vec<(String, f64)> = Vec::new();
    for key in [
        "t_end",
        "t_completed",
        "settles_below_1e-3",
        "settles_below_1e-6",
    ] {
        if let Some(t) = summary[key].as_f64() {
            times.push((key.into(), t));
        }
    }
    for place in ["failed_at", "interrupted_at"] {
        if let Some(t) = summary[place]["t"].as_f64() {
            times.push((format!("{place}.t"), t));
        }
    }
    for (k, e) in summary["events"]
        .as_array()
        .into_iter()
        .flatten()
        .enumerate()
    {
        if let Some(t) = e["t"].as_f64() {
            times.push((format!("events[{k}].t"), t));
        }
    }
    for (key, t) in times {
        let half_steps = (2.0 * t / h).round() as u64;
        let grid = cosync_core::record::time_text(half_steps, h);
        let written = ryu::Buffer::new().format(t).to_string();
        let written = written.strip_suffix(".0").unwrap_or(&written);
        assert_eq!(
            written, grid,
            "{what}: {key} = {t} is not written as trajectory.csv writes t = {grid}"
        );
    }
}

/// A summary field that must be an unsigned integer.
pub fn summary_u64(summary: &serde_json::Value, key: &str) -> u64 {
    summary[key]
        .as_u64()
        .unwrap_or_else(|| panic!("summary.{key} is not an unsigned integer: {}", summary[key]))
}

/// A summary field that must be a number.
pub fn summary_f64(summary: &serde_json::Value, key: &str) -> f64 {
    summary[key]
        .as_f64()
        .unwrap_or_else(|| panic!("summary.{key} is not a number: {}", summary[key]))
}

/// `dir/trajectory.csv` as (header, rows). Every field must parse as an f64 and every row
/// must be as wide as the header.
pub fn read_csv(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let path = dir.join("trajectory.csv");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    assert!(
        text.ends_with('\n'),
        "{} does not end with a newline",
        path.display()
    );
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or_else(|| panic!("{} is empty", path.display()))
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .enumerate()
        .map(|(r, line)| {
            let row: Vec<f64> = line
                .split(',')
                .map(|field| {
                    field.parse::<f64>().unwrap_or_else(|e| {
                        panic!(
                            "{}:{}: {field:?} is not a number: {e}",
                            path.display(),
                            r + 2
                        )
                    })
                })
                .collect();
            assert_eq!(
                row.len(),
                header.len(),
                "{}:{}: {} fields, the header has {}",
                path.display(),
                r + 2,
                row.len(),
                header.len()
            );
            row
        })
        .collect();
    (header, rows)
}

/// Index of a column by name.
pub fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name:?} in the header {header:?}"))
}

/// Asserts two trajectory files are byte-identical, naming the first differing line.
pub fn assert_same_bytes(a: &Path, b: &Path) {
    let read =
        |p: &Path| std::fs::read(p).unwrap_or_else(|e| panic!("reading {}: {e}", p.display()));
    let (x, y) = (read(a), read(b));
    if x == y {
        return;
    }
    let (xs, ys) = (String::from_utf8_lossy(&x), String::from_utf8_lossy(&y));
    let (xl, yl): (Vec<&str>, Vec<&str>) = (xs.lines().collect(), ys.lines().collect());
    let first = (0..xl.len().max(yl.len()))
        .find(|&i| xl.get(i) != yl.get(i))
        .unwrap_or(xl.len().min(yl.len()));
    panic!(
        "{} and {} differ ({} vs {} bytes, {} vs {} lines); first difference at line {}:\n  {}\n  {}",
        a.display(),
        b.display(),
        x.len(),
        y.len(),
        xl.len(),
        yl.len(),
        first + 1,
        xl.get(first).unwrap_or(&"<end of file>"),
        yl.get(first).unwrap_or(&"<end of file>"),
    );
}

/// `CARGO_MANIFEST_DIR/topologies/<name>.toml`.
pub fn topology(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("topologies")
        .join(format!("{name}.toml"))
}

/// A path as a command-line argument (every path in these tests is UTF-8).
pub fn arg(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// The shared-memory root.
pub fn shm_root() -> PathBuf {
    PathBuf::from("/dev/shm")
}

/// This user's base directory of run directories, `/dev/shm/cosync-<uid>`.
pub fn shm_base() -> PathBuf {
    let uid = std::fs::metadata("/proc/self").expect("/proc/self").uid();
    shm_root().join(format!("cosync-{uid}"))
}

/// Every path below `dir`, depth first.
pub fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
        out.push(path.clone());
        if is_dir {
            walk(&path, out);
        }
    }
}

/// Every shared-memory entry whose name contains `run_id`: top-level `/dev/shm` entries and
/// anything (recursively) inside `/dev/shm/cosync-<uid>/`.
pub fn shm_entries_for(run_id: &str) -> Vec<PathBuf> {
    let named = |p: &Path| {
        p.file_name()
            .is_some_and(|n| n.to_string_lossy().contains(run_id))
    };
    let mut found: Vec<PathBuf> = std::fs::read_dir(shm_root())
        .map(|rd| {
            rd.flatten()
                .map(|e| e.path())
                .filter(|p| named(p))
                .collect()
        })
        .unwrap_or_default();
    let mut inside = Vec::new();
    walk(&shm_base(), &mut inside);
    found.extend(inside.into_iter().filter(|p| named(p)));
    found.sort();
    found.dedup();
    found
}

/// Names of the run directories in the base directory.
pub fn run_dirs() -> BTreeSet<String> {
    std::fs::read_dir(shm_base())
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

/// Names of the top-level `/dev/shm/cosync_*` files.
pub fn shm_files() -> BTreeSet<String> {
    std::fs::read_dir(shm_root())
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with("cosync_"))
                .collect()
        })
        .unwrap_or_default()
}

/// The pid in a run directory's `coordinator.pid`.
pub fn run_dir_pid(name: &str) -> Option<u32> {
    std::fs::read_to_string(shm_base().join(name).join("coordinator.pid"))
        .ok()
        .and_then(|s| s.trim().parse().ok())
}

/// Whether a process with this pid exists.
pub fn pid_exists(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

/// Whether this test binary started a coordinator with this pid.
pub fn spawned_here(pid: u32) -> bool {
    SPAWNED
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .contains(&pid)
}

/// Asserts that none of `pids` exists, waiting up to 2 s (they are reaped before the
/// coordinator exits; pids are recycled only rarely).
pub fn assert_pids_gone(pids: &[u32]) {
    let deadline = Instant::now() + Duration::from_secs(2);
    loop {
        let alive: Vec<u32> = pids.iter().copied().filter(|&p| pid_exists(p)).collect();
        if alive.is_empty() {
            return;
        }
        if Instant::now() >= deadline {
            let what: Vec<String> = alive
                .iter()
                .map(|p| {
                    let stat =
                        std::fs::read_to_string(format!("/proc/{p}/stat")).unwrap_or_default();
                    format!("{p}: {}", stat.trim())
                })
                .collect();
            panic!(
                "participant processes still exist after the coordinator exited:\n  {}",
                what.join("\n  ")
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The `pids` array of a multi-process summary.
pub fn summary_pids(summary: &serde_json::Value) -> Vec<u32> {
    summary["pids"]
        .as_array()
        .unwrap_or_else(|| panic!("summary.pids is not an array: {}", summary["pids"]))
        .iter()
        .map(|v| {
            v.as_u64()
                .and_then(|p| u32::try_from(p).ok())
                .unwrap_or_else(|| panic!("summary.pids holds {v}, not a pid"))
        })
        .collect()
}

/// The run directory in `base` whose `coordinator.pid` is `pid`.
pub fn run_dir_with_pid(base: &Path, pid: u32) -> Option<String> {
    std::fs::read_dir(base).ok()?.flatten().find_map(|e| {
        let name = e.file_name().to_string_lossy().into_owned();
        let owner = std::fs::read_to_string(e.path().join("coordinator.pid")).ok()?;
        (name.len() == 16 && owner.trim().parse::<u32>().ok()? == pid).then_some(name)
    })
}

/// Direct children of `parent` (pids, ascending), from /proc.
pub fn children_of(parent: u32) -> Vec<u32> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").expect("/proc").flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        let ppid = stat
            .rfind(')')
            .and_then(|i| stat[i + 1..].split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(parent) {
            found.push(pid);
        }
    }
    found.sort_unstable();
    found
}

/// The executables of the `custom-plant` crate.
pub struct Examples {
    pub custom_plant: PathBuf,
    pub vdp_plant: PathBuf,
    pub lag_edge: PathBuf,
    /// The built-in q = 2 Lur'e plant against the SDK (tests/mimo.rs).
    pub lure_q2_plant: PathBuf,
    /// examples/embed-example: a topology run through the runner's API (tests/embed.rs).
    pub embed_example: PathBuf,
}

/// Builds the example crate's binaries (once) and returns their paths, as cargo reports them.
pub fn examples() -> &'static Examples {
    static EXAMPLES: std::sync::OnceLock<Examples> = std::sync::OnceLock::new();
    EXAMPLES.get_or_init(|| {
        // The executables as `cargo test --workspace` builds them (examples/custom-plant has
        // an integration test, so they are among its artifacts): asking cargo for the same
        // build with this test binary's features finds them fresh, builds them if they are
        // not, and never resolves features differently — a plain `cargo build -p
        // custom-plant` would, and would rebuild the whole dependency tree for it.
        let features: Vec<&str> = [
            (cfg!(feature = "fmi"), "fmi"),
            (cfg!(feature = "multi-host"), "multi-host"),
            (cfg!(feature = "fault-injection"), "fault-injection"),
        ]
        .into_iter()
        .filter_map(|(on, name)| on.then_some(name))
        .collect();
        let mut args = vec![
            "test".to_string(),
            "--workspace".into(),
            "--no-run".into(),
            "--message-format=json-render-diagnostics".into(),
        ];
        if features.len() == 3 {
            args.push("--all-features".into());
        } else if !features.is_empty() {
            args.push(format!("--features={}", features.join(",")));
        }
        let out = Command::new(env!("CARGO"))
            .args(&args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdin(Stdio::null())
            .output()
            .expect("run cargo");
        assert!(
            out.status.success(),
            "cargo {} failed:\n{}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr)
        );
        let mut found = std::collections::BTreeMap::new();
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            let Ok(msg) = serde_json::from_str::<serde_json::Value>(line) else {
                continue;
            };
            let is_bin = msg["target"]["kind"] == serde_json::json!(["bin"])
                && msg["profile"]["test"] == serde_json::json!(false);
            if let (true, Some(name), Some(exe)) = (
                is_bin,
                msg["target"]["name"].as_str(),
                msg["executable"].as_str(),
            ) {
                found.insert(name.to_string(), PathBuf::from(exe));
            }
        }
        let get = |name: &str| {
            found
                .get(name)
                .cloned()
                .unwrap_or_else(|| panic!("cargo built no executable {name}: {found:?}"))
        };
        Examples {
            custom_plant: get("custom-plant"),
            vdp_plant: get("vdp-plant"),
            lag_edge: get("lag-edge"),
            lure_q2_plant: get("lure-q2-plant"),
            embed_example: get("embed-example"),
        }
    })
}
