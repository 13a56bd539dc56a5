//! Unit tests of the pure pieces of `drive` (issue #18): where-in-the-run descriptions, the
//! agent executable of each participant kind, and the /proc readers behind the stall and
//! resource reports.

use std::time::{Duration, Instant};

use super::{At, proc_cpu_s, proc_status_kb, process_state};

#[test]
fn places_in_a_run_are_described_and_classified() {
    assert_eq!(At::Start.describe(), "start (handshake)");
    assert_eq!(At::Setup.describe(), "setup (connecting services)");
    assert_eq!(At::Prime.describe(), "step 0 (priming outputs)");
    let round = At::Round {
        step: 12,
        stage: 3,
        round: 2,
        t: 0.12,
    };
    assert_eq!(round.describe(), "step 12, stage 3, round 2 (t = 0.12)");
    assert!(At::Start.during_setup() && At::Setup.during_setup() && At::Prime.during_setup());
    assert!(!round.during_setup());
}

/// Polls `f` until it returns `want` (at most 10 s: the state change is the kernel's, not a
/// race of the test).
fn eventually(pid: u32, want: Option<&str>) {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let got = process_state(pid);
        if got == want {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "process {pid}: state {got:?}, expected {want:?}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn process_state_reads_stopped_exited_and_gone() {
    // This test's own process runs.
    assert_eq!(process_state(std::process::id()), None);
    let mut child = std::process::Command::new("sleep")
        .arg("30")
        .spawn()
        .expect("start sleep");
    let pid = child.id();
    let raw = rustix::process::Pid::from_raw(pid as i32).unwrap();
    rustix::process::kill_process(raw, rustix::process::Signal::STOP).unwrap();
    eventually(pid, Some("stopped"));
    child.kill().unwrap();
    // Killed but not yet reaped: a zombie.
    eventually(pid, Some("exited"));
    child.wait().unwrap();
    eventually(pid, Some("gone"));
}

#[test]
fn proc_readers_see_this_process() {
    let me = std::process::id();
    assert!(proc_status_kb(me, "VmRSS") > 0, "VmRSS of this process");
    assert_eq!(proc_status_kb(me, "NoSuchField"), 0);
    // Burn a little CPU so that the count is certainly above zero.
    let mut x = 0u64;
    for i in 0..2_000_000u64 {
        x = x.wrapping_mul(31).wrapping_add(i);
    }
    assert!(x != 1);
    assert!(proc_cpu_s(me) > 0.0);
    assert_eq!(proc_cpu_s(u32::MAX), 0.0);
}
