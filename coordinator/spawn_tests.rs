//! Unit tests of the pure pieces of `spawn` (issue #18): how an exit status is put in words.

use std::os::unix::process::ExitStatusExt;
use std::process::ExitStatus;

use super::describe_status;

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
