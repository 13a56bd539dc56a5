//! `coordinator run --in-process` with custom plants: the run happens in the custom plants'
//! own executable (a `cosync::sdk` agent), which alone knows their equations.
//!
//! The coordinator starts that executable once and writes one [`Request`] line on its stdin
//! (in place of an [`crate::protocol::AgentConfig`]): every participant of the network and
//! the run's settings. The agent builds every participant's element (its own plant at its
//! nodes, the built-in elements for the rest), runs the in-process reference
//! ([`cosync_core::reference::run_elements`], the same code as a built-in in-process run) and
//! streams back one [`Reply`] line per event: the record layout, every recorded row (each
//! f64 as its bits, so the coordinator writes exactly the numbers the reference computed)
//! and how the run ended. Closing the agent's stdin asks it to stop at the next step
//! boundary (the coordinator's Ctrl-C), and the agent dies with the coordinator.

use std::io::{BufRead, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::agent::AgentError;
use crate::protocol::PROTOCOL_VERSION;
use cosync_core::element::Element;
use cosync_core::network::ParticipantConfig;
use cosync_core::record::{Layout, RecordSink, Shape, SinkError};
use cosync_core::reference::{self, RunError, RunParams};

/// The coordinator's request (its JSON form is [`crate::wire::in_process`]'s:
/// [`Request::to_line`], [`Request::parse`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    pub protocol: u32,
    pub in_process: Run,
}

/// The whole run, as the coordinator would run it in its own process.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    /// The agent checks that its parent is the coordinator and dies with it.
    pub coordinator_pid: u32,
    pub h: f64,
    pub steps: u64,
    pub record_every: u64,
    pub method: cosync_core::method::Method,
    /// The step-size control of an adaptive method.
    pub control: Option<cosync_core::step_control::StepControl>,
    /// Every participant, in the network's order (on the wire as an agent configuration's
    /// participant).
    pub participants: Vec<ParticipantConfig>,
    /// Scheduled changes (`[[event]]`) by participant index, applied as the coordinator's
    /// own in-process run applies them.
    pub events: cosync_core::event::Schedule,
    /// A resumed run: where it continues from (the checkpoint's states, controller and
    /// discrete states, read by the coordinator).
    pub resume: Option<cosync_core::reference::Resume>,
    /// `--checkpoint-every`: the elements' discrete states are sent ([`Reply::State`]) at
    /// the rows of those steps, for the coordinator's checkpoint files.
    pub checkpoint_every: Option<u64>,
}

impl Request {
    pub fn new(participants: &[ParticipantConfig], params: RunParams) -> Self {
        Self {
            protocol: PROTOCOL_VERSION,
            in_process: Run {
                coordinator_pid: std::process::id(),
                h: params.h,
                steps: params.steps,
                record_every: params.record_every,
                method: params.method,
                control: params.control,
                participants: participants.to_vec(),
                events: Vec::new(),
                resume: None,
                checkpoint_every: None,
            },
        }
    }

    /// The request of a resumed run, or of one with checkpoints.
    pub fn with_checkpoints(
        mut self,
        resume: Option<cosync_core::reference::Resume>,
        every: Option<u64>,
    ) -> Self {
        self.in_process.resume = resume;
        self.in_process.checkpoint_every = every;
        self
    }

    /// The request of a run with scheduled changes (`[[event]]`, by participant index).
    pub fn with_events(mut self, events: cosync_core::event::Schedule) -> Self {
        self.in_process.events = events;
        self
    }

    pub fn params(&self) -> RunParams {
        RunParams {
            h: self.in_process.h,
            steps: self.in_process.steps,
            record_every: self.in_process.record_every,
            method: self.in_process.method,
            control: self.in_process.control,
        }
    }
}

/// One line of the agent's answer ([`Reply::to_line`], [`Reply::from_line`]; on the wire
/// every f64 travels as its bits).
#[derive(Clone, Debug, PartialEq)]
pub enum Reply {
    /// The record layout, once, before the first row.
    Begin { shapes: Vec<Shape> },
    /// A recorded row: step, `t` and the values (without `t`).
    Row { step: u64, t: f64, values: Vec<f64> },
    /// Participant `participant` went through event mode at `t`.
    Event { t: f64, participant: usize },
    /// An adaptive run's attempted step, as its controller decided it (steps.csv).
    Attempt(cosync_core::step_control::Attempted),
    /// An adaptive run's step counters, after its last row (summary.json).
    Steps(cosync_core::step_control::StepStats),
    /// What an attempt-by-attempt run's controller carries past the row of `step` (sent
    /// with checkpoints only), for the checkpoint taken from that row.
    Carried {
        step: u64,
        carried: cosync_core::step_control::Carried,
    },
    /// Participant `participant`'s discrete state at the row of `step`, for its checkpoint.
    State {
        step: u64,
        participant: usize,
        bytes: Vec<u8>,
    },
    /// The last line.
    End(End),
}

