//! The participant's loop of an adaptive method (protocol 2, docs/protocol.md §5a): the
//! stages of each attempt in the schedule's rounds as in protocol 1; after the last stage the
//! participant proposes its candidate state and reports its part of the error norm with the
//! round's done; the decide command then says whether everyone keeps or drops the attempt,
//! and when and how long the next one is. It computes exactly what
//! `cosync_core::reference` computes in one process for its slice of the state.
//!
//! A fixed-step method runs this loop too when some element has events (the start line's
//! `events`): every attempt then reports the participant's next event time beside its
//! (zero) error part, and after an accepted attempt that ends at that time the participant
//! goes through event mode before its next stage 1.

use super::{AgentError, HandshakeError, Runner};
use crate::plane::{ControlPlane, DataPlane};
use crate::protocol::{AgentConfig, Start};
use cosync_core::clock::{Attempt, Wake};
use cosync_core::element::Element;
use cosync_core::method::Workspace;
use cosync_core::record::step_time;
use cosync_core::reference::after_accept;
use cosync_core::step_control::{Controller, Grid, StepControl};

/// The step control and the first attempt of a run stepped attempt by attempt, from a
/// participant's configuration and start line: the controller's own first attempt, as the
/// coordinator's is (same code, same numbers); every later one is the coordinator's decision.
/// A host's relay walks the same attempts as the participants it stands for.
pub fn first_attempt(
    config: &AgentConfig,
    start: &Start,
) -> Result<(StepControl, Attempt), HandshakeError> {
    let method = start.method;
    let control = match config.control {
        Some(c) => c,
        // A fixed-step method with events: the controller takes grid steps, no tolerances.
        None if !method.is_adaptive() => {
            StepControl::defaults(config.h, step_time(config.steps, config.h))
        }
        None => {
            return Err(HandshakeError::NoStepControl {
                method: method.name(),
            });
        }
    };
    let first_step = config.first_step;
    let grid = Grid {
        h: config.h,
        record_every: config.record_every,
        steps: config.steps,
    };
    // The step the coordinator's controller planned when the participant cannot plan it
    // alone (a resumed run, other participants' events).
    let (t0, h0) = match config.first_h {
        Some(h) => (step_time(first_step, config.h), h),
        None => Controller::new(method, control, grid, first_step).attempt(),
    };
    let attempt = Attempt::first(method, start.rounds, t0, h0, config.steps == 0);
    Ok((control, attempt))
}

impl<C: ControlPlane, D: DataPlane> Runner<'_, C, D> {
    pub(super) fn run_adaptive(self, element: &mut dyn Element) -> Result<(), AgentError> {
        let config = self.config;
        let method = self.start.method;
        let (control, mut attempt) = first_attempt(config, self.start)?;
        let first_step = config.first_step;
        // Scheduled events replace the element or change the state at the grid steps the
        // coordinator's controller lands on.
        let mut element = cosync_core::event::Switchable::new(element);
        let mut events = cosync_core::event::Pending::new(&config.events);
        if first_step > 0 {
            events.resume_at(first_step, &mut element);
        }
        let element = &mut element;
        let plan = &self.start.plan;
        let last_stage = method.stages();
        let mut ws = Workspace::new(method, &self.hello.x0);
        ws.set_nominals(element.nominals());
        let mut io = self.stage_io(ws.x.len());
        if plan.level == 0 {
            let (prime, wake) = attempt.prime();
            if self.wait(prime, wake)?.is_none() {
                return Ok(());
            }
            let first = attempt.stage(1);
            self.publish_outputs(&mut io, element, &ws.stage_x, &first)?;
            self.control.done(prime.seq);
        }
        // The grid step of the row the current attempt's stage 1 writes, if it writes one.
        let mut record = Some(first_step);
        // The next event time this participant reported with the current attempt.
        let mut reported = None;
        // Its state-event estimate over the current attempt.
        let mut crossed = None;
        // The last attempted step's start and length: what its rows are interpolated over.
        let mut stepped = (attempt.t, attempt.h);
        // Its acceptance waits for the rows inside it (the decision that is not a row's).
        let mut rows_pending = false;
        loop {
            let h = attempt.h;
            for round in attempt.rounds_of(plan) {
                let st = round.stage;
                let s = st.stage;
                if self.wait(round.command(), round.wake())?.is_none() {
                    return Ok(());
                }
                let r = round.round as usize;
                if plan.output_round == Some(r) {
                    self.output_round(&mut io, element, &ws.stage_x, &st)?;
                }
                if plan.derivative_round == r {
                    let recorded = s == 1 && record.is_some();
                    self.derivative_round(&mut io, element, &mut ws, &st, recorded)?;
                    if !st.evaluates_only() {
                        if s < last_stage {
                            ws.advance(s, h);
                            let next = attempt.stage(s + 1);
                            if plan.level == 0 {
                                self.publish_outputs(&mut io, element, &ws.stage_x, &next)?;
                            }
                        } else {
                            ws.propose(h);
                            self.control
                                .report(ws.error_part(h, control.rtol, control.atol));
                            reported = element.next_event_time();
                            crossed =
                                (element.crossing(attempt.t, &ws.x, attempt.t + h, &ws.stage_x))
                                    .map_err(|error| AgentError::Event {
                                        t: attempt.t + h,
                                        error: Box::new(error),
                                    })?;
                            self.control.report_event(reported, crossed);
                        }
                    }
                }
                self.control.done(round.seq);
            }
            if attempt.final_evaluation {
                break;
            }
            let decide = attempt.decide();
            if self.wait(decide, Wake::Everyone)?.is_none() {
                return Ok(());
            }
            let d = self.control.decision();
            // Whether the element asked for event mode at the accepted step's end: reported
            // with this decide's done, so the coordinator records the event as the in-process
            // reference does.
            let mut step_event = false;
            if d.interpolated {
                // A row inside the accepted step: its state from the continuous extension;
                // the element hears of the acceptance after the last row.
                if !rows_pending {
                    ws.accept();
                    rows_pending = true;
                }
                let (t0, h0) = stepped;
                ws.interpolate((d.t - t0) / h0, h0);
            } else if d.accepted {
                if rows_pending {
                    ws.end_rows();
                } else {
                    ws.accept();
                }
                rows_pending = false;
                element.accepted();
                (step_event, _) = after_accept(element, &mut ws, d.t, reported, crossed).map_err(
                    |(t, error)| AgentError::Event {
                        t,
                        error: Box::new(error),
                    },
                )?;
                // The decision's t is exactly an event's grid time when the step landed there.
                while let Some(step) = events.next_step()
                    && d.t == step_time(step, config.h)
                {
                    events.at(step, element, &mut ws.x, &mut ws.stage_x);
                }
                if let Some(k) = d.record {
                    super::discrete::save(config, &*element, k)?;
                }
            } else {
                ws.reject();
            }
            self.control.report_step_event(step_event);
            record = d.record;
            attempt = attempt.after(&d);
            if !attempt.row {
                stepped = (attempt.t, attempt.h);
            }
            if plan.level == 0 {
                let first = attempt.stage(1);
                self.publish_outputs(&mut io, element, &ws.stage_x, &first)?;
            }
            self.control.done(decide.seq);
        }
        self.finish(attempt.exit())
    }
}
