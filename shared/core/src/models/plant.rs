//! Node plants: iOFP systems `ẋ = f(x, u, d)`, `y = h(x)` (paper eq. (System), docs/model.md#node-plants).

use super::nonlinearity::Nonlinearity;
use crate::plants::{Builtin, Passivity};

/// A built-in node plant. Van der Pol and Chua have scalar input, disturbance and output
/// (q = 1); a Lur'e plant has q of each (paper eq. (LureSystem) with `B_p ∈ ℝ^{n×q}`,
/// `C ∈ ℝ^{q×n}`), q = 1 when `b` and `c` are vectors.
#[derive(Clone, Debug, PartialEq)]
pub enum Plant {
    /// Paper eq. (VanDerPol): `ẋ1 = x2`, `ẋ2 = -x1 + ν (x2 - x2³/3) + u + d`, `y = x2`; σ = ν.
    VanDerPol { nu: f64 },
    /// Paper eq. (ChuaCircuit): `ẋ1 = c1 (x2 - x1 - φ(x1) + u + d)`, `ẋ2 = x1 - x2 + x3`,
    /// `ẋ3 = -c2 x2`, `y = x1`, with φ of Fig. 5; `P = diag(1/c1, 1, 1/c2)`.
    Chua { c1: f64, c2: f64, phi: Nonlinearity },
    /// Paper eq. (LureSystem): `ẋ = A x + B (-φ(y) + u + d)`, `y = C x`, φ acting on each
    /// output channel. `a` is n×n row-major, `b` is n×q row-major and `c` q×n row-major
    /// (for q = 1 both are plain length-n vectors); `p` (n×n, optional) is the storage matrix
    /// with `AᵀP + PA ≤ 0`, `PB = Cᵀ`, used only by checks and diagnostics.
    Lure {
        a: Vec<f64>,
        b: Vec<f64>,
        c: Vec<f64>,
        phi: Nonlinearity,
        p: Option<Vec<f64>>,
    },
    /// A plant of a family registered in `crate::plants` (FitzHugh–Nagumo, equations, …):
    /// the family's module holds its equations and facts.
    Family(Builtin),
}

impl Plant {
    /// Chua defaults of docs/model.md#chuas-circuit (double scroll when unforced).
    pub fn chua_default() -> Self {
        Self::Chua {
            c1: 15.6,
            c2: 28.0,
            phi: Nonlinearity::chua(-8.0 / 7.0, -5.0 / 7.0, 5.0, 1.0, 5.0),
        }
    }

    /// State dimension n.
    pub fn state_dim(&self) -> usize {
        match self {
            Self::VanDerPol { .. } => 2,
            Self::Chua { .. } => 3,
            Self::Lure { a, .. } => a.len().isqrt(),
            Self::Family(f) => f.state_names().len(),
        }
    }

    /// Output dimension q (paper: `y_i ∈ ℝ^q`); 1 for Van der Pol and Chua.
    pub fn outputs(&self) -> usize {
        match self {
            Self::Lure { a, c, .. } => c.len() / a.len().isqrt().max(1),
            Self::Family(f) => f.outputs(),
            _ => 1,
        }
    }

    /// `y = h(x)` for any q, into `y` (length q): row c of `C x` for a Lur'e plant.
    #[inline]
    pub fn output_into(&self, x: &[f64], y: &mut [f64]) {
        match self {
            Self::Lure { c, .. } => {
                let n = x.len();
                for (k, out) in y.iter_mut().enumerate() {
                    *out = dot(&c[k * n..(k + 1) * n], x);
                }
            }
            Self::Family(f) => f.output_q(x, y),
            _ => y[0] = self.output(x),
        }
    }

