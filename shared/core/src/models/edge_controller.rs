//! Edge controllers of Theorem 2 (paper eq. (ContrAtEdge)), driven by
//! `ϱ_g = Σ_j b_jg y_j` (eq. (CouplingAtEdge)) only, with `u = -(B ⊗ I_q) v`
//! (eq. (OutputCouplingAtEdges)) and `H = (B⁺ ⊗ I_q) R`:
//!
//! ```text
//! ζ̇_g = s(ζ_g) + H_gᵀ ϱ_g          (ContrAtEdge_IntModel)
//! κ̇_g = δ_g ϱ_gᵀ ϱ_g               (ContrAtEdge_Adaptation)
//! v_g = H_g ζ_g + κ_g ϱ_g           (ContrAtEdge_Output)
//! ```
//!
//! `ϱ_g, v_g ∈ ℝ^q` and `H_g ∈ ℝ^{q×m}`, the g-th block row of H (q = 1: a row).

use super::exosystem::StackedExosystem;
use super::plant::dot;

/// The four forms the paper names for both controller families (§III-A end, §III-B end).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerMode {
    /// Internal model + adaptive gain (Theorems 1 and 2).
    Full,
    /// Adaptive gain only (`u = kρ`, `v = κϱ`): no disturbance.
    Adaptive,
    /// Internal model with a static gain (`u = -Rξ + ρ`, `v = Hζ + ϱ`): needs `λ2 > σ`.
    InternalModel,
    /// Static diffusive coupling (`u = gain·ρ`, `v = gain·ϱ`): the classic baseline.
    Static,
}

impl ControllerMode {
    pub fn has_internal_model(self) -> bool {
        matches!(self, Self::Full | Self::InternalModel)
    }
    pub fn is_adaptive(self) -> bool {
        matches!(self, Self::Full | Self::Adaptive)
    }
    pub fn name(self) -> &'static str {
        match self {
            Self::Full => "full",
            Self::Adaptive => "adaptive",
            Self::InternalModel => "internal-model",
            Self::Static => "static",
        }
    }
}

/// One edge's controller. State layout: `[ζ (m, if internal model); κ (1, if adaptive)]`.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeController {
    pub mode: ControllerMode,
    /// δ_g > 0 (adaptive modes).
    pub delta: f64,
    /// Static gain on ϱ in the non-adaptive modes (1 in the paper).
    pub gain: f64,
    /// `H_g`, the g-th block row of `H = (B⁺ ⊗ I_q) R`: q×m row-major (length m for q = 1).
    pub h_row: Vec<f64>,
    /// Output dimension q of the network (1 in the paper's examples).
    pub q: usize,
    /// The stacked internal model `s(·)` of all exosystems.
    pub internal_model: StackedExosystem,
}

impl EdgeController {
    fn m(&self) -> usize {
        if self.mode.has_internal_model() {
            self.h_row.len() / self.q.max(1)
        } else {
            0
        }
    }

    pub fn state_dim(&self) -> usize {
        self.m() + usize::from(self.mode.is_adaptive())
    }

    /// Names of the state components (`zeta1`, …, `kappa`).
    pub fn state_names(&self) -> Vec<String> {
        let mut names: Vec<String> = (1..=self.m()).map(|k| format!("zeta{k}")).collect();
        if self.mode.is_adaptive() {
            names.push("kappa".into());
        }
        names
    }

    /// `v_g` (eq. (ContrAtEdge_Output) and its reduced forms): direct feedthrough from ϱ_g.
    #[inline]
    pub fn output(&self, state: &[f64], varrho: f64) -> f64 {
        let m = self.m();
        let feedforward = if m > 0 {
            dot(&self.h_row, &state[..m])
        } else {
            0.0
        };
        let coupling = if self.mode.is_adaptive() {
            state[m] * varrho
        } else {
            self.gain * varrho
        };
        feedforward + coupling
    }

    /// `v_g ∈ ℝ^q` into `v`: channel c is `(H_g ζ_g)_c + κ_g ϱ_c` (eq. (ContrAtEdge_Output)).
    #[inline]
    pub fn output_q(&self, state: &[f64], varrho: &[f64], v: &mut [f64]) {
        if varrho.len() == 1 {
            v[0] = self.output(state, varrho[0]);
            return;
        }
        let m = self.m();
        for (c, (out, r)) in v.iter_mut().zip(varrho).enumerate() {
            let feedforward = if m > 0 {
                dot(&self.h_row[c * m..(c + 1) * m], &state[..m])
            } else {
                0.0
            };
            let coupling = if self.mode.is_adaptive() {
                state[m] * r
            } else {
                self.gain * r
            };
            *out = feedforward + coupling;
        }
    }

    /// The state derivative for `ϱ_g ∈ ℝ^q`: `ζ̇ = s(ζ) + H_gᵀ ϱ_g`, `κ̇ = δ ϱ_gᵀ ϱ_g`
    /// (eqs. (ContrAtEdge_IntModel), (ContrAtEdge_Adaptation)).
    #[inline]
    pub fn derivative_q(&self, state: &[f64], varrho: &[f64], dstate: &mut [f64]) {
        if varrho.len() == 1 {
            self.derivative(state, varrho[0], dstate);
            return;
        }
        let m = self.m();
        if m > 0 {
            self.internal_model.field(&state[..m], &mut dstate[..m]);
            for (k, d) in dstate[..m].iter_mut().enumerate() {
                let mut acc = self.h_row[k] * varrho[0];
                for (c, r) in varrho.iter().enumerate().skip(1) {
                    acc += self.h_row[c * m + k] * r;
                }
                *d += acc;
            }
        }
        if self.mode.is_adaptive() {
            dstate[m] = self.delta * dot(varrho, varrho);
        }
    }

    /// State derivative (eqs. (ContrAtEdge_IntModel), (ContrAtEdge_Adaptation)).
    #[inline]
    pub fn derivative(&self, state: &[f64], varrho: f64, dstate: &mut [f64]) {
        let m = self.m();
        if m > 0 {
            self.internal_model.field(&state[..m], &mut dstate[..m]);
            for (d, h) in dstate[..m].iter_mut().zip(&self.h_row) {
                *d += h * varrho;
            }
        }
        if self.mode.is_adaptive() {
            dstate[m] = self.delta * varrho * varrho;
        }
    }
}
