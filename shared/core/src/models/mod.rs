//! The paper's dynamical systems as pure functions: no IO, no allocation in the hot paths,
//! no knowledge of processes or transport. Every equation cites the paper
//! (Kim & De Persis), stated in docs/model.md.
//!
//! Output dimension q ≥ 1 (the paper's theory holds for any q): every coupling carries `⊗ I_q`; the paper's examples
//! have q = 1, for which every model computes exactly what it did before q existed.

pub mod dynamic_edge;
pub mod edge_controller;
pub mod edge_equations;
pub mod exosystem;
pub mod node_controller;
pub mod nonlinearity;
pub mod plant;

pub use dynamic_edge::{DynamicEdge, EdgeDynamics};
pub use edge_controller::{ControllerMode, EdgeController};
pub use edge_equations::EdgeEquations;
pub use exosystem::{Exosystem, StackedExosystem};
pub use node_controller::NodeController;
pub use nonlinearity::Nonlinearity;
pub use plant::Plant;
