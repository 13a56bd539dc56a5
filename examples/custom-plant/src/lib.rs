//! Models for custom cosync agents, written against `cosync::sdk`.
//!
//! [`FitzHughNagumo`] is the example: a plant cosync does not ship. [`VanDerPol`] repeats the
//! built-in Van der Pol plant and [`LagEdge`] the built-in `lag` dynamic edge, each with the
//! built-in's arithmetic, so that a run with them must give exactly the numbers of a run with
//! the built-ins.

use cosync::sdk::{EdgeModel, Params, ParamsError, PlantModel};

/// The FitzHugh–Nagumo neuron with the input entering the voltage equation:
///
/// ```text
/// v̇ = v − v³/3 − w + I + u + d
/// ẇ = ε (v + a − b w)
/// y = v
/// ```
///
/// # σ (shortage of passivity, paper eq. (Dissipation))
///
/// Take two solutions and write Δ for their difference. With the storage
/// `S = ½ Δv² + Δw² / (2ε)` (ε > 0):
///
/// ```text
/// Ṡ = Δv (Δv − Δ(v³)/3 − Δw + Δu) + (Δw/ε) ε (Δv − b Δw)
///   = Δv² − Δv Δ(v³)/3 − b Δw² + Δy Δu
///   ≤ 1 · Δy² + Δy Δu
/// ```
///
/// because `Δv Δ(v³) = Δv² (v₁² + v₁v₂ + v₂²) ≥ 0` and `b ≥ 0`; the `−Δw Δv` of the first
/// equation cancels the `+Δw Δv` of the second (that is what the 1/ε weight is for), and
/// the constants I and a drop out of every difference. So the plant is incrementally
/// output-feedback passive with **σ = 1**, for every a, I, b ≥ 0 and ε > 0 — the value of
/// Van der Pol with ν = 1 — and the bound is tight near v = 0 (the linear `+v` term is the
/// shortage). Static diffusive coupling therefore needs `gain · λ2 > 1`; Theorem 1's
/// adaptive gains find a large enough gain by themselves.
#[derive(Clone, Debug, PartialEq)]
pub struct FitzHughNagumo {
    pub a: f64,
    pub b: f64,
    pub eps: f64,
    /// External current I.
    pub current: f64,
}

impl FitzHughNagumo {
    /// From the topology's `params` (`a` 0.7, `b` 0.8 ≥ 0, `eps` 0.08 > 0, `current` 0.5;
    /// the classic oscillating regime). Unknown keys are refused.
    pub fn from_params(params: &serde_json::Value) -> Result<Self, ParamsError> {
        let p = Params::new(params);
        let model = Self {
            a: p.f64_or("a", 0.7)?,
            b: p.f64_or("b", 0.8)?,
            eps: p.positive_or("eps", 0.08)?,
            current: p.f64_or("current", 0.5)?,
        };
        p.finish()?;
        if model.b < 0.0 {
            return Err(ParamsError::expected(
                "b",
                "a number >= 0 (σ = 1 needs it)",
                model.b,
            ));
        }
        Ok(model)
    }
}

impl PlantModel for FitzHughNagumo {
    fn state_names(&self) -> Vec<String> {
        vec!["v".into(), "w".into()]
    }

    /// Used when the topology gives no `x0`.
    fn initial_state(&self) -> Vec<f64> {
        vec![-1.0, 1.0]
    }

    fn output(&self, x: &[f64]) -> f64 {
        x[0]
    }

    // examples/python-agent/fitzhugh_nagumo.py writes the same expressions in the same order: the
    // two agents give the same numbers bit for bit.
    fn derivative(&self, _t: f64, x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
        let (v, w) = (x[0], x[1]);
        dx[0] = v - v * v * v / 3.0 - w + self.current + u + d;
        dx[1] = self.eps * (v + self.a - self.b * w);
    }

    fn sigma(&self) -> Option<f64> {
        Some(1.0)
    }
}

/// Paper eq. (VanDerPol): `ẋ1 = x2`, `ẋ2 = −x1 + ν (x2 − x2³/3) + u + d`, `y = x2`; σ = ν.
#[derive(Clone, Debug, PartialEq)]
pub struct VanDerPol {
    pub nu: f64,
}

impl VanDerPol {
    /// From `params` (`nu`, default 1.0, > 0).
    pub fn from_params(params: &serde_json::Value) -> Result<Self, ParamsError> {
        let p = Params::new(params);
        let nu = p.positive_or("nu", 1.0)?;
        p.finish()?;
        Ok(Self { nu })
    }
}

