//! `coordinator host` (issue #13): the daemon of a machine that runs part of a network. It
//! listens on one Zenoh endpoint; for each relay that proves it holds the host's key it
//! starts that participant here, on a barrier and shared memory of its own (exactly the
//! local planes of a single-host run), and answers each forwarded command with what the
//! participant published. A relay silent for [`remote::SILENCE`] (its coordinator died) gets
//! its participant stopped and its files removed; the daemon keeps listening for the next run.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::{Duration, Instant};

use cosync_core::clock::{Clock, Command, Op, SETUP_SEQ, Wake};
use cosync_core::network::ElementConfig;
use cosync_core::rk4::Rk4;
use cosync_runtime::barrier::{BarrierHost, RoundWait};
use cosync_runtime::plane::{ControlHost, DataPlane, Publish, Take};
use cosync_runtime::protocol::{AgentConfig, RunInfo, Start};
use cosync_runtime::transport::Transport;

use crate::error::{Error, Outcome};
use crate::remote::{self, Down, Key, Sample, Up};
use crate::rundir::RunDir;
use crate::spawn::{Children, Launch};
use crate::zenoh_link::Link;

#[derive(clap::Args, Debug)]
pub struct HostArgs {
    /// Write a new key to FILE (owner-only) and exit; copy it to the coordinator's machine.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["listen"])]
    pub gen_key: Option<PathBuf>,
    /// The Zenoh endpoint to listen on, such as tcp/10.0.0.2:7447.
    #[arg(long, value_name = "ENDPOINT", required_unless_present = "gen_key")]
    pub listen: Option<String>,
    /// The host's key file (the coordinator's topology names the same key).
    #[arg(long, value_name = "FILE", required_unless_present = "gen_key")]
    pub key_file: Option<PathBuf>,
    /// The name the topology gives this host (`[hosts]`).
    #[arg(long, default_value = "b")]
    pub name: String,
    /// A custom agent command this host may run (exact path); repeatable. Built-in agents
    /// always may.
    #[arg(long = "allow", value_name = "COMMAND")]
    pub allow: Vec<String>,
    /// Where the participants' stderr logs go.
    #[arg(long, value_name = "DIR", default_value = "/tmp/cosync-host-logs")]
    pub log_dir: PathBuf,
}

pub fn main(args: HostArgs) -> Result<Outcome, Error> {
    if let Some(path) = &args.gen_key {
        Key::generate(path).map_err(|e| Error::Refused(e.to_string()))?;
        return Ok(Outcome::Report(format!(
            "wrote a new host key to {}\n",
            path.display()
        )));
    }
    let (Some(listen), Some(key_file)) = (&args.listen, &args.key_file) else {
        return Err(Error::Refused(
            "--listen and --key-file are required".into(),
        ));
    };
    if let Some(why) = cosync_core::topology::endpoint_problem(listen) {
        return Err(Error::Refused(format!("--listen: {why}")));
    }
    let key = Arc::new(Key::read(key_file).map_err(|e| Error::Refused(e.to_string()))?);
    std::fs::create_dir_all(&args.log_dir)
        .map_err(|e| Error::Refused(format!("creating {}: {e}", args.log_dir.display())))?;
    let mut link =
        Link::listen(listen).map_err(|e| Error::Refused(format!("listening on {listen}: {e}")))?;
    link.subscribe(&remote::all_down(&args.name))
        .map_err(|e| Error::Refused(e.to_string()))?;
    let link = Arc::new(link);
    eprintln!("host {}: listening on {listen}", args.name);
    link.beat(remote::beat_key(&args.name), Vec::new(), remote::BEAT);
    let mut sessions: HashMap<String, (Sender<Down>, std::thread::JoinHandle<()>)> = HashMap::new();
    loop {
        let got = link.recv(Duration::from_millis(50));
        sessions.retain(|_, (_, t)| !t.is_finished());
        let Some((key_expr, bytes)) = got else {
            continue;
        };
        let Some(session) = remote::session_of(&key_expr).map(str::to_string) else {
            continue;
        };
        let Some(msg) = remote::decode::<Down>(&bytes) else {
            continue;
        };
        if let Some((tx, _)) = sessions.get(&session) {
            let _ = tx.send(msg);
            continue;
        }
        if !matches!(msg, Down::Open) {
            continue;
        }
        let (tx, rx) = channel();
        let s = Session {
            host: args.name.clone(),
            id: session.clone(),
            key: key.clone(),
            link: link.clone(),
            allow: args.allow.clone(),
            log_dir: args.log_dir.clone(),
        };
        sessions.insert(session, (tx, std::thread::spawn(move || s.serve(rx))));
    }
}

