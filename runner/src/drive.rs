//! The multi-process run: spawn one process per participant, hand each its configuration,
//! connect, then drive every stage of the run's method round by round through the barrier, draining the
//! recorded values after each recorded step. Every exit path stops, kills and reaps all
//! children and removes the run's shared-memory files.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use cosync_core::clock::{Clock, SETUP_SEQ, Wake};

mod adaptive;
use cosync_core::network::{ElementConfig, Network, ParticipantKind};
use cosync_core::record::{Layout, RecordSink, Shape, is_recorded, step_time};
use cosync_core::reference::RunParams;
use cosync_core::schedule::{self, Schedule};
use cosync_runtime::barrier::{BarrierHost, Nudger};
use cosync_runtime::plane::RoundWait;
use cosync_runtime::plane::{ControlHost, DataPlane, DataPlaneKind, Take};
use cosync_runtime::protocol::{AgentConfig, Hello, PROTOCOL_VERSION, check_hello};
use cosync_runtime::transport::{RunLocation, Transport};

pub use crate::placement::RemoteAgent;
pub use cosync_results::summary::{At, SetupPhases};

use crate::rundir::RunDir;
use crate::spawn::{Children, Launch, NoLine, describe_status};

/// Set by the Ctrl-C / SIGTERM handler: stop at the next step boundary.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);
/// How many interrupt signals arrived. The first stops the run at the next step boundary
/// (at once during setup); a second one stops it at once wherever it is.
static INTERRUPTS: AtomicU32 = AtomicU32::new(0);
/// Wakes the coordinator's barrier wait when a signal arrives.
static NUDGER: Mutex<Option<Nudger>> = Mutex::new(None);

/// Called from the interrupt handler (a normal thread, not a signal context).
pub fn interrupt() {
    INTERRUPTED.store(true, Ordering::SeqCst);
    INTERRUPTS.fetch_add(1, Ordering::SeqCst);
    if let Some(n) = NUDGER.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
        n.nudge();
    }
}

/// Whether an interrupt must end the wait at once (not at the next step boundary).
fn abort_now(during_setup: bool) -> bool {
    let n = INTERRUPTS.load(Ordering::Relaxed);
    n >= 2 || (n >= 1 && during_setup)
}

/// After the first interrupt, how long the current round gets to complete before the run
/// stops at once: a stopped (SIGSTOP) or hung participant would otherwise keep the run until
/// the stage timeout. The wait looks at the flag at least every [`WAIT_SLICE`], so the run
/// stops within this plus a slice.
const INTERRUPT_GRACE: Duration = Duration::from_millis(500);
/// How often a barrier wait looks for dead children itself, besides the child watcher.
const CHILD_CHECK: Duration = Duration::from_millis(250);
/// Longest single futex sleep of the coordinator.
const WAIT_SLICE: Duration = Duration::from_millis(250);
/// How long a participant that reported a failure (or closed its stdout) gets to exit, so that
/// its exit status and its last words are known.
const SETTLE: Duration = Duration::from_secs(1);
/// How long the other participants get to leave on the stop flag before they are killed.
const LEAVE: Duration = Duration::from_millis(300);
/// How often a participant checks that its coordinator is alive while it waits.
const AGENT_WAIT_SLICE_S: f64 = 0.2;
/// How long a record the participants published before they reported the round done may
/// take to arrive (on shared memory it is there at once).
const RECEIVE_PATIENCE: Duration = Duration::from_millis(200);
/// What [`Children::read_lines`] says of a participant that did not answer in time.
const HANDSHAKE_TIMEOUT: &str = "did not answer the handshake in time";

/// Why a participant's hello line is missing.
#[derive(Debug, Clone, thiserror::Error)]
enum NoHello {
    #[error(transparent)]
    Line(#[from] NoLine),
    /// A host's relay answered with something else than one hello per participant there.
    #[error("answered with {line:?}, not {hellos} hellos")]
    NotHellos { line: String, hellos: usize },
}

impl NoHello {
    fn timed_out(&self) -> bool {
        matches!(self, Self::Line(NoLine::TimedOut { .. }))
    }
}

/// Where the participant executables are and how long to wait.
pub struct Options {
    pub agents: crate::find::Lookup,
    pub log_dir: PathBuf,
    pub stage_timeout: Duration,
    /// Show a progress bar (only on a terminal).
    pub progress: bool,
    /// Print nothing but errors (`run -q`): no notes.
    pub quiet: bool,
    /// Scheduled changes (`[[event]]`) by participant index, sent in each one's configuration.
    pub events: cosync_core::event::Schedule,
    /// A resumed run's first step (0 from the start); the participants' `x0` are their
    /// states there.
    pub first_step: u64,
    /// A resumed adaptive run: its controller's state at `first_step` (from the checkpoint).
    pub stepping: Option<cosync_core::step_control::Carried>,
    /// A resumed run: per participant, its discrete state from the checkpoint's file (empty:
    /// none has one), sent in its configuration.
    pub discrete: Vec<Option<Vec<u8>>>,
    /// `--checkpoint-every`: the participants with a discrete state write it there.
    pub checkpoint: Option<cosync_runtime::protocol::Checkpoints>,
    /// Per participant: the host it runs on when not this one (empty: all local).
    pub remote: Vec<Option<RemoteAgent>>,
    /// Stops the run at the next step boundary, as the first interrupt does.
    pub cancel: Option<crate::cancel::Cancel>,
    /// The dead runs the caller removed (and said so) before this run: `None` removes them
    /// here, with a note on stderr unless `quiet`.
    pub removed_dead_runs: Option<Vec<String>>,
    /// The data plane asked for (`--data-plane`). The run uses it when every participant can
    /// and all of them run here, else publish–subscribe ([`Outcome::data_plane`] says which).
    pub data_plane: DataPlaneKind,
}

impl Options {
    /// Whether an interrupt or the caller asked the run to stop.
    fn stop_requested(&self) -> bool {
        INTERRUPTED.load(Ordering::Relaxed)
            || self
                .cancel
                .as_ref()
                .is_some_and(crate::cancel::Cancel::is_cancelled)
    }
}

impl RemoteAgent {
    /// The command line of the host's relay, which stands for the participants `members`
    /// and forwards the outputs of `forward` (those read on other hosts); it writes its
    /// counters to `counters`.
    fn relay_args(
        &self,
        counters: &std::path::Path,
        members: &[usize],
        forward: &[usize],
    ) -> Vec<String> {
        let list = |v: &[usize]| v.iter().map(usize::to_string).collect::<Vec<_>>().join(",");
        vec![
            "__relay".into(),
            "--host".into(),
            self.host.clone(),
            "--connect".into(),
            self.connect.clone(),
            "--key-file".into(),
            self.key_file.clone(),
            "--counters".into(),
            counters.display().to_string(),
            format!("--members={}", list(members)),
            format!("--forward={}", list(forward)),
        ]
    }
}

/// What a multi-process run did.
#[derive(Debug, Default)]
pub struct Outcome {
    pub participants: usize,
    pub pids: Vec<u32>,
    pub setup_s: f64,
    /// Where `setup_s` went, phase by phase.
    pub setup_phases: SetupPhases,
    /// Steps fully integrated: the run reached t = steps_done · h.
    pub steps_done: u64,
    pub interrupted: bool,
    pub removed_dead_runs: Vec<String>,
    pub rounds_per_stage: u32,
    /// The plane that carried the participants' outputs.
    pub data_plane: DataPlaneKind,
}

/// What the step loop tells whoever measures it, at the points where a measurement starts
/// or ends. Statically dispatched (the loop is generic over it), so `run`'s [`NoProbe`]
/// compiles to nothing and only `bench` (`crate::probe::Measure`) pays for clocks and
/// /proc reads. `pids` are the participants' process ids.
pub trait StageProbe {
    /// What the probe measured, returned with the run's [`Outcome`].
    type Report;
    /// Before the first round; the loop will run `stages` stages.
    fn loop_started(&mut self, stages: u64, pids: impl Iterator<Item = u32> + Clone);
    /// At the first round of a stage, before its command is sent.
    fn stage_started(&mut self);
    /// After the last round of a stage completed.
    fn stage_finished(&mut self);
    /// After every stage of step `k` completed, before its record row is collected.
    fn step_finished(&mut self, k: u64, pids: impl Iterator<Item = u32> + Clone);
    /// After the last round (or the interrupt), before the exit command.
    fn loop_finished(&mut self, pids: impl Iterator<Item = u32> + Clone) -> Self::Report;
}

/// The probe of a production run: measures nothing.
pub struct NoProbe;

impl StageProbe for NoProbe {
    type Report = ();
    #[inline(always)]
    fn loop_started(&mut self, _: u64, _: impl Iterator<Item = u32> + Clone) {}
    #[inline(always)]
    fn stage_started(&mut self) {}
    #[inline(always)]
    fn stage_finished(&mut self) {}
    #[inline(always)]
    fn step_finished(&mut self, _: u64, _: impl Iterator<Item = u32> + Clone) {}
    #[inline(always)]
    fn loop_finished(&mut self, _: impl Iterator<Item = u32> + Clone) {}
}

/// What the driver says about a place of a run.
trait Describe {
    fn describe(self) -> String;
    fn during_setup(self) -> bool;
}

impl Describe for At {
    fn describe(self) -> String {
        match self {
            Self::Start => "start (handshake)".into(),
            Self::Setup => "setup (connecting services)".into(),
            Self::Prime => "step 0 (priming outputs)".into(),
            Self::Round {
                step,
                stage,
                round,
                t,
            } => format!(
                "step {step}, stage {stage}, round {round} (t = {})",
                cosync_core::record::human_time(t)
            ),
        }
    }

