//! # cosync
//!
//! The library every cosync executable is built on: the paper's models ([`models`]), graph
//! math ([`graph`]), RK4 ([`rk4`]), the topology format ([`topology`]), the participant
//! elements and their lock-step schedule ([`element`], [`network`], [`schedule`]), the
//! in-process reference run ([`reference`]), and the multi-process runtime: protocol, transport
//! and the stage loop of every participant executable.

/// A hash of this crate's sources and version (shared/build.rs): the built-in agent
/// executables print it for `--build-id`, and the coordinator uses a separate agent only when
/// its id equals its own (coordinator/find.rs).
pub const BUILD_ID: &str = env!("COSYNC_BUILD_ID");

pub mod agent;
pub mod barrier;
pub mod element;
pub mod graph;
pub mod models;
pub mod network;
pub mod protocol;
pub mod record;
pub mod reference;
pub mod rk4;
pub mod schedule;
pub mod sdk;
pub mod theory;
pub mod topology;
pub mod transport;
