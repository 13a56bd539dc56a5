//! `coordinator check-agent -- <command> [args]`: runs one agent executable against a
//! scripted coordinator and says, in plain words, whether it follows the participant
//! protocol (docs/protocol.md).
//!
//! The scripted run is a real one — its own run directory, barrier segment and iceoryx2
//! services — with one participant, the agent, and two scripted sources whose outputs
//! check-agent publishes itself: for a node plant the exosystem `exo1` (d) and the neighbour
//! `node2` (y), with a Theorem 1 controller (internal model of a constant disturbance and
//! adaptive gain); for an edge element (`--edge`) its endpoints `node1` and `node2`. Every
//! source publishes the inputs of a stage one stage ahead of time, so an agent that reads the
//! same stage's input before publishing an output it declared state-only is caught.
//!
//! Checks, in order: the handshake and protocol version, the declared dimensions, a few
//! steps of stages answered with correctly tagged outputs and records and a clean exit (with
//! an adaptive method the attempts of protocol 2, `attempts.rs`), two identical runs giving
//! identical numbers, and for every input port declared without
//! feedthrough, that the output of a stage does not change when only that stage's input on
//! that port changes. Exit code 0 when all pass, 1 at the first failure (with its reason),
//! 2 for bad usage.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use cosync_core::clock::{Clock, Wake};
use cosync_core::element::NodeControl;
use cosync_core::method::Method;
use cosync_core::models::{ControllerMode, Exosystem, NodeController};
use cosync_core::network::{
    CustomElement, EdgeWiring, ElementConfig, NodeWiring, ParticipantConfig, ParticipantKind,
};
use cosync_core::schedule::{self, Plan};
use cosync_core::topology::{CustomAgent, Location};
use cosync_runtime::barrier::BarrierHost;
use cosync_runtime::plane::RoundWait;
use cosync_runtime::plane::{ControlHost, DataPlane, DataPlaneKind, Publish, Take};
use cosync_runtime::protocol::{
    self, ADAPTIVE_PROTOCOL_VERSION, AgentConfig, Hello, HelloError, PROTOCOL_VERSION,
};
use cosync_runtime::transport::{Blackboard, Transport, TransportError};

pub mod attempts;

use crate::error::Outcome;
use crate::rundir::RunDir;
use crate::spawn::describe_status;

/// How `check-agent` ends when it does not pass.
#[derive(Debug, thiserror::Error)]
pub enum CheckAgentError {
    /// Bad usage (exit 2).
    #[error(transparent)]
    Usage(#[from] UsageError),
    /// The agent does not follow the protocol (exit 1, the version it was checked against);
    /// its report on stdout ends with the failure.
    #[error("{0}")]
    Fails(CheckError, u32),
}

impl cosync_core::exit::ExitStatus for CheckAgentError {
    fn exit_code(&self) -> u8 {
        match self {
            Self::Usage(_) => cosync_core::exit::EXIT_BAD_INPUT,
            Self::Fails(..) => cosync_core::exit::EXIT_FAILED,
        }
    }
}

impl CheckAgentError {
    /// What to print on stdout, before anything on stderr: a failure's closing lines.
    pub fn stdout(&self) -> String {
        match self {
            Self::Usage(_) => String::new(),
            Self::Fails(why, protocol) => format!(
                "  FAIL  {why}\nfail: the agent does not follow protocol {protocol} (see above)\n"
            ),
        }
    }
}

/// Bad usage of `check-agent` (exit 2, printed as `error: …`).
#[derive(Debug, thiserror::Error)]
pub enum UsageError {
    #[error("--params: expected a JSON object, found {0}")]
    ParamsNotAnObject(serde_json::Value),
    #[error("--params: not valid JSON: {0}")]
    ParamsJson(serde_json::Error),
    #[error("--timeout: expected a number of seconds > 0")]
    Timeout,
    #[error("no agent command given (coordinator check-agent -- <command> [args])")]
    NoCommand,
    #[error(transparent)]
    Command(crate::find::Unresolved),
}

/// The first check the agent fails, or what kept check-agent from running it (exit 1; the
/// report's `FAIL` line is its `Display`).
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    #[error("cannot create a run directory: {0}")]
    RunDir(std::io::Error),
    #[error("cannot create the barrier: {0}")]
    Barrier(std::io::Error),
    #[error("{path}: {source}")]
    Log {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot start `{program}`: {source}")]
    Spawn {
        program: String,
        source: std::io::Error,
    },
    #[error("check-agent's own iceoryx2 ports: {0}")]
    OwnPorts(TransportError),
    #[error("restricting the run's shared memory: {0}")]
    Permissions(std::io::Error),
    #[error("{0}")]
    Schedule(schedule::AlgebraicLoop),
    /// The agent process stopped talking: `the agent <what> (it <how it ended>)<stderr>`.
    #[error("the agent {what}{}{stderr}", status.as_ref().map_or_else(String::new, |s| format!(" (it {s})")))]
    Agent {
        what: String,
        status: Option<String>,
        stderr: String,
    },
    #[error("handshake: the agent's first line is not a valid hello ({source}): {line:?}")]
    NotAHello {
        source: serde_json::Error,
        line: String,
    },
    #[error(transparent)]
    Hello(HelloProblem),
    #[error("stages: {0}")]
    Stages(StagesError),
    #[error("records: {0}")]
    Records(RecordsError),
    #[error("exit: {0}")]
    Exit(ExitError),
    #[error("determinism: two identical runs gave different numbers: {0}")]
    Determinism(Difference),
    #[error("feedthrough: {0}")]
    Feedthrough(FeedthroughError),
    #[error("attempts: {0}")]
    Attempts(attempts::AttemptsError),
}

/// A hello that does not fit the configuration, worded for the agent's author.
#[derive(Debug, thiserror::Error)]
pub enum HelloProblem {
    #[error(
        "handshake: the agent speaks protocol version {got}, the configuration asked for {expected}"
    )]
    Version { got: u32, expected: u32 },
    #[error("handshake: the agent did not echo the configuration's secret")]
    Secret,
    #[error("handshake: the agent calls itself {got:?}, its configuration names it {expected:?}")]
    Name { got: String, expected: String },
    #[error(
        "dimensions: the agent declares {declared} outputs {outputs:?}; a {kind} has exactly one (q = 1)"
    )]
    Outputs {
        declared: usize,
        outputs: Vec<String>,
        kind: &'static str,
    },
    #[error(
        "dimensions: the agent declares feedthrough for {declared} input ports, its configuration lists {inputs}"
    )]
    Feedthrough { declared: usize, inputs: usize },
    #[error(
        "dimensions: the agent declares {states} states {names:?} but an initial state of {x0} values"
    )]
    X0Length {
        states: usize,
        names: Vec<String>,
        x0: usize,
    },
    #[error("dimensions: the agent's initial state holds {0}")]
    NotFinite(f64),
    #[error(
        "dimensions: the name {name:?} is declared twice (states, outputs and signals name result columns)"
    )]
    Twice { name: String },
    #[error("handshake: the agent {0}")]
    Other(HelloError),
}

