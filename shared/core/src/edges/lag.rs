//! `dynamics = { model = "lag", eta0, adaptive }`: the first-order lag `η̇ = -η + ϱ`,
//! `v = η + ϱ` (paper §V), input strictly passive with `Ψ = ½ η²` (Prop. 1).

use super::passive::passive_family;
use crate::models::DynamicEdge;

pub struct Lag;

passive_family!(Lag, "lag", |eta: f64, varrho: f64| -eta + varrho);
