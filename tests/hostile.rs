//! Hostile inputs and faults: files that lie about their sizes, nest without end, are FIFOs
//! or devices, agents that cannot be started or leave processes behind, event files of ten
//! thousand events. Every case runs the coordinator under a 2 GiB address-space limit
//! (`ulimit -v`, as the audit did) and must end with exit code 1 or 2 and a message within
//! [`LIMIT`] — never a panic (101), an abort (134), a crash (139) or a wait without end.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::util::{arg, read_summary, topology};

/// How long a refused case may take.
const LIMIT: Duration = Duration::from_secs(5);
/// The address-space limit every case runs under, in KiB (2 GiB).
const ADDRESS_SPACE_KIB: u64 = 2 * 1024 * 1024;

/// One run of the coordinator under the address-space limit: exit code, stdout, stderr and
/// how long it took. `None` as the code means it was killed by a signal.
struct Limited {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    took: Duration,
}

fn limited(args: &[&str], env: &[(&str, &str)]) -> Limited {
    let mut cmd = std::process::Command::new("sh");
    cmd.arg("-c")
        .arg(format!(
            "ulimit -v {ADDRESS_SPACE_KIB} && exec \"$0\" \"$@\""
        ))
        .arg(env!("CARGO_BIN_EXE_coordinator"))
        .args(args)
        .env_remove("COSYNC_BIN_DIR")
        .env_remove("COSYNC_SHM_DIR")
        .env_remove("COSYNC_LOG")
        .stdin(std::process::Stdio::null());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let started = Instant::now();
    let out = cmd.output().expect("running the coordinator under sh");
    Limited {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        took: started.elapsed(),
    }
}

/// Asserts that `args` end with one of `codes` within `within`, printing `message` (on stdout
/// or stderr) and no panic.
fn refused_within(
    args: &[&str],
    env: &[(&str, &str)],
    codes: &[i32],
    message: &str,
    within: Duration,
) -> Limited {
    let r = limited(args, env);
    let all = format!("{}{}", r.stdout, r.stderr);
    assert!(
        r.code.is_some_and(|c| codes.contains(&c)),
        "`coordinator {}` ended with {:?}, expected one of {codes:?}:\n{all}",
        args.join(" "),
        r.code
    );
    assert!(
        all.contains(message),
        "`coordinator {}`: expected `{message}` in:\n{all}",
        args.join(" ")
    );
    assert!(!all.contains("panicked"), "a panic:\n{all}");
    assert!(
        r.took < within,
        "`coordinator {}` took {:?}, more than {within:?}",
        args.join(" "),
        r.took
    );
    r
}

fn refused(args: &[&str], codes: &[i32], message: &str) -> Limited {
    refused_within(args, &[], codes, message, LIMIT)
}

