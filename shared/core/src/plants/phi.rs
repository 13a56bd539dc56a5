//! The static nonlinearity φ of Chua and Lur'e plants ([`Nonlinearity`]): its TOML form
//! `phi = { kind = "cubic", c3, c1 }` or `{ kind = "piecewise-linear", slopes, breakpoints }`,
//! its checks and its wire form.

use super::WireError;
use crate::models::Nonlinearity;
use crate::topology::TopologyError;
use crate::topology::raw::{Num, Present, S, Vector};
use crate::topology::validate::{Checker, Want, join, show};

const KINDS: &[&str] = &["cubic", "piecewise-linear"];

/// The `phi` table.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Raw {
    kind: Option<S<String>>,
    c3: Option<S<Num>>,
    c1: Option<S<Num>>,
    slopes: Option<Vector>,
    breakpoints: Option<Vector>,
}

impl Raw {
    /// The parameters written, as `(name, value span)`: the two kinds share one table.
    fn present(&self) -> Present {
        let mut out: Present = Vec::new();
        let spans = [
            ("c3", self.c3.as_ref().map(|v| v.span())),
            ("c1", self.c1.as_ref().map(|v| v.span())),
            ("slopes", self.slopes.as_ref().map(|v| v.span())),
            ("breakpoints", self.breakpoints.as_ref().map(|v| v.span())),
        ];
        for (name, span) in spans {
            if let Some(span) = span {
                out.push((name, span));
            }
        }
        out
    }
}

/// φ of the table at `prefix` (its dotted path): a cubic with finite coefficients, or an odd
/// piecewise-linear function with breakpoints > 0, strictly increasing, and one slope more.
pub(crate) fn check(
    checker: &Checker<'_>,
    raw: &S<Raw>,
    prefix: &str,
) -> Result<Nonlinearity, TopologyError> {
    let (p, table) = (raw.get_ref(), raw.span());
    let kind = checker.choose(&p.kind, &table, prefix, "kind", "nonlinearity kind", KINDS)?;
    let what = format!("nonlinearity kind `{kind}`");
    let f = |key: &str| join(prefix, key);
    if kind == "cubic" {
        checker.only(p.present(), &["c3", "c1"], prefix, &what)?;
        let coef = |v: &Option<S<Num>>, key: &str| match v {
            Some(v) => checker.num(v, &f(key), Want::Finite),
            None => {
                Err(checker.missing(&table, f(key), key, "a finite number (φ(τ) = c3 τ³ + c1 τ)"))
            }
        };
        return Ok(Nonlinearity::Cubic {
            c3: coef(&p.c3, "c3")?,
            c1: coef(&p.c1, "c1")?,
        });
    }
    checker.only(p.present(), &["slopes", "breakpoints"], prefix, &what)?;
    let Some(bp_raw) = &p.breakpoints else {
        return Err(checker.missing(
            &table,
            f("breakpoints"),
            "breakpoints",
            "strictly increasing numbers > 0",
        ));
    };
    let breakpoints = checker.vector(bp_raw, &f("breakpoints"), None)?;
    for (k, &v) in breakpoints.iter().enumerate() {
        let prev = if k == 0 { 0.0 } else { breakpoints[k - 1] };
        if v <= prev {
            return Err(checker.err(
                &bp_raw.get_ref()[k].span(),
                format!("{}[{}]", f("breakpoints"), k + 1),
                format!(
                    "expected breakpoints > 0 and strictly increasing: a number > {}, found {}",
                    show(prev),
                    show(v)
                ),
            ));
        }
    }
    let Some(sl_raw) = &p.slopes else {
        return Err(checker.missing(
            &table,
            f("slopes"),
            "slopes",
            &format!(
                "{} numbers (one more than `breakpoints`)",
                breakpoints.len() + 1
            ),
        ));
    };
    let slopes = checker.vector(
        sl_raw,
        &f("slopes"),
        Some((breakpoints.len() + 1, "one more than `breakpoints`")),
    )?;
    Ok(Nonlinearity::PiecewiseLinear {
        slopes,
        breakpoints,
    })
}

/// φ on the wire, tagged by `"kind"`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Wire {
    Cubic {
        c3: f64,
        c1: f64,
    },
    PiecewiseLinear {
        slopes: Vec<f64>,
        breakpoints: Vec<f64>,
    },
}

impl From<&Nonlinearity> for Wire {
    fn from(n: &Nonlinearity) -> Self {
        match n {
            Nonlinearity::Cubic { c3, c1 } => Self::Cubic { c3: *c3, c1: *c1 },
            Nonlinearity::PiecewiseLinear {
                slopes,
                breakpoints,
            } => Self::PiecewiseLinear {
                slopes: slopes.clone(),
                breakpoints: breakpoints.clone(),
            },
        }
    }
}

impl TryFrom<Wire> for Nonlinearity {
    type Error = WireError;
    /// One slope more than breakpoints, as the evaluation needs.
    fn try_from(n: Wire) -> Result<Self, WireError> {
        Ok(match n {
            Wire::Cubic { c3, c1 } => Self::Cubic { c3, c1 },
            Wire::PiecewiseLinear {
                slopes,
                breakpoints,
            } => {
                numbers("phi.slopes", breakpoints.len() + 1, slopes.len())?;
                Self::PiecewiseLinear {
                    slopes,
                    breakpoints,
                }
            }
        })
    }
}

/// [`WireError::Numbers`] unless `found == expected`.
pub(crate) fn numbers(field: &'static str, expected: usize, found: usize) -> Result<(), WireError> {
    if expected == found {
        Ok(())
    } else {
        Err(WireError::Numbers {
            field,
            expected,
            found,
        })
    }
}
