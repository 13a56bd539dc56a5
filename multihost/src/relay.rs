//! `coordinator __relay`: the coordinator's side of one remote host. It is one
//! child of the coordinator's run standing for every participant placed on that host: it
//! answers their handshakes (one line, their hellos), holds their ends of the barrier and of
//! iceoryx2, and is woken for every round any of them is woken for. At each such command it
//! sends one Zenoh message down with the samples they read from other hosts (each source
//! once), and publishes here, with the same tags, what comes back (the outputs other hosts
//! read, and the records) before it reports the command done for the participants it woke.
//! The host computes; the relay only moves bits, so a split run is bit-identical to a local
//! one.

use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use cosync_core::clock::{Command, SETUP_SEQ, Wake};
use cosync_core::schedule::Plan;
use cosync_runtime::agent::AgentError;
use cosync_runtime::barrier::BarrierClient;
use cosync_runtime::barrier::OpenError;
use cosync_runtime::plane::DataError;
use cosync_runtime::plane::WaitEnd;
use cosync_runtime::plane::{ControlPlane, DataPlane};
use cosync_runtime::protocol::{AgentConfig, Hello, RunInfoError, Start};
use cosync_runtime::transport::Transport;
use cosync_runtime::wire::{ConfigError, StartLineError};

use std::sync::Arc;

use crate::remote::{self, Assignment, Channel, Down, Key, KeyError, Up};
use crate::seal::{self, Frame, Opened, Opener, Sealer};
use crate::zenoh_link::{Link, LinkError};

mod forward;
use forward::Forward;

/// The host a relay stands for and its participants (`coordinator __relay`'s options).
#[derive(Debug, Clone)]
pub struct RelayOptions {
    /// The host's name in the topology.
    pub host: String,
    /// The host daemon's Zenoh endpoint.
    pub connect: String,
    pub key_file: PathBuf,
    /// Where to write the relay's counters (JSON) at the end.
    pub counters: PathBuf,
    /// Run indices of the participants placed on the host, comma-separated, ascending; one
    /// configuration line for each arrives on stdin.
    pub members: String,
    /// Those of them whose outputs are read on other hosts.
    pub forward: String,
}

