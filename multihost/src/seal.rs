//! The frames of a multi-host session and their cryptography, transport-free: what a relay
//! and a host daemon put on their Zenoh keys, as bytes. Anyone who reaches the daemon's port
//! can subscribe to those keys and publish on them, so nothing here trusts the transport:
//!
//! - The handshake shows a passive listener only random numbers. The relay's `Open` carries
//!   its nonce; the daemon's `Challenge` adds its own nonce (a keyed function of the session,
//!   the relay's nonce and a 10-second epoch, so the daemon keeps no state for an `Open`)
//!   and a tag made with the host key, so that a relay never answers a forged challenge.
//! - Both sides derive the session's two keys with HKDF-SHA256 from the host key and both
//!   nonces: one per direction. The relay's `Auth` is the first sealed message (the
//!   participants' configurations); only a holder of the host key can seal it, and it opens
//!   only within the epoch of its challenge.
//! - Every later message is sealed with ChaCha20-Poly1305 under its direction's key, its
//!   AEAD nonce the message's sequence number (0, 1, 2, … per direction), which also goes in
//!   the clear and in the associated data. A receiver accepts exactly the next number:
//!   anything older (a replay) or that does not open (an injection, garbage) is ignored and
//!   counted; an authentic message from the future means one was lost, which fails the run.
//!
//! [`parse`] is total: any bytes give a frame or `None`, never a panic (fuzzed by
//! `fuzz/fuzz_targets/multi_host_frame.rs`, and a proptest below). The module uses no other
//! module of the crate outside its tests, so that the fuzz target can compile it alone.

use chacha20poly1305::aead::{Aead, Payload};
use chacha20poly1305::{ChaCha20Poly1305, KeyInit};
use hkdf::Hkdf;
use hmac::{Hmac, Mac};
use sha2::Sha256;

/// Bytes of each side's nonce.
pub const NONCE: usize = 32;
/// Bytes of the challenge's tag (HMAC-SHA256).
const TAG: usize = 32;
/// Bytes the AEAD adds to a message (Poly1305).
const AEAD_TAG: usize = 16;
/// The largest frame anyone opens: larger ones are ignored before any work is done.
pub const MAX_FRAME: usize = 64 << 20;
/// How long a challenge stays answerable: its epoch and the next one (10–20 s).
pub const EPOCH: std::time::Duration = std::time::Duration::from_secs(10);

const OPEN: u8 = 0xC1;
const CHALLENGE: u8 = 0xC2;
const AUTH: u8 = 0xC3;
const SEALED: u8 = 0xC4;

/// A nonce of either side.
pub type Nonce = [u8; NONCE];

/// A sealed message: its sequence number, the bytes it authenticates in the clear (the
/// frame's header) and the ciphertext with its tag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sealed<'a> {
    pub seq: u64,
    header: &'a [u8],
    body: &'a [u8],
}

/// One frame as it travels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Frame<'a> {
    /// Relay → host: asks for a challenge.
    Open { relay: Nonce },
    /// Host → relay: the host's nonce, and its tag under the host key.
    Challenge {
        relay: Nonce,
        host: Nonce,
        tag: [u8; TAG],
    },
    /// Relay → host: the first sealed message, with the nonces it answers.
    Auth {
        relay: Nonce,
        host: Nonce,
        sealed: Sealed<'a>,
    },
    /// Either way: every later message.
    Sealed(Sealed<'a>),
}

fn take<const N: usize>(b: &[u8], at: usize) -> Option<[u8; N]> {
    b.get(at..at.checked_add(N)?)?.try_into().ok()
}

/// Reads a frame; `None` for anything that is not one (never a panic).
pub fn parse(b: &[u8]) -> Option<Frame<'_>> {
    if b.len() > MAX_FRAME {
        return None;
    }
    let sealed = |header_len: usize| -> Option<Sealed<'_>> {
        let seq = u64::from_le_bytes(take::<8>(b, header_len - 8)?);
        let body = b.get(header_len..)?;
        (body.len() >= AEAD_TAG).then_some(Sealed {
            seq,
            header: &b[..header_len],
            body,
        })
    };
    match *b.first()? {
        OPEN if b.len() == 1 + NONCE => Some(Frame::Open { relay: take(b, 1)? }),
        CHALLENGE if b.len() == 1 + 2 * NONCE + TAG => Some(Frame::Challenge {
            relay: take(b, 1)?,
            host: take(b, 1 + NONCE)?,
            tag: take(b, 1 + 2 * NONCE)?,
        }),
        AUTH => Some(Frame::Auth {
            relay: take(b, 1)?,
            host: take(b, 1 + NONCE)?,
            sealed: sealed(1 + 2 * NONCE + 8)?,
        }),
        SEALED => Some(Frame::Sealed(sealed(1 + 8)?)),
        _ => None,
    }
}