#[derive(Debug, thiserror::Error)]
pub enum StagesError {
    #[error(
        "the agent did not publish its output of step {step}, stage {stage} when the schedule says it must (plan {plan:?})"
    )]
    Missing { step: u64, stage: u32, plan: Plan },
    #[error(
        "the agent published a sample tagged step {got_step}, stage {got_stage} where step {step}, stage {stage} was due (a stale or wrong stage tag)"
    )]
    WrongTag {
        got_step: u64,
        got_stage: u32,
        step: u64,
        stage: u32,
    },
    #[error(transparent)]
    Transport(TransportError),
}

#[derive(Debug, thiserror::Error)]
pub enum RecordsError {
    #[error(transparent)]
    Transport(TransportError),
    #[error("the agent published no record of step {0}")]
    NoRecord(u64),
    #[error(
        "the record after step {k} is tagged step {step}, stage {stage}, source {source_index} (expected step {k}, stage 1, source 0)"
    )]
    Tag {
        k: u64,
        step: u64,
        stage: u32,
        source_index: u32,
    },
    #[error(
        "the record of step {k} has {len} values, the hello declares {expected} (states, outputs, signals)"
    )]
    Length { k: u64, len: usize, expected: usize },
    #[error("none")]
    None,
    #[error(
        "the state recorded at step 0 is {recorded:?}, the hello declared the initial state {x0:?}"
    )]
    InitialState { recorded: Vec<f64>, x0: Vec<f64> },
    #[error(
        "the output recorded at step {k} is {recorded:?}, the agent published {published:?} for step {k}, stage 1"
    )]
    Output {
        k: u64,
        recorded: Vec<f64>,
        published: Vec<f64>,
    },
}

#[derive(Debug, thiserror::Error)]
pub enum ExitError {
    #[error("the agent acknowledged exit, then {status}{stderr}")]
    Then { status: String, stderr: String },
    #[error("the agent acknowledged exit but was still running {0:.1} s later")]
    StillRunning(f64),
}

/// The first difference between two identical runs.
#[derive(Debug, thiserror::Error)]
pub enum Difference {
    #[error("their hellos differ: {0:?} and {1:?}")]
    Hellos(Box<Hello>, Box<Hello>),
    #[error("the output of step {step}, stage {stage} is {a:?} in one and {b:?} in the other")]
    Output {
        step: u64,
        stage: u32,
        a: Vec<f64>,
        b: Vec<f64>,
    },
    #[error("the record of step {step} is {a:?} in one and {b:?} in the other")]
    Record { step: u64, a: Vec<f64>, b: Vec<f64> },
    #[error("the error part of attempt {attempt} is {a:?} in one and {b:?} in the other")]
    ErrorPart { attempt: u64, a: f64, b: f64 },
}

#[derive(Debug, thiserror::Error)]
pub enum FeedthroughError {
    #[error("{port} is declared state-only, but the output of step {k}, stage {s} changed from {from:?} to {to:?} when only that port's input of step {k}, stage {s} changed (by {PROBE_DELTA}): the output depends on the same stage's input; declare feedthrough for it", k = probe.0, s = probe.1)]
    SameStage {
        port: String,
        probe: (u64, u32),
        from: Vec<f64>,
        to: Vec<f64>,
    },
    #[error("the output of step {step}, stage {stage} changed when only {port}'s input of the later step {k}, stage {s} changed: the agent reads inputs ahead of their stage", k = probe.0, s = probe.1)]
    ReadsAhead {
        step: u64,
        stage: u32,
        port: String,
        probe: (u64, u32),
    },
}

