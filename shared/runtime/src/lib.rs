//! # cosync-runtime
//!
//! The multi-process runtime on top of [`cosync_core`]: the participant protocol's messages
//! ([`protocol`]) and their JSON form ([`wire`], the only place that knows it), the two planes
//! as traits ([`plane`]), the control plane (a futex barrier in a shared-memory file,
//! [`barrier`]), the data plane (iceoryx2 publish–subscribe, [`transport`], the only module that
//! knows iceoryx2) and the one stage loop every participant executable runs ([`agent`]).

#![deny(unsafe_code)]

/// A hash of the core's and this crate's sources and versions (shared/runtime/build.rs): the
/// built-in agent executables print it for `--build-id`, and the coordinator uses a separate
/// agent only when its id equals its own (runner/src/find.rs).
pub const BUILD_ID: &str = env!("COSYNC_BUILD_ID");

// Test-only fault injection (the `fault-injection` feature).
mod fault;

pub mod agent;
// The one module that maps shared memory and calls futex (SAFETY notes inside).
#[allow(unsafe_code)]
pub mod barrier;
pub mod in_process;
pub mod plane;
pub mod protocol;
pub mod transport;
pub mod wire;