pub fn open_frame(relay: &Nonce) -> Vec<u8> {
    let mut f = vec![OPEN];
    f.extend_from_slice(relay);
    f
}

/// Length-prefixed parts, so that no two lists of parts give the same bytes.
fn feed(m: &mut Hmac<Sha256>, parts: &[&[u8]]) {
    for p in parts {
        m.update(&(p.len() as u64).to_le_bytes());
        m.update(p);
    }
}

fn hmac(key: &[u8]) -> Hmac<Sha256> {
    // HMAC takes keys of any length: this cannot fail.
    <Hmac<Sha256> as Mac>::new_from_slice(key).expect("HMAC accepts any key length")
}

fn challenge_mac(key: &[u8], host: &str, session: &str, rn: &Nonce, hn: &Nonce) -> Hmac<Sha256> {
    let mut m = hmac(key);
    feed(
        &mut m,
        &[
            b"cosync-host-v2 challenge",
            host.as_bytes(),
            session.as_bytes(),
            rn,
            hn,
        ],
    );
    m
}

/// The daemon's challenge frame: its nonce, tagged with the host key.
pub fn challenge_frame(key: &[u8], host: &str, session: &str, rn: &Nonce, hn: &Nonce) -> Vec<u8> {
    let tag = challenge_mac(key, host, session, rn, hn)
        .finalize()
        .into_bytes();
    let mut f = vec![CHALLENGE];
    f.extend_from_slice(rn);
    f.extend_from_slice(hn);
    f.extend_from_slice(&tag);
    f
}

/// Whether `tag` is the host's tag of this challenge (compared in constant time).
pub fn challenge_is_genuine(
    key: &[u8],
    host: &str,
    session: &str,
    rn: &Nonce,
    hn: &Nonce,
    tag: &[u8; TAG],
) -> bool {
    challenge_mac(key, host, session, rn, hn)
        .verify_slice(tag)
        .is_ok()
}

/// The daemon's stateless challenges: its nonce for a session is a keyed function of the
/// session, the relay's nonce and the epoch, so an `Open` costs two HMACs and no memory.
pub struct Cookies {
    secret: [u8; 32],
    since: std::time::Instant,
}

impl Cookies {
    /// Cookies made with `secret` (random, the daemon's own, never sent).
    pub fn new(secret: [u8; 32]) -> Self {
        Self {
            secret,
            since: std::time::Instant::now(),
        }
    }

    fn epoch(&self) -> u64 {
        self.since.elapsed().as_secs() / EPOCH.as_secs()
    }

    fn mac(&self, session: &str, rn: &Nonce, epoch: u64) -> Hmac<Sha256> {
        let mut m = hmac(&self.secret);
        feed(
            &mut m,
            &[
                b"cosync-host-v2 cookie",
                session.as_bytes(),
                rn,
                &epoch.to_le_bytes(),
            ],
        );
        m
    }

    /// The host's nonce for this session and relay nonce, now.
    pub fn nonce(&self, session: &str, rn: &Nonce) -> Nonce {
        self.mac(session, rn, self.epoch())
            .finalize()
            .into_bytes()
            .into()
    }

    /// Whether `hn` is a nonce this daemon gave out for them in this epoch or the last.
    pub fn valid(&self, session: &str, rn: &Nonce, hn: &Nonce) -> bool {
        let now = self.epoch();
        [Some(now), now.checked_sub(1)]
            .into_iter()
            .flatten()
            .any(|e| self.mac(session, rn, e).verify_slice(hn).is_ok())
    }
}

/// The two keys of a session: relay → host (`down`) and host → relay (`up`).
pub struct SessionKeys {
    pub down: [u8; 32],
    pub up: [u8; 32],
}

/// HKDF-SHA256: the host key as input, both nonces as salt, the host and session as info.
pub fn derive(key: &[u8], host: &str, session: &str, rn: &Nonce, hn: &Nonce) -> SessionKeys {
    let mut salt = [0u8; 2 * NONCE];
    salt[..NONCE].copy_from_slice(rn);
    salt[NONCE..].copy_from_slice(hn);
    let mut info = b"cosync-host-v2 keys".to_vec();
    for p in [host.as_bytes(), session.as_bytes()] {
        info.extend_from_slice(&(p.len() as u64).to_le_bytes());
        info.extend_from_slice(p);
    }
    let mut okm = [0u8; 64];
    // 64 bytes is far below HKDF-SHA256's limit of 255 × 32: this cannot fail.
    Hkdf::<Sha256>::new(Some(&salt), key)
        .expand(&info, &mut okm)
        .expect("64 bytes of HKDF output");
    let mut keys = SessionKeys {
        down: [0; 32],
        up: [0; 32],
    };
    keys.down.copy_from_slice(&okm[..32]);
    keys.up.copy_from_slice(&okm[32..]);
    keys
}

