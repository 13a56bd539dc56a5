//! `coordinator __relay` (issue #13): the coordinator's side of a participant placed on another
//! host. It is a participant of the coordinator's run like any agent (stdin/stdout handshake,
//! the futex barrier, iceoryx2 ports: the participant's own), and forwards over Zenoh what
//! the participant would read and publish: at each command it is woken for, the samples its
//! inputs received since the last one go down with the command, and what the remote
//! participant published (outputs, records) comes back and is published here with the same
//! tags before the command is reported done. The remote participant computes; the relay only
//! moves bits, so a split run is bit-identical to a local one.

use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use cosync_core::clock::{Clock, Command, Op, SETUP_SEQ, Wake};
use cosync_core::rk4::Rk4;
use cosync_runtime::barrier::{BarrierClient, WaitEnd};
use cosync_runtime::plane::{ControlPlane, DataPlane, Publish, Take};
use cosync_runtime::protocol::{AgentConfig, Hello, Start};
use cosync_runtime::transport::Transport;

use crate::remote::{self, Down, Key, Sample, Up};
use crate::zenoh_link::Link;

#[derive(clap::Args, Debug)]
pub struct RelayArgs {
    /// The host's name in the topology.
    #[arg(long)]
    pub host: String,
    /// The host daemon's Zenoh endpoint.
    #[arg(long)]
    pub connect: String,
    #[arg(long)]
    pub key_file: PathBuf,
    /// Where to write the relay's counters (JSON) at the end.
    #[arg(long)]
    pub counters: PathBuf,
}

/// Why a relay stopped.
#[derive(Debug, thiserror::Error)]
pub enum RelayError {
    #[error("{0}")]
    Msg(String),
}

fn msg(s: impl Into<String>) -> RelayError {
    RelayError::Msg(s.into())
}

/// The relay's main: exit code 0, 1 (failed run) or 2 (refused before it ran).
pub fn main(args: &RelayArgs) -> u8 {
    let mut line = String::new();
    if std::io::stdin().lock().read_line(&mut line).is_err() {
        eprintln!("relay: error: reading the configuration");
        return 2;
    }
    let config = match AgentConfig::from_line(&line) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("relay: error: {e}");
            return 2;
        }
    };
    let name = config.participant.name.clone();
    let mut relay = Relay {
        args,
        config: &config,
        link: None,
        session: remote::fresh_id(),
        sent: 0,
        received: 0,
        remote: None,
        barrier: None,
        last_beat: Instant::now(),
    };
    let result = relay.serve();
    relay.write_counters();
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("{name}: error: {e}");
            if let Some(b) = &relay.barrier {
                b.fail();
            }
            if let Some(link) = &relay.link {
                let _ = link.put(
                    &remote::down_key(&args.host, &relay.session),
                    remote::encode(&Down::Stop),
                );
            }
            1
        }
    }
}

struct Relay<'a> {
    args: &'a RelayArgs,
    config: &'a AgentConfig,
    link: Option<Link>,
    session: String,
    sent: u64,
    received: u64,
    /// (pid, network namespace, hostname) of the remote participant.
    remote: Option<(u32, String, String)>,
    barrier: Option<BarrierClient>,
    last_beat: Instant,
}