/// One participant of one run.
struct Session {
    host: String,
    id: String,
    key: Arc<Key>,
    link: Arc<Link>,
    allow: Vec<String>,
    log_dir: PathBuf,
}

impl Session {
    fn put(&self, m: &Up) {
        let _ = self
            .link
            .put(&remote::up_key(&self.host, &self.id), remote::encode(m));
    }

    /// The next message of the relay (beats count as signs of life only); `None` when it has
    /// been silent too long or asked to stop.
    fn next(&self, rx: &Receiver<Down>, last: &mut Instant) -> Option<Down> {
        loop {
            match rx.recv_timeout(remote::BEAT) {
                Ok(Down::Beat) => *last = Instant::now(),
                Ok(Down::Stop) => return None,
                Ok(m) => {
                    *last = Instant::now();
                    return Some(m);
                }
                Err(_) => return None,
            }
            if last.elapsed() > remote::SILENCE {
                return None;
            }
        }
    }

    fn serve(self, rx: Receiver<Down>) {
        let nonce = remote::fresh_id();
        self.put(&Up::Challenge {
            nonce: nonce.clone(),
        });
        let mut last = Instant::now();
        let (mac, line) = loop {
            match self.next(&rx, &mut last) {
                Some(Down::Auth { mac, config }) => break (mac, config),
                Some(Down::Open) => self.put(&Up::Challenge {
                    nonce: nonce.clone(),
                }),
                Some(_) => continue,
                None => return,
            }
        };
        if !self.key.verify(&self.host, &self.id, &nonce, &line, &mac) {
            eprintln!("host {}: refused session {}: wrong key", self.host, self.id);
            self.put(&Up::Refused {
                message: "the coordinator does not hold this host's key".into(),
            });
            return;
        }
        let mut run = match Local::start(&self, &line) {
            Ok(r) => r,
            Err(message) => {
                eprintln!("host {}: refused: {message}", self.host);
                self.put(&Up::Refused { message });
                return;
            }
        };
        let result = run.drive(&self, &rx, &mut last);
        if let Err(message) = result {
            self.put(&Up::Failed { message });
        }
        run.finish();
    }
}

/// The participant's local run: its process, barrier, shared memory.
struct Local {
    config: AgentConfig,
    dir: RunDir,
    children: Children,
    barrier: BarrierHost,
}

impl Local {
    fn start(s: &Session, line: &str) -> Result<Self, String> {
        let mut config = AgentConfig::from_line(line).map_err(|e| e.to_string())?;
        let p = &config.participant;
        let lookup = crate::find::Lookup::from_env();
        let program = match &p.element {
            ElementConfig::Custom(c) => {
                if !s.allow.iter().any(|a| a == &c.command) {
                    return Err(format!(
                        "{}: custom command {:?} is not allowed on host {} (start it with --allow {:?})",
                        p.name, c.command, s.host, c.command
                    ));
                }
                crate::find::Program {
                    shown: c.command.clone(),
                    path: PathBuf::from(&c.command),
                    arg0: None,
                    args: c.args.clone(),
                }
            }
            _ => lookup.builtin(p.kind),
        };
        let dir = RunDir::create().map_err(|e| format!("creating the run directory: {e}"))?;
        let barrier = BarrierHost::create(&dir.dir.join("barrier"), config.index + 1, dir.secret)
            .map_err(|e| format!("creating the barrier: {e}"))?;
        config.run = RunInfo {
            id: format!("{:016x}", dir.id),
            secret: dir.secret_hex(),
            location: dir.location.clone(),
            barrier: barrier.path().display().to_string(),
            coordinator_pid: std::process::id(),
            wait_slice_s: config.run.wait_slice_s,
        };
        let mut local = Self {
            config,
            dir,
            children: Children::default(),
            barrier,
        };
        let setup = Clock::new(Rk4, local.config.steps, 1, local.config.h).setup();
        local.barrier.send(setup, Wake::Everyone, 1);
        let name = local.config.participant.name.clone();
        // One directory per session: a session that ends removes its own when empty.
        let log_dir = s.log_dir.join(format!("{name}-{}", s.id));
        std::fs::create_dir_all(&log_dir)
            .map_err(|e| format!("creating {}: {e}", log_dir.display()))?;
        local
            .children
            .spawn(Launch {
                name: &name,
                describe: program.shown.clone(),
                program: &program.path,
                arg0: program.arg0.as_deref(),
                args: &program.args,
                working_dir: None,
                log_dir: &log_dir,
            })
            .map_err(|e| format!("starting {}: {e}", program.shown))?;
        local.children.list[0]
            .send_line(&local.config.to_line())
            .map_err(|e| format!("configuring {name}: {e}"))?;
        let hello = local
            .children
            .read_lines(
                Instant::now() + Duration::from_secs(20),
                || false,
                "no hello in time",
            )
            .pop()
            .unwrap_or(Err("no hello".into()))
            .map_err(|e| format!("{name}: {e}: {}", local.children.list[0].stderr_tail(3)))?;
        let netns = std::fs::read_link("/proc/self/ns/net")
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        let hostname = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .unwrap_or_default()
            .trim()
            .to_string();
        s.put(&Up::Hello {
            line: hello,
            pid: local.children.list[0].pid(),
            netns,
            hostname,
        });
        Ok(local)
    }

