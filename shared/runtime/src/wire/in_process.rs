//! The messages of `coordinator run --in-process` with custom plants
//! ([`crate::in_process`] has the domain forms): the coordinator's one request line, then the
//! agent's reply lines. Every f64 of a reply travels as its bits (`f64::to_bits`), so the
//! coordinator writes exactly the numbers the agent's reference computed.

use cosync_core::network::ParticipantConfig;
use cosync_core::record as rec;
use serde::{Deserialize, Serialize};

use super::participant::Participant;
use crate::agent::{AgentError, HandshakeError};
use crate::in_process as ip;
use crate::protocol::PROTOCOL_VERSION;

/// `{"protocol", "in_process"}`: the `in_process` key tells it from an agent configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Request {
    pub protocol: u32,
    pub in_process: Run,
}

/// `{"coordinator_pid", "h", "steps", "record_every", "method", "participants"}`; every
/// participant in the wire form of an agent configuration's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Run {
    pub coordinator_pid: u32,
    pub h: f64,
    pub steps: u64,
    pub record_every: u64,
    pub method: super::method::Method,
    /// An adaptive method's step-size control (absent for a fixed-step method).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control: Option<super::method::StepControl>,
    pub participants: Vec<Participant>,
    /// Scheduled changes by participant index (absent without `[[event]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<Vec<super::event::Change>>,
    /// A resumed run (absent from the start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resume: Option<super::resume::Resume>,
    /// `--checkpoint-every` (absent without checkpoints): the agent sends the elements'
    /// discrete states at those steps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<u64>,
}

/// `{"name", "states", "outputs", "signals"}`: [`rec::Shape`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shape {
    pub name: String,
    pub states: Vec<String>,
    pub outputs: Vec<String>,
    pub signals: Vec<String>,
}

/// `{"begin": …}`, `{"row": …}` or `{"end": …}`: [`ip::Reply`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Reply {
    Begin {
        shapes: Vec<Shape>,
    },
    /// `t` and `values` as bits.
    Row {
        step: u64,
        t: u64,
        values: Vec<u64>,
    },
    /// An element's event mode (`t` as bits, the participant's index).
    Event {
        t: u64,
        participant: usize,
    },
    /// An adaptive run's attempted step (`t`, `h`, `error` as bits).
    Attempt {
        t: u64,
        h: u64,
        error: u64,
        accepted: bool,
    },
    /// An adaptive run's step counters (`h_smallest`, `h_largest` as bits).
    Steps {
        accepted: u64,
        rejected: u64,
        h_smallest: u64,
        h_largest: u64,
    },
    /// What the controller carries past the row of `step`, for its checkpoint.
    Carried {
        step: u64,
        stepping: super::resume::Stepping,
    },
    /// A participant's discrete state at the row of `step` (hex), for its checkpoint.
    State {
        step: u64,
        participant: usize,
        bytes: String,
    },
    End(End),
}

/// [`ip::End`]; `value` and `t` of `non-finite` as bits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum End {
    Completed {
        steps: u64,
    },
    Interrupted {
        step: u64,
    },
    NonFinite {
        participant: String,
        variable: String,
        value: u64,
        step: u64,
        stage: usize,
        t: u64,
    },
    Failed {
        message: String,
    },
}

impl From<&ip::Request> for Request {
    fn from(r: &ip::Request) -> Self {
        let run = &r.in_process;
        Self {
            protocol: r.protocol,
            in_process: Run {
                coordinator_pid: run.coordinator_pid,
                h: run.h,
                steps: run.steps,
                record_every: run.record_every,
                method: run.method.into(),
                control: run.control.as_ref().map(Into::into),
                participants: run.participants.iter().map(Into::into).collect(),
                events: (run.events.iter())
                    .map(|p| p.iter().map(Into::into).collect())
                    .collect(),
                resume: run.resume.as_ref().map(Into::into),
                checkpoint_every: run.checkpoint_every,
            },
        }
    }
}

impl TryFrom<Request> for ip::Request {
    type Error = super::InvalidConfig;

    fn try_from(r: Request) -> Result<Self, Self::Error> {
        let run = r.in_process;
        Ok(Self {
            protocol: r.protocol,
            in_process: ip::Run {
                coordinator_pid: run.coordinator_pid,
                h: run.h,
                steps: run.steps,
                record_every: run.record_every,
                method: run.method.try_into()?,
                control: run.control.map(Into::into),
                participants: run
                    .participants
                    .into_iter()
                    .map(ParticipantConfig::try_from)
                    .collect::<Result<_, _>>()?,
                events: (run.events.into_iter())
                    .map(|p| p.into_iter().map(TryInto::try_into).collect())
                    .collect::<Result<_, _>>()?,
                resume: run.resume.map(TryInto::try_into).transpose()?,
                checkpoint_every: match run.checkpoint_every {
                    Some(0) => return Err(super::InvalidConfig::CheckpointEvery),
                    every => every,
                },
            },
        })
    }
}

impl From<&rec::Shape> for Shape {
    fn from(s: &rec::Shape) -> Self {
        Self {
            name: s.name.clone(),
            states: s.states.clone(),
            outputs: s.outputs.clone(),
            signals: s.signals.clone(),
        }
    }
}

impl From<Shape> for rec::Shape {
    fn from(s: Shape) -> Self {
        Self {
            name: s.name,
            states: s.states,
            outputs: s.outputs,
            signals: s.signals,
        }
    }
}

