//! The two planes of a multi-process run as traits, so that the stage loops (the participant's
//! in [`crate::agent`], the coordinator's drive) are written once, generic over them with
//! static dispatch, and a second transport is a new module implementing them, not a fork.
//!
//! - The **control plane** carries the clock's commands ([`cosync_core::clock`]): the
//!   coordinator ([`ControlHost`]) issues a command to a wake group and waits until the woken
//!   participants report it done; a participant ([`ControlPlane`]) sleeps until its next
//!   command, checks it, and reports. Today: the futex barrier ([`crate::barrier`]).
//! - The **data plane** carries tagged samples: every participant publishes its outputs
//!   ([`Publish`]) and receives its inputs ([`Take`]) from ports a [`DataPlane`] node opens.
//!   Today: iceoryx2 publish–subscribe ([`crate::transport`]).
//!
//! [`Take::take`] has one meaning on every transport: block until the sample with the expected
//! tag arrives or the wait passes, never busy-spinning. On shared memory the barrier's
//! release/acquire order makes the sample present before the reader is woken, so the first try
//! succeeds and a miss is a protocol fault; a network transport relies on the wait.

use std::time::{Duration, Instant};

use cosync_core::clock::{Command, Wake};

use crate::barrier::{RoundWait, WaitEnd};
use crate::transport::ServiceSpec;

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

    /// Reports a failure: the coordinator wakes at once.
    fn fail(&self);

    /// Adaptive runs: this participant's part of the error norm of the attempt whose last
    /// round it is about to report done (the report travels with the done).
    fn report(&self, part: f64);

    /// Adaptive runs: the coordinator's decision, after a decide command woke this
    /// participant.
    fn decision(&self) -> cosync_core::step_control::Decision;
}

/// The coordinator's end of the control plane.
pub trait ControlHost {
    /// Issues `cmd` to the participants `wake` names, `count` of which must complete it.
    fn send(&mut self, cmd: Command, wake: Wake, count: u32);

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

    /// Tells every participant to leave at its next wake.
    fn stop_all(&self);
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
    #[error("sample from {source_name} has {got} values, expected {expected}")]
    WrongLength {
        source_name: String,
        got: usize,
        expected: usize,
    },
}

/// One process's node on the data plane: opens its ports.
pub trait DataPlane {
    type Publisher: Publish;
    type Subscriber: Take;

    /// A publisher on `spec` that tags its samples with this run and `source`.
    fn publisher(&self, spec: &ServiceSpec, source: u32) -> Result<Self::Publisher, DataError>;

    /// A subscriber on `spec`, whose publisher is called `source_name` in messages.
    fn subscriber(
        &self,
        spec: &ServiceSpec,
        source_name: &str,
    ) -> Result<Self::Subscriber, DataError>;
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