impl PlantModel for VanDerPol {
    fn state_names(&self) -> Vec<String> {
        vec!["x1".into(), "x2".into()]
    }

    fn initial_state(&self) -> Vec<f64> {
        vec![1.0, 0.0]
    }

    fn output(&self, x: &[f64]) -> f64 {
        x[1]
    }

    // The built-in's expression (shared/core/src/models/plant.rs), operation for operation.
    fn derivative(&self, _t: f64, x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
        let (x1, x2) = (x[0], x[1]);
        dx[0] = x2;
        dx[1] = -x1 + self.nu * (x2 - x2 * x2 * x2 / 3.0) + u + d;
    }

    fn sigma(&self) -> Option<f64> {
        Some(self.nu)
    }
}

/// The built-in `lag` dynamic edge (paper §III-C) as a custom edge: `η̇ = −η + ϱ`,
/// `v = η + ϱ`, with direct feedthrough from ϱ (so its topology entry says
/// `feedthrough = true`).
#[derive(Clone, Debug, PartialEq)]
pub struct LagEdge;

impl LagEdge {
    /// No parameters.
    pub fn from_params(params: &serde_json::Value) -> Result<Self, ParamsError> {
        Params::new(params).finish()?;
        Ok(Self)
    }
}

impl EdgeModel for LagEdge {
    fn state_names(&self) -> Vec<String> {
        vec!["eta".into()]
    }

    fn initial_state(&self) -> Vec<f64> {
        vec![0.0]
    }

    fn feedthrough(&self) -> bool {
        true
    }

    // shared/core/src/models/dynamic_edge.rs, operation for operation.
    fn output(&self, x: &[f64], varrho: f64) -> f64 {
        x[0] + varrho
    }

