//! A run, as phases: load → plan → prepare → execute → settle → final_summary → conclude
//! (multi-process by default, in-process for the reference), writing `trajectory.csv` and
//! `summary.json`. [`crate::api::run`] is its entry; `coordinator run` calls it.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use cosync_core::network::Network;
use cosync_core::record::{Layout, RecordSink, SinkError};
use cosync_core::reference::{self, RunError, RunParams};
use cosync_core::topology::Topology;

use crate::api::{Observer, Output, Recorded, RunOptions, RunReport, Scenario};
use crate::drive::{self, DriveError, INTERRUPTED};
use crate::error::{
    Error, LoopError, OutDirError, OutProblem, Outcome, RunEnd, TooManyParticipants,
};
use crate::output::{SummaryReserve, Trajectory, WriteError, write_summary};
use crate::results_dir::{self, ResultsDir};
use crate::summary::{End, MetricsSummary, Mode, Place, Processes, Status, Summary};

/// A `--stage-timeout` that is no number of seconds in the accepted range.
#[derive(Debug, thiserror::Error)]
pub enum StageTimeoutError {
    #[error("expected a number of seconds, found {text:?}")]
    NotANumber {
        text: String,
        source: std::num::ParseFloatError,
    },
    #[error(transparent)]
    Range(#[from] cosync_core::stage_timeout::StageTimeoutError),
}

/// `--stage-timeout`: a number of seconds in the accepted range (else clap's exit 2).
pub fn parse_stage_timeout(text: &str) -> Result<f64, StageTimeoutError> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|source| StageTimeoutError::NotANumber {
            text: text.to_string(),
            source,
        })?;
    cosync_runtime::protocol::stage_timeout(v)?;
    Ok(v)
}

/// Rows are pushed to the file in batches of at most this long, so that a run that is killed
/// outright loses at most about this much of its results.
const FLUSH_EVERY: Duration = Duration::from_millis(100);
/// A row that comes this long after the previous one is pushed at once (sparse records).
const FLUSH_GAP: Duration = Duration::from_millis(20);

/// Passes rows to the trajectory and flushes it as described at [`FLUSH_EVERY`].
struct Flushing<'a> {
    inner: &'a mut Trajectory,
    last_flush: Instant,
    last_row: Instant,
    /// The step of the last row handed over (written or not): where a write error stopped
    /// the run.
    last_step: Option<(u64, f64)>,
    /// `--checkpoint-every`: the checkpoints, taken from the rows.
    checkpoints: Option<crate::checkpoint::Writer>,
    /// `--resume`: the checkpoint's own step, whose row is the previous run's, not this one's.
    skip_step: Option<u64>,
    /// Told the columns and every row.
    observer: &'a mut dyn Observer,
    /// [`RunOptions::keep_trajectory`]: every row, in memory.
    recorded: Option<Recorded>,
    /// An adaptive run's step counters, told after its last row.
    adaptive: Option<crate::summary::AdaptiveSteps>,
    /// The elements' event modes: time and participant index.
    element_events: Vec<(f64, usize)>,
    /// An adaptive run's steps.csv: every attempted step, opened at the first one.
    steps: StepsCsv,
}

/// `steps.csv` of an adaptive run: `t,h,error,accepted`, one row per attempted step in the
/// order the controller decided them (the same rows in both run modes), written as the run
/// goes so a stopped run keeps the steps it took. Nothing is created for a fixed-step run.
struct StepsCsv {
    path: PathBuf,
    file: Option<Result<crate::output::RowFile, WriteError>>,
}

impl StepsCsv {
    /// An earlier run's steps.csv in `out` was moved to `previous/` with its other results
    /// (`ResultsDir::move_aside`), so none is left beside a fixed-step run's results.
    fn new(out: &Path) -> Self {
        Self {
            path: out.join("steps.csv"),
            file: None,
        }
    }

    fn push(&mut self, a: &cosync_core::step_control::Attempted) -> Result<(), WriteError> {
        let path = &self.path;
        let file = self.file.get_or_insert_with(|| {
            let mut f = crate::output::RowFile::create(path)?;
            f.push(b"t,h,error,accepted\n", 0.0)?;
            Ok(f)
        });
        let file = file.as_mut().map_err(|e| e.clone())?;
        let line = format!("{},{},{},{}\n", a.t, a.h, a.error, u8::from(a.accepted));
        file.push(line.as_bytes(), a.t)?;
        if file.full() {
            file.flush()?;
        }
        Ok(())
    }

    /// Writes what is buffered (the error, if any, is the first one the file met).
    fn flush(&mut self) -> Result<(), WriteError> {
        match &mut self.file {
            Some(Ok(f)) => f.flush(),
            Some(Err(e)) => Err(e.clone()),
            None => Ok(()),
        }
    }
}

impl Flushing<'_> {
    fn flush(&mut self, now: Instant) -> Result<(), WriteError> {
        self.last_flush = now;
        self.inner.flush()?;
        self.steps.flush()
    }

    fn record_row(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), WriteError> {
        self.last_step = Some((step, t));
        self.inner.record_row(step, t, values)?;
        let now = Instant::now();
        let gap = now - self.last_row;
        self.last_row = now;
        if gap >= FLUSH_GAP || now - self.last_flush >= FLUSH_EVERY {
            self.flush(now)?;
        }
        Ok(())
    }
}

/// The core's sink interface: the typed write error, wrapped.
impl RecordSink for Flushing<'_> {
    fn begin(&mut self, layout: &Layout) -> Result<(), SinkError> {
        self.inner
            .begin_files(layout)
            .and_then(|()| self.flush(Instant::now()))
            .map_err(SinkError::new)?;
        if let Some(c) = &mut self.checkpoints {
            c.begin(layout);
        }
        let columns = layout.columns();
        self.observer.begin(&columns);
        if let Some(r) = &mut self.recorded {
            r.columns = columns;
        }
        Ok(())
    }

    fn record(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), SinkError> {
        if self.skip_step == Some(step) {
            return Ok(());
        }
        self.record_row(step, t, values).map_err(SinkError::new)?;
        self.observer.row(step, t, values);
        if let Some(r) = &mut self.recorded {
            r.rows.push((step, t, values.to_vec()));
        }
        if let Some(c) = &mut self.checkpoints {
            c.row(step, values).map_err(|e| {
                SinkError::new(format!(
                    "writing a checkpoint into {}: {e}",
                    c.dir().display()
                ))
            })?;
        }
        Ok(())
    }

    fn attempt(&mut self, attempt: &cosync_core::step_control::Attempted) {
        // A failed steps.csv costs that file only: the trajectory and summary go on, and
        // the error is reported when the run ends.
        let _ = self.steps.push(attempt);
    }

    fn step_stats(&mut self, stats: &cosync_core::step_control::StepStats) {
        self.adaptive = Some(stats.into());
    }

    fn element_event(&mut self, t: f64, participant: usize) {
        self.element_events.push((t, participant));
    }

    fn carried(&mut self, step: u64, carried: &cosync_core::step_control::Carried) {
        if let Some(c) = &mut self.checkpoints {
            c.carried(step, carried);
        }
    }

    fn wants_discrete_state(&self, step: u64) -> bool {
        self.checkpoints.as_ref().is_some_and(|c| c.wants(step))
    }

    fn discrete_state(
        &mut self,
        step: u64,
        participant: usize,
        bytes: &[u8],
    ) -> Result<(), SinkError> {
        let Some(c) = &mut self.checkpoints else {
            return Ok(());
        };
        c.discrete_state(step, participant, bytes).map_err(|e| {
            SinkError::new(format!(
                "writing a discrete-state file into {}: {e}",
                c.dir().display()
            ))
        })
    }
}

