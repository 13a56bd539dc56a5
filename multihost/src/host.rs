//! `coordinator host`: the daemon of a machine that runs part of a network. It listens on
//! one Zenoh endpoint; for each relay that proves it holds the host's key (its first sealed
//! message opens, `seal.rs`) it starts the participants the relay stands for here, on one
//! barrier and shared memory of their own (exactly the local planes of a single-host run:
//! they read each other there), publishes there what they read from other hosts, and answers
//! each forwarded command with what other hosts need of what they published. A relay silent
//! for [`remote::SILENCE`] (its coordinator died) gets its participants stopped and its files
//! removed; the daemon keeps listening for the next run.
//!
//! Whoever reaches the port and holds no key costs the daemon bounded work and no threads:
//! an `Open` is answered statelessly (a challenge computed from a secret, nothing stored), a
//! frame that does not open is counted and dropped in the main loop, and only an
//! authenticated session gets threads (two: its run and its beat), at most `--max-sessions`
//! of them. The daemon logs every session, run and fault on stderr and keeps its board in
//! the status file that `coordinator host --status` reads (`host_status.rs`).

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::{Duration, Instant};

use cosync_core::clock::{Command, Op, SETUP_SEQ, Wake};
use cosync_core::network::ElementConfig;
use cosync_core::schedule::Plan;
use cosync_runtime::barrier::BarrierHost;
use cosync_runtime::plane::RoundWait;
use cosync_runtime::plane::{ControlHost, DataPlane, Publish, Take};
use cosync_runtime::protocol::{AgentConfig, Start};
use cosync_runtime::transport::Transport;

use crate::error::Outcome;
use crate::host_status::{self, Board, SessionStatus};
use crate::remote::{self, Assignment, Channel, Down, Key, Report, Sample, Up};
use crate::rundir::RunDir;
use crate::seal::{self, Cookies, Frame, Opened, Opener, Sealer};
use crate::spawn::{Children, Launch};
use crate::zenoh_link::Link;

/// What `coordinator host` does (its options).
#[derive(Debug, Clone)]
pub struct HostOptions {
    /// Write a new key to FILE (owner-only) and exit; copy it to the coordinator's machine.
    pub gen_key: Option<PathBuf>,
    /// Show what the daemon of this --name and --log-dir is doing (its sessions, their
    /// participants and state, the traffic it ignored) and exit.
    pub status: bool,
    /// The Zenoh endpoint to listen on, such as tcp/10.0.0.2:7447.
    pub listen: Option<String>,
    /// The host's key file (the coordinator's topology names the same key).
    pub key_file: Option<PathBuf>,
    /// The name the topology gives this host (`[hosts]`).
    pub name: String,
    /// A custom agent command this host may run (exact path); repeatable. Built-in agents
    /// always may.
    pub allow: Vec<String>,
    /// Where the participants' stderr logs and the daemon's status file go (made owner-only).
    pub log_dir: PathBuf,
    /// How many runs (relay sessions) the host takes at once; more are refused.
    pub max_sessions: u16,
}

