//! `coordinator report DIR`: the command line of `cosync-report` (docs/report.md).

use std::path::PathBuf;

use cosync_report::{Extras, write};
use cosync_runner::Scenario;
use cosync_runner::error::Outcome;

use crate::error::Error;

/// `coordinator report` arguments.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// Output directory of `coordinator run` (or of `coordinator sweep`: its case table).
    pub dir: PathBuf,
    /// The run's topology file, for the `check` verdict in the report (a run's folder does
    /// not hold its topology; `run --report` has it).
    #[arg(long, value_name = "FILE")]
    pub topology: Option<PathBuf>,
}

/// Writes DIR/report.html and prints its path (no results in DIR or a bad topology: exit 2;
/// a file that cannot be read or written: 1).
pub fn main(args: &ReportArgs) -> Result<Outcome, Error> {
    let verdict = match &args.topology {
        Some(file) => {
            let scenario = Scenario::read(Some(file), None, Vec::new())?;
            Some(cosync_runner::check(&scenario, &[])?.text)
        }
        None => None,
    };
    let path = write(&args.dir, &Extras { verdict })?;
    Ok(Outcome::Report(format!("report: {}\n", path.display())))
}