/// Why the agent's stdout gave no more lines.
#[derive(Debug)]
enum StdoutEnd {
    Closed,
    Unreadable(std::io::Error),
}

impl std::fmt::Display for StdoutEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Closed => f.write_str("closed its stdout"),
            Self::Unreadable(e) => write!(f, "made its stdout unreadable ({e})"),
        }
    }
}

/// What `coordinator check-agent` checks, and how (its options).
#[derive(Debug, Clone)]
pub struct CheckAgentOptions {
    /// Check it as an edge element (inputs: the outputs y of its two endpoints) instead of
    /// a node plant.
    pub edge: bool,
    /// The `params` table handed to the agent, as a JSON object.
    pub params: String,
    /// Declare `feedthrough = true` in the agent's configuration, as the topology key does.
    pub feedthrough: bool,
    /// The integration method of the scripted runs (`[simulation] method`: `euler`, `heun`,
    /// `rk3`, `rk4`, or adaptive `bs32`, `dopri5`: protocol 2 with scripted decisions), sent
    /// to the agent in its start line.
    pub method: Method,
    /// Steps of each scripted run (h = 0.01).
    pub steps: u64,
    /// Seconds to wait for the handshake, for each stage and for the exit.
    pub timeout: f64,
    /// The agent's command and its arguments (after `--`).
    pub command: Vec<String>,
}

const H: f64 = 0.01;
/// The edge element's incidence entries at its endpoints node1 and node2.
const EDGE_B: (f64, f64) = (-0.5, 0.5);
const PROBE_DELTA: f64 = 0.25;
/// How long a sample the agent must have published before it reported the round done may
/// take to arrive (on shared memory it is there at once; a miss is the agent's fault).
const RECEIVE_PATIENCE: Duration = Duration::from_millis(200);

/// Everything about the scripted run but the agent's answers.
struct Script {
    edge: bool,
    params: serde_json::Value,
    feedthrough: bool,
    method: Method,
    steps: u64,
    timeout: Duration,
    program: String,
    args: Vec<String>,
}

/// What one scripted run saw.
#[derive(Clone, Debug, PartialEq)]
struct Seen {
    hello: Hello,
    plan: Plan,
    /// (step, stage, outputs) in publication order.
    outputs: Vec<(u64, u32, Vec<f64>)>,
    /// (step, record) for every step.
    records: Vec<(u64, Vec<f64>)>,
    /// (attempt, error part) after every attempt of an adaptive method, as the agent
    /// reported them in its barrier slot.
    errors: Vec<(u64, f64)>,
}

impl Script {
    /// The protocol the configuration asks for: 2 with an adaptive method (§5a).
    fn protocol(&self) -> u32 {
        if self.method.is_adaptive() {
            ADAPTIVE_PROTOCOL_VERSION
        } else {
            PROTOCOL_VERSION
        }
    }

    fn agent_name(&self) -> &'static str {
        if self.edge { "edge1" } else { "node1" }
    }

    fn source_names(&self) -> [&'static str; 2] {
        if self.edge {
            ["node1", "node2"]
        } else {
            ["exo1", "node2"]
        }
    }

    fn port_name(&self, port: usize) -> String {
        let what = if self.edge || port == 1 { "y" } else { "d" };
        format!(
            "port {} ({what} from {})",
            port + 1,
            self.source_names()[port]
        )
    }

    fn describe(&self) -> &'static str {
        if self.edge {
            "an edge element between node1 and node2 (b = (-0.5, 0.5))"
        } else {
            "a node plant with an exosystem, one neighbour (a = 0.5) and a Theorem 1 controller (mode full, constant internal model)"
        }
    }

    fn participant(&self) -> ParticipantConfig {
        let agent = CustomAgent {
            command: self.program.clone(),
            args: self.args.clone(),
            working_dir: None,
            params: self.params.clone(),
            feedthrough: self.feedthrough,
            x0: None,
            sigma: None,
            location: Location::default(),
            field: String::new(),
            outputs: 1,
        };
        let (kind, node, edge) = if self.edge {
            (ParticipantKind::Edge, None, Some(EdgeWiring { b: EDGE_B }))
        } else {
            (ParticipantKind::Plant, Some(node_wiring()), None)
        };
        ParticipantConfig {
            name: self.agent_name().into(),
            kind,
            id: 1,
            element: ElementConfig::Custom(CustomElement { agent, node, edge }),
            x0: Vec::new(),
            inputs: vec![1, 2],
        }
    }

    /// The scripted input of `port` at stage (k, s), at time `t`.
    fn input(&self, port: usize, k: u64, s: u32, t: f64, perturb: Option<usize>) -> f64 {
        let base = scripted_input(port, t);
        if perturb == Some(port) && (k, s) == self.probe() {
            base + PROBE_DELTA
        } else {
            base
        }
    }

    /// The stage whose inputs the feedthrough check changes: stage 2 of step 1, or step 2
    /// of a one-stage method.
    fn probe(&self) -> (u64, u32) {
        if self.method.stages() >= 2 {
            (1, 2)
        } else {
            (2, 1)
        }
    }

    /// Every evaluated stage in order, as (step tag, stage, t): the method's stages per
    /// step, then stage 1 of the final step; with an adaptive method the script's attempts'
    /// stages, then the final evaluation's.
    fn stages(&self) -> Vec<(u64, u32, f64)> {
        if self.method.is_adaptive() {
            return attempts::clock_attempts(self.method, 1, self.steps)
                .iter()
                .flat_map(|a| a.stages())
                .map(|s| (s.step, s.stage, s.t))
                .collect();
        }
        Clock::new(self.method, self.steps, 1, H)
            .stages()
            .map(|s| (s.step, s.stage, self.method.stage_time(s.step, s.stage, H)))
            .collect()
    }
}

