//! Static nonlinearities φ of Lur'e plants (paper eq. (LureSystem), Fig. 4 and Fig. 5).

/// A scalar nonlinearity φ: R → R in the feedback path of a Lur'e plant.
#[derive(Clone, Debug, PartialEq)]
pub enum Nonlinearity {
    /// `φ(τ) = c3 τ³ + c1 τ`; Van der Pol is `c3 = ν/3`, `c1 = -ν` (paper eq. (VanDerPol)).
    Cubic { c3: f64, c1: f64 },
    /// Odd, continuous, piecewise linear: slope `slopes[0]` on `|τ| < breakpoints[0]`,
    /// `slopes[k]` between `breakpoints[k-1]` and `breakpoints[k]`, the last slope beyond the
    /// last breakpoint. Chua's φ (paper Fig. 5) is `slopes = [z0, z1, z2]`,
    /// `breakpoints = [τb, τ*]`.
    PiecewiseLinear {
        slopes: Vec<f64>,
        breakpoints: Vec<f64>,
    },
}

impl Nonlinearity {
    /// Chua's φ of paper Fig. 5 with an outer segment (docs/model.md#chuas-circuit).
    pub fn chua(z0: f64, z1: f64, z2: f64, tau_b: f64, tau_star: f64) -> Self {
        Self::PiecewiseLinear {
            slopes: vec![z0, z1, z2],
            breakpoints: vec![tau_b, tau_star],
        }
    }

    /// φ(τ).
    #[inline]
    pub fn eval(&self, tau: f64) -> f64 {
        match self {
            Self::Cubic { c3, c1 } => c3 * tau * tau * tau + c1 * tau,
            Self::PiecewiseLinear {
                slopes,
                breakpoints,
            } => {
                let a = tau.abs();
                let mut value = 0.0;
                let mut start = 0.0;
                for (k, &slope) in slopes.iter().enumerate() {
                    let end = breakpoints.get(k).copied().unwrap_or(f64::INFINITY);
                    if a <= end {
                        value += slope * (a - start);
                        break;
                    }
                    value += slope * (end - start);
                    start = end;
                }
                // Odd by construction: φ(-τ) = -φ(τ) bit for bit.
                if tau < 0.0 { -value } else { value }
            }
        }
    }

    /// The smallest slope of φ over R (the infimum of φ').
    pub fn min_slope(&self) -> f64 {
        match self {
            // φ'(τ) = 3 c3 τ² + c1 ≥ c1 when c3 ≥ 0; unbounded below otherwise.
            Self::Cubic { c3, c1 } => {
                if *c3 >= 0.0 {
                    *c1
                } else {
                    f64::NEG_INFINITY
                }
            }
            Self::PiecewiseLinear { slopes, .. } => {
                slopes.iter().copied().fold(f64::INFINITY, f64::min)
            }
        }
    }

    /// Shortage of passivity σ contributed by φ: `-(y - y')(φ(y) - φ(y')) ≤ σ (y - y')²` holds
    /// for all y, y' exactly when φ' ≥ -σ, so `σ = max(0, -min φ')` (proof of paper Prop. 4;
    /// this is the tight constant, never larger than Prop. 4's Lipschitz bound).
    pub fn sigma(&self) -> f64 {
        (-self.min_slope()).max(0.0)
    }

    /// Whether φ(τ) → ±∞ as τ → ±∞ and φ is eventually increasing (Prop. 4's hypotheses).
    pub fn is_eventually_increasing(&self) -> bool {
        match self {
            Self::Cubic { c3, c1 } => *c3 > 0.0 || (*c3 == 0.0 && *c1 > 0.0),
            Self::PiecewiseLinear { slopes, .. } => slopes.last().is_some_and(|s| *s > 0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chua() -> Nonlinearity {
        Nonlinearity::chua(-8.0 / 7.0, -5.0 / 7.0, 5.0, 1.0, 5.0)
    }

    #[test]
    fn chua_phi_is_odd_and_continuous() {
        let phi = chua();
        for k in -800..=800 {
            let t = k as f64 * 0.01;
            assert_eq!(phi.eval(-t), -phi.eval(t), "odd at {t}");
        }
        for &b in &[1.0, 5.0] {
            let left = phi.eval(b - 1e-9);
            let right = phi.eval(b + 1e-9);
            assert!((left - right).abs() < 1e-7, "continuous at {b}");
        }
        assert_eq!(phi.eval(0.0), 0.0);
        assert!((phi.eval(1.0) - (-8.0 / 7.0)).abs() < 1e-15);
        assert!((phi.eval(5.0) - (-8.0 / 7.0 - 4.0 * 5.0 / 7.0)).abs() < 1e-14);
        assert!((phi.eval(6.0) - (-8.0 / 7.0 - 20.0 / 7.0 + 5.0)).abs() < 1e-14);
    }

    #[test]
    fn sigma_values() {
        assert!((chua().sigma() - 8.0 / 7.0).abs() < 1e-15);
        let vdp = Nonlinearity::Cubic {
            c3: 1.0 / 3.0,
            c1: -1.0,
        };
        assert_eq!(vdp.sigma(), 1.0);
        assert_eq!(Nonlinearity::Cubic { c3: 1.0, c1: 2.0 }.sigma(), 0.0);
        assert!(chua().is_eventually_increasing());
    }

    #[test]
    fn sigma_bounds_incremental_shortage() {
        // -(y - y')(φ(y) - φ(y')) ≤ σ (y - y')² on a grid: the defining inequality.
        for phi in [chua(), Nonlinearity::Cubic { c3: 0.5, c1: -2.0 }] {
            let s = phi.sigma();
            for a in -60..=60 {
                for b in -60..=60 {
                    let (y, yp) = (a as f64 * 0.13, b as f64 * 0.11);
                    let lhs = -(y - yp) * (phi.eval(y) - phi.eval(yp));
                    assert!(lhs <= s * (y - yp).powi(2) + 1e-9);
                }
            }
        }
    }
}
