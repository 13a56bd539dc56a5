//! The coordinator's loop of an adaptive method (protocol 2, docs/protocol.md §5a): each
//! attempt's rounds as in protocol 1, the row of a grid time after its stage 1, then the
//! participants' error reports added in participant order, the controller's decision written
//! to the barrier, and the decide command to everyone. The in-process reference
//! (`cosync_core::reference`) makes the same decisions from the same sums.
//!
//! A fixed-step method runs this loop when a participant has events: the earliest of the
//! next event times the participants report with their error parts (a min-reduction) ends a
//! step, and each participant whose reported time the accepted step ends at goes through
//! event mode (recorded for summary.json) before the next attempt.

use super::{At, DriveError, RecordDrain, Run, StageProbe, Stepped, failed, pids};
use cosync_core::clock::{Attempt, Command, Wake};
use cosync_core::record::{Layout, RecordSink};
use cosync_core::reference::due_with_step;
use cosync_core::schedule::Schedule;
use cosync_core::step_control::{Attempted, Decision, earliest};
use cosync_runtime::plane::{ControlHost, Take};

impl<C: ControlHost> Run<'_, C> {
    /// Every attempt to the final evaluation; returns how the loop ended and the exit
    /// command that follows it.
    pub(super) fn attempt_loop<P: StageProbe>(
        &mut self,
        sched: &Schedule,
        drain: &mut RecordDrain<impl Take>,
        layout: &Layout,
        sink: &mut dyn RecordSink,
        probe: &mut P,
    ) -> Result<(Stepped<P::Report>, Command), DriveError> {
        let params = self.params;
        let n = self.network.participants.len();
        let woken: Vec<Vec<usize>> = (1..=sched.rounds).map(|r| sched.woken_in(r)).collect();
        let everyone: Vec<usize> = (0..n).collect();
        let mut controller = self.controller();
        let first = self.opts.first_step;
        let n_states: usize = layout.shapes.iter().map(|s| s.states.len()).sum();
        let (t0, h0) = controller.attempt();
        let mut attempt = Attempt::first(
            params.method,
            sched.rounds as u32,
            t0,
            h0,
            params.steps == 0,
        );
        let mut record = Some(first);
        let mut parts = vec![0.0; n];
        let mut next_events = vec![None; n];
        let mut crossings = vec![None; n];
        let mut step_events = vec![false; n];
        let mut interrupted = false;
        probe.loop_started(0, pids(&self.children));
        loop {
            if !attempt.final_evaluation && self.opts.stop_requested() {
                interrupted = true;
                break;
            }
            for round in attempt.rounds() {
                let st = round.stage;
                let (s, r) = (st.stage, round.round);
                if r == 1 {
                    probe.stage_started();
                }
                let who = &woken[r as usize - 1];
                self.control
                    .send(round.command(), round.wake(), who.len() as u32);
                if !who.is_empty() {
                    let at = At::Round {
                        step: st.step,
                        stage: s,
                        round: r,
                        t: st.t,
                    };
                    self.wait(self.opts.stage_timeout, at, round.seq, who)?;
                }
                if round.last_of_stage {
                    probe.stage_finished();
                    if s == 1
                        && let Some(k) = record
                    {
                        self.collect_row(attempt.step, k, drain, layout, sink)?;
                        self.steps_done = k;
                    }
                }
            }
            if attempt.final_evaluation {
                break;
            }
            // The norm's sum in participant order, whatever process computed each part.
            self.control.reports(&mut parts);
            let mut sum = 0.0;
            for part in &parts {
                sum += part;
            }
            self.control.next_events(&mut next_events, &mut crossings);
            let next = earliest(next_events.iter().copied());
            let crossing = earliest(crossings.iter().copied());
            let (t_attempt, h_attempt) = controller.attempt();
            let d = (controller.decide(sum, n_states, next, crossing))
                .map_err(|e| failed(e.to_string(), self.steps_done))?;
            if params.method.is_adaptive() {
                sink.attempt(&Attempted {
                    t: t_attempt,
                    h: h_attempt,
                    error: controller.last_error(),
                    accepted: d.accepted,
                });
            }
            if let Some(k) = d.record {
                sink.carried(k, &controller.carried());
            }
            // The rows inside an accepted step: a row evaluation each (a decide naming it,
            // then its stage 1 on the interpolated states), before the decision that ends
            // the step for everyone.
            if d.accepted {
                for row in controller.rows_inside(t_attempt, h_attempt) {
                    self.decide_all(&row, &attempt, &everyone)?;
                    attempt = attempt.after(&row);
                    for round in attempt.rounds() {
                        let st = round.stage;
                        let who = &woken[round.round as usize - 1];
                        self.control
                            .send(round.command(), round.wake(), who.len() as u32);
                        if !who.is_empty() {
                            let at = At::Round {
                                step: st.step,
                                stage: 1,
                                round: round.round,
                                t: st.t,
                            };
                            self.wait(self.opts.stage_timeout, at, round.seq, who)?;
                        }
                    }
                    let k = row.record.expect("a row evaluation names its row");
                    self.collect_row(attempt.step, k, drain, layout, sink)?;
                    self.steps_done = k;
                }
            }
            self.decide_all(&d, &attempt, &everyone)?;
            if d.accepted {
                // The participants decide the same from the same numbers (their report, d.t,
                // and the step-event flag each reported with this decide's done).
                self.control.step_events(&mut step_events);
                for (p, ((&e, &c), &s)) in
                    (next_events.iter().zip(&crossings).zip(&step_events)).enumerate()
                {
                    if let Some(te) = due_with_step(e, c, s, d.t) {
                        sink.element_event(te, p);
                    }
                }
            }
            probe.step_finished(attempt.step, pids(&self.children));
            record = d.record;
            attempt = attempt.after(&d);
        }
        if !interrupted && params.method.is_adaptive() {
            sink.step_stats(&controller.stats());
        }
        let report = probe.loop_finished(pids(&self.children));
        Ok((
            Stepped {
                interrupted,
                report,
            },
            attempt.exit(),
        ))
    }

    /// The decision `d` written to the barrier and the decide command after `attempt` to
    /// everyone, waited for.
    fn decide_all(
        &mut self,
        d: &Decision,
        attempt: &Attempt,
        everyone: &[usize],
    ) -> Result<(), DriveError> {
        self.control.decide(d);
        let decide = attempt.decide();
        self.control
            .send(decide, Wake::Everyone, everyone.len() as u32);
        let at = At::Round {
            step: decide.step,
            stage: 1,
            round: 0,
            t: d.t,
        };
        self.wait(self.opts.stage_timeout, at, decide.seq, everyone)
    }
}
