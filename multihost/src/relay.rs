//! `coordinator __relay` (issue #13): the coordinator's side of one remote host. It is one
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

use cosync_core::clock::{Clock, Command, Op, SETUP_SEQ, Wake};
use cosync_core::rk4::Rk4;
use cosync_core::schedule::Plan;
use cosync_runtime::barrier::{BarrierClient, WaitEnd};
use cosync_runtime::plane::{ControlPlane, DataPlane, Publish, Take};
use cosync_runtime::protocol::{AgentConfig, Hello, Start};
use cosync_runtime::transport::Transport;

use crate::remote::{self, Assignment, Down, Key, Sample, Up};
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
    /// Run indices of the participants placed on the host, comma-separated, ascending; one
    /// configuration line for each arrives on stdin.
    #[arg(long)]
    pub members: String,
    /// Those of them whose outputs are read on other hosts.
    #[arg(long, default_value = "")]
    pub forward: String,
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

fn indices(list: &str) -> Result<Vec<usize>, RelayError> {
    list.split(',')
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse()
                .map_err(|_| msg(format!("bad index list {list:?}")))
        })
        .collect()
}

/// The relay's main: exit code 0, 1 (failed run) or 2 (refused before it ran).
pub fn main(args: &RelayArgs) -> u8 {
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
        link: None,
        session: remote::fresh_id(),
        counts: Counts::default(),
        remote: None,
        barriers: Vec::new(),
        last_beat: Instant::now(),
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

/// One configuration line per member, in the order of `--members`.
fn read_configs(args: &RelayArgs) -> Result<Vec<AgentConfig>, RelayError> {
    let members = indices(&args.members)?;
    let mut stdin = std::io::stdin().lock();
    let mut configs = Vec::with_capacity(members.len());
    for &m in &members {
        let mut line = String::new();
        stdin
            .read_line(&mut line)
            .map_err(|e| msg(format!("reading the configuration: {e}")))?;
        let c = AgentConfig::from_line(&line).map_err(|e| msg(e.to_string()))?;
        if c.index != m {
            return Err(msg(format!(
                "configuration of participant {} where {m} was expected",
                c.index
            )));
        }
        configs.push(c);
    }
    if configs.is_empty() {
        return Err(msg("no participants"));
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
    args: &'a RelayArgs,
    configs: &'a [AgentConfig],
    forward: Vec<usize>,
    link: Option<Link>,
    session: String,
    counts: Counts,
    /// (pids, network namespace, hostname) of the remote participants.
    remote: Option<(Vec<u32>, String, String)>,
    /// One barrier client per member: the relay reports each one's completions.
    barriers: Vec<BarrierClient>,
    last_beat: Instant,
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

    /// The message the link queues when the daemon's session ends.
    fn gone_key(&self) -> String {
        format!(
            "{}{}",
            remote::host_alive_key(&self.args.host),
            crate::zenoh_link::GONE
        )
    }

    fn gone(&self, what: &str) -> RelayError {
        msg(format!(
            "{} is gone: its Zenoh session closed while waiting for {what}",
            self.host()
        ))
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
                if key == self.gone_key() {
                    return Err(self.gone(what));
                }
                self.last_beat = Instant::now();
                if key == up
                    && let Some(m) = remote::decode::<Up>(&bytes)
                {
                    return Ok(m);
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

    /// Connects, proves the key, hands over the assignment; the host's hellos.
    fn open_session(&mut self) -> Result<Vec<String>, RelayError> {
        let key = Key::read(&self.args.key_file).map_err(|e| msg(e.to_string()))?;
        let mut link = Link::connect(&self.args.connect)
            .map_err(|e| msg(format!("connecting to {}: {e}", self.host())))?;
        link.subscribe(&remote::up_key(&self.args.host, &self.session))
            .and_then(|_| link.subscribe(&remote::beat_key(&self.args.host)))
            .and_then(|_| link.watch_alive(&remote::host_alive_key(&self.args.host)))
            .and_then(|_| {
                link.declare_alive(&remote::session_alive_key(&self.args.host, &self.session))
            })
            .map_err(|e| msg(e.to_string()))?;
        link.beat(
            remote::down_key(&self.args.host, &self.session),
            remote::encode(&Down::Beat),
            remote::BEAT,
        );
        self.link = Some(link);
        self.last_beat = Instant::now();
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
        let soon = || Some(Instant::now() + Duration::from_secs(10));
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
        let mac = key.mac(
            &self.args.host,
            &self.session,
            &nonce,
            &assignment.signed_text(),
        );
        self.put(&Down::Auth {
            mac: remote::hex(&mac),
            assignment,
        })?;
        let within = Some(Instant::now() + Duration::from_secs(30));
        match self.next(within, "the hellos")? {
            Up::Hello {
                lines,
                pids,
                netns,
                hostname,
            } if lines.len() == self.configs.len() => {
                self.remote = Some((pids, netns, hostname));
                Ok(lines)
            }
            Up::Refused { message } | Up::Failed { message } => Err(msg(format!(
                "{} refused the participants: {message}",
                self.host()
            ))),
            other => Err(msg(format!("{}: unexpected {other:?}", self.host()))),
        }
    }

    /// The handshake with the coordinator on the members' behalf: their hellos as one line,
    /// then one start line each, which go on to the host.
    fn handshake(&mut self, hellos: Vec<String>) -> Result<Vec<Start>, RelayError> {
        let mut answered = Vec::with_capacity(hellos.len());
        for (line, c) in hellos.iter().zip(self.configs) {
            let mut hello = Hello::from_line(line).map_err(|e| msg(format!("hello: {e}")))?;
            hello.secret = c.run.secret.clone();
            answered.push(hello.to_line());
        }
        let line = serde_json::to_string(&answered).map_err(|e| msg(e.to_string()))?;
        let mut out = std::io::stdout().lock();
        writeln!(out, "{line}")
            .and_then(|_| out.flush())
            .map_err(|e| msg(format!("writing the hellos: {e}")))?;
        drop(out);
        let mut lines = Vec::new();
        let mut starts = Vec::new();
        let mut stdin = std::io::stdin().lock();
        for _ in self.configs {
            let mut line = String::new();
            stdin
                .read_line(&mut line)
                .map_err(|e| msg(format!("reading start: {e}")))?;
            starts.push(Start::from_line(&line).map_err(|e| msg(format!("start line: {e}")))?);
            lines.push(line.trim_end().to_string());
        }
        self.put(&Down::Start { lines })?;
        Ok(starts)
    }

    fn serve(&mut self) -> Result<(), RelayError> {
        let first = &self.configs[0];
        cosync_runtime::agent::bind_to_coordinator(first.run.coordinator_pid)
            .map_err(|e| msg(e.to_string()))?;
        let hellos = self.open_session()?;
        let starts = self.handshake(hellos)?;

        // The members' own ends of the coordinator's planes.
        let run = first.run.run_id().map_err(|e| msg(e.to_string()))?;
        let secret = first.run.secret_words().map_err(|e| msg(e.to_string()))?;
        for c in self.configs {
            let b = BarrierClient::open(std::path::Path::new(&c.run.barrier), secret, c.index)
                .map_err(|e| msg(e.to_string()))?;
            self.barriers.push(b);
        }
        let node = format!("relay-{}-{}", self.args.host, std::process::id());
        let plane = Transport::participant(&first.run.location, &node, run)
            .map_err(|e| msg(e.to_string()))?;
        let ports = self.ports(&plane, &starts)?;
        match self.next(Some(Instant::now() + Duration::from_secs(30)), "setup")? {
            Up::Done { seq: SETUP_SEQ, .. } => {}
            Up::Failed { message } => return Err(msg(format!("on {}: {message}", self.host()))),
            other => return Err(msg(format!("{}: unexpected {other:?}", self.host()))),
        }
        self.done_by(|_| true, SETUP_SEQ);

        let plans: Vec<Plan> = starts.iter().map(|s| s.plan.clone()).collect();
        let clock =
            Clock::new(Rk4, first.steps, starts[0].rounds, first.h).starting_at(first.first_step);
        let rounds: Vec<usize> = (1..=starts[0].rounds as usize)
            .filter(|r| plans.iter().any(|p| p.wake_rounds().contains(r)))
            .collect();
        let mut commands: Vec<(Command, Wake)> = Vec::new();
        if plans.iter().any(|p| p.level == 0) {
            commands.push(clock.prime());
        }
        let all = commands
            .into_iter()
            .chain(
                clock
                    .rounds()
                    .filter(|r| rounds.contains(&(r.round as usize)))
                    .map(|r| (r.command(), r.wake())),
            )
            .chain(std::iter::once((clock.exit(), Wake::Everyone)));
        let slice = Duration::from_secs_f64(first.run.wait_slice_s.clamp(0.01, 10.0));
        let mut buf = Vec::new();
        for (cmd, wake) in all {
            if !self.await_command(cmd, wake, slice)? {
                let _ = self.put(&Down::Stop);
                return Ok(());
            }
            let mut samples = Vec::new();
            for input in &ports.inputs {
                while let Some(tag) = input
                    .take_any(&mut buf, Duration::ZERO)
                    .map_err(|e| msg(e.to_string()))?
                {
                    samples.push(Sample::new(tag.source, tag.step, tag.stage, &buf));
                }
            }
            self.counts.sent += samples.len() as u64;
            self.counts.exchanges += 1;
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
            let (outputs, records) = loop {
                match self.next(None, &what)? {
                    Up::Done {
                        seq,
                        outputs,
                        records,
                    } if seq == cmd.seq => break (outputs, records),
                    Up::Failed { message } => {
                        return Err(msg(format!("on {} at {what}: {message}", self.host())));
                    }
                    _ => continue,
                }
            };
            self.counts.received += outputs.len() as u64;
            self.counts.records += records.len() as u64;
            for (list, kind) in [(&outputs, &ports.outputs), (&records, &ports.records)] {
                for s in list {
                    let port = kind.get(&s.source).ok_or_else(|| {
                        msg(format!(
                            "{} sent a sample of participant {}, which it does not run",
                            self.host(),
                            s.source
                        ))
                    })?;
                    port.publish(s.step, s.stage, &s.values())
                        .map_err(|e| msg(e.to_string()))?;
                }
            }
            if cmd.op == Op::Exit {
                break;
            }
            self.done_by(|i| remote::woken(&plans[i], cmd.op, cmd.round), cmd.seq);
        }
        drop((ports, plane));
        self.done_by(|_| true, clock.exit().seq);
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
        let e = |e: cosync_runtime::plane::DataError| msg(e.to_string());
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
                ports
                    .outputs
                    .insert(i, plane.publisher(&start.output, i).map_err(e)?);
            }
            ports
                .records
                .insert(i, plane.publisher(&start.records, i).map_err(e)?);
            for (w, &src) in start.inputs.iter().zip(&c.participant.inputs) {
                if members.contains(&src) || sources.contains(&src) {
                    continue;
                }
                sources.push(src);
                ports
                    .inputs
                    .push(plane.subscriber(&w.service, &w.source).map_err(e)?);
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
        let gone_key = self.gone_key();
        let last_beat = &mut self.last_beat;
        let link = self.link.as_ref().ok_or_else(|| msg("no link"))?;
        let barrier = self.barriers.first().ok_or_else(|| msg("no barrier"))?;
        let got = barrier.wait_for(wake.group(), cmd.seq, slice, || {
            // Beats arrive while waiting: count them, and give up on a silent host.
            while let Some((key, _)) = link.recv(Duration::ZERO) {
                if key == gone_key {
                    return Err(format!("{host_name} is gone: its Zenoh session closed"));
                }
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
        match got {
            Ok(got) if got.seq == cmd.seq && got.op == cmd.op => Ok(true),
            Ok(got) => Err(msg(format!(
                "protocol: expected {cmd:?}, the coordinator sent {got:?}"
            ))),
            Err(WaitEnd::Stopped) => Ok(false),
            Err(WaitEnd::Abandoned(why)) => Err(msg(why)),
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
            "participants": participants,
        });
        let _ = std::fs::write(&self.args.counters, format!("{v}\n"));
    }
}
