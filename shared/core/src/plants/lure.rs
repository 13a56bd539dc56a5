//! A general Lur'e plant (paper eq. (LureSystem)) with q output channels:
//!
//! ```text
//! ẋ = A x + B (−φ(C x) + u + d)
//! y = C x
//! ```
//!
//! φ acts on each output channel. `a` is n×n row-major, `b` n×q and `c` q×n row-major (for
//! q = 1 both are plain length-n vectors); the optional storage matrix `p` (n×n, symmetric
//! positive definite) is what `coordinator check` verifies `AᵀP + PA ≤ 0`, `PB = Cᵀ` with.

use super::phi::{self, numbers};
use super::{Cx, Family, Passivity, WireError};
use crate::models::Nonlinearity;
use crate::models::plant::{MAX_STACK_Q, dot};
use crate::topology::TopologyError;
use crate::topology::raw::{Matrix, RawInit, S, VecOrMat};
use crate::topology::validate::{Checker, show};

/// `plant = { model = "lure", a, b, c, phi, p, x0 }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Lure {
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub c: Vec<f64>,
    pub phi: Nonlinearity,
    /// The storage matrix, used only by checks and diagnostics.
    pub p: Option<Vec<f64>>,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Raw {
    a: Option<Matrix>,
    b: Option<VecOrMat>,
    c: Option<VecOrMat>,
    phi: Option<S<phi::Raw>>,
    p: Option<Matrix>,
    x0: Option<S<RawInit>>,
}

/// The wire form: the matrices, row-major, and φ.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Wire {
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub c: Vec<f64>,
    pub phi: phi::Wire,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p: Option<Vec<f64>>,
}

impl Family for Lure {
    const KEYS: &'static [&'static str] = &["a", "b", "c", "phi", "p", "x0"];
    const SHARES_KEYS: bool = true;
    type Raw = Raw;
    type Wire = Wire;

    /// n and q come from `b` (a vector: q = 1; a matrix: n×q); `a`, `c` and `p` must fit them.
    fn check(raw: &Raw, cx: &Cx<'_>) -> Result<(Self, Vec<f64>), TopologyError> {
        let checker = cx.checker;
        let f = |key: &str| cx.field(key);
        let Some(b_raw) = &raw.b else {
            return Err(cx.missing("b", "the input vector B, n numbers"));
        };
        // `b`: a vector (n numbers, q = 1) or an n×q matrix (paper: B_p ∈ ℝ^{n×q}).
        let (b_shape, b) = checker.vec_or_mat(b_raw, &f("b"))?;
        let (n, q) = b_shape.unwrap_or((b.len(), 1));
        if n == 0 {
            return Err(cx.error(
                &b_raw.span(),
                f("b"),
                "expected at least one number (n >= 1), found 0",
            ));
        }
        let dim = if b_shape.is_some() {
            format!("n = {n}, the rows of `b`")
        } else {
            format!("n = {n}, the length of `b`")
        };
        let Some(a_raw) = &raw.a else {
            return Err(cx.missing("a", &format!("the {n}×{n} matrix A")));
        };
        let (_, a) = checker.matrix(a_raw, &f("a"), n, Some(n), &dim)?;
        let Some(c_raw) = &raw.c else {
            let what = if q == 1 {
                format!("the output vector C, {n} numbers")
            } else {
                format!("the {q}×{n} output matrix C")
            };
            return Err(cx.missing("c", &what));
        };
        // `c`: a vector (q = 1) or a q×n matrix (paper: C ∈ ℝ^{q×n}).
        let (c_shape, c) = checker.vec_or_mat(c_raw, &f("c"))?;
        match c_shape {
            None if q == 1 && c.len() != n => {
                return Err(cx.error(
                    &c_raw.span(),
                    f("c"),
                    format!(
                        "expected {n} number{} ({dim}), found {}",
                        if n == 1 { "" } else { "s" },
                        c.len()
                    ),
                ));
            }
            None if q > 1 => {
                return Err(cx.error(
                    &c_raw.span(),
                    f("c"),
                    format!(
                        "expected a {q}×{n} matrix (q = {q}, the columns of `b`; {dim}), found a vector"
                    ),
                ));
            }
            Some((rows, cols)) if rows != q || cols != n => {
                return Err(cx.error(
                    &c_raw.span(),
                    f("c"),
                    format!(
                        "expected a {q}×{n} matrix (q = {q}, the columns of `b`; {dim}), found {rows}×{cols}"
                    ),
                ));
            }
            _ => {}
        }
        let Some(phi_raw) = &raw.phi else {
            return Err(cx.missing(
                "phi",
                "`phi = { kind = \"cubic\", c3, c1 }` or `{ kind = \"piecewise-linear\", slopes, breakpoints }`",
            ));
        };
        let phi = phi::check(checker, phi_raw, &f("phi"))?;
        let p = match &raw.p {
            Some(p_raw) => Some(storage_matrix(checker, p_raw, &f("p"), n, &dim)?),
            None => None,
        };
        let x0 = cx.x0(&raw.x0, n)?;
        Ok((Self { a, b, c, phi, p }, x0))
    }

    fn state_names(&self) -> Vec<String> {
        (1..=self.state_dim()).map(|k| format!("x{k}")).collect()
    }

    fn state_dim(&self) -> usize {
        self.a.len().isqrt()
    }

    fn outputs(&self) -> usize {
        self.c.len() / self.a.len().isqrt().max(1)
    }

    /// Row k of `C x` into `y[k]`.
    #[inline]
    fn output_q(&self, x: &[f64], y: &mut [f64]) {
        let n = x.len();
        for (k, out) in y.iter_mut().enumerate() {
            *out = dot(&self.c[k * n..(k + 1) * n], x);
        }
    }

    /// With q = 1 the scalar form `A x + b (−φ(c·x) + u + d)`; with q > 1 the drive of each
    /// channel first, then `A x + B drive` row by row (the sum over channels started from its
    /// first term, so that q = 1 would give the same numbers).
    #[inline]
    fn derivative_q(&self, _t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        let (a, b, c, phi) = (&self.a, &self.b, &self.c, &self.phi);
        let n = x.len();
        if u.len() <= 1 {
            let drive = -phi.eval(dot(c, x)) + u[0] + d[0];
            for (r, out) in dx.iter_mut().enumerate().take(n) {
                *out = dot(&a[r * n..(r + 1) * n], x) + b[r] * drive;
            }
            return;
        }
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
            let mut acc = brow[0] * drive[0];
            for k in 1..q {
                acc += brow[k] * drive[k];
            }
            *out = dot(&a[r * n..(r + 1) * n], x) + acc;
        }
    }

    fn passivity(&self) -> Passivity {
        Passivity::Lure {
            form: (
                self.a.clone(),
                self.b.clone(),
                self.c.clone(),
                self.phi.clone(),
            ),
            storage: self.p.clone(),
        }
    }

    fn describe(&self) -> String {
        if self.outputs() > 1 {
            format!("lure (n = {}, q = {})", self.state_dim(), self.outputs())
        } else {
            format!("lure (n = {})", self.b.len())
        }
    }

    fn to_wire(&self) -> Wire {
        Wire {
            a: self.a.clone(),
            b: self.b.clone(),
            c: self.c.clone(),
            phi: (&self.phi).into(),
            p: self.p.clone(),
        }
    }

    /// The matrices checked against the dimensions they imply: n from A (n×n), q from B
    /// (n×q), C q×n (q = 1: vectors), P n×n.
    fn from_wire(w: Wire) -> Result<Self, WireError> {
        let Wire { a, b, c, phi, p } = w;
        let n = a.len().isqrt();
        numbers("plant.a", n * n, a.len())?;
        let q = b.len().checked_div(n).map_or(0, |q| q.max(1));
        numbers("plant.b", n * q, b.len())?;
        numbers("plant.c", q * n, c.len())?;
        if let Some(p) = &p {
            numbers("plant.p", n * n, p.len())?;
        }
        Ok(Self {
            a,
            b,
            c,
            phi: phi.try_into()?,
            p,
        })
    }
}

