//! The coordinator's one error type and the one place that turns it into an exit code and a
//! message (ripgrep's shape: `main` returns `ExitCode`, every subcommand returns
//! `Result<Outcome, Error>`, [`report`] prints).
//!
//! Exit codes (docs/failures.md): 0 success, 1 the run failed (results so far are kept) or a
//! command's answer is "no", 2 bad input (nothing was run), 130 interrupted.

use std::process::ExitCode;

use crate::results_dir::DirError;

/// Exit code: the run failed, results so far are kept; or `check`/`check-agent` answered no.
pub const EXIT_FAILED: u8 = 1;
/// Exit code: bad input, nothing was run.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code: interrupted by Ctrl-C, SIGTERM or SIGHUP.
pub const EXIT_INTERRUPTED: u8 = 130;

/// What a subcommand that did its job ends with.
#[derive(Debug)]
pub enum Outcome {
    /// Exit 0; nothing more to say.
    Success,
    /// A run that completed (exit 0): what it has to say at the end.
    Ran(Box<RunEnd>),
    /// Exit 0 with a report for stdout, printed as it is (`check` when every hypothesis
    /// holds, `check-agent`'s closing `pass:` line).
    Report(String),
    /// A subcommand that printed its own report and chose its exit code: `bench` (1: records
    /// differ from the in-process run).
    Code(u8),
}

/// How a run that started ended: what [`report`] prints after it (every message and stream
/// exactly as `coordinator run` printed them before this type existed).
#[derive(Debug, Clone, PartialEq)]
pub struct RunEnd {
    /// Errors that came after the run's end and did not change its exit code (writing the
    /// final summary, plotting), printed first as `error: …` lines.
    pub late_errors: Vec<String>,
    /// Completed: the summary line for stdout (`None` with `-q`). Failed: the error.
    /// Interrupted: the message of the round that was cut short, if any.
    pub message: Option<String>,
    /// `the run failed after …` / `interrupted after …`: steps done, of how many, the time
    /// reached and what was kept.
    pub steps_done: u64,
    pub steps: u64,
    pub t_done: f64,
    pub kept: String,
}

impl RunEnd {
    /// `after 1052 of 2000000 steps (t = 10.52): <kept>`.
    fn after(&self) -> String {
        format!(
            "after {} of {} steps (t = {}): {}",
            self.steps_done,
            self.steps,
            cosync_core::record::human_time(self.t_done),
            self.kept
        )
    }
}

