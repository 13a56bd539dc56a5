//! Participant processes: spawned in their own process group (so a terminal's Ctrl-C reaches
//! only the coordinator), stdin/stdout piped for the handshake, stderr to a log file. The
//! [`Children`] guard kills and reaps every child on every exit path, panics included.

use std::io::{Read, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{ChildStdin, ChildStdout, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use rustix::event::{PollFd, PollFlags};

/// One spawned participant.
pub struct Child {
    pub name: String,
    pub describe: String,
    pub process: std::process::Child,
    pub stdin: Option<ChildStdin>,
    pub stdout: Option<ChildStdout>,
    pub stderr_path: PathBuf,
    pub status: Option<ExitStatus>,
}

impl Child {
    pub fn pid(&self) -> u32 {
        self.process.id()
    }

    /// The last lines of the child's stderr, for error messages.
    pub fn stderr_tail(&self, lines: usize) -> String {
        let text = std::fs::read_to_string(&self.stderr_path).unwrap_or_default();
        let all: Vec<&str> = text.lines().collect();
        all[all.len().saturating_sub(lines)..].join("\n")
    }

    /// The panic message in the child's stderr, if it panicked (see [`panic_quote`]).
    pub fn stderr_panic(&self) -> Option<String> {
        panic_quote(&String::from_utf8_lossy(
            &std::fs::read(&self.stderr_path).unwrap_or_default(),
        ))
    }

    /// Reaps the child if it has exited.
    pub fn poll_exit(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.process.try_wait().ok().flatten();
        }
        self.status
    }

    pub fn send_line(&mut self, line: &str) -> std::io::Result<()> {
        let stdin = self
            .stdin
            .as_mut()
            .ok_or_else(|| std::io::Error::other("stdin already closed"))?;
        stdin.write_all(line.as_bytes())?;
        stdin.write_all(b"\n")?;
        stdin.flush()
    }
}

/// The most lines of a panic message quoted in an error.
const PANIC_LINES: usize = 6;

/// The first Rust panic in `stderr`: the `thread '…' panicked at FILE:LINE:COL:` line and the
/// message lines after it (Rust ≥ 1.73 puts the message on its own lines; older ones on the
/// same line), without the `note: run with RUST_BACKTRACE…` hint or the backtrace that may
/// follow. This is what a user needs from a crashed agent; the end of its stderr is the end
/// of a backtrace.
pub fn panic_quote(stderr: &str) -> Option<String> {
    let mut lines = stderr.lines();
    let first = lines.find(|l| l.contains(" panicked at "))?;
    let mut quote = vec![first];
    if first.trim_end().ends_with(':') {
        quote.extend(
            lines
                .take_while(|l| {
                    !l.is_empty()
                        && !l.starts_with("note: ")
                        && !l.starts_with("stack backtrace:")
                        && !l.contains(" panicked at ")
                })
                .take(PANIC_LINES - 1),
        );
    }
    Some(quote.join("\n"))
}

/// The OS error of a failed spawn in words, with what it means for the launch: E2BIG names
/// the argument bytes, a missing working directory is told apart from a missing program
/// (both are ENOENT).
pub fn describe_spawn_error(e: &std::io::Error, args: &[String]) -> String {
    match e.raw_os_error() {
        Some(7) => {
            let bytes: usize = args.iter().map(|a| a.len() + 1).sum();
            format!("{e} (its {} argument(s) take {bytes} bytes)", args.len())
        }
        _ => e.to_string(),
    }
}

/// Describes how a process ended, in words: "exited with code 3", "was killed by SIGKILL".
pub fn describe_status(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with code {code}"),
        (None, Some(sig)) => match signal_name(sig) {
            Some(name) => format!("was killed by {name}"),
            None => format!("was killed by signal {sig}"),
        },
        _ => "ended".into(),
    }
}

