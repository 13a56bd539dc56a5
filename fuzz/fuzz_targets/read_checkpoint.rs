//! Fuzzes `cosync_core::checkpoint::Checkpoint::decode`: it must never panic or allocate
//! beyond its limit, whatever the bytes. The input is framed as a checkpoint with a valid
//! header and checksum, so that libFuzzer reaches the payload decoder rather than stopping at
//! the checksum; a payload that decodes must encode back to the same bytes.
//!
//! Run with `cargo +nightly fuzz run read_checkpoint` in `fuzz/` (docs/failures.md); with
//! `-- -rss_limit_mb=512` an allocation sized from a lying length prefix fails the run.

#![no_main]

use cosync_core::checkpoint::{Checkpoint, MAGIC, VERSION, fnv1a};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|payload: &[u8]| {
    let mut bytes = MAGIC.to_vec();
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(payload);
    let sum = fnv1a(&bytes);
    bytes.extend_from_slice(&sum.to_le_bytes());
    if let Ok(c) = Checkpoint::decode(&bytes) {
        assert_eq!(c.encode(), bytes);
    }
    // Unframed, the same bytes are refused or read the same way, never a panic.
    let _ = Checkpoint::decode(payload);
});