    fn during_setup(self) -> bool {
        matches!(self, Self::Start | Self::Setup | Self::Prime)
    }
}

/// A run that ended early: what happened, who and where, and what was done until then.
#[derive(Debug, Default)]
pub struct Failure {
    pub message: String,
    /// Steps fully integrated before the run ended.
    pub steps_done: u64,
    /// The participant that failed (or the first one that did not answer in time).
    pub participant: Option<String>,
    pub at: Option<At>,
    /// Pids of every participant process that was started.
    pub pids: Vec<u32>,
    pub setup_s: Option<f64>,
    pub removed_dead_runs: Vec<String>,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// Why a multi-process run did not complete.
#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    /// Bad input found before anything ran (exit code 2).
    #[error(transparent)]
    Refused(Refusal),
    /// The run failed; what was recorded until then is kept (exit code 1).
    #[error("{0}")]
    Failed(Box<Failure>),
    /// A signal stopped the run before the next step boundary (exit code 130).
    #[error("{0}")]
    Interrupted(Box<Failure>),
}

/// Why a multi-process run refused to start: bad input found while starting the
/// participants (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum Refusal {
    /// A loop of declared feedthrough.
    #[error(transparent)]
    Loop(#[from] schedule::AlgebraicLoop),
    /// The coordinator's own executable, which a relay runs, cannot be found.
    #[error("locating the coordinator: {0}")]
    OwnPath(std::io::Error),
    /// A custom agent's command that is not found or not executable.
    #[error(transparent)]
    Command(#[from] crate::find::CommandError),
    /// A custom agent exited with code 2 before its handshake, saying why on stderr.
    #[error(
        "{reason}\n  ({who} refused its configuration: it exited with code 2 before its handshake; its stderr is in {})",
        stderr.display()
    )]
    Configuration {
        reason: String,
        who: String,
        stderr: PathBuf,
    },
    /// A custom agent refused its configuration without saying why.
    #[error("the custom agent refused its configuration from the topology: {}", .0.message)]
    ConfigurationUnexplained(Box<Failure>),
    /// A hello that does not fit the topology (names, dimensions, feedthrough).
    #[error(transparent)]
    Hello(cosync_runtime::protocol::HelloError),
    /// An agent that answered an adaptive run's configuration in protocol 1.
    #[error(
        "{who} speaks protocol 1 only, which has no step-size control: it cannot run method \"{method}\" (use a fixed-step method, or an agent built on this cosync's SDK)"
    )]
    NotAdaptive { who: String, method: &'static str },
    /// A participant with events (an FMU with time or state events) in a run it cannot take
    /// part in.
    #[error(
        "{who} has events (an FMU with time or state events), which cannot run with {what}; expected a run without it, or `events = \"ignore\"` on the FMU plant"
    )]
    EventsWith { who: String, what: &'static str },
}

impl DriveError {
    fn failure_mut(&mut self) -> Option<&mut Failure> {
        match self {
            Self::Refused(_) => None,
            Self::Failed(f) | Self::Interrupted(f) => Some(f),
        }
    }
}

fn failed(message: impl Into<String>, steps_done: u64) -> DriveError {
    DriveError::Failed(Box::new(Failure {
        message: message.into(),
        steps_done,
        ..Failure::default()
    }))
}

/// Static check before spawning: the schedule of the built-in elements (custom agents
/// declare their feedthrough at handshake and are checked again then).
pub fn precheck(network: &Network) -> Result<Schedule, schedule::AlgebraicLoop> {
    let feedthrough: Vec<Vec<bool>> = network
        .participants
        .iter()
        .map(|p| match &p.element {
            // An FMU block: per port from its FMU, read when the topology was loaded.
            ElementConfig::Custom(c) if p.kind == ParticipantKind::Block => {
                cosync_core::topology::FmuBlockConfig::from_json(&c.params)
                    .map(|f| f.feedthrough)
                    .ok()
                    .filter(|f| f.len() == p.inputs.len())
                    .unwrap_or_else(|| vec![false; p.inputs.len()])
            }
            ElementConfig::Custom(c) => vec![c.feedthrough; p.inputs.len()],
            e => e.build().map_or_else(Vec::new, |e| e.feedthrough()),
        })
        .collect();
    cosync_core::network::schedule(&network.participants, &feedthrough)
}

