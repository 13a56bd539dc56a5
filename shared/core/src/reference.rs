//! The in-process reference run: every participant's element in one process, the run's
//! method with fixed h, stage by stage. Each stage evaluates outputs in level order (so feedthrough
//! outputs see their inputs of the same stage), then every derivative. The multi-process run
//! computes exactly the same numbers with the same element code; this is what it is
//! compared against, bit for bit.

use crate::clock::Clock;
use crate::element::Element;
use crate::method::{Method, Workspace};
use crate::network::ParticipantConfig;
use crate::record::{RecordSink, Shape, is_recorded, step_time};
pub use crate::reference_adaptive::{after_accept, controller, due, due_with_step, event};
use crate::reference_stage::{Buffers, plan};
use crate::schedule;
use std::sync::atomic::{AtomicBool, Ordering};

/// Integration settings of one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunParams {
    pub h: f64,
    pub steps: u64,
    pub record_every: u64,
    /// The integration method (`[simulation] method`).
    pub method: Method,
    /// The step-size control of an adaptive method (its defaults when `None`).
    pub control: Option<crate::step_control::StepControl>,
}

/// Why the process that computes an in-process run of custom plants did not deliver it;
/// `shown` is how the topology names its executable.
#[derive(Clone, Debug, thiserror::Error)]
pub enum ProcessError {
    /// The process's own account of why the run failed: its error's text, which crossed the
    /// pipe as text.
    #[error("{message}")]
    Reported { message: String },
    #[error("{shown}: reading the run: {source}")]
    Read {
        shown: String,
        source: std::sync::Arc<std::io::Error>,
    },
    /// `ended` says how it ended (its exit code, or its signal); `stderr_tail` the last lines
    /// it wrote on stderr, on lines of their own, if any.
    #[error(
        "{shown}, which computes this in-process run, stopped before its end: {ended}{stderr_tail}"
    )]
    Stopped {
        shown: String,
        ended: String,
        stderr_tail: String,
    },
    #[error("{shown}: a row of step {step} has {got} values, expected {expected}")]
    RowWidth {
        shown: String,
        step: u64,
        got: usize,
        expected: usize,
    },
    #[error("{shown}: expected a row or the end of the run, it sent {line:?}")]
    Unexpected { shown: String, line: String },
}

/// Equal when they say the same: an I/O error by its kind.
impl PartialEq for ProcessError {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (
                Self::Read { shown, source },
                Self::Read {
                    shown: s,
                    source: e,
                },
            ) => shown == s && source.kind() == e.kind(),
            _ => self.to_string() == other.to_string(),
        }
    }
}

/// Why a run stopped early.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RunError {
    #[error("{participant}: {variable} is {value} at step {step} (t = {}), stage {stage}", crate::record::human_time(*t))]
    NonFinite {
        participant: String,
        variable: String,
        value: f64,
        step: u64,
        stage: usize,
        t: f64,
    },
    #[error("{participant} is a custom agent: in-process runs need built-in models")]
    CustomAgent { participant: String },
    #[error(transparent)]
    Loop(#[from] schedule::AlgebraicLoop),
    #[error("stopped by request at step {step}")]
    Interrupted { step: u64 },
    #[error("writing results failed: {0}")]
    Sink(crate::record::SinkError),
    /// The process that computed the run stopped before its end (an in-process run of
    /// custom plants in their agent's process: runner/src/in_process_custom.rs).
    #[error(transparent)]
    Process(ProcessError),
    #[error(transparent)]
    StepTooSmall(#[from] crate::step_control::StepTooSmall),
    /// A network with an element that has events (an FMU with time or state events) and
    /// what it cannot run with yet.
    #[error(
        "{participant} has events (an FMU with time or state events), which cannot run with {what}"
    )]
    EventsWith {
        participant: String,
        what: &'static str,
    },
    /// An element's discrete state could not be saved for a checkpoint or restored from one.
    #[error("{participant}: {error}")]
    DiscreteState {
        participant: String,
        error: Box<crate::element::DiscreteStateError>,
    },
    /// An element's event mode failed.
    #[error("{participant}: event mode at t = {t} failed: {error}")]
    Event {
        participant: String,
        t: f64,
        error: Box<crate::element::EventError>,
    },
}

