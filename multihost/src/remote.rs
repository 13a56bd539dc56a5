//! What the coordinator's relays and the host daemons say to each other over Zenoh (issue
//! #13): the messages, their keys, the host key and the HMAC challenge. Transport-free: the
//! bytes travel through `zenoh_link.rs`.
//!
//! One session per host and run: the host's relay (a participant of the coordinator's run
//! standing for every participant placed on that host, `relay.rs`) opens it, proves it holds
//! the host's key, hands over the participants' configurations and start lines, and then
//! forwards each command it is woken for (the union of its participants' rounds) with the
//! samples its participants read from other hosts, each source once; the daemon (`host.rs`)
//! runs the participants on one barrier and shared memory of its own, where they also read
//! each other, and answers each command with the outputs other hosts read and every record,
//! once, tagged as the participants tagged them.

use hmac::{Hmac, Mac};
use serde::{Deserialize, Serialize};
use sha2::Sha256;

/// Keys of one host's traffic.
pub fn down_key(host: &str, session: &str) -> String {
    format!("cosync/v1/{host}/{session}/down")
}
pub fn up_key(host: &str, session: &str) -> String {
    format!("cosync/v1/{host}/{session}/up")
}
pub fn all_down(host: &str) -> String {
    format!("cosync/v1/{host}/*/down")
}
pub fn beat_key(host: &str) -> String {
    format!("cosync/v1/{host}/beat")
}
/// Liveliness keys: the daemon's, and each relay session's.
pub fn host_alive_key(host: &str) -> String {
    format!("cosync/v1/{host}/alive")
}
pub fn session_alive_key(host: &str, session: &str) -> String {
    format!("cosync/v1/{host}/{session}/alive")
}
pub fn all_sessions_alive(host: &str) -> String {
    format!("cosync/v1/{host}/*/alive")
}
/// The session whose relay's token `key` (a [`crate::zenoh_link::GONE`] message) names.
pub fn gone_session(key: &str) -> Option<&str> {
    key.strip_suffix("#gone")?
        .strip_suffix("/alive")?
        .rsplit('/')
        .next()
}

/// The session id of a down key.
pub fn session_of(key: &str) -> Option<&str> {
    key.strip_suffix("/down")?.rsplit('/').next()
}

/// How often each side says it is alive, and how long the other waits before it gives up.
pub const BEAT: std::time::Duration = std::time::Duration::from_millis(200);
pub const SILENCE: std::time::Duration = std::time::Duration::from_millis(1200);

/// One tagged sample of participant `source` (the publisher's index in the run); the
/// values travel as their IEEE-754 bits, so they arrive bit for bit.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Sample {
    pub source: u32,
    pub step: u64,
    pub stage: u32,
    pub bits: Vec<u64>,
}

impl Sample {
    pub fn new(source: u32, step: u64, stage: u32, values: &[f64]) -> Self {
        Self {
            source,
            step,
            stage,
            bits: values.iter().map(|v| v.to_bits()).collect(),
        }
    }
    pub fn values(&self) -> Vec<f64> {
        self.bits.iter().map(|b| f64::from_bits(*b)).collect()
    }
}

/// What the coordinator hands a host for one run (HMAC-bound): the configuration line of
/// each participant placed there, and which of them other hosts read.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Assignment {
    pub configs: Vec<String>,
    /// Run indices of the participants whose outputs leave the host.
    pub forward: Vec<usize>,
}

impl Assignment {
    /// The bytes the HMAC covers.
    pub fn signed_text(&self) -> String {
        encode_text(self)
    }
}

/// Relay → host.
#[derive(Debug, Serialize, Deserialize)]
pub enum Down {
    /// Asks for a challenge.
    Open,
    /// The answer: HMAC-SHA256 over the challenge, the session and the assignment.
    Auth {
        mac: String,
        assignment: Assignment,
    },
    /// The participants' start lines, in the order of the assignment.
    Start {
        lines: Vec<String>,
    },
    /// A command to issue, with the samples from other hosts the participants will read.
    Command {
        op: u8,
        seq: u64,
        step: u64,
        stage: u32,
        round: u32,
        group: usize,
        samples: Vec<Sample>,
    },
    /// The run stopped: stop the participants.
    Stop,
    Beat,
}

/// Host → relay.
#[derive(Debug, Serialize, Deserialize)]
pub enum Up {
    Challenge {
        nonce: String,
    },
    Refused {
        message: String,
    },
    /// The participants' hellos, and where they run (evidence for the summary).
    Hello {
        lines: Vec<String>,
        pids: Vec<u32>,
        netns: String,
        hostname: String,
    },
    /// Command `seq` completed; what the participants published meanwhile that leaves the
    /// host: outputs other hosts read, and records.
    Done {
        seq: u64,
        outputs: Vec<Sample>,
        records: Vec<Sample>,
    },
    Failed {
        message: String,
    },
}

fn encode_text<T: Serialize>(m: &T) -> String {
    serde_json::to_string(m).unwrap_or_default()
}

/// Whether a participant with `plan` is woken by a command `op` of round `round`: the prime
/// wakes level 0 (which publishes first), a round those whose wake rounds hold it, setup and
/// exit everyone. The relay and the daemon count the same participants with it.
pub fn woken(plan: &cosync_core::schedule::Plan, op: cosync_core::clock::Op, round: u32) -> bool {
    use cosync_core::clock::Op;
    match op {
        Op::Prime => plan.level == 0,
        Op::Round => plan.wake_rounds().contains(&(round as usize)),
        Op::Setup | Op::Exit => true,
    }
}

