//! `coordinator run`: load, validate, run (multi-process by default, `--in-process` for the
//! reference), write `trajectory.csv` and `summary.json`, and say what happened.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use cosync::network::Network;
use cosync::reference::{self, RunParams};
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
    /// Run this many steps instead of t_end / h.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Record every this many steps instead of the topology's `record_every`.
    #[arg(long)]
    pub record_every: Option<u64>,
    /// Seconds to wait for one stage round before declaring a participant hung.
    #[arg(long)]
    pub stage_timeout: Option<f64>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Exit codes.
pub const EXIT_FAILED: u8 = 1;
pub const EXIT_BAD_INPUT: u8 = 2;
pub const EXIT_INTERRUPTED: u8 = 130;

fn install_interrupt_handler(nudge: impl Fn() + Send + 'static) {
    let _ = ctrlc::set_handler(move || {
        INTERRUPTED.store(true, Ordering::SeqCst);
        nudge();
    });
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

pub fn main(args: RunArgs) -> u8 {
    let topology = match crate::load::load(args.topology.as_deref()) {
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
        eprintln!("error: {msg}");
        return EXIT_BAD_INPUT;
    }
    let progress = !args.quiet && std::io::stderr().is_terminal() && params.steps >= 2000;

    let started = Instant::now();
    install_interrupt_handler(|| {});
    let mut trajectory = Trajectory::new(&out, topology.graph.n);
    let result: Result<(u64, Option<drive::Outcome>), String> = if args.in_process {
        reference::run(&network.participants, params, &mut trajectory, &INTERRUPTED)
            .map(|k| (k, None))
            .map_err(|e| e.to_string())
    } else {
        let opts = drive::Options {
            bin_dir: crate::bin_dir(),
            log_dir: out.join("logs"),
            stage_timeout: Duration::from_secs_f64(
                args.stage_timeout.unwrap_or(sim.stage_timeout_s),
            ),
            progress,
        };
        match drive::run(&network, params, &opts, &mut trajectory) {
            Ok(o) => {
                for line in &o.removed_dead_runs {
                    eprintln!("note: {line}");
                }
                Ok((o.steps_done, Some(o)))
            }
            Err(DriveError::Refused(msg)) => {
                eprintln!("error: {msg}");
                return EXIT_BAD_INPUT;
            }
            Err(DriveError::Failed { message, .. }) => Err(message),
        }
    };
    let wall_s = started.elapsed().as_secs_f64();
    let _ = trajectory.flush();
    let interrupted = INTERRUPTED.load(Ordering::SeqCst);
    let (status, error, outcome) = match &result {
        Ok((_, o)) if interrupted || o.as_ref().is_some_and(|o| o.interrupted) => {
            ("interrupted", None, o.as_ref())
        }
        Ok((_, o)) => ("completed", None, o.as_ref()),
        Err(msg) if interrupted && msg.contains("stopped by request") => {
            ("interrupted", None, None)
        }
        Err(msg) => ("failed", Some(msg.clone()), None),
    };
    let metrics = trajectory.metrics.as_ref().map(|m| m.summary(sim.t_end));
    let rows = trajectory.rows;
    let steps_done = match &result {
        Ok((k, _)) => *k,
        Err(_) => 0,
    };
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
    if let Some(o) = outcome {
        obj.insert("processes".into(), json!(o.participants));
        obj.insert("pids".into(), json!(o.pids));
        obj.insert("setup_s".into(), json!(o.setup_s));
        obj.insert("rounds_per_stage".into(), json!(o.rounds_per_stage));
    }
    if let Some(e) = &error {
        obj.insert("error".into(), json!(e));
    }
    obj.insert("steps_completed".into(), json!(steps_done));
    if let Err(e) = write_summary(&out, &summary) {
        eprintln!("error: writing {}: {e}", out.join("summary.json").display());
    }
    match (status, error) {
        ("completed", _) => {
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
        ("interrupted", _) => {
            eprintln!(
                "interrupted: results up to the last completed record are in {}",
                out.display()
            );
            EXIT_INTERRUPTED
        }
        (_, error) => {
            eprintln!("error: {}", error.unwrap_or_default());
            eprintln!("results up to the failure are in {}", out.display());
            EXIT_FAILED
        }
    }
}
