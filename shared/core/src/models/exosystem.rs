//! Exosystems (disturbance generators), paper eq. (Exosystem): `ẇ = s(w)`, `d = R w`, with
//! `s(0) = 0` and `(w - w')ᵀ (s(w) - s(w')) ≤ 0` (eq. (Exosystem_Dissipation)). All built-ins
//! are linear, `s(w) = S w`, for which the condition is `S + Sᵀ ≤ 0`.

use super::plant::dot;

/// A linear exosystem `ẇ = S w`, `d = R w` with `w ∈ R^m` and `d ∈ R^q`, `R ∈ R^{q×m}`
/// (paper eq. (Exosystem); q = 1 in the paper's examples).
#[derive(Clone, Debug, PartialEq)]
pub struct Exosystem {
    /// Dimension m.
    pub m: usize,
    /// S, m×m row-major.
    pub s: Vec<f64>,
    /// R, q×m row-major (1×m: scalar d).
    pub r: Vec<f64>,
}

impl Exosystem {
    /// Constant disturbance: `ẇ = 0`, `d = w` (paper eq. (VanDerPol_Disturbance), i = 1, 2).
    pub fn constant() -> Self {
        Self {
            m: 1,
            s: vec![0.0],
            r: vec![1.0],
        }
    }

    /// Harmonic of frequency ω: `S = [0 ω; -ω 0]`, `R = [1 0]` (eq. (VanDerPol_Disturbance)).
    pub fn harmonic(omega: f64) -> Self {
        Self {
            m: 2,
            s: vec![0.0, omega, -omega, 0.0],
            r: vec![1.0, 0.0],
        }
    }

    /// General linear `ẇ = S w`, `d = R w` with a 1×m row R.
    pub fn linear(s: Vec<f64>, r: Vec<f64>) -> Self {
        Self { m: r.len(), s, r }
    }

    /// General linear `ẇ = S w`, `d = R w` with R q×m (row-major, `m` columns).
    pub fn linear_q(m: usize, s: Vec<f64>, r: Vec<f64>) -> Self {
        Self { m, s, r }
    }

    /// This exosystem disturbing only output channel `channel` (0-based) of `q`: `R` becomes
    /// the q×m matrix whose row `channel` is the 1×m row and whose other rows are zero.
    pub fn on_channel(self, q: usize, channel: usize) -> Self {
        if q == 1 {
            return self;
        }
        let m = self.m;
        let mut r = vec![0.0; q * m];
        r[channel * m..(channel + 1) * m].copy_from_slice(&self.r[..m]);
        Self { m, s: self.s, r }
    }

    /// Disturbance dimension q (the rows of R).
    pub fn q(&self) -> usize {
        self.r.len() / self.m.max(1)
    }

    /// `d = R w` for any q, into `d` (length q).
    #[inline]
    pub fn output_into(&self, w: &[f64], d: &mut [f64]) {
        let m = self.m;
        for (k, out) in d.iter_mut().enumerate() {
            *out = dot(&self.r[k * m..(k + 1) * m], w);
        }
    }

    /// `dξ -= Rᵀ ρ` (the internal model's input of eq. (ContrAtNode_IntModel)) for
    /// `ρ ∈ R^q`: component k subtracts `Σ_c R[c][k] ρ_c`, a sum started from its first
    /// term, so that q = 1 is exactly `dξ_k -= R[k] ρ`.
    #[inline]
    pub fn sub_rt(&self, rho: &[f64], dxi: &mut [f64]) {
        let m = self.m;
        for (k, dz) in dxi.iter_mut().enumerate().take(m) {
            let mut acc = self.r[k] * rho[0];
            for (c, rc) in rho.iter().enumerate().skip(1) {
                acc += self.r[c * m + k] * rc;
            }
            *dz -= acc;
        }
    }

    /// `s(w) = S w` into `dw`.
    #[inline]
    pub fn field(&self, w: &[f64], dw: &mut [f64]) {
        let m = self.m;
        for (row, out) in dw.iter_mut().enumerate().take(m) {
            *out = dot(&self.s[row * m..(row + 1) * m], w);
        }
    }

    /// `d = R w`.
    #[inline]
    pub fn output(&self, w: &[f64]) -> f64 {
        dot(&self.r, w)
    }

    /// Largest eigenvalue of the symmetric part `(S + Sᵀ)/2`; ≤ 0 means eq.
    /// (Exosystem_Dissipation) holds.
    pub fn dissipation_margin(&self) -> f64 {
        let m = self.m;
        let sym =
            nalgebra::DMatrix::from_fn(m, m, |i, j| 0.5 * (self.s[i * m + j] + self.s[j * m + i]));
        sym.symmetric_eigenvalues()
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Whether `S + Sᵀ ≤ 0` (with a relative tolerance for rounding).
    pub fn is_dissipative(&self) -> bool {
        let scale = self.s.iter().fold(1.0_f64, |a, v| a.max(v.abs()));
        self.dissipation_margin() <= 1e-12 * scale
    }
}

/// The stacked exosystem field `s(ζ) = [s_1(ζ¹); …; s_N(ζᴺ)]` of Theorem 2 (paper eq.
/// (ContrAtEdge_IntModel)); each block is one node's exosystem, in node order.
#[derive(Clone, Debug, PartialEq)]
pub struct StackedExosystem {
    pub blocks: Vec<Exosystem>,
}

impl StackedExosystem {
    /// Total dimension m = Σ m_i.
    pub fn dim(&self) -> usize {
        self.blocks.iter().map(|b| b.m).sum()
    }

    /// `s(ζ)` into `dz`.
    #[inline]
    pub fn field(&self, z: &[f64], dz: &mut [f64]) {
        let mut off = 0;
        for b in &self.blocks {
            b.field(&z[off..off + b.m], &mut dz[off..off + b.m]);
            off += b.m;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_ins_are_dissipative() {
        assert!(Exosystem::constant().is_dissipative());
        assert!(Exosystem::harmonic(1.0).is_dissipative());
        assert!(Exosystem::linear(vec![-1.0, 2.0, -2.0, -0.5], vec![1.0, 1.0]).is_dissipative());
        assert!(!Exosystem::linear(vec![0.1, 0.0, 0.0, -1.0], vec![1.0, 0.0]).is_dissipative());
    }

    #[test]
    fn harmonic_field_and_output() {
        let e = Exosystem::harmonic(2.0);
        let mut dw = [0.0; 2];
        e.field(&[1.0, 3.0], &mut dw);
        assert_eq!(dw, [6.0, -2.0]);
        assert_eq!(e.output(&[1.5, 3.0]), 1.5);
    }
}
