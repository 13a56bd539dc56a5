//! Node plants: iOFP systems `ẋ = f(x, u, d)`, `y = h(x)` (paper eq. (System), docs/model.md#node-plants).

use super::nonlinearity::Nonlinearity;
use crate::plants::chua::Chua;
use crate::plants::lure::Lure;
use crate::plants::van_der_pol::VanDerPol;
use crate::plants::{Builtin, Passivity};

/// A built-in node plant: a plant of a family registered in `crate::plants` (Van der Pol,
/// Chua, Lur'e, FitzHugh–Nagumo, equations, …), whose module holds its equations and facts.
/// Van der Pol and Chua have scalar input, disturbance and output (q = 1); a Lur'e plant has
/// q of each (paper eq. (LureSystem) with `B_p ∈ ℝ^{n×q}`, `C ∈ ℝ^{q×n}`).
#[derive(Clone, Debug, PartialEq)]
pub enum Plant {
    Family(Builtin),
}

impl Plant {
    /// Paper eq. (VanDerPol) with parameter ν.
    pub fn van_der_pol(nu: f64) -> Self {
        Self::Family(Builtin::VanDerPol(VanDerPol { nu }))
    }

    /// Chua defaults of docs/model.md#chuas-circuit (double scroll when unforced).
    pub fn chua_default() -> Self {
        Self::Family(Builtin::Chua(Chua::default()))
    }

    /// Paper eq. (ChuaCircuit) with the given parameters and φ.
    pub fn chua(c1: f64, c2: f64, phi: Nonlinearity) -> Self {
        Self::Family(Builtin::Chua(Chua { c1, c2, phi }))
    }

    /// Paper eq. (LureSystem): `a` n×n, `b` n×q, `c` q×n (row-major), storage matrix `p`.
    pub fn lure(
        a: Vec<f64>,
        b: Vec<f64>,
        c: Vec<f64>,
        phi: Nonlinearity,
        p: Option<Vec<f64>>,
    ) -> Self {
        Self::Family(Builtin::Lure(Lure { a, b, c, phi, p }))
    }

    /// The plant's family and parameters.
    pub fn builtin(&self) -> &Builtin {
        match self {
            Self::Family(f) => f,
        }
    }

    /// State dimension n.
    pub fn state_dim(&self) -> usize {
        self.builtin().state_dim()
    }

    /// Output dimension q (paper: `y_i ∈ ℝ^q`); 1 for Van der Pol and Chua.
    #[inline]
    pub fn outputs(&self) -> usize {
        self.builtin().outputs()
    }

    /// `y = h(x)` for any q, into `y` (length q): row c of `C x` for a Lur'e plant.
    #[inline]
    pub fn output_into(&self, x: &[f64], y: &mut [f64]) {
        self.builtin().output_q(x, y)
    }

    /// `ẋ = f(x, u, d)` for any q (`u`, `d` of length q), into `dx`. For a Lur'e plant,
    /// `ẋ = A x + B_p (-φ(C x) + u + d)` with φ per channel (paper eq. (LureSystem)); with
    /// q = 1 the same operations, in the same order, as [`Plant::derivative`].
    #[inline]
    pub fn derivative_q(&self, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        self.builtin().derivative_q(0.0, x, u, d, dx)
    }

    /// [`Plant::derivative_q`] at time `t` (only a family's plant may read it: the paper's
    /// plants are autonomous). This is what a run calls.
    #[inline]
    pub fn derivative_at(&self, t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        self.builtin().derivative_q(t, x, u, d, dx)
    }

    /// Output `y = h(x)` (the first channel's).
    #[inline]
    pub fn output(&self, x: &[f64]) -> f64 {
        let mut y = [0.0];
        self.builtin().output_q(x, &mut y);
        y[0]
    }

    /// `ẋ = f(x, u, d)` written into `dx` (length n).
    #[inline]
    pub fn derivative(&self, x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
        self.builtin().derivative_q(0.0, x, &[u], &[d], dx)
    }

    /// Shortage of passivity σ (docs/model.md#node-plants): ν for Van der Pol (paper §V), `max(0, -min φ')`
    /// for Chua and Lur'e plants (proof of paper Prop. 4); a family's from its Lur'e form
    /// or as stated (NaN when a family's plant states none: see [`Plant::known_sigma`]).
    pub fn sigma(&self) -> f64 {
        self.known_sigma().unwrap_or(f64::NAN)
    }

