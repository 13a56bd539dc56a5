//! `coordinator bench`: generated (or given) topologies run multi-process, in-process and
//! against the bare barrier floor ([`floor`]), measured by a probe of the step loop
//! ([`probe`]); with `--cross-host`, the Zenoh path between two hosts ([`bench_hosts`]).

pub mod bench;
#[cfg(feature = "multi-host")]
pub mod bench_hosts;
pub mod floor;
pub mod probe;

/// `coordinator bench`: on this machine, or with `--cross-host` across a loopback host.
pub fn main(args: bench::BenchOptions) -> Result<error::Outcome, bench::BenchError> {
    if args.cross_host && !args.stress {
        println!("{}", bench::machine());
        #[cfg(feature = "multi-host")]
        return bench_hosts::main(&args);
        #[cfg(not(feature = "multi-host"))]
        return Err(bench::BenchError::NoMultiHost);
    }
    bench::main(args)
}

// The run orchestration's and the results' modules these build on.
use cosync_results::output;
use cosync_runner::{drive, error, find, load, procfs, rundir, spawn};
#[cfg(feature = "multi-host")]
use {cosync_multihost::remote, cosync_runner::placement};