/// The node plant's wiring: an exosystem's d, one neighbour (a = 0.5) and a Theorem 1
/// controller (mode full, constant internal model, zero initial state).
fn node_wiring() -> NodeWiring {
    let control = NodeControl::Theorem1(NodeController {
        mode: ControllerMode::Full,
        gamma: 1.0,
        gain: 1.0,
        internal_model: Some(Exosystem::constant()),
    });
    NodeWiring {
        control: Some(control),
        disturbed: true,
        neighbor_weights: vec![0.5],
        edge_b: Vec::new(),
        control_x0: vec![0.0, 0.0],
        extra_inputs: 0,
    }
}

/// The scripted sources' output on `port` at time `t`.
fn scripted_input(port: usize, t: f64) -> f64 {
    match port {
        0 => 0.3 + 0.2 * (3.0 * t).sin(),
        _ => -0.4 + 0.5 * (2.0 * t).cos(),
    }
}

/// The agent process: killed and reaped on drop.
struct Agent {
    child: Child,
    stdin: Option<ChildStdin>,
    lines: mpsc::Receiver<Result<String, StdoutEnd>>,
    stderr: PathBuf,
}

impl Agent {
    fn stderr_tail(&self) -> String {
        let text = std::fs::read_to_string(&self.stderr).unwrap_or_default();
        if let Some(panic) = crate::spawn::panic_quote(&text) {
            return format!("; it panicked:\n      {}", panic.replace('\n', "\n      "));
        }
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(6)..].join("\n      ");
        if tail.is_empty() {
            String::new()
        } else {
            format!("; its stderr ends with:\n      {tail}")
        }
    }

    /// How the process ended, waiting up to `wait` for it.
    fn exit_status(&mut self, wait: Duration) -> Option<String> {
        let deadline = Instant::now() + wait;
        loop {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Some(describe_status(status));
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// "the agent <what> (<how it ended>)<stderr>".
    fn failure(&mut self, what: &str) -> CheckError {
        CheckError::Agent {
            what: what.to_string(),
            status: self.exit_status(Duration::from_millis(300)),
            stderr: self.stderr_tail(),
        }
    }
}

impl Drop for Agent {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// One scripted run; `perturb` adds [`PROBE_DELTA`] to that port's input at [`Script::probe`].
fn session(script: &Script, perturb: Option<usize>) -> Result<Seen, CheckError> {
    let dir = RunDir::create().map_err(CheckError::RunDir)?;
    let result = session_in(script, perturb, &dir);
    let _ = cosync_runtime::transport::remove_dead_nodes(&dir.location);
    dir.remove();
    result
}

fn session_in(script: &Script, perturb: Option<usize>, dir: &RunDir) -> Result<Seen, CheckError> {
    let mut barrier = BarrierHost::create(&dir.dir.join("barrier"), 3, dir.secret)
        .map_err(CheckError::Barrier)?;
    // The setup command does not depend on the schedule, which the hello decides.
    barrier.send(cosync_core::clock::setup_command(), Wake::Everyone, 1);
    let stderr = dir.dir.join("agent.stderr");
    let log = std::fs::File::create(&stderr).map_err(|source| CheckError::Log {
        path: stderr.display().to_string(),
        source,
    })?;
    let mut child = Command::new(&script.program)
        .args(&script.args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::from(log))
        .process_group(0)
        .spawn()
        .map_err(|source| CheckError::Spawn {
            program: script.program.clone(),
            source,
        })?;
    let stdout = child.stdout.take().expect("piped stdout");
    let (tx, lines) = mpsc::channel();
    std::thread::spawn(move || {
        let mut reader = BufReader::new(stdout);
        loop {
            let mut line = String::new();
            let (message, more) = match reader.read_line(&mut line) {
                Ok(0) => (Err(StdoutEnd::Closed), false),
                Ok(_) => (Ok(line), true),
                Err(e) => (Err(StdoutEnd::Unreadable(e)), false),
            };
            if tx.send(message).is_err() || !more {
                return;
            }
        }
    });
    let mut agent = Agent {
        stdin: child.stdin.take(),
        child,
        lines,
        stderr,
    };
    let result = drive(script, perturb, dir, &mut barrier, &mut agent);
    if result.is_err() {
        barrier.stop_all();
    }
    result
}

fn send(agent: &mut Agent, line: &str) -> Result<(), CheckError> {
    let sent = agent.stdin.as_mut().map(|stdin| {
        stdin
            .write_all(line.as_bytes())
            .and_then(|_| stdin.write_all(b"\n"))
            .and_then(|_| stdin.flush())
    });
    match sent {
        Some(Ok(())) => Ok(()),
        _ => Err(agent.failure("stopped reading its stdin")),
    }
}

fn receive(agent: &mut Agent, what: &str, timeout: Duration) -> Result<String, CheckError> {
    match agent.lines.recv_timeout(timeout) {
        Ok(Ok(line)) => Ok(line),
        Ok(Err(why)) => Err(agent.failure(&format!("{why} before its {what}"))),
        Err(_) => Err(agent.failure(&format!(
            "did not write its {what} within {:.1} s",
            timeout.as_secs_f64()
        ))),
    }
}

/// Waits for the current command; `at` names it in messages.
fn wait(
    barrier: &BarrierHost,
    agent: &mut Agent,
    timeout: Duration,
    at: &str,
) -> Result<(), CheckError> {
    let deadline = Instant::now() + timeout;
    let outcome = barrier.wait_round(deadline, Duration::from_millis(50), || {
        !matches!(agent.child.try_wait(), Ok(Some(_)))
    });
    match outcome {
        RoundWait::Done => Ok(()),
        RoundWait::Failed(_) => Err(agent.failure(&format!("reported a failure at {at}"))),
        RoundWait::Interrupted => Err(agent.failure(&format!("exited at {at}"))),
        RoundWait::TimedOut(_) => Err(agent.failure(&format!(
            "did not answer {at} within {:.1} s (it never reported the command done)",
            timeout.as_secs_f64()
        ))),
    }
}

fn check_hello(script: &Script, hello: &Hello, secret: &str) -> Result<(), HelloProblem> {
    // The run's checks (cosync_runtime::protocol::check_hello), worded for the agent's author.
    let expected = script.protocol();
    protocol::check_hello(hello, &script.participant(), secret, expected).map_err(|e| match e {
        HelloError::Version { got } => HelloProblem::Version { got, expected },
        HelloError::Secret => HelloProblem::Secret,
        HelloError::Name { got, expected } => HelloProblem::Name { got, expected },
        HelloError::Outputs { declared, .. } => HelloProblem::Outputs {
            declared,
            outputs: hello.outputs.clone(),
            kind: if script.edge { "edge" } else { "plant" },
        },
        HelloError::Feedthrough { declared, inputs } => {
            HelloProblem::Feedthrough { declared, inputs }
        }
        HelloError::X0Length { states, x0 } => HelloProblem::X0Length {
            states,
            names: hello.states.clone(),
            x0,
        },
        other => HelloProblem::Other(other),
    })?;
    if let Some(v) = hello.x0.iter().find(|v| !v.is_finite()) {
        return Err(HelloProblem::NotFinite(*v));
    }
    let mut names: Vec<&String> = hello
        .states
        .iter()
        .chain(&hello.outputs)
        .chain(&hello.signals)
        .collect();
    names.sort();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(HelloProblem::Twice { name: w[0].clone() });
    }
    Ok(())
}

fn drive(
    script: &Script,
    perturb: Option<usize>,
    dir: &RunDir,
    barrier: &mut BarrierHost,
    agent: &mut Agent,
) -> Result<Seen, CheckError> {
    let timeout = script.timeout;
    let sources = script.source_names();
    let info = dir.run_info(barrier.path(), 0.1);
    // An adaptive method's tolerances; the agent plans the first attempt itself.
    let config = AgentConfig {
        control: script
            .method
            .is_adaptive()
            .then(|| attempts::control(script.steps)),
        protocol: script.protocol(),
        run: info,
        index: 0,
        participant: script.participant(),
        h: H,
        steps: script.steps,
        record_every: 1,
        events: Vec::new(),
        first_step: 0,
        first_h: None,
        discrete_state: None,
        checkpoint: None,
    };
    let line = config.to_line();
    // An agent that dies at once is reported when its hello does not come.
    let _ = send(agent, &line);
    let text = receive(agent, "hello", timeout)?;
    let hello = Hello::from_line(&text).map_err(|source| CheckError::NotAHello {
        source,
        line: text.trim_end().to_string(),
    })?;
    check_hello(script, &hello, &dir.secret_hex()).map_err(CheckError::Hello)?;

    let names: Vec<String> = [script.agent_name(), sources[0], sources[1]]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let inputs = [vec![1, 2], Vec::new(), Vec::new()];
    let sched = schedule::plan(
        &names,
        &inputs,
        &[hello.feedthrough.clone(), Vec::new(), Vec::new()],
    )
    .map_err(CheckError::Schedule)?;
    let plan = sched.plans[0].clone();
    let rounds = sched.rounds as u32;
    let record_len = hello.states.len() + hello.outputs.len() + hello.signals.len();
    // The run's own sizing (one output service per participant, the records service), with
    // the agent and its two scripted sources as the participants; check-agent itself is the
    // one subscriber of the agent's output and of the records.
    let wiring: Vec<protocol::Wiring> = (0..3)
        .map(|i| protocol::Wiring {
            name: &names[i],
            inputs: &inputs[i],
            outputs: 1,
            record_len: if i == 0 { record_len } else { 1 },
        })
        .collect();
    // The plane a run would use with this agent: the blackboard when its hello offers it.
    let plane = protocol::agreed_plane(DataPlaneKind::Blackboard, std::slice::from_ref(&hello));
    let starts = protocol::start_lines_wired(&wiring, &sched, script.method, plane);
    let ipc = CheckError::OwnPorts;
    let run = Exchange {
        script,
        perturb,
        dir,
        hello: &hello,
        plan,
        rounds,
        record_len,
    };
    match plane {
        DataPlaneKind::Blackboard => {
            let node = Blackboard::new(&dir.location, "check-agent", dir.id).map_err(ipc)?;
            run.stages_on(node, starts, barrier, agent)
        }
        DataPlaneKind::PubSub => {
            let node = Transport::new(&dir.location, "check-agent", dir.id).map_err(ipc)?;
            run.stages_on(node, starts, barrier, agent)
        }
    }
}

/// What the stage exchange with the agent needs from the handshake.
struct Exchange<'a> {
    script: &'a Script,
    perturb: Option<usize>,
    dir: &'a RunDir,
    hello: &'a Hello,
    plan: Plan,
    rounds: u32,
    record_len: usize,
}

