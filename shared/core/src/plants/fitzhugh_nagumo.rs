//! The FitzHugh–Nagumo neuron, with the input entering the voltage equation:
//!
//! ```text
//! v̇ = v − v³/3 − w + I + u + d
//! ẇ = ε (v + a − b w)
//! y = v
//! ```
//!
//! A Lur'e system (paper eq. (LureSystem)) plus constants: with φ(v) = v³/3 − v,
//! `ẋ = A x + B (−φ(y) + u + d) + (I, ε a)` for `A = [[0, −1], [ε, −ε b]]`, `B = (1, 0)`,
//! `C = (1, 0)`. σ = max(0, −min φ') = 1, and `P = diag(1, 1/ε)` gives
//! `AᵀP + PA = diag(0, −2b) ≤ 0` (b ≥ 0) and `PB = Cᵀ`; the constants cancel in every
//! difference of two solutions, so they change no incremental property.
//!
//! The derivative is written in the operation order of the SDK example
//! (`examples/custom-plant`) and the Python one (`examples/python-agent/fitzhugh_nagumo.py`):
//! a run with this plant gives their numbers bit for bit.

use super::{Bound, Cx, Family, Passivity, WireError};
use crate::models::Nonlinearity;
use crate::topology::TopologyError;
use crate::topology::raw::{Num, RawInit, S};
use crate::topology::validate::show;

/// `plant = { model = "fitzhugh-nagumo", a, b, eps, current, x0 }`.
#[derive(Clone, Debug, PartialEq)]
pub struct FitzHughNagumo {
    pub a: f64,
    pub b: f64,
    pub eps: f64,
    /// The external current I.
    pub current: f64,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Raw {
    a: Option<S<Num>>,
    b: Option<S<Num>>,
    eps: Option<S<Num>>,
    current: Option<S<Num>>,
    x0: Option<S<RawInit>>,
}

/// The wire form: the four parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Wire {
    pub a: f64,
    pub b: f64,
    pub eps: f64,
    pub current: f64,
}

impl Family for FitzHughNagumo {
    const KEYS: &'static [&'static str] = &["a", "b", "eps", "current", "x0"];
    type Raw = Raw;
    type Wire = Wire;

    /// Defaults are the SDK example's (the classic oscillating regime): a = 0.7, b = 0.8,
    /// ε = 0.08, I = 0.5.
    fn check(raw: &Raw, cx: &Cx<'_>) -> Result<(Self, Vec<f64>), TopologyError> {
        let b = cx.number(&raw.b, "b", Bound::Finite, 0.8)?;
        if b < 0.0 {
            let span = raw.b.as_ref().map_or(cx.table.clone(), |v| v.span());
            return Err(cx.error(
                &span,
                cx.field("b"),
                format!("expected a number >= 0 (σ = 1 needs it), found {}", show(b)),
            ));
        }
        let plant = Self {
            a: cx.number(&raw.a, "a", Bound::Finite, 0.7)?,
            b,
            eps: cx.number(&raw.eps, "eps", Bound::Positive, 0.08)?,
            current: cx.number(&raw.current, "current", Bound::Finite, 0.5)?,
        };
        let x0 = cx.x0(&raw.x0, 2)?;
        Ok((plant, x0))
    }

    fn state_names(&self) -> Vec<String> {
        vec!["v".into(), "w".into()]
    }

    #[inline]
    fn output_q(&self, x: &[f64], y: &mut [f64]) {
        y[0] = x[0];
    }

    #[inline]
    fn derivative_q(&self, _t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        let (v, w) = (x[0], x[1]);
        dx[0] = v - v * v * v / 3.0 - w + self.current + u[0] + d[0];
        dx[1] = self.eps * (v + self.a - self.b * w);
    }

    fn passivity(&self) -> Passivity {
        Passivity::Lure {
            form: (
                vec![0.0, -1.0, self.eps, -self.eps * self.b],
                vec![1.0, 0.0],
                vec![1.0, 0.0],
                Nonlinearity::Cubic {
                    c3: 1.0 / 3.0,
                    c1: -1.0,
                },
            ),
            storage: Some(vec![1.0, 0.0, 0.0, 1.0 / self.eps]),
        }
    }

    fn describe(&self) -> String {
        format!(
            "fitzhugh-nagumo (a = {}, b = {}, ε = {}, I = {})",
            show(self.a),
            show(self.b),
            show(self.eps),
            show(self.current)
        )
    }

    fn to_wire(&self) -> Wire {
        Wire {
            a: self.a,
            b: self.b,
            eps: self.eps,
            current: self.current,
        }
    }

    fn from_wire(w: Wire) -> Result<Self, WireError> {
        Ok(Self {
            a: w.a,
            b: w.b,
            eps: w.eps,
            current: w.current,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::Plant;
    use crate::plants::Builtin;
    use crate::theory::lure_check;

    fn fhn() -> FitzHughNagumo {
        FitzHughNagumo {
            a: 0.7,
            b: 0.8,
            eps: 0.08,
            current: 0.5,
        }
    }

    #[test]
    fn the_lure_form_reproduces_the_equations_up_to_the_constants() {
        let m = fhn();
        let Passivity::Lure {
            form: (a, b, c, phi),
            ..
        } = m.passivity()
        else {
            panic!("a Lur'e system");
        };
        let x = [0.4, -1.3];
        let (u, d) = (0.2, -0.05);
        let mut dx = [0.0; 2];
        m.derivative_q(0.0, &x, &[u], &[d], &mut dx);
        let y = c[0] * x[0] + c[1] * x[1];
        let drive = -phi.eval(y) + u + d;
        let lure = [
            a[0] * x[0] + a[1] * x[1] + b[0] * drive + m.current,
            a[2] * x[0] + a[3] * x[1] + b[1] * drive + m.eps * m.a,
        ];
        assert!((dx[0] - lure[0]).abs() < 1e-12 && (dx[1] - lure[1]).abs() < 1e-12);
    }

    #[test]
    fn sigma_is_one_and_the_certificate_holds() {
        let plant = Plant::Family(Builtin::FitzHughNagumo(fhn()));
        assert_eq!(plant.sigma(), 1.0);
        let lc = lure_check(&plant).expect("P is known");
        assert!(lc.holds(), "{lc:?}");
        // AᵀP + PA = diag(0, −2b): its largest eigenvalue is 0 (up to rounding of ε · 1/ε).
        assert!(lc.max_eig.abs() < 1e-15, "{lc:?}");
        let bad = Plant::Family(Builtin::FitzHughNagumo(FitzHughNagumo { b: -0.5, ..fhn() }));
        assert!(!lure_check(&bad).unwrap().lmi_holds);
    }
}