/// Everything that makes a coordinator command end with a non-zero exit code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A topology that cannot be read or parsed (exit 2).
    #[error(transparent)]
    Load(#[from] crate::load::LoadError),
    /// A `--set` or `--seed` override that cannot be applied (exit 2).
    #[error(transparent)]
    Override(#[from] crate::overrides::OverrideError),
    /// A custom agent's command that is not found or not executable (exit 2).
    #[error(transparent)]
    Command(#[from] crate::find::CommandError),
    /// The output directory cannot be used: it is a file, is taken by another run, or cannot
    /// be prepared (exit 2; nothing of this run is left in it).
    #[error(transparent)]
    Dir(#[from] DirError),
    /// More participants than a multi-process run takes (exit 2).
    #[error(transparent)]
    TooManyParticipants(#[from] crate::run::TooManyParticipants),
    /// An output directory that cannot be one: `--out`, `simulation.output_dir` or the
    /// default, named in the message (exit 2).
    #[error(transparent)]
    OutDir(#[from] crate::run::OutDirError),
    /// A feedthrough cycle, located at the custom agent that closes it (exit 2).
    #[error(transparent)]
    Loop(#[from] crate::run::LoopError),
    /// The in-process run refused before it ran (a custom agent, a loop; exit 2).
    #[error(transparent)]
    Reference(cosync_core::reference::RunError),
    /// The multi-process run refused before it ran (found while starting the participants:
    /// an agent's hello that does not fit, a loop of declared feedthrough; exit 2).
    #[error("{0}")]
    Refused(String),
    /// The run started and failed; what was recorded until then is kept (exit 1).
    #[error("{}", .0.message.as_deref().unwrap_or_default())]
    RunFailed(Box<RunEnd>),
    /// `[[event]]`s that cannot be run: a `set` that does not apply, a change of a custom
    /// agent or of a participant's shape (exit 2).
    #[error(transparent)]
    Events(#[from] crate::events::EventError),
    /// `--resume` of a checkpoint that is not this run's, or damaged (exit 2).
    #[error(transparent)]
    Resume(#[from] crate::checkpoint::ResumeError),
    /// The run was interrupted (exit 130).
    #[error("interrupted {}", .0.after())]
    Interrupted(Box<RunEnd>),
    /// `bench`: bad input (exit 2) or a case that failed (exit 1).
    #[error(transparent)]
    Bench(#[from] crate::bench::BenchError),
    /// `plot`: options that do not fit the run, or no trajectory (exit 2), or the figures
    /// could not be drawn (exit 1).
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    /// `check`: a hypothesis of the covering result fails, or no result covers the
    /// controllers (exit 1). The report, printed on stdout as it is, says which.
    #[error("a hypothesis fails")]
    HypothesisFails { report: String },
    /// `check-agent`: bad usage (exit 2).
    #[error(transparent)]
    CheckAgentUsage(#[from] crate::check_agent::UsageError),
    /// `check-agent`: the agent does not follow the protocol (exit 1); its report on stdout
    /// ends with the failure.
    #[error(transparent)]
    AgentFails(crate::check_agent::CheckError),
    /// The hidden floor participant failed (exit 2 for bad arguments, else 1).
    #[error(transparent)]
    FloorParticipant(#[from] FloorParticipantError),
}

/// Why a floor participant (`coordinator __floor-participant`) stopped; its stderr line has
/// no `error:` prefix, and losing its coordinator says nothing (bench notices).
#[derive(Debug, thiserror::Error)]
pub enum FloorParticipantError {
    #[error("floor participant: bad arguments")]
    BadArguments,
    #[error("floor participant: {0}")]
    Barrier(#[from] cosync_runtime::barrier::OpenError),
    /// A round that did not come (the coordinator is gone or stopped the run).
    #[error("")]
    Lost,
}

impl Error {
    /// The exit code of this error: the one mapping from errors to codes.
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Load(_)
            | Self::Override(_)
            | Self::Command(_)
            | Self::Dir(_)
            | Self::TooManyParticipants(_)
            | Self::OutDir(_)
            | Self::Loop(_)
            | Self::Reference(_)
            | Self::Refused(_)
            | Self::Events(_)
            | Self::Resume(_) => EXIT_BAD_INPUT,
            Self::RunFailed(_) => EXIT_FAILED,
            Self::Interrupted(_) => EXIT_INTERRUPTED,
            Self::Bench(e) if e.is_bad_input() => EXIT_BAD_INPUT,
            Self::Bench(_) => EXIT_FAILED,
            Self::Plot(crate::plot::PlotError::Failed(_)) => EXIT_FAILED,
            Self::Plot(_) => EXIT_BAD_INPUT,
            Self::HypothesisFails { .. } | Self::AgentFails(_) => EXIT_FAILED,
            Self::CheckAgentUsage(_) => EXIT_BAD_INPUT,
            Self::FloorParticipant(FloorParticipantError::BadArguments) => EXIT_BAD_INPUT,
            Self::FloorParticipant(_) => EXIT_FAILED,
        }
    }

    /// The lines to print on stderr, in order.
    pub fn lines(&self) -> Vec<String> {
        match self {
            Self::RunFailed(end) => {
                let mut lines = late(end);
                lines.push(format!(
                    "error: {}",
                    end.message.as_deref().unwrap_or_default()
                ));
                lines.push(format!("the run failed {}", end.after()));
                lines
            }
            Self::Interrupted(end) => {
                let mut lines = late(end);
                lines.extend(end.message.clone());
                lines.push(format!("interrupted {}", end.after()));
                lines
            }
            // Their words are on stdout.
            Self::HypothesisFails { .. } | Self::AgentFails(_) => Vec::new(),
            Self::FloorParticipant(FloorParticipantError::Lost) => Vec::new(),
            Self::FloorParticipant(e) => vec![e.to_string()],
            e => vec![format!("error: {e}")],
        }
    }

    /// What to print on stdout, as it is, before the stderr lines.
    pub fn stdout(&self) -> String {
        match self {
            Self::HypothesisFails { report } => report.clone(),
            Self::AgentFails(why) => format!(
                "  FAIL  {why}\nfail: the agent does not follow protocol {} (see above)\n",
                cosync_runtime::protocol::PROTOCOL_VERSION
            ),
            _ => String::new(),
        }
    }
}

fn late(end: &RunEnd) -> Vec<String> {
    end.late_errors
        .iter()
        .map(|e| format!("error: {e}"))
        .collect()
}

/// What an outcome prints: (stdout lines, stderr lines), and its exit code.
pub fn outcome_lines(outcome: &Outcome) -> (Vec<String>, Vec<String>, u8) {
    match outcome {
        Outcome::Success | Outcome::Report(_) => (Vec::new(), Vec::new(), 0),
        Outcome::Code(c) => (Vec::new(), Vec::new(), *c),
        Outcome::Ran(end) => (end.message.iter().cloned().collect(), late(end), 0),
    }
}

/// The one place that prints a command's ending and turns it into the process's exit code.
pub fn report(result: Result<Outcome, Error>) -> ExitCode {
    let (text, out, err, code) = match &result {
        Ok(o) => {
            let (out, err, code) = outcome_lines(o);
            let text = match o {
                Outcome::Report(text) => text.clone(),
                _ => String::new(),
            };
            (text, out, err, code)
        }
        Err(e) => (e.stdout(), Vec::new(), e.lines(), e.exit_code()),
    };
    print!("{}", printable(&text));
    // A completed run's late errors came before its summary line.
    for line in err {
        eprintln!("{}", printable(&line));
    }
    for line in out {
        println!("{}", printable(&line));
    }
    ExitCode::from(code)
}

/// `text` safe for a terminal: control characters other than line ends and tabs, and the
/// Unicode bidirectional controls (which make `node\u{202e}1` display reversed, so a
/// message could show another name than the one it means), written as `\u{…}` escapes.
/// Names come from files, so every message goes through this before it is printed.
pub fn printable(text: &str) -> std::borrow::Cow<'_, str> {
    let hidden = |c: char| {
        (c.is_control() && c != '\n' && c != '\t')
            || matches!(c, '\u{061c}' | '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
    };
    if !text.chars().any(hidden) {
        return std::borrow::Cow::Borrowed(text);
    }
    std::borrow::Cow::Owned(
        text.chars()
            .map(|c| {
                if hidden(c) {
                    format!("\\u{{{:04x}}}", c as u32)
                } else {
                    c.to_string()
                }
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bidi_and_control_characters_are_printed_escaped() {
        assert_eq!(printable("node1 fine\n\tok"), "node1 fine\n\tok");
        assert_eq!(
            printable("node\u{202e}1\u{1b}[2J"),
            "node\\u{202e}1\\u{001b}[2J"
        );
    }

    fn end(message: Option<&str>) -> Box<RunEnd> {
        Box::new(RunEnd {
            late_errors: vec!["plotting out: boom".into()],
            message: message.map(str::to_string),
            steps_done: 1052,
            steps: 2_000_000,
            t_done: 10.52,
            kept: "11 records up to t = 10 are in out".into(),
        })
    }

    #[test]
    fn a_failed_run_prints_its_error_then_where_it_stopped() {
        let e = Error::RunFailed(end(Some("node3 died")));
        assert_eq!(e.exit_code(), EXIT_FAILED);
        assert_eq!(
            e.lines(),
            [
                "error: plotting out: boom",
                "error: node3 died",
                "the run failed after 1052 of 2000000 steps (t = 10.52): 11 records up to t = 10 are in out"
            ]
        );
    }

    #[test]
    fn an_interrupted_run_has_no_error_prefix() {
        let e = Error::Interrupted(end(None));
        assert_eq!(e.exit_code(), EXIT_INTERRUPTED);
        assert_eq!(
            e.lines()[1..],
            [
                "interrupted after 1052 of 2000000 steps (t = 10.52): 11 records up to t = 10 are in out"
            ]
        );
        let e = Error::Interrupted(end(Some("timeout after 0.5 s")));
        assert_eq!(e.lines()[1], "timeout after 0.5 s");
    }

    #[test]
    fn bad_input_is_exit_2_with_one_error_line() {
        let e = Error::OutDir(crate::run::OutDirError::Out {
            why: "out is a file".into(),
        });
        assert_eq!(e.exit_code(), EXIT_BAD_INPUT);
        assert_eq!(e.lines(), ["error: --out: out is a file"]);
        let e = Error::Reference(cosync_core::reference::RunError::CustomAgent {
            participant: "node1".into(),
        });
        assert_eq!(e.exit_code(), EXIT_BAD_INPUT);
        assert_eq!(
            e.lines(),
            ["error: node1 is a custom agent: in-process runs need built-in models"]
        );
        let p = Error::Plot(crate::plot::PlotError::BadInput("--t-range".into()));
        assert_eq!(p.exit_code(), EXIT_BAD_INPUT);
        let p = Error::Plot(crate::plot::PlotError::Failed(anyhow::anyhow!("x")));
        assert_eq!(p.exit_code(), EXIT_FAILED);
    }

    #[test]
    fn a_completed_run_prints_late_errors_on_stderr_and_its_line_on_stdout() {
        let (out, err, code) = outcome_lines(&Outcome::Ran(end(Some("fig2-left: done"))));
        assert_eq!((out, code), (vec!["fig2-left: done".to_string()], 0));
        assert_eq!(err, ["error: plotting out: boom"]);
    }

    #[test]
    fn check_check_agent_and_floor_end_here_with_their_old_streams_and_codes() {
        let e = Error::HypothesisFails {
            report: "report\n".into(),
        };
        assert_eq!(
            (e.exit_code(), e.stdout(), e.lines()),
            (1, "report\n".into(), vec![])
        );
        let e = Error::AgentFails(crate::check_agent::CheckError::Records(
            crate::check_agent::RecordsError::None,
        ));
        assert_eq!(e.exit_code(), EXIT_FAILED);
        assert_eq!(
            e.stdout(),
            "  FAIL  records: none\nfail: the agent does not follow protocol 1 (see above)\n"
        );
        let e = Error::from(crate::check_agent::UsageError::Timeout);
        assert_eq!(e.exit_code(), EXIT_BAD_INPUT);
        assert_eq!(
            e.lines(),
            ["error: --timeout: expected a number of seconds > 0"]
        );
        let e = Error::from(FloorParticipantError::BadArguments);
        assert_eq!(e.exit_code(), EXIT_BAD_INPUT);
        assert_eq!(e.lines(), ["floor participant: bad arguments"]);
        let e = Error::from(FloorParticipantError::Lost);
        assert_eq!((e.exit_code(), e.lines()), (EXIT_FAILED, vec![]));
    }
}
