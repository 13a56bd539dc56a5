//! # cosync
//!
//! The SDK for your own cosync participants: implement [`sdk::PlantModel`] or
//! [`sdk::EdgeModel`] and call [`sdk::run_plant`] or [`sdk::run_edge`] from `main`
//! (docs/sdk.md). The integrator and the models are re-exported for use inside a plant;
//! everything else of the runtime stays behind this facade.

#![forbid(unsafe_code)]

pub mod block;
mod in_process;
pub mod sdk;

pub use cosync_core::{method, models};
