//! `coordinator host` (issue #13): the daemon of a machine that runs part of a network. It
//! listens on one Zenoh endpoint; for each relay that proves it holds the host's key it
//! starts the participants the relay stands for here, on one barrier and shared memory of
//! their own (exactly the local planes of a single-host run: they read each other there),
//! publishes there what they read from other hosts, and answers each forwarded command with
//! what other hosts need of what they published. A relay silent for [`remote::SILENCE`] (its
//! coordinator died) gets its participants stopped and its files removed; the daemon keeps
//! listening for the next run.

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::{Duration, Instant};

use cosync_core::clock::{Clock, Command, Op, SETUP_SEQ, Wake};
use cosync_core::network::ElementConfig;
use cosync_core::rk4::Rk4;
use cosync_core::schedule::Plan;
use cosync_runtime::barrier::{BarrierHost, RoundWait};
use cosync_runtime::plane::{ControlHost, DataPlane, Publish, Take};
use cosync_runtime::protocol::{AgentConfig, Start};
use cosync_runtime::transport::Transport;

use crate::error::{Error, Outcome};
use crate::remote::{self, Assignment, Down, Key, Sample, Up};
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
        .and_then(|_| link.declare_alive(&remote::host_alive_key(&args.name)))
        .and_then(|_| link.watch_alive(&remote::all_sessions_alive(&args.name)))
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
        // A relay's session ended (its coordinator died): stop its participants at once.
        if let Some(session) = remote::gone_session(&key_expr) {
            if let Some((tx, _)) = sessions.get(session) {
                let _ = tx.send(Down::Stop);
            }
            continue;
        }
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