impl Exchange<'_> {
    /// Plays the two scripted sources and the coordinator for the agent on the data plane `node`,
    /// the same generic seam a run's participants use: the sources' outputs exist before the
    /// agent connects (it opens them during setup), the agent's output and records are opened
    /// once it has created them.
    fn stages_on<D: DataPlane>(
        self,
        node: D,
        mut starts: protocol::StartLines,
        barrier: &mut BarrierHost,
        agent: &mut Agent,
    ) -> Result<Seen, CheckError> {
        let Exchange {
            script,
            perturb,
            dir,
            hello,
            plan,
            rounds,
            record_len,
        } = self;
        let timeout = script.timeout;
        let ipc = CheckError::OwnPorts;
        cosync_runtime::transport::restrict_permissions(&dir.location)
            .map_err(CheckError::Permissions)?;
        let fakes = [
            node.publisher(&starts.lines[1].output, 1).map_err(ipc)?,
            node.publisher(&starts.lines[2].output, 2).map_err(ipc)?,
        ];
        let start = starts.lines.swap_remove(0);
        send(agent, &start.to_line())?;
        agent.stdin = None;
        wait(barrier, agent, timeout, "setup (connecting its services)")?;
        let agent_out = node
            .subscriber(&start.output, script.agent_name())
            .map_err(ipc)?;
        let record_in = node.record_subscriber(&starts.records).map_err(ipc)?;

        let mut ports: Ports<D> = Ports {
            script,
            perturb,
            dir,
            plan: &plan,
            fakes,
            agent_out,
            record_in,
            stages: script.stages(),
            published: 0,
            buf: vec![0.0; 1],
            record: Vec::new(),
            record_len,
            seen: Seen {
                hello: hello.clone(),
                plan: plan.clone(),
                outputs: Vec::new(),
                records: Vec::new(),
                errors: Vec::new(),
            },
        };
        // The scripted sources publish every stage's inputs one stage ahead.
        ports.publish_upto(1)?;
        let exit = if script.method.is_adaptive() {
            attempts::walk(&mut ports, barrier, agent, rounds)?
        } else {
            fixed_steps(&mut ports, barrier, agent, rounds)?
        };
        barrier.send(exit, Wake::Everyone, 1);
        wait(barrier, agent, timeout, "exit")?;
        let Ports {
            fakes,
            agent_out,
            record_in,
            seen,
            ..
        } = ports;
        drop((agent_out, record_in, fakes, node));
        match agent.exit_status(timeout) {
            Some(s) if s == "exited with code 0" => {}
            Some(s) => {
                return Err(CheckError::Exit(ExitError::Then {
                    status: s,
                    stderr: agent.stderr_tail(),
                }));
            }
            None => {
                return Err(CheckError::Exit(ExitError::StillRunning(
                    timeout.as_secs_f64(),
                )));
            }
        }
        Ok(seen)
    }
}