/// Why a relay stopped. Each names the host (`host NAME (ENDPOINT)`) where one is involved.
#[derive(Debug, thiserror::Error)]
pub enum RelayError {
    #[error("bad index list {list:?}")]
    BadIndexList { list: String },
    #[error("reading the configuration: {0}")]
    ReadConfig(#[source] std::io::Error),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("configuration of participant {got} where {expected} was expected")]
    WrongConfig { got: usize, expected: usize },
    #[error("no participants")]
    NoParticipants,
    #[error("no link")]
    NoLink,
    #[error("no barrier")]
    NoBarrier,
    #[error(transparent)]
    Key(#[from] KeyError),
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error("connecting to {host}: {source}")]
    Connect { host: String, source: LinkError },
    /// Sending to the host failed.
    #[error("{host}: {source}")]
    Send { host: String, source: LinkError },
    #[error(
        "{host} answered with a challenge this coordinator's key {} does not verify: the coordinator does not hold this host's key (or another party answered)",
        key_file.display()
    )]
    ForgedChallenge { host: String, key_file: PathBuf },
    #[error("{host} did not answer the challenge in time")]
    NoChallenge { host: String },
    #[error("{host} did not answer {what} in time")]
    NoAnswer { host: String, what: String },
    #[error("{host} is gone: its Zenoh session closed while waiting for {what}")]
    Closed { host: String, what: String },
    #[error("{host} is gone: no sign of it for {silent_s:.1} s while waiting for {what}")]
    Silent {
        host: String,
        silent_s: f64,
        what: String,
    },
    #[error("{host}: a message was lost (expected number {expected}, got {got})")]
    Lost {
        host: String,
        expected: u64,
        got: u64,
    },
    /// The host refused or failed to start the participants; `message` is its own.
    #[error("{host} refused the participants: {message}")]
    Refused { host: String, message: String },
    /// The host reported a failure; `message` is its own.
    #[error("on {host}: {message}")]
    FailedOn { host: String, message: String },
    /// The host reported a failure at command `what`; `message` is its own.
    #[error("on {host} at {what}: {message}")]
    FailedAt {
        host: String,
        what: String,
        message: String,
    },
    #[error("{host}: unexpected {got:?}")]
    Unexpected { host: String, got: Box<Up> },
    #[error("{host} sent {got:?} between commands")]
    BetweenCommands { host: String, got: Box<Up> },
    #[error("{host} at {what}: reports of participants {got:?} where {expected:?} were due")]
    Reports {
        host: String,
        what: String,
        expected: Vec<u32>,
        got: Vec<u32>,
    },
    #[error("{host} sent a sample of participant {participant}, which it does not run")]
    ForeignSample { host: String, participant: u32 },
    #[error("hello: {0}")]
    Hello(#[source] serde_json::Error),
    #[error(transparent)]
    Json(serde_json::Error),
    #[error("writing the hellos: {0}")]
    WriteHellos(#[source] std::io::Error),
    #[error("reading start: {0}")]
    ReadStart(#[source] std::io::Error),
    #[error("start line: {0}")]
    StartLine(#[source] StartLineError),
    #[error(transparent)]
    Agent(#[from] AgentError),
    #[error(transparent)]
    RunInfo(#[from] RunInfoError),
    #[error(transparent)]
    Barrier(#[from] OpenError),
    #[error(transparent)]
    Data(#[from] DataError),
    #[error("protocol: expected {expected:?}, the coordinator sent {got:?}")]
    Sequence { expected: Command, got: Command },
}

fn indices(list: &str) -> Result<Vec<usize>, RelayError> {
    list.split(',')
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse().map_err(|_| RelayError::BadIndexList {
                list: list.to_string(),
            })
        })
        .collect()
}

/// The relay's main: exit code 0, 1 (failed run) or 2 (refused before it ran).
pub fn main(args: &RelayOptions) -> u8 {
    let configs = match read_configs(args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("relay to host {}: error: {e}", args.host);
            return 2;
        }
    };
    let forward = indices(&args.forward).unwrap_or_default();
    let mut relay = Relay {
        args,
        configs: &configs,
        forward,
        session: remote::fresh_id(),
        counts: Counts::default(),
        remote: None,
        barriers: Vec::new(),
        down: None,
        inbox: None,
    };
    let result = relay.serve();
    relay.write_counters();
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("relay to host {}: error: {e}", args.host);
            if let Some(b) = relay.barriers.first() {
                b.fail();
            }
            if let Some(down) = &relay.down {
                let _ = down.send(&Down::Stop);
            }
            1
        }
    }
}

/// One configuration line per member, in the order of `--members`.
fn read_configs(args: &RelayOptions) -> Result<Vec<AgentConfig>, RelayError> {
    let members = indices(&args.members)?;
    let mut stdin = std::io::stdin().lock();
    let mut configs = Vec::with_capacity(members.len());
    for &m in &members {
        let mut line = String::new();
        stdin.read_line(&mut line).map_err(RelayError::ReadConfig)?;
        let c = AgentConfig::from_line(&line)?;
        if c.index != m {
            return Err(RelayError::WrongConfig {
                got: c.index,
                expected: m,
            });
        }
        configs.push(c);
    }
    if configs.is_empty() {
        return Err(RelayError::NoParticipants);
    }
    Ok(configs)
}

/// What crossed the link, for summary.json.
#[derive(Default)]
struct Counts {
    /// Samples sent down (outputs of other hosts read there).
    sent: u64,
    /// Outputs received (read on other hosts).
    received: u64,
    records: u64,
    /// Commands forwarded (one Zenoh round trip each).
    exchanges: u64,
}

struct Relay<'a> {
    args: &'a RelayOptions,
    configs: &'a [AgentConfig],
    forward: Vec<usize>,
    session: String,
    counts: Counts,
    /// (pids, network namespace, hostname) of the remote participants.
    remote: Option<(Vec<u32>, String, String)>,
    /// One barrier client per member: the relay reports each one's completions.
    barriers: Vec<BarrierClient>,
    /// The sealed down direction, once the keys are derived.
    down: Option<Arc<Channel>>,
    /// The up direction: what the host sends, opened.
    inbox: Option<Inbox>,
}

/// The receiving side of a session: every message on the up key is opened here, and only
/// an authentic one counts (as a message, and as a sign of life).
struct Inbox {
    link: Arc<Link>,
    up: String,
    gone_key: String,
    host: String,
    opener: Opener,
    last: Instant,
    /// When the daemon's liveliness token was withdrawn (anyone can withdraw a token of that
    /// name, so only silence after it counts).
    gone_at: Option<Instant>,
}

impl Inbox {
    /// The next authentic message other than a beat, waiting at most `within`; an error when
    /// the host is gone: silent for [`remote::SILENCE`], or for [`remote::GONE_GRACE`] after
    /// its token was withdrawn, or a message of it was lost. `what` is what was awaited.
    fn poll(&mut self, within: Duration, what: &str) -> Result<Option<Up>, RelayError> {
        let deadline = Instant::now() + within;
        // At most this many frames per call: a flood of garbage cannot keep the caller here.
        let mut budget = 10_000;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let got = self.link.recv(left.min(remote::BEAT));
            if let Some((key, bytes)) = &got {
                budget -= 1;
                if *key == self.gone_key {
                    self.gone_at.get_or_insert_with(Instant::now);
                } else if *key == self.up {
                    match self.open(bytes)? {
                        Some(Up::Beat) | None => {}
                        Some(m) => return Ok(Some(m)),
                    }
                }
            }
            if let Some(at) = self.gone_at
                && self.last < at
                && at.elapsed() > remote::GONE_GRACE
            {
                return Err(RelayError::Closed {
                    host: self.host.clone(),
                    what: what.to_string(),
                });
            }
            let silent = self.last.elapsed();
            if silent > remote::SILENCE {
                return Err(RelayError::Silent {
                    host: self.host.clone(),
                    silent_s: silent.as_secs_f64(),
                    what: what.to_string(),
                });
            }
            // Drain what is queued; then stop at the deadline.
            if (got.is_none() || budget <= 0) && Instant::now() >= deadline {
                return Ok(None);
            }
        }
    }

    /// Opens one frame of the up key: the message, or `None` for one that is ignored.
    fn open(&mut self, bytes: &[u8]) -> Result<Option<Up>, RelayError> {
        let Some(Frame::Sealed(sealed)) = seal::parse(bytes) else {
            self.opener.reject();
            return Ok(None);
        };
        match self.opener.open(&sealed) {
            Opened::Message(plain) => match remote::decode::<Up>(&plain) {
                Some(m) => {
                    self.last = Instant::now();
                    self.gone_at = None;
                    Ok(Some(m))
                }
                None => {
                    self.opener.reject();
                    Ok(None)
                }
            },
            Opened::Rejected => Ok(None),
            Opened::Lost { expected, got } => Err(RelayError::Lost {
                host: self.host.clone(),
                expected,
                got,
            }),
        }
    }
}