/// A resumed run's elements with their discrete states (an FMU with events keeps one inside
/// the instance, beyond the checkpointed state vector): each restored from the checkpoint's
/// file, and an element with events but no saved state is refused, saying why.
pub fn restore(
    participants: &[ParticipantConfig],
    elements: &mut [Box<dyn Element>],
    resume: &Resume,
) -> Result<(), RunError> {
    for (p, element) in elements.iter_mut().enumerate() {
        let failed = |error| RunError::DiscreteState {
            participant: participants[p].name.clone(),
            error: Box::new(error),
        };
        match resume.discrete.get(p).and_then(Option::as_deref) {
            Some(bytes) => element.restore_discrete_state(bytes).map_err(failed)?,
            None if element.has_events() => {
                // Unsupported when the element cannot save one; otherwise the checkpoint
                // was written without it.
                element.discrete_state().map_err(failed)?;
                return Err(RunError::EventsWith {
                    participant: participants[p].name.clone(),
                    what: "a resume from a checkpoint that holds no discrete state for it",
                });
            }
            None => {}
        }
    }
    Ok(())
}

/// Recorded shape of each participant, in order.
pub fn shapes(participants: &[ParticipantConfig], elements: &[Box<dyn Element>]) -> Vec<Shape> {
    participants
        .iter()
        .zip(elements)
        .map(|(p, e)| Shape {
            name: p.name.clone(),
            states: e.state_names(),
            outputs: e.output_names(),
            signals: e.signal_names(),
        })
        .collect()
}

/// Builds the elements of built-in participants.
pub fn elements(participants: &[ParticipantConfig]) -> Result<Vec<Box<dyn Element>>, RunError> {
    participants
        .iter()
        .map(|p| {
            p.element.build().ok_or_else(|| RunError::CustomAgent {
                participant: p.name.clone(),
            })
        })
        .collect()
}

/// Finds the first non-finite value and names it.
pub fn check_finite(values: &[f64], names: &[String], what: &str) -> Option<(String, f64)> {
    values.iter().position(|v| !v.is_finite()).map(|k| {
        let name = names.get(k).cloned().unwrap_or_else(|| format!("#{k}"));
        (format!("{what}{name}"), values[k])
    })
}

/// Runs the whole closed loop in this process. Stops at the next step boundary when `stop`
/// is set. Returns the number of steps completed.
pub fn run(
    participants: &[ParticipantConfig],
    params: RunParams,
    sink: &mut dyn RecordSink,
    stop: &AtomicBool,
) -> Result<u64, RunError> {
    run_elements(participants, elements(participants)?, params, sink, stop)
}

/// Where a resumed run continues: the step of its checkpoint and every participant's state
/// there (after that step's events).
#[derive(Clone, Debug, PartialEq)]
pub struct Resume {
    pub step: u64,
    pub states: Vec<Vec<f64>>,
    /// A run stepped attempt by attempt (an adaptive method): its controller's state at the
    /// checkpoint's row.
    pub stepping: Option<crate::step_control::Carried>,
    /// Per participant, its discrete state at the checkpoint (an FMU with events: the bytes
    /// of its state file), restored into its element before the first stage; `None` for
    /// the participants that have none. Empty: none has one.
    pub discrete: Vec<Option<Vec<u8>>>,
}

/// [`run`] with scheduled events (`[[event]]`, `events[p]` are participant p's changes),
/// from the start or from a checkpoint.
pub fn run_with_events(
    participants: &[ParticipantConfig],
    params: RunParams,
    sink: &mut dyn RecordSink,
    stop: &AtomicBool,
    events: &crate::event::Schedule,
    resume: Option<&Resume>,
) -> Result<u64, RunError> {
    let elements = elements(participants)?;
    run_elements_with_events(participants, elements, params, sink, stop, events, resume)
}

/// [`run`] with the participants' elements given: any [`Element`], e.g. a custom plant's
/// (`cosync::sdk` runs a network with its own plants in one process this way). `elements[p]`
/// computes `participants[p]`, whose `x0` is its full initial state.
pub fn run_elements(
    participants: &[ParticipantConfig],
    elements: Vec<Box<dyn Element>>,
    params: RunParams,
    sink: &mut dyn RecordSink,
    stop: &AtomicBool,
) -> Result<u64, RunError> {
    run_elements_with_events(
        participants,
        elements,
        params,
        sink,
        stop,
        &Vec::new(),
        None,
    )
}