/// One run's part on this host: the participants of one relay.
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
        let (mac, assignment) = loop {
            match self.next(&rx, &mut last) {
                Some(Down::Auth { mac, assignment }) => break (mac, assignment),
                Some(Down::Open) => self.put(&Up::Challenge {
                    nonce: nonce.clone(),
                }),
                Some(_) => continue,
                None => return,
            }
        };
        if !self.key.verify(
            &self.host,
            &self.id,
            &nonce,
            &assignment.signed_text(),
            &mac,
        ) {
            eprintln!("host {}: refused session {}: wrong key", self.host, self.id);
            self.put(&Up::Refused {
                message: "the coordinator does not hold this host's key".into(),
            });
            return;
        }
        let mut run = match Local::start(&self, &assignment) {
            Ok(r) => r,
            Err(refusal) => {
                let (message, run) = *refusal;
                eprintln!("host {}: refused: {message}", self.host);
                self.put(&Up::Refused { message });
                if let Some(run) = run {
                    run.finish();
                }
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

/// The participants' local run: their processes, barrier, shared memory.
struct Local {
    configs: Vec<AgentConfig>,
    /// Run indices of the participants other hosts read.
    forward: Vec<usize>,
    dir: RunDir,
    children: Children,
    barrier: BarrierHost,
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
                    crate::find::Program {
                        shown: c.command.clone(),
                        path: PathBuf::from(&c.command),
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
            children: Children::default(),
            barrier,
        };
        let (steps, h) = (local.configs[0].steps, local.configs[0].h);
        let setup = Clock::new(Rk4, steps, 1, h).setup();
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

    fn drive(
        &mut self,
        s: &Session,
        rx: &Receiver<Down>,
        last: &mut Instant,
    ) -> Result<(), String> {
        let Some(Down::Start { lines }) = s.next(rx, last) else {
            return Ok(());
        };
        if lines.len() != self.configs.len() {
            return Err(format!(
                "{} start lines for {} participants",
                lines.len(),
                self.configs.len()
            ));
        }
        let starts = lines
            .iter()
            .map(|l| Start::from_line(l).map_err(|e| format!("start line: {e}")))
            .collect::<Result<Vec<_>, _>>()?;
        for (k, line) in lines.iter().enumerate() {
            let name = self.configs[k].participant.name.clone();
            self.children.list[k]
                .send_line(line)
                .map_err(|e| format!("{name}: {e}"))?;
        }
        self.children.close_pipes();
        let run = self.dir.id;
        let plane = Transport::new(&self.dir.location, "host", run).map_err(|e| e.to_string())?;
        let e = |e: cosync_runtime::plane::DataError| e.to_string();
        let members: Vec<usize> = self.configs.iter().map(|c| c.index).collect();
        // Stand-ins for the sources on other hosts, each once; the members read each other.
        let mut proxies = BTreeMap::new();
        for (c, start) in self.configs.iter().zip(&starts) {
            for (w, &src) in start.inputs.iter().zip(&c.participant.inputs) {
                if !members.contains(&src) && !proxies.contains_key(&(src as u32)) {
                    proxies.insert(
                        src as u32,
                        plane.publisher(&w.service, src as u32).map_err(e)?,
                    );
                }
            }
        }
        let outputs = self
            .configs
            .iter()
            .zip(&starts)
            .filter(|(c, _)| self.forward.contains(&c.index))
            .map(|(c, st)| plane.subscriber(&st.output, &c.participant.name))
            .collect::<Result<Vec<_>, _>>()
            .map_err(e)?;
        let records = plane.subscriber(&starts[0].records, "records").map_err(e)?;
        self.wait(rx, last, SETUP_SEQ, false)?;
        s.put(&Up::Done {
            seq: SETUP_SEQ,
            outputs: Vec::new(),
            records: Vec::new(),
        });
        let plans: Vec<Plan> = starts.iter().map(|st| st.plan.clone()).collect();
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
                let p = proxies.get(&smp.source).ok_or_else(|| {
                    format!(
                        "a sample of participant {}, which nobody here reads",
                        smp.source
                    )
                })?;
                p.publish(smp.step, smp.stage, &smp.values()).map_err(e)?;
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
            let woken = plans.iter().filter(|p| remote::woken(p, op, round)).count();
            let cmd = Command {
                seq,
                op,
                step,
                stage,
                round,
            };
            self.barrier.send(cmd, wake, woken as u32);
            self.wait(rx, last, seq, op == Op::Exit)?;
            let mut up = (Vec::new(), Vec::new());
            for sub in &outputs {
                while let Some(tag) = sub.take_any(&mut buf, Duration::ZERO).map_err(e)? {
                    up.0.push(Sample::new(tag.source, tag.step, tag.stage, &buf));
                }
            }
            while let Some(tag) = records.take_any(&mut buf, Duration::ZERO).map_err(e)? {
                up.1.push(Sample::new(tag.source, tag.step, tag.stage, &buf));
            }
            s.put(&Up::Done {
                seq,
                outputs: up.0,
                records: up.1,
            });
            if op == Op::Exit {
                return Ok(());
            }
        }
    }

    /// The participant with run index `i`.
    fn name_of(&self, i: usize) -> String {
        self.configs.iter().find(|c| c.index == i).map_or_else(
            || format!("participant {i}"),
            |c| c.participant.name.clone(),
        )
    }

    /// Waits for the participants to complete `seq`; an error says why they did not. At the
    /// exit command (`leaving`) a participant exits right after acknowledging it, so an
    /// exit ends the wait only when all of them have exited.
    fn wait(
        &mut self,
        rx: &Receiver<Down>,
        last: &mut Instant,
        seq: u64,
        leaving: bool,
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
                let exits = if leaving {
                    children.list.iter_mut().all(|c| c.poll_exit().is_some())
                } else {
                    children.any_exited()
                };
                !stopped && last.elapsed() < remote::SILENCE && !exits
            },
        );
        match waited {
            RoundWait::Done => Ok(()),
            RoundWait::Interrupted if leaving && !stopped && last.elapsed() < remote::SILENCE => {
                Ok(())
            }
            _ if stopped || last.elapsed() >= remote::SILENCE => {
                Err(format!("the coordinator went away (seq {seq})"))
            }
            RoundWait::Failed(i) => {
                std::thread::sleep(Duration::from_millis(100));
                let k = self.configs.iter().position(|c| c.index == i).unwrap_or(0);
                Err(format!(
                    "{} failed: {}",
                    self.name_of(i),
                    self.children.list[k].stderr_tail(3).trim()
                ))
            }
            _ => {
                std::thread::sleep(Duration::from_millis(100));
                let k = self.children.first_exited().unwrap_or(0);
                let c = &self.children.list[k];
                Err(format!("{} exited: {}", c.name, c.stderr_tail(3).trim()))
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