/// Why a run on this host failed; the relay is told, and the log and status board say it.
#[derive(Debug, thiserror::Error)]
enum RunError {
    #[error("{lines} start lines for {participants} participants")]
    StartCount { lines: usize, participants: usize },
    #[error("start line: {0}")]
    StartLine(#[source] cosync_runtime::wire::StartLineError),
    /// Writing its start line to a participant failed.
    #[error("{name}: {source}")]
    Send {
        name: String,
        source: std::io::Error,
    },
    #[error(transparent)]
    Data(#[from] cosync_runtime::plane::DataError),
    #[error("restricting the run's shared memory: {0}")]
    Permissions(#[source] std::io::Error),
    #[error("decide command {seq} without the coordinator's decision")]
    NoDecision { seq: u64 },
    #[error("a sample of participant {participant}, which nobody here reads")]
    UnreadSample { participant: u32 },
    /// A participant reported a failure; `stderr` is the tail of its log.
    #[error("{name} failed: {stderr}")]
    Failed { name: String, stderr: String },
    /// A participant exited before the command; `stderr` is the tail of its log.
    #[error("{name} exited: {stderr}")]
    Exited { name: String, stderr: String },
}

/// Zenoh transport sessions (TCP peers) the daemon accepts at once: the relays of its
/// `--max-sessions` runs and some room for `--status`-less tools; a connection beyond is
/// refused by Zenoh.
fn max_peers(max_sessions: usize) -> usize {
    2 * max_sessions + 8
}

/// Why `coordinator host` cannot serve (bad input, exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    #[error(transparent)]
    Key(#[from] remote::KeyError),
    #[error("--listen and --key-file are required")]
    MissingArguments,
    #[error("--listen: {why}")]
    Listen {
        why: cosync_core::topology::NotAnEndpoint,
    },
    #[error("creating {}: {source}", path.display())]
    LogDir {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("listening on {endpoint}: {source}")]
    Link {
        endpoint: String,
        source: crate::zenoh_link::LinkError,
    },
    #[error(transparent)]
    Subscribe(crate::zenoh_link::LinkError),
    /// `--status`: the daemon's status file cannot be read.
    #[error("{why}")]
    Status { why: host_status::StatusError },
}

impl cosync_core::exit::ExitStatus for HostError {
    fn exit_code(&self) -> u8 {
        cosync_core::exit::EXIT_BAD_INPUT
    }
}

pub fn main(args: HostOptions) -> Result<Outcome, HostError> {
    if let Some(path) = &args.gen_key {
        Key::generate(path)?;
        return Ok(Outcome::Report(format!(
            "wrote a new host key to {}\n",
            path.display()
        )));
    }
    if args.status {
        return host_status::show(&args.log_dir, &args.name)
            .map(Outcome::Report)
            .map_err(|why| HostError::Status { why });
    }
    // Nothing the daemon creates is for anyone else: its runs' shared memory (the ports it
    // holds for samples from other hosts) and files stay owner-only whatever the inherited
    // umask, as every participant's do.
    rustix::process::umask(rustix::fs::Mode::from_raw_mode(0o077));
    let (Some(listen), Some(key_file)) = (&args.listen, &args.key_file) else {
        return Err(HostError::MissingArguments);
    };
    if let Some(why) = cosync_core::topology::endpoint_problem(listen) {
        return Err(HostError::Listen { why });
    }
    let key = Arc::new(Key::read(key_file)?);
    private_dir(&args.log_dir).map_err(|source| HostError::LogDir {
        path: args.log_dir.clone(),
        source,
    })?;
    let max_sessions = args.max_sessions as usize;
    let mut link =
        Link::listen(listen, max_peers(max_sessions)).map_err(|source| HostError::Link {
            endpoint: listen.clone(),
            source,
        })?;
    link.subscribe(&remote::all_down(&args.name))
        .and_then(|_| link.declare_alive(&remote::host_alive_key(&args.name)))
        .and_then(|_| link.watch_alive(&remote::all_sessions_alive(&args.name)))
        .map_err(HostError::Subscribe)?;
    let board = Arc::new(host_status::Shared::new(
        host_status::path(&args.log_dir, &args.name),
        Board {
            pid: std::process::id(),
            name: args.name.clone(),
            listen: listen.clone(),
            started_unix_s: host_status::unix_now(),
            max_sessions,
            ..Board::default()
        },
    ));
    board.flush();
    eprintln!(
        "host {}: listening on {listen} (at most {max_sessions} sessions; status: coordinator host --status --name {} --log-dir {})",
        args.name,
        args.name,
        args.log_dir.display()
    );
    let mut daemon = Daemon {
        args: &args,
        key,
        link: Arc::new(link),
        cookies: Cookies::new({
            let mut secret = [0; 32];
            remote::random(&mut secret);
            secret
        }),
        sessions: HashMap::new(),
        used: VecDeque::new(),
        board,
        quiet: Quiet::default(),
    };
    loop {
        daemon.turn();
    }
}

/// Creates `dir` if needed and makes it owner-only; refuses one of another user.
fn private_dir(dir: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)?;
    let meta = std::fs::symlink_metadata(dir)?;
    let uid = rustix::process::getuid().as_raw();
    if !meta.is_dir() || meta.uid() != uid {
        return Err(std::io::Error::other(format!(
            "not a directory owned by uid {uid}: refusing to use it"
        )));
    }
    if meta.mode() & 0o077 != 0 {
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))?;
    }
    Ok(())
}

/// What the main loop hands a session's thread.
enum Input {
    Msg(Down),
    /// The relay's liveliness token was withdrawn: listen harder ([`remote::GONE_GRACE`]).
    Gone,
    /// An authentic message with a later number than expected: one was lost.
    Lost {
        expected: u64,
        got: u64,
    },
}

/// An authenticated session, as the main loop holds it: the receiving half of its down
/// direction (the frames are opened here, so garbage never reaches a thread) and its thread.
struct Live {
    opener: Opener,
    tx: Sender<Input>,
    thread: std::thread::JoinHandle<()>,
}

