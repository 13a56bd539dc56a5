//! The files a cosync run leaves behind, as types: `trajectory.csv` and `lyapunov.csv`
//! ([`output`]), `summary.json` ([`summary`]), the numbers computed from the rows while they
//! are written ([`metrics`]), checkpoints ([`checkpoint`]) and the locked output directory
//! that holds them ([`results_dir`]). It knows nothing of how a run is driven: the run
//! orchestration (`cosync-runner`) writes through it, `cosync-plots` reads what it wrote.

pub mod checkpoint;
pub mod metrics;
pub mod output;
pub mod results_dir;
pub mod summary;
