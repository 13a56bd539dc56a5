//! `coordinator run`: the options of a run, as [`cosync_runner::run`] takes them, and what
//! the run says while it goes (warnings and notes on stderr, the figures' report on stdout).

use std::path::PathBuf;

use cosync_runner::{Mode, Observer, Output, RunOptions, Scenario};

use crate::error::{Error, Outcome};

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
    #[arg(long, value_parser = cosync_runner::run::parse_stage_timeout)]
    pub stage_timeout: Option<f64>,
    /// Draw the figures into OUT/plots/ after the run (as `coordinator plot OUT`).
    #[arg(long)]
    pub plot: bool,
    /// With --plot: draw only these nodes' lines, e.g. 1,3-5 (the network's sync error and
    /// the edge figures stay; docs/plots.md).
    #[arg(long, value_name = "LIST", requires = "plot")]
    pub nodes: Option<String>,
    /// Write OUT/report.html after the run: time series to explore, the summary and the
    /// `check` verdict in one self-contained page (as `coordinator report`; docs/report.md).
    #[arg(long)]
    pub report: bool,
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
    /// Write `checkpoint-<step>.bin` into the results folder every N steps (a multiple of
    /// the recording interval; docs/checkpoints.md).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub checkpoint_every: Option<u64>,
    /// Continue the run from a checkpoint (of the same topology, --seed and --set); --steps
    /// is then the continued run's total.
    #[arg(long, value_name = "FILE")]
    pub resume: Option<PathBuf>,
    /// The address of a `[hosts]` entry, over the topology's: `--host b=tcp/10.0.0.2:7447`.
    /// Repeatable (docs/multi-host.md).
    #[arg(long = "host", value_name = "NAME=ENDPOINT")]
    pub hosts: Vec<cosync_runner::placement::HostOverride>,
    /// The plane of the participants' outputs on this machine: `blackboard` (one iceoryx2
    /// blackboard per participant) or `pubsub` (a publish–subscribe service per output).
    /// Runs with another host, or with an agent that cannot use the blackboard, use pubsub;
    /// summary.json says which ran.
    #[arg(long, value_enum, default_value = "blackboard")]
    pub data_plane: crate::data_plane_arg::DataPlaneArg,
}

/// Prints what the run says, as it says it (nothing but errors with `-q`).
struct Stderr {
    quiet: bool,
}

impl Observer for Stderr {
    fn message(&mut self, line: &str) {
        if !self.quiet {
            eprintln!("{line}");
        }
    }

    fn started(&mut self) {
        install_interrupt_handler();
    }
}

/// Ctrl-C, SIGTERM and SIGHUP: the first stops the run at the next step boundary, a second
/// one at once.
fn install_interrupt_handler() {
    if let Err(e) = ctrlc::set_handler(cosync_runner::drive::interrupt) {
        tracing::warn!("cannot install the interrupt handler: {e}");
    }
}

pub fn main(args: RunArgs) -> Result<Outcome, Error> {
    // `--seed`, then every `--set`: parsed before the file is read, as they always were.
    let mut sets: Vec<_> = args
        .seed
        .map(cosync_runner::overrides::Set::seed)
        .into_iter()
        .collect();
    for s in &args.set {
        sets.push(cosync_runner::overrides::Set::parse(s).map_err(cosync_runner::Error::from)?);
    }
    let scenario = Scenario::read(args.topology.as_deref(), args.max_topology_bytes, sets)?;
    let plot_nodes = args
        .nodes
        .as_deref()
        .map(|list| {
            let nodes = list
                .parse::<cosync_plots::NodeSet>()
                .and_then(|n| n.check(scenario.topology().graph.n).map(|()| n))
                .map_err(|source| cosync_plots::OptionError::Nodes {
                    list: list.to_string(),
                    source,
                })?;
            Ok::<_, cosync_plots::PlotError>(nodes)
        })
        .transpose()?;
    // The verdict the report shows is `check`'s on the same scenario and hosts.
    let verdict = if args.report {
        Some(cosync_runner::check(&scenario, &args.hosts)?.text)
    } else {
        None
    };
    let options = RunOptions {
        mode: if args.in_process {
            Mode::InProcess
        } else {
            Mode::MultiProcess
        },
        output: args.out.map_or(Output::Default, Output::Dir),
        steps: args.steps,
        record_every: args.record_every,
        stage_timeout: args.stage_timeout,
        checkpoint_every: args.checkpoint_every,
        resume: args.resume,
        hosts: args.hosts,
        plot: args.plot,
        plot_nodes,
        keep_trajectory: false,
        cancel: None,
        progress_bar: !args.quiet,
        data_plane: args.data_plane.into(),
    };
    let mut report = cosync_runner::run(&scenario, &options, &mut Stderr { quiet: args.quiet })?;
    if !args.quiet {
        for line in &report.plot_report {
            println!("{line}");
        }
    }
    if let (Some(verdict), Some(out)) = (verdict, report.out.clone())
        && report.records_on_disk > 0
    {
        match cosync_report::write(
            &out,
            &cosync_report::Extras {
                verdict: Some(verdict),
            },
        ) {
            Ok(path) if !args.quiet => println!("report: {}", path.display()),
            Ok(_) => {}
            Err(e) => report.late_errors.push(format!("writing the report: {e}")),
        }
    }
    Ok(cosync_runner::run::conclude(report, args.quiet)?)
}
