//! `coordinator`: validates a topology, runs it (one process per participant, or in-process
//! as the reference), and writes the results.
//!
//! Exit codes: 0 success, 1 the run failed (results so far are kept), 2 bad input
//! (nothing was run), 130 interrupted (Ctrl-C or SIGTERM; results so far are kept).

// The built-in agents' `main`, which `__agent` runs (agents/builtin.rs).
mod bench;
#[path = "../agents/builtin.rs"]
mod builtin;
mod check;
mod check_agent;
#[cfg(feature = "fmi")]
mod check_fmu;
mod data_plane_arg;
mod error;
#[cfg(feature = "multi-host")]
mod host;
mod plot;
mod report;
mod run;
mod sweep;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use cosync_bench::floor;
use cosync_runner::find;

use crate::error::{Error, Outcome};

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
    /// Draw the figures of a finished (or failed) run: reads DIR/trajectory.csv, lyapunov.csv
    /// and summary.json, writes PNG and SVG files into DIR/plots/ and says why any is skipped.
    Plot(plot::PlotArgs),
    /// Write DIR/report.html: one self-contained page with the run's time series (pick
    /// nodes and signals, zoom, events marked), its summary and `check` verdict, or a
    /// sweep's case table (docs/report.md).
    Report(report::ReportArgs),
    /// Run the cartesian product of `--set KEY=V1,V2,…` / `KEY=A..B:N` values and `--seeds`,
    /// one folder per case and DIR/sweep.csv with each case's metrics (docs/experiments.md).
    Sweep(sweep::SweepArgs),
    /// Check a topology against the paper's hypotheses without running it.
    ///
    /// Prints λ2, σ, strong coupling, exosystems, Lur'e conditions, H, and which result
    /// (Theorem 1/2, Prop. 1/2, Cor. 1/2, Remark 1) covers the controllers (docs/check.md).
    /// Exit codes: 0 every hypothesis of the covering result holds; 1 one fails or no result
    /// covers the configuration (the report is still printed); 2 bad input.
    Check(check::CheckArgs),
    /// Run one agent executable against a scripted coordinator and report whether it follows
    /// the participant protocol (docs/protocol.md). Exit codes: 0 pass, 1 fail, 2 bad usage.
    CheckAgent(check_agent::CheckAgentArgs),
    /// Load an FMU, instantiate and initialize it, evaluate one stage and report whether it
    /// runs as a cosync plant (docs/fmi.md). Exit codes: 0 pass, 1 fail, 2 bad FMU.
    #[cfg(feature = "fmi")]
    CheckFmu(check_fmu::CheckFmuArgs),
    /// Benchmark generated (or given) topologies multi-process, in-process and against a
    /// bare barrier floor; or, with --stress, one long checked run.
    Bench(bench::BenchArgs),
    /// Run this machine's part of multi-host runs: listen on a Zenoh endpoint and start the
    /// participants a coordinator holding this host's key places here (docs/multi-host.md).
    /// `--gen-key FILE` writes a new key.
    #[cfg(feature = "multi-host")]
    Host(host::HostArgs),
    /// Internal: the coordinator's relay of a participant on another host (spawned by `run`).
    #[cfg(feature = "multi-host")]
    #[command(name = "__relay", hide = true)]
    Relay(host::RelayArgs),
    /// Internal: one participant of the bare barrier floor (spawned by `bench`).
    #[command(name = "__floor-participant", hide = true)]
    FloorParticipant {
        barrier: String,
        secret: String,
        index: usize,
        stages: u64,
        group: usize,
        groups: usize,
        /// Chain-wake floor: the participant this one wakes.
        next: Option<usize>,
    },
    /// Internal: run as the built-in agent of this kind, as `plant-agent`, `exosystem-agent`
    /// and `edge-agent` do (started by `run` when those executables are not beside the
    /// coordinator; see runner/src/find.rs).
    #[command(name = "__agent", hide = true)]
    Agent {
        kind: AgentArg,
        /// Print the build id and exit (read by `cosync_runtime::agent::main_builtin` itself).
        #[arg(long, hide = true)]
        build_id: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Before anything else, so that an agent started this way is the separate one exactly.
    if let Command::Agent { kind, .. } = cli.command {
        agent_main(kind.into());
    }
    #[cfg(feature = "multi-host")]
    if let Command::Relay(args) = cli.command {
        return ExitCode::from(cosync_multihost::relay::main(&args.into()));
    }
    // `run -q` prints nothing but errors, log warnings included (COSYNC_LOG still overrides).
    let level = match &cli.command {
        Command::Run(args) if args.quiet => "error",
        // Zenoh warns at every start that gossip is off, which is how cosync configures it.
        #[cfg(feature = "multi-host")]
        Command::Host(_) => "warn,zenoh=error,zenoh_transport=error,zenoh_link=error",
        _ => "warn",
    };
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("COSYNC_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level)),
        )
        .with_writer(std::io::stderr)
        .init();
    let result = match cli.command {
        Command::Run(args) => run::main(args),
        Command::Plot(args) => plot::main(&args),
        Command::Report(args) => report::main(&args),
        Command::Sweep(args) => sweep::main(args),
        Command::Check(args) => check::main(args),
        Command::CheckAgent(args) => {
            cosync_conformance::check_agent::main(args.into()).map_err(Error::from)
        }
        #[cfg(feature = "fmi")]
        Command::CheckFmu(args) => {
            cosync_conformance::check_fmu::main(args.into()).map_err(Error::from)
        }
        Command::Bench(args) => cosync_bench::main(args.into()).map_err(Error::from),
        Command::FloorParticipant {
            barrier,
            secret,
            index,
            stages,
            group,
            groups,
            next,
        } => floor::participant(&barrier, &secret, index, stages, group, groups, next)
            .map(|()| Outcome::Success)
            .map_err(Error::from),
        Command::Agent { kind, .. } => agent_main(kind.into()),
        #[cfg(feature = "multi-host")]
        Command::Host(args) => cosync_multihost::host::main(args.into()).map_err(Error::from),
        #[cfg(feature = "multi-host")]
        Command::Relay(_) => unreachable!("handled above"),
    };
    // The one place that prints how a command ended and turns it into the exit code.
    error::report(result)
}

/// The built-in agent kinds, as the hidden subcommand `__agent` names them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum AgentArg {
    Plant,
    Exosystem,
    Edge,
    Block,
}

impl From<AgentArg> for find::AgentKind {
    fn from(kind: AgentArg) -> Self {
        match kind {
            AgentArg::Plant => Self::Plant,
            AgentArg::Exosystem => Self::Exosystem,
            AgentArg::Edge => Self::Edge,
            AgentArg::Block => Self::Block,
        }
    }
}

/// `coordinator __agent KIND`: what `plant-agent` and the others do, under their name, so
/// that `ps`, `pgrep plant-agent` and `/proc/<pid>/comm` show the same either way.
fn agent_main(kind: find::AgentKind) -> ! {
    let name = std::ffi::CString::new(kind.program()).expect("no NUL in a program name");
    let _ = rustix::thread::set_name(&name);
    let code = crate::builtin::run(kind.participant());
    std::process::exit(i32::from(code))
}