    fn drive(
        &mut self,
        s: &Session,
        rx: &Receiver<Down>,
        last: &mut Instant,
    ) -> Result<(), String> {
        let name = self.config.participant.name.clone();
        let Some(Down::Start { line }) = s.next(rx, last) else {
            return Ok(());
        };
        let start = Start::from_line(&line).map_err(|e| format!("start line: {e}"))?;
        self.children.list[0]
            .send_line(&line)
            .map_err(|e| format!("{name}: {e}"))?;
        self.children.close_pipes();
        let run = self.dir.id;
        let plane = Transport::new(&self.dir.location, "host", run).map_err(|e| e.to_string())?;
        let output = plane
            .subscriber(&start.output, &name)
            .map_err(|e| e.to_string())?;
        let records = plane
            .subscriber(&start.records, &name)
            .map_err(|e| e.to_string())?;
        let inputs = start
            .inputs
            .iter()
            .zip(&self.config.participant.inputs)
            .map(|(w, &src)| plane.publisher(&w.service, src as u32))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| e.to_string())?;
        self.wait(s, rx, last, SETUP_SEQ)?;
        s.put(&Up::Done {
            seq: SETUP_SEQ,
            samples: Vec::new(),
        });
        let mut buf = Vec::new();
        loop {
            let Some(m) = s.next(rx, last) else {
                return Ok(());
            };
            let Down::Command {
                op,
                seq,
                step,
                stage,
                round,
                group,
                samples,
            } = m
            else {
                continue;
            };
            for smp in &samples {
                if let Some(p) = inputs.get(smp.port as usize) {
                    p.publish(smp.step, smp.stage, &smp.values())
                        .map_err(|e| e.to_string())?;
                }
            }
            let op = match op {
                2 => Op::Prime,
                3 => Op::Round,
                4 => Op::Exit,
                _ => Op::Setup,
            };
            let wake = if group == 0 {
                Wake::Everyone
            } else {
                Wake::Group(group)
            };
            self.barrier.send(
                Command {
                    seq,
                    op,
                    step,
                    stage,
                    round,
                },
                wake,
                1,
            );
            self.wait(s, rx, last, seq)?;
            let mut back = Vec::new();
            for (port, sub) in [(0u32, &output), (1, &records)] {
                while let Some(tag) = sub
                    .take_any(&mut buf, Duration::ZERO)
                    .map_err(|e| e.to_string())?
                {
                    back.push(Sample::new(port, tag.step, tag.stage, &buf));
                }
            }
            s.put(&Up::Done { seq, samples: back });
            if op == Op::Exit {
                return Ok(());
            }
        }
    }

    /// Waits for the participant to complete `seq`; an error says why it did not.
    fn wait(
        &mut self,
        s: &Session,
        rx: &Receiver<Down>,
        last: &mut Instant,
        seq: u64,
    ) -> Result<(), String> {
        let children = &mut self.children;
        let mut stopped = false;
        let waited = self.barrier.wait_round(
            Instant::now() + Duration::from_secs(24 * 3600),
            Duration::from_millis(100),
            || {
                loop {
                    match rx.try_recv() {
                        Ok(Down::Stop) => stopped = true,
                        Ok(_) => *last = Instant::now(),
                        Err(std::sync::mpsc::TryRecvError::Empty) => break,
                        Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                            stopped = true;
                            break;
                        }
                    }
                }
                !stopped
                    && last.elapsed() < remote::SILENCE
                    && children.list[0].poll_exit().is_none()
            },
        );
        let _ = s;
        let name = &self.config.participant.name;
        match waited {
            RoundWait::Done => Ok(()),
            _ if stopped || last.elapsed() >= remote::SILENCE => {
                Err(format!("{name}: the coordinator went away (seq {seq})"))
            }
            _ => {
                std::thread::sleep(Duration::from_millis(100));
                Err(format!(
                    "{name}: {}",
                    self.children.list[0].stderr_tail(3).trim()
                ))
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
