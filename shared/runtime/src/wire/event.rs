//! `events` of the configuration line (present only when the topology schedules `[[event]]`s
//! that change this participant): [`cosync_core::event::Change`], one per step boundary.

use super::InvalidConfig;
use super::participant::Element;
use cosync_core::event as ev;
use cosync_core::topology::StateOp;
use serde::{Deserialize, Serialize};

/// `{"step", "element"?, "state": [{"index", "set"|"add"}]}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Change {
    pub step: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub element: Option<Element>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub state: Vec<StateChange>,
}

/// One state component: `set` to a value or `add` an impulse (exactly one of them).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateChange {
    pub index: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub set: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub add: Option<f64>,
}

impl From<&ev::Change> for Change {
    fn from(c: &ev::Change) -> Self {
        Self {
            step: c.step,
            element: c.element.as_ref().map(Into::into),
            state: c
                .state
                .iter()
                .map(|&(index, op)| match op {
                    StateOp::Set(v) => StateChange {
                        index,
                        set: Some(v),
                        add: None,
                    },
                    StateOp::Add(v) => StateChange {
                        index,
                        set: None,
                        add: Some(v),
                    },
                })
                .collect(),
        }
    }
}

impl TryFrom<Change> for ev::Change {
    type Error = InvalidConfig;
    fn try_from(c: Change) -> Result<Self, InvalidConfig> {
        let state = c
            .state
            .into_iter()
            .map(|s| match (s.set, s.add) {
                (Some(v), None) => Ok((s.index, StateOp::Set(v))),
                (None, Some(v)) => Ok((s.index, StateOp::Add(v))),
                (set, _) => Err(InvalidConfig::StateChange {
                    both: set.is_some(),
                }),
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            step: c.step,
            element: c.element.map(TryInto::try_into).transpose()?,
            state,
        })
    }
}