/// How a run ended, for the summary and the exit code.
#[derive(Clone, Debug, PartialEq)]
struct Ending {
    status: Status,
    error: Option<String>,
    steps_done: u64,
    participant: Option<String>,
    at: Option<Place>,
}

impl Ending {
    fn new(status: Status, steps_done: u64) -> Self {
        Self {
            status,
            error: None,
            steps_done,
            participant: None,
            at: None,
        }
    }

    fn failed(
        error: String,
        steps_done: u64,
        participant: Option<String>,
        at: Option<Place>,
    ) -> Self {
        Self {
            status: Status::Failed,
            error: Some(error),
            steps_done,
            participant,
            at,
        }
    }
}

/// Checks that every custom agent's command is found and is executable (exit code 2 if not):
/// the message names the field (`node[1].plant.command`), where it looked and how to fix it.
fn check_commands(topology: &Topology) -> Result<(), crate::find::CommandError> {
    use cosync_core::topology::{EdgeSpec, PlantKind};
    let lookup = crate::find::Lookup::from_env();
    let customs = topology
        .nodes
        .iter()
        .filter_map(|n| match &n.plant.kind {
            PlantKind::Custom(c) => Some(c),
            PlantKind::BuiltIn(_) => None,
        })
        .chain(topology.edges.iter().filter_map(|e| match e {
            EdgeSpec::Custom(c) => Some(c),
            _ => None,
        }));
    for c in customs {
        lookup.custom(c)?;
    }
    Ok(())
}

pub use crate::limits::MAX_PARTICIPANTS;

/// Refuses a network of more than [`MAX_PARTICIPANTS`] participants, pointing at `graph.nodes`
/// (counted from the topology, before any per-participant work).
fn check_participants(topology: &Topology, scenario: &Scenario) -> Result<(), TooManyParticipants> {
    let plants = topology.nodes.len();
    let exosystems = topology
        .nodes
        .iter()
        .filter(|n| n.exosystem.is_some())
        .count();
    let edges = topology.edges.iter().filter(|e| e.is_element()).count();
    if plants + exosystems + edges <= MAX_PARTICIPANTS {
        return Ok(());
    }
    Err(TooManyParticipants {
        at: scenario.locate_key(&["graph", "nodes"]),
        plants,
        exosystems,
        edges,
    })
}

/// Everything a run needs, checked: nothing has been created yet.
struct Plan {
    /// With [`Output::None`], the temporary directory that stands for the results
    /// directory (removed when the plan is dropped).
    _temporary: Option<tempfile::TempDir>,
    topology: Topology,
    network: Network,
    params: RunParams,
    out: PathBuf,
    mode: Mode,
    /// The custom plants' executable that runs an in-process run of them, started.
    custom: Option<crate::in_process_custom::Server>,
    /// `[[event]]`s: the intervals between them and each participant's changes.
    events: Option<crate::events::Planned>,
    /// `--resume`: where the run continues.
    resume: Option<cosync_core::reference::Resume>,
    /// What the run computes, as checkpoints name it (`computation_hash`).
    hash: u64,
}

/// Phase 1: the checks that need only the topology (`--host` overrides, multi-host support,
/// custom commands, the participant limit); the topology with the host overrides applied.
fn load(scenario: &Scenario, options: &RunOptions) -> Result<Topology, Error> {
    let mut topology = scenario.topology.clone();
    let in_process = options.mode == Mode::InProcess;
    crate::placement::apply_overrides(&mut topology.placement, &options.hosts)?;
    if !in_process {
        crate::placement::check_supported(&topology)?;
    }
    check_commands(&topology)?;
    if !in_process {
        check_participants(&topology, scenario)?;
    }
    if scenario.from_code
        && let Some(e) = topology
            .events
            .iter()
            .find(|e| matches!(e.action, cosync_core::topology::EventAction::Set { .. }))
    {
        return Err(Error::NoText {
            what: format!("{}: event `set`", e.at),
        });
    }
    Ok(topology)
}

/// The findings of `coordinator check`, as warnings: a run is allowed, but the user should
/// know which hypothesis of the covering result fails.
fn theory_warnings(topology: &Topology) -> Vec<String> {
    let warnings: Vec<String> = crate::check::run_warnings(&crate::check::analyze(topology))
        .into_iter()
        .map(|w| format!("warning: {w}"))
        .collect();
    #[cfg(feature = "fmi")]
    let warnings = [warnings, crate::check_fmu::run_warnings(topology)].concat();
    warnings
}

/// The horizon and recording interval: the options over the topology's.
fn run_params(options: &RunOptions, sim: &cosync_core::topology::Simulation) -> RunParams {
    let mut control = sim.control;
    // A checkpoint holds states the method computed: with dense output the steps end on
    // every checkpoint row (a resumed run takes the checkpoint's, `resume_landing`).
    if let Some(c) = &mut control
        && c.dense
    {
        c.land_every = options.checkpoint_every;
    }
    RunParams {
        h: sim.h,
        steps: options.steps.unwrap_or(sim.steps),
        record_every: options.record_every.unwrap_or(sim.record_every).max(1),
        method: sim.method,
        control,
    }
}

/// The parameters of a run resumed from a checkpoint of a dense-output run: its steps end
/// where the checkpointed run's did, so the run's own `--checkpoint-every` must be a multiple
/// of that run's.
fn resume_landing(
    params: &mut RunParams,
    resume: &cosync_core::reference::Resume,
    checkpoint_every: Option<u64>,
) -> Result<(), Error> {
    let (Some(control), Some(stepping)) = (&mut params.control, &resume.stepping) else {
        return Ok(());
    };
    if !control.dense {
        return Ok(());
    }
    control.land_every = stepping.land_every;
    if let (Some(every), Some(landing)) = (checkpoint_every, stepping.land_every)
        && !every.is_multiple_of(landing)
    {
        return Err(Error::CheckpointLanding { every, landing });
    }
    Ok(())
}

