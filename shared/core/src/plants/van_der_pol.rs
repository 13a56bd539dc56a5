//! The Van der Pol oscillator in the paper's Liénard form (paper eq. (VanDerPol)):
//!
//! ```text
//! ẋ1 = x2
//! ẋ2 = −x1 + ν (x2 − x2³/3) + u + d
//! y  = x2
//! ```
//!
//! A Lur'e system with `A = [0 1; −1 0]`, `B = C = (0, 1)` and `φ(y) = ν (y³/3 − y)`
//! (paper §VI), so σ = ν and `P = I` certifies it.

use super::{Cx, Family, Passivity, WireError, short_number};
use crate::models::Nonlinearity;
use crate::topology::TopologyError;
use crate::topology::raw::{Num, RawInit, S};
use crate::topology::validate::Want;

/// `plant = { model = "van-der-pol", nu, x0 }`.
#[derive(Clone, Debug, PartialEq)]
pub struct VanDerPol {
    pub nu: f64,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Raw {
    nu: Option<S<Num>>,
    x0: Option<S<RawInit>>,
}

/// The wire form: ν.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Wire {
    pub nu: f64,
}

impl Family for VanDerPol {
    const KEYS: &'static [&'static str] = &["nu", "x0"];
    const SHARES_KEYS: bool = true;
    type Raw = Raw;
    type Wire = Wire;

    /// ν defaults to 1.
    fn check(raw: &Raw, cx: &Cx<'_>) -> Result<(Self, Vec<f64>), TopologyError> {
        let plant = Self {
            nu: cx
                .checker
                .opt_num(&raw.nu, &cx.field("nu"), Want::Positive, 1.0)?,
        };
        let x0 = cx.x0(&raw.x0, 2)?;
        Ok((plant, x0))
    }

    fn state_names(&self) -> Vec<String> {
        vec!["x1".into(), "x2".into()]
    }

    fn state_dim(&self) -> usize {
        2
    }

    #[inline]
    fn output_q(&self, x: &[f64], y: &mut [f64]) {
        y[0] = x[1];
    }

    #[inline]
    fn derivative_q(&self, _t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        let (x1, x2) = (x[0], x[1]);
        let (u, d) = (u[0], d[0]);
        dx[0] = x2;
        dx[1] = -x1 + self.nu * (x2 - x2 * x2 * x2 / 3.0) + u + d;
    }

    fn passivity(&self) -> Passivity {
        let nu = self.nu;
        Passivity::Lure {
            form: (
                vec![0.0, 1.0, -1.0, 0.0],
                vec![0.0, 1.0],
                vec![0.0, 1.0],
                Nonlinearity::Cubic {
                    c3: nu / 3.0,
                    c1: -nu,
                },
            ),
            storage: Some(vec![1.0, 0.0, 0.0, 1.0]),
        }
    }

    /// ν itself (paper §V), whatever its sign.
    fn sigma(&self) -> Option<f64> {
        Some(self.nu)
    }

    fn describe(&self) -> String {
        format!("van-der-pol (ν = {})", short_number(self.nu))
    }

    fn to_wire(&self) -> Wire {
        Wire { nu: self.nu }
    }

    fn from_wire(w: Wire) -> Result<Self, WireError> {
        Ok(Self { nu: w.nu })
    }
}