/// One multi-process run over the control plane `C` (the futex barrier today).
struct Run<'a, C: ControlHost> {
    network: &'a Network,
    opts: &'a Options,
    params: RunParams,
    dir: RunDir,
    children: Children,
    control: C,
    /// Where participants open the control plane (`RunInfo::barrier`).
    control_path: String,
    /// Wakes the coordinator's wait on `control` from another thread.
    nudge: Arc<dyn Fn() + Send + Sync>,
    child_exited: Arc<AtomicBool>,
    /// Steps fully integrated so far.
    steps_done: u64,
    setup_s: Option<f64>,
    /// The child that runs each participant: its own process, or its host's relay, which
    /// stands for all the participants placed on that host.
    child_of: Vec<usize>,
    /// The participants of each child, ascending.
    members: Vec<Vec<usize>>,
    /// A participant's hello said it has events: the run steps attempt by attempt.
    events: bool,
}

/// Runs `network` across processes, writing every record to `sink`.
pub fn run(
    network: &Network,
    params: RunParams,
    opts: &Options,
    sink: &mut dyn RecordSink,
) -> Result<Outcome, DriveError> {
    run_probed(network, params, opts, sink, NoProbe).map(|(o, ())| o)
}

/// [`run`], telling `probe` where the step loop's stages and steps start and end.
pub fn run_probed<P: StageProbe>(
    network: &Network,
    params: RunParams,
    opts: &Options,
    sink: &mut dyn RecordSink,
    mut probe: P,
) -> Result<(Outcome, P::Report), DriveError> {
    precheck(network).map_err(|e| DriveError::Refused(e.into()))?;
    let removed_dead_runs = opts.removed_dead_runs.clone().unwrap_or_else(|| {
        let removed = crate::rundir::remove_dead_runs();
        for line in removed.iter().filter(|_| !opts.quiet) {
            eprintln!("note: {line}");
        }
        removed
    });
    let with_notes = |mut e: DriveError| {
        if let Some(f) = e.failure_mut() {
            f.removed_dead_runs = removed_dead_runs.clone();
        }
        e
    };
    crate::limits::ensure(network.participants.len())
        .map_err(|e| with_notes(failed(e.to_string(), 0)))?;
    let dir = RunDir::create()
        .map_err(|e| with_notes(failed(format!("creating the run directory: {e}"), 0)))?;
    // Before any iceoryx2 node of the run exists (see `create_node_counter`). Held open for
    // the whole run: a coordinator of another base directory sees in /proc that it is in use
    // and never takes it for an orphan.
    let _node_counter = match cosync_runtime::transport::create_node_counter(&dir.location) {
        Ok(file) => file,
        Err(e) => {
            dir.remove();
            return Err(with_notes(failed(
                format!("creating the run's node counter: {e}"),
                0,
            )));
        }
    };
    let barrier = match BarrierHost::create(
        &dir.dir.join("barrier"),
        network.participants.len(),
        dir.secret,
    ) {
        Ok(b) => b,
        Err(e) => {
            dir.remove();
            return Err(with_notes(failed(format!("creating the barrier: {e}"), 0)));
        }
    };
    *NUDGER.lock().unwrap_or_else(|e| e.into_inner()) = Some(barrier.nudger());
    let nudger = barrier.nudger();
    let mut run = Run {
        network,
        opts,
        params,
        control_path: barrier.path().display().to_string(),
        dir,
        children: Children::default(),
        control: barrier,
        nudge: Arc::new(move || nudger.nudge()),
        child_exited: Arc::new(AtomicBool::new(false)),
        steps_done: 0,
        setup_s: None,
        child_of: Vec::new(),
        members: Vec::new(),
        events: false,
    };
    let location = run.dir.location.clone();
    let data = Iceoryx2Host {
        location: &location,
        run: run.dir.id,
    };
    let mut result = run.drive(&data, sink, &mut probe);
    if result.is_err() {
        // Everyone still running leaves at its next wake; give them a moment, then kill.
        run.children.note_descendants();
        run.control.stop_all();
        run.children.reap(Instant::now() + LEAVE);
    }
    run.children.kill_all();
    *NUDGER.lock().unwrap_or_else(|e| e.into_inner()) = None;
    run.children.remove_empty_logs();
    let _ = cosync_runtime::transport::remove_dead_nodes(&run.dir.location);
    run.dir.remove();
    if let Err(e) = &mut result
        && let Some(f) = e.failure_mut()
    {
        f.steps_done = f.steps_done.max(run.steps_done);
        f.pids = run.participant_pids();
        f.setup_s = run.setup_s;
    }
    result.map_err(with_notes).map(|(mut o, report)| {
        o.removed_dead_runs = removed_dead_runs.clone();
        (o, report)
    })
}

/// The coordinator's subscription to the records service, with its scratch buffers.
struct RecordDrain<S: Take> {
    input: S,
    got: Vec<bool>,
    buf: Vec<f64>,
    row: Vec<f64>,
}

