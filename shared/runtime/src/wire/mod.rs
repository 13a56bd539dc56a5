//! Protocol 1's JSON messages, the only place that knows how the handshake is serialized
//! (docs/protocol.md §2 states them language-neutrally; agents in other languages
//! read and write the same field names).
//!
//! One file per message family: [`config`] (stdin line 1, `AgentConfig`, and its run facts),
//! [`participant`] (the participant inside it: element, models, wiring), [`hello`] (stdout
//! line 1) and [`start`] (stdin line 2), with the integration [`method`] it carries; [`in_process`] has the request and reply lines of
//! `run --in-process` with custom plants. Each wire type is a plain serde struct or enum that
//! mirrors a domain type (the messages of [`crate::protocol`], the models, elements and
//! network of `cosync-core`, the service sizes of [`crate::transport`]) and converts to it
//! and from it explicitly: `From<&Domain>` for sending, `From`/`TryFrom<Wire>` for receiving,
//! the latter checking the lengths the models' arithmetic relies on. The domain types carry
//! no serde derives, so a renamed or reordered domain field cannot change the wire; the
//! snapshot tests (`shared/runtime/tests/wire.rs`) pin every message byte for byte.
//!
//! Every line goes through [`AgentConfig::to_line`](crate::protocol::AgentConfig::to_line) and
//! the `from_line` / `to_line` of [`Hello`](crate::protocol::Hello) and
//! [`Start`](crate::protocol::Start), defined here.

pub mod block;
pub mod config;
pub mod event;
pub mod hello;
pub mod in_process;
pub mod method;
pub mod participant;
pub mod resume;
pub mod start;

use crate::protocol::{self as proto, PROTOCOL_VERSION};
use serde::Serialize;

/// A configuration whose JSON is well formed but does not fit the models it describes.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum InvalidConfig {
    #[error("participant.element: {field}: expected {expected} numbers, found {found}")]
    Length {
        /// Path of the field below `participant.element`.
        field: &'static str,
        expected: usize,
        found: usize,
    },
    /// A plant family's wire form that its family refuses (`cosync_core::plants`).
    #[error("participant.element: {0}")]
    Family(#[from] cosync_core::plants::WireError),
    #[error(
        "participant.element: a custom element carries exactly one of `node` and `edge`, found {}",
        if *both { "both" } else { "neither" }
    )]
    CustomWiring { both: bool },
    #[error(
        "participant.element: a custom block (an FMU block) carries neither `node` nor `edge` wiring"
    )]
    BlockWiring,
    #[error(
        "events: a state change carries exactly one of `set` and `add`, found {}",
        if *both { "both" } else { "neither" }
    )]
    StateChange { both: bool },
    #[error("{0}")]
    Method(#[from] method::MethodError),
    #[error("discrete_state: expected lowercase hexadecimal bytes")]
    DiscreteState,
    #[error("checkpoint.every: expected a positive number of steps")]
    CheckpointEvery,
    #[error("first_h: expected a positive finite step, found {found}")]
    FirstStep { found: String },
}

/// Why a start line was refused.
#[derive(Debug, thiserror::Error)]
pub enum StartLineError {
    #[error("{0}")]
    Json(#[source] serde_json::Error),
    #[error("{0}")]
    Method(#[from] method::MethodError),
}

/// Why a configuration line was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Checked before anything else, so that another protocol is named as such, not as a
    /// missing field.
    #[error(
        "coordinator speaks protocol {got}, this agent {PROTOCOL_VERSION} (and {} for adaptive methods)",
        proto::ADAPTIVE_PROTOCOL_VERSION
    )]
    Version { got: u64 },
    #[error("configuration is not valid: {0}")]
    Json(#[source] serde_json::Error),
    #[error("configuration is not valid: {0}")]
    Invalid(#[from] InvalidConfig),
}

/// One JSON line of a wire type. Infallible for these types: they hold no maps with
/// non-string keys and no hand-written `Serialize` (non-finite numbers become `null`, as
/// serde_json writes them).
pub(crate) fn line<W: Serialize>(wire: &W) -> String {
    serde_json::to_string(wire).expect("wire types always serialize")
}

impl proto::AgentConfig {
    /// The configuration line the coordinator writes (without the newline).
    pub fn to_line(&self) -> String {
        line(&config::AgentConfig::from(self))
    }

    /// Reads a configuration line: its `protocol` first, then the whole message.
    pub fn from_line(text: &str) -> Result<Self, ConfigError> {
        let version = serde_json::from_str::<serde_json::Value>(text)
            .ok()
            .and_then(|v| v.get("protocol").and_then(serde_json::Value::as_u64));
        if let Some(got) = version
            && !u32::try_from(got).is_ok_and(proto::speaks)
        {
            return Err(ConfigError::Version { got });
        }
        let wire: config::AgentConfig = serde_json::from_str(text).map_err(ConfigError::Json)?;
        Ok(wire.try_into()?)
    }
}

impl proto::Hello {
    /// The hello line a participant writes (without the newline).
    pub fn to_line(&self) -> String {
        line(&hello::Hello::from(self))
    }

    /// Reads a hello line; [`proto::check_hello`] then checks it against the configuration.
    pub fn from_line(text: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str::<hello::Hello>(text).map(Into::into)
    }
}

impl proto::Start {
    /// The start line the coordinator writes (without the newline).
    pub fn to_line(&self) -> String {
        line(&start::Start::from(self))
    }

    /// Reads a start line; [`proto::check_start`] then checks it against the configuration.
    pub fn from_line(text: &str) -> Result<Self, StartLineError> {
        let wire: start::Start = serde_json::from_str(text).map_err(StartLineError::Json)?;
        Ok(wire.try_into()?)
    }
}

// The data plane's sample header (docs/protocol.md §3), which agents in other languages declare
// as a `ctypes.Structure` of the same fields: `run: u64`, `step: u64`, `stage: u32`,
// `source: u32`, 24 bytes, no padding.
const _: () = {
    use crate::transport::StageHeader;
    use std::mem::{align_of, offset_of, size_of};
    assert!(offset_of!(StageHeader, run) == 0);
    assert!(offset_of!(StageHeader, step) == 8);
    assert!(offset_of!(StageHeader, stage) == 16);
    assert!(offset_of!(StageHeader, source) == 20);
    assert!(size_of::<StageHeader>() == 24);
    assert!(align_of::<StageHeader>() == 8);
};
