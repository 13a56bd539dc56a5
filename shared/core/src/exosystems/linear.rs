//! `exosystem = { model = "linear", s, r, w0 }`: a general linear `ẇ = S w`, `d = R w`
//! (paper eq. (Exosystem)) with `S + Sᵀ ≤ 0`, the dissipation condition of eq.
//! (Exosystem_Dissipation) for a linear `s`. `r` is a row (q = 1) or a q×m matrix.

use super::{Cx, Family};
use crate::models::Exosystem;
use crate::topology::TopologyError;
use crate::topology::raw::RawExosystem;
use crate::topology::validate::show;

pub(crate) struct Linear;

impl Family for Linear {
    const MODEL: &'static str = "linear";

    fn keys(_q: usize) -> &'static [&'static str] {
        &["s", "r", "w0"]
    }

    /// m comes from `r`; `s` must be m×m and dissipative.
    fn check(raw: &RawExosystem, cx: &Cx<'_>) -> Result<Exosystem, TopologyError> {
        let (checker, q) = (cx.checker, cx.q);
        let f = |key: &str| cx.field(key);
        let Some(r_raw) = &raw.r else {
            return Err(cx.missing("r", "the output row R, m numbers"));
        };
        // `r`: a row (q = 1) or a q×m matrix (paper: R_i ∈ ℝ^{q×m_i}).
        let (r_shape, r) = checker.vec_or_mat(r_raw, &f("r"))?;
        let m = match r_shape {
            None if q > 1 => {
                return Err(checker.err(
                    &r_raw.span(),
                    f("r"),
                    format!(
                        "expected a {}×m matrix (q = {}, the plant's output dimension), found a vector",
                        q, q
                    ),
                ));
            }
            None => r.len(),
            Some((rows, _)) if rows != q => {
                return Err(checker.err(
                    &r_raw.span(),
                    f("r"),
                    format!(
                        "expected {} row{} (q = {}, the plant's output dimension), found {rows}",
                        q,
                        if q == 1 { "" } else { "s" },
                        q
                    ),
                ));
            }
            Some((_, cols)) => cols,
        };
        if m == 0 {
            return Err(checker.err(
                &r_raw.span(),
                f("r"),
                "expected at least one number (m >= 1), found 0",
            ));
        }
        let Some(s_raw) = &raw.s else {
            return Err(cx.missing("s", &format!("the {m}×{m} matrix S")));
        };
        let (_, s) = checker.matrix(
            s_raw,
            &f("s"),
            m,
            Some(m),
            &format!("m = {m}, the length of `r`"),
        )?;
        // Dissipativity is scale invariant; scaling keeps S + Sᵀ finite.
        let scale = s.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        if scale > 0.0 {
            let scaled = Exosystem::linear_q(m, s.iter().map(|v| v / scale).collect(), r.clone());
            if !scaled.is_dissipative() {
                return Err(checker.err(
                    &s_raw.span(),
                    f("s"),
                    format!(
                        "S + Sᵀ must be negative semidefinite (largest eigenvalue of the symmetric part is {})",
                        show(scaled.dissipation_margin() * scale)
                    ),
                ));
            }
        }
        Ok(Exosystem::linear_q(m, s, r))
    }
}
