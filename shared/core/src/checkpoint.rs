//! A run's checkpoint as bytes (the coordinator writes and reads the files): a versioned
//! header, the hash of the run's computation, the step it was taken at and every
//! participant's full state there, bincode 2 (serde) encoded, then a checksum of everything
//! before it. At a step boundary the state vector *is* a participant's whole state: the
//! elements are pure functions of it (docs/protocol.md), the integrator's position is the step.
//!
//! Layout: `COSYNCCP` (8 bytes), format version (u32 little-endian), payload length (u64 LE),
//! the bincode payload ([`Checkpoint`]), FNV-1a 64 of all preceding bytes (u64 LE).
//!
//! A run stepped attempt by attempt (an adaptive method) is more than its states at a row: its
//! step-size controller carries the wanted step, the last error, the rejection flag and the
//! counters across it, and the rows its steps end on. Version 3 appends that
//! ([`Checkpoint::stepping`]); a checkpoint without it is written as version 1, byte for byte
//! what builds before version 2 wrote. Version 2 (a controller's state without its landing
//! rows, from a build that did not interpolate rows) is not read.
//!
//! An element with a discrete state beyond its state vector (an FMU plant with events) keeps
//! it in a file beside the checkpoint, written by whoever holds the element (docs/checkpoints.md).
//! Version 3 appends the list of those files, each with its participant and the FNV-1a 64 of
//! its bytes ([`Checkpoint::discrete`]); a checkpoint without any is still version 1 or 3.

use serde::{Deserialize, Serialize};

/// The file's first bytes.
pub const MAGIC: &[u8; 8] = b"COSYNCCP";
/// The format of a run stepped attempt by attempt: version 3 holds a controller's state with
/// the rows its steps end on.
pub const VERSION: u32 = 3;
/// The newest format this build writes and reads: version 3 and the discrete-state files.
pub const VERSION_DISCRETE: u32 = 4;
/// A controller's state without its landing rows: no longer read (its run landed on every
/// row, where this build interpolates).
pub const VERSION_RETIRED: u32 = 2;
/// The format of a checkpoint without a controller's state (fixed-step runs), still written
/// for them and read.
pub const VERSION_FIXED: u32 = 1;

/// What a checkpoint holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// [`computation_hash`] of the run it was taken from.
    pub topology_hash: u64,
    /// The topology's name, for messages.
    pub topology: String,
    /// The step boundary it was taken at (t = step · h); events of this step are applied.
    pub step: u64,
    /// `h.to_bits()`.
    pub h_bits: u64,
    /// Every participant's name and state, in participant order.
    pub states: Vec<(String, Vec<f64>)>,
    /// A run stepped attempt by attempt: what its controller carries past this row (format
    /// version 3; `None` for a fixed-step run, whose file is version 1).
    pub stepping: Option<crate::step_control::Carried>,
    /// The participants' discrete-state files beside the checkpoint (format version 4; empty
    /// in versions 1 and 3).
    pub discrete: Vec<DiscreteFile>,
}

/// A participant's discrete state saved beside a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiscreteFile {
    /// The participant's name.
    pub participant: String,
    /// The file's name, in the checkpoint's directory.
    pub file: String,
    /// FNV-1a 64 of its bytes: a changed or exchanged file is refused.
    pub fnv: u64,
}

/// The name of participant `participant`'s discrete-state file of the checkpoint at `step`.
pub fn discrete_file_name(step: u64, participant: &str) -> String {
    format!("checkpoint-{step}.{participant}.fmustate")
}

/// The payload of format version 3: [`Checkpoint`] without `discrete`.
#[derive(Serialize, Deserialize)]
struct Stepped {
    topology_hash: u64,
    topology: String,
    step: u64,
    h_bits: u64,
    states: Vec<(String, Vec<f64>)>,
    stepping: Option<crate::step_control::Carried>,
}

/// The payload of format version 1: [`Checkpoint`] without `stepping`.
#[derive(Serialize, Deserialize)]
struct Fixed {
    topology_hash: u64,
    topology: String,
    step: u64,
    h_bits: u64,
    states: Vec<(String, Vec<f64>)>,
}