fn aead_nonce(seq: u64) -> chacha20poly1305::Nonce {
    let mut n = [0u8; 12];
    n[..8].copy_from_slice(&seq.to_le_bytes());
    n.into()
}

/// The sending half of one direction: seals each message under the next sequence number.
pub struct Sealer {
    cipher: ChaCha20Poly1305,
    next: u64,
}

impl Sealer {
    pub fn new(key: &[u8; 32]) -> Self {
        Self {
            cipher: ChaCha20Poly1305::new(key.into()),
            next: 0,
        }
    }

    fn seal_with(&mut self, mut header: Vec<u8>, plain: &[u8]) -> Vec<u8> {
        let seq = self.next;
        self.next += 1;
        header.extend_from_slice(&seq.to_le_bytes());
        // Encryption fails only for messages beyond 2^38 bytes: never here.
        let body = self
            .cipher
            .encrypt(
                &aead_nonce(seq),
                Payload {
                    msg: plain,
                    aad: &header,
                },
            )
            .expect("ChaCha20-Poly1305 seals any message below 256 GiB");
        header.extend_from_slice(&body);
        header
    }

    /// The next sealed message.
    pub fn seal(&mut self, plain: &[u8]) -> Vec<u8> {
        self.seal_with(vec![SEALED], plain)
    }

    /// The relay's first message, with the nonces it answers.
    pub fn seal_auth(&mut self, rn: &Nonce, hn: &Nonce, plain: &[u8]) -> Vec<u8> {
        let mut header = vec![AUTH];
        header.extend_from_slice(rn);
        header.extend_from_slice(hn);
        self.seal_with(header, plain)
    }
}

/// What the receiving half made of a sealed message.
#[derive(Debug, PartialEq)]
pub enum Opened {
    /// The next message, authentic.
    Message(Vec<u8>),
    /// A replay (an old number) or a message that does not open under the key: ignored.
    Rejected,
    /// An authentic message with a later number: one in between was lost.
    Lost { expected: u64, got: u64 },
}

/// The receiving half of one direction: accepts exactly the next sequence number.
pub struct Opener {
    cipher: ChaCha20Poly1305,
    next: u64,
    /// Messages ignored so far (replays, injections, garbage).
    pub rejected: u64,
}

impl Opener {
    pub fn new(key: &[u8; 32]) -> Self {
        Self {
            cipher: ChaCha20Poly1305::new(key.into()),
            next: 0,
            rejected: 0,
        }
    }

    pub fn open(&mut self, s: &Sealed) -> Opened {
        if s.seq < self.next {
            self.rejected += 1;
            return Opened::Rejected;
        }
        let plain = self.cipher.decrypt(
            &aead_nonce(s.seq),
            Payload {
                msg: s.body,
                aad: s.header,
            },
        );
        match plain {
            Err(_) => {
                self.rejected += 1;
                Opened::Rejected
            }
            Ok(_) if s.seq > self.next => Opened::Lost {
                expected: self.next,
                got: s.seq,
            },
            Ok(p) => {
                self.next += 1;
                Opened::Message(p)
            }
        }
    }

