//! # cosync-runtime
//!
//! The multi-process runtime on top of [`cosync_core`]: the participant protocol's messages
//! ([`protocol`]), the two planes as traits ([`plane`]), the control plane (a futex barrier in a
//! shared-memory file, [`barrier`]), the data plane (iceoryx2 publish–subscribe, [`transport`],
//! the only module that knows iceoryx2) and the one stage loop every participant executable
//! runs ([`agent`]).

/// A hash of the core's and this crate's sources and versions (shared/runtime/build.rs): the
/// built-in agent executables print it for `--build-id`, and the coordinator uses a separate
/// agent only when its id equals its own (coordinator/find.rs).
pub const BUILD_ID: &str = env!("COSYNC_BUILD_ID");

pub mod agent;
pub mod barrier;
pub mod plane;
pub mod protocol;
pub mod transport;
