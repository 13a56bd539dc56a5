//! The coordinator's error: each command's own error, and the one place that prints how a
//! command ended and turns it into the process's exit code (ripgrep's shape: `main` returns
//! `ExitCode`, every subcommand returns `Result<Outcome, Error>`, [`report`] prints). Each
//! error says its exit code itself ([`ExitStatus`]); nothing here decides one.

use std::process::ExitCode;

use cosync_bench::bench::BenchError;
use cosync_bench::floor::FloorParticipantError;
use cosync_conformance::check_agent::CheckAgentError;
use cosync_core::exit::ExitStatus;
use cosync_plots::PlotError;
pub use cosync_runner::error::Outcome;

/// Everything that makes a coordinator command end with a non-zero exit code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// `run`, `check`.
    #[error(transparent)]
    Runner(#[from] cosync_runner::error::Error),
    /// `sweep`: bad input, found before any case ran (exit 2).
    #[error(transparent)]
    Sweep(#[from] cosync_runner::sweep::SweepError),
    /// `check-fmu`: a bad FMU (exit 2), or one that cannot run as a plant (exit 1).
    #[cfg(feature = "fmi")]
    #[error(transparent)]
    CheckFmu(#[from] cosync_conformance::check_fmu::CheckFmuError),
    /// `host`: bad input (exit 2).
    #[cfg(feature = "multi-host")]
    #[error(transparent)]
    Host(#[from] cosync_multihost::host::HostError),
    /// `bench`: bad input (exit 2) or a case that failed (exit 1). Boxed: it is the largest.
    #[error(transparent)]
    Bench(Box<BenchError>),
    /// `plot`: options that do not fit the run, or no trajectory (exit 2), or the figures
    /// could not be drawn (exit 1).
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// `report`: no results in the folder (exit 2), or a file that cannot be read or
    /// written (exit 1).
    #[error(transparent)]
    Report(#[from] cosync_report::ReportError),
    /// `check-agent`: bad usage (exit 2), or the agent does not follow the protocol (exit 1).
    #[error(transparent)]
    CheckAgent(#[from] CheckAgentError),
    /// The hidden floor participant failed (exit 2 for bad arguments, else 1).
    #[error(transparent)]
    FloorParticipant(#[from] FloorParticipantError),
}

impl From<BenchError> for Error {
    fn from(e: BenchError) -> Self {
        Self::Bench(Box::new(e))
    }
}

impl ExitStatus for Error {
    fn exit_code(&self) -> u8 {
        match self {
            Self::Runner(e) => e.exit_code(),
            Self::Sweep(e) => e.exit_code(),
            #[cfg(feature = "fmi")]
            Self::CheckFmu(e) => e.exit_code(),
            #[cfg(feature = "multi-host")]
            Self::Host(e) => e.exit_code(),
            Self::Bench(e) => e.exit_code(),
            Self::Plot(e) => e.exit_code(),
            Self::Report(e) => e.exit_code(),
            Self::CheckAgent(e) => e.exit_code(),
            Self::FloorParticipant(e) => e.exit_code(),
        }
    }
}

impl Error {
    /// The lines to print on stderr, in order.
    pub fn lines(&self) -> Vec<String> {
        match self {
            Self::Runner(e) => e.lines(),
            // Their words are on stdout.
            Self::CheckAgent(CheckAgentError::Fails(..)) => Vec::new(),
            #[cfg(feature = "fmi")]
            Self::CheckFmu(cosync_conformance::check_fmu::CheckFmuError::Fails { .. }) => {
                Vec::new()
            }
            Self::FloorParticipant(FloorParticipantError::Lost) => Vec::new(),
            Self::FloorParticipant(e) => vec![e.to_string()],
            e => vec![format!("error: {e}")],
        }
    }

    /// What to print on stdout, as it is, before the stderr lines.
    pub fn stdout(&self) -> String {
        match self {
            Self::Runner(e) => e.stdout(),
            Self::CheckAgent(e) => e.stdout(),
            #[cfg(feature = "fmi")]
            Self::CheckFmu(cosync_conformance::check_fmu::CheckFmuError::Fails { report }) => {
                report.clone()
            }
            _ => String::new(),
        }
    }
}

/// The one place that prints a command's ending and turns it into the process's exit code.
pub fn report(result: Result<Outcome, Error>) -> ExitCode {
    let (text, out, err, code) = match &result {
        Ok(o) => {
            let (out, err, code) = cosync_runner::error::outcome_lines(o);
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
    use cosync_core::exit::{EXIT_BAD_INPUT, EXIT_FAILED};

    #[test]
    fn bidi_and_control_characters_are_printed_escaped() {
        assert_eq!(super::printable("node1 fine\n\tok"), "node1 fine\n\tok");
        assert_eq!(
            super::printable("node\u{202e}1\u{1b}[2J"),
            "node\\u{202e}1\\u{001b}[2J"
        );
    }

    use super::*;

    #[test]
    fn plot_errors_are_bad_input_unless_drawing_failed() {
        let p = Error::Plot(PlotError::EmptyRange {
            range: cosync_plots::TRange {
                lo: Some(2.0),
                hi: None,
            },
            path: "trajectory.csv".into(),
            first: 0.0,
            last: 1.0,
        });
        assert_eq!(p.exit_code(), EXIT_BAD_INPUT);
        let p = Error::Plot(PlotError::Failed(anyhow::anyhow!("x")));
        assert_eq!(p.exit_code(), EXIT_FAILED);
    }

    #[test]
    fn check_agent_and_floor_end_here_with_their_old_streams_and_codes() {
        use cosync_conformance::check_agent::{CheckError, RecordsError, UsageError};
        let e = Error::from(CheckAgentError::Fails(
            CheckError::Records(RecordsError::None),
            1,
        ));
        assert_eq!(e.exit_code(), EXIT_FAILED);
        assert_eq!(
            e.stdout(),
            "  FAIL  records: none\nfail: the agent does not follow protocol 1 (see above)\n"
        );
        assert!(e.lines().is_empty());
        let e = Error::from(CheckAgentError::from(UsageError::Timeout));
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