/// check-agent's ports of one scripted run and what it saw on them.
struct Ports<'a, D: DataPlane> {
    script: &'a Script,
    perturb: Option<usize>,
    dir: &'a RunDir,
    plan: &'a Plan,
    /// The two scripted sources' outputs.
    fakes: [D::Publisher; 2],
    agent_out: D::Subscriber,
    record_in: D::RecordSubscriber,
    /// Every stage the run evaluates, in order: (step tag, stage, t).
    stages: Vec<(u64, u32, f64)>,
    /// How many of them the sources have published.
    published: usize,
    buf: Vec<f64>,
    record: Vec<f64>,
    record_len: usize,
    seen: Seen,
}

impl<D: DataPlane> Ports<'_, D> {
    /// The sources' outputs of the stages up to index `i`.
    fn publish_upto(&mut self, i: usize) -> Result<(), CheckError> {
        while self.published <= i.min(self.stages.len() - 1) {
            let (k, s, t) = self.stages[self.published];
            for (port, fake) in self.fakes.iter().enumerate() {
                fake.publish(k, s, &[self.script.input(port, k, s, t, self.perturb)])
                    .map_err(CheckError::OwnPorts)?;
            }
            self.published += 1;
        }
        Ok(())
    }

    /// The agent's output tagged (k, s), which it must have published by now.
    fn take_output(&mut self, k: u64, s: u32) -> Result<(), CheckError> {
        let (plan, run) = (self.plan, self.dir.id);
        self.agent_out
            .take(k, s, &mut self.buf, RECEIVE_PATIENCE)
            .map_err(|e| {
                CheckError::Stages(match e {
                    TransportError::Missing { .. } => StagesError::Missing {
                        step: k,
                        stage: s,
                        plan: plan.clone(),
                    },
                    TransportError::WrongTag {
                        got_run,
                        got_step,
                        got_stage,
                        ..
                    } if got_run == run => StagesError::WrongTag {
                        got_step,
                        got_stage,
                        step: k,
                        stage: s,
                    },
                    other => StagesError::Transport(other),
                })
            })?;
        self.seen.outputs.push((k, s, self.buf.clone()));
        Ok(())
    }

    /// The record of the row that the stage 1 tagged step `tag` wrote.
    fn take_record(&mut self, tag: u64) -> Result<(), CheckError> {
        let head = self
            .record_in
            .take_any(&mut self.record, RECEIVE_PATIENCE)
            .map_err(|e| CheckError::Records(RecordsError::Transport(e)))?
            .ok_or(CheckError::Records(RecordsError::NoRecord(tag)))?;
        if head.run != self.dir.id || head.step != tag || head.stage != 1 || head.source != 0 {
            return Err(CheckError::Records(RecordsError::Tag {
                k: tag,
                step: head.step,
                stage: head.stage,
                source_index: head.source,
            }));
        }
        if self.record.len() != self.record_len {
            return Err(CheckError::Records(RecordsError::Length {
                k: tag,
                len: self.record.len(),
                expected: self.record_len,
            }));
        }
        self.seen.records.push((tag, self.record.clone()));
        Ok(())
    }
}

