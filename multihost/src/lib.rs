//! Runs across machines: `coordinator host` ([`host`]), the coordinator's relay of the
//! participants on another host ([`relay`]), the messages and keys between them ([`remote`])
//! and the one module that speaks Zenoh ([`zenoh_link`]).

pub mod host;
pub mod relay;
pub mod remote;
pub mod zenoh_link;

// The run orchestration's modules these build on.
use cosync_runner::{error, find, rundir, spawn};
