//! What the coordinator's relays and the host daemons say to each other over Zenoh: the
//! messages, their keys, the host key, and the sending half of a sealed session (the frames
//! and their cryptography are `seal.rs`; the bytes travel through `zenoh_link.rs`).
//!
//! One session per host and run: the host's relay (a participant of the coordinator's run
//! standing for every participant placed on that host, `relay.rs`) opens it, proves it holds
//! the host's key by sealing its first message with keys only a key holder can derive, hands over the participants' configurations and start lines, and then
//! forwards each command it is woken for (the union of its participants' rounds) with the
//! samples its participants read from other hosts, each source once; the daemon (`host.rs`)
//! runs the participants on one barrier and shared memory of its own, where they also read
//! each other, and answers each command with the outputs other hosts read and every record,
//! once, tagged as the participants tagged them.

use cosync_core::step_control::Decision;
use serde::{Deserialize, Serialize};

/// Keys of one host's traffic. A session id is 32 lower-case hex digits ([`fresh_id`]).
pub fn down_key(host: &str, session: &str) -> String {
    format!("cosync/v2/{host}/{session}/down")
}
pub fn up_key(host: &str, session: &str) -> String {
    format!("cosync/v2/{host}/{session}/up")
}
pub fn all_down(host: &str) -> String {
    format!("cosync/v2/{host}/*/down")
}
/// Liveliness keys: the daemon's, and each relay session's. Anyone who reaches the daemon
/// can declare and withdraw a token on them, so a withdrawal only makes a side listen
/// harder (see [`GONE_GRACE`]), never ends a session by itself.
pub fn host_alive_key(host: &str) -> String {
    format!("cosync/v2/{host}/alive")
}
pub fn session_alive_key(host: &str, session: &str) -> String {
    format!("cosync/v2/{host}/{session}/alive")
}
pub fn all_sessions_alive(host: &str) -> String {
    format!("cosync/v2/{host}/*/alive")
}
/// The session whose relay's token `key` (a [`crate::zenoh_link::GONE`] message) names.
pub fn gone_session(key: &str) -> Option<&str> {
    key.strip_suffix("#gone")?
        .strip_suffix("/alive")?
        .rsplit('/')
        .next()
        .filter(|s| is_session_id(s))
}

/// The session id of a down key.
pub fn session_of(key: &str) -> Option<&str> {
    key.strip_suffix("/down")?
        .rsplit('/')
        .next()
        .filter(|s| is_session_id(s))
}

/// What [`fresh_id`] makes: 32 lower-case hex digits.
pub fn is_session_id(s: &str) -> bool {
    s.len() == 32 && s.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

/// How often each side says it is alive, and how long the other waits before it gives up.
pub const BEAT: std::time::Duration = std::time::Duration::from_millis(200);
pub const SILENCE: std::time::Duration = std::time::Duration::from_millis(1200);
/// After the other side's liveliness token is withdrawn, how long an authentic message may
/// take to show that it is still there (two beats) before the session ends.
pub const GONE_GRACE: std::time::Duration = std::time::Duration::from_millis(400);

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

/// One participant's barrier-slot report after the last stage of an attempt
/// (docs/protocol.md §5a) as the bits the slot holds: its error part, its next event time
/// and its state-event estimate (0 bits for none). The relay writes them into the
/// participant's slot on the coordinator's barrier, so the coordinator sums and
/// min-reduces exactly the numbers a one-host run would.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct Report {
    pub participant: u32,
    pub part: u64,
    pub next_event: u64,
    pub crossing: u64,
}

impl Report {
    pub fn new(
        participant: u32,
        part: f64,
        next_event: Option<f64>,
        crossing: Option<f64>,
    ) -> Self {
        Self {
            participant,
            part: part.to_bits(),
            next_event: next_event.map_or(0, f64::to_bits),
            crossing: crossing.map_or(0, f64::to_bits),
        }
    }
    pub fn part(&self) -> f64 {
        f64::from_bits(self.part)
    }
    pub fn next_event(&self) -> Option<f64> {
        (self.next_event != 0).then(|| f64::from_bits(self.next_event))
    }
    pub fn crossing(&self) -> Option<f64> {
        (self.crossing != 0).then(|| f64::from_bits(self.crossing))
    }
}