impl<C: ControlHost> Run<'_, C> {
    /// The process of participant `i`.
    fn child(&mut self, i: usize) -> &mut crate::spawn::Child {
        &mut self.children.list[self.child_of[i]]
    }

    fn child_ref(&self, i: usize) -> &crate::spawn::Child {
        &self.children.list[self.child_of[i]]
    }

    /// Each participant's process id (a host's relay's for the participants it stands for).
    fn participant_pids(&self) -> Vec<u32> {
        self.child_of
            .iter()
            .map(|&c| self.children.list[c].pid())
            .collect()
    }

    /// The first participant whose process has exited.
    fn first_exited(&mut self) -> Option<usize> {
        self.children.first_exited().map(|c| self.members[c][0])
    }

    fn describe(&self, i: usize) -> String {
        let c = &self.children.list[self.child_of[i]];
        format!("{} ({}, pid {})", c.name, c.describe, c.pid())
    }

    fn spawn_all(&mut self) -> Result<(), DriveError> {
        self.children.env.push((
            crate::spawn::FMU_EXTRACT_DIR_ENV.into(),
            self.dir.dir.clone().into_os_string(),
        ));
        std::fs::create_dir_all(&self.opts.log_dir)
            .map_err(|e| failed(format!("creating {}: {e}", self.opts.log_dir.display()), 0))?;
        let info = self
            .dir
            .run_info(std::path::Path::new(&self.control_path), AGENT_WAIT_SLICE_S);
        let relays = crate::placement::HostGroups::new(self.network, &self.opts.remote);
        for (index, p) in self.network.participants.iter().enumerate() {
            let remote = self.opts.remote.get(index).and_then(Option::as_ref);
            let joins = remote.and_then(|r| {
                let first = relays.first_member(&r.host)?;
                (first < index).then(|| self.child_of[first])
            });
            let child = joins.unwrap_or(self.children.list.len());
            if let Some(child) = joins {
                self.child_of.push(child);
                self.members[child].push(index);
            }
            let adaptive = self.params.method.is_adaptive();
            // The participants plan their first attempt themselves unless the coordinator's
            // controller knows more (a checkpoint's state, every participant's events).
            let first_h = (adaptive
                && (self.opts.first_step > 0 || self.opts.events.iter().any(|e| !e.is_empty())))
            .then(|| self.controller().attempt().1);
            let config = AgentConfig {
                protocol: self.protocol(),
                run: info.clone(),
                index,
                participant: p.clone(),
                h: self.params.h,
                steps: self.params.steps,
                record_every: self.params.record_every,
                events: self.opts.events.get(index).cloned().unwrap_or_default(),
                first_step: self.opts.first_step,
                control: adaptive.then(|| self.params.step_control()),
                first_h,
                discrete_state: self.opts.discrete.get(index).cloned().flatten(),
                checkpoint: self.opts.checkpoint.clone(),
            };
            if joins.is_some() {
                // Its host's relay is running: one more configuration line for it.
                let _ = self.children.list[child].send_line(&config.to_line());
                continue;
            }
            let (program, args, cwd) = match (&p.element, remote) {
                // On another host: its relay, this executable.
                (_, Some(r)) => (
                    crate::find::Program {
                        shown: format!("relay to host {} ({})", r.host, r.connect),
                        path: std::env::current_exe()
                            .map_err(|e| DriveError::Refused(Refusal::OwnPath(e)))?,
                        arg0: None,
                        args: Vec::new(),
                    },
                    r.relay_args(
                        &self
                            .opts
                            .log_dir
                            .join(format!("host-{}.zenoh.json", r.host)),
                        &relays.members_of(&r.host),
                        &relays.read_elsewhere(&r.host),
                    ),
                    None,
                ),
                (ElementConfig::Custom(c), None) => {
                    let path = self
                        .opts
                        .agents
                        .custom(c)
                        .map_err(|e| DriveError::Refused(e.into()))?;
                    let program = crate::find::Program {
                        shown: path.display().to_string(),
                        path,
                        arg0: None,
                        args: Vec::new(),
                    };
                    let cwd = c.working_dir.as_ref().map(PathBuf::from);
                    (program, c.args.clone(), cwd)
                }
                (_, None) => (self.opts.agents.builtin(p.kind), Vec::new(), None),
            };
            let args: Vec<String> = program.args.iter().cloned().chain(args).collect();
            let (name, describe) = match (remote, p.kind) {
                (Some(r), _) => (format!("host-{}", r.host), program.shown.clone()),
                (None, ParticipantKind::Plant) => {
                    (p.name.clone(), format!("plant at node {}", p.id))
                }
                (None, ParticipantKind::Exosystem) => {
                    (p.name.clone(), format!("exosystem of node {}", p.id))
                }
                (None, ParticipantKind::Edge) => (p.name.clone(), format!("edge element {}", p.id)),
                (None, ParticipantKind::Block) => (p.name.clone(), format!("block `{}`", p.name)),
            };
            self.children
                .spawn(Launch {
                    name: &name,
                    describe,
                    program: &program.path,
                    arg0: program.arg0.as_deref(),
                    args: &args,
                    working_dir: cwd.as_deref(),
                    log_dir: &self.opts.log_dir,
                    extra_env: matches!(
                        (&p.element, remote),
                        (ElementConfig::Custom(c), None) if c.command == cosync_core::topology::FMU_AGENT
                    ),
                })
                .map_err(|e| {
                    DriveError::Failed(Box::new(Failure {
                        message: format!(
                            "{}: cannot start {}{}: {}",
                            p.name,
                            program.shown,
                            cwd.as_ref()
                                .map(|d| format!(" in working_dir {}", d.display()))
                                .unwrap_or_default(),
                            crate::spawn::describe_spawn_error(&e, &args)
                        ),
                        participant: Some(p.name.clone()),
                        at: Some(At::Start),
                        ..Failure::default()
                    }))
                })?;
            // Only a started child has a slot: the failure paths read pids through these.
            self.child_of.push(child);
            self.members.push(vec![index]);
            let line = config.to_line();
            // A child that dies at once closes its stdin: reported with its stderr below.
            let _ = self.children.list[child].send_line(&line);
        }
        Ok(())
    }

    /// The failure of participant `i`: who it is, what happened where, how it ended and the
    /// end of its stderr. A participant known to be on its way out gets up to `settle` to
    /// exit, so that its exit status is known.
    fn fail_child(&mut self, i: usize, what: &str, at: At, settle: Duration) -> DriveError {
        let deadline = Instant::now() + settle;
        let status = loop {
            let s = self.child(i).poll_exit();
            if s.is_some() || Instant::now() >= deadline {
                break s;
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let tail = self.child_ref(i).stderr_tail(8);
        let panic = self.child_ref(i).stderr_panic();
        let mut message = format!("{} {what}", self.describe(i));
        if let Some(s) = status {
            message.push_str(&format!(": it {}", describe_status(s)));
        }
        if let Some(panic) = panic {
            // The panic message, not the end of a backtrace.
            message.push_str(&format!(
                "\n  it panicked ({}):\n    {}",
                self.child_ref(i).stderr_path.display(),
                panic.replace('\n', "\n    ")
            ));
        } else if !tail.is_empty() {
            message.push_str(&format!(
                "\n  its stderr ({}) ends with:\n    {}",
                self.child_ref(i).stderr_path.display(),
                tail.replace('\n', "\n    ")
            ));
        }
        DriveError::Failed(Box::new(Failure {
            message,
            steps_done: self.steps_done,
            // The process the message blames: the participant, or the relay of its host.
            participant: Some(self.child_ref(i).name.clone()),
            at: Some(at),
            ..Failure::default()
        }))
    }

    /// Which participant to blame when `flagged` reported a failure of command `seq`: the
    /// lowest of the woken participants that failed it. Which one reaches the barrier's
    /// `failed` word first is a race; so the others of the round get up to [`SETTLE`] to
    /// finish or exit, and the blame goes to the lowest index that neither completed the
    /// command nor is still running — the same participant on every rerun.
    fn lowest_failed(&mut self, flagged: usize, seq: u64, woken: &[usize]) -> usize {
        let deadline = Instant::now() + SETTLE;
        loop {
            let lagging = self.control.lagging(seq);
            let open: Vec<usize> = woken
                .iter()
                .copied()
                .filter(|i| lagging.contains(i))
                .collect();
            let settled = open.iter().all(|&i| self.child(i).poll_exit().is_some());
            if settled || Instant::now() >= deadline {
                return open
                    .into_iter()
                    .find(|&i| self.child(i).poll_exit().is_some_and(|s| !s.success()))
                    .map_or(flagged, |i| i.min(flagged));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The run was stopped by a second signal (or one during setup).
    fn interrupted_at(&self, at: At) -> DriveError {
        DriveError::Interrupted(Box::new(Failure {
            message: format!("stopped at once at {}", at.describe()),
            steps_done: self.steps_done,
            at: Some(at),
            ..Failure::default()
        }))
    }

    /// A failure of participant `i` found by the coordinator (its process may still run).
    fn blame(&self, i: usize, what: String) -> DriveError {
        DriveError::Failed(Box::new(Failure {
            message: format!("{}: {what}", self.describe(i)),
            steps_done: self.steps_done,
            participant: Some(self.child_ref(i).name.clone()),
            at: Some(At::Start),
            ..Failure::default()
        }))
    }

    /// A custom agent that exits with code 2 before its hello refused its configuration
    /// (the SDK's and docs/protocol.md's convention: params or x0 that do not fit the
    /// model): bad input, exit code 2, with the agent's own message.
    fn refused_config(&mut self, i: usize, e: DriveError) -> DriveError {
        let custom = matches!(
            self.network.participants[i].element,
            cosync_core::network::ElementConfig::Custom(_)
        );
        let code = self.child(i).poll_exit().and_then(|s| s.code());
        if !(custom && code == Some(2)) {
            return e;
        }
        // The SDK prints `<name>: error: <file:line:col: field: what>`: lead with that.
        let tail = self.child_ref(i).stderr_tail(8);
        let reason = tail
            .lines()
            .rev()
            .find_map(|l| l.split_once(": error: ").map(|(_, r)| r.trim().to_string()));
        match reason {
            Some(reason) => DriveError::Refused(Refusal::Configuration {
                reason,
                who: self.describe(i),
                stderr: self.child_ref(i).stderr_path.clone(),
            }),
            None => match e {
                DriveError::Failed(f) => DriveError::Refused(Refusal::ConfigurationUnexplained(f)),
                e => e,
            },
        }
    }

    /// Each participant's hello line from each child's one line: a host's relay answers
    /// with the hellos of all its participants, as one JSON array of lines.
    fn per_participant(&self, lines: Vec<Result<String, NoLine>>) -> Vec<Result<String, NoHello>> {
        let mut out: Vec<Result<String, NoHello>> =
            vec![Err(NoHello::Line(NoLine::NoAnswer)); self.network.participants.len()];
        for (c, line) in lines.into_iter().enumerate() {
            let members = &self.members[c];
            let relay = self
                .opts
                .remote
                .get(members[0])
                .is_some_and(Option::is_some);
            if !relay {
                out[members[0]] = line.map_err(NoHello::from);
                continue;
            }
            let split = line.map_err(NoHello::from).and_then(|l| {
                serde_json::from_str::<Vec<String>>(&l)
                    .ok()
                    .filter(|v| v.len() == members.len())
                    .ok_or_else(|| NoHello::NotHellos {
                        line: l.clone(),
                        hellos: members.len(),
                    })
            });
            match split {
                Ok(hellos) => members
                    .iter()
                    .zip(hellos)
                    .for_each(|(&i, h)| out[i] = Ok(h)),
                Err(why) => members.iter().for_each(|&i| out[i] = Err(why.clone())),
            }
        }
        out
    }

    fn handshake(&mut self) -> Result<(Vec<Hello>, Schedule), DriveError> {
        let n = self.network.participants.len();
        let protocol = self.protocol();
        let deadline = Instant::now() + Duration::from_secs_f64(10.0 + 0.05 * n as f64);
        // An agent's exit ends the wait at once (the child watcher), not the end of its stdout:
        // a child process it left behind may hold that pipe open.
        let exited = self.child_exited.clone();
        let lines = self.children.read_lines(
            deadline,
            || abort_now(true) || exited.load(Ordering::Acquire),
            HANDSHAKE_TIMEOUT,
        );
        if abort_now(true) {
            return Err(self.interrupted_at(At::Start));
        }
        let lines = self.per_participant(lines);
        if let Some(i) = self.first_exited() {
            let why = match &lines[i] {
                Ok(_) => "exited right after its hello".to_string(),
                Err(why) if why.timed_out() => "exited before answering".to_string(),
                Err(why) => why.to_string(),
            };
            let e = self.fail_child(
                i,
                &format!("failed at start: {why}"),
                At::Start,
                Duration::ZERO,
            );
            return Err(self.refused_config(i, e));
        }
        let mut hellos = Vec::with_capacity(n);
        for (i, line) in lines.into_iter().enumerate() {
            let p = &self.network.participants[i];
            let hello: Hello = match line {
                Ok(l) => Hello::from_line(&l)
                    .map_err(|e| self.blame(i, format!("its hello is not valid: {e}: {l:?}")))?,
                Err(why) => {
                    // A child that closed its stdout is on its way out: wait for its status.
                    let settle = if why.timed_out() {
                        Duration::ZERO
                    } else {
                        SETTLE
                    };
                    let e =
                        self.fail_child(i, &format!("failed at start: {why}"), At::Start, settle);
                    return Err(self.refused_config(i, e));
                }
            };
            if self.params.method.is_adaptive()
                && hello.protocol != cosync_runtime::protocol::ADAPTIVE_PROTOCOL_VERSION
            {
                return Err(DriveError::Refused(Refusal::NotAdaptive {
                    who: self.describe(i),
                    method: self.params.method.name(),
                }));
            }
            if let Err(e) = check_hello(&hello, p, &self.dir.secret_hex(), protocol) {
                return Err(if e.is_bad_input() {
                    DriveError::Refused(Refusal::Hello(e))
                } else {
                    self.blame(i, e.to_string())
                });
            }
            hellos.push(hello);
        }
        if hellos.iter().any(|h| h.events) {
            // An FMU's discrete state goes into a file beside the checkpoint, which only a
            // participant on this machine can write and read (a participant with events
            // that cannot restore its state refused its configuration before its hello).
            let checkpoints = self.opts.first_step > 0 || self.opts.checkpoint.is_some();
            let remote = (hellos.iter().enumerate())
                .find(|(j, h)| h.events && self.opts.remote.get(*j).is_some_and(Option::is_some));
            if checkpoints && let Some((j, _)) = remote {
                return Err(DriveError::Refused(Refusal::EventsWith {
                    who: format!(
                        "{} on {}",
                        self.network.participants[j].name,
                        self.describe(j)
                    ),
                    what: "checkpoints (--checkpoint-every, --resume) while it runs on another host ([hosts]): its discrete-state files would be on that machine",
                }));
            }
            let delay = self.network.participants.iter().find(|p| {
                matches!(&p.element, cosync_core::network::ElementConfig::Block(b) if b.block.has_history())
            });
            if let (Some(_), Some(j)) = (delay, hellos.iter().position(|h| h.events)) {
                return Err(DriveError::Refused(Refusal::EventsWith {
                    who: self.network.participants[j].name.clone(),
                    what: "a delay block (its whole steps are the fixed step h, which a run with events cuts at event times)",
                }));
            }
            self.events = true;
        }
        let ft: Vec<Vec<bool>> = hellos.iter().map(|h| h.feedthrough.clone()).collect();
        let sched = cosync_core::network::schedule(&self.network.participants, &ft)
            .map_err(|e| failed(e.to_string(), 0))?;
        if sched.rounds >= cosync_runtime::barrier::MAX_GROUPS {
            return Err(failed(
                format!(
                    "the feedthrough chain is {} deep; at most {} rounds per stage are supported",
                    sched.rounds,
                    cosync_runtime::barrier::MAX_GROUPS - 1
                ),
                0,
            ));
        }
        Ok((hellos, sched))
    }

    /// The controller of a run stepped attempt by attempt: the in-process reference's, from
    /// the same events and checkpoint.
    fn controller(&self) -> cosync_core::step_control::Controller {
        cosync_core::reference::controller(
            self.params,
            &self.opts.events,
            self.opts.first_step,
            self.opts.stepping.as_ref(),
        )
    }

    /// The version of this run's configuration lines: 2 for an adaptive method.
    fn protocol(&self) -> u32 {
        if self.params.method.is_adaptive() {
            cosync_runtime::protocol::ADAPTIVE_PROTOCOL_VERSION
        } else {
            PROTOCOL_VERSION
        }
    }

    /// Waits for the command `seq` just issued to the participants `woken`: until they are
    /// done, one of them fails or dies, a second interrupt arrives, or `timeout` passes.
    fn wait(
        &mut self,
        timeout: Duration,
        at: At,
        seq: u64,
        woken: &[usize],
    ) -> Result<(), DriveError> {
        let started = Instant::now();
        let deadline = started + timeout;
        let mut interrupted_since: Option<Instant> = None;
        let opts = self.opts;
        let mut grace_over = |now: Instant| {
            opts.stop_requested()
                && now.duration_since(*interrupted_since.get_or_insert(now)) >= INTERRUPT_GRACE
        };
        loop {
            let exited = &self.child_exited;
            let children = &mut self.children;
            let mut next_check = Instant::now() + CHILD_CHECK;
            let outcome = self.control.wait_round(deadline, WAIT_SLICE, || {
                if exited.load(Ordering::Acquire)
                    || abort_now(at.during_setup())
                    || grace_over(Instant::now())
                {
                    return false;
                }
                // The watcher thread normally reports a dead child at once; this is the
                // fallback, cheap because it runs only while a round is slow.
                let now = Instant::now();
                if now >= next_check {
                    next_check = now + CHILD_CHECK;
                    if children.any_exited() {
                        return false;
                    }
                }
                true
            });
            // Described only when it is needed: formatting it every round cost the
            // coordinator an allocation per round (hot loop).
            let what = || at.describe();
            match outcome {
                RoundWait::Done => return Ok(()),
                RoundWait::Failed(i) => {
                    let i = self.lowest_failed(i, seq, woken);
                    return Err(self.fail_child(i, &format!("failed at {}", what()), at, SETTLE));
                }
                RoundWait::Interrupted => {
                    if let Some(i) = self.first_exited() {
                        return Err(self.fail_child(
                            i,
                            &format!("died at {}", what()),
                            at,
                            Duration::ZERO,
                        ));
                    }
                    if abort_now(at.during_setup()) || grace_over(Instant::now()) {
                        return Err(self.interrupted_at(at));
                    }
                    // Not one of ours: re-arm and keep waiting.
                    self.child_exited.store(false, Ordering::Release);
                }
                RoundWait::TimedOut(left) => {
                    if let Some(i) = self.first_exited() {
                        return Err(self.fail_child(
                            i,
                            &format!("died at {}", what()),
                            at,
                            Duration::ZERO,
                        ));
                    }
                    let lagging: Vec<usize> = self
                        .control
                        .lagging(seq)
                        .into_iter()
                        .filter(|i| woken.contains(i))
                        .collect();
                    let described: Vec<String> = lagging
                        .iter()
                        .map(|&i| {
                            let state = process_state(self.child_ref(i).pid());
                            let d = self.describe(i);
                            // "node3 (plant at node 3, pid 42, stopped)"
                            match state {
                                Some(s) => format!("{}, {s})", d.trim_end_matches(')')),
                                None => d,
                            }
                        })
                        .collect();
                    return Err(DriveError::Failed(Box::new(Failure {
                        message: format!(
                            "timeout after {:.1} s at {}: still waiting for {left} participant(s): {}",
                            timeout.as_secs_f64(),
                            what(),
                            described.join(", ")
                        ),
                        steps_done: self.steps_done,
                        participant: lagging.first().map(|&i| self.child_ref(i).name.clone()),
                        at: Some(at),
                        ..Failure::default()
                    })));
                }
            }
        }
    }

    /// Collects the recorded values of step `k` from every participant and hands the row to
    /// `sink`.
    fn collect_row(
        &self,
        tag: u64,
        k: u64,
        drain: &mut RecordDrain<impl Take>,
        layout: &Layout,
        sink: &mut dyn RecordSink,
    ) -> Result<(), DriveError> {
        let n = self.network.participants.len();
        let RecordDrain {
            input,
            got,
            buf,
            row,
        } = drain;
        got.iter_mut().for_each(|g| *g = false);
        let mut count = 0;
        while count < n {
            let Some(head) = input
                .take_any(buf, RECEIVE_PATIENCE)
                .map_err(|e| failed(e.to_string(), self.steps_done))?
            else {
                let missing: Vec<&str> = (0..n)
                    .filter(|&i| !got[i])
                    .map(|i| self.network.participants[i].name.as_str())
                    .collect();
                return Err(failed(
                    format!("records of step {k} missing from: {}", missing.join(", ")),
                    self.steps_done,
                ));
            };
            let src = head.source as usize;
            if head.run != self.dir.id
                || head.step != tag
                || src >= n
                || got[src]
                || buf.len() != layout.shapes[src].record_len()
            {
                return Err(failed(
                    format!(
                        "unexpected record sample {head:?} (len {}) while collecting step {k}",
                        buf.len()
                    ),
                    self.steps_done,
                ));
            }
            got[src] = true;
            count += 1;
            let off = layout.offsets[src];
            row[off..off + buf.len()].copy_from_slice(buf);
        }
        sink.record(k, step_time(k, self.params.h), row)
            .map_err(|e| failed(e.to_string(), self.steps_done))
    }

    /// The whole run, phase by phase: setup → handshake → start → step loop → exit → reap.
    fn drive<H: DataHost, P: StageProbe>(
        &mut self,
        data: &H,
        sink: &mut dyn RecordSink,
        probe: &mut P,
    ) -> Result<(Outcome, P::Report), DriveError> {
        let t0 = Instant::now();
        self.setup()?;
        let spawned = Instant::now();
        let (hellos, sched) = self.handshake()?;
        let greeted = Instant::now();
        let layout = layout(self.network, &hellos);
        sink.begin(&layout).map_err(|e| failed(e.to_string(), 0))?;
        let Started {
            node,
            mut drain,
            clock,
            connected,
            plane,
        } = self.start(data, &hellos, &sched, &layout)?;
        let set_up = Instant::now();
        let secs = |a: Instant, b: Instant| b.duration_since(a).as_secs_f64();
        let setup_s = secs(t0, set_up);
        let setup_phases = SetupPhases {
            spawn_s: secs(t0, spawned),
            hello_s: secs(spawned, greeted),
            connect_s: secs(greeted, connected),
            prime_s: secs(connected, set_up),
        };
        tracing::debug!("setup {setup_s:.3} s: {setup_phases:?}");
        self.setup_s = Some(setup_s);
        let (stepped, exit) = if self.params.method.is_adaptive() || self.events {
            self.attempt_loop(&sched, &mut drain, &layout, sink, probe)?
        } else {
            let stepped = self.step_loop(&clock, &sched, &mut drain, &layout, sink, probe)?;
            (stepped, clock.exit())
        };
        let exited = self.exit(exit, stepped.interrupted);
        if let Some(warning) = exited.warning(self.network) {
            tracing::warn!("{warning}");
        }
        drop(drain);
        drop(node);
        let pids = self.participant_pids();
        let killed = self.children.reap(Instant::now() + Duration::from_secs(5));
        if !killed.is_empty() {
            tracing::warn!(
                "killed {} after the run: they did not exit",
                killed.join(", ")
            );
        }
        let outcome = Outcome {
            participants: self.network.participants.len(),
            pids,
            setup_s,
            setup_phases,
            steps_done: self.steps_done,
            interrupted: stepped.interrupted,
            removed_dead_runs: Vec::new(),
            rounds_per_stage: clock.rounds_per_stage(),
            data_plane: plane,
        };
        Ok((outcome, stepped.report))
    }

    /// Setup phase: the setup command (it does not depend on the schedule, which the hellos
    /// decide), every participant spawned and configured, the child watcher started.
    fn setup(&mut self) -> Result<(), DriveError> {
        let n = self.network.participants.len();
        self.control.send(
            cosync_core::clock::setup_command(),
            Wake::Everyone,
            n as u32,
        );
        self.spawn_all()?;
        // Started once there are children: waitid() without any fails at once.
        let flag = self.child_exited.clone();
        let nudge = self.nudge.clone();
        crate::spawn::watch_children(move || {
            flag.store(true, Ordering::Release);
            nudge();
        });
        Ok(())
    }

    /// Start phase: the coordinator's node and record drain, every participant's start line,
    /// then setup and prime complete.
    fn start<H: DataHost>(
        &mut self,
        data: &H,
        hellos: &[Hello],
        sched: &Schedule,
        layout: &Layout,
    ) -> Result<Started<H::Node>, DriveError> {
        let n = self.network.participants.len();
        // A relay stands for another host's participants on publish–subscribe only.
        let plane = if self.opts.remote.iter().any(Option::is_some) {
            DataPlaneKind::PubSub
        } else {
            cosync_runtime::protocol::agreed_plane(self.opts.data_plane, hellos)
        };
        let starts = cosync_runtime::protocol::start_lines(
            self.network,
            hellos,
            sched,
            self.params.method,
            plane,
        );
        let node = data.open()?;
        let drain = RecordDrain {
            input: node
                .record_subscriber(&starts.records)
                .map_err(|e| failed(e.to_string(), 0))?,
            got: vec![false; n],
            buf: Vec::new(),
            row: vec![0.0; layout.width],
        };
        if plane == DataPlaneKind::Blackboard {
            // Two phases: every board created, then every reader opened (none retries).
            self.control.expect_boards(n as u32);
        }
        for (i, start) in starts.lines.iter().enumerate() {
            let line = start.to_line();
            if self.child(i).send_line(&line).is_err() {
                return Err(self.fail_child(i, "failed during the handshake", At::Start, SETTLE));
            }
        }
        self.children.close_pipes();
        let everyone: Vec<usize> = (0..n).collect();
        let setup_timeout = Duration::from_secs_f64(10.0 + 0.05 * n as f64);
        self.wait(setup_timeout, At::Setup, SETUP_SEQ, &everyone)?;
        let connected = Instant::now();

        let clock = Clock::new(
            self.params.method,
            self.params.steps,
            sched.rounds as u32,
            self.params.h,
        )
        .starting_at(self.opts.first_step);
        let level0: Vec<usize> = (0..n).filter(|&i| sched.plans[i].level == 0).collect();
        let (prime, wake) = clock.prime();
        self.control.send(prime, wake, level0.len() as u32);
        self.wait(self.opts.stage_timeout, At::Prime, prime.seq, &level0)?;
        data.connected()?;
        Ok(Started {
            node,
            drain,
            clock,
            connected,
            plane,
        })
    }

    /// Step loop phase: every round of the clock, the record rows after each recorded step.
    fn step_loop<P: StageProbe>(
        &mut self,
        clock: &Clock,
        sched: &Schedule,
        drain: &mut RecordDrain<impl Take>,
        layout: &Layout,
        sink: &mut dyn RecordSink,
        probe: &mut P,
    ) -> Result<Stepped<P::Report>, DriveError> {
        let woken: Vec<Vec<usize>> = (1..=sched.rounds).map(|r| sched.woken_in(r)).collect();
        let bar = self
            .opts
            .progress
            .then(|| crate::progress::bar(self.params.steps));
        let steps = self.params.steps;
        let every = self.params.record_every;
        let mut interrupted = false;
        let mut placement = crate::cpu_placement::Placement::default();
        probe.loop_started(clock.stage_count(), pids(&self.children));
        for round in clock.rounds() {
            let st = round.stage;
            let (k, s, r) = (st.step, st.stage, round.round);
            if r == 1 {
                if s == 1 && !st.final_evaluation && self.opts.stop_requested() {
                    interrupted = true;
                    break;
                }
                probe.stage_started();
            }
            let who = &woken[r as usize - 1];
            self.control
                .send(round.command(), round.wake(), who.len() as u32);
            if !who.is_empty() {
                let at = At::Round {
                    step: k,
                    stage: s,
                    round: r,
                    t: st.t,
                };
                if let Err(e) = self.wait(self.opts.stage_timeout, at, round.seq, who) {
                    // Stage 1 is complete: every participant published its record of
                    // step k, so that row is a result computed so far. Keep it.
                    if s > 1 && is_recorded(k, every, steps) {
                        let _ = self.collect_row(k, k, drain, layout, sink);
                    }
                    return Err(e);
                }
            }
            if !round.last_of_stage {
                continue;
            }
            probe.stage_finished();
            if !st.last_of_step {
                continue;
            }
            probe.step_finished(k, pids(&self.children));
            placement.step_finished(k, steps, pids(&self.children));
            if is_recorded(k, every, steps) {
                self.collect_row(k, k, drain, layout, sink)?;
            }
            self.steps_done = (k + 1).min(steps);
            if let Some(b) = &bar {
                b.set_position(k);
            }
        }
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        let report = probe.loop_finished(pids(&self.children));
        Ok(Stepped {
            interrupted,
            report,
        })
    }

    /// Exit phase: the exit command and its acknowledgements, or, after an interrupt, the
    /// stop flag (everyone is waiting for the next round; an exit command now would not be
    /// the one they expect).
    fn exit(&mut self, exit: cosync_core::clock::Command, interrupted: bool) -> Exited {
        self.children.note_descendants();
        if interrupted {
            self.control.stop_all();
            return Exited::Stopped;
        }
        let n = self.network.participants.len();
        self.control.send(exit, Wake::Everyone, n as u32);
        // Children now exit on purpose: wait for their acknowledgements only (a child that
        // exited without one will not send it).
        let deadline = Instant::now() + Duration::from_secs(10);
        let children = &mut self.children;
        let mut next_check = Instant::now() + CHILD_CHECK;
        let waited = self.control.wait_round(deadline, WAIT_SLICE, || {
            let now = Instant::now();
            if now < next_check {
                return true;
            }
            next_check = now + CHILD_CHECK;
            children.list.iter_mut().any(|c| c.poll_exit().is_none())
        });
        Exited::from(waited)
    }
}

/// What the start phase opened, for the step loop.
struct Started<N: DataPlane> {
    node: N,
    drain: RecordDrain<N::RecordSubscriber>,
    clock: Clock,
    /// The plane the participants' outputs use.
    plane: DataPlaneKind,
    /// When every participant reported its services connected.
    connected: Instant,
}

/// How the step loop ended and what its probe measured.
struct Stepped<R> {
    interrupted: bool,
    report: R,
}

/// How the participants left.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Exited {
    /// Every participant acknowledged the exit command.
    Acknowledged,
    /// The run was interrupted: they left on the stop flag.
    Stopped,
    /// This participant reported a failure while leaving.
    Failed(usize),
    /// This many did not acknowledge in time.
    TimedOut(u32),
    /// Every participant exited, some without acknowledging.
    Unacknowledged,
}

impl From<RoundWait> for Exited {
    fn from(w: RoundWait) -> Self {
        match w {
            RoundWait::Done => Self::Acknowledged,
            RoundWait::Failed(i) => Self::Failed(i),
            RoundWait::TimedOut(left) => Self::TimedOut(left),
            RoundWait::Interrupted => Self::Unacknowledged,
        }
    }
}

impl Exited {
    /// The warning to log, if any.
    fn warning(self, network: &Network) -> Option<String> {
        match self {
            Self::Acknowledged | Self::Stopped => None,
            Self::Failed(i) => Some(format!(
                "{} reported a failure while leaving; see its log",
                network.participants[i].name
            )),
            Self::TimedOut(left) => Some(format!(
                "{left} participant(s) did not acknowledge exit; killing them"
            )),
            Self::Unacknowledged => {
                Some("participants exited without acknowledging exit".to_string())
            }
        }
    }
}

/// The record layout of the run, from the participants' hellos.
fn layout(network: &Network, hellos: &[Hello]) -> Layout {
    Layout::new(
        network
            .participants
            .iter()
            .zip(hellos)
            .map(|(p, h)| Shape {
                name: p.name.clone(),
                states: h.states.clone(),
                outputs: h.outputs.clone(),
                signals: h.signals.clone(),
            })
            .collect(),
    )
}

/// The coordinator's end of a run's data plane: it opens the coordinator's node and checks the
/// run's shared resources once every participant is connected. iceoryx2 today
/// ([`Iceoryx2Host`]); the stage loop above is generic over it.
trait DataHost {
    type Node: DataPlane;
    /// Opens the coordinator's node, before any participant connects.
    fn open(&self) -> Result<Self::Node, DriveError>;
    /// Called once every participant has connected its ports (after prime).
    fn connected(&self) -> Result<(), DriveError>;
}

/// The iceoryx2 data plane of one run.
struct Iceoryx2Host<'a> {
    location: &'a RunLocation,
    run: u64,
}

impl DataHost for Iceoryx2Host<'_> {
    type Node = Transport;

    fn open(&self) -> Result<Transport, DriveError> {
        let node = Transport::new(self.location, "coordinator", self.run)
            .map_err(|e| failed(e.to_string(), 0))?;
        // The first node of the run: make iceoryx2's one world-writable segment owner-only
        // before any participant connects.
        cosync_runtime::transport::restrict_permissions(self.location)
            .map_err(|e| failed(format!("restricting the run's shared memory: {e}"), 0))?;
        Ok(node)
    }

    fn connected(&self) -> Result<(), DriveError> {
        // Every segment of the run exists now: all of them must be this user's, owner-only.
        cosync_runtime::transport::restrict_permissions(self.location)
            .map(|_| ())
            .map_err(|e| failed(format!("checking the run's shared memory: {e}"), 0))
    }
}

/// The participants' process ids, for a [`StageProbe`] (no allocation: a production run's
/// probe never looks at them).
fn pids(children: &Children) -> impl Iterator<Item = u32> + Clone + '_ {
    children.list.iter().map(|c| c.pid())
}

/// "stopped" when the process is stopped (SIGSTOP), "exited" when it is a zombie, from /proc.
fn process_state(pid: u32) -> Option<&'static str> {
    let state = crate::procfs::Stat::read(pid)
        .map(|s| s.state)
        .unwrap_or_default();
    match state.as_str() {
        "T" | "t" => Some("stopped"),
        "Z" | "X" => Some("exited"),
        "D" => Some("in uninterruptible sleep"),
        "" => Some("gone"),
        _ => None,
    }
}

#[cfg(test)]
#[path = "drive_tests.rs"]
mod tests;
