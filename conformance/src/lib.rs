//! `coordinator check-agent`: runs one participant executable against a scripted coordinator
//! and reports whether it follows the participant protocol (docs/protocol.md).

pub mod check_agent;

// The run orchestration's modules the check builds on.
use cosync_runner::{error, find, run, rundir, spawn};
