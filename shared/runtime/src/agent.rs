//! The one stage loop every participant executable runs: handshake, ports, then the
//! schedule's rounds until exit. A participant main only chooses its [`Element`].

use std::io::{BufRead, Write};
use std::time::Duration;

use crate::barrier::BarrierClient;
use crate::plane::{ControlPlane, DataPlane, DataPlaneKind, Publish, Take, WaitEnd};
use crate::protocol::{AgentConfig, Hello, PROTOCOL_VERSION, SETUP_SEQ, Start, check_start};
use crate::transport::{Blackboard, Transport};
use cosync_core::clock::{Clock, Command, Op, Wake};
use cosync_core::element::Element;
use cosync_core::event::{Pending, Switchable};
use cosync_core::method::Workspace;
use cosync_core::network::ElementConfig;
use cosync_core::record::is_recorded;

mod adaptive;
mod discrete;
mod stage_io;
pub use adaptive::first_attempt;

/// Why a participant stopped early. Printed on stderr, where the coordinator reads it.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error("handshake: {0}")]
    Handshake(#[from] HandshakeError),
    #[error("handshake: {0}")]
    Config(#[source] crate::wire::ConfigError),
    #[error("handshake: {0}")]
    RunInfo(#[from] crate::protocol::RunInfoError),
    #[error("handshake: {0}")]
    Start(#[from] crate::protocol::StartError),
    #[error(transparent)]
    Barrier(#[from] crate::barrier::OpenError),
    #[error(transparent)]
    Transport(#[from] crate::transport::TransportError),
    #[error("protocol: expected {expected}, the coordinator sent {got:?}")]
    Sequence { expected: String, got: Command },
    #[error("{variable} is {value} at step {step} (t = {}), stage {stage}", cosync_core::record::human_time(*t))]
    NonFinite {
        variable: String,
        value: f64,
        step: u64,
        stage: u32,
        t: f64,
    },
    #[error("the coordinator is gone: {0}")]
    Orphaned(#[from] NotCoordinator),
    #[error("event mode at t = {t} failed: {error}")]
    Event {
        t: f64,
        error: Box<cosync_core::element::EventError>,
    },
    /// Its discrete state could not be saved for the checkpoint of `step`.
    #[error("saving its discrete state for the checkpoint of step {step}: {error}")]
    DiscreteState {
        step: u64,
        error: Box<cosync_core::element::DiscreteStateError>,
    },
    #[error("writing its discrete state into {}: {source}", path.display())]
    DiscreteWrite {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
}

/// What went wrong before the participant's first stage.
#[derive(Debug, thiserror::Error)]
pub enum HandshakeError {
    #[error("reading the configuration: {0}")]
    ReadConfig(#[source] std::io::Error),
    #[error("writing hello: {0}")]
    WriteHello(#[source] std::io::Error),
    #[error("reading start: {0}")]
    ReadStart(#[source] std::io::Error),
    #[error("start line: {source}: {line:?}")]
    StartLine {
        source: crate::wire::StartLineError,
        line: String,
    },
    #[error("method {method} is adaptive but the configuration has no step control")]
    NoStepControl { method: &'static str },
    #[error("coordinator speaks protocol {}, this agent {}", coordinator.map_or_else(|| "?".to_string(), |v| v.to_string()), crate::protocol::PROTOCOL_VERSION)]
    InProcessProtocol { coordinator: Option<u64> },
    #[error("in-process request is not valid: {0}")]
    InProcessJson(#[source] serde_json::Error),
    #[error("in-process request is not valid: {0}")]
    InProcessInvalid(#[source] crate::wire::InvalidConfig),
}

/// Reads the configuration line from stdin.
pub fn read_config() -> Result<AgentConfig, AgentError> {
    parse_config(&read_line()?)
}

/// Reads the first line from stdin (the configuration, or an in-process request).
pub fn read_line() -> Result<String, AgentError> {
    let mut line = String::new();
    std::io::stdin()
        .lock()
        .read_line(&mut line)
        .map_err(HandshakeError::ReadConfig)?;
    Ok(line)
}

/// The configuration in `line` (the wire form, checked and converted: crate::wire).
pub fn parse_config(line: &str) -> Result<AgentConfig, AgentError> {
    AgentConfig::from_line(line).map_err(AgentError::Config)
}

/// Pins this process to one of the CPUs it may use, round-robin by participant index.
///
/// Left to itself, Linux tends to wake the participants of a round on the waker's core, so on
/// two cores most of a round's work queues on one of them (measured: 1.4 CPU seconds per wall
/// second for compute-heavy participants). Spreading participants evenly lets both cores work
/// every round. `COSYNC_NO_PIN=1` turns it off.
pub fn pin_to_core(index: usize) {
    if std::env::var_os("COSYNC_NO_PIN").is_some() {
        return;
    }
    let Ok(allowed) = rustix::thread::sched_getaffinity(None) else {
        return;
    };
    let cpus: Vec<usize> = (0..rustix::thread::CpuSet::MAX_CPU)
        .filter(|&c| allowed.is_set(c))
        .collect();
    if cpus.len() < 2 {
        return;
    }
    let mut one = rustix::thread::CpuSet::new();
    one.set(cpus[index % cpus.len()]);
    let _ = rustix::thread::sched_setaffinity(None, &one);
}

/// Makes this process die with its coordinator, and checks the coordinator is its parent.
pub fn bind_to_coordinator(coordinator_pid: u32) -> Result<(), AgentError> {
    let _ = rustix::process::set_parent_process_death_signal(Some(rustix::process::Signal::KILL));
    Ok(parent_alive(coordinator_pid)?)
}

/// This process's parent is not (or no longer) the coordinator that configured it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("parent is pid {parent}, not the coordinator {coordinator}")]
pub struct NotCoordinator {
    pub parent: u32,
    pub coordinator: u32,
}

fn parent_alive(coordinator: u32) -> Result<(), NotCoordinator> {
    let parent = rustix::process::getppid().map_or(0, |p| p.as_raw_nonzero().get() as u32);
    if parent == coordinator {
        Ok(())
    } else {
        Err(NotCoordinator {
            parent,
            coordinator,
        })
    }
}

/// An element the stage loop runs as it is — a built-in model as its own type, whose
/// outputs and derivative the fixed-step loop then calls directly (inlined), not through a
/// `dyn Element` on every stage — and lends as a `dyn Element` where the loop takes one
/// (adaptive runs, scheduled events, the hello). Implemented for every element type and for
/// `dyn Element` itself.
pub trait AsElement: Element {
    fn as_dyn(&mut self) -> &mut dyn Element;
    fn as_dyn_ref(&self) -> &dyn Element;
}

impl<T: Element> AsElement for T {
    fn as_dyn(&mut self) -> &mut dyn Element {
        self
    }
    fn as_dyn_ref(&self) -> &dyn Element {
        self
    }
}

impl AsElement for dyn Element + '_ {
    fn as_dyn(&mut self) -> &mut dyn Element {
        self
    }
    fn as_dyn_ref(&self) -> &dyn Element {
        self
    }
}

/// Runs a participant to the end: what every agent main calls after reading its config.
pub fn serve<E: AsElement + ?Sized>(
    config: &AgentConfig,
    element: &mut E,
) -> Result<(), AgentError> {
    bind_to_coordinator(config.run.coordinator_pid)?;
    // Nothing a participant creates is for anyone else: owner-only whatever the inherited
    // umask (iceoryx2 sets its own modes; this covers everything else).
    rustix::process::umask(rustix::fs::Mode::from_raw_mode(0o077));
    let p = &config.participant;
    let hello = hello(config, element.as_dyn_ref());
    let start = exchange(&hello)?;
    check_start(&start, p)?;
    let barrier = BarrierClient::open(
        std::path::Path::new(&config.run.barrier),
        config.run.secret_words()?,
        config.index,
    )?;
    let run = config.run.run_id()?;
    let node_name = format!("{}-{}", p.name, std::process::id());
    let location = &config.run.location;
    match start.data_plane {
        DataPlaneKind::Blackboard => {
            let plane = Blackboard::participant(location, &node_name, run)?;
            run_on(config, &start, hello, barrier, plane, element)
        }
        DataPlaneKind::PubSub => {
            let plane = Transport::participant(location, &node_name, run)?;
            run_on(config, &start, hello, barrier, plane, element)
        }
    }
}

/// The stage loop on any pair of planes, once the handshake is done: opens the ports, reports
/// setup done, walks the participant's rounds until exit. [`serve`] calls it with the futex
/// barrier and an iceoryx2 plane; another transport calls it with its own.
pub fn run_on<C: ControlPlane, D: DataPlane, E: AsElement + ?Sized>(
    config: &AgentConfig,
    start: &Start,
    hello: Hello,
    control: C,
    plane: D,
    element: &mut E,
) -> Result<(), AgentError> {
    match Runner::connect(config, start, hello, control, plane)? {
        Some(runner) => runner.run(element),
        None => Ok(()),
    }
}

/// The hello of the participant `config` configures, whose element is `element`.
pub fn hello(config: &AgentConfig, element: &dyn Element) -> Hello {
    let p = &config.participant;
    Hello {
        // An adaptive run's configuration is protocol 2: answered in kind.
        protocol: if crate::protocol::speaks(config.protocol) {
            config.protocol
        } else {
            PROTOCOL_VERSION
        },
        secret: config.run.secret.clone(),
        name: p.name.clone(),
        states: element.state_names(),
        outputs: element.output_names(),
        signals: element.signal_names(),
        feedthrough: element.feedthrough(),
        x0: p.x0.clone(),
        sigma: element.sigma(),
        data_planes: vec![DataPlaneKind::Blackboard],
        events: element.has_events(),
    }
}

/// Writes the hello, reads the start line.
pub fn exchange(hello: &Hello) -> Result<Start, AgentError> {
    let text = hello.to_line();
    let mut out = std::io::stdout().lock();
    writeln!(out, "{text}")
        .and_then(|_| out.flush())
        .map_err(HandshakeError::WriteHello)?;
    let mut line = String::new();
    std::io::stdin()
        .lock()
        .read_line(&mut line)
        .map_err(HandshakeError::ReadStart)?;
    Start::from_line(&line).map_err(|source| HandshakeError::StartLine { source, line }.into())
}

/// How long a participant waits for every other board before it opens its inputs anyway
/// (they then retry until their boards exist): bounds the cost of a participant that never
/// counts itself, such as one built on a runtime without the two-phase setup.
const BOARDS_PATIENCE: Duration = Duration::from_secs(5);

/// A participant's stage loop over a control plane `C` and a data plane `D`.
struct Runner<'a, C: ControlPlane, D: DataPlane> {
    config: &'a AgentConfig,
    start: &'a Start,
    hello: Hello,
    control: C,
    // Field order is drop order: ports before the node.
    output: D::Publisher,
    record: D::RecordPublisher,
    inputs: Vec<D::Subscriber>,
    _plane: D,
    /// Liveness-check interval while waiting, and how long a sample the clock says is due may
    /// take to arrive after the wake.
    slice: Duration,
}

impl<'a, C: ControlPlane, D: DataPlane> Runner<'a, C, D> {
    fn connect(
        config: &'a AgentConfig,
        start: &'a Start,
        hello: Hello,
        control: C,
        plane: D,
    ) -> Result<Option<Self>, AgentError> {
        let slice = Duration::try_from_secs_f64(config.run.wait_slice_s.clamp(0.01, 10.0))
            .unwrap_or(Duration::from_millis(200));
        // Two phases: everything this participant creates, then (once every participant has
        // created its board) what it opens of others, so that no reader retries.
        let output = plane.publisher(&start.output, config.index as u32)?;
        let record = plane.record_publisher(&start.records, config.index as u32)?;
        let pid = config.run.coordinator_pid;
        match control.boards_created(slice, BOARDS_PATIENCE, || parent_alive(pid)) {
            Ok(()) => {}
            Err(WaitEnd::Stopped) => return Ok(None),
            Err(WaitEnd::Abandoned(why)) => return Err(AgentError::Orphaned(why)),
        }
        let inputs = start
            .inputs
            .iter()
            .map(|w| plane.subscriber(&w.service, &w.source))
            .collect::<Result<Vec<_>, _>>()?;
        // Pinned only now: iceoryx2's setup creates files in directories every participant
        // shares, and a pinned process that waits for a directory lock held by one on the
        // other CPU leaves its CPU idle instead of letting the scheduler move work there
        // (1,024 participants: a third of both CPUs idle while connecting; BENCHMARKS.md §7).
        pin_to_core(config.index);
        control.done(SETUP_SEQ);
        Ok(Some(Self {
            config,
            start,
            hello,
            control,
            output,
            record,
            inputs,
            _plane: plane,
            slice,
        }))
    }

    /// Waits for command `expected` on `wake`'s group and checks it; `None` when the
    /// coordinator stopped the run. Always inlined: it is on every round's path.
    #[inline(always)]
    fn wait(&self, expected: Command, wake: Wake) -> Result<Option<()>, AgentError> {
        let pid = self.config.run.coordinator_pid;
        let cmd = match self
            .control
            .wait_for(wake.group(), expected.seq, self.slice, || parent_alive(pid))
        {
            Ok(cmd) => cmd,
            Err(WaitEnd::Stopped) => return Ok(None),
            Err(WaitEnd::Abandoned(why)) => return Err(AgentError::Orphaned(why)),
        };
        let Command { seq, op, .. } = expected;
        let round = op == Op::Round;
        if cmd.seq == seq
            && cmd.op == op
            && (!round
                || (cmd.step == expected.step
                    && cmd.stage == expected.stage
                    && cmd.round == expected.round))
        {
            Ok(Some(()))
        } else {
            // Only a round's tag is checked; the others are shown as zeros.
            let (step, stage, round) = if round {
                (expected.step, expected.stage, expected.round)
            } else {
                (0, 0, 0)
            };
            Err(AgentError::Sequence {
                expected: format!("{op:?} seq {seq} (step {step}, stage {stage}, round {round})"),
                got: cmd,
            })
        }
    }

    /// Takes the samples of `ports` due at (step, stage) into their places in `inbuf`.
    #[inline(always)]
    fn take(
        &self,
        step: u64,
        stage: u32,
        ports: &[stage_io::Port],
        inbuf: &mut [f64],
    ) -> Result<(), AgentError> {
        for port in ports {
            let values = &mut inbuf[port.values.clone()];
            self.inputs[port.index].take(step, stage, values, self.slice)?;
        }
        Ok(())
    }

    fn run<E: AsElement + ?Sized>(self, element: &mut E) -> Result<(), AgentError> {
        if self.start.method.is_adaptive() || self.start.events {
            return self.run_adaptive(element.as_dyn());
        }
        // A participant without scheduled events computes with its element itself: no
        // indirection through `Switchable` on every call of the stage loop.
        if self.config.events.is_empty() {
            return self.run_fixed(element, |_, _, _| {});
        }
        // Scheduled events replace the element or change the state at step boundaries.
        let mut element = Switchable::new(element.as_dyn());
        let mut events = Pending::new(&self.config.events);
        let first_step = self.config.first_step;
        if first_step > 0 {
            events.resume_at(first_step, &mut element);
        }
        self.run_fixed(&mut element, |step, element, ws| {
            events.at(step, element, &mut ws.x, &mut ws.stage_x)
        })
    }

    /// The fixed-step stage loop with `element`; `at_step` applies the scheduled events of a
    /// step at the boundary before its first stage.
    fn run_fixed<E: Element + ?Sized>(
        self,
        element: &mut E,
        mut at_step: impl FnMut(u64, &mut E, &mut Workspace),
    ) -> Result<(), AgentError> {
        let first_step = self.config.first_step;
        let h = self.config.h;
        let steps = self.config.steps;
        let every = self.config.record_every;
        let plan = &self.start.plan;
        let clock =
            Clock::new(self.start.method, steps, self.start.rounds, h).starting_at(first_step);
        let mut ws = Workspace::new(self.start.method, &self.hello.x0);
        let mut io = self.stage_io(ws.x.len());
        if plan.level == 0 {
            let (prime, wake) = clock.prime();
            if self.wait(prime, wake)?.is_none() {
                return Ok(());
            }
            let first = clock.stage(first_step, 1);
            self.publish_outputs(&mut io, element, &ws.stage_x, &first)?;
            self.control.done(prime.seq);
        }

        // With its derivative round last in the stage, the iterator has the next stage when
        // the derivative is done: not formed a second time.
        let derivative_last = plan.output_round.is_none_or(|o| o <= plan.derivative_round);
        let mut rounds = clock.rounds_of(plan);
        while let Some(round) = rounds.next() {
            let st = round.stage;
            let (k, s) = (st.step, st.stage);
            if self.wait(round.command(), round.wake())?.is_none() {
                return Ok(());
            }
            let r = round.round as usize;
            if plan.output_round == Some(r) {
                self.output_round(&mut io, element, &ws.stage_x, &st)?;
            }
            if plan.derivative_round == r {
                let recorded = s == 1 && is_recorded(k, every, steps);
                self.derivative_round(&mut io, element, &mut ws, &st, recorded)?;
                let next = if derivative_last {
                    rounds.upcoming()
                } else {
                    clock.next_stage(&st)
                };
                if let Some(next) = next {
                    ws.advance(s, h);
                    if next.stage == 1 {
                        at_step(next.step, element, &mut ws);
                    }
                    if plan.level == 0 {
                        self.publish_outputs(&mut io, element, &ws.stage_x, &next)?;
                    }
                }
            }
            self.control.done(round.seq);
        }
        self.finish(clock.exit())
    }
}

// Test-only faults (`COSYNC_FAULT`) exist only with the `fault-injection` feature.
use crate::fault::Fault;

/// Publishes outputs tagged (step, stage), applying a test fault if one is set.
#[inline]
fn publish(
    output: &impl Publish,
    fault: &Fault,
    step: u64,
    stage: u32,
    values: &[f64],
) -> Result<(), AgentError> {
    // Once, unless a test build was told otherwise (fault.rs).
    for _ in 0..fault.copies(step, stage) {
        output.publish(step, stage, values)?;
    }
    Ok(())
}

/// What a built-in agent executable's `main` does with a normal end of
/// [`main_builtin`]: print the build id on stdout (`--build-id`), or nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Finished {
    /// Asked `--build-id`: print this on stdout.
    BuildId(&'static str),
    /// The run ended normally.
    Run,
}

/// Why a built-in agent stopped early: its [`Display`](std::fmt::Display) is the one line for
/// stderr (where the coordinator reads it), [`BuiltinExit::conclude`] gives the process exit code.
#[derive(Debug, thiserror::Error)]
pub enum BuiltinError {
    /// The configuration line could not be read (exit code 2).
    #[error("error: {0}")]
    Unreadable(AgentError),
    /// The configuration is for another kind of participant (exit code 2).
    #[error("{name}: error: this executable runs {expected:?} participants, not {got:?}")]
    WrongKind {
        name: String,
        expected: cosync_core::network::ParticipantKind,
        got: cosync_core::network::ParticipantKind,
    },
    /// The configuration is for a custom agent (exit code 2).
    #[error("{name}: error: not a built-in model")]
    NotBuiltIn { name: String },
    /// The run failed (exit code 1).
    #[error("{name}: error: {source}")]
    Failed { name: String, source: AgentError },
}

/// A [`BuiltinError`] and, when the run had started, the participant's barrier slot to mark
/// failed: `main` prints the error first (so the coordinator, woken by the failure, finds the
/// line in the agent's stderr), then calls [`BuiltinExit::conclude`].
#[derive(Debug)]
pub struct BuiltinExit {
    pub error: BuiltinError,
    config: Option<Box<AgentConfig>>,
}

impl std::fmt::Display for BuiltinExit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.error.fmt(f)
    }
}

impl BuiltinExit {
    /// Marks the participant failed in the barrier (when its run had started, so that the
    /// coordinator wakes at once) and returns the exit code: 2 for a configuration that does
    /// not fit, 1 for a failed run.
    pub fn conclude(&self) -> u8 {
        if let Some(config) = &self.config {
            fail_barrier(config);
        }
        match self.error {
            BuiltinError::Failed { .. } => 1,
            _ => 2,
        }
    }
}

/// The work of a built-in agent executable: configuration from stdin, element from it,
/// serve. Prints nothing: its `main` prints the build id or the error and exits.
pub fn main_builtin(
    expected: cosync_core::network::ParticipantKind,
) -> Result<Finished, BuiltinExit> {
    // `--build-id`: which sources this executable was built from (the coordinator asks before
    // it uses a separate agent executable, so that a stale build is never run).
    if std::env::args().skip(1).any(|a| a == "--build-id") {
        return Ok(Finished::BuildId(crate::BUILD_ID));
    }
    let refuse = |error| BuiltinExit {
        error,
        config: None,
    };
    let config = read_config().map_err(|e| refuse(BuiltinError::Unreadable(e)))?;
    let name = config.participant.name.clone();
    if config.participant.kind != expected {
        return Err(refuse(BuiltinError::WrongKind {
            name,
            expected,
            got: config.participant.kind,
        }));
    }
    // A built-in model runs as its own type ([`AsElement`]): the same element
    // `ElementConfig::build` boxes, without the indirection on every stage.
    let served = match &config.participant.element {
        ElementConfig::Plant(p) => serve(&config, &mut p.clone()),
        ElementConfig::Exosystem(e) => serve(&config, &mut e.clone()),
        ElementConfig::Edge(e) => serve(&config, &mut e.clone()),
        ElementConfig::Block(b) => serve(&config, &mut b.clone()),
        ElementConfig::Custom(_) => return Err(refuse(BuiltinError::NotBuiltIn { name })),
    };
    match served {
        Ok(()) => Ok(Finished::Run),
        Err(source) => Err(BuiltinExit {
            error: BuiltinError::Failed { name, source },
            config: Some(Box::new(config)),
        }),
    }
}

/// Marks this participant failed in the barrier so the coordinator wakes at once.
pub fn fail_barrier(config: &AgentConfig) {
    if let Ok(secret) = config.run.secret_words()
        && let Ok(b) = BarrierClient::open(
            std::path::Path::new(&config.run.barrier),
            secret,
            config.index,
        )
    {
        b.fail();
    }
}
