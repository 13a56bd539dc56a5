//! A run's checkpoint as bytes (the coordinator writes and reads the files): a versioned
//! header, the hash of the run's computation, the step it was taken at and every
//! participant's full state there, bincode 2 (serde) encoded, then a checksum of everything
//! before it. At a step boundary the state vector *is* a participant's whole state: the
//! elements are pure functions of it (docs/protocol.md), the integrator's position is the step.
//!
//! Layout: `COSYNCCP` (8 bytes), format version (u32 little-endian), payload length (u64 LE),
//! the bincode payload ([`Checkpoint`]), FNV-1a 64 of all preceding bytes (u64 LE).

use serde::{Deserialize, Serialize};

/// The file's first bytes.
pub const MAGIC: &[u8; 8] = b"COSYNCCP";
/// The format this build writes and reads.
pub const VERSION: u32 = 1;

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
}

/// Why bytes are not a checkpoint this build can resume.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("not a cosync checkpoint (it does not start with {:?})", std::str::from_utf8(MAGIC).unwrap_or_default())]
    NotACheckpoint,
    #[error("checkpoint format version {got}, this build reads version {VERSION}")]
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
        let payload = bincode::serde::encode_to_vec(self, config())
            .expect("a checkpoint always encodes (no maps, no custom serializers)");
        let mut out = Vec::with_capacity(HEADER + payload.len() + 8);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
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
        if version != VERSION {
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
        let (c, used): (Self, usize) =
            bincode::serde::decode_from_slice(&body[HEADER..], decode_config())
                .map_err(CheckpointError::Decode)?;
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
/// before runs could choose a method, and its existing checkpoints still resume.
pub fn computation_hash(
    participants: &[crate::network::ParticipantConfig],
    events: &crate::event::Schedule,
    h: f64,
    method: crate::method::Method,
) -> u64 {
    let mut text = format!("{participants:?}\n{events:?}\n{}", h.to_bits());
    if method != crate::method::Method::default() {
        text.push_str("\nmethod ");
        text.push_str(method.name());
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
        }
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
        let mut v2 = bytes.clone();
        v2[8] = 2;
        assert!(matches!(
            Checkpoint::decode(&v2),
            Err(CheckpointError::Version { got: 2 })
        ));
        assert!(matches!(
            Checkpoint::decode(b"hello world, not a checkpoint"),
            Err(CheckpointError::NotACheckpoint)
        ));
    }

    /// A checkpoint whose payload is `payload`, framed and checksummed as `encode` does.
    fn framed(payload: &[u8]) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&VERSION.to_le_bytes());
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