/// Why bytes are not a checkpoint this build can resume.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("not a cosync checkpoint (it does not start with {:?})", std::str::from_utf8(MAGIC).unwrap_or_default())]
    NotACheckpoint,
    #[error(
        "checkpoint format version {got}, this build reads versions {VERSION_FIXED}, {VERSION} and {VERSION_DISCRETE}"
    )]
    Version { got: u32 },
    #[error("truncated: {len} bytes, expected {expected}")]
    Truncated { len: usize, expected: usize },
    #[error("corrupted: checksum {got:016x}, expected {expected:016x}")]
    Checksum { got: u64, expected: u64 },
    #[error("corrupted: {len} bytes, expected {expected}")]
    Longer { len: usize, expected: usize },
    #[error("corrupted: {0}")]
    Decode(#[source] bincode::error::DecodeError),
    #[error("corrupted: trailing bytes")]
    TrailingBytes,
}

const HEADER: usize = 8 + 4 + 8;

/// FNV-1a 64.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard()
        .with_little_endian()
        .with_fixed_int_encoding()
}

/// The most bytes decoding may claim for containers it allocates up front (the names'
/// strings): a length prefix is bincode's word for how much to allocate, and a checksum
/// proves nothing against a file made to lie, so a claim beyond this fails before the
/// allocation. A network's names take a small fraction of it.
const DECODE_LIMIT: usize = 1 << 26;

fn decode_config() -> impl bincode::config::Config {
    bincode::config::standard()
        .with_little_endian()
        .with_fixed_int_encoding()
        .with_limit::<DECODE_LIMIT>()
}

impl Checkpoint {
    pub fn encode(&self) -> Vec<u8> {
        const ENCODES: &str = "a checkpoint always encodes (no maps, no custom serializers)";
        let (version, payload) = match self.stepping {
            _ if !self.discrete.is_empty() => (
                VERSION_DISCRETE,
                bincode::serde::encode_to_vec(self, config()),
            ),
            Some(_) => (
                VERSION,
                bincode::serde::encode_to_vec(
                    Stepped {
                        topology_hash: self.topology_hash,
                        topology: self.topology.clone(),
                        step: self.step,
                        h_bits: self.h_bits,
                        states: self.states.clone(),
                        stepping: self.stepping,
                    },
                    config(),
                ),
            ),
            None => (
                VERSION_FIXED,
                bincode::serde::encode_to_vec(
                    Fixed {
                        topology_hash: self.topology_hash,
                        topology: self.topology.clone(),
                        step: self.step,
                        h_bits: self.h_bits,
                        states: self.states.clone(),
                    },
                    config(),
                ),
            ),
        };
        let payload = payload.expect(ENCODES);
        let mut out = Vec::with_capacity(HEADER + payload.len() + 8);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&version.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&payload);
        let sum = fnv1a(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }

