//! The example agents refuse what is not a configuration line, with exit code 2 and the
//! reason (the SDK's convention, docs/protocol.md). Being an integration test of this package,
//! it also makes `cargo test --workspace` build the three executables, which the root
//! package's tests (tests/agents.rs) then run against the coordinator.

use std::io::Write;
use std::process::{Command, Stdio};

fn refuses_garbage(exe: &str) {
    let mut child = Command::new(exe)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("starting {exe}: {e}"));
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(b"not a configuration\n")
        .expect("writing stdin");
    let out = child.wait_with_output().expect("waiting");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{exe}: {stderr}");
    assert!(
        stderr.contains("error: handshake: configuration is not valid"),
        "{exe}: {stderr}"
    );
    assert!(out.stdout.is_empty(), "{exe} answered garbage with a hello");
}

#[test]
fn every_example_agent_refuses_a_line_that_is_not_a_configuration() {
    refuses_garbage(env!("CARGO_BIN_EXE_custom-plant"));
    refuses_garbage(env!("CARGO_BIN_EXE_vdp-plant"));
    refuses_garbage(env!("CARGO_BIN_EXE_lag-edge"));
    refuses_garbage(env!("CARGO_BIN_EXE_lure-q2-plant"));
}
