//! Line 1 on a participant's stdin, `AgentConfig`: the run, the participant, the integration
//! settings ([`protocol::AgentConfig`](crate::protocol::AgentConfig) is the domain form).

use super::InvalidConfig;
use super::participant::Participant;
use crate::protocol as proto;
use crate::transport as tr;
use serde::{Deserialize, Serialize};

/// `{"protocol", "run", "index", "participant", "h", "steps", "record_every"}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentConfig {
    pub protocol: u32,
    pub run: RunInfo,
    pub index: usize,
    pub participant: Participant,
    pub h: f64,
    pub steps: u64,
    pub record_every: u64,
    /// Scheduled changes of this participant (`[[event]]`); absent when there are none, so
    /// the line of a run without events is protocol 1's as it always was.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<super::event::Change>,
    /// A resumed run's first step (absent for 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub first_step: u64,
    /// The step-size control of an adaptive method (protocol 2 only; absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control: Option<super::method::StepControl>,
    /// An adaptive run's first attempted step when it is not the controller's fresh one (a
    /// resumed run, scheduled events); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_h: Option<f64>,
    /// A resumed run: the participant's discrete state at the checkpoint (the bytes of its
    /// state file, as lowercase hex); absent when it has none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discrete_state: Option<String>,
    /// `--checkpoint-every`: where and how often a participant with a discrete state writes
    /// it (docs/checkpoints.md); absent without checkpoints.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<Checkpoints>,
}

/// `checkpoint`: [`proto::Checkpoints`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Checkpoints {
    pub dir: String,
    pub every: u64,
}

fn is_zero(v: &u64) -> bool {
    *v == 0
}

/// `run`: [`proto::RunInfo`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub id: String,
    pub secret: String,
    pub location: RunLocation,
    pub barrier: String,
    pub coordinator_pid: u32,
    pub wait_slice_s: f64,
}

/// `run.location`: [`tr::RunLocation`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunLocation {
    pub root: String,
    pub prefix: String,
}

impl From<&proto::AgentConfig> for AgentConfig {
    fn from(c: &proto::AgentConfig) -> Self {
        Self {
            protocol: c.protocol,
            run: (&c.run).into(),
            index: c.index,
            participant: (&c.participant).into(),
            h: c.h,
            steps: c.steps,
            record_every: c.record_every,
            events: c.events.iter().map(Into::into).collect(),
            first_step: c.first_step,
            control: c.control.as_ref().map(Into::into),
            first_h: c.first_h,
            discrete_state: c.discrete_state.as_deref().map(super::resume::hex),
            checkpoint: c.checkpoint.as_ref().map(|k| Checkpoints {
                dir: k.dir.display().to_string(),
                every: k.every,
            }),
        }
    }
}

impl TryFrom<AgentConfig> for proto::AgentConfig {
    type Error = InvalidConfig;
    fn try_from(c: AgentConfig) -> Result<Self, InvalidConfig> {
        Ok(Self {
            protocol: c.protocol,
            run: c.run.into(),
            index: c.index,
            participant: c.participant.try_into()?,
            h: c.h,
            steps: c.steps,
            record_every: c.record_every,
            events: c
                .events
                .into_iter()
                .map(TryInto::try_into)
                .collect::<Result<_, _>>()?,
            first_step: c.first_step,
            control: c.control.map(Into::into),
            first_h: match c.first_h {
                Some(h) if !(h.is_finite() && h > 0.0) => {
                    return Err(InvalidConfig::FirstStep {
                        found: h.to_string(),
                    });
                }
                h => h,
            },
            discrete_state: match c.discrete_state {
                Some(text) => {
                    Some(super::resume::unhex(&text).ok_or(InvalidConfig::DiscreteState)?)
                }
                None => None,
            },
            checkpoint: match c.checkpoint {
                Some(k) if k.every == 0 => return Err(InvalidConfig::CheckpointEvery),
                Some(k) => Some(proto::Checkpoints {
                    dir: k.dir.into(),
                    every: k.every,
                }),
                None => None,
            },
        })
    }
}

impl From<&proto::RunInfo> for RunInfo {
    fn from(r: &proto::RunInfo) -> Self {
        Self {
            id: r.id.clone(),
            secret: r.secret.clone(),
            location: (&r.location).into(),
            barrier: r.barrier.clone(),
            coordinator_pid: r.coordinator_pid,
            wait_slice_s: r.wait_slice_s,
        }
    }
}

impl From<RunInfo> for proto::RunInfo {
    fn from(r: RunInfo) -> Self {
        Self {
            id: r.id,
            secret: r.secret,
            location: r.location.into(),
            barrier: r.barrier,
            coordinator_pid: r.coordinator_pid,
            wait_slice_s: r.wait_slice_s,
        }
    }
}

impl From<&tr::RunLocation> for RunLocation {
    fn from(l: &tr::RunLocation) -> Self {
        Self {
            root: l.root.clone(),
            prefix: l.prefix.clone(),
        }
    }
}

impl From<RunLocation> for tr::RunLocation {
    fn from(l: RunLocation) -> Self {
        Self {
            root: l.root,
            prefix: l.prefix,
        }
    }
}
