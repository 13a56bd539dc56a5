//! The relay's command loop: the commands it waits for on the coordinator's barrier, each
//! forwarded to the host in one exchange, for a fixed-step run (the clock's commands) and
//! for a run stepped attempt by attempt (each attempt's rounds, the reports its members'
//! slots need after the last stage, the decide with its decision).

use std::time::Duration;

use cosync_core::clock::{Clock, Command, Op, Wake};
use cosync_core::schedule::Plan;
use cosync_runtime::plane::{ControlPlane, Publish, Take};
use cosync_runtime::protocol::Start;

use super::{Ports, Relay, RelayError};
use crate::remote::{self, DecisionBits, Down, Sample, Up};

/// What every forwarded command of a run uses: the ports, the members' plans, the wait
/// slice and a sample buffer.
pub(super) struct Forward<'a, P, S> {
    pub(super) ports: &'a Ports<P, S>,
    pub(super) plans: &'a [Plan],
    pub(super) slice: Duration,
    pub(super) buf: Vec<f64>,
    /// The decision the last decide command carried.
    pub(super) decision: Option<cosync_core::step_control::Decision>,
}

impl Relay<'_> {
    /// Forwards the commands of a fixed-step run without events: the clock's, those of the
    /// rounds some member takes part in. The exit command, or `None` when the coordinator
    /// stopped the run first.
    pub(super) fn fixed_steps<P: Publish, S: Take>(
        &mut self,
        relay: &mut Forward<'_, P, S>,
        start: &Start,
        rounds: &[u32],
    ) -> Result<Option<Command>, RelayError> {
        let first = &self.configs[0];
        let clock = Clock::new(start.method, first.steps, start.rounds, first.h)
            .starting_at(first.first_step);
        if relay.plans.iter().any(|p| p.level == 0) {
            let (prime, wake) = clock.prime();
            if !self.exchange(relay, prime, wake, false)? {
                return Ok(None);
            }
        }
        for r in clock.rounds().filter(|r| rounds.contains(&r.round)) {
            if !self.exchange(relay, r.command(), r.wake(), false)? {
                return Ok(None);
            }
        }
        let exit = clock.exit();
        Ok(self
            .exchange(relay, exit, Wake::Everyone, false)?
            .then_some(exit))
    }

    /// Forwards the commands of a run stepped attempt by attempt (docs/protocol.md §5a): each
    /// attempt's rounds, the members' error reports after its last stage (written into their
    /// slots here before the round is done, so the coordinator sums them in participant
    /// order with everyone else's), then the decide command with the coordinator's decision,
    /// which also says what the next attempt is. The exit command, or `None` when the
    /// coordinator stopped the run first.
    pub(super) fn attempts<P: Publish, S: Take>(
        &mut self,
        relay: &mut Forward<'_, P, S>,
        start: &Start,
        rounds: &[u32],
    ) -> Result<Option<Command>, RelayError> {
        let (_, mut attempt) = cosync_runtime::agent::first_attempt(&self.configs[0], start)
            .map_err(|e| RelayError::Agent(e.into()))?;
        if relay.plans.iter().any(|p| p.level == 0) {
            let (prime, wake) = attempt.prime();
            if !self.exchange(relay, prime, wake, false)? {
                return Ok(None);
            }
        }
        loop {
            for r in attempt.rounds().filter(|r| rounds.contains(&r.round)) {
                let reports = r.stage.reports();
                if !self.exchange(relay, r.command(), r.wake(), reports)? {
                    return Ok(None);
                }
            }
            if attempt.final_evaluation {
                break;
            }
            let decide = attempt.decide();
            if !self.exchange(relay, decide, Wake::Everyone, false)? {
                return Ok(None);
            }
            let d = relay.decision.take().ok_or(RelayError::NoBarrier)?;
            attempt = attempt.after(&d);
        }
        let exit = attempt.exit();
        Ok(self
            .exchange(relay, exit, Wake::Everyone, false)?
            .then_some(exit))
    }

    /// One command: waits for the coordinator to issue it, sends it down with the samples
    /// the members read from elsewhere (and a decide command with the decision in the
    /// barrier header), publishes what comes back, writes the members' reports when
    /// `reports` (the round after an attempt's last stage), and reports the command done for
    /// the members it woke (the exit is done once the ports are closed). False when the
    /// coordinator stopped the run.
    fn exchange<P: Publish, S: Take>(
        &mut self,
        relay: &mut Forward<'_, P, S>,
        cmd: Command,
        wake: Wake,
        reports: bool,
    ) -> Result<bool, RelayError> {
        if !self.await_command(cmd, wake, relay.slice)? {
            return Ok(false);
        }
        let mut samples = Vec::new();
        for input in &relay.ports.inputs {
            while let Some(tag) = input.take_any(&mut relay.buf, Duration::ZERO)? {
                samples.push(Sample::new(tag.source, tag.step, tag.stage, &relay.buf));
            }
        }
        self.counts.sent += samples.len() as u64;
        self.counts.exchanges += 1;
        // Read once, as the coordinator wrote it before this command: what goes down is what
        // the relay's own attempts follow.
        relay.decision = (cmd.op == Op::Decide)
            .then(|| self.barriers.first().map(|b| b.decision()))
            .flatten();
        let decision = relay.decision.as_ref().map(DecisionBits::from);
        self.put(&Down::Command {
            op: cmd.op as u8,
            seq: cmd.seq,
            step: cmd.step,
            stage: cmd.stage,
            round: cmd.round,
            group: wake.group(),
            samples,
            decision,
            reports,
        })?;
        let what = match cmd.op {
            Op::Round => format!(
                "step {}, stage {}, round {}",
                cmd.step, cmd.stage, cmd.round
            ),
            op => format!("{op:?}"),
        };
        let (outputs, records, got, step_events) = loop {
            match self.next(None, &what)? {
                Up::Done {
                    seq,
                    outputs,
                    records,
                    reports,
                    step_events,
                } if seq == cmd.seq => break (outputs, records, reports, step_events),
                Up::Failed { message } => {
                    return Err(RelayError::FailedAt {
                        host: self.host(),
                        what,
                        message,
                    });
                }
                _ => continue,
            }
        };
        self.counts.received += outputs.len() as u64;
        self.counts.records += records.len() as u64;
        for (list, kind) in [
            (&outputs, &relay.ports.outputs),
            (&records, &relay.ports.records),
        ] {
            for s in list {
                let port = kind
                    .get(&s.source)
                    .ok_or_else(|| RelayError::ForeignSample {
                        host: self.host(),
                        participant: s.source,
                    })?;
                port.publish(s.step, s.stage, &s.values())?;
            }
        }
        // Exactly the members whose derivative round this was report, or a slot would keep
        // an earlier attempt's numbers and the coordinator would sum those.
        let due: Vec<u32> = (self.configs.iter().zip(relay.plans))
            .filter(|(_, p)| reports && p.derivative_round == cmd.round as usize)
            .map(|(c, _)| c.index as u32)
            .collect();
        let sent: Vec<u32> = got.iter().map(|r| r.participant).collect();
        if sent != due {
            return Err(RelayError::Reports {
                host: self.host(),
                what,
                expected: due,
                got: sent,
            });
        }
        for r in &got {
            if let Some(k) = self
                .configs
                .iter()
                .position(|c| c.index as u32 == r.participant)
            {
                self.barriers[k].report(r.part());
                self.barriers[k].report_event(r.next_event(), r.crossing());
            }
        }
        if cmd.op == Op::Decide {
            // Every member's flag, false included: a slot keeps the last decide's otherwise.
            for (k, c) in self.configs.iter().enumerate() {
                self.barriers[k].report_step_event(step_events.contains(&(c.index as u32)));
            }
        }
        if cmd.op != Op::Exit {
            self.done_by(
                |i| remote::woken(&relay.plans[i], cmd.op, cmd.round),
                cmd.seq,
            );
        }
        Ok(true)
    }
}
