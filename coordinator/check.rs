//! `coordinator check FILE`: the report of [`cosync_runner::check`] on stdout; exit 0 when
//! every hypothesis of the covering result holds, 1 when one fails (docs/check.md).

use std::path::PathBuf;

use cosync_runner::Scenario;
use cosync_runner::placement::HostOverride;

use crate::error::{Error, Outcome};

#[derive(clap::Args, Debug)]
pub struct CheckArgs {
    /// Topology file (TOML).
    pub topology: PathBuf,
    /// Refuse topology files larger than this many bytes [default: 16 MiB, or
    /// COSYNC_MAX_TOPOLOGY_BYTES].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_topology_bytes: Option<u64>,
    /// The address of a `[hosts]` entry, over the topology's (as `run --host`).
    #[arg(long = "host", value_name = "NAME=ENDPOINT")]
    pub hosts: Vec<HostOverride>,
}

/// The report, as [`Outcome::Report`] when every hypothesis holds (exit 0), as
/// `HypothesisFails` when one fails (exit 1, the report still on stdout); a topology that
/// cannot be loaded is bad input (exit 2). `error::report` prints it.
pub fn main(args: CheckArgs) -> Result<Outcome, Error> {
    let scenario = Scenario::read(Some(&args.topology), args.max_topology_bytes, Vec::new())?;
    let report = cosync_runner::check(&scenario, &args.hosts)?;
    if report.all_hold {
        Ok(Outcome::Report(report.text))
    } else {
        Err(cosync_runner::Error::HypothesisFails {
            report: report.text,
        }
        .into())
    }
}