    /// Counts a frame that is not even a sealed one.
    pub fn reject(&mut self) {
        self.rejected += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn pair() -> (Sealer, Opener) {
        let keys = derive(&[7; 32], "b", "s1", &[1; NONCE], &[2; NONCE]);
        (Sealer::new(&keys.down), Opener::new(&keys.down))
    }

    fn open_bytes(o: &mut Opener, b: &[u8]) -> Opened {
        match parse(b) {
            Some(Frame::Sealed(s)) | Some(Frame::Auth { sealed: s, .. }) => o.open(&s),
            _ => {
                o.reject();
                Opened::Rejected
            }
        }
    }

    #[test]
    fn messages_open_in_order_and_replays_injections_and_gaps_do_not() {
        let (mut s, mut o) = pair();
        let first = s.seal_auth(&[1; NONCE], &[2; NONCE], b"assignment");
        let m1 = s.seal(b"one");
        let m2 = s.seal(b"two");
        let m3 = s.seal(b"three");
        assert_eq!(
            open_bytes(&mut o, &first),
            Opened::Message(b"assignment".to_vec())
        );
        assert_eq!(open_bytes(&mut o, &m1), Opened::Message(b"one".to_vec()));
        // A replay of an earlier message, of the first one, and garbage: ignored, counted.
        assert_eq!(open_bytes(&mut o, &m1), Opened::Rejected);
        assert_eq!(open_bytes(&mut o, &first), Opened::Rejected);
        assert_eq!(open_bytes(&mut o, b"\"Stop\""), Opened::Rejected);
        // A bit flipped anywhere (header or body): it does not open.
        for i in 0..m2.len() {
            let mut bad = m2.clone();
            bad[i] ^= 1;
            assert_eq!(open_bytes(&mut o, &bad), Opened::Rejected, "byte {i}");
        }
        // Reordered: a later authentic message means one was lost.
        assert_eq!(
            open_bytes(&mut o, &m3),
            Opened::Lost {
                expected: 2,
                got: 3
            }
        );
        assert_eq!(open_bytes(&mut o, &m2), Opened::Message(b"two".to_vec()));
        assert_eq!(open_bytes(&mut o, &m3), Opened::Message(b"three".to_vec()));
        assert_eq!(o.rejected, 3 + m2.len() as u64);
    }

    #[test]
    fn the_ciphertext_hides_the_message() {
        let (mut s, _) = pair();
        let m = s.seal(b"\"Command\":{\"samples\":[1,2,3]}");
        assert!(!m.windows(7).any(|w| w == b"Command" || w == b"samples"));
    }

    #[test]
    fn keys_depend_on_the_host_key_both_nonces_the_host_and_the_session() {
        let k = |key: u8, host: &str, session: &str, rn: u8, hn: u8| {
            derive(&[key; 32], host, session, &[rn; NONCE], &[hn; NONCE]).down
        };
        let base = k(7, "b", "s", 1, 2);
        for other in [
            k(8, "b", "s", 1, 2),
            k(7, "c", "s", 1, 2),
            k(7, "b", "t", 1, 2),
            k(7, "b", "s", 3, 2),
            k(7, "b", "s", 1, 3),
        ] {
            assert_ne!(base, other);
        }
        let both = derive(&[7; 32], "b", "s", &[1; NONCE], &[2; NONCE]);
        assert_ne!(both.down, both.up);
    }

    #[test]
    fn challenges_verify_only_under_the_host_key_and_cookies_only_for_their_session() {
        let (rn, hn) = ([1; NONCE], [2; NONCE]);
        let f = challenge_frame(&[7; 32], "b", "s", &rn, &hn);
        let Some(Frame::Challenge { relay, host, tag }) = parse(&f) else {
            panic!("not a challenge");
        };
        assert_eq!((relay, host), (rn, hn));
        assert!(challenge_is_genuine(&[7; 32], "b", "s", &rn, &hn, &tag));
        assert!(!challenge_is_genuine(&[8; 32], "b", "s", &rn, &hn, &tag));
        assert!(!challenge_is_genuine(&[7; 32], "b", "t", &rn, &hn, &tag));
        let c = Cookies::new([5; 32]);
        let n = c.nonce("s", &rn);
        assert!(c.valid("s", &rn, &n));
        assert!(!c.valid("t", &rn, &n));
        assert!(!c.valid("s", &[3; NONCE], &n));
        assert!(!Cookies::new([6; 32]).valid("s", &rn, &n));
    }

    proptest! {
        /// Any bytes: a frame or `None`, and opening it is a rejection, never a panic.
        #[test]
        fn any_bytes_parse_and_open_without_panicking(b in proptest::collection::vec(any::<u8>(), 0..300)) {
            let (_, mut o) = pair();
            let _ = parse(&b);
            prop_assert_eq!(open_bytes(&mut o, &b), Opened::Rejected);
            let _ = crate::remote::decode::<crate::remote::Down>(&b);
            let _ = crate::remote::decode::<crate::remote::Up>(&b);
            let _ = crate::remote::decode::<crate::remote::Assignment>(&b);
        }

        /// A sealed frame with any prefix of bytes of a real one: no panic either.
        #[test]
        fn truncated_frames_are_refused(cut in 0usize..80, flip in any::<u8>()) {
            let (mut s, mut o) = pair();
            let mut f = s.seal_auth(&[1; NONCE], &[2; NONCE], b"x");
            f.truncate(cut.min(f.len()));
            if let Some(last) = f.last_mut() { *last ^= flip | 1; }
            prop_assert_eq!(open_bytes(&mut o, &f), Opened::Rejected);
        }
    }
}
