//! The multi-process run: spawn one process per participant, hand each its configuration,
//! connect, then drive every RK4 stage round by round through the barrier, draining the
//! recorded values after each recorded step. Every exit path stops, kills and reaps all
//! children and removes the run's shared-memory files.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use cosync::barrier::{BarrierHost, Op, RoundWait};
use cosync::network::{ElementConfig, Network, ParticipantKind};
use cosync::protocol::{
    AgentConfig, Hello, InputWiring, PRIME_SEQ, PROTOCOL_VERSION, RunInfo, SETUP_SEQ, Start,
    exit_seq, round_seq,
};
use cosync::record::{Layout, RecordSink, Shape, is_recorded, step_time};
use cosync::reference::RunParams;
use cosync::rk4::{STAGE_TIME, STAGES};
use cosync::schedule::{self, Schedule};
use cosync::transport::{ServiceSpec, Transport};

use crate::rundir::RunDir;
use crate::spawn::{Children, Launch, describe_status};

/// Set by the Ctrl-C / SIGTERM handler: stop at the next step boundary.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Where the executables are and how long to wait.
pub struct Options {
    pub bin_dir: PathBuf,
    pub log_dir: PathBuf,
    pub stage_timeout: Duration,
    /// Show a progress bar (only on a terminal).
    pub progress: bool,
}

/// What a multi-process run did.
#[derive(Debug, Default)]
pub struct Outcome {
    pub participants: usize,
    pub pids: Vec<u32>,
    pub setup_s: f64,
    pub steps_done: u64,
    pub interrupted: bool,
    pub removed_dead_runs: Vec<String>,
    pub rounds_per_stage: u32,
}

/// Why a multi-process run failed.
#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    /// Bad input found before anything ran (exit code 2).
    #[error("{0}")]
    Refused(String),
    /// The run failed; what was recorded until then is kept (exit code 1).
    #[error("{message}")]
    Failed { message: String, steps_done: u64 },
}

fn failed(message: impl Into<String>, steps_done: u64) -> DriveError {
    DriveError::Failed {
        message: message.into(),
        steps_done,
    }
}

fn agent_program(kind: ParticipantKind) -> &'static str {
    match kind {
        ParticipantKind::Plant => "plant-agent",
        ParticipantKind::Exosystem => "exosystem-agent",
        ParticipantKind::Edge => "edge-agent",
    }
}

/// Static check before spawning: the schedule of the built-in elements (custom agents
/// declare their feedthrough at handshake and are checked again then).
pub fn precheck(network: &Network) -> Result<Schedule, DriveError> {
    let names: Vec<String> = network
        .participants
        .iter()
        .map(|p| p.name.clone())
        .collect();
    let sources: Vec<Vec<usize>> = network
        .participants
        .iter()
        .map(|p| p.inputs.clone())
        .collect();
    let feedthrough: Vec<Vec<bool>> = network
        .participants
        .iter()
        .map(|p| match &p.element {
            ElementConfig::Custom(c) => vec![c.feedthrough; p.inputs.len()],
            e => e.build().map_or_else(Vec::new, |e| e.feedthrough()),
        })
        .collect();
    schedule::plan(&names, &sources, &feedthrough).map_err(|e| DriveError::Refused(e.to_string()))
}

struct Run<'a> {
    network: &'a Network,
    opts: &'a Options,
    params: RunParams,
    dir: RunDir,
    children: Children,
    barrier: BarrierHost,
    child_exited: Arc<AtomicBool>,
}

