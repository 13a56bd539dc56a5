//! Chua's circuit (paper eq. (ChuaCircuit)), with φ of paper Fig. 5 extended by an outer
//! segment (docs/model.md#chuas-circuit):
//!
//! ```text
//! ẋ1 = c1 (x2 − x1 − φ(x1) + u + d)
//! ẋ2 = x1 − x2 + x3
//! ẋ3 = −c2 x2
//! y  = x1
//! ```
//!
//! A Lur'e system whose linear part absorbs the −x1 term, certified by
//! `P = diag(1/c1, 1, 1/c2)`; σ = max(0, −min φ').

use super::{Cx, Family, Passivity, WireError, phi, short_number};
use crate::models::Nonlinearity;
use crate::topology::TopologyError;
use crate::topology::raw::{Num, RawInit, S};
use crate::topology::validate::{Want, show};

/// `plant = { model = "chua", c1, c2, z0, z1, z2, tau_b, tau_star, x0 }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Chua {
    pub c1: f64,
    pub c2: f64,
    pub phi: Nonlinearity,
}

impl Default for Chua {
    /// The defaults of docs/model.md#chuas-circuit (double scroll when unforced).
    fn default() -> Self {
        Self {
            c1: 15.6,
            c2: 28.0,
            phi: Nonlinearity::chua(-8.0 / 7.0, -5.0 / 7.0, 5.0, 1.0, 5.0),
        }
    }
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Raw {
    c1: Option<S<Num>>,
    c2: Option<S<Num>>,
    z0: Option<S<Num>>,
    z1: Option<S<Num>>,
    z2: Option<S<Num>>,
    tau_b: Option<S<Num>>,
    tau_star: Option<S<Num>>,
    x0: Option<S<RawInit>>,
}

/// The wire form: c1, c2 and φ.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Wire {
    pub c1: f64,
    pub c2: f64,
    pub phi: phi::Wire,
}

impl Family for Chua {
    const KEYS: &'static [&'static str] =
        &["c1", "c2", "z0", "z1", "z2", "tau_b", "tau_star", "x0"];
    const SHARES_KEYS: bool = true;
    type Raw = Raw;
    type Wire = Wire;

    /// Every parameter has the default of [`Chua::default`]; φ's breakpoints must increase.
    fn check(raw: &Raw, cx: &Cx<'_>) -> Result<(Self, Vec<f64>), TopologyError> {
        let num = |v: &Option<S<Num>>, key: &str, want: Want, default: f64| {
            cx.checker.opt_num(v, &cx.field(key), want, default)
        };
        let c1 = num(&raw.c1, "c1", Want::Positive, 15.6)?;
        let c2 = num(&raw.c2, "c2", Want::Positive, 28.0)?;
        let z0 = num(&raw.z0, "z0", Want::Finite, -8.0 / 7.0)?;
        let z1 = num(&raw.z1, "z1", Want::Finite, -5.0 / 7.0)?;
        let z2 = num(&raw.z2, "z2", Want::Positive, 5.0)?;
        let tau_b = num(&raw.tau_b, "tau_b", Want::Positive, 1.0)?;
        let tau_star = num(&raw.tau_star, "tau_star", Want::Finite, 5.0)?;
        if tau_star <= tau_b {
            let (span, key, msg) = match (&raw.tau_star, &raw.tau_b) {
                (Some(ts), _) => (
                    ts.span(),
                    "tau_star",
                    format!(
                        "expected a number > tau_b = {}, found {}",
                        show(tau_b),
                        show(tau_star)
                    ),
                ),
                (None, Some(tb)) => (
                    tb.span(),
                    "tau_b",
                    format!(
                        "expected a number < tau_star = {}, found {}",
                        show(tau_star),
                        show(tau_b)
                    ),
                ),
                (None, None) => (cx.table.clone(), "tau_star", String::new()),
            };
            return Err(cx.error(&span, cx.field(key), msg));
        }
        let plant = Self {
            c1,
            c2,
            phi: Nonlinearity::chua(z0, z1, z2, tau_b, tau_star),
        };
        let x0 = cx.x0(&raw.x0, 3)?;
        Ok((plant, x0))
    }

    fn state_names(&self) -> Vec<String> {
        vec!["x1".into(), "x2".into(), "x3".into()]
    }

    fn state_dim(&self) -> usize {
        3
    }

    #[inline]
    fn output_q(&self, x: &[f64], y: &mut [f64]) {
        y[0] = x[0];
    }

    #[inline]
    fn derivative_q(&self, _t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        let (x1, x2, x3) = (x[0], x[1], x[2]);
        let (c1, c2, u, d) = (self.c1, self.c2, u[0], d[0]);
        dx[0] = c1 * (x2 - x1 - self.phi.eval(x1) + u + d);
        dx[1] = x1 - x2 + x3;
        dx[2] = -c2 * x2;
    }

    fn passivity(&self) -> Passivity {
        let (c1, c2) = (self.c1, self.c2);
        Passivity::Lure {
            form: (
                vec![-c1, c1, 0.0, 1.0, -1.0, 1.0, 0.0, -c2, 0.0],
                vec![c1, 0.0, 0.0],
                vec![1.0, 0.0, 0.0],
                // The linear part absorbs the -x1 term, so φ enters unchanged.
                self.phi.clone(),
            ),
            storage: Some(vec![1.0 / c1, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0 / c2]),
        }
    }

    fn describe(&self) -> String {
        format!(
            "chua (c1 = {}, c2 = {})",
            short_number(self.c1),
            short_number(self.c2)
        )
    }

    fn to_wire(&self) -> Wire {
        Wire {
            c1: self.c1,
            c2: self.c2,
            phi: (&self.phi).into(),
        }
    }

    fn from_wire(w: Wire) -> Result<Self, WireError> {
        Ok(Self {
            c1: w.c1,
            c2: w.c2,
            phi: w.phi.try_into()?,
        })
    }
}