/// Ignored traffic, logged at most once per [`QUIET`] as a count.
#[derive(Default)]
struct Quiet {
    since: Option<Instant>,
    rejected: u64,
    shed: u64,
    bad_auth: u64,
}

const QUIET: Duration = Duration::from_secs(10);

struct Daemon<'a> {
    args: &'a HostOptions,
    key: Arc<Key>,
    link: Arc<Link>,
    cookies: Cookies,
    sessions: HashMap<String, Live>,
    /// Sessions authenticated within the last two epochs: an `Auth` replayed for one of them
    /// (its challenge still valid) is ignored.
    used: VecDeque<(String, Instant)>,
    board: Arc<host_status::Shared>,
    quiet: Quiet,
}

impl Daemon<'_> {
    fn name(&self) -> &str {
        &self.args.name
    }

    /// One turn of the main loop: the next message (or 50 ms), finished sessions, the log
    /// of ignored traffic, the status file.
    fn turn(&mut self) {
        let got = self.link.recv(Duration::from_millis(50));
        self.reap();
        if let Some((key, bytes)) = got {
            self.handle(&key, &bytes);
        }
        self.log_quiet();
        self.board.flush();
    }

    fn reap(&mut self) {
        let done: Vec<String> = self
            .sessions
            .iter()
            .filter(|(_, l)| l.thread.is_finished())
            .map(|(id, _)| id.clone())
            .collect();
        for id in done {
            if let Some(live) = self.sessions.remove(&id) {
                let _ = live.thread.join();
                let rejected = live.opener.rejected;
                if rejected > 0 {
                    eprintln!(
                        "host {}: session {}: {rejected} frames on its key were ignored (replayed, injected or garbage)",
                        self.name(),
                        short(&id)
                    );
                }
            }
        }
        let keep = 2 * seal::EPOCH;
        while self.used.front().is_some_and(|(_, t)| t.elapsed() > keep) {
            self.used.pop_front();
        }
    }

    fn log_quiet(&mut self) {
        let q = &mut self.quiet;
        let Some(since) = q.since else {
            return;
        };
        if since.elapsed() < QUIET {
            return;
        }
        eprintln!(
            "host {}: in the last {:.0} s: {} frames ignored (no session or not authentic), {} handshakes that did not open under the key, {} opens shed (sessions full)",
            self.args.name,
            since.elapsed().as_secs_f64(),
            q.rejected,
            q.bad_auth,
            q.shed
        );
        *q = Quiet::default();
    }

    fn note(&mut self) -> &mut Quiet {
        self.quiet.since.get_or_insert_with(Instant::now);
        &mut self.quiet
    }

    /// A frame outside any session (or of no valid handshake): counted and dropped.
    fn reject(&mut self) {
        self.note().rejected += 1;
        self.board.update(|b| b.rejected += 1);
    }

    fn handle(&mut self, key: &str, bytes: &[u8]) {
        if let Some(id) = remote::gone_session(key) {
            if let Some(live) = self.sessions.get(id) {
                let _ = live.tx.send(Input::Gone);
            }
            return;
        }
        let Some(id) = remote::session_of(key).map(str::to_string) else {
            return self.reject();
        };
        match seal::parse(bytes) {
            Some(Frame::Open { relay }) => self.challenge(&id, &relay),
            Some(Frame::Auth {
                relay,
                host,
                sealed,
            }) => self.authenticate(&id, &relay, &host, &sealed),
            Some(Frame::Sealed(sealed)) => self.route(&id, &sealed),
            _ => match self.sessions.get_mut(&id) {
                Some(live) => live.opener.reject(),
                None => self.reject(),
            },
        }
    }

    /// Answers an `Open`: no state kept, no thread started.
    fn challenge(&mut self, id: &str, relay: &seal::Nonce) {
        if self.sessions.contains_key(id) {
            return self.reject();
        }
        if self.sessions.len() >= self.args.max_sessions as usize {
            self.note().shed += 1;
            self.board.update(|b| b.shed += 1);
            return;
        }
        let nonce = self.cookies.nonce(id, relay);
        let frame = seal::challenge_frame(&self.key.0, self.name(), id, relay, &nonce);
        let _ = self.link.put(&remote::up_key(self.name(), id), frame);
        self.board.update(|b| b.challenges += 1);
    }

    fn authenticate(
        &mut self,
        id: &str,
        relay: &seal::Nonce,
        host: &seal::Nonce,
        sealed: &seal::Sealed,
    ) {
        if self.sessions.contains_key(id)
            || self.used.iter().any(|(u, _)| u == id)
            || !self.cookies.valid(id, relay, host)
        {
            return self.reject();
        }
        let keys = seal::derive(&self.key.0, self.name(), id, relay, host);
        let mut opener = Opener::new(&keys.down);
        let assignment = match opener.open(sealed) {
            Opened::Message(plain) => remote::decode::<Assignment>(&plain),
            _ => None,
        };
        let Some(assignment) = assignment else {
            // Someone who saw the challenge but holds another key (or none).
            self.note().bad_auth += 1;
            self.board.update(|b| b.rejected += 1);
            return;
        };
        self.used.push_back((id.to_string(), Instant::now()));
        let up = Channel::new(
            self.link.clone(),
            remote::up_key(self.name(), id),
            Sealer::new(&keys.up),
        );
        let max = self.args.max_sessions as usize;
        if self.sessions.len() >= max {
            eprintln!(
                "host {}: session {}: refused: {max} sessions run already",
                self.name(),
                short(id)
            );
            let _ = up.send(&Up::Refused {
                message: format!(
                    "host {} runs {max} sessions already (its --max-sessions)",
                    self.name()
                ),
            });
            return;
        }
        let names: Vec<String> = assignment
            .configs
            .iter()
            .map(|l| {
                AgentConfig::from_line(l).map_or_else(|_| "?".to_string(), |c| c.participant.name)
            })
            .collect();
        eprintln!(
            "host {}: session {}: opened by a holder of the key: {} participants ({})",
            self.name(),
            short(id),
            names.len(),
            names.join(", ")
        );
        self.board.update(|b| {
            b.sessions.push(SessionStatus {
                id: id.to_string(),
                participants: names,
                state: "starting".into(),
                started_unix_s: host_status::unix_now(),
                ended_unix_s: None,
                commands: 0,
                rejected: 0,
            })
        });
        let (tx, rx) = channel();
        let s = Session {
            host: self.name().to_string(),
            id: id.to_string(),
            up,
            allow: self.args.allow.clone(),
            log_dir: self.args.log_dir.clone(),
            board: self.board.clone(),
            end: std::cell::RefCell::new(None),
        };
        let thread = std::thread::spawn(move || s.serve(rx, assignment));
        self.sessions
            .insert(id.to_string(), Live { opener, tx, thread });
    }

    fn route(&mut self, id: &str, sealed: &seal::Sealed) {
        let Some(live) = self.sessions.get_mut(id) else {
            return self.reject();
        };
        let input = match live.opener.open(sealed) {
            Opened::Message(plain) => match remote::decode::<Down>(&plain) {
                Some(m) => Input::Msg(m),
                None => {
                    live.opener.reject();
                    return;
                }
            },
            Opened::Rejected => {
                let rejected = live.opener.rejected;
                self.board.session(id, |s| s.rejected = rejected);
                return;
            }
            Opened::Lost { expected, got } => Input::Lost { expected, got },
        };
        let _ = live.tx.send(input);
    }
}