/// fig2-left with `line` added to node 3's table.
fn fig2_left_node3(dir: &Path, name: &str, line: &str) -> PathBuf {
    let text = std::fs::read_to_string(topology("fig2-left")).unwrap();
    let text = text.replace("[[node]]\nid = 3\n", &format!("[[node]]\nid = 3\n{line}\n"));
    assert!(text.contains(line), "node 3 not found in fig2-left");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn fifo(dir: &Path) -> PathBuf {
    let path = dir.join("fifo");
    rustix::fs::mknodat(
        rustix::fs::CWD,
        &path,
        rustix::fs::FileType::Fifo,
        rustix::fs::Mode::from_raw_mode(0o600),
        0,
    )
    .unwrap();
    path
}

#[test]
fn an_agent_that_cannot_be_started_is_named_with_the_os_error_and_the_summary_says_failed() {
    let tmp = tempfile::tempdir().unwrap();
    let big = format!("\"{}\"", "x".repeat(1000));
    let args = vec![big; 4200].join(", ");
    let cases = [
        (
            "working-dir",
            "plant = { model = \"custom\", command = \"/bin/cat\", working_dir = \"/nonexistent/dir\" }".to_string(),
            "node3: cannot start /bin/cat in working_dir /nonexistent/dir: No such file or directory",
        ),
        (
            "e2big",
            format!("plant = {{ model = \"custom\", command = \"/bin/cat\", args = [{args}] }}"),
            "node3: cannot start /bin/cat: Argument list too long",
        ),
    ];
    for (name, line, message) in cases {
        let topo = fig2_left_node3(tmp.path(), name, &line);
        let out = tmp.path().join(name);
        refused(
            &["run", "-q", arg(&topo), "--out", arg(&out)],
            &[1, 2],
            message,
        );
        let summary = read_summary(&out);
        assert_eq!(summary["status"], "failed", "{name}: {summary}");
        assert_eq!(summary["failed_participant"], "node3", "{name}: {summary}");
        assert_eq!(summary["failed_at"]["phase"], "start", "{name}: {summary}");
    }
}

/// A checkpoint with a valid checksum whose payload is `payload`.
fn checkpoint_bytes(payload: &[u8]) -> Vec<u8> {
    use cosync_core::checkpoint::{MAGIC, VERSION, fnv1a};
    let mut out = MAGIC.to_vec();
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    let sum = fnv1a(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

#[test]
fn checkpoints_that_lie_about_lengths_and_resumes_from_fifos_or_devices_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let fig2 = topology("fig2-left");
    for claimed in [1u64 << 40, 1 << 63] {
        let mut payload = 7u64.to_le_bytes().to_vec();
        payload.extend_from_slice(&claimed.to_le_bytes());
        payload.extend_from_slice(b"fig2-left");
        let file = tmp.path().join(format!("lies-{claimed}.ckpt"));
        std::fs::write(&file, checkpoint_bytes(&payload)).unwrap();
        refused(
            &[
                "run",
                "-q",
                arg(&fig2),
                "--resume",
                arg(&file),
                "--out",
                arg(&out),
            ],
            &[2],
            "--resume",
        );
    }
    let pipe = fifo(tmp.path());
    for (file, what) in [
        (pipe.as_path(), "a FIFO (named pipe), not a regular file"),
        (
            Path::new("/dev/zero"),
            "a character device, not a regular file",
        ),
    ] {
        for mode in [&[][..], &["--in-process"][..]] {
            let mut args = vec!["run", "-q", arg(&fig2), "--resume", arg(file), "--out"];
            args.push(arg(&out));
            args.extend_from_slice(mode);
            refused(&args, &[2], what);
        }
    }
}

#[test]
fn a_sweep_of_a_billion_cases_is_refused_before_it_allocates() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sweep");
    let fig2 = topology("fig2-left");
    refused(
        &[
            "sweep",
            arg(&fig2),
            "--set",
            "simulation.seed=1..1000000000:1000000000",
            "--out",
            arg(&out),
        ],
        &[2],
        "a sweep runs at most 100000 cases",
    );
    refused(
        &[
            "sweep",
            arg(&fig2),
            "--set",
            "simulation.h=0.001..0.01:1000",
            "--set",
            "node_defaults.controller.gamma=1..2:1000",
            "--out",
            arg(&out),
        ],
        &[2],
        "1000000 cases",
    );
}

/// fig2-left with `count` events after its own, one per step from t = 0.01; `event(k)` is
/// the body of the k-th.
fn many_events(dir: &Path, name: &str, count: usize, event: impl Fn(usize) -> String) -> PathBuf {
    let mut text = std::fs::read_to_string(topology("fig2-left"))
        .unwrap()
        .replace("t_end = 100.0", &format!("t_end = {}", count / 100 + 1));
    for k in 1..=count {
        text.push_str(&format!(
            "\n[[event]]\nt = {}.{:02}\n{}\n",
            k / 100,
            k % 100,
            event(k)
        ));
    }
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Ten thousand `set` and ten thousand `set-state` events: `check` and `run --in-process`
/// finish under the address-space limit. Planning used to grow cubically with `set` events
/// (1,000 took more than 120 s) and by 42 KB per `set-state` event; the bound here is loose
/// for a debug build on a busy machine and still far below what either did.
#[test]
fn ten_thousand_events_check_and_run_in_linear_time_and_memory() {
    let tmp = tempfile::tempdir().unwrap();
    let sets = many_events(tmp.path(), "sets", 10_000, |k| {
        format!(
            "action = \"set\"\nkey = \"node_defaults.controller.gamma\"\nvalue = {}",
            3 + k % 2
        )
    });
    let kicks = many_events(tmp.path(), "kicks", 10_000, |_| {
        "action = \"set-state\"\nparticipant = \"node2\"\nstate = \"x1\"\nadd = 0.001".into()
    });
    for topo in [&sets, &kicks] {
        let out = tmp.path().join("out");
        for args in [
            vec!["check", arg(topo)],
            vec!["run", "-q", "--in-process", arg(topo), "--out", arg(&out)],
        ] {
            let r = limited(&args, &[]);
            if args[0] == "check" && topo == &sets {
                assert!(
                    r.stdout.contains("interval 10001 (t in [100, 101) s)"),
                    "{}",
                    r.stdout
                );
            }
            assert_eq!(
                r.code,
                Some(0),
                "`coordinator {}`:\n{}{}",
                args.join(" "),
                r.stdout,
                r.stderr
            );
            assert!(
                r.took < Duration::from_secs(60),
                "`coordinator {}` took {:?}",
                args.join(" "),
                r.took
            );
        }
    }
}

#[test]
fn a_squatted_shared_memory_directory_names_the_way_out() {
    let tmp = tempfile::tempdir().unwrap();
    let uid = rustix::process::getuid().as_raw();
    // Another user's directory cannot be made here without root; a file in its place is
    // refused by the same check (not a directory owned by this uid).
    std::fs::write(tmp.path().join(format!("cosync-{uid}")), "squatted").unwrap();
    let out = tmp.path().join("out");
    let fig2 = topology("fig2-left");
    refused_within(
        &["run", "-q", arg(&fig2), "--steps", "10", "--out", arg(&out)],
        &[("COSYNC_SHM_DIR", arg(tmp.path()))],
        &[1, 2],
        "set COSYNC_SHM_DIR to a tmpfs directory of your own",
        LIMIT,
    );
}

#[test]
fn results_are_not_written_into_the_shared_memory_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let uid = rustix::process::getuid().as_raw();
    let fig2 = topology("fig2-left");
    for out in [
        format!("/dev/shm/cosync-{uid}"),
        format!("/dev/shm/cosync-{uid}/results"),
    ] {
        refused(
            &["run", "-q", "--in-process", arg(&fig2), "--out", &out],
            &[2],
            "the shared-memory directory of cosync runs",
        );
    }
    // And through COSYNC_SHM_DIR.
    let out = tmp.path().join(format!("cosync-{uid}"));
    refused_within(
        &["run", "-q", "--in-process", arg(&fig2), "--out", arg(&out)],
        &[("COSYNC_SHM_DIR", arg(tmp.path()))],
        &[2],
        "the shared-memory directory of cosync runs",
        LIMIT,
    );
}

#[test]
fn smaller_points_whole_tables_and_bidi_names() {
    let tmp = tempfile::tempdir().unwrap();
    let fig2 = topology("fig2-left");
    let out = tmp.path().join("out");
    refused(
        &[
            "run",
            "-q",
            arg(&fig2),
            "--set",
            "simulation=1",
            "--out",
            arg(&out),
        ],
        &[2],
        "--set simulation=1: `simulation` is a whole table written with a `[header]` in the file; expected a key inside it, e.g. `simulation.h`",
    );
    // A name with U+202E (right-to-left override) is printed escaped, not raw.
    let text = std::fs::read_to_string(&fig2)
        .unwrap()
        .replace("name = \"fig2-left\"", "name = \"fig2\u{202e}tfel\"");
    let topo = tmp.path().join("bidi.toml");
    std::fs::write(&topo, text).unwrap();
    let r = limited(&["check", arg(&topo)], &[]);
    let all = format!("{}{}", r.stdout, r.stderr);
    assert!(all.contains("fig2\\u{202e}tfel"), "{all}");
    assert!(!all.contains('\u{202e}'), "printed raw:\n{all}");
}

/// A dead run's directory left by a host daemon is named as the host daemon's when the next
/// run removes it.
#[test]
fn a_dead_host_daemon_run_is_named_as_one() {
    let tmp = tempfile::tempdir().unwrap();
    let uid = rustix::process::getuid().as_raw();
    let dead = tmp.path().join(format!("cosync-{uid}/00000000000000ab"));
    std::fs::create_dir_all(&dead).unwrap();
    // A pid that cannot be alive: above the kernel's maximum.
    std::fs::write(dead.join("coordinator.pid"), "4194305\n").unwrap();
    std::fs::write(dead.join("coordinator.kind"), "host daemon\n").unwrap();
    let out = tmp.path().join("out");
    let fig2 = topology("fig2-left");
    let r = limited(
        &["run", arg(&fig2), "--steps", "10", "--out", arg(&out)],
        &[("COSYNC_SHM_DIR", arg(tmp.path()))],
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("removed the shared-memory files of dead run 00000000000000ab (host daemon pid 4194305 is gone)"),
        "{}",
        r.stderr
    );
    assert!(!dead.exists());
}

/// A built-in agent wrapped so that it first starts `setsid sleep` (a new session, out of
/// the agent's process group): the run kills the sleep at its end.
#[test]
fn an_agents_setsid_grandchild_does_not_outlive_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let bin = tmp.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    let real = Path::new(env!("CARGO_BIN_EXE_plant-agent"));
    let pids = tmp.path().join("pids");
    let wrapper = format!(
        "#!/bin/sh\nif [ \"$1\" != \"--build-id\" ]; then setsid sleep 300 </dev/null >/dev/null 2>&1 & echo $! >> {}; fi\nexec {} \"$@\"\n",
        pids.display(),
        real.display()
    );
    let script = bin.join("plant-agent");
    std::fs::write(&script, wrapper).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    for other in ["exosystem-agent", "edge-agent"] {
        let exe = real.with_file_name(other);
        std::os::unix::fs::symlink(&exe, bin.join(other)).unwrap();
    }
    let out = tmp.path().join("out");
    let fig2 = topology("fig2-left");
    let r = limited(
        &["run", "-q", arg(&fig2), "--steps", "50", "--out", arg(&out)],
        &[("COSYNC_BIN_DIR", arg(&bin))],
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let started: Vec<u32> = std::fs::read_to_string(&pids)
        .expect("the wrapper ran (build id accepted)")
        .lines()
        .filter_map(|l| l.trim().parse().ok())
        .collect();
    assert_eq!(started.len(), 4, "one sleep per plant: {started:?}");
    for pid in started {
        let alive = std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .ok()
            .and_then(|s| Some(s[s.rfind(')')? + 2..].chars().next()? != 'Z'))
            .unwrap_or(false);
        if alive {
            let _ = rustix::process::kill_process(
                rustix::process::Pid::from_raw(pid as i32).unwrap(),
                rustix::process::Signal::KILL,
            );
        }
        assert!(
            !alive,
            "the agent's setsid grandchild {pid} outlived the run"
        );
    }
}

/// Key files that cannot be one are refused before anything starts (exit 2), not by the
/// relay after the handshake's wait: readable by others, too short, a device, a FIFO.
#[cfg(feature = "multi-host")]
#[test]
fn bad_key_files_are_refused_before_the_run() {
    use std::os::unix::fs::PermissionsExt;
    let tmp = tempfile::tempdir().unwrap();
    let open = tmp.path().join("open.key");
    std::fs::write(&open, "00".repeat(32)).unwrap();
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o644)).unwrap();
    let short = tmp.path().join("short.key");
    std::fs::write(&short, "abcd").unwrap();
    std::fs::set_permissions(&short, std::fs::Permissions::from_mode(0o600)).unwrap();
    let pipe = fifo(tmp.path());
    let fig2 = std::fs::read_to_string(topology("fig2-left"))
        .unwrap()
        .replace("[[node]]\nid = 4\n", "[[node]]\nid = 4\nhost = \"b\"\n");
    for (key, message) in [
        (open.as_path(), "is readable by others (mode 644)"),
        (short.as_path(), "is not 64 hex digits"),
        (
            Path::new("/dev/zero"),
            "a character device, not a regular file",
        ),
        (pipe.as_path(), "a FIFO (named pipe), not a regular file"),
    ] {
        let topo = tmp.path().join("split.toml");
        std::fs::write(
            &topo,
            format!(
                "{fig2}\n[hosts]\nb = {{ connect = \"tcp/127.0.0.1:9\", key_file = \"{}\" }}\n",
                key.display()
            ),
        )
        .unwrap();
        let out = tmp.path().join("out");
        refused(
            &["run", "-q", arg(&topo), "--out", arg(&out)],
            &[2],
            message,
        );
    }
}