    /// `ẋ = f(x, u, d)` for any q (`u`, `d` of length q), into `dx`. For a Lur'e plant,
    /// `ẋ = A x + B_p (-φ(C x) + u + d)` with φ per channel (paper eq. (LureSystem)); with
    /// q = 1 the same operations, in the same order, as [`Plant::derivative`].
    #[inline]
    pub fn derivative_q(&self, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        match self {
            Self::Lure { a, b, c, phi, .. } if u.len() > 1 => {
                let n = x.len();
                let q = u.len();
                let mut drive = [0.0; MAX_STACK_Q];
                let mut heap;
                let drive: &mut [f64] = if q <= MAX_STACK_Q {
                    &mut drive[..q]
                } else {
                    heap = vec![0.0; q];
                    &mut heap
                };
                for (k, dr) in drive.iter_mut().enumerate() {
                    *dr = -phi.eval(dot(&c[k * n..(k + 1) * n], x)) + u[k] + d[k];
                }
                for (r, out) in dx.iter_mut().enumerate().take(n) {
                    let brow = &b[r * q..(r + 1) * q];
                    // Σ_k B[r][k] drive_k, started from its first term (so q = 1 is b[r] drive).
                    let mut acc = brow[0] * drive[0];
                    for k in 1..q {
                        acc += brow[k] * drive[k];
                    }
                    *out = dot(&a[r * n..(r + 1) * n], x) + acc;
                }
            }
            Self::Family(f) => f.derivative_q(0.0, x, u, d, dx),
            _ => self.derivative(x, u[0], d[0], dx),
        }
    }

    /// [`Plant::derivative_q`] at time `t` (only a family's plant may read it: the paper's
    /// plants are autonomous). This is what a run calls.
    #[inline]
    pub fn derivative_at(&self, t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        match self {
            Self::Family(f) => f.derivative_q(t, x, u, d, dx),
            _ => self.derivative_q(x, u, d, dx),
        }
    }

    /// Output `y = h(x)`.
    #[inline]
    pub fn output(&self, x: &[f64]) -> f64 {
        match self {
            Self::VanDerPol { .. } => x[1],
            Self::Chua { .. } => x[0],
            Self::Lure { c, .. } => dot(c, x),
            Self::Family(f) => {
                let mut y = [0.0];
                f.output_q(x, &mut y);
                y[0]
            }
        }
    }

    /// `ẋ = f(x, u, d)` written into `dx` (length n).
    #[inline]
    pub fn derivative(&self, x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
        match self {
            Self::VanDerPol { nu } => {
                let (x1, x2) = (x[0], x[1]);
                dx[0] = x2;
                dx[1] = -x1 + nu * (x2 - x2 * x2 * x2 / 3.0) + u + d;
            }
            Self::Chua { c1, c2, phi } => {
                let (x1, x2, x3) = (x[0], x[1], x[2]);
                dx[0] = c1 * (x2 - x1 - phi.eval(x1) + u + d);
                dx[1] = x1 - x2 + x3;
                dx[2] = -c2 * x2;
            }
            Self::Lure { a, b, c, phi, .. } => {
                let n = x.len();
                let drive = -phi.eval(dot(c, x)) + u + d;
                for (r, out) in dx.iter_mut().enumerate().take(n) {
                    *out = dot(&a[r * n..(r + 1) * n], x) + b[r] * drive;
                }
            }
            Self::Family(f) => f.derivative_q(0.0, x, &[u], &[d], dx),
        }
    }

    /// Shortage of passivity σ (docs/model.md#node-plants): ν for Van der Pol (paper §V), `max(0, -min φ')`
    /// for Chua and Lur'e plants (proof of paper Prop. 4); a family's from its Lur'e form
    /// or as stated (NaN when a family's plant states none: see [`Plant::known_sigma`]).
    pub fn sigma(&self) -> f64 {
        self.known_sigma().unwrap_or(f64::NAN)
    }

    /// σ when it is known: always for the older models and Lur'e families, as stated for
    /// an equation plant.
    pub fn known_sigma(&self) -> Option<f64> {
        match self {
            Self::VanDerPol { nu } => Some(*nu),
            Self::Chua { phi, .. } | Self::Lure { phi, .. } => Some(phi.sigma()),
            Self::Family(f) => f.sigma(),
        }
    }

