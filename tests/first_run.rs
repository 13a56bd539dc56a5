//! The first hour of a new user (issue #10): the coordinator runs on its own, with no agent
//! executable beside it (what `cargo run --bin coordinator` builds on a fresh clone, and a
//! coordinator copied anywhere), and gives the same numbers as with the separate agents; a
//! missing agent executable is named with its field, where it was looked for and the fix; a
//! panicking agent is reported with its panic message. `.ci/run` runs the README's quick start
//! itself on the clean checkout.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::util::{arg, assert_same_bytes, coordinator, read_summary, run_ok, topology};

const AGENTS: [&str; 3] = ["plant-agent", "exosystem-agent", "edge-agent"];

/// A directory holding the coordinator executable alone (a hard link where the filesystem
/// allows, else a copy): no `plant-agent`, `exosystem-agent`, `edge-agent` beside it.
struct Lone {
    dir: tempfile::TempDir,
    exe: PathBuf,
}

impl Lone {
    fn new() -> Self {
        let dir = tempfile::Builder::new()
            .prefix("cosync-lone-")
            .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
            .expect("a temporary directory");
        let exe = dir.path().join("coordinator");
        let source = env!("CARGO_BIN_EXE_coordinator");
        if std::fs::hard_link(source, &exe).is_err() {
            std::fs::copy(source, &exe)
                .unwrap_or_else(|e| panic!("copying {source} to {}: {e}", exe.display()));
        }
        for a in AGENTS {
            assert!(
                !dir.path().join(a).exists(),
                "{a} beside the lone coordinator"
            );
        }
        Self { dir, exe }
    }

    /// The lone coordinator, run from its own directory, with nothing that redirects it.
    fn command(&self) -> Command {
        let mut cmd = Command::new(&self.exe);
        cmd.current_dir(self.dir.path())
            .env_remove("COSYNC_BIN_DIR")
            .env_remove("COSYNC_SHM_DIR")
            .env_remove("COSYNC_LOG")
            .env_remove("COSYNC_FAULT")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        cmd
    }

    fn run(&self, args: &[&str]) -> Output {
        self.command()
            .args(args)
            .output()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", self.exe.display()))
    }
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn assert_ok(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed ({}):\n--- stderr ---\n{}\n--- stdout ---\n{}",
        out.status,
        text(&out.stderr),
        text(&out.stdout)
    );
}

/// The README's quick start, as the coordinator alone runs it: the embedded default from the
/// current directory, its summary line, its results in `results/fig2-left` there; and the
/// same bytes as the run with the separate agent executables.
#[test]
fn coordinator_alone_runs_the_default_and_matches_the_run_with_separate_agents() {
    let lone = Lone::new();
    let out = lone.run(&["run", "--steps", "300"]);
    assert_ok(&out, "the lone coordinator's `run --steps 300`");
    let stdout = text(&out.stdout);
    assert!(
        stdout.starts_with("fig2-left (multi-process): 300 steps, h = 0.01, λ2 = 0.398860"),
        "{stdout}"
    );
    assert!(
        stdout.trim_end().ends_with("results in results/fig2-left"),
        "{stdout}"
    );
    let alone = lone.dir.path().join("results/fig2-left");
    let summary = read_summary(&alone);
    assert_eq!(summary["status"], "completed", "{summary:#}");
    assert_eq!(summary["processes"], 8, "{summary:#}");
    // Where the setup went: four phases that add up to `setup_s`.
    let phases = &summary["setup_phases"];
    let sum: f64 = ["spawn_s", "hello_s", "connect_s", "prime_s"]
        .iter()
        .map(|k| {
            phases[k]
                .as_f64()
                .unwrap_or_else(|| panic!("{k}: {summary:#}"))
        })
        .sum();
    let setup = summary["setup_s"].as_f64().unwrap();
    assert!((sum - setup).abs() < 1e-6, "{phases} vs setup_s {setup}");

    let with = tempfile::tempdir().unwrap();
    run_ok(&["run", "--steps", "300", "-q", "--out", arg(with.path())]);
    assert_same_bytes(
        &alone.join("trajectory.csv"),
        &with.path().join("trajectory.csv"),
    );
    assert_same_bytes(
        &alone.join("lyapunov.csv"),
        &with.path().join("lyapunov.csv"),
    );
}

