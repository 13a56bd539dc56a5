//! `coordinator run`: load, validate, run (multi-process by default, `--in-process` for the
//! reference), write `trajectory.csv` and `summary.json`, and say what happened.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use cosync::network::Network;
use cosync::record::{Layout, RecordSink};
use cosync::reference::{self, RunError, RunParams};
use cosync::topology::Topology;
use serde_json::json;

use crate::drive::{self, DriveError, INTERRUPTED};
use crate::output::{Trajectory, write_summary};

#[derive(clap::Args, Debug)]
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
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=cosync::topology::MAX_STEPS))]
    pub steps: Option<u64>,
    /// Record every this many steps instead of the topology's `record_every` (>= 1).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub record_every: Option<u64>,
    /// Refuse topology files larger than this many bytes [default: 16 MiB, or
    /// COSYNC_MAX_TOPOLOGY_BYTES].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_topology_bytes: Option<u64>,
    /// Seconds to wait for one stage round before declaring a participant hung.
    #[arg(long)]
    pub stage_timeout: Option<f64>,
    /// Draw the figures into OUT/plots/ after the run (as `coordinator plot OUT`).
    #[arg(long)]
    pub plot: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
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
    /// Time of the last row.
    last_t: Option<f64>,
}

impl Flushing<'_> {
    fn flush(&mut self, now: Instant) -> Result<(), String> {
        self.last_flush = now;
        self.inner
            .flush()
            .map_err(|e| format!("{}: {e}", self.inner.path().display()))
    }
}

