//! `embed-example TOPOLOGY OUT_DIR [KEY.PATH=VALUE …]`: runs a topology from code through
//! [`cosync_runner`] — the same path `coordinator run TOPOLOGY --out OUT_DIR [--set …]` takes
//! — and writes the same files into OUT_DIR (`trajectory.csv`, `summary.json`, …). The
//! overrides are those of `--set`.
//!
//! A multi-process run starts the built-in agents (`plant-agent`, …) found beside this
//! executable or in `COSYNC_BIN_DIR`; where there are none it starts this executable as
//! `embed-example __agent KIND`, which runs the built-in agent's `main` (agents/builtin.rs).

use std::process::ExitCode;

use cosync_runner::{Observer, Output, RunOptions, Scenario, Status};

// The built-in agents' `main`, for `__agent KIND`.
#[path = "../../../agents/builtin.rs"]
mod builtin;

/// Prints the run's warnings and notes on stderr, as `coordinator run` does.
struct Messages;

impl Observer for Messages {
    fn message(&mut self, line: &str) {
        eprintln!("{line}");
    }
}

fn agent(kind: &str) -> ExitCode {
    use cosync_core::network::ParticipantKind;
    let (kind, name) = match kind {
        "plant" => (ParticipantKind::Plant, c"plant-agent"),
        "exosystem" => (ParticipantKind::Exosystem, c"exosystem-agent"),
        "edge" => (ParticipantKind::Edge, c"edge-agent"),
        other => {
            eprintln!("error: no built-in agent {other:?}");
            return ExitCode::from(2);
        }
    };
    let _ = rustix::thread::set_name(name);
    ExitCode::from(builtin::run(kind))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some(cosync_runner::find::AGENT_SUBCOMMAND) {
        return agent(args.get(1).map_or("", String::as_str));
    }
    let [topology, out, sets @ ..] = args.as_slice() else {
        eprintln!("usage: embed-example TOPOLOGY OUT_DIR [KEY.PATH=VALUE …]");
        return ExitCode::from(2);
    };
    let scenario = match Scenario::from_file(topology).and_then(|s| s.with_overrides(sets, None)) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let options = RunOptions {
        output: Output::Dir(out.into()),
        ..RunOptions::default()
    };
    match cosync_runner::run(&scenario, &options, &mut Messages) {
        Ok(report) if report.status() == Status::Completed => {
            let end = report.summary.end.as_ref();
            println!(
                "{}: {} records in {out}",
                report.summary.topology,
                end.map_or(0, |e| e.records_on_disk)
            );
            ExitCode::SUCCESS
        }
        Ok(report) => {
            let why = report.summary.end.and_then(|e| e.error);
            eprintln!(
                "error: the run ended {:?}: {}",
                report.summary.status,
                why.unwrap_or_default()
            );
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
