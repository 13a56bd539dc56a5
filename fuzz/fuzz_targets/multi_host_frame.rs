//! Any bytes a peer of a host daemon can put on a session's key, through the frame decoder
//! and the opener the daemon and the relays run on every message (multihost/src/seal.rs): no
//! panic, and nothing that was not sealed with the session's key opens.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../multihost/src/seal.rs"]
#[allow(dead_code)]
mod seal;

fuzz_target!(|data: &[u8]| {
    let keys = seal::derive(&[7; 32], "b", "0123456789abcdef0123456789abcdef", &[1; 32], &[2; 32]);
    let mut opener = seal::Opener::new(&keys.down);
    let cookies = seal::Cookies::new([3; 32]);
    match seal::parse(data) {
        Some(seal::Frame::Sealed(s)) | Some(seal::Frame::Auth { sealed: s, .. }) => {
            assert!(!matches!(opener.open(&s), seal::Opened::Message(_)));
        }
        Some(seal::Frame::Challenge { relay, host, tag }) => {
            assert!(!seal::challenge_is_genuine(&[7; 32], "b", "s", &relay, &host, &tag));
            let _ = cookies.valid("s", &relay, &host);
        }
        Some(seal::Frame::Open { relay }) => {
            let _ = cookies.nonce("s", &relay);
        }
        None => {}
    }
});
