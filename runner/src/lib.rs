//! Run orchestration: loads a topology and its overrides, plans a run, spawns and drives its
//! participants (or integrates the network in this process), writes the results through
//! `cosync-results`, and checks and sweeps topologies. The `coordinator` binary is this
//! crate's command line; [`api`] is the same, from code: [`Scenario`], [`run()`],
//! [`check()`], [`sweep::sweep`].

// The errors carry every part of their messages, and a run returns one once.

pub mod api;
pub mod cancel;
pub mod check;
pub mod check_blocks;
#[cfg(feature = "fmi")]
pub mod check_fmu;
#[cfg(feature = "fmi")]
pub mod check_fmu_blocks;
pub mod cpu_placement;
pub mod drive;
pub mod error;
pub mod events;
pub mod find;
pub mod in_process_custom;
pub mod limits;
pub mod load;
pub mod overrides;
pub mod placement;
pub mod procfs;
pub mod progress;
pub mod run;
pub mod rundir;
pub mod spawn;
pub mod sweep;

pub use api::{
    CheckReport, Mode, Observer, Output, Recorded, RunOptions, RunReport, Scenario, Status,
    Summary, check,
};
pub use cancel::Cancel;
pub use error::Error;
pub use run::run;

// The result files' modules, under the names the orchestration has always used for them.
use cosync_plots as plot;
use cosync_results::{checkpoint, metrics, output, results_dir, summary};
