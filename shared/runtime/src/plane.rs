//! The two planes of a multi-process run as traits, so that the stage loops (the participant's
//! in [`crate::agent`], the coordinator's drive) are written once, generic over them with
//! static dispatch, and a second transport is a new module implementing them, not a fork.
//!
//! - The **control plane** carries the clock's commands ([`cosync_core::clock`]): the
//!   coordinator ([`ControlHost`]) issues a command to a wake group and waits until the woken
//!   participants report it done; a participant ([`ControlPlane`]) sleeps until its next
//!   command, checks it, and reports. Today: the futex barrier ([`crate::barrier`]).
//! - The **data plane** carries tagged samples: every participant publishes its outputs
//!   ([`Publish`]) and receives its inputs ([`Take`]) from ports a [`DataPlane`] node opens,
//!   and publishes its records on a separate pair of ports the coordinator reads. Two
//!   implementations on iceoryx2 ([`crate::transport`]): publish–subscribe and the blackboard
//!   ([`DataPlaneKind`] names them; a run uses one).
//!
//! Every type the traits use is defined here, so an implementation depends on this module and
//! never the other way round.
//!
//! [`Take::take`] has one meaning on every transport: block until the sample with the expected
//! tag arrives or the wait passes, never busy-spinning. On shared memory the barrier's
//! release/acquire order makes the sample present before the reader is woken, so the first try
//! succeeds and a miss is a protocol fault; a network transport relies on the wait.

use std::time::{Duration, Instant};

use cosync_core::clock::{Command, Wake};

/// A participant's end of the control plane.
pub trait ControlPlane {
    /// Sleeps until command `seq` has been issued to wake group `group` and returns it as
    /// issued (the caller checks it), calling `alive` whenever `slice` passed without news.
    fn wait_for<E>(
        &self,
        group: usize,
        seq: u64,
        slice: Duration,
        alive: impl FnMut() -> Result<(), E>,
    ) -> Result<Command, WaitEnd<E>>;

    /// Reports command `seq` complete.
    fn done(&self, seq: u64);

    /// The first phase of setup is over for this participant (its output's board exists):
    /// returns once every participant's is (or `patience` passed), when the control plane has
    /// a rendezvous for it, so that opening the boards it reads never waits for one. Without a
    /// rendezvous (the default) at once: readers then retry until their source's board exists.
    fn boards_created<E>(
        &self,
        _slice: Duration,
        _patience: Duration,
        _alive: impl FnMut() -> Result<(), E>,
    ) -> Result<(), WaitEnd<E>> {
        Ok(())
    }

    /// Reports a failure: the coordinator wakes at once.
    fn fail(&self);

    /// Adaptive runs: this participant's part of the error norm of the attempt whose last
    /// round it is about to report done (the report travels with the done).
    fn report(&self, part: f64);

    /// Runs stepped attempt by attempt: this participant's next event time and its
    /// state-event estimate over the attempt (none for most), reported with [`Self::report`].
    fn report_event(&self, next: Option<f64>, crossing: Option<f64>);

    /// Runs stepped attempt by attempt: whether this participant's element asked for event
    /// mode at the end of the step the last decide accepted (a step event), reported with
    /// that decide's done.
    fn report_step_event(&self, step_event: bool);

    /// Adaptive runs: the coordinator's decision, after a decide command woke this
    /// participant.
    fn decision(&self) -> cosync_core::step_control::Decision;
}

/// The coordinator's end of the control plane.
pub trait ControlHost {
    /// Issues `cmd` to the participants `wake` names, `count` of which must complete it.
    fn send(&mut self, cmd: Command, wake: Wake, count: u32);

    /// Asks for the two-phase setup of `count` participants ([`ControlPlane::boards_created`]):
    /// called before the start lines. A control plane without the rendezvous ignores it.
    fn expect_boards(&mut self, _count: u32) {}

    /// Waits until the current command is complete, a participant fails, `poll` returns
    /// false (called at least every `slice`), or `deadline` passes.
    fn wait_round(
        &self,
        deadline: Instant,
        slice: Duration,
        poll: impl FnMut() -> bool,
    ) -> RoundWait;