/// The coordinator-side ports of the host's participants.
struct Ports<P, S> {
    /// Output publishers of the members other hosts read, by run index.
    outputs: BTreeMap<u32, P>,
    /// Record publishers, by run index.
    records: BTreeMap<u32, P>,
    /// One subscriber per source on another host that some member reads.
    inputs: Vec<S>,
}

impl Relay<'_> {
    fn host(&self) -> String {
        format!("host {} ({})", self.args.host, self.args.connect)
    }

    fn put(&self, m: &Down) -> Result<(), RelayError> {
        let down = self.down.as_ref().ok_or(RelayError::NoLink)?;
        down.send(m).map_err(|source| RelayError::Send {
            host: self.host(),
            source,
        })
    }

    /// The next message of the host; errors when the host is gone or `deadline` passes.
    /// `what` says what was awaited, for the message.
    fn next(&mut self, deadline: Option<Instant>, what: &str) -> Result<Up, RelayError> {
        let host = self.host();
        let inbox = self.inbox.as_mut().ok_or(RelayError::NoLink)?;
        loop {
            if let Some(m) = inbox.poll(remote::BEAT, what)? {
                return Ok(m);
            }
            if deadline.is_some_and(|d| Instant::now() > d) {
                return Err(RelayError::NoAnswer {
                    host,
                    what: what.to_string(),
                });
            }
        }
    }

    /// Connects, waits for a challenge that the host key verifies (resending `Open` each
    /// second), derives the session's keys, and hands over the assignment sealed; the host's
    /// hellos.
    fn open_session(&mut self) -> Result<Vec<Hello>, RelayError> {
        let key = Key::read(&self.args.key_file)?;
        let (host, session) = (self.args.host.clone(), self.session.clone());
        let mut link = Link::connect(&self.args.connect).map_err(|source| RelayError::Connect {
            host: self.host(),
            source,
        })?;
        let up = remote::up_key(&host, &session);
        link.subscribe(&up)
            .and_then(|_| link.watch_alive(&remote::host_alive_key(&host)))
            .and_then(|_| link.declare_alive(&remote::session_alive_key(&host, &session)))?;
        let link = Arc::new(link);
        let mut relay_nonce = [0u8; seal::NONCE];
        remote::random(&mut relay_nonce);
        let down_key = remote::down_key(&host, &session);
        let started = Instant::now();
        let mut forged_at: Option<Instant> = None;
        let mut asked = None::<Instant>;
        let host_nonce = loop {
            if asked.is_none_or(|t| t.elapsed() > Duration::from_secs(1)) {
                link.put(&down_key, seal::open_frame(&relay_nonce))
                    .map_err(|source| RelayError::Send {
                        host: self.host(),
                        source,
                    })?;
                asked = Some(Instant::now());
            }
            if let Some((k, bytes)) = link.recv(Duration::from_millis(100))
                && k == up
                && let Some(Frame::Challenge {
                    relay,
                    host: hn,
                    tag,
                }) = seal::parse(&bytes)
                && relay == relay_nonce
            {
                if seal::challenge_is_genuine(&key.0, &host, &session, &relay, &hn, &tag) {
                    break hn;
                }
                // Not made with this key: the host holds another one, or someone else
                // answered first; a genuine challenge may still come.
                forged_at.get_or_insert_with(Instant::now);
            }
            if forged_at.is_some_and(|t| t.elapsed() > Duration::from_secs(1)) {
                return Err(RelayError::ForgedChallenge {
                    host: self.host(),
                    key_file: self.args.key_file.clone(),
                });
            }
            if started.elapsed() > Duration::from_secs(10) {
                return Err(RelayError::NoChallenge { host: self.host() });
            }
        };
        let keys = seal::derive(&key.0, &host, &session, &relay_nonce, &host_nonce);
        let down = Channel::new(link.clone(), down_key, Sealer::new(&keys.down));
        self.inbox = Some(Inbox {
            link,
            up,
            gone_key: format!(
                "{}{}",
                remote::host_alive_key(&host),
                crate::zenoh_link::GONE
            ),
            host: self.host(),
            opener: Opener::new(&keys.up),
            last: Instant::now(),
            gone_at: None,
        });
        // The coordinator's run secret and shared-memory paths stay here: the host gets the
        // participants and the run's parameters only.
        let assignment = Assignment {
            configs: self
                .configs
                .iter()
                .map(|c| {
                    let mut shipped = c.clone();
                    shipped.run.secret = "0".repeat(32);
                    shipped.run.barrier = String::new();
                    shipped.to_line()
                })
                .collect(),
            forward: self.forward.clone(),
        };
        let plain = remote::encode(&assignment);
        down.send_with(|s| s.seal_auth(&relay_nonce, &host_nonce, &plain))
            .map_err(|source| RelayError::Send {
                host: self.host(),
                source,
            })?;
        down.beat(Down::Beat);
        self.down = Some(down);
        let within = Some(Instant::now() + Duration::from_secs(30));
        loop {
            match self.next(within, "the hellos")? {
                Up::Accepted => continue,
                Up::Hello {
                    lines,
                    pids,
                    netns,
                    hostname,
                } if lines.len() == self.configs.len() => {
                    self.remote = Some((pids, netns, hostname));
                    return lines
                        .iter()
                        .map(|l| Hello::from_line(l).map_err(RelayError::Hello))
                        .collect();
                }
                Up::Refused { message } | Up::Failed { message } => {
                    return Err(RelayError::Refused {
                        host: self.host(),
                        message,
                    });
                }
                other => {
                    return Err(RelayError::Unexpected {
                        host: self.host(),
                        got: Box::new(other),
                    });
                }
            }
        }
    }

    /// The handshake with the coordinator on the members' behalf: their hellos as one line,
    /// then one start line each, which go on to the host.
    fn handshake(&mut self, hellos: Vec<Hello>) -> Result<Vec<Start>, RelayError> {
        let mut answered = Vec::with_capacity(hellos.len());
        for (mut hello, c) in hellos.into_iter().zip(self.configs) {
            hello.secret = c.run.secret.clone();
            answered.push(hello.to_line());
        }
        let line = serde_json::to_string(&answered).map_err(RelayError::Json)?;
        let mut out = std::io::stdout().lock();
        writeln!(out, "{line}")
            .and_then(|_| out.flush())
            .map_err(RelayError::WriteHellos)?;
        drop(out);
        let mut lines = Vec::new();
        let mut starts = Vec::new();
        let mut stdin = std::io::stdin().lock();
        for _ in self.configs {
            let mut line = String::new();
            stdin.read_line(&mut line).map_err(RelayError::ReadStart)?;
            starts.push(Start::from_line(&line).map_err(RelayError::StartLine)?);
            lines.push(line.trim_end().to_string());
        }
        self.put(&Down::Start { lines })?;
        Ok(starts)
    }

    fn serve(&mut self) -> Result<(), RelayError> {
        let first = &self.configs[0];
        cosync_runtime::agent::bind_to_coordinator(first.run.coordinator_pid)?;
        let hellos = self.open_session()?;
        let starts = self.handshake(hellos)?;

        // The members' own ends of the coordinator's planes.
        let run = first.run.run_id()?;
        let secret = first.run.secret_words()?;
        for c in self.configs {
            let b = BarrierClient::open(std::path::Path::new(&c.run.barrier), secret, c.index)?;
            self.barriers.push(b);
        }
        let node = format!("relay-{}-{}", self.args.host, std::process::id());
        let plane = Transport::participant(&first.run.location, &node, run)?;
        let ports = self.ports(&plane, &starts)?;
        match self.next(Some(Instant::now() + Duration::from_secs(30)), "setup")? {
            Up::Done { seq: SETUP_SEQ, .. } => {}
            Up::Failed { message } => {
                return Err(RelayError::FailedOn {
                    host: self.host(),
                    message,
                });
            }
            other => {
                return Err(RelayError::Unexpected {
                    host: self.host(),
                    got: Box::new(other),
                });
            }
        }
        self.done_by(|_| true, SETUP_SEQ);

        let plans: Vec<Plan> = starts.iter().map(|s| s.plan.clone()).collect();
        let rounds: Vec<u32> = (1..=starts[0].rounds)
            .filter(|&r| {
                plans
                    .iter()
                    .any(|p| p.wake_rounds().contains(&(r as usize)))
            })
            .collect();
        let mut relay = Forward {
            ports: &ports,
            plans: &plans,
            slice: Duration::from_secs_f64(first.run.wait_slice_s.clamp(0.01, 10.0)),
            buf: Vec::new(),
            decision: None,
        };
        let exit = if starts[0].method.is_adaptive() || starts[0].events {
            self.attempts(&mut relay, &starts[0], &rounds)?
        } else {
            self.fixed_steps(&mut relay, &starts[0], &rounds)?
        };
        let Some(exit) = exit else {
            let _ = self.put(&Down::Stop);
            return Ok(());
        };
        drop((ports, plane));
        self.done_by(|_| true, exit.seq);
        Ok(())
    }

    /// The coordinator-side ports: outputs other hosts read, every member's records, and
    /// one subscription per outside source the members read.
    #[allow(clippy::type_complexity)]
    fn ports(
        &self,
        plane: &Transport,
        starts: &[Start],
    ) -> Result<
        Ports<<Transport as DataPlane>::Publisher, <Transport as DataPlane>::Subscriber>,
        RelayError,
    > {
        let members: Vec<usize> = self.configs.iter().map(|c| c.index).collect();
        let mut ports = Ports {
            outputs: BTreeMap::new(),
            records: BTreeMap::new(),
            inputs: Vec::new(),
        };
        let mut sources: Vec<usize> = Vec::new();
        for (c, start) in self.configs.iter().zip(starts) {
            let i = c.index as u32;
            if self.forward.contains(&c.index) {
                ports.outputs.insert(i, plane.publisher(&start.output, i)?);
            }
            ports.records.insert(i, plane.publisher(&start.records, i)?);
            for (w, &src) in start.inputs.iter().zip(&c.participant.inputs) {
                if members.contains(&src) || sources.contains(&src) {
                    continue;
                }
                sources.push(src);
                ports.inputs.push(plane.subscriber(&w.service, &w.source)?);
            }
        }
        Ok(ports)
    }

    /// Waits for command `cmd`; false when the coordinator asked everyone to stop.
    fn await_command(
        &mut self,
        cmd: Command,
        wake: Wake,
        slice: Duration,
    ) -> Result<bool, RelayError> {
        let pid = self.configs[0].run.coordinator_pid;
        let host_name = self.host();
        let inbox = self.inbox.as_mut().ok_or(RelayError::NoLink)?;
        let barrier = self.barriers.first().ok_or(RelayError::NoBarrier)?;
        let got = barrier.wait_for(wake.group(), cmd.seq, slice, || {
            // Beats arrive while waiting: they are signs of life; a silent host is given up.
            match inbox.poll(Duration::ZERO, "the coordinator's next command")? {
                None => {}
                Some(Up::Failed { message }) => {
                    return Err(RelayError::FailedOn {
                        host: host_name.clone(),
                        message,
                    });
                }
                Some(other) => {
                    return Err(RelayError::BetweenCommands {
                        host: host_name.clone(),
                        got: Box::new(other),
                    });
                }
            }
            Ok(cosync_runtime::agent::bind_to_coordinator(pid)?)
        });
        match got {
            Ok(got) if got.seq == cmd.seq && got.op == cmd.op => Ok(true),
            Ok(got) => Err(RelayError::Sequence { expected: cmd, got }),
            Err(WaitEnd::Stopped) => Ok(false),
            Err(WaitEnd::Abandoned(why)) => Err(why),
        }
    }

    /// Reports `seq` done for each member `woken` selects (by position).
    fn done_by(&self, woken: impl Fn(usize) -> bool, seq: u64) {
        for (i, b) in self.barriers.iter().enumerate() {
            if woken(i) {
                b.done(seq);
            }
        }
    }

    fn write_counters(&self) {
        let (pids, netns, hostname) = self.remote.clone().unwrap_or_default();
        let participants: serde_json::Map<String, serde_json::Value> = self
            .configs
            .iter()
            .enumerate()
            .map(|(k, c)| {
                (
                    c.participant.name.clone(),
                    serde_json::json!({
                        "pid": pids.get(k).copied().unwrap_or(0),
                        "netns": netns,
                        "hostname": hostname,
                    }),
                )
            })
            .collect();
        let v = serde_json::json!({
            "host": self.args.host,
            "connect": self.args.connect,
            "samples_sent": self.counts.sent,
            "samples_received": self.counts.received,
            "records_received": self.counts.records,
            "exchanges": self.counts.exchanges,
            // Frames on the host's key that were ignored: replayed, injected or garbage.
            "frames_ignored": self.inbox.as_ref().map_or(0, |i| i.opener.rejected),
            "participants": participants,
        });
        let _ = std::fs::write(&self.args.counters, format!("{v}\n"));
    }
}