impl RecordSink for Flushing<'_> {
    fn begin(&mut self, layout: &Layout) -> Result<(), String> {
        self.inner.begin(layout)?;
        self.flush(Instant::now())
    }

    fn record(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), String> {
        self.inner.record(step, t, values)?;
        self.last_t = Some(t);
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

/// Checks that every custom agent's command exists and is executable (exit code 2 if not).
fn check_commands(topology: &Topology) -> Result<(), String> {
    use cosync::topology::{EdgeSpec, PlantKind};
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
        let path = PathBuf::from(&c.command);
        let found = if c.command.contains('/') {
            Some(path.clone())
        } else {
            std::env::var_os("PATH").and_then(|paths| {
                std::env::split_paths(&paths)
                    .map(|d| d.join(&c.command))
                    .find(|p| p.is_file())
            })
        };
        let ok = found.as_ref().is_some_and(|p| {
            use std::os::unix::fs::PermissionsExt;
            std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        });
        if !ok {
            let why = match found {
                Some(p) if p.exists() => format!("{} is not an executable file", p.display()),
                _ => format!("{} does not exist", c.command),
            };
            return Err(format!(
                "{}: command: {why} (expected the path of an executable, relative to the topology file, or a program on PATH)",
                c.location
            ));
        }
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
    let (name, text) = match file {
        Some(p) => (
            p.display().to_string(),
            // Non-blocking and regular files only, as the first read.
            crate::load::read_text(p, u64::MAX).unwrap_or_default(),
        ),
        None => (
            crate::load::DEFAULT_NAME.to_string(),
            crate::load::DEFAULT_TOPOLOGY.to_string(),
        ),
    };
    let offset = toml::de::DeTable::parse(&text)
        .ok()
        .and_then(|root| {
            let graph = root.get_ref().get("graph")?;
            let nodes = graph.get_ref().as_table()?.get("nodes")?;
            Some(nodes.span().start)
        })
        .unwrap_or(0)
        .min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before[before.rfind('\n').map_or(0, |k| k + 1)..]
        .chars()
        .count()
        + 1;
    Err(format!(
        "{name}:{line}:{column}: graph.nodes: the network has {total} participants ({plants} plants, {exosystems} exosystems, {edges} edge elements), more than a multi-process run supports (expected at most {MAX_PARTICIPANTS} participants; `--in-process` has no such limit)"
    ))
}

/// A feedthrough cycle refused by [`drive::precheck`], located at the `command` of the first
/// custom agent on the cycle that declares `feedthrough = true` (only custom agents can close
/// one: no built-in plant feeds its inputs through).
fn locate_loop(network: &Network, msg: &str) -> String {
    use cosync::network::ElementConfig;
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
    let topology =
        match crate::load::load_limited(args.topology.as_deref(), args.max_topology_bytes) {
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
        for w in cosync::theory::analyze(&topology).run_warnings() {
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

    let started = Instant::now();
    install_interrupt_handler();
    let mut trajectory = Trajectory::new(&out, crate::metrics::spec(&topology, &network));
    let mut outcome: Option<drive::Outcome> = None;
    let mut failure: Option<drive::Failure> = None;
    let mut sink = Flushing {
        inner: &mut trajectory,
        last_flush: Instant::now(),
        last_row: Instant::now(),
        last_t: None,
    };
    let ending = if args.in_process {
        match reference::run(&network.participants, params, &mut sink, &INTERRUPTED) {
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
            Err(e @ RunError::Sink(_)) => Ending {
                status: "failed",
                error: Some(e.to_string()),
                steps_done: 0,
                participant: None,
                at: None,
            },
        }
    } else {
        let opts = drive::Options {
            bin_dir: crate::bin_dir(),
            log_dir: out.join("logs"),
            stage_timeout: Duration::from_secs_f64(
                args.stage_timeout.unwrap_or(sim.stage_timeout_s),
            ),
            progress,
            timing: false,
            rss_every: None,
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
    let last_t = sink.last_t;
    let wall_s = started.elapsed().as_secs_f64();
    if let Err(e) = trajectory.flush() {
        eprintln!("error: writing {}: {e}", trajectory.path().display());
    }
    let status = ending.status;
    let t_done = ending.steps_done as f64 * params.h;
    // Checkpoints past the time the run reached are not results.
    let horizon = if status == "completed" {
        sim.t_end
    } else {
        t_done
    };
    let metrics = trajectory.metrics.as_ref().map(|m| m.summary(horizon));
    let rows = trajectory.rows;
    let mut summary = json!({
        "topology": topology.name,
        "mode": mode,
        "status": status,
        "h": params.h,
        "steps": params.steps,
        "t_end": params.steps as f64 * params.h,
        "record_every": params.record_every,
        "records": rows,
        "seed": sim.seed,
        "lambda2": network.lambda2,
        "participants": network.participants.len(),
        "wall_s": wall_s,
    });
    let obj = summary.as_object_mut().expect("object");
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
    if let Some(at) = &ending.at {
        let key = if status == "failed" {
            "failed_at"
        } else {
            "interrupted_at"
        };
        obj.insert(key.into(), at.clone());
    }
    obj.insert("steps_completed".into(), json!(ending.steps_done));
    obj.insert("t_completed".into(), json!(t_done));
    if let Err(e) = write_summary(&out, &summary) {
        eprintln!("error: writing {}: {e}", out.join("summary.json").display());
    }
    if args.plot && rows > 0 {
        match crate::plot::plot_dir(&out) {
            Ok(files) if !args.quiet => println!(
                "{} figure files in {}",
                files.len(),
                out.join("plots").display()
            ),
            Ok(_) => {}
            Err(e) => eprintln!("error: plotting {}: {e:#}", out.display()),
        }
    }
    let kept = if rows == 0 {
        format!(
            "no record was completed; the summary is in {}",
            out.display()
        )
    } else {
        format!(
            "{rows} records up to t = {} are in {}",
            last_t.unwrap_or(0.0),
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
                "interrupted after {} of {} steps (t = {t_done}): {kept}",
                ending.steps_done, params.steps
            );
            EXIT_INTERRUPTED
        }
        _ => {
            eprintln!("error: {}", ending.error.unwrap_or_default());
            eprintln!(
                "the run failed after {} of {} steps (t = {t_done}): {kept}",
                ending.steps_done, params.steps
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