/// Runs `network` across processes, writing every record to `sink`.
pub fn run(
    network: &Network,
    params: RunParams,
    opts: &Options,
    sink: &mut dyn RecordSink,
) -> Result<Outcome, DriveError> {
    precheck(network)?;
    let removed_dead_runs = crate::rundir::remove_dead_runs();
    let dir =
        RunDir::create().map_err(|e| failed(format!("creating the run directory: {e}"), 0))?;
    let barrier = match BarrierHost::create(
        &dir.dir.join("barrier"),
        network.participants.len(),
        dir.secret,
    ) {
        Ok(b) => b,
        Err(e) => {
            dir.remove();
            return Err(failed(format!("creating the barrier: {e}"), 0));
        }
    };
    let mut run = Run {
        network,
        opts,
        params,
        dir,
        children: Children::default(),
        barrier,
        child_exited: Arc::new(AtomicBool::new(false)),
    };
    let result = run.drive(sink);
    if result.is_err() {
        run.barrier.stop_all();
        // Give them a moment to leave on their own, then kill.
        run.children
            .reap(Instant::now() + Duration::from_millis(200));
    }
    run.children.kill_all();
    run.children.remove_empty_logs();
    let _ = cosync::transport::remove_dead_nodes(&run.dir.location);
    run.dir.remove();
    result.map(|mut o| {
        o.removed_dead_runs = removed_dead_runs;
        o
    })
}