/// The coordinator's decision after an attempt (the barrier header's decision fields), its
/// times as their bits.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct DecisionBits {
    pub accepted: bool,
    pub row: Option<u64>,
    pub final_evaluation: bool,
    pub t: u64,
    pub h: u64,
    pub interpolated: bool,
}

impl From<&Decision> for DecisionBits {
    fn from(d: &Decision) -> Self {
        Self {
            accepted: d.accepted,
            row: d.record,
            final_evaluation: d.final_evaluation,
            t: d.t.to_bits(),
            h: d.h.to_bits(),
            interpolated: d.interpolated,
        }
    }
}

impl From<DecisionBits> for Decision {
    fn from(d: DecisionBits) -> Self {
        Self {
            accepted: d.accepted,
            record: d.row,
            final_evaluation: d.final_evaluation,
            t: f64::from_bits(d.t),
            h: f64::from_bits(d.h),
            interpolated: d.interpolated,
        }
    }
}

/// What the coordinator hands a host for one run, sealed in the relay's first message: the
/// configuration line of each participant placed there, and which of them other hosts read.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Assignment {
    pub configs: Vec<String>,
    /// Run indices of the participants whose outputs leave the host.
    pub forward: Vec<usize>,
}

/// Relay → host, each sealed ([`crate::seal`]) after the assignment.
#[derive(Debug, Serialize, Deserialize)]
pub enum Down {
    /// The participants' start lines, in the order of the assignment.
    Start {
        lines: Vec<String>,
    },
    /// A command to issue, with the samples from other hosts the participants will read.
    /// In a run stepped attempt by attempt (adaptive, or with events) a decide command
    /// carries the coordinator's decision, and the round after which the participants
    /// report their error parts says so (`reports`); in any other run neither is written, so
    /// a fixed-step run's messages are what they always were.
    Command {
        op: u8,
        seq: u64,
        step: u64,
        stage: u32,
        round: u32,
        group: usize,
        samples: Vec<Sample>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        decision: Option<DecisionBits>,
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        reports: bool,
    },
    /// The run stopped: stop the participants.
    Stop,
    Beat,
}

/// Host → relay, each sealed.
#[derive(Debug, Serialize, Deserialize)]
pub enum Up {
    /// The assignment opened: the participants are being started.
    Accepted,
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
    /// With a command marked `reports`, the barrier-slot reports of the participants whose
    /// derivative round it was, in run-index order.
    Done {
        seq: u64,
        outputs: Vec<Sample>,
        records: Vec<Sample>,
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        reports: Vec<Report>,
        /// With a decide command: the run indices of the participants whose element asked
        /// for event mode at the accepted step's end (a step event), which the relay writes
        /// into their slots so the coordinator records the events a one-host run records.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        step_events: Vec<u32>,
    },
    Failed {
        message: String,
    },
    Beat,
}

/// The sending half of one direction of a session: seals each message and puts it, under
/// one lock, so that sequence numbers go out in order whichever thread sends (the beats
/// come from a thread of their own).
pub struct Channel {
    link: std::sync::Arc<crate::zenoh_link::Link>,
    key: String,
    sealer: std::sync::Mutex<crate::seal::Sealer>,
}

impl Channel {
    pub fn new(
        link: std::sync::Arc<crate::zenoh_link::Link>,
        key: String,
        sealer: crate::seal::Sealer,
    ) -> std::sync::Arc<Self> {
        std::sync::Arc::new(Self {
            link,
            key,
            sealer: std::sync::Mutex::new(sealer),
        })
    }

    /// Seals and puts `m`.
    pub fn send<T: Serialize>(&self, m: &T) -> Result<(), crate::zenoh_link::LinkError> {
        self.send_with(|s| s.seal(&encode(m)))
    }

