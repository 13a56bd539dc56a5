//! The in-process reference of an adaptive method (`bs32`, `dopri5`): the same stages in the
//! same order as [`crate::reference`], attempt by attempt ([`crate::clock::Attempt`]); after
//! the last stage every participant proposes its candidate state and its part of the error
//! norm, the parts are added in participant order, and [`Controller::decide`] accepts or
//! rejects for everyone. The multi-process run does exactly this with the parts reported
//! through the barrier (runtime `agent.rs`, runner `drive.rs`), so both give the same bytes.
//!
//! A fixed-step method runs here too when an element has events (docs/methods.md, "Events"):
//! each participant reports its next event time with its error part, the earliest ends the
//! step, and after an accepted step that ends at its event time a participant goes through
//! event mode before the next attempt's stage 1.

use crate::clock::Attempt;
use crate::element::{Element, EventError};
use crate::method::Workspace;
use crate::network::ParticipantConfig;
use crate::record::{RecordSink, step_time};
use crate::reference::{Resume, RunError, RunParams};
use crate::reference_stage::{Buffers, plan};
use crate::step_control::{Attempted, Controller, Grid, StepControl, earliest, event_due};

/// The time of a participant's event mode after an accepted attempt that ends at `t`, given
/// the next time event and the state-event estimate it reported with it: its time event's
/// own time when due, else `t` when it saw a crossing (an accepted attempt with a crossing
/// ends at the located state event). The coordinator and the participants call this one
/// function on the same numbers.
pub fn due(next: Option<f64>, crossing: Option<f64>, t: f64) -> Option<f64> {
    event_due(next, t).or(crossing.map(|_| t))
}

/// [`due`] with a step event: a participant whose element asked for event mode at the end
/// `t` of the accepted step ([`Element::step_completed`]) goes through it at `t` when no time
/// or state event is due (one event mode serves all three). The coordinator calls this with
/// the flag the participant reported with its decide.
pub fn due_with_step(
    next: Option<f64>,
    crossing: Option<f64>,
    step_event: bool,
    t: f64,
) -> Option<f64> {
    due(next, crossing, t).or(step_event.then_some(t))
}

/// What a participant does after an accepted attempt that ends at `t` (its workspace already
/// holds the committed state): the element hears that the step completed, then goes through
/// event mode when a time, state or step event is due. Returns whether the element asked for
/// a step event and the time of the event mode it went through, if any. The in-process
/// reference and the multi-process participant both call this.
pub fn after_accept(
    element: &mut dyn Element,
    ws: &mut Workspace,
    t: f64,
    next: Option<f64>,
    crossing: Option<f64>,
) -> Result<(bool, Option<f64>), (f64, EventError)> {
    let step_event = element.step_completed(t, &ws.x).map_err(|e| (t, e))?;
    let te = due_with_step(next, crossing, step_event, t);
    if let Some(te) = te {
        event(element, ws, te).map_err(|e| (te, e))?;
    }
    Ok((step_event, te))
}
use std::sync::atomic::{AtomicBool, Ordering};

impl RunParams {
    /// The step-size control of an adaptive run (its defaults for a run that wrote none).
    pub fn step_control(&self) -> StepControl {
        (self.control)
            .unwrap_or_else(|| StepControl::defaults(self.h, step_time(self.steps, self.h)))
    }

    /// The grid the rows are written on.
    pub fn grid(&self) -> Grid {
        Grid {
            h: self.h,
            record_every: self.record_every,
            steps: self.steps,
        }
    }
}