/// `--out`, else the topology's `output_dir`, else `results/<name>`.
fn output_dir(out: Option<&Path>, topology: &Topology) -> PathBuf {
    out.map(Path::to_path_buf).unwrap_or_else(|| {
        topology.simulation.output_dir.as_ref().map_or_else(
            || PathBuf::from("results").join(&topology.name),
            PathBuf::from,
        )
    })
}

/// Phase 2: the run's parameters, output directory and network, with the checks that need
/// them (the output directory, the schedule, custom agents in-process).
fn plan(scenario: &Scenario, options: &RunOptions, topology: Topology) -> Result<Plan, Error> {
    let params = run_params(options, &topology.simulation);
    let (out, temporary) = match &options.output {
        Output::Dir(dir) => {
            check_out(dir, true, &topology, scenario)?;
            (dir.clone(), None)
        }
        Output::Default => {
            let out = output_dir(None, &topology);
            check_out(&out, false, &topology, scenario)?;
            (out, None)
        }
        Output::None => {
            let dir = tempfile::Builder::new()
                .prefix("cosync-run-")
                .tempdir()
                .map_err(|source| Error::Temporary { source })?;
            (dir.path().to_path_buf(), Some(dir))
        }
    };
    let network = Network::build(&topology);
    let events = crate::events::plan(&scenario.source, &scenario.sets, &topology, params.steps)?;
    let in_process = options.mode == Mode::InProcess;
    if !in_process && let Err(cycle) = drive::precheck(&network) {
        return Err(Error::Loop(LoopError::locate(&network, cycle)));
    }
    let schedule = events
        .as_ref()
        .map_or_else(Vec::new, |e| e.schedule.clone());
    if (options.checkpoint_every.is_some() || options.resume.is_some())
        && let Some(b) = topology.blocks.iter().find(|b| b.block.has_history())
    {
        return Err(Error::DelayCheckpoint {
            block: b.name.clone(),
            at: b.at.to_string(),
        });
    }
    if (options.checkpoint_every.is_some() || options.resume.is_some())
        && let Some(b) = topology
            .blocks
            .iter()
            .find(|b| matches!(&b.block, cosync_core::blocks::Block::Fmu(d) if d.co_simulation))
    {
        return Err(Error::CoSimulationCheckpoint {
            block: b.name.clone(),
            at: b.at.to_string(),
        });
    }
    if let Some(every) = options.checkpoint_every
        && !every.is_multiple_of(params.record_every)
    {
        return Err(Error::CheckpointEvery {
            every,
            record_every: params.record_every,
        });
    }
    // Read (and its discrete-state files checked) before anything starts.
    let resume = options
        .resume
        .as_deref()
        .map(|path| crate::checkpoint::load(path, &network.participants, &schedule, &params))
        .transpose()?;
    let mut params = params;
    if let Some(r) = &resume {
        resume_landing(&mut params, r, options.checkpoint_every)?;
    }
    // In-process with custom plants: their executable runs the network (in_process_custom.rs).
    let custom = if in_process {
        crate::in_process_custom::start(
            &network,
            params,
            &schedule,
            (resume.as_ref(), options.checkpoint_every),
            &crate::find::Lookup::from_env(),
        )?
    } else {
        None
    };
    let hash = cosync_core::checkpoint::computation_hash(&network.participants, &schedule, &params);
    let mut network = network;
    if let Some(r) = &resume
        && !in_process
    {
        // Each participant starts from its checkpointed state (its configuration's x0).
        for (p, x) in network.participants.iter_mut().zip(&r.states) {
            p.x0 = x.clone();
        }
    }
    Ok(Plan {
        _temporary: temporary,
        topology,
        network,
        params,
        out,
        mode: options.mode,
        custom,
        events,
        resume,
        hash,
    })
}

/// `summary.json` while the run goes.
fn running_summary(plan: &Plan, started: std::time::SystemTime) -> Summary {
    let p = plan.params;
    Summary {
        topology: plan.topology.name.clone(),
        mode: plan.mode,
        status: Status::Running,
        pid: std::process::id(),
        started: utc_iso(started),
        h: p.h,
        steps: p.steps,
        t_end: p.steps as f64 * p.h,
        record_every: p.record_every,
        seed: plan.topology.simulation.seed,
        lambda2: plan.network.lambda2,
        participants: plan.network.participants.len(),
        graph: crate::summary::graph_json(&plan.topology),
        events: plan.events.as_ref().map_or_else(Vec::new, |e| {
            e.events
                .iter()
                .map(|ev| crate::summary::EventRecord {
                    t: ev.t,
                    step: ev.step,
                    action: ev.action.describe(),
                })
                .collect()
        }),
        end: None,
    }
}

/// What the run phase produced besides the rows and its [`Ending`].
#[derive(Debug, Default, PartialEq)]
struct Ran {
    processes: Option<Processes>,
    removed_dead_runs: Vec<String>,
    /// The message of the round an interrupt cut short (printed before `interrupted after`).
    note: Option<String>,
}

/// The in-process run's result as an [`Ending`]; `Err` is bad input found before anything
/// ran (a custom agent, an algebraic loop). `last_step` is the step of the last row handed to
/// the sink: where a write error stopped the run.
fn reference_ending(
    result: Result<u64, RunError>,
    last_step: Option<(u64, f64)>,
) -> Result<Ending, RunError> {
    match result {
        Ok(k) => Ok(Ending::new(Status::Completed, k)),
        Err(
            e @ (RunError::CustomAgent { .. } | RunError::Loop(_) | RunError::EventsWith { .. }),
        ) => Err(e),
        // A discrete state that cannot be restored is found before the first row.
        Err(e @ RunError::DiscreteState { .. }) if last_step.is_none() => Err(e),
        Err(
            ref e @ (RunError::DiscreteState {
                ref participant, ..
            }
            | RunError::Event {
                ref participant, ..
            }),
        ) => {
            let (k, t) = last_step.unwrap_or((0, 0.0));
            Ok(Ending::failed(
                e.to_string(),
                k,
                Some(participant.clone()),
                Some(Place::step(k, t)),
            ))
        }
        Err(RunError::Interrupted { step }) => Ok(Ending::new(Status::Interrupted, step)),
        Err(
            ref e @ RunError::NonFinite {
                ref participant,
                step,
                stage,
                t,
                ..
            },
        ) => Ok(Ending::failed(
            e.to_string(),
            step,
            Some(participant.clone()),
            Some(Place {
                stage: Some(stage as u32),
                ..Place::step(step, t)
            }),
        )),
        Err(e @ (RunError::Sink(_) | RunError::Process(_) | RunError::StepTooSmall(_))) => {
            // Writing the record of step k failed (or the process computing the run stopped
            // after it): k steps were integrated.
            let (k, t) = last_step.unwrap_or((0, 0.0));
            Ok(Ending::failed(
                e.to_string(),
                k,
                None,
                Some(Place::step(k, t)),
            ))
        }
    }
}

