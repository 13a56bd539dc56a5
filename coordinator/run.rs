//! `coordinator run`: load, validate, run (multi-process by default, `--in-process` for the
//! reference), write `trajectory.csv` and `summary.json`, and say what happened.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use cosync_core::network::Network;
use cosync_core::record::{Layout, RecordSink, SinkError};
use cosync_core::reference::{self, RunError, RunParams};
use cosync_core::topology::Topology;
use serde_json::json;

use crate::drive::{self, DriveError, INTERRUPTED};
use crate::output::{SummaryReserve, Trajectory, write_summary};
use crate::results_dir::{self, ResultsDir};

#[derive(clap::Args, Debug)]
#[command(
    after_help = "Exit codes:\n  0    the run completed\n  1    the run failed (results so far are kept; summary.json says why)\n  2    bad input: file, line, column, field and what was expected (nothing is run)\n  130  interrupted by Ctrl-C or SIGTERM (stopped at a step boundary, results flushed)"
)]
pub struct RunArgs {
    /// Topology file (TOML). Without it, the paper's Fig. 2 left scenario runs.
    pub topology: Option<PathBuf>,
    /// Integrate the whole network in this process (the reference run).
    #[arg(long)]
    pub in_process: bool,
    /// Output directory [default: the topology's `output_dir`, else results/<name>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run this many steps instead of t_end / h (1 to 2^53, the topology file's limit).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=cosync_core::topology::MAX_STEPS))]
    pub steps: Option<u64>,
    /// Record every this many steps instead of the topology's `record_every` (>= 1).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub record_every: Option<u64>,
    /// Refuse topology files larger than this many bytes [default: 16 MiB, or
    /// COSYNC_MAX_TOPOLOGY_BYTES].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_topology_bytes: Option<u64>,
    /// Seconds to wait for one stage round before declaring a participant hung
    /// (0.001 to 86400).
    #[arg(long, value_parser = parse_stage_timeout)]
    pub stage_timeout: Option<f64>,
    /// Draw the figures into OUT/plots/ after the run (as `coordinator plot OUT`).
    #[arg(long)]
    pub plot: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
    /// Seed of the uniform initial states instead of the topology's `seed` (same as
    /// `--set simulation.seed=N`).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Override one topology key, by the dotted path of error messages, with a TOML value:
    /// `--set simulation.h=0.005`, `--set node[2].plant.nu=2.0`,
    /// `--set node_defaults.controller.gamma=0.5`. Repeatable; applied in order, after --seed.
    #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
    pub set: Vec<String>,
}

/// `--seed`, then every `--set`, as overrides of the topology text.
fn overrides(args: &RunArgs) -> Result<Vec<crate::overrides::Set>, String> {
    let mut sets: Vec<crate::overrides::Set> = args
        .seed
        .map(crate::overrides::Set::seed)
        .into_iter()
        .collect();
    for s in &args.set {
        sets.push(crate::overrides::Set::parse(s)?);
    }
    Ok(sets)
}

/// `--stage-timeout`: a number of seconds in the accepted range (else clap's exit 2).
pub fn parse_stage_timeout(text: &str) -> Result<f64, String> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("expected a number of seconds, found {text:?}"))?;
    cosync_runtime::protocol::stage_timeout(v)
        .map(|_| v)
        .map_err(|e| e.to_string())
}

/// Exit codes.
pub const EXIT_FAILED: u8 = 1;
pub const EXIT_BAD_INPUT: u8 = 2;
pub const EXIT_INTERRUPTED: u8 = 130;

/// Ctrl-C, SIGTERM and SIGHUP: the first stops the run at the next step boundary, a second
/// one at once.
fn install_interrupt_handler() {
    if let Err(e) = ctrlc::set_handler(drive::interrupt) {
        tracing::warn!("cannot install the interrupt handler: {e}");
    }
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
}

impl Flushing<'_> {
    fn flush(&mut self, now: Instant) -> Result<(), String> {
        self.last_flush = now;
        self.inner.flush()
    }
}

impl RecordSink for Flushing<'_> {
    fn begin(&mut self, layout: &Layout) -> Result<(), SinkError> {
        self.inner.begin(layout)?;
        Ok(self.flush(Instant::now())?)
    }

    fn record(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), SinkError> {
        self.last_step = Some((step, t));
        self.inner.record(step, t, values)?;
        let now = Instant::now();
        let gap = now - self.last_row;
        self.last_row = now;
        if gap >= FLUSH_GAP || now - self.last_flush >= FLUSH_EVERY {
            self.flush(now)?;
        }
        Ok(())
    }
}