/// Lur'e `p`: symmetric (relative tol 1e-12) and positive definite.
fn storage_matrix(
    checker: &Checker<'_>,
    raw: &Matrix,
    field: &str,
    n: usize,
    dim: &str,
) -> Result<Vec<f64>, TopologyError> {
    let (_, p) = checker.matrix(raw, field, n, Some(n), dim)?;
    let scale = p.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    for r in 0..n {
        for c in r + 1..n {
            if (p[r * n + c] - p[c * n + r]).abs() > 1e-12 * scale {
                return Err(checker.err(
                    &raw.get_ref()[c].get_ref()[r].span(),
                    format!("{field}[{}][{}]", c + 1, r + 1),
                    format!(
                        "expected a symmetric matrix: p[{}][{}] = {} but p[{}][{}] = {}",
                        c + 1,
                        r + 1,
                        show(p[c * n + r]),
                        r + 1,
                        c + 1,
                        show(p[r * n + c])
                    ),
                ));
            }
        }
    }
    // Scaled by the largest entry so extreme magnitudes cannot overflow the eigen solver.
    let min_eig = if scale > 0.0 {
        let m =
            nalgebra::DMatrix::from_fn(n, n, |r, c| 0.5 * (p[r * n + c] + p[c * n + r]) / scale);
        m.symmetric_eigenvalues()
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            * scale
    } else {
        0.0
    };
    if min_eig.is_nan() || min_eig <= 0.0 {
        return Err(checker.err(
            &raw.span(),
            field,
            format!(
                "expected a positive definite matrix, found smallest eigenvalue {}",
                show(min_eig)
            ),
        ));
    }
    Ok(p)
}