/// [`run_elements`] with scheduled events: before the first stage of an event's step, the
/// participant's element is rebuilt and its state changed ([`crate::event::apply`]).
pub fn run_elements_with_events(
    participants: &[ParticipantConfig],
    mut elements: Vec<Box<dyn Element>>,
    params: RunParams,
    sink: &mut dyn RecordSink,
    stop: &AtomicBool,
    events: &crate::event::Schedule,
    resume: Option<&Resume>,
) -> Result<u64, RunError> {
    if let Some(r) = resume {
        restore(participants, &mut elements, r)?;
    }
    if let Some(with) = elements.iter().position(|e| e.has_events())
        && participants.iter().any(|p| {
            matches!(&p.element, crate::network::ElementConfig::Block(b) if b.block.has_history())
        })
    {
        return Err(RunError::EventsWith {
            participant: participants[with].name.clone(),
            what: "a delay block (its whole steps are the fixed step h, which a run with events cuts at event times)",
        });
    }
    if params.method.is_adaptive() || elements.iter().any(|e| e.has_events()) {
        return crate::reference_adaptive::run(
            participants,
            elements,
            params,
            sink,
            stop,
            events,
            resume,
        );
    }
    let mut next_event: Vec<usize> = vec![0; participants.len()];
    let first = resume.map_or(0, |r| r.step);
    // A resumed run computes with the elements its checkpoint's step had: the changes up to
    // that step are applied to the elements (the states already contain theirs).
    for (p, element) in elements.iter_mut().enumerate() {
        while let Some(change) = events.get(p).and_then(|e| e.get(next_event[p]))
            && resume.is_some()
            && change.step <= first
        {
            if let Some(config) = &change.element
                && let Some(new) = config.build()
            {
                *element = new;
            }
            next_event[p] += 1;
        }
    }
    let next_step = |next: &[usize]| {
        (0..participants.len())
            .filter_map(|p| events.get(p).and_then(|e| e.get(next[p])).map(|c| c.step))
            .min()
            .unwrap_or(u64::MAX)
    };
    let mut event_step = next_step(&next_event);
    let (layout, rounds, by_level) = plan(participants, &elements)?;

    let mut ws: Vec<Workspace> = participants
        .iter()
        .enumerate()
        .map(|(k, p)| Workspace::new(params.method, resume.map_or(&p.x0, |r| &r.states[k])))
        .collect();
    let mut buffers = Buffers::new(participants, &layout);
    let h = params.h;
    sink.begin(&layout).map_err(RunError::Sink)?;

    let clock = Clock::new(params.method, params.steps, rounds, h).starting_at(first);
    for st in clock.stages() {
        let (k, stage) = (st.step, st.stage);
        if stage == 1 && !st.final_evaluation && stop.load(Ordering::Relaxed) {
            return Err(RunError::Interrupted { step: k });
        }
        if stage == 1 && k == event_step {
            for p in 0..participants.len() {
                while let Some(change) = events.get(p).and_then(|e| e.get(next_event[p]))
                    && change.step == k
                {
                    if let Some(config) = &change.element
                        && let Some(new) = config.build()
                    {
                        elements[p] = new;
                    }
                    let w = &mut ws[p];
                    crate::event::apply_state(&change.state, &mut w.x);
                    w.stage_x.copy_from_slice(&w.x);
                    next_event[p] += 1;
                }
            }
            event_step = next_step(&next_event);
        }
        buffers.evaluate(
            participants,
            &mut elements,
            &mut ws,
            &layout,
            &by_level,
            &st,
        )?;
        if stage == 1 && is_recorded(k, params.record_every, params.steps) {
            sink.record(k, step_time(k, h), buffers.row(&layout, &ws, false))
                .map_err(RunError::Sink)?;
        }
        if !st.final_evaluation {
            for w in ws.iter_mut() {
                w.advance(stage, h);
            }
        }
    }
    Ok(params.steps)
}

/// Concatenates the current outputs of `sources` into `buf`.
#[inline]
pub(crate) fn gather(sources: &[usize], outs: &[Vec<f64>], buf: &mut [f64]) {
    let mut off = 0;
    for &s in sources {
        let o = &outs[s];
        buf[off..off + o.len()].copy_from_slice(o);
        off += o.len();
    }
}
