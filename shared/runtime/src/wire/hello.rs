//! Line 1 on a participant's stdout, `Hello` ([`protocol::Hello`](crate::protocol::Hello) is
//! the domain form; the checks of a received hello are
//! [`protocol::check_hello`](crate::protocol::check_hello)).

use crate::plane::DataPlaneKind;
use crate::protocol as proto;
use serde::{Deserialize, Serialize};

/// `{"protocol", "secret", "name", "states", "outputs", "signals", "feedthrough", "x0"}` and,
/// when the model states it, `"sigma"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    pub protocol: u32,
    pub secret: String,
    pub name: String,
    pub states: Vec<String>,
    pub outputs: Vec<String>,
    pub signals: Vec<String>,
    pub feedthrough: Vec<bool>,
    pub x0: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<f64>,
    /// `"data_planes"`: the planes besides `"pubsub"` the agent can use (absent: none).
    /// Names this build does not know are ignored, so a newer agent still says hello.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub data_planes: Vec<String>,
    /// `"events": true`: the element has discrete events (an FMU with time or state events),
    /// so the run steps attempt by attempt (absent: none).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub events: bool,
}

impl From<&proto::Hello> for Hello {
    fn from(h: &proto::Hello) -> Self {
        Self {
            protocol: h.protocol,
            secret: h.secret.clone(),
            name: h.name.clone(),
            states: h.states.clone(),
            outputs: h.outputs.clone(),
            signals: h.signals.clone(),
            feedthrough: h.feedthrough.clone(),
            x0: h.x0.clone(),
            sigma: h.sigma,
            data_planes: h.data_planes.iter().map(|p| p.name().to_string()).collect(),
            events: h.events,
        }
    }
}

impl From<Hello> for proto::Hello {
    fn from(h: Hello) -> Self {
        Self {
            protocol: h.protocol,
            secret: h.secret,
            name: h.name,
            states: h.states,
            outputs: h.outputs,
            signals: h.signals,
            feedthrough: h.feedthrough,
            x0: h.x0,
            sigma: h.sigma,
            data_planes: h
                .data_planes
                .iter()
                .filter_map(|p| DataPlaneKind::from_name(p))
                .collect(),
            events: h.events,
        }
    }
}
