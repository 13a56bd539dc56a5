//! Dynamic (physical) edges of paper §III-C: `η̇_g = ψ_g(η_g, ϱ_g)`, `v_g = φ_g(η_g, ϱ_g)`,
//! with `u_i = -Σ_g b_ig v_g`. Built-ins (paper §V): integrator `η̇ = ϱ, v = η + ϱ` and
//! first-order lag `η̇ = -η + ϱ, v = η + ϱ`, both input strictly passive with `Ψ = ½ η²`
//! (Prop. 1). With `adaptive`, Cor. 1 / Cor. 2 add `κ̇_g = δ_g ϱ_g²`, `v_2g = κ_g ϱ_g`, and the
//! edge outputs `v_1g + v_2g`.

#[derive(Clone, Debug, PartialEq)]
pub enum EdgeDynamics {
    /// `η̇ = ϱ`, `v = η + ϱ`.
    Integrator,
    /// `η̇ = -η + ϱ`, `v = η + ϱ`.
    Lag,
    /// `ψ_g`, `φ_g` as the topology writes them (its own states, no adaptive term).
    Equations(Box<EdgeEquations>),
}

use super::edge_equations::EdgeEquations;

/// One dynamic edge. State layout: `[η (q); κ (if adaptive)]`: for q > 1 the same passive
/// LTI edge on every output channel, `η_g ∈ ℝ^q`, with one gain `κ̇_g = δ_g ϱ_gᵀ ϱ_g`.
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
        if let EdgeDynamics::Equations(e) = &self.dynamics {
            return e.states.len();
        }
        self.q.max(1) + usize::from(self.adaptive_delta.is_some())
    }

    pub fn state_names(&self) -> Vec<String> {
        if let EdgeDynamics::Equations(e) = &self.dynamics {
            return e.states.clone();
        }
        let mut names = if self.q <= 1 {
            vec!["eta".to_string()]
        } else {
            (1..=self.q).map(|k| format!("eta{k}")).collect()
        };
        if self.adaptive_delta.is_some() {
            names.push("kappa".into());
        }
        names
    }

    /// `v_g = η_g + ϱ_g` (+ `κ_g ϱ_g`): direct feedthrough from ϱ_g.
    #[inline]
    pub fn output(&self, state: &[f64], varrho: f64) -> f64 {
        if let EdgeDynamics::Equations(e) = &self.dynamics {
            let mut v = [0.0];
            e.output_q(state, &[varrho], &mut v);
            return v[0];
        }
        let v1 = state[0] + varrho;
        match self.adaptive_delta {
            Some(_) => v1 + state[1] * varrho,
            None => v1,
        }
    }

    /// `v_g ∈ ℝ^q` into `v`: channel c is `η_c + ϱ_c` (+ `κ ϱ_c`).
    #[inline]
    pub fn output_q(&self, state: &[f64], varrho: &[f64], v: &mut [f64]) {
        if let EdgeDynamics::Equations(e) = &self.dynamics {
            e.output_q(state, varrho, v);
            return;
        }
        let q = varrho.len();
        for (c, (out, r)) in v.iter_mut().zip(varrho).enumerate() {
            let v1 = state[c] + r;
            *out = match self.adaptive_delta {
                Some(_) => v1 + state[q] * r,
                None => v1,
            };
        }
    }

    /// `η̇_c = ψ(η_c, ϱ_c)` per channel, `κ̇ = δ ϱᵀϱ`.
    #[inline]
    pub fn derivative_q(&self, state: &[f64], varrho: &[f64], dstate: &mut [f64]) {
        if let EdgeDynamics::Equations(e) = &self.dynamics {
            e.derivative_q(state, varrho, dstate);
            return;
        }
        if varrho.len() == 1 {
            self.derivative(state, varrho[0], dstate);
            return;
        }
        let q = varrho.len();
        for c in 0..q {
            dstate[c] = match &self.dynamics {
                EdgeDynamics::Integrator => varrho[c],
                EdgeDynamics::Lag => -state[c] + varrho[c],
                EdgeDynamics::Equations(_) => unreachable!("handled above"),
            };
        }
        if let Some(delta) = self.adaptive_delta {
            let mut ss = 0.0;
            for r in varrho {
                ss += r * r;
            }
            dstate[q] = delta * ss;
        }
    }

    #[inline]
    pub fn derivative(&self, state: &[f64], varrho: f64, dstate: &mut [f64]) {
        dstate[0] = match &self.dynamics {
            EdgeDynamics::Integrator => varrho,
            EdgeDynamics::Lag => -state[0] + varrho,
            EdgeDynamics::Equations(e) => {
                e.derivative_q(state, &[varrho], dstate);
                return;
            }
        };
        if let Some(delta) = self.adaptive_delta {
            dstate[1] = delta * varrho * varrho;
        }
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
