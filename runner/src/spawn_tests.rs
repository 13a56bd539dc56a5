//! Unit tests of the pure pieces of `spawn` (issue #18): how an exit status is put in words.

use std::os::unix::process::ExitStatusExt;
use std::process::ExitStatus;

use super::{describe_status, panic_quote};

#[test]
fn exit_codes_and_signals_in_words() {
    // A wait status: exit code in bits 8..16, terminating signal in the low 7 bits.
    assert_eq!(
        describe_status(ExitStatus::from_raw(0)),
        "exited with code 0"
    );
    assert_eq!(
        describe_status(ExitStatus::from_raw(3 << 8)),
        "exited with code 3"
    );
    assert_eq!(
        describe_status(ExitStatus::from_raw(101 << 8)),
        "exited with code 101"
    );
    for (sig, name) in [
        (9, "SIGKILL"),
        (11, "SIGSEGV"),
        (6, "SIGABRT"),
        (15, "SIGTERM"),
        (2, "SIGINT"),
        (13, "SIGPIPE"),
    ] {
        assert_eq!(
            describe_status(ExitStatus::from_raw(sig)),
            format!("was killed by {name}")
        );
    }
    // A signal without a name here is given by number.
    assert_eq!(
        describe_status(ExitStatus::from_raw(34)),
        "was killed by signal 34"
    );
}

#[test]
fn a_real_child_killed_by_sigkill_is_described_so() {
    let mut child = std::process::Command::new("sleep")
        .arg("30")
        .spawn()
        .expect("start sleep");
    child.kill().expect("kill the child");
    let status = child.wait().expect("reap the child");
    assert_eq!(describe_status(status), "was killed by SIGKILL");
}

#[test]
fn a_panic_is_quoted_without_the_backtrace() {
    let stderr = "warning: something earlier\n\
thread 'main' panicked at shared/runtime/src/agent.rs:12:5:\n\
index out of bounds: the len is 2\n\
but the index is 7\n\
stack backtrace:\n   0: rust_begin_unwind\n   1: core::panicking::panic_fmt\n\
note: Some details are omitted, run with `RUST_BACKTRACE=full` for a verbose backtrace.\n";
    assert_eq!(
        panic_quote(stderr).as_deref(),
        Some(
            "thread 'main' panicked at shared/runtime/src/agent.rs:12:5:\nindex out of bounds: the len is 2\nbut the index is 7"
        )
    );
    let hint = "thread 'main' panicked at src/main.rs:2:5:\nboom\nnote: run with `RUST_BACKTRACE=1` environment variable to display a backtrace\n";
    assert_eq!(
        panic_quote(hint).as_deref(),
        Some("thread 'main' panicked at src/main.rs:2:5:\nboom")
    );
    // The message on the same line (Rust before 1.73).
    let old = "thread 'main' panicked at 'boom', src/main.rs:2:5\nnote: run with\n";
    assert_eq!(
        panic_quote(old).as_deref(),
        Some("thread 'main' panicked at 'boom', src/main.rs:2:5")
    );
    assert_eq!(panic_quote("node1: error: the coordinator is gone\n"), None);
}