#[cfg(feature = "fmi")]
mod fmus {
    use super::*;

    fn fmu(name: &str) -> PathBuf {
        crate::fmu::fmus().join(name)
    }

    /// A one-node topology whose plant is the FMU at `path`.
    fn one_node(dir: &Path, name: &str, path: &Path) -> PathBuf {
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(
            &file,
            format!(
                "[simulation]\nh = 0.01\nt_end = 1.0\n[graph]\nnodes = 1\nedges = []\n[[node]]\nid = 1\nplant = {{ model = \"fmu\", path = \"{}\", input = \"u\", output = \"y\" }}\n",
                path.display()
            ),
        )
        .unwrap();
        file
    }

    /// `check-fmu`, `check` (unless `unpacked_only`: `check` reads the description, not the
    /// other members), `run` and `run --in-process` on the FMU at `path`.
    fn every_command(dir: &Path, path: &Path, codes: &[i32], message: &str) {
        commands(dir, path, codes, message, false);
    }

    fn commands(dir: &Path, path: &Path, codes: &[i32], message: &str, unpacked_only: bool) {
        let topo = one_node(dir, "one", path);
        let out = dir.join("out");
        let bin = Path::new(env!("CARGO_BIN_EXE_fmu-agent")).parent().unwrap();
        let env = [("COSYNC_BIN_DIR", arg(bin))];
        refused_within(&["check-fmu", arg(path)], &env, codes, message, LIMIT);
        if !unpacked_only {
            refused_within(&["check", arg(&topo)], &env, &[2], message, LIMIT);
        }
        for mode in [&[][..], &["--in-process"][..]] {
            let mut args = vec!["run", "-q", arg(&topo), "--out", arg(&out)];
            args.extend_from_slice(mode);
            refused_within(&args, &env, &[1, 2], message, LIMIT);
        }
    }