/// How a run ended, for the summary and the exit code.
struct Ending {
    status: &'static str,
    error: Option<String>,
    steps_done: u64,
    participant: Option<String>,
    at: Option<serde_json::Value>,
}

/// Checks that every custom agent's command is found and is executable (exit code 2 if not):
/// the message names the field (`node[1].plant.command`), where it looked and how to fix it.
fn check_commands(topology: &Topology) -> Result<(), String> {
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

/// The most participants a multi-process run takes. Each one is a process with its own
/// iceoryx2 node, two pipes in the coordinator during the handshake and a barrier slot, and
/// the start-up deadlines grow by 0.05 s per participant: beyond a few thousand processes the
/// machine (process and file-descriptor limits, memory) gives out part-way through start-up,
/// so such a topology is refused up front as bad input (docs/topology.md).
pub const MAX_PARTICIPANTS: usize = 4096;

/// Refuses a network of more than [`MAX_PARTICIPANTS`] participants, pointing at `graph.nodes`
/// (counted from the topology, before any per-participant work).
fn check_participants(topology: &Topology, file: Option<&std::path::Path>) -> Result<(), String> {
    let plants = topology.nodes.len();
    let exosystems = topology
        .nodes
        .iter()
        .filter(|n| n.exosystem.is_some())
        .count();
    let edges = topology.edges.iter().filter(|e| e.is_element()).count();
    let total = plants + exosystems + edges;
    if total <= MAX_PARTICIPANTS {
        return Ok(());
    }
    let at = crate::load::locate_key(file, &["graph", "nodes"]);
    Err(format!(
        "{at}: graph.nodes: the network has {total} participants ({plants} plants, {exosystems} exosystems, {edges} edge elements), more than a multi-process run supports (expected at most {MAX_PARTICIPANTS} participants; `--in-process` has no such limit)"
    ))
}

/// A feedthrough cycle refused by [`drive::precheck`], located at the `command` of the first
/// custom agent on the cycle that declares `feedthrough = true` (only custom agents can close
/// one: no built-in plant feeds its inputs through).
fn locate_loop(network: &Network, msg: &str) -> String {
    use cosync_core::network::ElementConfig;
    let cycle: Vec<&str> = msg
        .rsplit_once("cycle ")
        .map_or_else(Vec::new, |(_, c)| c.split(" -> ").collect());
    let custom = network.participants.iter().find_map(|p| match &p.element {
        ElementConfig::Custom(c) if c.feedthrough && cycle.contains(&p.name.as_str()) => {
            Some((p.name.as_str(), &c.location))
        }
        _ => None,
    });
    match custom {
        Some((name, location)) => format!(
            "{location}: feedthrough: {msg} ({name} is this custom agent, declared with `feedthrough = true`; expected feedthrough declarations without a cycle: declare `feedthrough = false` where an agent's outputs depend on its state only)"
        ),
        None => msg.to_string(),
    }
}

pub fn main(args: RunArgs) -> u8 {
    let topology = match overrides(&args).and_then(|sets| {
        crate::overrides::load(args.topology.as_deref(), &sets, args.max_topology_bytes)
    }) {
        Ok(t) => t,
        Err(msg) => {
            eprintln!("error: {msg}");
            return EXIT_BAD_INPUT;
        }
    };
    if let Err(msg) = check_commands(&topology) {
        eprintln!("error: {msg}");
        return EXIT_BAD_INPUT;
    }
    if !args.in_process
        && let Err(msg) = check_participants(&topology, args.topology.as_deref())
    {
        eprintln!("error: {msg}");
        return EXIT_BAD_INPUT;
    }
    // The findings of `coordinator check`, as warnings: a run is allowed, but the user should
    // know which hypothesis of the covering result fails.
    if !args.quiet {
        for w in crate::check::run_warnings(&cosync_core::theory::analyze(&topology)) {
            eprintln!("warning: {w}");
        }
    }
    let sim = &topology.simulation;
    let params = RunParams {
        h: sim.h,
        steps: args.steps.unwrap_or(sim.steps),
        record_every: args.record_every.unwrap_or(sim.record_every).max(1),
    };
    let out = args.out.clone().unwrap_or_else(|| {
        sim.output_dir.as_ref().map_or_else(
            || PathBuf::from("results").join(&topology.name),
            PathBuf::from,
        )
    });
    if let Err(msg) = check_out(&out, &args, &topology) {
        eprintln!("error: {msg}");
        return EXIT_BAD_INPUT;
    }
    let network = Network::build(&topology);
    let mode = if args.in_process {
        "in-process"
    } else {
        "multi-process"
    };
    if !args.in_process
        && let Err(DriveError::Refused(msg)) = drive::precheck(&network)
    {
        eprintln!("error: {}", locate_loop(&network, &msg));
        return EXIT_BAD_INPUT;
    }
    let progress = !args.quiet && std::io::stderr().is_terminal() && params.steps >= 2000;
    // In-process with custom plants: their executable runs the network (in_process_custom.rs).
    let custom_run = if args.in_process {
        let lookup = crate::find::Lookup::from_env();
        match crate::in_process_custom::start(&network, params, &lookup) {
            Ok(server) => server,
            Err(msg) => {
                eprintln!("error: {msg}");
                return EXIT_BAD_INPUT;
            }
        }
    } else {
        None
    };

    install_interrupt_handler();
    let started_at = std::time::SystemTime::now();
    let mut summary = json!({
        "topology": topology.name,
        "mode": mode,
        "status": "running",
        "pid": std::process::id(),
        "started": utc_iso(started_at),
        "h": params.h,
        "steps": params.steps,
        "t_end": params.steps as f64 * params.h,
        "record_every": params.record_every,
        "seed": sim.seed,
        "lambda2": network.lambda2,
        "participants": network.participants.len(),
    });
    let (mut dir, reserve) = match prepare(&out, &summary, network.participants.len(), args.quiet) {
        Ok(d) => d,
        Err(msg) => {
            eprintln!("error: {msg}");
            return EXIT_BAD_INPUT;
        }
    };
    let started = Instant::now();
    let mut trajectory =
        Trajectory::new(&out, crate::metrics::spec(&topology, &network)).with_step(params.h);
    let mut outcome: Option<drive::Outcome> = None;
    let mut failure: Option<drive::Failure> = None;
    let mut sink = Flushing {
        inner: &mut trajectory,
        last_flush: Instant::now(),
        last_row: Instant::now(),
        last_step: None,
    };
    let ending = if args.in_process {
        let result = match custom_run {
            Some(server) => server.run(&mut sink, &INTERRUPTED),
            None => reference::run(&network.participants, params, &mut sink, &INTERRUPTED),
        };
        match result {
            Ok(k) => Ending {
                status: "completed",
                error: None,
                steps_done: k,
                participant: None,
                at: None,
            },
            Err(e @ (RunError::CustomAgent { .. } | RunError::Loop(_))) => {
                // Found before anything ran.
                eprintln!("error: {e}");
                drop(trajectory);
                drop(reserve);
                dir.abandon();
                return EXIT_BAD_INPUT;
            }
            Err(RunError::Interrupted { step }) => Ending {
                status: "interrupted",
                error: None,
                steps_done: step,
                participant: None,
                at: None,
            },
            Err(
                ref e @ RunError::NonFinite {
                    ref participant,
                    step,
                    stage,
                    t,
                    ..
                },
            ) => Ending {
                status: "failed",
                error: Some(e.to_string()),
                steps_done: step,
                participant: Some(participant.clone()),
                at: Some(json!({ "step": step, "stage": stage, "t": t })),
            },
            Err(e @ (RunError::Sink(_) | RunError::Process(_))) => {
                // Writing the record of step k failed (or the process computing the run
                // stopped after it): k steps were integrated.
                let (k, t) = sink.last_step.unwrap_or((0, 0.0));
                Ending {
                    status: "failed",
                    error: Some(e.to_string()),
                    steps_done: k,
                    participant: None,
                    at: Some(json!({ "step": k, "t": t })),
                }
            }
        }
    } else {
        let opts = drive::Options {
            agents: crate::find::Lookup::from_env(),
            log_dir: out.join("logs"),
            // Both sources are range-checked (the option by clap, the file by validation),
            // so this conversion cannot panic; the fallback is the default, never reached.
            stage_timeout: cosync_runtime::protocol::stage_timeout(
                args.stage_timeout.unwrap_or(sim.stage_timeout_s),
            )
            .unwrap_or(Duration::from_secs(10)),
            progress,
            timing: false,
            rss_every: None,
            quiet: args.quiet,
        };
        match drive::run(&network, params, &opts, &mut sink) {
            Ok(o) => {
                let e = Ending {
                    status: if o.interrupted {
                        "interrupted"
                    } else {
                        "completed"
                    },
                    error: None,
                    steps_done: o.steps_done,
                    participant: None,
                    at: None,
                };
                outcome = Some(o);
                e
            }
            Err(DriveError::Refused(msg)) => {
                eprintln!("error: {msg}");
                drop(trajectory);
                drop(reserve);
                dir.abandon();
                return EXIT_BAD_INPUT;
            }
            Err(DriveError::Interrupted(f)) => {
                let e = Ending {
                    status: "interrupted",
                    error: None,
                    steps_done: f.steps_done,
                    participant: None,
                    at: f.at.map(at_json),
                };
                failure = Some(*f);
                e
            }
            Err(DriveError::Failed(f)) => {
                let e = Ending {
                    status: "failed",
                    error: Some(f.message.clone()),
                    steps_done: f.steps_done,
                    participant: f.participant.clone(),
                    at: f.at.map(at_json),
                };
                failure = Some(*f);
                e
            }
        }
    };
    let wall_s = started.elapsed().as_secs_f64();
    // The rows go to the disk before the summary says how many there are.
    let mut ending = ending;
    if let Err(e) = trajectory.sync()
        && ending.error.is_none()
    {
        // Only a write that failed after the run ended is news here: one during the run
        // already stopped it with this message.
        ending = Ending {
            status: "failed",
            error: Some(e),
            participant: None,
            at: None,
            ..ending
        };
    }
    if let Some(e) = trajectory.write_error().map(str::to_string)
        && ending.status != "failed"
    {
        ending.status = "failed";
        ending.error = Some(e);
    }
    let last_t = trajectory.last_t_on_disk();
    let status = ending.status;
    let t_done = ending.steps_done as f64 * params.h;
    // Checkpoints past the time the run reached are not results.
    let horizon = if status == "completed" {
        sim.t_end
    } else {
        t_done
    };
    let metrics = trajectory.metrics.as_ref().map(|m| m.summary(horizon));
    let rows = trajectory.rows_on_disk();
    let obj = summary.as_object_mut().expect("object");
    obj.insert("status".into(), json!(status));
    // Records the run produced, and those that are in trajectory.csv (fewer only when
    // writing it failed).
    obj.insert("records".into(), json!(trajectory.rows));
    obj.insert("records_on_disk".into(), json!(rows));
    obj.insert("wall_s".into(), json!(wall_s));
    if let Some(serde_json::Value::Object(m)) = metrics {
        obj.extend(m);
    }
    if let Some(o) = &outcome {
        obj.insert("processes".into(), json!(o.participants));
        obj.insert("pids".into(), json!(o.pids));
        obj.insert("setup_s".into(), json!(o.setup_s));
        obj.insert("rounds_per_stage".into(), json!(o.rounds_per_stage));
    }
    if let Some(f) = &failure {
        obj.insert("processes".into(), json!(f.pids.len()));
        obj.insert("pids".into(), json!(f.pids));
        if let Some(s) = f.setup_s {
            obj.insert("setup_s".into(), json!(s));
        }
    }
    let removed = outcome
        .as_ref()
        .map(|o| &o.removed_dead_runs)
        .or(failure.as_ref().map(|f| &f.removed_dead_runs));
    if let Some(r) = removed.filter(|r| !r.is_empty()) {
        obj.insert("removed_dead_runs".into(), json!(r));
    }
    if let Some(e) = &ending.error {
        obj.insert("error".into(), json!(e));
    }
    if let Some(p) = &ending.participant {
        obj.insert("failed_participant".into(), json!(p));
    }
    // A stop at a step boundary (the usual interrupt) is where the steps ended.
    let at = ending.at.clone().or_else(|| {
        (status == "interrupted")
            .then(|| json!({ "step": ending.steps_done, "t": ending.steps_done as f64 * params.h }))
    });
    if let Some(at) = at {
        let key = if status == "failed" {
            "failed_at"
        } else {
            "interrupted_at"
        };
        obj.insert(key.into(), at);
    }
    // What `plot` needs to know per node and edge (custom plants, internal models' R_i, H_g).
    obj.extend(crate::plot::summary_entries(&network));
    obj.insert("steps_completed".into(), json!(ending.steps_done));
    obj.insert("t_completed".into(), json!(t_done));
    if let Err(e) = reserve.write(&out, &summary) {
        eprintln!(
            "error: cannot write {}: {e} (it still says \"running\")",
            out.join("summary.json").display()
        );
    }
    drop(trajectory);
    if args.plot && rows > 0 {
        match crate::plot::plot_dir(&out, &crate::plot::Options::default()) {
            Ok(report) if !args.quiet => report.print(),
            Ok(_) => {}
            Err(e) => eprintln!("error: plotting {}: {e}", out.display()),
        }
    }
    dir.unlock();
    let kept = if rows == 0 {
        format!(
            "no record was completed; the summary is in {}",
            out.display()
        )
    } else {
        format!(
            "{rows} records up to t = {} are in {}",
            cosync_core::record::human_time(last_t.unwrap_or(0.0)),
            out.display()
        )
    };
    match status {
        "completed" => {
            if !args.quiet {
                let sync = summary
                    .get("sync_error_final")
                    .and_then(|v| v.as_f64())
                    .unwrap_or(f64::NAN);
                println!(
                    "{} ({mode}): {} steps, h = {}, λ2 = {:.6}, final sync error {:.3e}, {:.2} s; results in {}",
                    topology.name,
                    params.steps,
                    params.h,
                    network.lambda2,
                    sync,
                    wall_s,
                    out.display()
                );
            }
            0
        }
        "interrupted" => {
            if let Some(f) = &failure {
                eprintln!("{}", f.message);
            }
            eprintln!(
                "interrupted after {} of {} steps (t = {}): {kept}",
                ending.steps_done,
                params.steps,
                cosync_core::record::human_time(t_done)
            );
            EXIT_INTERRUPTED
        }
        _ => {
            eprintln!("error: {}", ending.error.unwrap_or_default());
            eprintln!(
                "the run failed after {} of {} steps (t = {}): {kept}",
                ending.steps_done,
                params.steps,
                cosync_core::record::human_time(t_done)
            );
            EXIT_FAILED
        }
    }
}

/// Where a failure happened, for the summary.
fn at_json(at: drive::At) -> serde_json::Value {
    match at {
        drive::At::Round {
            step,
            stage,
            round,
            t,
        } => json!({ "step": step, "stage": stage, "round": round, "t": t }),
        drive::At::Start => json!({ "phase": "start" }),
        drive::At::Setup => json!({ "phase": "setup" }),
        drive::At::Prime => json!({ "phase": "prime", "step": 0, "t": 0.0 }),
    }
}

/// Refuses an output directory that cannot be one (exit code 2), naming where it came from:
/// `--out`, the topology's `simulation.output_dir` (file:line:column) or the default
/// `results/<name>`. The topology's own spelling was checked when it was parsed.
fn check_out(out: &std::path::Path, args: &RunArgs, topology: &Topology) -> Result<(), String> {
    if args.out.is_some() {
        if let Some(why) = cosync_core::topology::output_dir_problem(out) {
            return Err(format!("--out {:?}: {why}", out.to_string_lossy()));
        }
        if let Some(why) = results_dir::check_existing(out) {
            return Err(format!("--out: {why}"));
        }
        return Ok(());
    }
    let Some(why) = results_dir::check_existing(out) else {
        return Ok(());
    };
    if topology.simulation.output_dir.is_some() {
        let place =
            crate::load::locate_key(args.topology.as_deref(), &["simulation", "output_dir"]);
        Err(format!(
            "{place}: simulation.output_dir: {why}; or give the run another directory with --out"
        ))
    } else {
        Err(format!(
            "{why} (the default output directory of topology `{}`); give the run another directory with --out",
            topology.name
        ))
    }
}

/// Takes the output directory for this run: locks it (refused when another run holds it),
/// moves an earlier run's results aside (saying so, unless `quiet`), writes `summary.json`
/// with `"status": "running"` and reserves the room for the final summary.
fn prepare(
    out: &std::path::Path,
    running: &serde_json::Value,
    participants: usize,
    quiet: bool,
) -> Result<(ResultsDir, SummaryReserve), String> {
    let mut dir = ResultsDir::lock(out)?;
    let moved = match dir.move_aside() {
        Ok(m) => m,
        Err(e) => {
            dir.abandon();
            return Err(format!("moving the previous run's results aside: {e}"));
        }
    };
    if !moved.is_empty() && !quiet {
        eprintln!(
            "note: moved the previous run's results ({}) to {}",
            moved.join(", "),
            out.join(results_dir::PREVIOUS).display()
        );
    }
    if let Err(e) = write_summary(out, running) {
        let msg = format!("cannot write {}: {e}", out.join("summary.json").display());
        dir.abandon();
        return Err(msg);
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

    #[test]
    fn utc_iso_dates() {
        let at = |s: u64| utc_iso(std::time::UNIX_EPOCH + Duration::from_secs(s));
        assert_eq!(at(0), "1970-01-01T00:00:00.000Z");
        assert_eq!(at(951_782_400), "2000-02-29T00:00:00.000Z");
        assert_eq!(at(1_781_530_177), "2026-06-15T13:29:37.000Z");
    }
}