    pub fn decode(bytes: &[u8]) -> Result<Self, CheckpointError> {
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(CheckpointError::NotACheckpoint);
        }
        if bytes.len() < HEADER {
            return Err(CheckpointError::Truncated {
                len: bytes.len(),
                expected: HEADER + 8,
            });
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap_or_default());
        if !(VERSION_FIXED..=VERSION_DISCRETE).contains(&version) || version == VERSION_RETIRED {
            return Err(CheckpointError::Version { got: version });
        }
        let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap_or_default());
        let expected = usize::try_from(len)
            .ok()
            .and_then(|l| l.checked_add(HEADER + 8))
            .unwrap_or(usize::MAX);
        if bytes.len() != expected {
            return if bytes.len() < expected {
                Err(CheckpointError::Truncated {
                    len: bytes.len(),
                    expected,
                })
            } else {
                Err(CheckpointError::Longer {
                    len: bytes.len(),
                    expected,
                })
            };
        }
        let body = &bytes[..expected - 8];
        let stored = u64::from_le_bytes(bytes[expected - 8..].try_into().unwrap_or_default());
        let got = fnv1a(body);
        if got != stored {
            return Err(CheckpointError::Checksum {
                got,
                expected: stored,
            });
        }
        let payload = &body[HEADER..];
        let (c, used): (Self, usize) = if version == VERSION_DISCRETE {
            bincode::serde::decode_from_slice(payload, decode_config())
                .map_err(CheckpointError::Decode)?
        } else if version == VERSION {
            let (s, used): (Stepped, usize) =
                bincode::serde::decode_from_slice(payload, decode_config())
                    .map_err(CheckpointError::Decode)?;
            let c = Self {
                topology_hash: s.topology_hash,
                topology: s.topology,
                step: s.step,
                h_bits: s.h_bits,
                states: s.states,
                stepping: s.stepping,
                discrete: Vec::new(),
            };
            (c, used)
        } else {
            let (f, used): (Fixed, usize) =
                bincode::serde::decode_from_slice(payload, decode_config())
                    .map_err(CheckpointError::Decode)?;
            let c = Self {
                topology_hash: f.topology_hash,
                topology: f.topology,
                step: f.step,
                h_bits: f.h_bits,
                states: f.states,
                stepping: None,
                discrete: Vec::new(),
            };
            (c, used)
        };
        if used != body.len() - HEADER {
            return Err(CheckpointError::TrailingBytes);
        }
        Ok(c)
    }
}