impl From<&ip::Reply> for Reply {
    fn from(r: &ip::Reply) -> Self {
        match r {
            ip::Reply::Begin { shapes } => Self::Begin {
                shapes: shapes.iter().map(Into::into).collect(),
            },
            ip::Reply::Row { step, t, values } => Self::Row {
                step: *step,
                t: t.to_bits(),
                values: values.iter().map(|v| v.to_bits()).collect(),
            },
            ip::Reply::Event { t, participant } => Self::Event {
                t: t.to_bits(),
                participant: *participant,
            },
            ip::Reply::Attempt(a) => Self::Attempt {
                t: a.t.to_bits(),
                h: a.h.to_bits(),
                error: a.error.to_bits(),
                accepted: a.accepted,
            },
            ip::Reply::Steps(s) => Self::Steps {
                accepted: s.accepted,
                rejected: s.rejected,
                h_smallest: s.h_smallest.to_bits(),
                h_largest: s.h_largest.to_bits(),
            },
            ip::Reply::Carried { step, carried } => Self::Carried {
                step: *step,
                stepping: carried.into(),
            },
            ip::Reply::State {
                step,
                participant,
                bytes,
            } => Self::State {
                step: *step,
                participant: *participant,
                bytes: super::resume::hex(bytes),
            },
            ip::Reply::End(end) => Self::End(end.into()),
        }
    }
}

impl From<Reply> for ip::Reply {
    fn from(r: Reply) -> Self {
        match r {
            Reply::Begin { shapes } => Self::Begin {
                shapes: shapes.into_iter().map(Into::into).collect(),
            },
            Reply::Row { step, t, values } => Self::Row {
                step,
                t: f64::from_bits(t),
                values: values.into_iter().map(f64::from_bits).collect(),
            },
            Reply::Event { t, participant } => Self::Event {
                t: f64::from_bits(t),
                participant,
            },
            Reply::Attempt {
                t,
                h,
                error,
                accepted,
            } => Self::Attempt(cosync_core::step_control::Attempted {
                t: f64::from_bits(t),
                h: f64::from_bits(h),
                error: f64::from_bits(error),
                accepted,
            }),
            Reply::Steps {
                accepted,
                rejected,
                h_smallest,
                h_largest,
            } => Self::Steps(cosync_core::step_control::StepStats {
                accepted,
                rejected,
                h_smallest: f64::from_bits(h_smallest),
                h_largest: f64::from_bits(h_largest),
            }),
            Reply::Carried { step, stepping } => Self::Carried {
                step,
                carried: stepping.into(),
            },
            // A state that is not hex arrives empty, which no element restores.
            Reply::State {
                step,
                participant,
                bytes,
            } => Self::State {
                step,
                participant,
                bytes: super::resume::unhex(&bytes).unwrap_or_default(),
            },
            Reply::End(end) => Self::End(end.into()),
        }
    }
}

impl From<&ip::End> for End {
    fn from(e: &ip::End) -> Self {
        match e {
            ip::End::Completed { steps } => Self::Completed { steps: *steps },
            ip::End::Interrupted { step } => Self::Interrupted { step: *step },
            ip::End::NonFinite {
                participant,
                variable,
                value,
                step,
                stage,
                t,
            } => Self::NonFinite {
                participant: participant.clone(),
                variable: variable.clone(),
                value: value.to_bits(),
                step: *step,
                stage: *stage,
                t: t.to_bits(),
            },
            ip::End::Failed { message } => Self::Failed {
                message: message.clone(),
            },
        }
    }
}

impl From<End> for ip::End {
    fn from(e: End) -> Self {
        match e {
            End::Completed { steps } => Self::Completed { steps },
            End::Interrupted { step } => Self::Interrupted { step },
            End::NonFinite {
                participant,
                variable,
                value,
                step,
                stage,
                t,
            } => Self::NonFinite {
                participant,
                variable,
                value: f64::from_bits(value),
                step,
                stage,
                t: f64::from_bits(t),
            },
            End::Failed { message } => Self::Failed { message },
        }
    }
}

impl ip::Request {
    /// The request line the coordinator writes (without the newline).
    pub fn to_line(&self) -> String {
        super::line(&Request::from(self))
    }

    /// `None` when `line` is not an in-process request (an agent configuration), else the
    /// request or why it cannot be read: its `protocol` is checked first, then the whole
    /// message, then the participants (as an agent configuration's).
    pub fn parse(line: &str) -> Option<Result<Self, AgentError>> {
        let value: serde_json::Value = serde_json::from_str(line).ok()?;
        value.get("in_process")?;
        let version = value.get("protocol").and_then(serde_json::Value::as_u64);
        if version != Some(u64::from(PROTOCOL_VERSION)) {
            return Some(Err(HandshakeError::InProcessProtocol {
                coordinator: version,
            }
            .into()));
        }
        Some(
            serde_json::from_value::<Request>(value)
                .map_err(|e| HandshakeError::InProcessJson(e).into())
                .and_then(|wire| {
                    Self::try_from(wire).map_err(|e| HandshakeError::InProcessInvalid(e).into())
                }),
        )
    }
}

impl ip::Reply {
    /// One reply line (without the newline).
    pub fn to_line(&self) -> String {
        super::line(&Reply::from(self))
    }

    /// Reads a reply line.
    pub fn from_line(text: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str::<Reply>(text).map(Into::into)
    }
}
