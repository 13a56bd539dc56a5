//! Topology files: TOML text → raw serde form → validated [`Topology`]. This module parses
//! text it is given; reading files is the coordinator's job. The format is documented in
//! `docs/topology.md`.

mod blocks;
pub(crate) mod draw;
mod edges;
mod error;
mod events;
mod families;
mod fmu;
mod fmu_block;
mod graph_check;
mod hosts;
mod locate;
mod nodes;
mod plants;
pub(crate) mod raw;
pub mod spec;
mod unknown;
pub(crate) mod validate;

pub use draw::{
    STREAM_EDGE, STREAM_EXOSYSTEM, STREAM_GRAPH_WEIGHT, STREAM_NODE_CONTROLLER, STREAM_PLANT,
    uniform_draws,
};
pub use error::TopologyError;
pub use fmu::{FMU_AGENT, FmuParamsError, FmuPlantParams};
pub use fmu_block::{FmuBlockConfig, FmuBlockConfigError, FmuBlockDecl};
pub use hosts::{LOCAL_HOST, NotAnEndpoint, endpoint_problem};
pub use spec::*;
pub use validate::{MAX_STEPS, parse};
pub use validate::{name_problem, output_dir_problem};