/// How the run in the agent ended.
#[derive(Clone, Debug, PartialEq)]
pub enum End {
    Completed {
        steps: u64,
    },
    Interrupted {
        step: u64,
    },
    /// [`RunError::NonFinite`].
    NonFinite {
        participant: String,
        variable: String,
        value: f64,
        step: u64,
        stage: usize,
        t: f64,
    },
    /// Any other reason (an algebraic loop): the message.
    Failed {
        message: String,
    },
}

impl End {
    /// The run's result as the coordinator's [`reference::run`] would have returned it.
    pub fn into_result(self) -> Result<u64, RunError> {
        match self {
            Self::Completed { steps } => Ok(steps),
            Self::Interrupted { step } => Err(RunError::Interrupted { step }),
            Self::NonFinite {
                participant,
                variable,
                value,
                step,
                stage,
                t,
            } => Err(RunError::NonFinite {
                participant,
                variable,
                value,
                step,
                stage,
                t,
            }),
            Self::Failed { message } => Err(RunError::Process(
                cosync_core::reference::ProcessError::Reported { message },
            )),
        }
    }

    fn from_result(result: &Result<u64, RunError>) -> Self {
        match result {
            Ok(steps) => Self::Completed { steps: *steps },
            Err(RunError::Interrupted { step }) => Self::Interrupted { step: *step },
            Err(RunError::NonFinite {
                participant,
                variable,
                value,
                step,
                stage,
                t,
            }) => Self::NonFinite {
                participant: participant.clone(),
                variable: variable.clone(),
                value: *value,
                step: *step,
                stage: *stage,
                t: *t,
            },
            Err(e) => Self::Failed {
                message: e.to_string(),
            },
        }
    }
}

/// Why the agent's side of an in-process run stopped.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    Orphaned(#[from] AgentError),
    /// The run ended early (reported to the coordinator in the last line too).
    #[error(transparent)]
    Run(RunError),
    #[error("writing to the coordinator: {0}")]
    Write(std::io::Error),
}

/// Runs the request's network with `elements` (one per participant, in order; the
/// participants' `x0` complete) and streams the rows to stdout. Stops at the next step
/// boundary when stdin closes.
pub fn serve(
    run: &Run,
    participants: &[ParticipantConfig],
    elements: Vec<Box<dyn Element>>,
    params: RunParams,
) -> Result<(), ServeError> {
    crate::agent::bind_to_coordinator(run.coordinator_pid)?;
    let stop = Arc::new(AtomicBool::new(false));
    let watcher = Arc::clone(&stop);
    // Nothing more comes on stdin: its end (the coordinator closed it, or is gone) is the
    // request to stop.
    std::thread::spawn(move || {
        let mut rest = String::new();
        while std::io::stdin()
            .lock()
            .read_line(&mut rest)
            .is_ok_and(|n| n > 0)
        {
            rest.clear();
        }
        watcher.store(true, Ordering::Relaxed);
    });
    let mut sink = Stream {
        out: std::io::BufWriter::new(std::io::stdout().lock()),
        write_error: None,
        checkpoints: run
            .checkpoint_every
            .map(|every| (every, run.resume.as_ref().map_or(0, |r| r.step), run.steps)),
    };
    let result = reference::run_elements_with_events(
        participants,
        elements,
        params,
        &mut sink,
        &stop,
        &run.events,
        run.resume.as_ref(),
    );
    if let Some(e) = sink.write_error.take() {
        return Err(ServeError::Write(e));
    }
    sink.send(&Reply::End(End::from_result(&result)))
        .and_then(|()| sink.out.flush())
        .map_err(ServeError::Write)?;
    match result {
        Ok(_) => Ok(()),
        Err(e) => Err(ServeError::Run(e)),
    }
}

struct Stream<W: Write> {
    out: W,
    write_error: Option<std::io::Error>,
    /// `--checkpoint-every`: every, the first step (a resumed run's) and the last.
    checkpoints: Option<(u64, u64, u64)>,
}

impl<W: Write> Stream<W> {
    fn send(&mut self, reply: &Reply) -> std::io::Result<()> {
        writeln!(self.out, "{}", reply.to_line())
    }

    /// Keeps a write error for [`serve`] and gives the sink its text.
    fn remember(&mut self, e: std::io::Error) -> SinkError {
        let text = SinkError::from(e.to_string());
        self.write_error = Some(e);
        text
    }
}

impl<W: Write> RecordSink for Stream<W> {
    fn begin(&mut self, layout: &Layout) -> Result<(), SinkError> {
        let shapes = layout.shapes.clone();
        self.send(&Reply::Begin { shapes })
            .and_then(|()| self.out.flush())
            .map_err(|e| self.remember(e))
    }