fn signal_name(sig: i32) -> Option<&'static str> {
    Some(match sig {
        1 => "SIGHUP",
        2 => "SIGINT",
        3 => "SIGQUIT",
        4 => "SIGILL",
        6 => "SIGABRT",
        7 => "SIGBUS",
        8 => "SIGFPE",
        9 => "SIGKILL",
        11 => "SIGSEGV",
        13 => "SIGPIPE",
        14 => "SIGALRM",
        15 => "SIGTERM",
        24 => "SIGXCPU",
        25 => "SIGXFSZ",
        _ => return None,
    })
}

/// Why [`Children::read_lines`] got no line from a child.
#[derive(Debug, Clone, thiserror::Error)]
pub enum NoLine {
    /// No line before the deadline; `said` is what the caller calls that.
    #[error("{said}")]
    TimedOut { said: &'static str },
    #[error("no stdout")]
    NoStdout,
    #[error("closed its stdout before answering")]
    Closed,
    #[error("reading its stdout: {0}")]
    Read(std::sync::Arc<std::io::Error>),
    #[error("no answer")]
    NoAnswer,
}

/// All children of a run.
#[derive(Default)]
pub struct Children {
    pub list: Vec<Child>,
    /// Environment the children that ask for it ([`Launch::extra_env`]) get on top of the
    /// coordinator's (where FMUs are extracted).
    pub env: Vec<(std::ffi::OsString, std::ffi::OsString)>,
    /// Processes below the children seen by [`Children::note_descendants`], with their start
    /// times (a recycled pid has another): killed by [`Children::kill_all`] even when their
    /// parent exited in between and they left the tree.
    noted: Vec<(u32, Option<u64>)>,
}

/// The variable `cosync_fmu::EXTRACT_DIR_ENV` names (the default build has no FMU crate):
/// a run extracts FMUs in its own directory, which it removes on every path, so an FMU that
/// hangs while loading or crashes its agent leaves nothing behind.
pub const FMU_EXTRACT_DIR_ENV: &str = "COSYNC_FMU_EXTRACT_DIR";

/// What to start for one participant.
pub struct Launch<'a> {
    pub name: &'a str,
    pub describe: String,
    pub program: &'a Path,
    /// argv[0], when it is not `program` (the coordinator started as a built-in agent).
    pub arg0: Option<&'a str>,
    pub args: &'a [String],
    pub working_dir: Option<&'a Path>,
    pub log_dir: &'a Path,
    /// Whether the child gets [`Children::env`]: only the FMU agents, which need it; every
    /// other participant's environment stays the coordinator's, so nothing of the run (its
    /// id is in the directory's name) reaches them but through their pipes.
    pub extra_env: bool,
}

impl Children {
    pub fn spawn(&mut self, launch: Launch<'_>) -> std::io::Result<()> {
        let stderr_path = launch.log_dir.join(format!("{}.stderr", launch.name));
        let stderr = std::fs::File::create(&stderr_path)?;
        let mut cmd = Command::new(launch.program);
        if let Some(arg0) = launch.arg0 {
            cmd.arg0(arg0);
        }
        cmd.args(launch.args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(stderr))
            .process_group(0);
        if launch.extra_env {
            cmd.envs(self.env.iter().map(|(k, v)| (k, v)));
        }
        if let Some(dir) = launch.working_dir {
            cmd.current_dir(dir);
        }
        let mut process = cmd.spawn()?;
        let stdin = process.stdin.take();
        let stdout = process.stdout.take();
        self.list.push(Child {
            name: launch.name.to_string(),
            describe: launch.describe,
            process,
            stdin,
            stdout,
            stderr_path,
            status: None,
        });
        Ok(())
    }