/// The multi-process run's result; `Err` is the refusal of a run that never started (bad
/// input, exit code 2).
fn drive_ending(
    result: Result<drive::Outcome, DriveError>,
) -> Result<(Ending, Ran), drive::Refusal> {
    match result {
        Ok(o) => Ok((
            Ending::new(
                if o.interrupted {
                    Status::Interrupted
                } else {
                    Status::Completed
                },
                o.steps_done,
            ),
            Ran {
                processes: Some(Processes {
                    processes: o.participants,
                    pids: o.pids,
                    setup_s: Some(o.setup_s),
                    setup_phases: Some(o.setup_phases),
                    rounds_per_stage: Some(o.rounds_per_stage),
                    planes: Some(crate::summary::Planes::of(o.data_plane)),
                }),
                removed_dead_runs: o.removed_dead_runs,
                note: None,
            },
        )),
        Err(DriveError::Refused(why)) => Err(why),
        Err(DriveError::Interrupted(f)) => {
            let ending = Ending {
                at: f.at.map(Place::from),
                ..Ending::new(Status::Interrupted, f.steps_done)
            };
            let note = f.message.clone();
            Ok((ending, ran_until(*f, Some(note))))
        }
        Err(DriveError::Failed(f)) => {
            let ending = Ending::failed(
                f.message.clone(),
                f.steps_done,
                f.participant.clone(),
                f.at.map(Place::from),
            );
            Ok((ending, ran_until(*f, None)))
        }
    }
}

/// What a run that stopped early had started: its processes and the dead runs it removed.
fn ran_until(f: drive::Failure, note: Option<String>) -> Ran {
    Ran {
        processes: Some(Processes {
            processes: f.pids.len(),
            pids: f.pids,
            setup_s: f.setup_s,
            setup_phases: None,
            rounds_per_stage: None,
            planes: None,
        }),
        removed_dead_runs: f.removed_dead_runs,
        note,
    }
}

/// Phase 4: integrates in-process or drives the participants, rows into `sink`. `Err` is bad
/// input found at the start (nothing ran).
fn execute(
    plan: &mut Plan,
    options: &RunOptions,
    sink: &mut Flushing<'_>,
) -> Result<(Ending, Ran), Error> {
    let params = plan.params;
    if plan.mode == Mode::InProcess {
        let stop = options.cancel.as_ref().map_or(&INTERRUPTED, |c| c.flag());
        let result = match plan.custom.take() {
            Some(server) => server.run(sink, stop),
            None => match &plan.events {
                Some(ev) => reference::run_with_events(
                    &plan.network.participants,
                    params,
                    sink,
                    stop,
                    &ev.schedule,
                    plan.resume.as_ref(),
                ),
                None => reference::run_with_events(
                    &plan.network.participants,
                    params,
                    sink,
                    stop,
                    &Vec::new(),
                    plan.resume.as_ref(),
                ),
            },
        };
        let ending = reference_ending(result, sink.last_step).map_err(Error::Reference)?;
        return Ok((ending, Ran::default()));
    }
    let sim = &plan.topology.simulation;
    // Dead runs' files are removed before this one starts, and said so, as the driver does.
    let removed_dead_runs = crate::rundir::remove_dead_runs();
    for line in &removed_dead_runs {
        sink.observer.message(&format!("note: {line}"));
    }
    let opts = drive::Options {
        agents: crate::find::Lookup::from_env(),
        log_dir: plan.out.join("logs"),
        // Both sources are range-checked (the option by clap, the file by validation),
        // so this conversion cannot panic; the fallback is the default, never reached.
        stage_timeout: cosync_runtime::protocol::stage_timeout(
            options.stage_timeout.unwrap_or(sim.stage_timeout_s),
        )
        .unwrap_or(Duration::from_secs(10)),
        progress: options.progress_bar && std::io::stderr().is_terminal() && params.steps >= 2000,
        quiet: true,
        events: plan
            .events
            .as_ref()
            .map_or_else(Vec::new, |e| e.schedule.clone()),
        first_step: plan.resume.as_ref().map_or(0, |r| r.step),
        stepping: plan.resume.as_ref().and_then(|r| r.stepping),
        discrete: plan
            .resume
            .as_ref()
            .map_or_else(Vec::new, |r| r.discrete.clone()),
        // The participants write their files beside the checkpoints, whatever their
        // working directory.
        checkpoint: options
            .checkpoint_every
            .map(|every| cosync_runtime::protocol::Checkpoints {
                dir: std::path::absolute(&plan.out).unwrap_or_else(|_| plan.out.clone()),
                every,
            }),
        remote: crate::placement::remote_agents(&plan.topology, &plan.network),
        cancel: options.cancel.clone(),
        removed_dead_runs: Some(removed_dead_runs),
        data_plane: options.data_plane,
    };
    drive_ending(drive::run(&plan.network, params, &opts, sink)).map_err(Error::Refused)
}

/// The rows go to the disk before the summary says how many there are: a sync that failed
/// after the run ended, or a write that failed during it, fails the run. `last_step` is the
/// step of the last row handed to the sink: `failed_at` of a run that a write stopped.
fn settle(
    ending: Ending,
    sync: Result<(), WriteError>,
    write_error: Option<&WriteError>,
    last_step: Option<(u64, f64)>,
) -> Ending {
    let mut ending = ending;
    let place = last_step.map(|(k, t)| Place::step(k, t));
    if let Err(e) = sync
        && ending.error.is_none()
    {
        // Only a write that failed after the run ended is news here: one during the run
        // already stopped it with this message.
        ending = Ending::failed(e.to_string(), ending.steps_done, None, place);
    }
    if let Some(e) = write_error
        && ending.status != Status::Failed
    {
        ending.status = Status::Failed;
        ending.error = Some(e.to_string());
    }
    // A write error found by the run itself (the drive's sink) stopped it without a place.
    if write_error.is_some() && ending.at.is_none() {
        ending.at = place;
    }
    ending
}

/// What the trajectory holds at the end.
struct Written {
    /// Records the run produced, and those in `trajectory.csv`.
    records: u64,
    records_on_disk: u64,
    metrics: Option<MetricsSummary>,
}

