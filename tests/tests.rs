//! Integration tests of the `coordinator` binary: multi-process runs against the in-process
//! reference, the paper's long-horizon claims, clean-up of processes and shared memory, and
//! the command line's handling of bad input.
mod adaptive;
mod adaptive_experiments;
mod agents;
mod bad_topologies;
mod bench;
mod blocks;
#[cfg(feature = "fmi")]
mod blocks_fmu;
mod check;
mod check_agent_adaptive;
mod checkpoint;
mod cleanup;
mod cli_errors;
mod cli_options;
mod dense_output;
mod docs;
mod embed;
mod events;
mod families;
mod faults;
mod figures;
mod first_run;
#[cfg(feature = "fmi")]
mod fmu;
#[cfg(feature = "fmi")]
mod fmu_events;
#[cfg(feature = "fmi")]
mod fmu_resume;
#[cfg(feature = "fmi")]
mod fmu_step_events;
mod graphs;
mod hostile;
mod huge;
mod independent;
mod invariants;
mod isolation;
mod loops;
mod methods;
mod mimo;
#[cfg(feature = "multi-host")]
mod multi_host;
mod notebook;
mod numbers;
mod paper;
mod plots;
mod report;
mod results;
mod runs;
mod runtime;
mod soak;
mod sweep;
mod thread_planes;
mod util;