    /// σ when it is known: always for the paper's models and Lur'e families, as stated for
    /// an equation plant.
    pub fn known_sigma(&self) -> Option<f64> {
        self.builtin().sigma()
    }

    /// Whether the theory has the plant's Lur'e form (every model but a family's plant with
    /// a stated σ, such as an equation plant).
    pub fn has_lure_form(&self) -> bool {
        matches!(self.builtin().passivity(), Passivity::Lure { .. })
    }

    /// Lur'e form `(A, B, C, φ)` of the plant (paper eq. (LureSystem)); VdP is `A = [0 1; -1 0]`,
    /// `B = [0; 1]`, `C = [0 1]`, `φ(y) = ν (y³/3 - y)` (paper §VI).
    pub fn lure_form(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>, Nonlinearity) {
        match self.builtin().passivity() {
            Passivity::Lure { form, .. } => form,
            // Empty for a plant without one (`has_lure_form` is false): φ ≡ 0 on no states.
            Passivity::Stated(_) => (
                Vec::new(),
                Vec::new(),
                Vec::new(),
                Nonlinearity::Cubic { c3: 0.0, c1: 0.0 },
            ),
        }
    }

    /// The storage matrix P of `Φ(x, x') = ½ (x - x')ᵀ P (x - x')` (proof of paper Prop. 5):
    /// I for VdP (paper §VI), `diag(1/c1, 1, 1/c2)` for Chua, the given `p` for Lur'e.
    pub fn storage_matrix(&self) -> Option<Vec<f64>> {
        match self.builtin().passivity() {
            Passivity::Lure { storage, .. } => storage,
            Passivity::Stated(_) => None,
        }
    }

    /// Names of the state components: `x1`, `x2`, ... (a family's own names).
    pub fn state_names(&self) -> Vec<String> {
        self.builtin().state_names()
    }
}

/// Output dimensions up to this use a stack buffer in the hot path.
pub(crate) const MAX_STACK_Q: usize = 8;

#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = 0.0;
    for (x, y) in a.iter().zip(b) {
        acc += x * y;
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::{self, Method};

    #[test]
    /// In the paper's (Liénard) form the output y = x2 oscillates with amplitude ≈ 2.
    fn van_der_pol_limit_cycle_amplitude_is_two() {
        let plant = Plant::van_der_pol(1.0);
        let mut x = vec![0.5, 0.0];
        let h = 0.01;
        let mut peak: f64 = 0.0;
        for step in 0..6000 {
            method::step(Method::default(), &mut x, h, |s, dx| {
                plant.derivative(s, 0.0, 0.0, dx)
            });
            if step > 4000 {
                peak = peak.max(x[1].abs());
            }
        }
        assert!((peak - 2.0).abs() < 0.02, "amplitude {peak}");
    }

    #[test]
    fn chua_matches_its_lure_form() {
        let plant = Plant::chua_default();
        let (a, b, c, phi) = plant.lure_form();
        let lure = Plant::lure(a, b, c, phi, None);
        let x = [0.3, -0.7, 1.1];
        let (mut d1, mut d2) = ([0.0; 3], [0.0; 3]);
        plant.derivative(&x, 0.2, -0.1, &mut d1);
        lure.derivative(&x, 0.2, -0.1, &mut d2);
        for k in 0..3 {
            assert!((d1[k] - d2[k]).abs() < 1e-12);
        }
        assert_eq!(plant.output(&x), lure.output(&x));
    }

    #[test]
    fn van_der_pol_matches_its_lure_form() {
        let plant = Plant::van_der_pol(1.3);
        let (a, b, c, phi) = plant.lure_form();
        let lure = Plant::lure(a, b, c, phi, None);
        let x = [0.4, -1.7];
        let (mut d1, mut d2) = ([0.0; 2], [0.0; 2]);
        plant.derivative(&x, 0.5, 0.25, &mut d1);
        lure.derivative(&x, 0.5, 0.25, &mut d2);
        assert!((d1[0] - d2[0]).abs() < 1e-12 && (d1[1] - d2[1]).abs() < 1e-12);
        assert_eq!(plant.sigma(), 1.3);
        assert!((Plant::chua_default().sigma() - 8.0 / 7.0).abs() < 1e-15);
    }
}