/// A session id as the log shows it.
fn short(id: &str) -> &str {
    &id[..id.len().min(8)]
}

/// One run's part on this host: the participants of one relay.
struct Session {
    host: String,
    id: String,
    /// The sealed up direction (its beat thread shares it).
    up: Arc<Channel>,
    allow: Vec<String>,
    log_dir: PathBuf,
    board: Arc<host_status::Shared>,
    /// Why the relay's side ended, once it has.
    end: std::cell::RefCell<Option<String>>,
}

impl Session {
    fn put(&self, m: &Up) {
        let _ = self.up.send(m);
    }

    fn log(&self, what: &str) {
        eprintln!("host {}: session {}: {what}", self.host, short(&self.id));
    }

    fn ended(&self, why: String) {
        self.end.borrow_mut().get_or_insert(why);
    }

    /// Takes in what the main loop passed on besides a message: false when the session ends.
    fn take_in(&self, input: &Input, last: &mut Instant, gone: &mut bool) -> bool {
        match input {
            Input::Msg(Down::Stop) => {
                self.ended("stopped by its coordinator".into());
                false
            }
            Input::Msg(_) => {
                *last = Instant::now();
                true
            }
            Input::Gone => {
                // Anyone can withdraw a token of that name: only silence after it counts.
                *gone = true;
                let earlier = Instant::now().checked_sub(remote::SILENCE - remote::GONE_GRACE);
                *last = (*last).min(earlier.unwrap_or(*last));
                true
            }
            Input::Lost { expected, got } => {
                self.ended(format!(
                    "a message of its relay was lost (expected number {expected}, got {got})"
                ));
                false
            }
        }
    }

