//! Classic fourth-order Runge–Kutta with fixed step h, written per state component so that a
//! participant advancing its own slice of X computes exactly the numbers a single-process RK4
//! over the whole X would:
//!
//! ```text
//! K1 = F(X), K2 = F(X + h/2 K1), K3 = F(X + h/2 K2), K4 = F(X + h K3)
//! X+ = X + h/6 (K1 + 2 K2 + 2 K3 + K4)
//! ```

/// Number of stages per step.
pub const STAGES: usize = 4;

/// Offset of stage `s` (1-based) inside the step, as a fraction of h: 0, ½, ½, 1.
pub const STAGE_TIME: [f64; STAGES] = [0.0, 0.5, 0.5, 1.0];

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
pub fn commit(x: &mut [f64], k: &[Vec<f64>; STAGES], h: f64) {
    let c = h / 6.0;
    for (i, xi) in x.iter_mut().enumerate() {
        *xi += c * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
    }
}

/// Per-participant RK4 workspace: the committed state, the current stage state and the four
/// stage derivatives, allocated once.
#[derive(Clone, Debug)]
pub struct Workspace {
    pub x: Vec<f64>,
    pub stage_x: Vec<f64>,
    pub k: [Vec<f64>; STAGES],
}

impl Workspace {
    pub fn new(x0: &[f64]) -> Self {
        let n = x0.len();
        Self {
            x: x0.to_vec(),
            stage_x: x0.to_vec(),
            k: std::array::from_fn(|_| vec![0.0; n]),
        }
    }

    /// After `K_s` is in `k[s-1]`: form the state of stage `s+1`, or commit after stage 4
    /// (the stage state then holds the new committed state, i.e. stage 1 of the next step).
    #[inline]
    pub fn advance(&mut self, stage: usize, h: f64) {
        if stage < STAGES {
            stage_state(&self.x, &self.k[stage - 1], stage + 1, h, &mut self.stage_x);
        } else {
            commit(&mut self.x, &self.k, h);
            self.stage_x.copy_from_slice(&self.x);
        }
    }
}

/// One RK4 step of `ẋ = f(x)` for a single system (used by model tests and examples).
pub fn step(x: &mut [f64], h: f64, mut f: impl FnMut(&[f64], &mut [f64])) {
    let mut ws = Workspace::new(x);
    for stage in 1..=STAGES {
        f(&ws.stage_x.clone(), &mut ws.k[stage - 1]);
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