/// A fixed-step method's stages, the clock's rounds in order; the exit command after them.
fn fixed_steps<D: DataPlane>(
    ports: &mut Ports<'_, D>,
    barrier: &mut BarrierHost,
    agent: &mut Agent,
    rounds: u32,
) -> Result<cosync_core::clock::Command, CheckError> {
    let script = ports.script;
    let plan = ports.plan;
    let timeout = script.timeout;
    let clock = Clock::new(script.method, script.steps, rounds, H);
    let level0 = plan.level == 0;
    let (prime, wake) = clock.prime();
    barrier.send(prime, wake, u32::from(level0));
    if level0 {
        wait(barrier, agent, timeout, "step 0 (priming its outputs)")?;
        ports.take_output(0, 1)?;
    }
    let wake = plan.wake_rounds();
    let mut stage_index = 0;
    for round in clock.rounds() {
        let st = round.stage;
        let (k, s, r) = (st.step, st.stage, round.round);
        if r == 1 {
            stage_index += 1;
            ports.publish_upto(stage_index)?;
        }
        let woken = wake.contains(&(r as usize));
        barrier.send(round.command(), round.wake(), u32::from(woken));
        if woken {
            wait(
                barrier,
                agent,
                timeout,
                &format!(
                    "step {k}, stage {s}, round {r} (t = {})",
                    cosync_core::record::human_time(st.t)
                ),
            )?;
            if plan.output_round == Some(r as usize) {
                ports.take_output(k, s)?;
            }
            if level0
                && plan.derivative_round == r as usize
                && let Some(next) = clock.next_stage(&st)
            {
                ports.take_output(next.step, next.stage)?;
            }
        }
        if s == 1 && round.last_of_stage {
            ports.take_record(k)?;
        }
    }
    Ok(clock.exit())
}

fn fmt_list(v: &[String]) -> String {
    format!("[{}]", v.join(", "))
}

