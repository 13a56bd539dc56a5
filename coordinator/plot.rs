//! `coordinator plot DIR`: the command line of `cosync-plots`.

use std::path::PathBuf;

use cosync_plots::{Options, PlotError, plot_dir};
use cosync_runner::error::Outcome;

use crate::error::Error;

/// `coordinator plot` arguments.
#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// Output directory of `coordinator run`.
    pub dir: PathBuf,
    /// Only lines computed from trajectory.csv columns matching this regular expression
    /// (e.g. 'node[12]\.' or '\.y$'), plus columns.png with the matching columns themselves.
    #[arg(long, value_name = "REGEX")]
    pub columns: Option<String>,
    /// Only records with A ≤ t ≤ B (seconds); either end may be left open: 10: or :20.
    #[arg(long, value_name = "A:B", allow_hyphen_values = true)]
    pub t_range: Option<String>,
    /// Only these nodes' lines, e.g. 1,3-5 (the network's sync error and the edge figures
    /// stay). Without it, a run of more than 6 nodes gets summary panels: the nodes'
    /// spread as bands with the farthest node drawn, and a node × time map of |y_i − ȳ|.
    #[arg(long, value_name = "LIST")]
    pub nodes: Option<String>,
}

/// `coordinator plot DIR [--columns REGEX] [--t-range A:B]`: draws the figures and prints
/// the report (the error: no trajectory.csv or bad options, exit code 2; drawing failed, 1).
pub fn main(args: &PlotArgs) -> Result<Outcome, Error> {
    let dir = &args.dir;
    if !dir.join("trajectory.csv").is_file() && dir.join("sweep.csv").is_file() {
        // A sweep's folder: each metric against each swept parameter.
        let r = cosync_plots::sweep::plot(dir).map_err(PlotError::Failed)?;
        let mut text = format!(
            "{} sweep figures ({} files, PNG and SVG) in {}\n",
            r.files.len() / 2,
            r.files.len(),
            dir.join("plots").display()
        );
        for s in &r.skipped {
            text.push_str(&format!("not drawn: {s}\n"));
        }
        return Ok(Outcome::Report(text));
    }
    if !dir.join("trajectory.csv").is_file() {
        return Err(PlotError::NoRun(dir.clone()).into());
    }
    let options = Options::parse(
        args.columns.as_deref(),
        args.t_range.as_deref(),
        args.nodes.as_deref(),
    )
    .map_err(PlotError::from)?;
    plot_dir(dir, &options)?.print();
    Ok(Outcome::Success)
}