    fn silence(&self, last: Instant, gone: bool) -> bool {
        if last.elapsed() <= remote::SILENCE {
            return false;
        }
        self.ended(if gone {
            "its relay's Zenoh session closed (its coordinator is gone)".into()
        } else {
            format!(
                "its relay was silent for {:.1} s (its coordinator is gone or cut off)",
                last.elapsed().as_secs_f64()
            )
        });
        true
    }

    /// The next message of the relay (beats count as signs of life only); `None` when it has
    /// been silent too long or asked to stop.
    fn next(&self, rx: &Receiver<Input>, last: &mut Instant) -> Option<Down> {
        let mut gone = false;
        loop {
            match rx.recv_timeout(remote::BEAT) {
                Ok(Input::Msg(Down::Beat)) => *last = Instant::now(),
                Ok(Input::Msg(Down::Stop)) => {
                    self.ended("stopped by its coordinator".into());
                    return None;
                }
                Ok(Input::Msg(m)) => {
                    *last = Instant::now();
                    return Some(m);
                }
                Ok(input) => {
                    if !self.take_in(&input, last, &mut gone) {
                        return None;
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => return None,
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            }
            if self.silence(*last, gone) {
                return None;
            }
        }
    }

    fn serve(self, rx: Receiver<Input>, assignment: Assignment) {
        self.up.beat(Up::Beat);
        self.put(&Up::Accepted);
        let t0 = Instant::now();
        let mut last = Instant::now();
        let mut run = match Local::start(&self, &assignment) {
            Ok(r) => r,
            Err(refusal) => {
                let (message, run) = *refusal;
                self.log(&format!("refused: {message}"));
                self.put(&Up::Refused {
                    message: message.clone(),
                });
                if let Some(run) = run {
                    run.finish();
                }
                self.finish_board(format!("refused: {message}"), 0);
                return;
            }
        };
        self.log(&format!(
            "run started: {} steps of h = {} (participants' stderr in {})",
            run.configs[0].steps,
            run.configs[0].h,
            self.log_dir.join(format!("run-{}", self.id)).display()
        ));
        self.board.session(&self.id, |s| s.state = "running".into());
        let result = run.drive(&self, &rx, &mut last);
        let commands = run.commands;
        let state = match result {
            Ok(true) => {
                self.log(&format!(
                    "run completed: {commands} commands in {:.1} s",
                    t0.elapsed().as_secs_f64()
                ));
                "completed".to_string()
            }
            Ok(false) => {
                let why = self
                    .end
                    .borrow()
                    .clone()
                    .unwrap_or_else(|| "stopped".into());
                self.log(&format!("run ended after {commands} commands: {why}"));
                format!("stopped: {why}")
            }
            Err(e) => {
                let message = e.to_string();
                self.log(&format!("run failed after {commands} commands: {message}"));
                self.put(&Up::Failed {
                    message: message.clone(),
                });
                format!("failed: {message}")
            }
        };
        run.finish();
        self.finish_board(state, commands);
    }

    fn finish_board(&self, state: String, commands: u64) {
        self.board.session(&self.id, |s| {
            s.state = state;
            s.commands = commands;
            s.ended_unix_s = Some(host_status::unix_now());
        });
    }
}

/// The participants' local run: their processes, barrier, shared memory.
struct Local {
    configs: Vec<AgentConfig>,
    /// Run indices of the participants other hosts read.
    forward: Vec<usize>,
    dir: RunDir,
    /// iceoryx2's node counter of the run, made owner-only before any node exists (as the
    /// coordinator makes its own), held open while the run lasts.
    _node_counter: std::fs::File,
    children: Children,
    barrier: BarrierHost,
    /// Commands forwarded so far.
    commands: u64,
}

/// Whether the participant is an FMU plant (run by `fmu-agent`).
fn is_fmu(c: &AgentConfig) -> bool {
    matches!(&c.participant.element, ElementConfig::Custom(c) if c.command == cosync_core::topology::FMU_AGENT)
}

/// What a refused start leaves to clean up.
type Refusal = Box<(String, Option<Local>)>;

impl Local {
    fn start(s: &Session, assignment: &Assignment) -> Result<Self, Refusal> {
        let refuse = |m: String| Box::new((m, None));
        let mut configs = assignment
            .configs
            .iter()
            .map(|l| AgentConfig::from_line(l).map_err(|e| e.to_string()))
            .collect::<Result<Vec<_>, _>>()
            .map_err(refuse)?;
        let lookup = crate::find::Lookup::from_env();
        let mut programs = Vec::new();
        for c in &configs {
            let p = &c.participant;
            programs.push(match &p.element {
                ElementConfig::Custom(c) => {
                    if !s.allow.iter().any(|a| a == &c.command) {
                        return Err(refuse(format!(
                            "{}: custom command {:?} is not allowed on host {} (start it with --allow {:?})",
                            p.name, c.command, s.host, c.command
                        )));
                    }
                    // FMU plants' executable is this build's, found as the built-in agents
                    // are (COSYNC_BIN_DIR, beside the daemon, then PATH); allowing it by its
                    // name lets the topology's FMUs (files on this host) load here.
                    let path = if c.command == cosync_core::topology::FMU_AGENT {
                        lookup.resolve(&c.command).map_err(|e| {
                            refuse(format!("{}: on host {}: {e}", p.name, s.host))
                        })?
                    } else {
                        PathBuf::from(&c.command)
                    };
                    crate::find::Program {
                        shown: path.display().to_string(),
                        path,
                        arg0: None,
                        args: c.args.clone(),
                    }
                }
                _ => lookup.builtin(p.kind),
            });
        }
        let slots = configs.iter().map(|c| c.index + 1).max().unwrap_or(0);
        let dir =
            RunDir::create().map_err(|e| refuse(format!("creating the run directory: {e}")))?;
        let _ = dir.mark_creator("host daemon");
        let node_counter = match cosync_runtime::transport::create_node_counter(&dir.location) {
            Ok(f) => f,
            Err(e) => {
                dir.remove();
                return Err(refuse(format!("creating the run's node counter: {e}")));
            }
        };
        let barrier = match BarrierHost::create(&dir.dir.join("barrier"), slots, dir.secret) {
            Ok(b) => b,
            Err(e) => {
                dir.remove();
                return Err(refuse(format!("creating the barrier: {e}")));
            }
        };
        let info = dir.run_info(barrier.path(), configs[0].run.wait_slice_s);
        for c in &mut configs {
            c.run = info.clone();
        }
        let mut local = Self {
            configs,
            forward: assignment.forward.clone(),
            dir,
            _node_counter: node_counter,
            children: Children::default(),
            barrier,
            commands: 0,
        };
        // FMU plants extract their archives in the run's directory, which `finish` removes.
        local.children.env.push((
            crate::spawn::FMU_EXTRACT_DIR_ENV.into(),
            local.dir.dir.clone().into_os_string(),
        ));
        let setup = cosync_core::clock::setup_command();
        local
            .barrier
            .send(setup, Wake::Everyone, local.configs.len() as u32);
        // One directory per session: a session that ends removes its own when empty.
        let log_dir = s.log_dir.join(format!("run-{}", s.id));
        if let Err(e) = std::fs::create_dir_all(&log_dir) {
            return Err(Box::new((
                format!("creating {}: {e}", log_dir.display()),
                Some(local),
            )));
        }
        for (k, program) in programs.iter().enumerate() {
            let name = local.configs[k].participant.name.clone();
            let started = local.children.spawn(Launch {
                name: &name,
                describe: program.shown.clone(),
                program: &program.path,
                arg0: program.arg0.as_deref(),
                args: &program.args,
                working_dir: None,
                log_dir: &log_dir,
                extra_env: is_fmu(&local.configs[k]),
            });
            if let Err(e) = started {
                return Err(Box::new((
                    format!("starting {}: {e}", program.shown),
                    Some(local),
                )));
            }
            let line = local.configs[k].to_line();
            if let Err(e) = local.children.list[k].send_line(&line) {
                return Err(Box::new((format!("configuring {name}: {e}"), Some(local))));
            }
        }
        let answers = local.children.read_lines(
            Instant::now() + Duration::from_secs(20),
            || false,
            "no hello in time",
        );
        let mut lines = Vec::new();
        for (k, a) in answers.into_iter().enumerate() {
            match a {
                Ok(l) => lines.push(l),
                Err(e) => {
                    let c = &local.children.list[k];
                    let m = format!("{}: {e}: {}", c.name, c.stderr_tail(3));
                    return Err(Box::new((m, Some(local))));
                }
            }
        }
        let netns = std::fs::read_link("/proc/self/ns/net")
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        let hostname = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .unwrap_or_default()
            .trim()
            .to_string();
        s.put(&Up::Hello {
            lines,
            pids: local.children.list.iter().map(|c| c.pid()).collect(),
            netns,
            hostname,
        });
        Ok(local)
    }

    /// Runs the participants through the relay's commands: `Ok(true)` when they completed
    /// the exit, `Ok(false)` when the relay stopped or went away first.
    fn drive(
        &mut self,
        s: &Session,
        rx: &Receiver<Input>,
        last: &mut Instant,
    ) -> Result<bool, RunError> {
        let Some(Down::Start { lines }) = s.next(rx, last) else {
            return Ok(false);
        };
        if lines.len() != self.configs.len() {
            return Err(RunError::StartCount {
                lines: lines.len(),
                participants: self.configs.len(),
            });
        }
        let starts = lines
            .iter()
            .map(|l| Start::from_line(l).map_err(RunError::StartLine))
            .collect::<Result<Vec<_>, _>>()?;
        for (k, line) in lines.iter().enumerate() {
            let name = self.configs[k].participant.name.clone();
            self.children.list[k]
                .send_line(line)
                .map_err(|source| RunError::Send { name, source })?;
        }
        self.children.close_pipes();
        let run = self.dir.id;
        let plane = Transport::new(&self.dir.location, "host", run)?;
        cosync_runtime::transport::restrict_permissions(&self.dir.location)
            .map_err(RunError::Permissions)?;
        let members: Vec<usize> = self.configs.iter().map(|c| c.index).collect();
        // Stand-ins for the sources on other hosts, each once; the members read each other.
        let mut proxies = BTreeMap::new();
        for (c, start) in self.configs.iter().zip(&starts) {
            for (w, &src) in start.inputs.iter().zip(&c.participant.inputs) {
                if !members.contains(&src) && !proxies.contains_key(&(src as u32)) {
                    proxies.insert(src as u32, plane.publisher(&w.service, src as u32)?);
                }
            }
        }
        let outputs = self
            .configs
            .iter()
            .zip(&starts)
            .filter(|(c, _)| self.forward.contains(&c.index))
            .map(|(c, st)| plane.subscriber(&st.output, &c.participant.name))
            .collect::<Result<Vec<_>, _>>()?;
        let records = plane.subscriber(&starts[0].records, "records")?;
        self.wait(s, rx, last, false)?;
        s.put(&Up::Done {
            seq: SETUP_SEQ,
            outputs: Vec::new(),
            records: Vec::new(),
            reports: Vec::new(),
            step_events: Vec::new(),
        });
        let plans: Vec<Plan> = starts.iter().map(|st| st.plan.clone()).collect();
        let mut buf = Vec::new();
        loop {
            let Some(m) = s.next(rx, last) else {
                return Ok(false);
            };
            let Down::Command {
                op,
                seq,
                step,
                stage,
                round,
                group,
                samples,
                decision,
                reports,
            } = m
            else {
                continue;
            };
            for smp in &samples {
                let p = proxies.get(&smp.source).ok_or(RunError::UnreadSample {
                    participant: smp.source,
                })?;
                p.publish(smp.step, smp.stage, &smp.values())?;
            }
            let op = match op {
                2 => Op::Prime,
                3 => Op::Round,
                4 => Op::Exit,
                5 => Op::Decide,
                _ => Op::Setup,
            };
            if op == Op::Decide {
                // The participants read it from this barrier's header when the command wakes
                // them, as they would from the coordinator's.
                let d = decision.ok_or(RunError::NoDecision { seq })?;
                self.barrier.decide(&d.into());
            }
            let wake = if group == 0 {
                Wake::Everyone
            } else {
                Wake::Group(group)
            };
            let woken = plans.iter().filter(|p| remote::woken(p, op, round)).count();
            let cmd = Command {
                seq,
                op,
                step,
                stage,
                round,
            };
            self.barrier.send(cmd, wake, woken as u32);
            self.commands += 1;
            if self.commands.is_multiple_of(1000) {
                let n = self.commands;
                s.board.session(&s.id, |st| st.commands = n);
            }
            if !self.wait(s, rx, last, op == Op::Exit)? {
                return Ok(false);
            }
            let mut up = (Vec::new(), Vec::new());
            for sub in &outputs {
                while let Some(tag) = sub.take_any(&mut buf, Duration::ZERO)? {
                    up.0.push(Sample::new(tag.source, tag.step, tag.stage, &buf));
                }
            }
            while let Some(tag) = records.take_any(&mut buf, Duration::ZERO)? {
                up.1.push(Sample::new(tag.source, tag.step, tag.stage, &buf));
            }
            s.put(&Up::Done {
                seq,
                outputs: up.0,
                records: up.1,
                reports: if reports {
                    self.reports(&plans, round)
                } else {
                    Vec::new()
                },
                step_events: if op == Op::Decide {
                    self.step_events()
                } else {
                    Vec::new()
                },
            });
            if op == Op::Exit {
                return Ok(true);
            }
        }
    }

    /// The barrier-slot reports of the participants whose derivative round `round` was (the
    /// last stage of an attempt), in run-index order: what the relay writes into their slots
    /// on the coordinator's barrier.
    fn reports(&self, plans: &[Plan], round: u32) -> Vec<Report> {
        let slots = self.configs.iter().map(|c| c.index + 1).max().unwrap_or(0);
        let mut parts = vec![0.0; slots];
        let (mut next, mut crossing) = (vec![None; slots], vec![None; slots]);
        self.barrier.reports(&mut parts);
        self.barrier.next_events(&mut next, &mut crossing);
        (self.configs.iter().zip(plans))
            .filter(|(_, p)| p.derivative_round == round as usize)
            .map(|(c, _)| {
                let i = c.index;
                Report::new(i as u32, parts[i], next[i], crossing[i])
            })
            .collect()
    }

    /// The run indices of this host's participants that reported a step event with the
    /// decide just done, in run-index order.
    fn step_events(&self) -> Vec<u32> {
        let slots = self.configs.iter().map(|c| c.index + 1).max().unwrap_or(0);
        let mut flags = vec![false; slots];
        self.barrier.step_events(&mut flags);
        (self.configs.iter())
            .filter(|c| flags[c.index])
            .map(|c| c.index as u32)
            .collect()
    }

    /// The participant with run index `i`.
    fn name_of(&self, i: usize) -> String {
        self.configs.iter().find(|c| c.index == i).map_or_else(
            || format!("participant {i}"),
            |c| c.participant.name.clone(),
        )
    }

    /// Waits for the participants to complete the command just sent: `Ok(false)` when the relay stopped or
    /// went away meanwhile, an error when a participant failed. At the exit command
    /// (`leaving`) a participant exits right after acknowledging it, so an exit ends the wait
    /// only when all of them have exited.
    fn wait(
        &mut self,
        s: &Session,
        rx: &Receiver<Input>,
        last: &mut Instant,
        leaving: bool,
    ) -> Result<bool, RunError> {
        let children = &mut self.children;
        let mut stopped = false;
        let mut gone = false;
        let waited = self.barrier.wait_round(
            Instant::now() + Duration::from_secs(24 * 3600),
            Duration::from_millis(100),
            || {
                loop {
                    match rx.try_recv() {
                        Ok(input) => {
                            if !s.take_in(&input, last, &mut gone) {
                                stopped = true;
                            }
                        }
                        Err(std::sync::mpsc::TryRecvError::Empty) => break,
                        Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                            stopped = true;
                            break;
                        }
                    }
                }
                if s.silence(*last, gone) {
                    stopped = true;
                }
                let exits = if leaving {
                    children.list.iter_mut().all(|c| c.poll_exit().is_some())
                } else {
                    children.any_exited()
                };
                !stopped && !exits
            },
        );
        match waited {
            RoundWait::Done => Ok(true),
            _ if stopped => Ok(false),
            RoundWait::Interrupted if leaving => Ok(true),
            RoundWait::Failed(i) => {
                std::thread::sleep(Duration::from_millis(100));
                let k = self.configs.iter().position(|c| c.index == i).unwrap_or(0);
                Err(RunError::Failed {
                    name: self.name_of(i),
                    stderr: self.children.list[k].stderr_tail(3).trim().to_string(),
                })
            }
            _ => {
                std::thread::sleep(Duration::from_millis(100));
                let k = self.children.first_exited().unwrap_or(0);
                let c = &self.children.list[k];
                Err(RunError::Exited {
                    name: c.name.clone(),
                    stderr: c.stderr_tail(3).trim().to_string(),
                })
            }
        }
    }

    fn finish(mut self) {
        self.barrier.stop_all();
        self.children
            .reap(Instant::now() + Duration::from_millis(300));
        self.children.kill_all();
        self.children.remove_empty_logs();
        let _ = cosync_runtime::transport::remove_dead_nodes(&self.dir.location);
        self.dir.remove();
    }
}