    /// Seals and puts a frame that `seal` makes with the sealer (the relay's first message).
    pub fn send_with(
        &self,
        seal: impl FnOnce(&mut crate::seal::Sealer) -> Vec<u8>,
    ) -> Result<(), crate::zenoh_link::LinkError> {
        let mut sealer = self.sealer.lock().unwrap_or_else(|e| e.into_inner());
        let frame = seal(&mut sealer);
        self.link.put(&self.key, frame)
    }

    /// Sends `beat` every [`BEAT`] from a thread of its own, for as long as the channel is
    /// in use (the thread holds it weakly) and the link accepts it.
    pub fn beat<T: Serialize + Send + 'static>(self: &std::sync::Arc<Self>, beat: T) {
        let weak = std::sync::Arc::downgrade(self);
        std::thread::spawn(move || {
            while let Some(ch) = weak.upgrade() {
                if ch.send(&beat).is_err() {
                    break;
                }
                drop(ch);
                std::thread::sleep(BEAT);
            }
        });
    }
}

/// Whether a participant with `plan` is woken by a command `op` of round `round`: the prime
/// wakes level 0 (which publishes first), a round those whose wake rounds hold it, setup,
/// decide and exit everyone. The relay and the daemon count the same participants with it.
pub fn woken(plan: &cosync_core::schedule::Plan, op: cosync_core::clock::Op, round: u32) -> bool {
    use cosync_core::clock::Op;
    match op {
        Op::Prime => plan.level == 0,
        Op::Round => plan.wake_rounds().contains(&(round as usize)),
        Op::Setup | Op::Exit | Op::Decide => true,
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
    fn keys_name_their_session_and_nothing_else_passes_for_one() {
        let id = fresh_id();
        assert!(is_session_id(&id));
        assert_eq!(session_of(&down_key("b", &id)), Some(id.as_str()));
        let gone = format!("{}{}", session_alive_key("b", &id), crate::zenoh_link::GONE);
        assert_eq!(gone_session(&gone), Some(id.as_str()));
        assert_eq!(session_of(&gone), None);
        assert_eq!(session_of("cosync/v2/b/x/down"), None);
        assert_eq!(session_of(&down_key("b", &id.to_uppercase())), None);
    }

    #[test]
    fn reports_and_decisions_travel_bit_for_bit() {
        let r = Report::new(7, 3.25e-17, Some(1.3), None);
        let back: Report = decode(&encode(&r)).unwrap();
        assert_eq!(back, r);
        assert_eq!(back.part().to_bits(), 3.25e-17f64.to_bits());
        assert_eq!((back.next_event(), back.crossing()), (Some(1.3), None));
        let d = Decision {
            accepted: false,
            record: Some(4),
            final_evaluation: true,
            t: 0.1 + 0.2,
            h: 1.0 / 3.0,
            interpolated: true,
        };
        let bits: DecisionBits = decode(&encode(&DecisionBits::from(&d))).unwrap();
        let got = Decision::from(bits);
        assert_eq!(got, d);
        assert_eq!(
            (got.t.to_bits(), got.h.to_bits()),
            (d.t.to_bits(), d.h.to_bits())
        );
    }

    /// A fixed-step run's command and answer are the bytes they were before the fields of
    /// runs stepped attempt by attempt existed.
    #[test]
    fn fixed_step_messages_carry_no_new_fields() {
        let cmd = Down::Command {
            op: 3,
            seq: 9,
            step: 1,
            stage: 2,
            round: 1,
            group: 1,
            samples: vec![Sample::new(0, 1, 2, &[0.5])],
            decision: None,
            reports: false,
        };
        assert_eq!(
            String::from_utf8(encode(&cmd)).unwrap(),
            r#"{"Command":{"op":3,"seq":9,"step":1,"stage":2,"round":1,"group":1,"samples":[{"source":0,"step":1,"stage":2,"bits":[4602678819172646912]}]}}"#
        );
        let done = Up::Done {
            seq: 9,
            outputs: Vec::new(),
            records: Vec::new(),
            reports: Vec::new(),
            step_events: Vec::new(),
        };
        assert_eq!(
            String::from_utf8(encode(&done)).unwrap(),
            r#"{"Done":{"seq":9,"outputs":[],"records":[]}}"#
        );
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
