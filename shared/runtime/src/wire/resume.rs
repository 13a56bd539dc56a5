//! A resumed run in the in-process request (`"resume"`: [`cosync_core::reference::Resume`])
//! and the bytes of a discrete state (lowercase hex), shared by the agent configuration's
//! `discrete_state` and the in-process reply `state`. Every f64 travels as its bits, so the
//! agent continues from exactly the checkpoint's numbers.

use cosync_core::reference as core;
use cosync_core::step_control::Carried;
use serde::{Deserialize, Serialize};

use super::InvalidConfig;

/// `{"step", "states", "stepping", "discrete"}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Resume {
    pub step: u64,
    /// Every participant's state, as bits.
    pub states: Vec<Vec<u64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stepping: Option<Stepping>,
    /// Per participant its discrete state (hex) or null; absent when none has one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub discrete: Vec<Option<String>>,
}

/// [`Carried`], every f64 as its bits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stepping {
    pub wanted: u64,
    pub after_reject: bool,
    pub last_error: u64,
    pub accepted: u64,
    pub rejected: u64,
    pub h_smallest: u64,
    pub h_largest: u64,
    pub next_event: Option<u64>,
    pub crossing_at: Option<u64>,
    pub bracket: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub land_every: Option<u64>,
}

pub(crate) fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write;
    let mut s = String::with_capacity(2 * bytes.len());
    for b in bytes {
        let _ = write!(s, "{b:02x}");
    }
    s
}

pub(crate) fn unhex(s: &str) -> Option<Vec<u8>> {
    if !s.len().is_multiple_of(2) {
        return None;
    }
    (0..s.len())
        .step_by(2)
        .map(|i| s.get(i..i + 2).and_then(|d| u8::from_str_radix(d, 16).ok()))
        .collect()
}

impl From<&Carried> for Stepping {
    fn from(c: &Carried) -> Self {
        Self {
            wanted: c.wanted.to_bits(),
            after_reject: c.after_reject,
            last_error: c.last_error.to_bits(),
            accepted: c.accepted,
            rejected: c.rejected,
            h_smallest: c.h_smallest.to_bits(),
            h_largest: c.h_largest.to_bits(),
            next_event: c.next_event.map(f64::to_bits),
            crossing_at: c.crossing_at.map(f64::to_bits),
            bracket: c.bracket.map(f64::to_bits),
            land_every: c.land_every,
        }
    }
}

impl From<Stepping> for Carried {
    fn from(c: Stepping) -> Self {
        let value = f64::from_bits;
        Self {
            wanted: value(c.wanted),
            after_reject: c.after_reject,
            last_error: value(c.last_error),
            accepted: c.accepted,
            rejected: c.rejected,
            h_smallest: value(c.h_smallest),
            h_largest: value(c.h_largest),
            next_event: c.next_event.map(value),
            crossing_at: c.crossing_at.map(value),
            bracket: c.bracket.map(value),
            land_every: c.land_every,
        }
    }
}

impl From<&core::Resume> for Resume {
    fn from(r: &core::Resume) -> Self {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect();
        Self {
            step: r.step,
            states: r.states.iter().map(|x| bits(x)).collect(),
            stepping: r.stepping.as_ref().map(Into::into),
            discrete: (r.discrete.iter()).map(|d| d.as_deref().map(hex)).collect(),
        }
    }
}

impl TryFrom<Resume> for core::Resume {
    type Error = InvalidConfig;
    fn try_from(r: Resume) -> Result<Self, InvalidConfig> {
        let value = f64::from_bits;
        Ok(Self {
            step: r.step,
            states: (r.states.into_iter())
                .map(|x| x.into_iter().map(value).collect())
                .collect(),
            stepping: r.stepping.map(Into::into),
            discrete: (r.discrete.into_iter())
                .map(|d| match d {
                    Some(text) => unhex(&text).map(Some).ok_or(InvalidConfig::DiscreteState),
                    None => Ok(None),
                })
                .collect::<Result<_, _>>()?,
        })
    }
}
