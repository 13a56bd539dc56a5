//! `coordinator check-agent`: runs one participant executable against a scripted coordinator
//! and reports whether it follows the participant protocol (docs/protocol.md).

pub mod check_agent;
#[cfg(feature = "fmi")]
pub mod check_fmu;

// The run orchestration's modules the check builds on.
use cosync_runner::{error, find, rundir, spawn};
