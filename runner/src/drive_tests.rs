//! Unit tests of the pure pieces of `drive` (no processes needed): where-in-the-run descriptions, the
//! agent executable of each participant kind, and the /proc readers behind the stall and
//! resource reports.

use std::time::{Duration, Instant};

use super::{At, Describe, process_state};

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

/// The hellos the built-in elements of `network` send (as `agent::serve` builds them).
fn builtin_hellos(network: &cosync_core::network::Network) -> Vec<cosync_runtime::protocol::Hello> {
    network
        .participants
        .iter()
        .map(|p| {
            let e = p.element.build().expect("a built-in element");
            cosync_runtime::protocol::Hello {
                protocol: cosync_runtime::protocol::PROTOCOL_VERSION,
                secret: String::new(),
                name: p.name.clone(),
                states: e.state_names(),
                outputs: e.output_names(),
                signals: e.signal_names(),
                feedthrough: e.feedthrough(),
                x0: p.x0.clone(),
                sigma: e.sigma(),
                data_planes: vec![cosync_runtime::plane::DataPlaneKind::Blackboard],
                events: false,
            }
        })
        .collect()
}

fn default_network() -> cosync_core::network::Network {
    let topology = crate::load::load(None).expect("the embedded default topology");
    cosync_core::network::Network::build(&topology)
}

/// Start phase, pure part: every service is sized from the wiring, every input names its
/// source's output service, every participant gets its own plan and its record length.
#[test]
fn start_lines_size_every_service_from_the_wiring() {
    let network = default_network();
    let hellos = builtin_hellos(&network);
    let sched = super::precheck(&network).unwrap();
    let layout = super::layout(&network, &hellos);
    let starts = cosync_runtime::protocol::start_lines(
        &network,
        &hellos,
        &sched,
        Default::default(),
        cosync_runtime::plane::DataPlaneKind::PubSub,
    );
    let n = network.participants.len();
    assert_eq!(starts.lines.len(), n);
    assert_eq!(starts.records.name, "records");
    assert_eq!(starts.records.max_publishers, n);
    assert_eq!(starts.records.buffer, 2 * n + 2);
    for (i, (p, start)) in network.participants.iter().zip(&starts.lines).enumerate() {
        let readers = network
            .participants
            .iter()
            .flat_map(|q| q.inputs.iter())
            .filter(|&&s| s == i)
            .count();
        assert_eq!(start.output.name, format!("out/{}", p.name));
        assert_eq!(start.output.max_subscribers, readers.max(1), "{}", p.name);
        assert_eq!(start.output.len, hellos[i].outputs.len());
        assert_eq!(start.plan, sched.plans[i]);
        assert_eq!(start.rounds as usize, sched.rounds);
        assert_eq!(start.records.len, layout.shapes[i].record_len());
        let sources: Vec<&str> = start.inputs.iter().map(|w| w.source.as_str()).collect();
        let expected: Vec<&str> = p
            .inputs
            .iter()
            .map(|&s| network.participants[s].name.as_str())
            .collect();
        assert_eq!(sources, expected);
        for w in &start.inputs {
            assert_eq!(w.service.name, format!("out/{}", w.source));
        }
    }
}

#[test]
fn the_layout_follows_the_hellos() {
    let network = default_network();
    let mut hellos = builtin_hellos(&network);
    hellos[0].signals.push("extra".into());
    let layout = super::layout(&network, &hellos);
    assert_eq!(layout.shapes.len(), network.participants.len());
    assert_eq!(
        layout.shapes[0].signals.last().map(String::as_str),
        Some("extra")
    );
    assert_eq!(
        layout.width,
        hellos
            .iter()
            .map(|h| h.states.len() + h.outputs.len() + h.signals.len())
            .sum::<usize>()
    );
}

/// Exit phase: how the participants left, from the barrier's answer, and what is logged.
#[test]
fn exit_outcomes_map_from_the_wait_and_warn_only_when_something_went_wrong() {
    use super::Exited;
    use cosync_runtime::plane::RoundWait;
    let network = default_network();
    assert_eq!(Exited::from(RoundWait::Done), Exited::Acknowledged);
    assert_eq!(Exited::from(RoundWait::Failed(3)), Exited::Failed(3));
    assert_eq!(Exited::from(RoundWait::TimedOut(2)), Exited::TimedOut(2));
    assert_eq!(Exited::from(RoundWait::Interrupted), Exited::Unacknowledged);
    assert_eq!(Exited::Acknowledged.warning(&network), None);
    assert_eq!(Exited::Stopped.warning(&network), None);
    assert_eq!(
        Exited::TimedOut(2).warning(&network).as_deref(),
        Some("2 participant(s) did not acknowledge exit; killing them")
    );
    assert!(Exited::Unacknowledged.warning(&network).is_some());
    assert_eq!(
        Exited::Failed(0).warning(&network).as_deref(),
        Some("node1 reported a failure while leaving; see its log")
    );
}