pub(crate) fn run(
    participants: &[ParticipantConfig],
    mut elements: Vec<Box<dyn Element>>,
    params: RunParams,
    sink: &mut dyn RecordSink,
    stop: &AtomicBool,
    events: &crate::event::Schedule,
    resume: Option<&Resume>,
) -> Result<u64, RunError> {
    let first = resume.map_or(0, |r| r.step);
    let mut pending: Vec<usize> = vec![0; participants.len()];
    // A resumed run computes with the elements of its checkpoint's step (its states already
    // hold the changes up to it).
    for (p, element) in elements.iter_mut().enumerate() {
        let changes = events.get(p).map_or(&[][..], Vec::as_slice);
        while let Some(change) = changes.get(pending[p])
            && change.step <= first
        {
            if let Some(new) = change.element.as_ref().and_then(|c| c.build()) {
                *element = new;
            }
            pending[p] += 1;
        }
    }
    let (layout, rounds, by_level) = plan(participants, &elements)?;
    let method = params.method;
    let mut ws: Vec<Workspace> = (participants.iter())
        .enumerate()
        .map(|(k, p)| Workspace::new(method, resume.map_or(&p.x0, |r| &r.states[k])))
        .collect();
    for (w, e) in ws.iter_mut().zip(&elements) {
        w.set_nominals(e.nominals());
    }
    let mut buffers = Buffers::new(participants, &layout);
    sink.begin(&layout).map_err(RunError::Sink)?;

    let control = params.step_control();
    let mut controller = controller(
        params,
        events,
        first,
        resume.and_then(|r| r.stepping.as_ref()),
    );
    let n_states: usize = ws.iter().map(|w| w.x.len()).sum();
    let (t0, h0) = controller.attempt();
    let mut attempt = Attempt::first(method, rounds, t0, h0, params.steps == 0);
    let mut record = Some(first);
    let mut recorded = first;
    let last_stage = method.stages();
    let mut next: Vec<Option<f64>> = vec![None; participants.len()];
    let mut crossing: Vec<Option<f64>> = vec![None; participants.len()];
    loop {
        if !attempt.final_evaluation && stop.load(Ordering::Relaxed) {
            return Err(RunError::Interrupted { step: recorded });
        }
        let h = attempt.h;
        for st in attempt.stages() {
            let stage = st.stage;
            buffers.evaluate(
                participants,
                &mut elements,
                &mut ws,
                &layout,
                &by_level,
                &st,
            )?;
            if stage == 1
                && let Some(k) = record
            {
                sink.record(k, step_time(k, params.h), buffers.row(&layout, &ws, false))
                    .map_err(RunError::Sink)?;
                recorded = k;
            }
            if !st.final_evaluation {
                for w in ws.iter_mut() {
                    if stage < last_stage {
                        w.advance(stage, h);
                    } else {
                        w.propose(h);
                    }
                }
            }
        }
        if attempt.final_evaluation {
            break;
        }
        // The norm's sum in participant order, as the coordinator adds the reported parts.
        let mut sum = 0.0;
        for w in &ws {
            sum += w.error_part(h, control.rtol, control.atol);
        }
        for p in 0..participants.len() {
            next[p] = elements[p].next_event_time();
            crossing[p] =
                (elements[p].crossing(attempt.t, &ws[p].x, attempt.t + h, &ws[p].stage_x))
                    .map_err(|error| RunError::Event {
                        participant: participants[p].name.clone(),
                        t: attempt.t + h,
                        error: Box::new(error),
                    })?;
        }
        let (t_attempt, h_attempt) = controller.attempt();
        let d = controller.decide(
            sum,
            n_states,
            earliest(next.iter().copied()),
            earliest(crossing.iter().copied()),
        )?;
        if method.is_adaptive() {
            sink.attempt(&Attempted {
                t: t_attempt,
                h: h_attempt,
                error: controller.last_error(),
                accepted: d.accepted,
            });
        }
        for w in ws.iter_mut() {
            if d.accepted {
                w.accept();
            } else {
                w.reject();
            }
        }
        // The rows inside an accepted step, from the continuous extension, before any
        // element hears that the step is accepted (its event mode comes after them).
        let mut rows = 0;
        if d.accepted {
            for row in controller.rows_inside(t_attempt, h_attempt) {
                attempt = attempt.after(&row);
                let theta = (row.t - t_attempt) / h_attempt;
                for w in ws.iter_mut() {
                    w.interpolate(theta, h_attempt);
                }
                for st in attempt.stages() {
                    buffers.evaluate(
                        participants,
                        &mut elements,
                        &mut ws,
                        &layout,
                        &by_level,
                        &st,
                    )?;
                    let k = row.record.expect("a row evaluation names its row");
                    sink.record(k, row.t, buffers.row(&layout, &ws, true))
                        .map_err(RunError::Sink)?;
                    recorded = k;
                }
                rows += 1;
            }
        }
        if rows > 0 {
            for w in ws.iter_mut() {
                w.end_rows();
            }
        }
        if d.accepted {
            for e in elements.iter_mut() {
                e.accepted();
            }
            for p in 0..participants.len() {
                let (_, te) =
                    after_accept(&mut *elements[p], &mut ws[p], d.t, next[p], crossing[p])
                        .map_err(|(t, error)| RunError::Event {
                            participant: participants[p].name.clone(),
                            t,
                            error: Box::new(error),
                        })?;
                if let Some(te) = te {
                    sink.element_event(te, p);
                }
            }
            // Scheduled changes at the grid step the step landed on, before its stage 1.
            for p in 0..participants.len() {
                let changes = events.get(p).map_or(&[][..], Vec::as_slice);
                while let Some(change) = changes.get(pending[p])
                    && d.t == step_time(change.step, params.h)
                {
                    if let Some(new) = change.element.as_ref().and_then(|c| c.build()) {
                        elements[p] = new;
                    }
                    let w = &mut ws[p];
                    crate::event::apply_state(&change.state, &mut w.x);
                    w.stage_x.copy_from_slice(&w.x);
                    pending[p] += 1;
                }
            }
        }
        if let Some(k) = d.record {
            sink.carried(k, &controller.carried());
            if sink.wants_discrete_state(k) {
                save_discrete(participants, &elements, sink, k)?;
            }
        }
        record = d.record;
        attempt = attempt.after(&d);
    }
    if method.is_adaptive() {
        sink.step_stats(&controller.stats());
    }
    Ok(params.steps)
}

