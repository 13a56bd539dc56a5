//! The integration method on the wire, in the start line and the in-process request: its
//! name and its whole Butcher tableau ([`cosync_core::method`]), so that an agent in another
//! language integrates from the coefficients it is sent and never hard-codes a stage count.
//! Every coefficient is an integer numerator over its row's denominator, exact in JSON.

use cosync_core::method as m;
use serde::{Deserialize, Serialize};

/// `{"name", "order", "stages", "c", "a", "b"}`: [`m::Method`] and its [`m::Tableau`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Method {
    pub name: String,
    pub order: u32,
    pub stages: u32,
    /// `[num, den]` per stage: stage i sits at `t_k + (num / den)·h`.
    pub c: Vec<[i64; 2]>,
    /// The rows of stages 2..=stages.
    pub a: Vec<Weights>,
    pub b: Weights,
}

/// `{"den", "num"}`: [`m::Weights`], the combination `(h / den) · Σ num[j] K_{j+1}`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Weights {
    pub den: i64,
    pub num: Vec<i64>,
}

/// `{"rtol", "atol", "h0", "h_max", "h_min"}`, with `"dense_output": false` when rows are
/// not interpolated and `"land_every"` when steps end on checkpoint rows:
/// [`cosync_core::step_control::StepControl`], in an adaptive run's configuration line and
/// in-process request.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepControl {
    pub rtol: f64,
    pub atol: f64,
    pub h0: f64,
    pub h_max: f64,
    pub h_min: f64,
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub dense_output: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub land_every: Option<u64>,
}

fn yes() -> bool {
    true
}

fn is_true(b: &bool) -> bool {
    *b
}

impl From<&cosync_core::step_control::StepControl> for StepControl {
    fn from(c: &cosync_core::step_control::StepControl) -> Self {
        Self {
            rtol: c.rtol,
            atol: c.atol,
            h0: c.h0,
            h_max: c.h_max,
            h_min: c.h_min,
            dense_output: c.dense,
            land_every: c.land_every,
        }
    }
}

impl From<StepControl> for cosync_core::step_control::StepControl {
    fn from(c: StepControl) -> Self {
        Self {
            rtol: c.rtol,
            atol: c.atol,
            h0: c.h0,
            h_max: c.h_max,
            h_min: c.h_min,
            dense: c.dense_output,
            land_every: c.land_every,
        }
    }
}

/// A method on the wire that this build cannot run as sent.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MethodError {
    #[error(
        "method {name:?} is not one this agent knows (it knows {})",
        m::Method::names()
    )]
    Unknown { name: String },
    /// The name is known but the coefficients are not this build's: integrating with either
    /// would not compute what the coordinator expects.
    #[error("method {name:?}: the tableau sent differs from this agent's")]
    Differs { name: String },
}

impl From<&m::Weights> for Weights {
    fn from(w: &m::Weights) -> Self {
        Self {
            den: w.den,
            num: w.num.to_vec(),
        }
    }
}

impl From<m::Method> for Method {
    fn from(method: m::Method) -> Self {
        let t = method.tableau();
        Self {
            name: t.name.to_string(),
            order: t.order,
            stages: t.stages(),
            c: t.c.iter().map(|&(n, d)| [n, d]).collect(),
            a: t.a.iter().map(Weights::from).collect(),
            b: (&t.b).into(),
        }
    }
}

impl TryFrom<Method> for m::Method {
    type Error = MethodError;

    /// The method of that name, if the tableau sent is exactly its own.
    fn try_from(w: Method) -> Result<Self, MethodError> {
        let Some(method) = m::Method::from_name(&w.name) else {
            return Err(MethodError::Unknown { name: w.name });
        };
        if Method::from(method) != w {
            return Err(MethodError::Differs { name: w.name });
        }
        Ok(method)
    }
}