/// The step loop's rate: the steps this run integrated (a resumed run's from its
/// checkpoint) over `wall_s` without the multi-process setup (`setup_s`).
fn steps_per_s(end: &End, first_step: u64) -> Option<f64> {
    let steps = end.steps_completed.saturating_sub(first_step);
    let setup_s = end
        .processes
        .as_ref()
        .and_then(|p| p.setup_s)
        .unwrap_or(0.0);
    let stepping_s = end.wall_s - setup_s;
    (steps > 0 && stepping_s > 0.0).then(|| steps as f64 / stepping_s)
}

/// Phase 5: the final summary from the running one and how the run ended.
fn final_summary(
    running: Summary,
    ending: &Ending,
    ran: Ran,
    written: Written,
    wall_s: f64,
    network: &Network,
) -> Summary {
    let h = running.h;
    // A stop at a step boundary (the usual interrupt) is where the steps ended.
    let at = ending.at.or_else(|| {
        (ending.status == Status::Interrupted)
            .then(|| Place::step(ending.steps_done, ending.steps_done as f64 * h))
    });
    let (failed_at, interrupted_at) = if ending.status == Status::Failed {
        (at, None)
    } else {
        (None, at)
    };
    Summary {
        status: ending.status,
        end: Some(End {
            records: written.records,
            records_on_disk: written.records_on_disk,
            wall_s,
            steps_per_s: None,
            metrics: written.metrics,
            processes: ran.processes,
            removed_dead_runs: ran.removed_dead_runs,
            error: ending.error.clone(),
            failed_participant: ending.participant.clone(),
            failed_at,
            interrupted_at,
            nodes: crate::plot::nodes_json(network),
            edges: crate::plot::edges_json(network),
            steps_completed: ending.steps_done,
            t_completed: ending.steps_done as f64 * h,
            hosts: None,
            adaptive: None,
            element_events: Vec::new(),
        }),
        ..running
    }
}

/// Phase 7: what the run says at the end, and its exit code: completed (0), interrupted
/// (130) or failed (1); `quiet` leaves out the summary line.
pub fn conclude(report: RunReport, quiet: bool) -> Result<Outcome, Error> {
    conclude_parts(
        &report.summary,
        &report.dir,
        report.records_on_disk,
        report.last_t,
        quiet,
        report.late_errors,
        report.note,
    )
}

/// [`conclude`], from the parts: `rows` and `last_t` are those on disk in `out`.
fn conclude_parts(
    summary: &Summary,
    out: &Path,
    rows: u64,
    last_t: Option<f64>,
    quiet: bool,
    late_errors: Vec<String>,
    note: Option<String>,
) -> Result<Outcome, Error> {
    let out = out.display();
    let end = summary.end.as_ref();
    let steps_done = end.map_or(0, |e| e.steps_completed);
    let kept = if rows == 0 {
        format!("no record was completed; the summary is in {out}")
    } else {
        format!(
            "{rows} records up to t = {} are in {out}",
            cosync_core::record::human_time(last_t.unwrap_or(0.0)),
        )
    };
    let run_end = |message| {
        Box::new(RunEnd {
            late_errors,
            message,
            steps_done,
            steps: summary.steps,
            t_done: steps_done as f64 * summary.h,
            kept,
        })
    };
    match summary.status {
        Status::Completed | Status::Running => {
            let wall_s = end.map_or(0.0, |e| e.wall_s);
            let sync = end
                .and_then(|e| e.metrics.as_ref())
                .and_then(|m| m.sync_error_final)
                .unwrap_or(f64::NAN);
            let line = format!(
                "{} ({}): {} steps, h = {}, λ2 = {:.6}, final sync error {:.3e}, {:.2} s; results in {out}",
                summary.topology,
                summary.mode.name(),
                summary.steps,
                summary.h,
                summary.lambda2,
                sync,
                wall_s,
            );
            Ok(Outcome::Ran(run_end((!quiet).then_some(line))))
        }
        Status::Interrupted => Err(Error::Interrupted(run_end(note))),
        Status::Failed => Err(Error::RunFailed(run_end(Some(
            end.and_then(|e| e.error.clone()).unwrap_or_default(),
        )))),
    }
}