/// Every element's discrete state at the row of grid step `k` (after its event mode), to the
/// sink for the checkpoint taken from that row.
fn save_discrete(
    participants: &[ParticipantConfig],
    elements: &[Box<dyn Element>],
    sink: &mut dyn RecordSink,
    k: u64,
) -> Result<(), RunError> {
    for (p, e) in elements.iter().enumerate() {
        let saved = match e.discrete_state() {
            // Its checkpoint holds no file for it, and a resume from it says why.
            Err(crate::element::DiscreteStateError::Unsupported { .. }) => None,
            saved => saved.map_err(|error| RunError::DiscreteState {
                participant: participants[p].name.clone(),
                error: Box::new(error),
            })?,
        };
        if let Some(bytes) = saved {
            sink.discrete_state(k, p, &bytes).map_err(RunError::Sink)?;
        }
    }
    Ok(())
}

/// The controller of a run: its steps also end on every scheduled event's step, and a resumed
/// run's continues from its checkpoint's state. The coordinator builds it with this too.
pub fn controller(
    params: RunParams,
    events: &crate::event::Schedule,
    first: u64,
    stepping: Option<&crate::step_control::Carried>,
) -> Controller {
    let c = Controller::new(params.method, params.step_control(), params.grid(), first)
        .with_event_steps(events.iter().flatten().map(|c| c.step));
    match stepping {
        Some(carried) => c.resume(first, carried),
        None => c,
    }
}

/// Event mode of one element at `t` on its committed state, which becomes the next stage 1's
/// state too (the multi-process participant calls the same).
pub fn event(element: &mut dyn Element, ws: &mut Workspace, t: f64) -> Result<(), EventError> {
    element.event(t, &mut ws.x)?;
    ws.stage_x.copy_from_slice(&ws.x);
    // Event mode may change the nominals (FMI's nominalsOfContinuousStatesChanged).
    ws.set_nominals(element.nominals());
    Ok(())
}
