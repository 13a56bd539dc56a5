//! `coordinator sweep`: the options of [`cosync_runner::sweep::sweep`], and its closing line.

use std::path::PathBuf;

use cosync_runner::sweep::SweepOptions;

use crate::error::{Error, Outcome};

#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Topology file (TOML).
    pub topology: PathBuf,
    /// `KEY.PATH=V1,V2,…` or `KEY.PATH=A..B:N` (N evenly spaced values from A to B), the key as
    /// for `run --set`. Repeatable: the cases are the cartesian product.
    #[arg(long = "set", value_name = "KEY.PATH=VALUES")]
    pub set: Vec<String>,
    /// Seeds `A..B` (inclusive) or `S1,S2,…`: one case per seed of every combination.
    #[arg(long, value_name = "A..B")]
    pub seeds: Option<String>,
    /// Cases run at the same time.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub jobs: u64,
    /// Run every case in-process.
    #[arg(long)]
    pub in_process: bool,
    /// Override the number of steps of every case.
    #[arg(long)]
    pub steps: Option<u64>,
    /// The sweep's folder: one folder per case and sweep.csv.
    #[arg(long)]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

pub fn main(args: SweepArgs) -> Result<Outcome, Error> {
    let coordinator =
        std::env::current_exe().map_err(|error| cosync_runner::sweep::SweepError::Io {
            path: "the coordinator's own path".into(),
            error,
        })?;
    let report = cosync_runner::sweep::sweep(&SweepOptions {
        topology: args.topology,
        set: args.set,
        seeds: args.seeds,
        jobs: args.jobs,
        in_process: args.in_process,
        steps: args.steps,
        out: args.out,
        coordinator,
        progress_bar: !args.quiet,
    })?;
    Ok(Outcome::Report(format!("{report}\n")))
}