/// Runs `scenario` ([`crate::api`]): `Err` is bad input found before anything ran; a run
/// that started returns its [`RunReport`], whether it completed, failed or was interrupted
/// (`summary.status`; [`conclude`] turns it into `coordinator run`'s ending).
pub fn run(
    scenario: &Scenario,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunReport, Error> {
    let topology = load(scenario, options)?;
    for w in theory_warnings(&topology) {
        observer.message(&w);
    }
    let mut plan = plan(scenario, options, topology)?;
    if let Some(ev) = &plan.events {
        // After the events, the hypotheses are those of each later interval's network.
        for (heading, findings) in crate::events::interval_findings(ev, plan.params.h)
            .into_iter()
            .skip(1)
        {
            for f in findings {
                observer.message(&format!("warning: {heading}: {f}"));
            }
        }
    }
    observer.started();
    let running = running_summary(&plan, std::time::SystemTime::now());
    let out_dir = plan.out.clone();
    let out = &out_dir;
    let (mut dir, reserve) = prepare(out, &running, plan.network.participants.len(), observer)?;
    let started = Instant::now();
    let mut trajectory = Trajectory::new(out, crate::metrics::spec(&plan.topology, &plan.network))
        .with_step(plan.params.h);
    let mut sink = Flushing {
        inner: &mut trajectory,
        last_flush: Instant::now(),
        last_row: Instant::now(),
        last_step: None,
        checkpoints: options.checkpoint_every.map(|every| {
            crate::checkpoint::Writer::new(
                out,
                every,
                plan.resume.as_ref().map_or(0, |r| r.step),
                plan.params.steps,
                plan.hash,
                plan.params.h,
                &plan.topology.name,
            )
        }),
        skip_step: plan.resume.as_ref().map(|r| r.step),
        observer,
        recorded: options.keep_trajectory.then(Recorded::default),
        adaptive: None,
        element_events: Vec::new(),
        steps: StepsCsv::new(out),
    };
    let executed = execute(&mut plan, options, &mut sink);
    if let Err(e) = sink.steps.flush() {
        sink.observer
            .message(&format!("warning: steps.csv is incomplete: {e}"));
    }
    let recorded = sink.recorded.take();
    let (ending, mut ran) = match executed {
        Ok(r) => r,
        Err(e) => {
            drop(trajectory);
            drop(reserve);
            dir.abandon();
            return Err(e);
        }
    };
    let wall_s = started.elapsed().as_secs_f64();
    let last_step = sink.last_step;
    let adaptive = sink.adaptive;
    let element_events: Vec<crate::summary::ElementEvent> = (sink.element_events.iter())
        .map(|&(t, p)| crate::summary::ElementEvent {
            t,
            participant: (plan.network.participants.get(p))
                .map_or_else(|| format!("participant {p}"), |q| q.name.clone()),
        })
        .collect();
    let sync = trajectory.sync();
    let ending = settle(ending, sync, trajectory.write_error(), last_step);
    let mut late_errors = Vec::new();
    // Checkpoints past the time the run reached are not results.
    let horizon = if ending.status == Status::Completed {
        plan.topology.simulation.t_end
    } else {
        ending.steps_done as f64 * plan.params.h
    };
    let metrics = trajectory
        .metrics
        .as_ref()
        .map(|m| MetricsSummary::from_value(m.summary(horizon)))
        .transpose()
        .unwrap_or_else(|e| {
            late_errors.push(format!(
                "the run's metrics are left out of the summary: {e}"
            ));
            None
        });
    let rows = trajectory.rows_on_disk();
    let last_t = trajectory.last_t_on_disk();
    let written = Written {
        records: trajectory.rows,
        records_on_disk: rows,
        metrics,
    };
    let note = ran.note.take();
    let mut summary = final_summary(running, &ending, ran, written, wall_s, &plan.network);
    if let Some(end) = &mut summary.end {
        end.hosts = crate::placement::host_counters(&plan.out.join("logs"));
        let first = plan.resume.as_ref().map_or(0, |r| r.step);
        end.steps_per_s = steps_per_s(end, first);
        end.adaptive = adaptive;
        end.element_events = element_events;
    }
    if let Err(e) = reserve.write(out, &summary) {
        late_errors.push(format!(
            "cannot write {}: {e} (it still says \"running\")",
            out.join("summary.json").display()
        ));
    }
    drop(trajectory);
    let mut plot_report = Vec::new();
    if options.plot && rows > 0 {
        let plot_options = crate::plot::Options {
            nodes: options.plot_nodes.clone(),
            ..crate::plot::Options::default()
        };
        match crate::plot::plot_dir(out, &plot_options) {
            Ok(report) => plot_report = report.lines(),
            Err(e) => late_errors.push(format!("plotting {}: {e}", out.display())),
        }
    }
    dir.unlock();
    Ok(RunReport {
        summary,
        out: (options.output != Output::None).then(|| plan.out.clone()),
        records_on_disk: rows,
        last_t,
        late_errors,
        note,
        trajectory: recorded,
        plot_report,
        dir: plan.out.clone(),
    })
}

/// Refuses an output directory that cannot be one (exit code 2), naming where it came from:
/// `--out`, the topology's `simulation.output_dir` (file:line:column) or the default
/// `results/<name>`. The topology's own spelling was checked when it was parsed.
/// What is wrong with `out` as a results directory: inside the shared-memory directory of
/// cosync runs (which runs clean up), or an existing file.
fn out_problem(out: &Path) -> Option<OutProblem> {
    if let Some(shm) = crate::rundir::in_shm_dir(out) {
        return Some(OutProblem::InShm {
            out: out.to_path_buf(),
            shm,
        });
    }
    results_dir::check_existing(out).map(OutProblem::File)
}

fn check_out(
    out: &Path,
    given: bool,
    topology: &Topology,
    scenario: &Scenario,
) -> Result<(), OutDirError> {
    if given {
        if let Some(why) = cosync_core::topology::output_dir_problem(out) {
            return Err(OutDirError::Spelling {
                out: out.to_path_buf(),
                why,
            });
        }
        if let Some(why) = out_problem(out) {
            return Err(OutDirError::Out { why });
        }
        return Ok(());
    }
    let Some(why) = out_problem(out) else {
        return Ok(());
    };
    if topology.simulation.output_dir.is_some() {
        Err(OutDirError::OutputDir {
            at: scenario.locate_key(&["simulation", "output_dir"]),
            why,
        })
    } else {
        Err(OutDirError::Default {
            why,
            name: topology.name.clone(),
        })
    }
}

/// Phase 3: takes the output directory for this run: locks it (refused when another run
/// holds it), moves an earlier run's results aside (saying so, unless `quiet`), writes
/// `summary.json` with `"status": "running"` and reserves the room for the final summary.
fn prepare(
    out: &Path,
    running: &Summary,
    participants: usize,
    observer: &mut dyn Observer,
) -> Result<(ResultsDir, SummaryReserve), results_dir::DirError> {
    let mut dir = ResultsDir::lock(out)?;
    let moved = match dir.move_aside() {
        Ok(m) => m,
        Err(e) => {
            dir.abandon();
            return Err(e);
        }
    };
    if !moved.is_empty() {
        observer.message(&format!(
            "note: moved the previous run's results ({}) to {}",
            moved
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            out.join(results_dir::PREVIOUS).display()
        ));
    }
    if let Err(source) = write_summary(out, running) {
        dir.abandon();
        return Err(results_dir::DirError::Summary {
            path: out.join("summary.json"),
            source,
        });
    }
    // The final summary: a few KB, plus the gains and the pids per participant.
    let reserve = SummaryReserve::new(out, 16384 + 128 * participants as u64);
    Ok((dir, reserve))
}

/// `t` as an ISO 8601 UTC time with milliseconds, e.g. `2026-12-15T13:29:37.123Z`.
fn utc_iso(t: std::time::SystemTime) -> String {
    let d = t.duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    let secs = d.as_secs();
    let (days, rem) = ((secs / 86400) as i64, secs % 86400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60,
        d.subsec_millis()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::Output;
    use crate::error::ExitStatus;

    /// `coordinator run`'s flags these tests use, as the API takes them.
    struct Args {
        seed: Option<u64>,
        sets: Vec<String>,
        options: RunOptions,
    }

    fn args(argv: &[&str]) -> Args {
        let mut a = Args {
            seed: None,
            sets: Vec::new(),
            options: RunOptions::default(),
        };
        let mut it = argv.iter().copied();
        while let Some(flag) = it.next() {
            let mut value = || it.next().expect("a value");
            match flag {
                "--in-process" => a.options.mode = Mode::InProcess,
                "--steps" => a.options.steps = value().parse().ok(),
                "--record-every" => a.options.record_every = value().parse().ok(),
                "--out" => a.options.output = Output::Dir(value().into()),
                "--seed" => a.seed = value().parse().ok(),
                "--set" => a.sets.push(value().to_string()),
                other => panic!("no such flag in these tests: {other}"),
            }
        }
        a
    }

    /// Phase 1 of the embedded default with these options.
    fn load(a: &Args) -> Result<(Scenario, Topology), Error> {
        let scenario = Scenario::builtin().with_overrides(&a.sets, a.seed)?;
        let topology = super::load(&scenario, &a.options)?;
        Ok((scenario, topology))
    }

    fn plan(a: &Args, scenario: &Scenario, topology: Topology) -> Result<Plan, Error> {
        super::plan(scenario, &a.options, topology)
    }

    fn conclude(
        p: &Plan,
        summary: &Summary,
        rows: u64,
        last_t: Option<f64>,
        quiet: bool,
        late_errors: Vec<String>,
        note: Option<String>,
    ) -> Result<Outcome, Error> {
        conclude_parts(summary, &p.out, rows, last_t, quiet, late_errors, note)
    }

    /// The embedded default, planned with these options.
    fn planned(argv: &[&str]) -> Plan {
        let a = args(argv);
        let (source, topology) = load(&a).unwrap();
        plan(&a, &source, topology).unwrap()
    }

    #[test]
    fn options_override_the_topology_and_the_output_directory_has_a_default() {
        let p = planned(&["--steps", "7", "--record-every", "3", "--in-process"]);
        assert_eq!((p.params.steps, p.params.record_every), (7, 3));
        assert_eq!(p.params.h, p.topology.simulation.h);
        assert_eq!(p.mode, Mode::InProcess);
        assert_eq!(p.out, PathBuf::from("results").join(&p.topology.name));
        let p = planned(&["--out", "elsewhere", "--seed", "5"]);
        assert_eq!(p.out, PathBuf::from("elsewhere"));
        assert_eq!(p.topology.simulation.seed, 5);
        assert_eq!(p.mode, Mode::MultiProcess);
    }

    #[test]
    fn bad_options_are_bad_input_before_anything_is_planned() {
        let a = args(&["--set", "simulation.h"]);
        let e = load(&a).expect_err("refused");
        assert!(matches!(e, Error::Override(_)), "{e}");
        assert_eq!(e.exit_code(), crate::error::EXIT_BAD_INPUT);
        let a = args(&["--out", "/"]);
        let (source, topology) = load(&a).unwrap();
        let e = plan(&a, &source, topology).err().expect("refused");
        assert!(
            matches!(&e, Error::OutDir(OutDirError::Spelling { .. })),
            "{e}"
        );
        assert!(e.to_string().starts_with("--out \"/\": "), "{e}");
    }

    #[test]
    fn too_many_participants_are_located_at_graph_nodes() {
        let e = TooManyParticipants {
            at: "net.toml:5:9".into(),
            plants: 3000,
            exosystems: 1000,
            edges: 100,
        };
        assert_eq!(
            e.to_string(),
            "net.toml:5:9: graph.nodes: the network has 4100 participants (3000 plants, 1000 exosystems, 100 edge elements), more than a multi-process run supports (expected at most 4096 participants; `--in-process` has no such limit)"
        );
    }

    #[test]
    fn a_loop_is_located_at_the_custom_agent_that_closes_it() {
        use cosync_core::schedule::AlgebraicLoop;
        let cycle = AlgebraicLoop {
            cycle: vec!["node1".into(), "edge1".into(), "node1".into()],
        };
        let plain = LoopError {
            cycle: cycle.clone(),
            closed_by: None,
            block: None,
        };
        assert_eq!(
            plain.to_string(),
            "algebraic loop: the feedthrough declarations form the cycle node1 -> edge1 -> node1"
        );
        let located = LoopError {
            cycle,
            closed_by: Some(("node1".into(), "net.toml:22:39".into())),
            block: None,
        };
        assert!(
            located.to_string().starts_with(
                "net.toml:22:39: feedthrough: algebraic loop: the feedthrough declarations form the cycle node1 -> edge1 -> node1 (node1 is this custom agent"
            ),
            "{located}"
        );
        // A network of built-in elements closes no loop.
        let p = planned(&[]);
        let none = LoopError::locate(&p.network, plain.cycle.clone());
        assert_eq!(none.closed_by, None);
    }

    #[test]
    fn reference_results_become_endings() {
        assert_eq!(
            reference_ending(Ok(10), None),
            Ok(Ending::new(Status::Completed, 10))
        );
        assert_eq!(
            reference_ending(Err(RunError::Interrupted { step: 4 }), None),
            Ok(Ending::new(Status::Interrupted, 4))
        );
        let nan = RunError::NonFinite {
            participant: "node1".into(),
            variable: "d/dt x1".into(),
            value: f64::INFINITY,
            step: 12,
            stage: 3,
            t: 0.125,
        };
        let e = reference_ending(Err(nan.clone()), None).unwrap();
        assert_eq!(e.status, Status::Failed);
        assert_eq!(e.error, Some(nan.to_string()));
        assert_eq!(e.participant.as_deref(), Some("node1"));
        assert_eq!(
            serde_json::to_value(e.at).unwrap(),
            serde_json::json!({ "step": 12, "stage": 3, "t": 0.125 })
        );
        let e = reference_ending(Err(RunError::Sink("disk full".into())), Some((7, 0.07))).unwrap();
        assert_eq!((e.steps_done, e.at), (7, Some(Place::step(7, 0.07))));
        let custom = RunError::CustomAgent {
            participant: "node2".into(),
        };
        assert_eq!(reference_ending(Err(custom.clone()), None), Err(custom));
    }

    #[test]
    fn drive_results_become_endings_with_their_processes() {
        let done = drive_ending(Ok(drive::Outcome {
            participants: 2,
            pids: vec![5, 6],
            setup_s: 0.25,
            steps_done: 9,
            rounds_per_stage: 1,
            removed_dead_runs: vec!["abc".into()],
            ..drive::Outcome::default()
        }))
        .unwrap();
        assert_eq!(done.0, Ending::new(Status::Completed, 9));
        assert_eq!(done.1.processes.as_ref().unwrap().rounds_per_stage, Some(1));
        assert_eq!(done.1.removed_dead_runs, ["abc"]);
        let failure = |message: &str| {
            Box::new(drive::Failure {
                message: message.into(),
                steps_done: 3,
                participant: Some("node3".into()),
                at: Some(drive::At::Setup),
                pids: vec![7],
                setup_s: None,
                removed_dead_runs: Vec::new(),
            })
        };
        let (ending, failed) =
            drive_ending(Err(DriveError::Failed(failure("node3 died")))).unwrap();
        assert_eq!(ending.status, Status::Failed);
        assert_eq!(ending.error.as_deref(), Some("node3 died"));
        assert_eq!(failed.note, None);
        let p = failed.processes.unwrap();
        assert_eq!(
            (p.processes, p.setup_s, p.rounds_per_stage),
            (1, None, None)
        );
        let (ending, stopped) =
            drive_ending(Err(DriveError::Interrupted(failure("timeout")))).unwrap();
        assert_eq!(ending.status, Status::Interrupted);
        assert_eq!(stopped.note.as_deref(), Some("timeout"));
        let refused = drive::Refusal::OwnPath(std::io::Error::other("bad hello"));
        assert_eq!(
            drive_ending(Err(DriveError::Refused(refused))).map_err(|e| e.to_string()),
            Err("locating the coordinator: bad hello".to_string())
        );
    }

    #[test]
    fn write_errors_fail_a_run_that_did_not_fail_already() {
        let full =
            || WriteError::write(Path::new("o/t.csv"), std::io::Error::from_raw_os_error(28));
        let message = full().to_string();
        assert!(message.starts_with("cannot write o/t.csv: "), "{message}");
        let done = Ending::new(Status::Completed, 10);
        let last = Some((10, 0.1));
        assert_eq!(settle(done.clone(), Ok(()), None, last), done);
        let e = settle(done.clone(), Err(full()), None, last);
        assert_eq!((e.status, e.error), (Status::Failed, Some(message.clone())));
        // docs/failures.md: `failed_at` is the step whose record could not be written.
        assert_eq!(e.at, Some(Place::step(10, 0.1)));
        let e = settle(
            Ending::new(Status::Interrupted, 4),
            Ok(()),
            Some(&full()),
            last,
        );
        assert_eq!((e.status, e.error), (Status::Failed, Some(message)));
        assert_eq!(e.at, Some(Place::step(10, 0.1)));
        // A failure keeps its own message.
        let failed = Ending::failed("node1 died".into(), 3, None, None);
        let e = settle(failed.clone(), Err(full()), Some(&full()), last);
        assert_eq!(e.error, failed.error);
        assert_eq!(e.at, Some(Place::step(10, 0.1)));
    }

    fn written(rows: u64) -> Written {
        Written {
            records: rows,
            records_on_disk: rows,
            metrics: None,
        }
    }

    #[test]
    fn the_final_summary_says_where_the_run_stopped() {
        let p = planned(&["--steps", "100"]);
        let running = running_summary(&p, std::time::UNIX_EPOCH);
        assert_eq!(running.started, "1970-01-01T00:00:00.000Z");
        let stopped = Ending::new(Status::Interrupted, 40);
        let s = final_summary(
            running.clone(),
            &stopped,
            Ran::default(),
            written(4),
            0.5,
            &p.network,
        );
        let end = s.end.as_ref().unwrap();
        assert_eq!(s.status, Status::Interrupted);
        assert_eq!(end.interrupted_at, Some(Place::step(40, 40.0 * p.params.h)));
        assert_eq!((end.failed_at, end.steps_completed), (None, 40));
        let failed = Ending::failed(
            "boom".into(),
            3,
            Some("node2".into()),
            Some(drive::At::Start.into()),
        );
        let s = final_summary(
            running,
            &failed,
            Ran::default(),
            written(0),
            0.5,
            &p.network,
        );
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(v["failed_at"], serde_json::json!({ "phase": "start" }));
        assert_eq!(
            (v["error"].as_str(), v["failed_participant"].as_str()),
            (Some("boom"), Some("node2"))
        );
        assert!(
            v.get("interrupted_at").is_none() && v.get("processes").is_none(),
            "{v}"
        );
        assert_eq!(
            v["nodes"].as_array().map(Vec::len),
            Some(p.topology.nodes.len())
        );
    }

    #[test]
    fn the_run_concludes_with_its_exit_code_and_what_was_kept() {
        let p = planned(&["--steps", "100", "--out", "o"]);
        let running = running_summary(&p, std::time::UNIX_EPOCH);
        let end = |e: &Ending| {
            final_summary(
                running.clone(),
                e,
                Ran::default(),
                written(0),
                0.5,
                &p.network,
            )
        };
        let done = end(&Ending::new(Status::Completed, 100));
        let Ok(Outcome::Ran(r)) = conclude(&p, &done, 11, Some(1.0), false, Vec::new(), None)
        else {
            panic!("a completed run is a success");
        };
        let line = r.message.unwrap();
        assert!(
            line.starts_with(&format!(
                "{} (multi-process): 100 steps, h = ",
                p.topology.name
            )),
            "{line}"
        );
        assert!(line.ends_with("; results in o"), "{line}");
        let Ok(Outcome::Ran(r)) = conclude(&p, &done, 11, Some(1.0), true, Vec::new(), None) else {
            panic!("quiet");
        };
        assert_eq!(r.message, None);
        let failed = end(&Ending::failed("node1 died".into(), 0, None, None));
        let e = conclude(&p, &failed, 0, None, false, vec!["late".into()], None).unwrap_err();
        assert_eq!(e.exit_code(), crate::error::EXIT_FAILED);
        assert_eq!(
            e.lines(),
            [
                "error: late",
                "error: node1 died",
                "the run failed after 0 of 100 steps (t = 0): no record was completed; the summary is in o"
            ]
        );
        let stopped = end(&Ending::new(Status::Interrupted, 50));
        let e = conclude(&p, &stopped, 6, Some(0.5), false, Vec::new(), None).unwrap_err();
        assert_eq!(e.exit_code(), crate::error::EXIT_INTERRUPTED);
        assert_eq!(
            e.lines(),
            [format!(
                "interrupted after 50 of 100 steps (t = {}): 6 records up to t = 0.5 are in o",
                cosync_core::record::human_time(50.0 * p.params.h)
            )]
        );
    }

    #[test]
    fn utc_iso_dates() {
        let at = |s: u64| utc_iso(std::time::UNIX_EPOCH + Duration::from_secs(s));
        assert_eq!(at(0), "1970-01-01T00:00:00.000Z");
        assert_eq!(at(951_782_400), "2000-02-29T00:00:00.000Z");
        assert_eq!(at(1_781_530_177), "2026-06-15T13:29:37.000Z");
    }

    #[test]
    fn the_shared_memory_directory_is_no_results_directory() {
        let uid = rustix::process::getuid().as_raw();
        let shm = format!("/dev/shm/cosync-{uid}");
        for out in [shm.clone(), format!("{shm}/x/y")] {
            let why = super::out_problem(Path::new(&out))
                .map(|w| w.to_string())
                .unwrap_or_default();
            assert!(
                why.contains("the shared-memory directory of cosync runs"),
                "{out}: {why}"
            );
        }
        assert!(super::out_problem(Path::new("/dev/shm/results")).is_none());
    }
}
