//! Line 2 on a participant's stdin, `Start`: the participant's plan and its services
//! ([`protocol::Start`](crate::protocol::Start) is the domain form).

use crate::protocol as proto;
use crate::transport as tr;
use cosync_core::schedule;
use serde::{Deserialize, Serialize};

/// `{"plan", "rounds", "method", "output", "inputs", "records"}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Start {
    pub plan: Plan,
    pub rounds: u32,
    pub method: super::method::Method,
    pub output: ServiceSpec,
    pub inputs: Vec<InputWiring>,
    pub records: ServiceSpec,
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