/// Edge elements too (Theorem 2 controllers on every edge: `edge-agent`).
#[test]
fn coordinator_alone_runs_edge_controllers_and_matches_the_run_with_separate_agents() {
    let lone = Lone::new();
    let topo = topology("fig2-right");
    let alone = lone.dir.path().join("out");
    let out = lone.run(&[
        "run",
        arg(&topo),
        "--steps",
        "200",
        "-q",
        "--out",
        arg(&alone),
    ]);
    assert_ok(&out, "the lone coordinator's `run fig2-right.toml`");
    assert!(out.stdout.is_empty(), "-q printed {:?}", text(&out.stdout));
    let summary = read_summary(&alone);
    assert_eq!(
        summary["processes"], 13,
        "4 plants, 4 exosystems, 5 edge controllers"
    );

    let with = tempfile::tempdir().unwrap();
    let topo_arg = arg(&topo);
    let with_arg = arg(with.path());
    run_ok(&["run", topo_arg, "--steps", "200", "-q", "--out", with_arg]);
    assert_same_bytes(
        &alone.join("trajectory.csv"),
        &with.path().join("trajectory.csv"),
    );
}

/// Fields of `/proc/<pid>/stat` after the command: (state, ppid).
fn stat(pid: u32) -> Option<(String, u32)> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &text[text.rfind(')')? + 1..];
    let mut fields = rest.split_whitespace();
    Some((fields.next()?.to_string(), fields.next()?.parse().ok()?))
}

fn children_of(parent: u32) -> Vec<u32> {
    let mut found: Vec<u32> = std::fs::read_dir("/proc")
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
                .filter(|&pid| stat(pid).is_some_and(|(_, ppid)| ppid == parent))
                .collect()
        })
        .unwrap_or_default();
    found.sort_unstable();
    found
}

fn running(pid: u32) -> bool {
    stat(pid).is_some_and(|(state, _)| state != "Z" && state != "X")
}