    /// Reads one line from every child's stdout, until `deadline` or until `stop` returns
    /// true (looked at every 100 ms). A child that closes its stdout gets an `Err` with the
    /// reason, one that does not answer in time `Err(NoLine::TimedOut { said: timed_out })`.
    pub fn read_lines(
        &mut self,
        deadline: Instant,
        stop: impl Fn() -> bool,
        timed_out: &'static str,
    ) -> Vec<Result<String, NoLine>> {
        let n = self.list.len();
        let mut bufs: Vec<Vec<u8>> = vec![Vec::new(); n];
        let mut result: Vec<Option<Result<String, NoLine>>> = (0..n).map(|_| None).collect();
        loop {
            let pending: Vec<usize> = (0..n).filter(|&i| result[i].is_none()).collect();
            if pending.is_empty() {
                break;
            }
            let now = Instant::now();
            if now >= deadline || stop() {
                for i in pending {
                    result[i] = Some(Err(NoLine::TimedOut { said: timed_out }));
                }
                break;
            }
            let mut fds: Vec<PollFd<'_>> = pending
                .iter()
                .filter_map(|&i| self.list[i].stdout.as_ref())
                .map(|s| PollFd::new(s, PollFlags::IN))
                .collect();
            let left = (deadline - now).min(Duration::from_millis(100));
            let ts = rustix::time::Timespec {
                tv_sec: left.as_secs() as i64,
                tv_nsec: left.subsec_nanos() as i64,
            };
            let _ = rustix::event::poll(&mut fds, Some(&ts));
            let ready: Vec<bool> = fds.iter().map(|f| !f.revents().is_empty()).collect();
            drop(fds);
            let mut chunk = [0u8; 4096];
            for (slot, &i) in pending.iter().enumerate() {
                if !ready.get(slot).copied().unwrap_or(false) {
                    continue;
                }
                let Some(out) = self.list[i].stdout.as_mut() else {
                    result[i] = Some(Err(NoLine::NoStdout));
                    continue;
                };
                match out.read(&mut chunk) {
                    Ok(0) => result[i] = Some(Err(NoLine::Closed)),
                    Ok(len) => {
                        bufs[i].extend_from_slice(&chunk[..len]);
                        if let Some(pos) = bufs[i].iter().position(|&b| b == b'\n') {
                            let line = String::from_utf8_lossy(&bufs[i][..pos]).into_owned();
                            result[i] = Some(Ok(line));
                        }
                    }
                    Err(e) => result[i] = Some(Err(NoLine::Read(std::sync::Arc::new(e)))),
                }
            }
        }
        result
            .into_iter()
            .map(|r| r.unwrap_or(Err(NoLine::NoAnswer)))
            .collect()
    }

    /// Closes every child's stdin and stdout (after the handshake).
    pub fn close_pipes(&mut self) {
        for c in &mut self.list {
            c.stdin = None;
            c.stdout = None;
        }
    }

    /// Whether any child has exited (reaping those that have).
    pub fn any_exited(&mut self) -> bool {
        self.list.iter_mut().any(|c| c.poll_exit().is_some())
    }

    /// Index of the first child found dead, reaping it.
    pub fn first_exited(&mut self) -> Option<usize> {
        (0..self.list.len()).find(|&i| self.list[i].poll_exit().is_some())
    }

