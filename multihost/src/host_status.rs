//! What a running host daemon is doing, for `coordinator host --status`: the daemon keeps a
//! board of its sessions (live and the last few ended) and its counters of ignored traffic,
//! and writes it as JSON to `<log-dir>/host-<name>.status.json` — owner-only, in the
//! owner-only log directory, replaced atomically (written beside and renamed) — whenever it
//! changed, at most every 200 ms. `--status` reads that file: no socket, no port, nothing a
//! stranger can reach or a second user can read.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

/// Ended sessions the board keeps.
const RECENT: usize = 20;

/// One session: a relay that proved the key, and its participants here.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SessionStatus {
    pub id: String,
    pub participants: Vec<String>,
    /// `starting`, `running`, then `completed`, `stopped: …`, `failed: …` or `refused: …`.
    pub state: String,
    pub started_unix_s: u64,
    pub ended_unix_s: Option<u64>,
    /// Commands forwarded by the relay so far.
    pub commands: u64,
    /// Frames on this session's key that were ignored: replays, injections, garbage.
    pub rejected: u64,
}

/// The whole board, as the status file holds it.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Board {
    pub pid: u32,
    pub name: String,
    pub listen: String,
    pub started_unix_s: u64,
    pub max_sessions: usize,
    pub sessions: Vec<SessionStatus>,
    pub recent: Vec<SessionStatus>,
    /// `Open`s answered with a challenge.
    pub challenges: u64,
    /// `Open`s not answered: the daemon ran `max_sessions` already.
    pub shed: u64,
    /// Frames ignored that belong to no session (or to no valid handshake).
    pub rejected: u64,
}

pub fn unix_now() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// The status file of host `name` in `log_dir`.
pub fn path(log_dir: &Path, name: &str) -> PathBuf {
    log_dir.join(format!("host-{name}.status.json"))
}

/// The daemon's board, shared by its main loop and its sessions' threads.
pub struct Shared {
    path: PathBuf,
    board: Mutex<(Board, bool)>,
    written: Mutex<Instant>,
}

impl Shared {
    pub fn new(path: PathBuf, board: Board) -> Self {
        Self {
            path,
            board: Mutex::new((board, true)),
            written: Mutex::new(Instant::now() - Duration::from_secs(1)),
        }
    }

    /// Changes the board (and marks it for writing).
    pub fn update(&self, f: impl FnOnce(&mut Board)) {
        let mut b = self.board.lock().unwrap_or_else(|e| e.into_inner());
        f(&mut b.0);
        b.1 = true;
    }

    /// Changes session `id`; when `ended` is given it moves to the recent ones with that state.
    pub fn session(&self, id: &str, f: impl FnOnce(&mut SessionStatus)) {
        self.update(|b| {
            if let Some(s) = b.sessions.iter_mut().find(|s| s.id == id) {
                f(s);
            }
            if let Some(k) = b.sessions.iter().position(|s| s.ended_unix_s.is_some()) {
                let done = b.sessions.remove(k);
                b.recent.insert(0, done);
                b.recent.truncate(RECENT);
            }
        });
    }

    /// Writes the board if it changed and the last write is 200 ms old.
    pub fn flush(&self) {
        let mut written = self.written.lock().unwrap_or_else(|e| e.into_inner());
        if written.elapsed() < Duration::from_millis(200) {
            return;
        }
        let text = {
            let mut b = self.board.lock().unwrap_or_else(|e| e.into_inner());
            if !b.1 {
                return;
            }
            b.1 = false;
            serde_json::to_string_pretty(&b.0).unwrap_or_default()
        };
        *written = Instant::now();
        let _ = write_private_atomically(&self.path, &text);
    }
}

fn write_private_atomically(path: &Path, text: &str) -> std::io::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let tmp = path.with_extension(format!("json.{}", std::process::id()));
    let _ = std::fs::remove_file(&tmp);
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .custom_flags(rustix::fs::OFlags::NOFOLLOW.bits() as i32)
        .open(&tmp)?;
    f.write_all(text.as_bytes())?;
    f.write_all(b"\n")?;
    std::fs::rename(&tmp, path)
}

/// Whether process `pid` is alive (and not a zombie).
fn alive(pid: u32) -> bool {
    cosync_runner::procfs::Stat::read(pid).is_some_and(|s| !s.is_dead())
}

