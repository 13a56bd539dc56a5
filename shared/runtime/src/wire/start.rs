//! Line 2 on a participant's stdin, `Start`: the participant's plan and its services
//! ([`protocol::Start`](crate::protocol::Start) is the domain form).

use crate::plane as tr;
use crate::protocol as proto;
use cosync_core::schedule;
use serde::{Deserialize, Serialize};

/// `{"plan", "rounds", "method", "output", "inputs", "records", "data_plane"}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Start {
    pub plan: Plan,
    pub rounds: u32,
    pub method: super::method::Method,
    pub output: ServiceSpec,
    pub inputs: Vec<InputWiring>,
    pub records: ServiceSpec,
    /// `"data_plane"`: `"blackboard"`, or absent for publish–subscribe (protocol 1's only
    /// plane, so an agent that knows no other reads its start line as before).
    #[serde(default, skip_serializing_if = "DataPlane::is_pubsub")]
    pub data_plane: DataPlane,
    /// `"events": true`: an element of the run has events, so every participant steps
    /// attempt by attempt whatever the method (absent: it does so for adaptive methods only).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub events: bool,
}

/// `data_plane`: [`tr::DataPlaneKind`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DataPlane {
    #[default]
    Pubsub,
    Blackboard,
}

impl DataPlane {
    fn is_pubsub(&self) -> bool {
        *self == Self::Pubsub
    }
}

impl From<tr::DataPlaneKind> for DataPlane {
    fn from(k: tr::DataPlaneKind) -> Self {
        match k {
            tr::DataPlaneKind::PubSub => Self::Pubsub,
            tr::DataPlaneKind::Blackboard => Self::Blackboard,
        }
    }
}

impl From<DataPlane> for tr::DataPlaneKind {
    fn from(k: DataPlane) -> Self {
        match k {
            DataPlane::Pubsub => Self::PubSub,
            DataPlane::Blackboard => Self::Blackboard,
        }
    }
}

/// `plan`: [`schedule::Plan`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Plan {
    pub level: usize,
    pub output_round: Option<usize>,
    pub derivative_round: usize,
}

/// `{"name", "len", "max_publishers", "max_subscribers", "buffer"}`: [`tr::ServiceSpec`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ServiceSpec {
    pub name: String,
    pub len: usize,
    pub max_publishers: usize,
    pub max_subscribers: usize,
    pub buffer: usize,
}

/// `{"service", "source"}`: [`proto::InputWiring`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputWiring {
    pub service: ServiceSpec,
    pub source: String,
}

impl From<&proto::Start> for Start {
    fn from(s: &proto::Start) -> Self {
        Self {
            plan: (&s.plan).into(),
            rounds: s.rounds,
            method: s.method.into(),
            output: (&s.output).into(),
            inputs: s
                .inputs
                .iter()
                .map(|i| InputWiring {
                    service: (&i.service).into(),
                    source: i.source.clone(),
                })
                .collect(),
            records: (&s.records).into(),
            data_plane: s.data_plane.into(),
            events: s.events,
        }
    }
}

impl TryFrom<Start> for proto::Start {
    type Error = super::method::MethodError;

    fn try_from(s: Start) -> Result<Self, Self::Error> {
        Ok(Self {
            plan: s.plan.into(),
            rounds: s.rounds,
            method: s.method.try_into()?,
            output: s.output.into(),
            inputs: s
                .inputs
                .into_iter()
                .map(|i| proto::InputWiring {
                    service: i.service.into(),
                    source: i.source,
                })
                .collect(),
            records: s.records.into(),
            data_plane: s.data_plane.into(),
            events: s.events,
        })
    }
}

impl From<&schedule::Plan> for Plan {
    fn from(p: &schedule::Plan) -> Self {
        Self {
            level: p.level,
            output_round: p.output_round,
            derivative_round: p.derivative_round,
        }
    }
}

impl From<Plan> for schedule::Plan {
    fn from(p: Plan) -> Self {
        Self {
            level: p.level,
            output_round: p.output_round,
            derivative_round: p.derivative_round,
        }
    }
}

impl From<&tr::ServiceSpec> for ServiceSpec {
    fn from(s: &tr::ServiceSpec) -> Self {
        Self {
            name: s.name.clone(),
            len: s.len,
            max_publishers: s.max_publishers,
            max_subscribers: s.max_subscribers,
            buffer: s.buffer,
        }
    }
}

impl From<ServiceSpec> for tr::ServiceSpec {
    fn from(s: ServiceSpec) -> Self {
        Self {
            name: s.name,
            len: s.len,
            max_publishers: s.max_publishers,
            max_subscribers: s.max_subscribers,
            buffer: s.buffer,
        }
    }
}
