//! `dynamics = { model = "integrator", eta0, adaptive }`: `η̇ = ϱ`, `v = η + ϱ` (paper §V),
//! input strictly passive with `Ψ = ½ η²` (Prop. 1).

use super::passive::passive_family;
use crate::models::DynamicEdge;

pub struct Integrator;

passive_family!(Integrator, "integrator", |_eta: f64, varrho: f64| varrho);