pub fn encode<T: Serialize>(m: &T) -> Vec<u8> {
    serde_json::to_vec(m).unwrap_or_default()
}

pub fn decode<'a, T: Deserialize<'a>>(b: &'a [u8]) -> Option<T> {
    serde_json::from_slice(b).ok()
}

/// A host key: 32 random bytes, as 64 hex digits in the key file.
pub struct Key(pub Vec<u8>);

/// A key file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    #[error("reading the key file {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error(
        "the key file {path} is not 64 hex digits (write one with `coordinator host --gen-key FILE`)"
    )]
    Format { path: String },
    #[error("the key file {path} is readable by others (mode {mode:o}): chmod 600 it")]
    Open { path: String, mode: u32 },
    #[error("writing the key file {path}: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
}

impl Key {
    pub fn read(path: &std::path::Path) -> Result<Self, KeyError> {
        use std::os::unix::fs::PermissionsExt;
        let shown = path.display().to_string();
        let read = |source| KeyError::Read {
            path: shown.clone(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(read)?;
        let mode = meta.permissions().mode() & 0o777;
        if mode & 0o077 != 0 {
            return Err(KeyError::Open { path: shown, mode });
        }
        let text = std::fs::read_to_string(path).map_err(read)?;
        let text = text.trim();
        if text.len() != 64 {
            return Err(KeyError::Format { path: shown });
        }
        let bytes = (0..32)
            .map(|i| u8::from_str_radix(&text[2 * i..2 * i + 2], 16))
            .collect::<Result<Vec<u8>, _>>()
            .map_err(|_| KeyError::Format { path: shown })?;
        Ok(Self(bytes))
    }

    /// Writes a new random key, owner-only; refuses to overwrite a file.
    pub fn generate(path: &std::path::Path) -> Result<(), KeyError> {
        use std::io::Write;
        use std::os::unix::fs::OpenOptionsExt;
        let mut bytes = [0u8; 32];
        random(&mut bytes);
        let write = |source| KeyError::Write {
            path: path.display().to_string(),
            source,
        };
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(path)
            .map_err(write)?;
        writeln!(f, "{}", hex(&bytes)).map_err(write)
    }

    /// HMAC-SHA256 over the host name, session, challenge and configuration.
    pub fn mac(&self, host: &str, session: &str, nonce: &str, config: &str) -> Vec<u8> {
        let mut m = self.hmac();
        for part in ["cosync-host-v1", host, session, nonce, config] {
            m.update(&(part.len() as u64).to_le_bytes());
            m.update(part.as_bytes());
        }
        m.finalize().into_bytes().to_vec()
    }

    /// Whether `mac_hex` is [`Key::mac`] of these (compared in constant time).
    pub fn verify(
        &self,
        host: &str,
        session: &str,
        nonce: &str,
        config: &str,
        mac_hex: &str,
    ) -> bool {
        let Some(given) = unhex(mac_hex) else {
            return false;
        };
        let mut m = self.hmac();
        for part in ["cosync-host-v1", host, session, nonce, config] {
            m.update(&(part.len() as u64).to_le_bytes());
            m.update(part.as_bytes());
        }
        m.verify_slice(&given).is_ok()
    }

    fn hmac(&self) -> Hmac<Sha256> {
        // HMAC takes keys of any length: this cannot fail.
        <Hmac<Sha256> as Mac>::new_from_slice(&self.0).expect("HMAC accepts any key length")
    }
}

/// Random bytes from the kernel.
pub fn random(buf: &mut [u8]) {
    let mut filled = 0;
    while filled < buf.len() {
        match rustix::rand::getrandom(&mut buf[filled..], rustix::rand::GetRandomFlags::empty()) {
            Ok(n) => filled += n,
            Err(_) => std::thread::yield_now(),
        }
    }
}

pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(text: &str) -> Option<Vec<u8>> {
    if !text.len().is_multiple_of(2) {
        return None;
    }
    (0..text.len() / 2)
        .map(|i| u8::from_str_radix(text.get(2 * i..2 * i + 2)?, 16).ok())
        .collect()
}

/// A fresh random id (sessions, challenges).
pub fn fresh_id() -> String {
    let mut b = [0u8; 16];
    random(&mut b);
    hex(&b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mac_binds_key_session_challenge_and_configuration() {
        let k = Key(vec![7; 32]);
        let mac = hex(&k.mac("b", "s1", "n1", "cfg"));
        assert!(k.verify("b", "s1", "n1", "cfg", &mac));
        assert!(!k.verify("b", "s1", "n2", "cfg", &mac));
        assert!(!k.verify("b", "s2", "n1", "cfg", &mac));
        assert!(!k.verify("b", "s1", "n1", "cfg2", &mac));
        assert!(!Key(vec![8; 32]).verify("b", "s1", "n1", "cfg", &mac));
        assert_eq!(session_of(&down_key("b", "abc")), Some("abc"));
        let gone = format!(
            "{}{}",
            session_alive_key("b", "abc"),
            crate::zenoh_link::GONE
        );
        assert_eq!(gone_session(&gone), Some("abc"));
        assert_eq!(session_of(&gone), None);
    }

    #[test]
    fn samples_travel_bit_for_bit() {
        let v = [0.1, -0.0, f64::MIN_POSITIVE, 1e300];
        let s = Sample::new(2, 5, 3, &v);
        let back: Sample = decode(&encode(&s)).unwrap();
        let got = back.values();
        assert!(v.iter().zip(&got).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