/// Why `coordinator host --status` has no board to show.
#[derive(Debug, thiserror::Error)]
pub enum StatusError {
    #[error(
        "no status of host {name} in {} ({source}): is its daemon running with this --log-dir and --name?",
        path.display()
    )]
    Missing {
        name: String,
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not a host status file: {source}", path.display())]
    Malformed {
        path: std::path::PathBuf,
        source: serde_json::Error,
    },
}

/// `coordinator host --status`: the board of host `name`, or why there is none.
pub fn show(log_dir: &Path, name: &str) -> Result<String, StatusError> {
    let p = path(log_dir, name);
    let text = std::fs::read_to_string(&p).map_err(|source| StatusError::Missing {
        name: name.to_string(),
        path: p.clone(),
        source,
    })?;
    let b: Board =
        serde_json::from_str(&text).map_err(|source| StatusError::Malformed { path: p, source })?;
    Ok(render(&b, alive(b.pid), unix_now()))
}

fn ago(now: u64, then: u64) -> String {
    let s = now.saturating_sub(then);
    match s {
        0..60 => format!("{s} s ago"),
        60..3600 => format!("{} min ago", s / 60),
        _ => format!("{:.1} h ago", s as f64 / 3600.0),
    }
}

fn render(b: &Board, alive: bool, now: u64) -> String {
    let mut out = if alive {
        format!(
            "host {}: listening on {} (pid {}, since {}), {} of at most {} sessions live\n",
            b.name,
            b.listen,
            b.pid,
            ago(now, b.started_unix_s),
            b.sessions.len(),
            b.max_sessions
        )
    } else {
        format!(
            "host {}: not running (its daemon, pid {}, is gone); its last status:\n",
            b.name, b.pid
        )
    };
    out.push_str(&format!(
        "  handshakes answered: {}, shed (sessions full): {}, frames ignored outside sessions: {}\n",
        b.challenges, b.shed, b.rejected
    ));
    let line = |s: &SessionStatus| {
        format!(
            "  session {} ({}): {}; started {}{}; {} commands, {} frames ignored\n",
            &s.id[..s.id.len().min(8)],
            s.participants.join(", "),
            s.state,
            ago(now, s.started_unix_s),
            s.ended_unix_s
                .map_or(String::new(), |e| format!(", ended {}", ago(now, e))),
            s.commands,
            s.rejected
        )
    };
    if b.sessions.is_empty() {
        out.push_str("  no live sessions\n");
    }
    for s in &b.sessions {
        out.push_str(&line(s));
    }
    if !b.recent.is_empty() {
        out.push_str("recent sessions (newest first):\n");
        for s in &b.recent {
            out.push_str(&line(s));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn session(id: &str, state: &str, ended: Option<u64>) -> SessionStatus {
        SessionStatus {
            id: id.into(),
            participants: vec!["node3".into(), "exo3".into()],
            state: state.into(),
            started_unix_s: 1000,
            ended_unix_s: ended,
            commands: 42,
            rejected: 3,
        }
    }

    #[test]
    fn the_board_moves_ended_sessions_to_recent_and_is_written_owner_only() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = path(dir.path(), "b");
        let shared = Shared::new(
            p.clone(),
            Board {
                pid: std::process::id(),
                name: "b".into(),
                listen: "tcp/127.0.0.1:1".into(),
                max_sessions: 8,
                ..Board::default()
            },
        );
        shared.update(|b| b.sessions.push(session("aaaaaaaabbbb", "running", None)));
        shared.session("aaaaaaaabbbb", |s| {
            s.state = "completed".into();
            s.ended_unix_s = Some(1010);
        });
        shared.flush();
        let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        let shown = show(dir.path(), "b").unwrap();
        assert!(
            shown.contains("host b: listening on tcp/127.0.0.1:1"),
            "{shown}"
        );
        assert!(shown.contains("no live sessions"), "{shown}");
        assert!(
            shown.contains("session aaaaaaaa (node3, exo3): completed"),
            "{shown}"
        );
        assert!(
            show(dir.path(), "c")
                .unwrap_err()
                .to_string()
                .contains("no status of host c")
        );
    }

    #[test]
    fn a_gone_daemon_is_said_to_be_gone() {
        let b = Board {
            pid: 1,
            name: "b".into(),
            sessions: vec![session("s1", "running", None)],
            ..Board::default()
        };
        let text = render(&b, false, 1100);
        assert!(text.starts_with("host b: not running"), "{text}");
        assert!(
            text.contains("session s1 (node3, exo3): running; started 1 min ago"),
            "{text}"
        );
    }
}