    /// Waits for all children to exit by themselves until `deadline`, then kills the rest.
    /// A stopped child (SIGSTOP) cannot exit by itself and is not waited for. Returns the
    /// names of those that had to be killed.
    pub fn reap(&mut self, deadline: Instant) -> Vec<String> {
        loop {
            let waiting = self
                .list
                .iter_mut()
                .map(|c| (c.poll_exit(), c.pid()))
                .filter(|&(s, pid)| s.is_none() && !is_stopped(pid))
                .count();
            if waiting == 0 || Instant::now() >= deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        let mut killed = Vec::new();
        for c in &mut self.list {
            if c.poll_exit().is_none() {
                let _ = c.process.kill();
                c.status = c.process.wait().ok();
                killed.push(c.name.clone());
            }
        }
        killed
    }

    /// Remembers every process below the children now, before they are told to exit: an
    /// agent that exits normally leaves a `setsid` grandchild to init, where `/proc`'s parent
    /// links no longer lead to it.
    pub fn note_descendants(&mut self) {
        let roots: Vec<u32> = self.list.iter().map(Child::pid).collect();
        for pid in crate::procfs::descendants(&roots) {
            if !self.noted.iter().any(|&(p, _)| p == pid) {
                let start = crate::procfs::Stat::read(pid).and_then(|s| s.start_time);
                self.noted.push((pid, start));
            }
        }
    }

    /// Kills every child at once and reaps it, and with it whatever it started: its process
    /// group (an agent's own child may outlive it, holding its stdout) and every process
    /// below it, also one that left the group or the session (`setsid`). The children still
    /// running are stopped first (SIGSTOP), then their descendants, found from `/proc`'s
    /// parent links, are stopped until none is new — so nothing forks or re-parents itself
    /// away while it is looked for — then all are killed. Unprivileged and without cgroups;
    /// what it cannot find is a process that had already left the tree (double-forked, its
    /// parent gone) before the run ended.
    pub fn kill_all(&mut self) {
        let signal = |pid: u32, sig| {
            if let Some(p) = rustix::process::Pid::from_raw(pid as i32) {
                let _ = rustix::process::kill_process(p, sig);
            }
        };
        let roots: Vec<u32> = self
            .list
            .iter_mut()
            .filter_map(|c| c.poll_exit().is_none().then(|| c.pid()))
            .collect();
        for &pid in &roots {
            if let Some(pgid) = rustix::process::Pid::from_raw(pid as i32) {
                let _ = rustix::process::kill_process_group(pgid, rustix::process::Signal::STOP);
            }
        }
        let mut below: Vec<u32> = Vec::new();
        if !roots.is_empty() {
            for _ in 0..8 {
                let found = crate::procfs::descendants(&roots);
                let new: Vec<u32> = found.into_iter().filter(|p| !below.contains(p)).collect();
                if new.is_empty() {
                    break;
                }
                for &p in &new {
                    signal(p, rustix::process::Signal::STOP);
                }
                below.extend(new);
            }
        }
        for &p in &below {
            signal(p, rustix::process::Signal::KILL);
        }
        for &(p, start) in &self.noted {
            let now = crate::procfs::Stat::read(p);
            if start.is_some() && now.is_some_and(|s| s.start_time == start) {
                signal(p, rustix::process::Signal::KILL);
            }
        }
        for c in &mut self.list {
            if let Some(pgid) = rustix::process::Pid::from_raw(c.pid() as i32) {
                let _ = rustix::process::kill_process_group(pgid, rustix::process::Signal::KILL);
            }
            if c.poll_exit().is_none() {
                let _ = c.process.kill();
            }
        }
        for c in &mut self.list {
            if c.status.is_none() {
                c.status = c.process.wait().ok();
            }
        }
    }

    /// Removes empty stderr logs (a clean run leaves no clutter).
    pub fn remove_empty_logs(&self) {
        for c in &self.list {
            if std::fs::metadata(&c.stderr_path).is_ok_and(|m| m.len() == 0) {
                let _ = std::fs::remove_file(&c.stderr_path);
            }
        }
        // And the log directory itself when nothing is left in it (remove_dir refuses
        // a non-empty one).
        if let Some(dir) = self.list.first().and_then(|c| c.stderr_path.parent()) {
            let _ = std::fs::remove_dir(dir);
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.kill_all();
    }
}

/// Whether process `pid` is stopped (state T or t in /proc).
fn is_stopped(pid: u32) -> bool {
    crate::procfs::Stat::read(pid).is_some_and(|s| s.is_stopped())
}

/// Blocks until any child of this process exits (without reaping it), then calls `then`.
/// One shot: the coordinator treats the first unexpected exit as the end of the run.
pub fn watch_children(then: impl FnOnce() + Send + 'static) {
    std::thread::spawn(move || {
        loop {
            match rustix::process::waitid(
                rustix::process::WaitId::All,
                rustix::process::WaitIdOptions::EXITED | rustix::process::WaitIdOptions::NOWAIT,
            ) {
                Ok(Some(_)) => break,
                Ok(None) => continue,
                Err(rustix::io::Errno::INTR) => continue,
                Err(_) => return,
            }
        }
        then();
    });
}

#[cfg(test)]
#[path = "spawn_tests.rs"]
mod tests;