    /// Participants that have not completed command `seq`.
    fn lagging(&self, seq: u64) -> Vec<usize>;

    /// Adaptive runs: the decision every participant reads after the next decide command
    /// (set before that command is sent).
    fn decide(&mut self, decision: &cosync_core::step_control::Decision);

    /// Adaptive runs: every participant's last error report, by index (read after the round
    /// that carried them is complete).
    fn reports(&self, out: &mut [f64]);

    /// Every participant's next event time and state-event estimate reported with its last
    /// error report, by index.
    fn next_events(&self, next: &mut [Option<f64>], crossing: &mut [Option<f64>]);

    /// Every participant's step-event flag reported with the last decide, by index (read
    /// after everyone completed it).
    fn step_events(&self, out: &mut [bool]);

    /// Tells every participant to leave at its next wake.
    fn stop_all(&self);
}

/// Why a barrier wait ended without the expected command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WaitEnd<E> {
    /// The coordinator asked everyone to stop.
    Stopped,
    /// The caller's liveness check failed (e.g. the coordinator is gone).
    Abandoned(E),
}

/// Outcome of waiting for a round to complete.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoundWait {
    Done,
    /// A participant reported failure (its index).
    Failed(usize),
    /// The poll callback asked to stop waiting.
    Interrupted,
    /// The deadline passed with this many participants still working.
    TimedOut(u32),
}

/// Sizes of one output service, computed by the coordinator from the topology.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ServiceSpec {
    pub name: String,
    /// Values per sample.
    pub len: usize,
    pub max_publishers: usize,
    pub max_subscribers: usize,
    /// Samples a subscriber may hold unread.
    pub buffer: usize,
}

/// Which data plane carries a run's outputs between the participants of one machine. Both
/// give the same bytes; they differ in cost (BENCHMARKS.md §9). Records, `check-agent` and the
/// participants of other hosts always use publish–subscribe.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum DataPlaneKind {
    /// One blackboard per participant: two entries per output, written alternately, read in
    /// place. No queue, no allocation per sample.
    #[default]
    Blackboard,
    /// One publish–subscribe service per output: a queue per reader.
    PubSub,
}

impl DataPlaneKind {
    /// Every kind, in the order `--data-plane` lists them.
    pub const ALL: [Self; 2] = [Self::PubSub, Self::Blackboard];

    /// The name on the command line, in the start line and in summary.json.
    pub fn name(self) -> &'static str {
        match self {
            Self::Blackboard => "blackboard",
            Self::PubSub => "pubsub",
        }
    }

    /// The kind called `name`, if there is one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl std::fmt::Display for DataPlaneKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The tag every sample carries.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tag {
    /// The run's id: a sample of another run is refused.
    pub run: u64,
    /// Step k (0-based).
    pub step: u64,
    /// Stage (1-based).
    pub stage: u32,
    /// Index of the publishing participant.
    pub source: u32,
}

/// A failure of the data plane: the transport's own (boxed, typed: downcast to match it), or
/// a sample that is not the one the clock says is due.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error(transparent)]
    Transport(Box<dyn std::error::Error + Send + Sync>),
    #[error("no sample from {source_name} for step {step}, stage {stage}")]
    Missing {
        source_name: String,
        step: u64,
        stage: u32,
    },
    #[error(
        "stale or foreign sample from {source_name}: expected run {run:016x} step {step} stage {stage}, got run {got_run:016x} step {got_step} stage {got_stage}"
    )]
    WrongTag {
        source_name: String,
        run: u64,
        step: u64,
        stage: u32,
        got_run: u64,
        got_step: u64,
        got_stage: u32,
    },
    /// A sample of the expected step and stage out of its publisher's order (a repeated or
    /// skipped publication), found by a plane that numbers publications.
    #[error(
        "sample from {source_name} out of order: expected its publication {expected} (step {step}, stage {stage}), found publication {got}"
    )]
    OutOfOrder {
        source_name: String,
        step: u64,
        stage: u32,
        expected: u64,
        got: u64,
    },
    #[error("sample from {source_name} has {got} values, expected {expected}")]
    WrongLength {
        source_name: String,
        got: usize,
        expected: usize,
    },
}

