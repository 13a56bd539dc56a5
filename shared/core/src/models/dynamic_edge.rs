//! Dynamic (physical) edges of paper §III-C: `η̇_g = ψ_g(η_g, ϱ_g)`, `v_g = φ_g(η_g, ϱ_g)`,
//! with `u_i = -Σ_g b_ig v_g`. The families (paper §V's integrator and first-order lag, both
//! input strictly passive with `Ψ = ½ η²` by Prop. 1, and equation edges) are modules of
//! [`crate::edges`]; this is the one type the elements, the reference and the wire see. With
//! `adaptive`, Cor. 1 / Cor. 2 add `κ̇_g = δ_g ϱ_g²`, `v_2g = κ_g ϱ_g`, and the edge outputs
//! `v_1g + v_2g`.

pub use crate::edges::EdgeDynamics;

/// One dynamic edge: its family's dynamics ([`crate::edges`]) and what every family sees.
/// The paper's passive LTI edges keep `[η (q); κ (if adaptive)]`: for q > 1 the same edge on
/// every output channel, `η_g ∈ ℝ^q`, with one gain `κ̇_g = δ_g ϱ_gᵀ ϱ_g`.
#[derive(Clone, Debug, PartialEq)]
pub struct DynamicEdge {
    pub dynamics: EdgeDynamics,
    /// δ_g of Cor. 1 / Cor. 2, when the adaptive term is on.
    pub adaptive_delta: Option<f64>,
    /// Output dimension q of the network (1 in the paper).
    pub q: usize,
}

impl DynamicEdge {
    pub fn state_dim(&self) -> usize {
        self.dynamics.state_dim(self)
    }

    pub fn state_names(&self) -> Vec<String> {
        self.dynamics.state_names(self)
    }

    /// `v_g = φ_g(η_g, ϱ_g)` for q = 1 (direct feedthrough from ϱ_g).
    #[inline]
    pub fn output(&self, state: &[f64], varrho: f64) -> f64 {
        self.dynamics.output(self, state, varrho)
    }

    /// `v_g ∈ ℝ^q` into `v`.
    #[inline]
    pub fn output_q(&self, state: &[f64], varrho: &[f64], v: &mut [f64]) {
        self.dynamics.output_q(self, state, varrho, v);
    }

    /// `η̇_g = ψ_g(η_g, ϱ_g)` for `ϱ_g ∈ ℝ^q`.
    #[inline]
    pub fn derivative_q(&self, state: &[f64], varrho: &[f64], dstate: &mut [f64]) {
        self.dynamics.derivative_q(self, state, varrho, dstate);
    }

    /// `η̇_g = ψ_g(η_g, ϱ_g)` for q = 1.
    #[inline]
    pub fn derivative(&self, state: &[f64], varrho: f64, dstate: &mut [f64]) {
        self.dynamics.derivative(self, state, varrho, dstate);
    }

    /// How `coordinator check` names the edge (its family's words).
    pub fn describe(&self) -> String {
        self.dynamics.describe(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edges_are_input_strictly_passive() {
        // Ψ̇ = η η̇ ≤ -ϱ² + v ϱ (Prop. 1's dissipation inequality) on a grid.
        for dynamics in [EdgeDynamics::Integrator, EdgeDynamics::Lag] {
            let e = DynamicEdge {
                dynamics,
                adaptive_delta: None,
                q: 1,
            };
            for a in -20..=20 {
                for b in -20..=20 {
                    let (eta, rho) = (a as f64 * 0.3, b as f64 * 0.2);
                    let mut d = [0.0];
                    e.derivative(&[eta], rho, &mut d);
                    let v = e.output(&[eta], rho);
                    assert!(eta * d[0] <= -rho * rho + v * rho + 1e-12);
                }
            }
        }
    }
}