    /// Whether the theory has the plant's Lur'e form (every model but a family's plant with
    /// a stated σ, such as an equation plant).
    pub fn has_lure_form(&self) -> bool {
        match self {
            Self::Family(f) => matches!(f.passivity(), Passivity::Lure { .. }),
            _ => true,
        }
    }

    /// Lur'e form `(A, B, C, φ)` of the plant (paper eq. (LureSystem)); VdP is `A = [0 1; -1 0]`,
    /// `B = [0; 1]`, `C = [0 1]`, `φ(y) = ν (y³/3 - y)` (paper §VI).
    pub fn lure_form(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>, Nonlinearity) {
        match self {
            Self::VanDerPol { nu } => (
                vec![0.0, 1.0, -1.0, 0.0],
                vec![0.0, 1.0],
                vec![0.0, 1.0],
                Nonlinearity::Cubic {
                    c3: nu / 3.0,
                    c1: -nu,
                },
            ),
            Self::Chua { c1, c2, phi } => (
                vec![-c1, *c1, 0.0, 1.0, -1.0, 1.0, 0.0, -c2, 0.0],
                vec![*c1, 0.0, 0.0],
                vec![1.0, 0.0, 0.0],
                // The linear part absorbs the -x1 term, so φ enters unchanged.
                phi.clone(),
            ),
            Self::Lure { a, b, c, phi, .. } => (a.clone(), b.clone(), c.clone(), phi.clone()),
            // Empty for a plant without one (`has_lure_form` is false): φ ≡ 0 on no states.
            Self::Family(f) => match f.passivity() {
                Passivity::Lure { form, .. } => form,
                Passivity::Stated(_) => (
                    Vec::new(),
                    Vec::new(),
                    Vec::new(),
                    Nonlinearity::Cubic { c3: 0.0, c1: 0.0 },
                ),
            },
        }
    }

    /// The storage matrix P of `Φ(x, x') = ½ (x - x')ᵀ P (x - x')` (proof of paper Prop. 5):
    /// I for VdP (paper §VI), `diag(1/c1, 1, 1/c2)` for Chua, the given `p` for Lur'e.
    pub fn storage_matrix(&self) -> Option<Vec<f64>> {
        match self {
            Self::VanDerPol { .. } => Some(vec![1.0, 0.0, 0.0, 1.0]),
            Self::Chua { c1, c2, .. } => {
                Some(vec![1.0 / c1, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0 / c2])
            }
            Self::Lure { p, .. } => p.clone(),
            Self::Family(f) => match f.passivity() {
                Passivity::Lure { storage, .. } => storage,
                Passivity::Stated(_) => None,
            },
        }
    }

    /// Names of the state components: `x1`, `x2`, ... (a family's own names).
    pub fn state_names(&self) -> Vec<String> {
        match self {
            Self::Family(f) => f.state_names(),
            _ => (1..=self.state_dim()).map(|k| format!("x{k}")).collect(),
        }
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
        let plant = Plant::VanDerPol { nu: 1.0 };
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
        let lure = Plant::Lure {
            a,
            b,
            c,
            phi,
            p: None,
        };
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
        let plant = Plant::VanDerPol { nu: 1.3 };
        let (a, b, c, phi) = plant.lure_form();
        let lure = Plant::Lure {
            a,
            b,
            c,
            phi,
            p: None,
        };
        let x = [0.4, -1.7];
        let (mut d1, mut d2) = ([0.0; 2], [0.0; 2]);
        plant.derivative(&x, 0.5, 0.25, &mut d1);
        lure.derivative(&x, 0.5, 0.25, &mut d2);
        assert!((d1[0] - d2[0]).abs() < 1e-12 && (d1[1] - d2[1]).abs() < 1e-12);
        assert_eq!(plant.sigma(), 1.3);
        assert!((Plant::chua_default().sigma() - 8.0 / 7.0).abs() < 1e-15);
    }
}
