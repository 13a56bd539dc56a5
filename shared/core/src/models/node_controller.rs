//! Node controllers of Theorem 1 (paper eq. (ContrAtNode)), driven by
//! `ρ_i = Σ_j a_ij (y_j - y_i)` (eq. (CouplingAtNode)) only; they never read w or d:
//!
//! ```text
//! ξ̇_i = s_i(ξ_i) - R_iᵀ ρ_i        (ContrAtNode_IntModel)
//! k̇_i = γ_i ρ_iᵀ ρ_i               (ContrAtNode_Adaptation)
//! u_i = -R_i ξ_i + k_i ρ_i          (ContrAtNode_Output)
//! ```
//!
//! `ρ_i, u_i ∈ ℝ^q` and `R_i ∈ ℝ^{q×m_i}`: the `*_q` methods take slices of length q; the
//! scalar methods are q = 1 and compute the same numbers as the `*_q` ones with q = 1.

use super::edge_controller::ControllerMode;
use super::exosystem::Exosystem;
use super::plant::dot;

/// One node's controller. State layout: `[ξ (m, if internal model); k (1, if adaptive)]`.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeController {
    pub mode: ControllerMode,
    /// γ_i > 0 (adaptive modes).
    pub gamma: f64,
    /// Static gain multiplying ρ in the non-adaptive modes (1 in the paper). With
    /// `internal-model` and gain 0 this is the node internal model of Prop. 2 / Cor. 2,
    /// `u_i = -R_i ξ_i` (plus the edge term).
    pub gain: f64,
    /// The internal model `(s_i, R_i)`: a copy of the node's exosystem model.
    pub internal_model: Option<Exosystem>,
}

impl NodeController {
    /// The internal model's dimension m (0 without one).
    #[inline]
    pub(crate) fn m(&self) -> usize {
        if self.mode.has_internal_model() {
            self.internal_model.as_ref().map_or(0, |e| e.m)
        } else {
            0
        }
    }

    /// Controller state dimension.
    pub fn state_dim(&self) -> usize {
        self.m() + usize::from(self.mode.is_adaptive())
    }

    /// Names of the state components (`xi1`, …, `k`).
    pub fn state_names(&self) -> Vec<String> {
        let mut names: Vec<String> = (1..=self.m()).map(|k| format!("xi{k}")).collect();
        if self.mode.is_adaptive() {
            names.push("k".into());
        }
        names
    }

    /// `u_i` from the controller state and ρ_i (eq. (ContrAtNode_Output) and its reduced forms).
    #[inline]
    pub fn output(&self, state: &[f64], rho: f64) -> f64 {
        let m = self.m();
        let feedforward = match (&self.internal_model, m) {
            (Some(im), m) if m > 0 => -im.output(&state[..m]),
            _ => 0.0,
        };
        let coupling = if self.mode.is_adaptive() {
            state[m] * rho
        } else {
            self.gain * rho
        };
        feedforward + coupling
    }

    /// `u_i ∈ ℝ^q` into `u` (eq. (ContrAtNode_Output)): channel c is
    /// `-(R_i ξ_i)_c + k_i ρ_c` (or `gain · ρ_c`).
    #[inline]
    pub fn output_q(&self, state: &[f64], rho: &[f64], u: &mut [f64]) {
        if rho.len() == 1 {
            u[0] = self.output(state, rho[0]);
            return;
        }
        let m = self.m();
        for (c, (out, r)) in u.iter_mut().zip(rho).enumerate() {
            let feedforward = match (&self.internal_model, m) {
                (Some(im), m) if m > 0 => -dot(&im.r[c * m..(c + 1) * m], &state[..m]),
                _ => 0.0,
            };
            let coupling = if self.mode.is_adaptive() {
                state[m] * r
            } else {
                self.gain * r
            };
            *out = feedforward + coupling;
        }
    }

    /// The state derivative for `ρ_i ∈ ℝ^q`: `ξ̇ = s(ξ) - R_iᵀ ρ_i`, `k̇ = γ ρ_iᵀ ρ_i`
    /// (eqs. (ContrAtNode_IntModel), (ContrAtNode_Adaptation)).
    #[inline]
    pub fn derivative_q(&self, state: &[f64], rho: &[f64], dstate: &mut [f64]) {
        if rho.len() == 1 {
            self.derivative(state, rho[0], dstate);
            return;
        }
        let m = self.m();
        if let (Some(im), true) = (&self.internal_model, m > 0) {
            im.field(&state[..m], &mut dstate[..m]);
            im.sub_rt(rho, &mut dstate[..m]);
        }
        if self.mode.is_adaptive() {
            dstate[m] = self.gamma * dot(rho, rho);
        }
    }

    /// Controller state derivative (eqs. (ContrAtNode_IntModel), (ContrAtNode_Adaptation)).
    #[inline]
    pub fn derivative(&self, state: &[f64], rho: f64, dstate: &mut [f64]) {
        let m = self.m();
        if let (Some(im), true) = (&self.internal_model, m > 0) {
            im.field(&state[..m], &mut dstate[..m]);
            for (d, r) in dstate[..m].iter_mut().zip(&im.r) {
                *d -= r * rho;
            }
        }
        if self.mode.is_adaptive() {
            dstate[m] = self.gamma * rho * rho;
        }
    }
}
