//! `coordinator bench`: generated (or given) topologies run multi-process, in-process and
//! against the bare barrier floor ([`floor`]), measured by a probe of the step loop
//! ([`probe`]); with `--cross-host`, the Zenoh path between two hosts ([`bench_hosts`]).

pub mod bench;
#[cfg(feature = "multi-host")]
pub mod bench_hosts;
pub mod floor;
pub mod probe;

// The run orchestration's and the results' modules these build on.
use cosync_results::output;
use cosync_runner::{drive, error, find, load, procfs, rundir, spawn};
#[cfg(feature = "multi-host")]
use {cosync_multihost::remote, cosync_runner::placement};