/// The hash of what a run computes: the participants' configurations (models, wiring,
/// initial states), the scheduled events, h and the method. Debug text of f64 is its
/// shortest exact form, so two runs hash alike exactly when they compute the same thing.
/// The default method adds nothing to the text, so a classic RK4 run hashes as it did
/// before runs could choose a method, and its existing checkpoints still resume. An adaptive
/// method's step control (`rtol`, `atol`, `h_max`, `h_min`, dense output and the rows its
/// steps end on) and its rows' interval (`record_every`) are part of what it computes.
pub fn computation_hash(
    participants: &[crate::network::ParticipantConfig],
    events: &crate::event::Schedule,
    params: &crate::reference::RunParams,
) -> u64 {
    let (h, method) = (params.h, params.method);
    let mut text = format!("{participants:?}\n{events:?}\n{}", h.to_bits());
    if method != crate::method::Method::default() {
        text.push_str("\nmethod ");
        text.push_str(method.name());
    }
    if method.is_adaptive() {
        let control = params.step_control();
        text.push_str(&format!(
            "\ncontrol {control:?}\nrecord_every {}",
            params.record_every
        ));
    }
    fnv1a(text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example() -> Checkpoint {
        Checkpoint {
            topology_hash: 42,
            topology: "t".into(),
            step: 300,
            h_bits: 0.01f64.to_bits(),
            states: vec![("node1".into(), vec![1.0, -0.0, f64::MIN_POSITIVE, 1e300])],
            stepping: None,
            discrete: Vec::new(),
        }
    }

    /// Discrete-state files make a version 4 file that names them and round-trips.
    #[test]
    fn discrete_state_files_are_version_4_and_round_trip() {
        let mut c = example();
        c.discrete = vec![DiscreteFile {
            participant: "node1".into(),
            file: discrete_file_name(300, "node1"),
            fnv: 0x0123_4567_89ab_cdef,
        }];
        let bytes = c.encode();
        assert_eq!(&bytes[8..12], &VERSION_DISCRETE.to_le_bytes());
        assert_eq!(Checkpoint::decode(&bytes).unwrap(), c);
        assert_eq!(c.discrete[0].file, "checkpoint-300.node1.fmustate");
    }

    /// A controller's state makes a version 3 file that round-trips bit for bit; without it
    /// the file is version 1, as builds before version 2 wrote it.
    #[test]
    fn a_controller_state_is_version_3_and_round_trips() {
        let fixed = example().encode();
        assert_eq!(&fixed[8..12], &VERSION_FIXED.to_le_bytes());
        let mut c = example();
        c.stepping = Some(crate::step_control::Carried {
            wanted: 0.1 + 0.2,
            after_reject: true,
            last_error: 1.5,
            accepted: 7,
            rejected: 3,
            h_smallest: f64::MIN_POSITIVE,
            h_largest: 0.3,
            next_event: Some(2.5),
            crossing_at: None,
            bracket: Some(2.75),
            land_every: Some(40),
        });
        let bytes = c.encode();
        assert_eq!(&bytes[8..12], &VERSION.to_le_bytes());
        assert_eq!(Checkpoint::decode(&bytes).unwrap(), c);
        assert_eq!(Checkpoint::decode(&fixed).unwrap(), example());
    }

    #[test]
    fn round_trips_bit_for_bit_and_refuses_damage() {
        let c = example();
        let bytes = c.encode();
        let back = Checkpoint::decode(&bytes).unwrap();
        assert_eq!(back, c);
        assert_eq!(back.states[0].1[1].to_bits(), (-0.0f64).to_bits());
        assert!(matches!(
            Checkpoint::decode(&bytes[..bytes.len() - 3]),
            Err(CheckpointError::Truncated { .. })
        ));
        let mut bad = bytes.clone();
        bad[HEADER + 5] ^= 1;
        assert!(matches!(
            Checkpoint::decode(&bad),
            Err(CheckpointError::Checksum { .. })
        ));
        // Version 2 (a controller's state without its landing rows) is no longer read.
        for retired in [2u8, 5] {
            let mut other = bytes.clone();
            other[8] = retired;
            assert!(matches!(
                Checkpoint::decode(&other),
                Err(CheckpointError::Version { got }) if got == u32::from(retired)
            ));
        }
        assert!(matches!(
            Checkpoint::decode(b"hello world, not a checkpoint"),
            Err(CheckpointError::NotACheckpoint)
        ));
    }

    /// A checkpoint whose payload is `payload`, framed and checksummed as `encode` does.
    fn framed(payload: &[u8]) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&VERSION_FIXED.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(payload);
        let sum = fnv1a(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }

    #[test]
    fn a_length_prefix_beyond_the_file_is_refused_before_allocating() {
        for claimed in [1u64 << 40, 1 << 63, u64::MAX, DECODE_LIMIT as u64 + 1] {
            let mut payload = 42u64.to_le_bytes().to_vec();
            payload.extend_from_slice(&claimed.to_le_bytes());
            payload.extend_from_slice(b"abc");
            assert!(
                matches!(
                    Checkpoint::decode(&framed(&payload)),
                    Err(CheckpointError::Decode(_))
                ),
                "a name of {claimed} bytes"
            );
        }
        // And a participant count the payload cannot hold.
        let mut c = example().encode();
        let states_len_at = HEADER + 8 + 8 + 1 + 8 + 8;
        c[states_len_at..states_len_at + 8].copy_from_slice(&(1u64 << 62).to_le_bytes());
        let payload = c[HEADER..c.len() - 8].to_vec();
        assert!(Checkpoint::decode(&framed(&payload)).is_err());
    }

    proptest::proptest! {
        #[test]
        fn any_bytes_decode_to_an_error_or_a_checkpoint_never_a_panic(
            payload in proptest::collection::vec(proptest::num::u8::ANY, 0..256),
        ) {
            // Checksummed, so the decoder itself is what the bytes reach.
            let _ = Checkpoint::decode(&framed(&payload));
        }

        #[test]
        fn checkpoints_round_trip(
            step in proptest::num::u64::ANY,
            names in proptest::collection::vec("[a-z0-9]{0,12}", 0..6),
            x in proptest::collection::vec(proptest::num::f64::ANY, 0..5),
        ) {
            let c = Checkpoint {
                topology_hash: step ^ 7,
                topology: "t".into(),
                step,
                h_bits: 0.01f64.to_bits(),
                states: names.into_iter().map(|n| (n, x.clone())).collect(),
                stepping: None,
                discrete: Vec::new(),
            };
            let back = Checkpoint::decode(&c.encode()).unwrap();
            proptest::prop_assert_eq!(back.states.len(), c.states.len());
            for (a, b) in back.states.iter().zip(&c.states) {
                proptest::prop_assert_eq!(&a.0, &b.0);
                let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                proptest::prop_assert_eq!(bits(&a.1), bits(&b.1));
            }
        }
    }
}