    fn derivative(&self, _t: f64, x: &[f64], varrho: f64, dx: &mut [f64]) {
        dx[0] = -x[0] + varrho;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fhn() -> FitzHughNagumo {
        FitzHughNagumo::from_params(&serde_json::json!({})).unwrap()
    }

    /// The inequality behind σ = 1, on a grid of state pairs and inputs.
    #[test]
    fn fitzhugh_nagumo_is_iofp_with_sigma_one() {
        let m = fhn();
        let grid: Vec<f64> = (-8..=8).map(|k| 0.4 * k as f64).collect();
        let mut worst = f64::NEG_INFINITY;
        for &v1 in &grid {
            for &w1 in &grid {
                for &dv in &[-1.3, -0.2, 0.05, 0.9] {
                    for &dw in &[-0.7, 0.0, 0.4] {
                        let (x1, x2) = ([v1, w1], [v1 + dv, w1 + dw]);
                        let (u1, u2, d) = (0.3, -0.4, 0.2);
                        let (mut f1, mut f2) = ([0.0; 2], [0.0; 2]);
                        m.derivative(0.0, &x1, u1, d, &mut f1);
                        m.derivative(0.0, &x2, u2, d, &mut f2);
                        let (ddv, ddw) = (x1[0] - x2[0], x1[1] - x2[1]);
                        let s_dot = ddv * (f1[0] - f2[0]) + ddw * (f1[1] - f2[1]) / m.eps;
                        let bound = 1.0 * ddv * ddv + ddv * (u1 - u2);
                        worst = worst.max(s_dot - bound);
                    }
                }
            }
        }
        assert!(worst <= 1e-12, "Ṡ exceeds σ|Δy|² + ΔyΔu by {worst}");
        assert_eq!(m.sigma(), Some(1.0));
    }

    #[test]
    fn params_are_checked() {
        let m = FitzHughNagumo::from_params(&serde_json::json!({"a": 0.5, "eps": 0.1})).unwrap();
        assert_eq!((m.a, m.b, m.eps, m.current), (0.5, 0.8, 0.1, 0.5));
        let e = FitzHughNagumo::from_params(&serde_json::json!({"epsilon": 0.1}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown key `epsilon`"), "{e}");
        let e = FitzHughNagumo::from_params(&serde_json::json!({"eps": 0}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("params.eps"), "{e}");
        let e = FitzHughNagumo::from_params(&serde_json::json!({"b": -1}))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "params.b: expected a number >= 0 (σ = 1 needs it), found -1"
        );
        assert!(e.contains("params.b"), "{e}");
    }

    /// Unforced, the classic parameters oscillate (a limit cycle around the unstable
    /// equilibrium): v keeps crossing 0 after the transient.
    #[test]
    fn unforced_neuron_oscillates() {
        let m = fhn();
        let mut x = vec![-1.0, 1.0];
        let mut crossings = 0;
        let mut prev = x[0];
        for step in 0..20_000 {
            cosync::method::step(Default::default(), &mut x, 0.01, |s, d| {
                m.derivative(0.0, s, 0.0, 0.0, d)
            });
            if step > 5_000 && (prev < 0.0) != (x[0] < 0.0) {
                crossings += 1;
            }
            prev = x[0];
        }
        assert!(
            crossings >= 6,
            "{crossings} zero crossings of v in t ∈ [50, 200]"
        );
    }
}

/// A Lur'e plant with q = 2 outputs (paper eq. (LureSystem) with `B_p ∈ ℝ^{n×2}`,
/// `C ∈ ℝ^{2×n}`): `ẋ = A x + B (−φ(C x) + u + d)`, φ(τ) = c3 τ³ + c1 τ on each channel.
/// It repeats the built-in `lure` plant's arithmetic operation for operation
/// (`Plant::derivative_q`), so a run with it gives the built-in's numbers bit for bit.
/// Params: `a` (n×n row-major, flattened), `b` (n×2 row-major), `c` (2×n row-major), `c3`,
/// `c1`; the defaults are the agents of `topologies/mimo-theorem1.toml`.
#[derive(Clone, Debug, PartialEq)]
pub struct LureQ2 {
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub c: Vec<f64>,
    pub c3: f64,
    pub c1: f64,
}

impl LureQ2 {
    /// From `params` (see the type's documentation).
    pub fn from_params(params: &serde_json::Value) -> Result<Self, ParamsError> {
        let p = Params::new(params);
        let a = p.vec_or(
            "a",
            &[
                0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 2.0, 0.0, -0.5, -2.0, 0.0,
            ],
        )?;
        let b = p.vec_or("b", &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0])?;
        let c = p.vec_or("c", &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])?;
        let c3 = p.f64_or("c3", 0.3333333333333333)?;
        let c1 = p.f64_or("c1", -1.0)?;
        p.finish()?;
        let n = b.len() / 2;
        if n == 0 || a.len() != n * n || b.len() != 2 * n || c.len() != 2 * n {
            return Err(ParamsError::expected(
                "a",
                "a: n×n, b: n×2, c: 2×n numbers",
                format!("{}, {}, {}", a.len(), b.len(), c.len()),
            ));
        }
        Ok(Self { a, b, c, c3, c1 })
    }

    fn n(&self) -> usize {
        self.b.len() / 2
    }

    fn dot(a: &[f64], b: &[f64]) -> f64 {
        let mut acc = 0.0;
        for (x, y) in a.iter().zip(b) {
            acc += x * y;
        }
        acc
    }
}

impl PlantModel for LureQ2 {
    fn state_names(&self) -> Vec<String> {
        (1..=self.n()).map(|k| format!("x{k}")).collect()
    }

    fn initial_state(&self) -> Vec<f64> {
        vec![0.0; self.n()]
    }

    /// Channel 1 (the q = 1 view; cosync calls [`PlantModel::output_q`] since q = 2).
    fn output(&self, x: &[f64]) -> f64 {
        Self::dot(&self.c[..x.len()], x)
    }

    /// Channel 1 only (cosync calls [`PlantModel::derivative_q`] since q = 2).
    fn derivative(&self, t: f64, x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
        self.derivative_q(t, x, &[u, 0.0], &[d, 0.0], dx);
    }

    fn outputs(&self) -> usize {
        2
    }

    fn output_q(&self, x: &[f64], y: &mut [f64]) {
        let n = x.len();
        for (k, out) in y.iter_mut().enumerate() {
            *out = Self::dot(&self.c[k * n..(k + 1) * n], x);
        }
    }

    // The built-in's expression (shared/core/src/models/plant.rs, `derivative_q`).
    fn derivative_q(&self, _t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        let n = x.len();
        let mut drive = [0.0; 2];
        for (k, dr) in drive.iter_mut().enumerate() {
            let tau = Self::dot(&self.c[k * n..(k + 1) * n], x);
            *dr = -(self.c3 * tau * tau * tau + self.c1 * tau) + u[k] + d[k];
        }
        for (r, out) in dx.iter_mut().enumerate().take(n) {
            let brow = &self.b[r * 2..r * 2 + 2];
            let mut acc = brow[0] * drive[0];
            acc += brow[1] * drive[1];
            *out = Self::dot(&self.a[r * n..(r + 1) * n], x) + acc;
        }
    }
}
