//! `coordinator`: validates a topology, runs it (one process per participant, or in-process
//! as the reference), and writes the results.
//!
//! Exit codes: 0 success, 1 the run failed (results so far are kept), 2 bad input
//! (nothing was run), 130 interrupted (Ctrl-C or SIGTERM; results so far are kept).

mod drive;
mod load;
mod metrics;
mod output;
mod progress;
mod run;
mod rundir;
mod spawn;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Lock-step co-simulation of networks of dynamical systems over iceoryx2.
#[derive(Parser)]
#[command(name = "coordinator", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a topology (default: the paper's Fig. 2 left scenario) and write
    /// trajectory.csv and summary.json.
    Run(run::RunArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("COSYNC_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let code = match cli.command {
        Command::Run(args) => run::main(args),
    };
    ExitCode::from(code)
}

/// Where the participant executables are: `COSYNC_BIN_DIR`, else beside this executable.
pub fn bin_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("COSYNC_BIN_DIR") {
        return PathBuf::from(dir);
    }
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("."))
}