/// The coordinator started as a built-in agent looks like the separate executable to `ps`
/// (argv[0] and process name `plant-agent` …), is pinned to one CPU like it, and dies with
/// the coordinator like it (PDEATHSIG): a SIGKILLed lone coordinator leaves nothing running.
#[test]
fn built_in_agents_of_the_lone_coordinator_look_pin_and_die_like_the_separate_ones() {
    let lone = Lone::new();
    let shm = tempfile::tempdir_in("/dev/shm").unwrap();
    let out = lone.dir.path().join("out");
    let mut child = lone
        .command()
        .env("COSYNC_SHM_DIR", shm.path())
        .env_remove("COSYNC_NO_PIN")
        .args(["run", "--steps", "2000000", "--record-every", "100", "-q"])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start the lone coordinator");
    let pid = child.id();
    // Started and past setup once records arrive.
    let csv = out.join("trajectory.csv");
    let deadline = Instant::now() + Duration::from_secs(60);
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < 3 {
        if Instant::now() >= deadline || child.try_wait().ok().flatten().is_some() {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the lone coordinator recorded nothing within 60 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let kids = children_of(pid);
    let mut names: Vec<(String, String)> = kids
        .iter()
        .map(|k| {
            let cmdline = std::fs::read(format!("/proc/{k}/cmdline")).unwrap_or_default();
            let argv0 = text(cmdline.split(|&b| b == 0).next().unwrap_or_default());
            let comm = std::fs::read_to_string(format!("/proc/{k}/comm")).unwrap_or_default();
            (argv0, comm.trim_end().to_string())
        })
        .collect();
    let exes: Vec<PathBuf> = kids
        .iter()
        .filter_map(|k| std::fs::read_link(format!("/proc/{k}/exe")).ok())
        .collect();
    let cpus_allowed = |p: &str| -> String {
        std::fs::read_to_string(format!("/proc/{p}/status"))
            .unwrap_or_default()
            .lines()
            .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
            .unwrap_or_default()
            .trim()
            .to_string()
    };
    let pinned: Vec<String> = kids.iter().map(|k| cpus_allowed(&k.to_string())).collect();
    let mine = cpus_allowed("self");

    // Kill the coordinator outright: its participants must follow.
    let _ = child.kill();
    let _ = child.wait();
    let deadline = Instant::now() + Duration::from_secs(10);
    while kids.iter().any(|&k| running(k)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    let left: Vec<u32> = kids.iter().copied().filter(|&k| running(k)).collect();
    // The next run removes what the killed one left in its shared-memory base.
    let next = lone
        .command()
        .env("COSYNC_SHM_DIR", shm.path())
        .args([
            "run",
            "--steps",
            "10",
            "-q",
            "--out",
            arg(&out.join("next")),
        ])
        .output()
        .expect("start the lone coordinator again");

    names.sort();
    let mut want: Vec<(String, String)> = [("plant-agent", 4), ("exosystem-agent", 4)]
        .iter()
        .flat_map(|&(n, k)| std::iter::repeat_n((n.to_string(), n.to_string()), k))
        .collect();
    want.sort();
    assert_eq!(names, want, "(argv[0], comm) of the participants");
    let lone_exe = lone.exe.canonicalize().unwrap();
    assert_eq!(exes.len(), 8, "{exes:?}");
    for e in &exes {
        assert_eq!(e, &lone_exe, "a participant is not the coordinator itself");
    }
    let several = mine.contains(',') || mine.contains('-');
    for p in &pinned {
        if several {
            assert!(
                !p.contains(',') && !p.contains('-') && !p.is_empty(),
                "a participant is not pinned to one CPU: {p} (allowed here: {mine})"
            );
        } else {
            assert_eq!(p, &mine, "one allowed CPU: nothing to pin");
        }
    }
    assert!(
        left.is_empty(),
        "still running after SIGKILL of the coordinator: {left:?}"
    );
    assert_ok(&next, "the next lone run");
    let base: Vec<PathBuf> = std::fs::read_dir(shm.path())
        .map(|rd| rd.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    let mut files = Vec::new();
    for b in &base {
        crate::util::walk(b, &mut files);
    }
    assert!(
        files.is_empty(),
        "left in {}: {files:?}",
        shm.path().display()
    );
}

/// A two-node network whose node 1 is the custom plant `command`, written into `dir`.
fn custom_topology(dir: &Path, command: &str) -> PathBuf {
    let topo = dir.join("custom.toml");
    std::fs::write(
        &topo,
        format!(
            "[simulation]\nh = 0.01\nt_end = 1.0\n\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n\n\
[[node]]\nid = 1\nplant = {{ model = \"custom\", command = \"{command}\" }}\n\n\
[[node]]\nid = 2\nplant = {{ model = \"van-der-pol\", x0 = [1.0, 0.0] }}\n"
        ),
    )
    .unwrap();
    topo
}

/// A bare command name that is nowhere: refused as bad input, naming the dotted field, every
/// place looked in, and the fixing commands; a bare name beside the coordinator is found.
#[test]
fn a_missing_agent_executable_says_where_it_looked_and_how_to_fix_it() {
    let lone = Lone::new();
    let topo = custom_topology(lone.dir.path(), "cosync-test-no-such-agent");
    let path_dir = tempfile::tempdir().unwrap();
    let out = lone
        .command()
        .env("PATH", path_dir.path())
        .args(["run", arg(&topo), "-q"])
        .output()
        .unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    let dir = lone.dir.path().display().to_string();
    for part in [
        format!("{}:11:39: node[1].plant.command: ", topo.display()),
        "`cosync-test-no-such-agent` was not found".to_string(),
        "COSYNC_BIN_DIR (not set)".to_string(),
        format!("beside the coordinator ({dir})"),
        format!("on PATH ({})", path_dir.path().display()),
        "`cargo install --path <its crate>`".to_string(),
        "set COSYNC_BIN_DIR".to_string(),
    ] {
        assert!(stderr.contains(&part), "no {part:?} in:\n{stderr}");
    }
    assert!(
        !lone.dir.path().join("results").exists(),
        "bad input wrote results"
    );

    // The coordinator of a cargo target directory names the cargo command that builds it.
    let (code, stderr) = {
        let o = coordinator()
            .args(["run", arg(&topo), "-q"])
            .output()
            .unwrap();
        (o.status.code(), text(&o.stderr))
    };
    assert_eq!(code, Some(2), "{stderr}");
    let profile = Path::new(env!("CARGO_BIN_EXE_coordinator"))
        .parent()
        .and_then(Path::file_name)
        .and_then(|n| n.to_str())
        .unwrap_or_default()
        .to_string();
    let fix = match profile.as_str() {
        "debug" => "`cargo build --workspace --bin cosync-test-no-such-agent`",
        "release" => "`cargo build --release --workspace --bin cosync-test-no-such-agent`",
        // Another profile directory: no cargo command is guessed.
        _ => "`cargo install --path <its crate>`",
    };
    assert!(stderr.contains(fix), "no {fix:?} in:\n{stderr}");

    // Put beside the coordinator, the same bare name is found (and runs, failing at start as
    // this script does: the point is that it was started).
    let script = lone.dir.path().join("cosync-test-no-such-agent");
    std::fs::write(&script, "#!/bin/sh\necho 'I was started' >&2\nexit 3\n").unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = lone
        .command()
        .args([
            "run",
            arg(&topo),
            "-q",
            "--out",
            arg(&lone.dir.path().join("o")),
        ])
        .output()
        .unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("I was started"), "{stderr}");
}

/// A participant that panics: the coordinator quotes the panic (the `panicked at` line and
/// its message), not the end of the backtrace that follows it in the agent's stderr. Both
/// with the separate `plant-agent` and with the lone coordinator as the agent.
#[test]
fn a_panicking_agent_is_reported_with_its_panic_message() {
    let lone = Lone::new();
    for (who, mut cmd) in [("separate agents", coordinator()), ("lone", lone.command())] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let ran = cmd
            .env("COSYNC_FAULT", "node2:panic@3")
            .env("RUST_BACKTRACE", "1")
            .args(["run", "--steps", "50", "-q", "--out", arg(&out)])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let stderr = text(&ran.stderr);
        assert_eq!(ran.status.code(), Some(1), "{who}: {stderr}");
        let log = std::fs::read_to_string(out.join("logs/node2.stderr")).unwrap_or_default();
        // The premise: the agent's stderr ends with a backtrace, not with the message.
        assert!(
            log.contains("stack backtrace:"),
            "{who}: node2.stderr:\n{log}"
        );
        let message = "COSYNC_FAULT: deliberate panic at step 3, stage 1";
        assert!(
            !log.lines().rev().take(8).any(|l| l.contains(message)),
            "{who}: the message is in the last lines of the log anyway:\n{log}"
        );
        for part in [
            "node2 (plant at node 2, pid ",
            "it panicked (",
            " panicked at shared/runtime/src/fault.rs:",
            message,
        ] {
            assert!(stderr.contains(part), "{who}: no {part:?} in:\n{stderr}");
        }
        assert!(
            !stderr.contains("stack backtrace") && !stderr.contains("rust_begin_unwind"),
            "{who}: the backtrace is quoted:\n{stderr}"
        );
        let summary = read_summary(&out);
        assert_eq!(summary["failed_participant"], "node2", "{who}: {summary:#}");
        let error = summary["error"].as_str().unwrap_or_default();
        assert!(error.contains(message), "{who}: {summary:#}");
    }
}

/// The separate agents cargo builds answer `--build-id` with the coordinator's own id, so the
/// coordinator uses them (a stale one would be skipped: runner/src/find.rs unit tests).
#[test]
fn separate_agents_and_the_coordinator_share_one_build_id() {
    let own = Command::new(env!("CARGO_BIN_EXE_coordinator"))
        .args(["__agent", "plant", "--build-id"])
        .stdin(Stdio::null())
        .output()
        .expect("run the coordinator");
    assert_ok(&own, "coordinator __agent plant --build-id");
    let id = text(&own.stdout).trim().to_string();
    assert!(
        id.len() == 16 && id.bytes().all(|b| b.is_ascii_hexdigit()),
        "{id:?}"
    );
    for (agent, exe) in [
        ("plant-agent", env!("CARGO_BIN_EXE_plant-agent")),
        ("exosystem-agent", env!("CARGO_BIN_EXE_exosystem-agent")),
        ("edge-agent", env!("CARGO_BIN_EXE_edge-agent")),
    ] {
        let out = Command::new(exe)
            .arg("--build-id")
            .stdin(Stdio::null())
            .output()
            .unwrap_or_else(|e| panic!("run {agent}: {e}"));
        assert_ok(&out, &format!("{agent} --build-id"));
        assert_eq!(text(&out.stdout).trim(), id, "{agent}");
    }
}

/// A stale `plant-agent` beside the coordinator (one that answers another build id) is not
/// run: the coordinator warns and runs the plants itself, with the same numbers.
#[test]
fn a_stale_agent_beside_the_coordinator_is_not_run() {
    let lone = Lone::new();
    let stale = lone.dir.path().join("plant-agent");
    std::fs::write(&stale, "#!/bin/sh\necho 0000000000000000\nexit 0\n").unwrap();
    std::fs::set_permissions(&stale, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = lone.run(&["run", "--steps", "200"]);
    assert_ok(&out, "the coordinator with a stale plant-agent beside it");
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("ignoring") && stderr.contains("plant-agent: built from other sources"),
        "{stderr}"
    );
    let with = tempfile::tempdir().unwrap();
    run_ok(&["run", "--steps", "200", "-q", "--out", arg(with.path())]);
    assert_same_bytes(
        &lone.dir.path().join("results/fig2-left/trajectory.csv"),
        &with.path().join("trajectory.csv"),
    );
}