/// One process's node on the data plane: opens its ports. Outputs and records have ports of
/// their own types, so a plane can carry outputs one way and records another.
pub trait DataPlane {
    type Publisher: Publish;
    type Subscriber: Take;
    type RecordPublisher: Publish;
    type RecordSubscriber: Take;

    /// A publisher on `spec` that tags its samples with this run and `source`.
    fn publisher(&self, spec: &ServiceSpec, source: u32) -> Result<Self::Publisher, DataError>;

    /// A subscriber on `spec`, whose publisher is called `source_name` in messages.
    fn subscriber(
        &self,
        spec: &ServiceSpec,
        source_name: &str,
    ) -> Result<Self::Subscriber, DataError>;

    /// A participant's publisher of its records on `spec`, tagged with `source`.
    fn record_publisher(
        &self,
        spec: &ServiceSpec,
        source: u32,
    ) -> Result<Self::RecordPublisher, DataError>;

    /// The coordinator's subscriber to every participant's records on `spec`.
    fn record_subscriber(&self, spec: &ServiceSpec) -> Result<Self::RecordSubscriber, DataError>;
}

/// A port that publishes tagged `[f64]` samples.
pub trait Publish {
    /// Publishes `values` tagged (step, stage).
    fn publish(&self, step: u64, stage: u32, values: &[f64]) -> Result<(), DataError>;
}

/// A port that receives one source's tagged samples, in order.
pub trait Take {
    /// Values per sample.
    fn len(&self) -> usize;

    /// Whether samples carry no values.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The publisher's name, for messages.
    fn source_name(&self) -> &str;

    /// Blocks until the next sample arrives and copies it into `out` if it is tagged with this
    /// run and exactly (step, stage); [`DataError::Missing`] when none arrived within `within`
    /// of the call, [`DataError::WrongTag`] at once for a sample with another tag (samples of
    /// one source arrive in order: the expected one cannot follow it).
    fn take(
        &self,
        step: u64,
        stage: u32,
        out: &mut [f64],
        within: Duration,
    ) -> Result<(), DataError>;

    /// Blocks until the next sample arrives (any tag, for the coordinator's record drain) or
    /// `within` passes (`None`).
    fn take_any(&self, out: &mut Vec<f64>, within: Duration) -> Result<Option<Tag>, DataError>;
}

/// How a [`Take`] implementation waits after a miss: sleeps that start short (a sample in
/// flight arrives within microseconds) and double up to a millisecond, until `deadline`.
/// `attempt` returns `Some` when it got what it waited for.
pub fn wait_until<T, E>(
    deadline: Instant,
    mut attempt: impl FnMut() -> Result<Option<T>, E>,
) -> Result<Option<T>, E> {
    let mut pause = Duration::from_micros(20);
    loop {
        if let Some(v) = attempt()? {
            return Ok(Some(v));
        }
        let now = Instant::now();
        if now >= deadline {
            return Ok(None);
        }
        std::thread::sleep(pause.min(deadline - now));
        pause = (pause * 2).min(Duration::from_millis(1));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wait_until_returns_what_arrives_and_gives_up_at_the_deadline() {
        let mut tries = 0;
        let got: Result<Option<u32>, ()> =
            wait_until(Instant::now() + Duration::from_secs(60), || {
                tries += 1;
                Ok((tries == 3).then_some(7))
            });
        assert_eq!(got, Ok(Some(7)));
        assert_eq!(tries, 3);
        let start = Instant::now();
        let none: Result<Option<u32>, ()> =
            wait_until(start + Duration::from_millis(20), || Ok(None));
        assert_eq!(none, Ok(None));
        assert!(start.elapsed() >= Duration::from_millis(20));
        let err: Result<Option<u32>, &str> = wait_until(start, || Err("broken"));
        assert_eq!(err, Err("broken"));
    }
}
