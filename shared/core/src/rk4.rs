//! Classic fourth-order Runge–Kutta with fixed step h, written per state component so that a
//! participant advancing its own slice of X computes exactly the numbers a single-process RK4
//! over the whole X would:
//!
//! ```text
//! K1 = F(X), K2 = F(X + h/2 K1), K3 = F(X + h/2 K2), K4 = F(X + h K3)
//! X+ = X + h/6 (K1 + 2 K2 + 2 K3 + K4)
//! ```

use crate::integrator::Integrator;

/// Number of stages per step.
pub const STAGES: usize = 4;

/// Offset of stage `s` (1-based) inside the step, as a fraction of h: 0, ½, ½, 1.
pub const STAGE_TIME: [f64; STAGES] = [0.0, 0.5, 0.5, 1.0];

/// The classic RK4 tableau: cosync's integrator.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Rk4;

impl Integrator for Rk4 {
    #[inline]
    fn stages(&self) -> u32 {
        STAGES as u32
    }

    #[inline]
    fn offset(&self, stage: u32) -> f64 {
        STAGE_TIME[stage as usize - 1]
    }

    #[inline]
    fn stage_state(&self, x: &[f64], k: &[Vec<f64>], next: u32, h: f64, out: &mut [f64]) {
        stage_state(x, &k[next as usize - 2], next as usize, h, out);
    }

    #[inline]
    fn commit(&self, x: &mut [f64], k: &[Vec<f64>], h: f64) {
        commit(x, k, h);
    }
}

/// Stage state `X_s = X + c_s h K_{s-1}` for `s` in 2..=4, written into `out`.
#[inline]
pub fn stage_state(x: &[f64], k_prev: &[f64], stage: usize, h: f64, out: &mut [f64]) {
    let c = match stage {
        2 | 3 => h / 2.0,
        4 => h,
        _ => panic!("stage_state: stage {stage} has no predecessor"),
    };
    for ((o, xi), ki) in out.iter_mut().zip(x).zip(k_prev) {
        *o = xi + c * ki;
    }
}

/// The RK4 update `X ← X + h/6 (K1 + 2 K2 + 2 K3 + K4)`.
#[inline]
pub fn commit(x: &mut [f64], k: &[Vec<f64>], h: f64) {
    let c = h / 6.0;
    let (k1, k2, k3, k4) = (&k[0], &k[1], &k[2], &k[3]);
    for (i, xi) in x.iter_mut().enumerate() {
        *xi += c * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// Per-participant RK4 workspace.
pub type Workspace = crate::integrator::Workspace<Rk4>;

/// One RK4 step of `ẋ = f(x)` for a single system (used by model tests and examples).
pub fn step(x: &mut [f64], h: f64, mut f: impl FnMut(&[f64], &mut [f64])) {
    let mut ws = Workspace::new(Rk4, x);
    for stage in 1..=Rk4.stages() {
        f(&ws.stage_x.clone(), &mut ws.k[stage as usize - 1]);
        ws.advance(stage, h);
    }
    x.copy_from_slice(&ws.x);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ẋ = A x with A = [0 1; -2 -0.3]: the global error of RK4 shrinks as h⁴.
    #[test]
    fn order_four_on_a_linear_system() {
        let f = |x: &[f64], dx: &mut [f64]| {
            dx[0] = x[1];
            dx[1] = -2.0 * x[0] - 0.3 * x[1];
        };
        let exact = |t: f64| {
            // Reference with a much smaller step.
            let mut x = vec![1.0, 0.0];
            let n = (t / 1e-4).round() as usize;
            for _ in 0..n {
                step(&mut x, 1e-4, f);
            }
            x
        };
        let t = 2.0;
        let reference = exact(t);
        let err = |h: f64| {
            let mut x = vec![1.0, 0.0];
            for _ in 0..(t / h).round() as usize {
                step(&mut x, h, f);
            }
            ((x[0] - reference[0]).powi(2) + (x[1] - reference[1]).powi(2)).sqrt()
        };
        let (e1, e2) = (err(0.1), err(0.05));
        let order = (e1 / e2).log2();
        assert!((order - 4.0).abs() < 0.2, "observed order {order}");
    }

    #[test]
    fn exponential_decay_matches_taylor_polynomial() {
        // For ẋ = λx one RK4 step multiplies by 1 + z + z²/2 + z³/6 + z⁴/24, z = λh.
        let (lambda, h) = (-0.7, 0.1);
        let mut x = vec![1.0];
        step(&mut x, h, |s, d| d[0] = lambda * s[0]);
        let z: f64 = lambda * h;
        let expected = 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
        assert!((x[0] - expected).abs() < 1e-15);
    }
}