impl Relay<'_> {
    fn host(&self) -> String {
        format!("host {} ({})", self.args.host, self.args.connect)
    }

    fn put(&self, m: &Down) -> Result<(), RelayError> {
        let link = self.link.as_ref().ok_or_else(|| msg("no link"))?;
        link.put(
            &remote::down_key(&self.args.host, &self.session),
            remote::encode(m),
        )
        .map_err(|e| msg(format!("{}: {e}", self.host())))
    }

    /// The next message of the host; errors when the host is silent for [`remote::SILENCE`]
    /// or `deadline` passes. `what` says what was awaited, for the message.
    fn next(&mut self, deadline: Option<Instant>, what: &str) -> Result<Up, RelayError> {
        let up = remote::up_key(&self.args.host, &self.session);
        loop {
            let link = self.link.as_ref().ok_or_else(|| msg("no link"))?;
            if let Some((key, bytes)) = link.recv(remote::BEAT) {
                if key == up {
                    self.last_beat = Instant::now();
                    if let Some(m) = remote::decode::<Up>(&bytes) {
                        return Ok(m);
                    }
                } else {
                    self.last_beat = Instant::now();
                }
            }
            let silent = self.last_beat.elapsed();
            if silent > remote::SILENCE {
                return Err(msg(format!(
                    "{} is gone: no sign of it for {:.1} s while waiting for {what}",
                    self.host(),
                    silent.as_secs_f64()
                )));
            }
            if deadline.is_some_and(|d| Instant::now() > d) {
                return Err(msg(format!(
                    "{} did not answer {what} in time",
                    self.host()
                )));
            }
        }
    }

    fn serve(&mut self) -> Result<(), RelayError> {
        let config = self.config;
        cosync_runtime::agent::bind_to_coordinator(config.run.coordinator_pid)
            .map_err(|e| msg(e.to_string()))?;
        let key = Key::read(&self.args.key_file).map_err(|e| msg(e.to_string()))?;
        let mut link = Link::connect(&self.args.connect)
            .map_err(|e| msg(format!("connecting to {}: {e}", self.host())))?;
        link.subscribe(&remote::up_key(&self.args.host, &self.session))
            .and_then(|_| link.subscribe(&remote::beat_key(&self.args.host)))
            .map_err(|e| msg(e.to_string()))?;
        link.beat(
            remote::down_key(&self.args.host, &self.session),
            remote::encode(&Down::Beat),
            remote::BEAT,
        );
        self.link = Some(link);
        self.last_beat = Instant::now();
        let soon = || Some(Instant::now() + Duration::from_secs(10));
        // The coordinator's run secret and shared-memory paths stay here: the host gets the
        // participant and the run's parameters only.
        let mut shipped = config.clone();
        shipped.run.secret = "0".repeat(32);
        shipped.run.barrier = String::new();
        let shipped = shipped.to_line();
        // Challenge, answer.
        let nonce = loop {
            self.put(&Down::Open)?;
            match self.next(soon(), "the challenge")? {
                Up::Challenge { nonce } => break nonce,
                Up::Refused { message } => {
                    return Err(msg(format!("{} refused: {message}", self.host())));
                }
                _ => continue,
            }
        };
        let mac = remote::hex(&key.mac(&self.args.host, &self.session, &nonce, &shipped));
        self.put(&Down::Auth {
            mac,
            config: shipped,
        })?;
        let hello = match self.next(Some(Instant::now() + Duration::from_secs(30)), "the hello")? {
            Up::Hello {
                line,
                pid,
                netns,
                hostname,
            } => {
                self.remote = Some((pid, netns, hostname));
                line
            }
            Up::Refused { message } | Up::Failed { message } => {
                return Err(msg(format!(
                    "{} refused the participant: {message}",
                    self.host()
                )));
            }
            other => return Err(msg(format!("{}: unexpected {other:?}", self.host()))),
        };
        let mut hello = Hello::from_line(&hello).map_err(|e| msg(format!("hello: {e}")))?;
        hello.secret = config.run.secret.clone();
        let mut out = std::io::stdout().lock();
        writeln!(out, "{}", hello.to_line())
            .and_then(|_| out.flush())
            .map_err(|e| msg(format!("writing hello: {e}")))?;
        drop(out);
        let mut line = String::new();
        std::io::stdin()
            .lock()
            .read_line(&mut line)
            .map_err(|e| msg(format!("reading start: {e}")))?;
        let start = Start::from_line(&line).map_err(|e| msg(format!("start line: {e}")))?;
        self.put(&Down::Start {
            line: line.trim_end().to_string(),
        })?;

        // The participant's own ends of the coordinator's planes.
        let run = config.run.run_id().map_err(|e| msg(e.to_string()))?;
        let secret = config.run.secret_words().map_err(|e| msg(e.to_string()))?;
        let barrier = BarrierClient::open(
            std::path::Path::new(&config.run.barrier),
            secret,
            config.index,
        )
        .map_err(|e| msg(e.to_string()))?;
        let node = format!("{}-relay-{}", config.participant.name, std::process::id());
        let plane =
            Transport::new(&config.run.location, &node, run).map_err(|e| msg(e.to_string()))?;
        let output = plane
            .publisher(&start.output, config.index as u32)
            .map_err(|e| msg(e.to_string()))?;
        let record = plane
            .publisher(&start.records, config.index as u32)
            .map_err(|e| msg(e.to_string()))?;
        let inputs = start
            .inputs
            .iter()
            .map(|w| plane.subscriber(&w.service, &w.source))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| msg(e.to_string()))?;
        match self.next(Some(Instant::now() + Duration::from_secs(30)), "setup")? {
            Up::Done { seq: SETUP_SEQ, .. } => {}
            Up::Failed { message } => return Err(msg(format!("on {}: {message}", self.host()))),
            other => return Err(msg(format!("{}: unexpected {other:?}", self.host()))),
        }
        barrier.done(SETUP_SEQ);
        self.barrier = Some(barrier);

        let clock = Clock::new(Rk4, config.steps, start.rounds, config.h);
        let mut commands: Vec<(Command, Wake)> = Vec::new();
        if start.plan.level == 0 {
            commands.push(clock.prime());
        }
        let slice = Duration::from_secs_f64(config.run.wait_slice_s.clamp(0.01, 10.0));
        let mut buf = Vec::new();
        let all = commands
            .into_iter()
            .chain(
                clock
                    .rounds_of(&start.plan)
                    .map(|r| (r.command(), r.wake())),
            )
            .chain(std::iter::once((clock.exit(), Wake::Everyone)));
        for (cmd, wake) in all {
            let pid = config.run.coordinator_pid;
            let last_beat = &mut self.last_beat;
            let link = self.link.as_ref().ok_or_else(|| msg("no link"))?;
            let host_name = format!("host {} ({})", self.args.host, self.args.connect);
            let barrier = self.barrier.as_ref().ok_or_else(|| msg("no barrier"))?;
            let got = barrier.wait_for(wake.group(), cmd.seq, slice, || {
                // Beats arrive while waiting: count them, and give up on a silent host.
                while let Some((_, bytes)) = link.recv(Duration::ZERO) {
                    let _ = bytes;
                    *last_beat = Instant::now();
                }
                if last_beat.elapsed() > remote::SILENCE {
                    return Err(format!(
                        "{host_name} is gone: no sign of it for {:.1} s",
                        last_beat.elapsed().as_secs_f64()
                    ));
                }
                cosync_runtime::agent::bind_to_coordinator(pid).map_err(|e| e.to_string())
            });
            let got = match got {
                Ok(c) => c,
                Err(WaitEnd::Stopped) => {
                    let _ = self.put(&Down::Stop);
                    return Ok(());
                }
                Err(WaitEnd::Abandoned(why)) => return Err(msg(why)),
            };
            if got.seq != cmd.seq || got.op != cmd.op {
                return Err(msg(format!(
                    "protocol: expected {cmd:?}, the coordinator sent {got:?}"
                )));
            }
            let mut samples = Vec::new();
            for (port, input) in inputs.iter().enumerate() {
                while let Some(tag) = input
                    .take_any(&mut buf, Duration::ZERO)
                    .map_err(|e| msg(e.to_string()))?
                {
                    samples.push(Sample::new(port as u32, tag.step, tag.stage, &buf));
                }
            }
            self.sent += samples.len() as u64;
            self.put(&Down::Command {
                op: cmd.op as u8,
                seq: cmd.seq,
                step: cmd.step,
                stage: cmd.stage,
                round: cmd.round,
                group: wake.group(),
                samples,
            })?;
            let what = match cmd.op {
                Op::Round => format!(
                    "step {}, stage {}, round {}",
                    cmd.step, cmd.stage, cmd.round
                ),
                op => format!("{op:?}"),
            };
            let back = loop {
                match self.next(None, &what)? {
                    Up::Done { seq, samples } if seq == cmd.seq => break samples,
                    Up::Failed { message } => {
                        return Err(msg(format!("on {} at {what}: {message}", self.host())));
                    }
                    _ => continue,
                }
            };
            self.received += back.len() as u64;
            for s in back {
                let port = if s.port == 0 { &output } else { &record };
                port.publish(s.step, s.stage, &s.values())
                    .map_err(|e| msg(e.to_string()))?;
            }
            if cmd.op != Op::Exit {
                barrier_done(&self.barrier, cmd.seq);
            }
        }
        drop((output, record, inputs, plane));
        barrier_done(&self.barrier, clock.exit().seq);
        Ok(())
    }

    fn write_counters(&self) {
        let (pid, netns, hostname) = self.remote.clone().unwrap_or_default();
        let v = serde_json::json!({
            "host": self.args.host,
            "connect": self.args.connect,
            "participant": self.config.participant.name,
            "samples_sent": self.sent,
            "samples_received": self.received,
            "remote_pid": pid,
            "remote_netns": netns,
            "remote_hostname": hostname,
        });
        let _ = std::fs::write(&self.args.counters, format!("{v}\n"));
    }
}

fn barrier_done(b: &Option<BarrierClient>, seq: u64) {
    if let Some(b) = b {
        b.done(seq);
    }
}
