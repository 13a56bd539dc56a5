//! The participant protocol (docs/protocol.md is the language-neutral statement of it).
//!
//! Setup goes over the participant's stdin and stdout, one JSON document per line:
//! the coordinator writes an [`AgentConfig`], the participant answers a [`Hello`], the
//! coordinator writes a [`Start`]. Only the spawning coordinator holds those pipes, and the
//! participant checks the barrier segment carries the secret of its configuration, so a stray
//! process can neither configure a participant nor join a run. From then on the barrier
//! (control) and iceoryx2 (data) carry the run; every command and sample is tagged and the
//! sequence of commands is fixed by the schedule, see [`round_seq`].

use crate::transport::{RunLocation, ServiceSpec};
use cosync_core::clock::Clock;
use cosync_core::network::ParticipantConfig;
use cosync_core::rk4::Rk4;
use cosync_core::schedule::Plan;
use serde::{Deserialize, Serialize};

/// Version of this protocol; a participant speaking another one is refused at handshake.
pub const PROTOCOL_VERSION: u32 = 1;

pub use cosync_core::stage_timeout::{MAX_STAGE_TIMEOUT_S, MIN_STAGE_TIMEOUT_S, stage_timeout};

pub use cosync_core::clock::{PRIME_SEQ, SETUP_SEQ};

/// Seq of round `r` (1-based) of stage `s` of step `k`, with `rounds` rounds per stage: read
/// off the stage clock ([`cosync_core::clock::Clock`]) of the RK4 integrator.
pub fn round_seq(k: u64, s: u32, r: u32, rounds: u32) -> u64 {
    Clock::new(Rk4, k, rounds, 1.0).round_seq(k, s, r)
}

/// Seq of the exit command of a run of `steps` steps: the first after the final evaluation
/// (stage 1 of step `steps`).
pub fn exit_seq(steps: u64, rounds: u32) -> u64 {
    Clock::new(Rk4, steps, rounds, 1.0).exit().seq
}

/// Facts about the run every participant needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// 16 hex digits; tags every sample.
    pub id: String,
    /// 32 hex digits; must match the barrier segment's.
    pub secret: String,
    pub location: RunLocation,
    /// Path of the barrier segment.
    pub barrier: String,
    /// The coordinator's pid: a participant whose parent is no longer this pid exits.
    pub coordinator_pid: u32,
    /// Seconds between liveness checks while waiting.
    pub wait_slice_s: f64,
}

impl RunInfo {
    pub fn run_id(&self) -> Result<u64, RunInfoError> {
        u64::from_str_radix(&self.id, 16).map_err(|source| RunInfoError::RunId {
            id: self.id.clone(),
            source,
        })
    }

    pub fn secret_words(&self) -> Result<[u64; 2], RunInfoError> {
        if self.secret.len() != 32 {
            return Err(RunInfoError::SecretLength(self.secret.len()));
        }
        let word = |s: &str| u64::from_str_radix(s, 16).map_err(RunInfoError::Secret);
        Ok([word(&self.secret[..16])?, word(&self.secret[16..])?])
    }
}

/// A run id or secret that is not what the protocol says.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RunInfoError {
    #[error("run id {id:?}: {source}")]
    RunId {
        id: String,
        source: std::num::ParseIntError,
    },
    #[error("secret must be 32 hex digits, got {0}")]
    SecretLength(usize),
    #[error("secret: {0}")]
    Secret(std::num::ParseIntError),
}

/// Line 1 on a participant's stdin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentConfig {
    pub protocol: u32,
    pub run: RunInfo,
    /// This participant's index (its barrier slot).
    pub index: usize,
    pub participant: ParticipantConfig,
    pub h: f64,
    pub steps: u64,
    pub record_every: u64,
}

/// Line 1 on a participant's stdout.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    pub protocol: u32,
    /// The secret of the configuration, echoed.
    pub secret: String,
    pub name: String,
    pub states: Vec<String>,
    pub outputs: Vec<String>,
    pub signals: Vec<String>,
    /// Per input port: do the outputs depend on it in the same stage?
    pub feedthrough: Vec<bool>,
    /// The initial state the participant will integrate from.
    pub x0: Vec<f64>,
    /// Optional: a plant's σ of eq. (Dissipation) as the model states it (the SDK sends
    /// `Plant::sigma()`). The coordinator refuses a run whose topology states another `sigma`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<f64>,
}

/// One input port's wiring.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputWiring {
    pub service: ServiceSpec,
    /// Name of the publishing participant.
    pub source: String,
}

/// Line 2 on a participant's stdin: wiring and the schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Start {
    pub plan: Plan,
    /// Rounds per stage.
    pub rounds: u32,
    pub output: ServiceSpec,
    pub inputs: Vec<InputWiring>,
    pub records: ServiceSpec,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seqs_are_consecutive_and_exit_follows_the_final_evaluation() {
        for rounds in 1..4u32 {
            let mut expected = 3;
            for k in 0..3u64 {
                for s in 1..=4u32 {
                    for r in 1..=rounds {
                        assert_eq!(round_seq(k, s, r, rounds), expected);
                        expected += 1;
                    }
                }
            }
            // Final evaluation of a 2-step run: step 2, stage 1, then exit.
            assert_eq!(round_seq(2, 1, rounds, rounds) + 1, exit_seq(2, rounds));
        }
    }
}