    fn record(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), SinkError> {
        // The wire form directly: one allocation per row, no intermediate domain value.
        let reply = crate::wire::in_process::Reply::Row {
            step,
            t: t.to_bits(),
            values: values.iter().map(|v| v.to_bits()).collect(),
        };
        writeln!(self.out, "{}", crate::wire::line(&reply)).map_err(|e| self.remember(e))
    }

    fn element_event(&mut self, t: f64, participant: usize) {
        // A write error here shows again at the next row or the end line.
        if let Err(e) = self.send(&Reply::Event { t, participant }) {
            self.write_error.get_or_insert(e);
        }
    }

    fn attempt(&mut self, attempt: &cosync_core::step_control::Attempted) {
        if let Err(e) = self.send(&Reply::Attempt(*attempt)) {
            self.write_error.get_or_insert(e);
        }
    }

    fn step_stats(&mut self, stats: &cosync_core::step_control::StepStats) {
        if let Err(e) = self.send(&Reply::Steps(*stats)) {
            self.write_error.get_or_insert(e);
        }
    }

    fn carried(&mut self, step: u64, carried: &cosync_core::step_control::Carried) {
        if !self.wants_discrete_state(step) {
            return;
        }
        let reply = Reply::Carried {
            step,
            carried: *carried,
        };
        if let Err(e) = self.send(&reply) {
            self.write_error.get_or_insert(e);
        }
    }

    fn wants_discrete_state(&self, step: u64) -> bool {
        self.checkpoints.is_some_and(|(every, first, last)| {
            step > first && step <= last && step.is_multiple_of(every)
        })
    }

    fn discrete_state(
        &mut self,
        step: u64,
        participant: usize,
        bytes: &[u8],
    ) -> Result<(), SinkError> {
        let reply = Reply::State {
            step,
            participant,
            bytes: bytes.to_vec(),
        };
        self.send(&reply).map_err(|e| self.remember(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An adaptive run's attempts and counters cross the pipe bit for bit, so the in-process
    /// run of custom plants writes the multi-process run's steps.csv and `end.adaptive`.
    #[test]
    fn attempts_and_step_counters_round_trip() {
        use cosync_core::step_control::{Attempted, StepStats};
        let attempt = Reply::Attempt(Attempted {
            t: 0.1 + 0.2,
            h: 1e-300,
            error: f64::NAN,
            accepted: false,
        });
        let Reply::Attempt(back) = Reply::from_line(&attempt.to_line()).unwrap() else {
            panic!("{}", attempt.to_line());
        };
        assert_eq!(back.t.to_bits(), (0.1f64 + 0.2).to_bits());
        assert_eq!(back.h.to_bits(), 1e-300f64.to_bits());
        assert!(back.error.is_nan() && !back.accepted);
        let stats = StepStats {
            accepted: 51,
            rejected: 3,
            h_smallest: 0.0018588545598265949,
            h_largest: f64::INFINITY,
        };
        let line = Reply::Steps(stats).to_line();
        assert_eq!(Reply::from_line(&line).unwrap(), Reply::Steps(stats));
    }

    #[test]
    fn replies_carry_every_f64_bit_for_bit() {
        let values = vec![0.1 + 0.2, -0.0, f64::MIN_POSITIVE / 3.0, 1e300, f64::NAN];
        let row = Reply::Row {
            step: 7,
            t: 0.07,
            values: values.clone(),
        };
        let Reply::Row {
            values: back, t, ..
        } = Reply::from_line(&row.to_line()).unwrap()
        else {
            panic!("{}", row.to_line());
        };
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&values));
        assert_eq!(t.to_bits(), 0.07f64.to_bits());
        let end = End::NonFinite {
            participant: "node1".into(),
            variable: "x1".into(),
            value: f64::INFINITY,
            step: 3,
            stage: 2,
            t: 0.035,
        };
        let Reply::End(back) = Reply::from_line(&Reply::End(end.clone()).to_line()).unwrap() else {
            panic!("not an end");
        };
        assert_eq!(back, end);
        let e = end.into_result().unwrap_err();
        assert_eq!(
            e.to_string(),
            "node1: x1 is inf at step 3 (t = 0.035), stage 2"
        );
    }

    #[test]
    fn an_agent_configuration_is_not_a_request() {
        assert!(Request::parse(r#"{"protocol":1,"run":{}}"#).is_none());
        assert!(Request::parse("not json").is_none());
        let other = Request::parse(r#"{"protocol":99,"in_process":{}}"#).unwrap();
        assert!(other.unwrap_err().to_string().contains("protocol 99"));
        let request = Request::new(
            &[],
            RunParams {
                h: 0.1 + 0.2,
                steps: 3,
                record_every: 1,
                method: cosync_core::method::Method::default(),
                control: None,
            },
        );
        assert_eq!(
            Request::parse(&request.to_line()).unwrap().unwrap(),
            request
        );
    }
}