    #[test]
    fn fmus_that_nest_without_end_or_unpack_to_a_gibibyte_are_refused() {
        let tmp = tempfile::tempdir().unwrap();
        every_command(
            tmp.path(),
            &fmu("deep.fmu"),
            &[2],
            "elements nest more than 256 deep",
        );
        every_command(
            tmp.path(),
            &fmu("bomb.fmu"),
            &[2],
            "refusing a possible zip bomb",
        );
        commands(
            tmp.path(),
            &fmu("bomb-liar.fmu"),
            &[2],
            "archive member resources/zeros.bin",
            true,
        );
    }

    #[test]
    fn fmu_paths_that_are_fifos_or_devices_are_refused_at_once() {
        let tmp = tempfile::tempdir().unwrap();
        let pipe = fifo(tmp.path());
        every_command(
            tmp.path(),
            &pipe,
            &[2],
            "a FIFO (named pipe), not a regular file",
        );
        every_command(
            tmp.path(),
            Path::new("/dev/zero"),
            &[2],
            "a character device, not a regular file",
        );
    }

    /// The FMU crashes in `fmi2Instantiate` or hangs in its library's constructor: check-fmu
    /// reports it (exit 1) instead of dying with it, a run fails naming the participant, and
    /// the 0700 directory the FMU was extracted to is gone either way.
    #[test]
    fn fmus_that_crash_or_hang_while_loading_leave_nothing_behind() {
        let tmp = tempfile::tempdir().unwrap();
        let private = tmp.path().join("tmpdir");
        std::fs::create_dir(&private).unwrap();
        let bin = Path::new(env!("CARGO_BIN_EXE_fmu-agent")).parent().unwrap();
        let env = [("COSYNC_BIN_DIR", arg(bin)), ("TMPDIR", arg(&private))];
        refused_within(
            &["check-fmu", arg(&fmu("segv-instantiate.fmu"))],
            &env,
            &[1],
            "the FMU crashed the process that loaded it: it was killed by SIGSEGV",
            LIMIT,
        );
        refused_within(
            &["check-fmu", arg(&fmu("hang.fmu")), "--timeout", "1"],
            &env,
            &[1],
            "did not finish within 1 s (--timeout)",
            LIMIT,
        );
        let segv = one_node(tmp.path(), "segv", &fmu("segv-instantiate.fmu"));
        let out = tmp.path().join("out");
        for mode in [&[][..], &["--in-process"][..]] {
            let mut args = vec!["run", "-q", arg(&segv), "--out", arg(&out)];
            args.extend_from_slice(mode);
            refused_within(&args, &env, &[1, 2], "SIGSEGV", LIMIT);
        }
        // The handshake timeout (10 s) ends a multi-process run whose FMU hangs while loading.
        let hang = one_node(tmp.path(), "hang", &fmu("hang.fmu"));
        refused_within(
            &["run", "-q", arg(&hang), "--out", arg(&out)],
            &env,
            &[1],
            "did not answer the handshake in time",
            Duration::from_secs(30),
        );
        let left: Vec<_> = std::fs::read_dir(&private)
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .collect();
        assert!(left.is_empty(), "left behind in TMPDIR: {left:?}");
    }
}