impl Run<'_> {
    fn describe(&self, i: usize) -> String {
        let c = &self.children.list[i];
        format!("{} ({}, pid {})", c.name, c.describe, c.pid())
    }

    fn spawn_all(&mut self) -> Result<(), DriveError> {
        std::fs::create_dir_all(&self.opts.log_dir)
            .map_err(|e| failed(format!("creating {}: {e}", self.opts.log_dir.display()), 0))?;
        let info = RunInfo {
            id: format!("{:016x}", self.dir.id),
            secret: self.dir.secret_hex(),
            location: self.dir.location.clone(),
            barrier: self.barrier.path().display().to_string(),
            coordinator_pid: std::process::id(),
            wait_slice_s: 0.2,
        };
        for (index, p) in self.network.participants.iter().enumerate() {
            let (program, args, cwd): (PathBuf, Vec<String>, Option<PathBuf>) = match &p.element {
                ElementConfig::Custom(c) => (
                    PathBuf::from(&c.command),
                    c.args.clone(),
                    c.working_dir.as_ref().map(PathBuf::from),
                ),
                _ => (
                    self.opts.bin_dir.join(agent_program(p.kind)),
                    Vec::new(),
                    None,
                ),
            };
            let describe = match p.kind {
                ParticipantKind::Plant => format!("plant at node {}", p.id),
                ParticipantKind::Exosystem => format!("exosystem of node {}", p.id),
                ParticipantKind::Edge => format!("edge element {}", p.id),
            };
            self.children
                .spawn(Launch {
                    name: &p.name,
                    describe,
                    program: &program,
                    args: &args,
                    working_dir: cwd.as_deref(),
                    log_dir: &self.opts.log_dir,
                })
                .map_err(|e| {
                    failed(
                        format!("{}: cannot start {}: {e}", p.name, program.display()),
                        0,
                    )
                })?;
            let config = AgentConfig {
                protocol: PROTOCOL_VERSION,
                run: info.clone(),
                index,
                participant: p.clone(),
                h: self.params.h,
                steps: self.params.steps,
                record_every: self.params.record_every,
            };
            let line = serde_json::to_string(&config).map_err(|e| failed(e.to_string(), 0))?;
            // A child that dies at once closes its stdin: reported with its stderr below.
            let _ = self.children.list[index].send_line(&line);
        }
        Ok(())
    }

    fn fail_child(&mut self, i: usize, what: &str) -> String {
        let status = self.children.list[i].poll_exit();
        let tail = self.children.list[i].stderr_tail(8);
        let mut msg = format!("{} {what}", self.describe(i));
        if let Some(s) = status {
            msg.push_str(&format!(" ({})", describe_status(s)));
        }
        if !tail.is_empty() {
            msg.push_str(&format!(
                "\n  its stderr ends with:\n    {}",
                tail.replace('\n', "\n    ")
            ));
        }
        msg
    }

    fn handshake(&mut self) -> Result<(Vec<Hello>, Schedule), DriveError> {
        let n = self.network.participants.len();
        let deadline = Instant::now() + Duration::from_secs_f64(10.0 + 0.05 * n as f64);
        let lines = self.children.read_lines(deadline);
        let mut hellos = Vec::with_capacity(n);
        for (i, line) in lines.into_iter().enumerate() {
            let p = &self.network.participants[i];
            let hello: Hello = match line {
                Ok(l) => serde_json::from_str(&l).map_err(|e| {
                    failed(
                        format!("{}: its hello is not valid: {e}: {l:?}", self.describe(i)),
                        0,
                    )
                })?,
                Err(why) => {
                    // Let a crashing child finish so that its exit status and stderr are known.
                    std::thread::sleep(Duration::from_millis(50));
                    return Err(failed(
                        self.fail_child(i, &format!("failed at start: {why}")),
                        0,
                    ));
                }
            };
            if hello.protocol != PROTOCOL_VERSION {
                return Err(failed(
                    format!(
                        "{}: speaks protocol version {}, this coordinator {PROTOCOL_VERSION}",
                        self.describe(i),
                        hello.protocol
                    ),
                    0,
                ));
            }
            if hello.secret != self.dir.secret_hex() {
                return Err(failed(
                    format!(
                        "{}: handshake secret does not match this run",
                        self.describe(i)
                    ),
                    0,
                ));
            }
            if hello.feedthrough.len() != p.inputs.len() {
                return Err(failed(
                    format!(
                        "{}: declares feedthrough for {} inputs, it has {}",
                        self.describe(i),
                        hello.feedthrough.len(),
                        p.inputs.len()
                    ),
                    0,
                ));
            }
            if hello.outputs.len() != 1 && p.kind != ParticipantKind::Exosystem {
                return Err(failed(
                    format!(
                        "{}: declares {} outputs, a {:?} has exactly 1 (q = 1)",
                        self.describe(i),
                        hello.outputs.len(),
                        p.kind
                    ),
                    0,
                ));
            }
            if hello.x0.len() != hello.states.len() {
                return Err(failed(
                    format!(
                        "{}: declares {} states but an initial state of length {}",
                        self.describe(i),
                        hello.states.len(),
                        hello.x0.len()
                    ),
                    0,
                ));
            }
            if !p.x0.is_empty() && hello.x0 != p.x0 {
                return Err(failed(
                    format!(
                        "{}: its initial state differs from the topology's",
                        self.describe(i)
                    ),
                    0,
                ));
            }
            hellos.push(hello);
        }
        let names: Vec<String> = self
            .network
            .participants
            .iter()
            .map(|p| p.name.clone())
            .collect();
        let sources: Vec<Vec<usize>> = self
            .network
            .participants
            .iter()
            .map(|p| p.inputs.clone())
            .collect();
        let ft: Vec<Vec<bool>> = hellos.iter().map(|h| h.feedthrough.clone()).collect();
        let sched = schedule::plan(&names, &sources, &ft).map_err(|e| failed(e.to_string(), 0))?;
        if sched.rounds >= cosync::barrier::MAX_GROUPS {
            return Err(failed(
                format!(
                    "the feedthrough chain is {} deep; at most {} rounds per stage are supported",
                    sched.rounds,
                    cosync::barrier::MAX_GROUPS - 1
                ),
                0,
            ));
        }
        Ok((hellos, sched))
    }

    fn wait(
        &mut self,
        deadline_after: Duration,
        at: &str,
        seq: u64,
        steps_done: u64,
    ) -> Result<(), DriveError> {
        let deadline = Instant::now() + deadline_after;
        let exited = self.child_exited.clone();
        match self
            .barrier
            .wait_round(deadline, Duration::from_millis(250), || {
                !exited.load(Ordering::Acquire)
            }) {
            RoundWait::Done => Ok(()),
            RoundWait::Failed(i) => {
                std::thread::sleep(Duration::from_millis(20));
                Err(failed(
                    self.fail_child(i, &format!("failed at {at}")),
                    steps_done,
                ))
            }
            RoundWait::Interrupted => {
                std::thread::sleep(Duration::from_millis(5));
                match self.children.first_exited() {
                    Some(i) => Err(failed(
                        self.fail_child(i, &format!("died at {at}")),
                        steps_done,
                    )),
                    None => {
                        // Someone else's child? Re-arm and keep waiting.
                        self.child_exited.store(false, Ordering::Release);
                        self.wait(
                            deadline.saturating_duration_since(Instant::now()),
                            at,
                            seq,
                            steps_done,
                        )
                    }
                }
            }
            RoundWait::TimedOut(left) => {
                if let Some(i) = self.children.first_exited() {
                    return Err(failed(
                        self.fail_child(i, &format!("died at {at}")),
                        steps_done,
                    ));
                }
                let lagging: Vec<String> = self
                    .barrier
                    .lagging(seq)
                    .into_iter()
                    .map(|i| {
                        let state = process_state(self.children.list[i].pid());
                        format!("{}{state}", self.describe(i))
                    })
                    .collect();
                Err(failed(
                    format!(
                        "timeout after {:.1} s at {at}: still waiting for {left} participant(s): {}",
                        deadline_after.as_secs_f64(),
                        lagging.join(", ")
                    ),
                    steps_done,
                ))
            }
        }
    }

    fn drive(&mut self, sink: &mut dyn RecordSink) -> Result<Outcome, DriveError> {
        let n = self.network.participants.len();
        let t0 = Instant::now();
        self.barrier.issue_all(n as u32, Op::Setup, 0);
        debug_assert_eq!(self.barrier.seq(), SETUP_SEQ);
        {
            let flag = self.child_exited.clone();
            let nudger = self.barrier.nudger();
            crate::spawn::watch_children(move || {
                flag.store(true, Ordering::Release);
                nudger.nudge();
            });
        }
        self.spawn_all()?;
        let (hellos, sched) = self.handshake()?;
        let rounds = sched.rounds as u32;
        let layout = Layout::new(
            self.network
                .participants
                .iter()
                .zip(&hellos)
                .map(|(p, h)| Shape {
                    name: p.name.clone(),
                    states: h.states.clone(),
                    outputs: h.outputs.clone(),
                    signals: h.signals.clone(),
                })
                .collect(),
        );
        sink.begin(&layout).map_err(|e| failed(e, 0))?;

        // Size every service from the topology.
        let mut readers = vec![0usize; n];
        for p in &self.network.participants {
            for &s in &p.inputs {
                readers[s] += 1;
            }
        }
        let out_spec = |q: usize| ServiceSpec {
            name: format!("out/{}", self.network.participants[q].name),
            len: hellos[q].outputs.len(),
            max_publishers: 1,
            max_subscribers: readers[q].max(1),
            buffer: 4,
        };
        let records = ServiceSpec {
            name: "records".into(),
            len: 0,
            max_publishers: n,
            max_subscribers: 1,
            buffer: 2 * n + 2,
        };
        let transport = Transport::new(&self.dir.location, "coordinator", self.dir.id)
            .map_err(|e| failed(e.to_string(), 0))?;
        let record_in = transport
            .input(&records, "records")
            .map_err(|e| failed(e.to_string(), 0))?;
        for i in 0..n {
            let p = &self.network.participants[i];
            let start = Start {
                plan: sched.plans[i].clone(),
                rounds,
                output: out_spec(i),
                inputs: p
                    .inputs
                    .iter()
                    .map(|&s| InputWiring {
                        service: out_spec(s),
                        source: self.network.participants[s].name.clone(),
                    })
                    .collect(),
                records: ServiceSpec {
                    len: layout.shapes[i].record_len(),
                    ..records.clone()
                },
            };
            let line = serde_json::to_string(&start).map_err(|e| failed(e.to_string(), 0))?;
            if self.children.list[i].send_line(&line).is_err() {
                std::thread::sleep(Duration::from_millis(50));
                return Err(failed(self.fail_child(i, "failed during the handshake"), 0));
            }
        }
        self.children.close_pipes();
        let setup_timeout = Duration::from_secs_f64(10.0 + 0.05 * n as f64);
        self.wait(setup_timeout, "setup (connecting services)", SETUP_SEQ, 0)?;

        let level0 = sched.plans.iter().filter(|p| p.level == 0).count() as u32;
        let final_round = sched.rounds;
        let prime = self.barrier.issue(final_round, level0, Op::Prime, 0, 1, 0);
        debug_assert_eq!(prime, PRIME_SEQ);
        self.wait(
            self.opts.stage_timeout,
            "step 0 (priming outputs)",
            PRIME_SEQ,
            0,
        )?;
        let setup_s = t0.elapsed().as_secs_f64();

        let woken: Vec<u32> = (1..=sched.rounds)
            .map(|r| sched.woken_in(r).len() as u32)
            .collect();
        let mut row = vec![0.0; layout.width];
        let mut got = vec![false; n];
        let mut buf = Vec::new();
        let bar = self
            .opts
            .progress
            .then(|| crate::progress::bar(self.params.steps));
        let steps = self.params.steps;
        let h = self.params.h;
        let mut steps_done = 0;
        let mut interrupted = false;
        for k in 0..=steps {
            if k < steps && INTERRUPTED.load(Ordering::Relaxed) {
                interrupted = true;
                break;
            }
            let last = k == steps;
            for s in 1..=STAGES as u32 {
                if last && s > 1 {
                    break;
                }
                for r in 1..=rounds {
                    let seq =
                        self.barrier
                            .issue(r as usize, woken[r as usize - 1], Op::Round, k, s, r);
                    debug_assert_eq!(seq, round_seq(k, s, r, rounds));
                    if woken[r as usize - 1] > 0 {
                        let t = (k as f64 + STAGE_TIME[s as usize - 1]) * h;
                        let at = format!("step {k}, stage {s}, round {r} (t = {t})");
                        self.wait(self.opts.stage_timeout, &at, seq, steps_done)?;
                    }
                }
            }
            if is_recorded(k, self.params.record_every, steps) {
                got.iter_mut().for_each(|g| *g = false);
                let mut count = 0;
                while count < n {
                    let Some(head) = record_in
                        .take_any(&mut buf)
                        .map_err(|e| failed(e.to_string(), steps_done))?
                    else {
                        let missing: Vec<&str> = (0..n)
                            .filter(|&i| !got[i])
                            .map(|i| self.network.participants[i].name.as_str())
                            .collect();
                        return Err(failed(
                            format!("records of step {k} missing from: {}", missing.join(", ")),
                            steps_done,
                        ));
                    };
                    let src = head.source as usize;
                    if head.run != self.dir.id
                        || head.step != k
                        || src >= n
                        || got[src]
                        || buf.len() != layout.shapes[src].record_len()
                    {
                        return Err(failed(
                            format!(
                                "unexpected record sample {head:?} (len {}) while collecting step {k}",
                                buf.len()
                            ),
                            steps_done,
                        ));
                    }
                    got[src] = true;
                    count += 1;
                    let off = layout.offsets[src];
                    row[off..off + buf.len()].copy_from_slice(&buf);
                }
                sink.record(k, step_time(k, h), &row)
                    .map_err(|e| failed(e, steps_done))?;
            }
            steps_done = k;
            if let Some(b) = &bar {
                b.set_position(k);
            }
        }
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        let exit = self.barrier.issue_all(n as u32, Op::Exit, steps);
        if !interrupted {
            debug_assert_eq!(exit, exit_seq(steps, rounds));
        }
        // Interrupted runs skip to exit: participants leave on the stop flag.
        if interrupted {
            self.barrier.stop_all();
        } else {
            // Children now exit on purpose: wait for their acknowledgements only.
            let deadline = Instant::now() + Duration::from_secs(10);
            if let RoundWait::TimedOut(left) =
                self.barrier
                    .wait_round(deadline, Duration::from_millis(250), || true)
            {
                tracing::warn!("{left} participant(s) did not acknowledge exit; killing them");
            }
        }
        drop(record_in);
        drop(transport);
        let pids = self.children.list.iter().map(|c| c.pid()).collect();
        self.children.reap(Instant::now() + Duration::from_secs(5));
        Ok(Outcome {
            participants: n,
            pids,
            setup_s,
            steps_done,
            interrupted,
            removed_dead_runs: Vec::new(),
            rounds_per_stage: rounds,
        })
    }
}

/// ", stopped" when the process is stopped (SIGSTOP), from /proc.
fn process_state(pid: u32) -> String {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let state = stat
        .rsplit(')')
        .next()
        .and_then(|s| s.split_whitespace().next())
        .unwrap_or("");
    match state {
        "T" | "t" => ", stopped".into(),
        "Z" => ", exited".into(),
        _ => String::new(),
    }
}