fn bits_equal(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// The first difference between two runs' numbers, in words.
fn first_difference(a: &Seen, b: &Seen) -> Option<Difference> {
    let without_secret = |h: &Hello| Hello {
        secret: String::new(),
        ..h.clone()
    };
    if without_secret(&a.hello) != without_secret(&b.hello) {
        return Some(Difference::Hellos(
            Box::new(a.hello.clone()),
            Box::new(b.hello.clone()),
        ));
    }
    for (x, y) in a.outputs.iter().zip(&b.outputs) {
        if !bits_equal(&x.2, &y.2) {
            return Some(Difference::Output {
                step: x.0,
                stage: x.1,
                a: x.2.clone(),
                b: y.2.clone(),
            });
        }
    }
    for (x, y) in a.records.iter().zip(&b.records) {
        if !bits_equal(&x.1, &y.1) {
            return Some(Difference::Record {
                step: x.0,
                a: x.1.clone(),
                b: y.1.clone(),
            });
        }
    }
    for (x, y) in a.errors.iter().zip(&b.errors) {
        if x.1.to_bits() != y.1.to_bits() {
            return Some(Difference::ErrorPart {
                attempt: x.0,
                a: x.1,
                b: y.1,
            });
        }
    }
    None
}

/// Checks the records agree with the hello and the published outputs.
fn check_records(seen: &Seen) -> Result<(), RecordsError> {
    let n = seen.hello.states.len();
    let Some((_, first)) = seen.records.first() else {
        return Err(RecordsError::None);
    };
    if !bits_equal(&first[..n], &seen.hello.x0) {
        return Err(RecordsError::InitialState {
            recorded: first[..n].to_vec(),
            x0: seen.hello.x0.clone(),
        });
    }
    for (k, rec) in &seen.records {
        if let Some((_, _, y)) = seen.outputs.iter().find(|(ok, os, _)| ok == k && *os == 1)
            && !bits_equal(&rec[n..n + y.len()], y)
        {
            return Err(RecordsError::Output {
                k: *k,
                recorded: rec[n..n + y.len()].to_vec(),
                published: y.clone(),
            });
        }
    }
    Ok(())
}

fn check(script: &Script) -> Result<(), CheckError> {
    let ok = |line: String| println!("  ok    {line}");
    let a = session(script, None)?;
    let h = &a.hello;
    ok(format!(
        "handshake: protocol {}, secret echoed, name {}",
        h.protocol, h.name
    ));
    let ports: Vec<String> = (0..2)
        .map(|p| {
            format!(
                "{} {}",
                script.port_name(p),
                if h.feedthrough[p] {
                    "feedthrough"
                } else {
                    "state-only"
                }
            )
        })
        .collect();
    ok(format!(
        "dimensions: {} state{} {}, output {}, signals {}, initial state {:?}; inputs: {}; level {}",
        h.states.len(),
        if h.states.len() == 1 { "" } else { "s" },
        fmt_list(&h.states),
        fmt_list(&h.outputs),
        fmt_list(&h.signals),
        h.x0,
        ports.join(", "),
        a.plan.level
    ));
    if let Some(sigma) = h.sigma {
        ok(format!(
            "σ = {sigma} stated by the agent (Plant::sigma()): write `sigma = {sigma}` in the topology's custom plant so that `coordinator check` can use it"
        ));
    }
    check_records(&a).map_err(CheckError::Records)?;
    ok(format!(
        "stages: {} stage evaluations over {} steps answered, {} outputs and {} records correctly tagged; exit acknowledged, exit code 0",
        script.stages().len(),
        script.steps,
        a.outputs.len(),
        a.records.len()
    ));
    if script.method.is_adaptive() {
        ok(attempts::report_line(script, &a.errors));
    }
    let again = session(script, None)?;
    if let Some(diff) = first_difference(&a, &again) {
        return Err(CheckError::Determinism(diff));
    }
    ok(format!(
        "determinism: a second identical run gave the same numbers bit for bit ({} outputs, {} records)",
        a.outputs.len(),
        a.records.len()
    ));
    for port in 0..2 {
        if h.feedthrough[port] {
            ok(format!(
                "feedthrough: {} is declared feedthrough (nothing to check)",
                script.port_name(port)
            ));
            continue;
        }
        let b = session(script, Some(port))?;
        let probe = script.probe();
        for (x, y) in a.outputs.iter().zip(&b.outputs) {
            if (x.0, x.1) > probe {
                break;
            }
            if !bits_equal(&x.2, &y.2) {
                return Err(CheckError::Feedthrough(if (x.0, x.1) == probe {
                    FeedthroughError::SameStage {
                        port: script.port_name(port),
                        probe,
                        from: x.2.clone(),
                        to: y.2.clone(),
                    }
                } else {
                    FeedthroughError::ReadsAhead {
                        step: x.0,
                        stage: x.1,
                        port: script.port_name(port),
                        probe,
                    }
                }));
            }
        }
        ok(format!(
            "feedthrough: the output of step {}, stage {} did not change when only that stage's input on {} changed",
            probe.0,
            probe.1,
            script.port_name(port)
        ));
    }
    Ok(())
}

/// The report's lines are printed as the checks pass; the closing `pass:` is
/// [`Outcome::Report`], a failure [`CheckAgentError::Fails`] (exit 1, its `FAIL` and `fail:`
/// lines on stdout), bad usage [`CheckAgentError::Usage`] (exit 2); the coordinator prints
/// them.
pub fn main(args: CheckAgentOptions) -> Result<Outcome, CheckAgentError> {
    let params: serde_json::Value = match serde_json::from_str(&args.params) {
        Ok(v @ serde_json::Value::Object(_)) => v,
        Ok(other) => return Err(UsageError::ParamsNotAnObject(other).into()),
        Err(e) => return Err(UsageError::ParamsJson(e).into()),
    };
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        return Err(UsageError::Timeout.into());
    }
    let mut command = args.command.into_iter();
    let Some(program) = command.next() else {
        return Err(UsageError::NoCommand.into());
    };
    // A bare name is looked up as a topology's `command` is (COSYNC_BIN_DIR, beside the
    // coordinator, PATH); a path is taken as given.
    let program = if program.contains('/') {
        program
    } else {
        match crate::find::Lookup::from_env().resolve(&program) {
            Ok(path) => path.display().to_string(),
            Err(why) => return Err(UsageError::Command(why).into()),
        }
    };
    let script = Script {
        edge: args.edge,
        params,
        feedthrough: args.feedthrough,
        method: args.method,
        steps: args.steps,
        timeout: cosync_runtime::protocol::stage_timeout(args.timeout)
            .unwrap_or(Duration::from_secs(5)),
        program,
        args: command.collect(),
    };
    let shown = std::iter::once(script.program.as_str())
        .chain(script.args.iter().map(String::as_str))
        .collect::<Vec<_>>()
        .join(" ");
    println!("check-agent: {shown}, as {}", script.describe());
    let protocol = script.protocol();
    match check(&script) {
        Ok(()) => Ok(Outcome::Report(format!(
            "pass: the agent follows protocol {protocol}\n"
        ))),
        Err(why) => Err(CheckAgentError::Fails(why, protocol)),
    }
}
