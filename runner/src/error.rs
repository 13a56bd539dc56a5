//! The error of the run orchestration (`run`, `check`, and the library API) and
//! what a command that did its job ends with. Each error says its exit code
//! ([`ExitStatus`]) and the lines it prints; the `coordinator` prints them.
//!
//! Exit codes (docs/failures.md): 0 success, 1 the run failed (results so far are kept) or a
//! command's answer is "no", 2 bad input (nothing was run), 130 interrupted.

pub use cosync_core::exit::{EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, ExitStatus};
use cosync_results::results_dir::DirError;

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
/// in the words and streams that tests and scripts read, so the wording is part of the CLI).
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
    TooManyParticipants(#[from] TooManyParticipants),
    /// An output directory that cannot be one: `--out`, `simulation.output_dir` or the
    /// default, named in the message (exit 2).
    #[error(transparent)]
    OutDir(#[from] OutDirError),
    /// A feedthrough cycle, located at the custom agent that closes it (exit 2).
    #[error(transparent)]
    Loop(#[from] LoopError),
    /// The in-process run refused before it ran (a custom agent, a loop; exit 2).
    #[error(transparent)]
    Reference(cosync_core::reference::RunError),
    /// The multi-process run refused before it ran (found while starting the participants:
    /// an agent's hello that does not fit, a loop of declared feedthrough; exit 2).
    #[error(transparent)]
    Refused(#[from] crate::drive::Refusal),
    /// `--host` overrides that do not fit the topology, or a placement on other hosts
    /// without the multi-host layer (exit 2).
    #[error(transparent)]
    Placement(#[from] crate::placement::PlacementError),
    /// An in-process run of custom plants that cannot start (exit 2).
    #[error(transparent)]
    InProcessCustom(#[from] crate::in_process_custom::StartError),
    /// `--checkpoint-every` that is no multiple of the recording interval (exit 2).
    #[error(
        "--checkpoint-every {every}: expected a multiple of the recording interval {record_every} (a checkpoint is taken from a recorded row)"
    )]
    CheckpointEvery { every: u64, record_every: u64 },
    /// A resumed dense-output run's checkpoints must be rows its steps end on (exit 2).
    #[error(
        "--checkpoint-every {every}: the checkpoint resumed from comes from a run whose steps end every {landing} steps (its --checkpoint-every); expected a multiple of {landing}"
    )]
    CheckpointLanding { every: u64, landing: u64 },
    /// Checkpoints of a run with a delay block, whose history is not part of a
    /// checkpoint (exit 2).
    #[error(
        "{at}: block `{block}`: a delay's history of past inputs is not saved in a checkpoint, so --checkpoint-every and --resume cannot be used with a delay block; expected a run without them"
    )]
    DelayCheckpoint { block: String, at: String },
    /// Checkpoints of a run with a Co-Simulation FMU block, whose FMU keeps an internal state
    /// a checkpoint does not hold (exit 2).
    #[error(
        "{at}: block `{block}`: a Co-Simulation FMU keeps an internal state that is not saved in a checkpoint, so --checkpoint-every and --resume cannot be used with it; expected a run without them, or a Model Exchange FMU"
    )]
    CoSimulationCheckpoint { block: String, at: String },
    /// An override (or a `set` event) of a scenario built in code, which has no topology
    /// text to edit (exit 2).
    #[error(
        "{what}: a topology built in code has no text to override: change the `Topology` value instead"
    )]
    NoText { what: String },
    /// The temporary directory of a run without a results directory (exit 2).
    #[error("creating a temporary directory for the run: {source}")]
    Temporary { source: std::io::Error },
    /// The FMU plants of a topology that cannot be read (exit 2).
    #[cfg(feature = "fmi")]
    #[error(transparent)]
    Fmu(#[from] crate::check_fmu::FmuCheckError),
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
    /// `check`: a hypothesis of the covering result fails, or no result covers the
    /// controllers (exit 1). The report, printed on stdout as it is, says which.
    #[error("a hypothesis fails")]
    HypothesisFails { report: String },
}

/// A multi-process run of more than [`crate::limits::MAX_PARTICIPANTS`] participants (exit code 2).
#[derive(Debug, thiserror::Error, PartialEq)]
#[error(
    "{at}: graph.nodes: the network has {} participants ({plants} plants, {exosystems} exosystems, {edges} edge elements), more than a multi-process run supports (expected at most {} participants; `--in-process` has no such limit)",
    plants + exosystems + edges,
    crate::limits::MAX_PARTICIPANTS
)]
pub struct TooManyParticipants {
    /// `FILE:LINE:COLUMN` of `graph.nodes`.
    pub at: String,
    pub plants: usize,
    pub exosystems: usize,
    pub edges: usize,
}

/// An algebraic loop refused before anything ran (exit code 2), located at the `command` of
/// the first custom agent on the cycle that declares `feedthrough = true` (only custom agents
/// can close one: no built-in plant feeds its inputs through).
#[derive(Debug, thiserror::Error, PartialEq)]
pub struct LoopError {
    pub cycle: cosync_core::schedule::AlgebraicLoop,
    /// The custom agent that closes the loop: its name and its `command`'s location.
    pub closed_by: Option<(String, String)>,
    /// Else the first block on the cycle that feeds its input through.
    pub block: Option<String>,
}

impl LoopError {
    /// Locates a feedthrough cycle refused by [`crate::drive::precheck`]: at the first custom
    /// agent on it that declares feedthrough, else at its first feedthrough block.
    pub fn locate(
        network: &cosync_core::network::Network,
        cycle: cosync_core::schedule::AlgebraicLoop,
    ) -> Self {
        use cosync_core::network::ElementConfig;
        let on_cycle = |name: &String| cycle.cycle.contains(name);
        let closed_by = network.participants.iter().find_map(|p| match &p.element {
            ElementConfig::Custom(c) if c.feedthrough && on_cycle(&p.name) => {
                Some((p.name.clone(), c.location.to_string()))
            }
            _ => None,
        });
        let block = if closed_by.is_some() {
            None
        } else {
            cycle.cycle.iter().find_map(|name| {
                network.participants.iter().find_map(|p| match &p.element {
                    ElementConfig::Block(b) if &p.name == name && b.block.feedthrough() => {
                        Some(p.name.clone())
                    }
                    _ => None,
                })
            })
        };
        Self {
            cycle,
            closed_by,
            block,
        }
    }
}

impl std::fmt::Display for LoopError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let (None, Some(name)) = (&self.closed_by, &self.block) {
            return write!(
                f,
                "block `{name}`: {} (gain, sum and saturation blocks feed their input through; expected a lag or a delay on the cycle)",
                self.cycle
            );
        }
        match &self.closed_by {
            Some((name, location)) => write!(
                f,
                "{location}: feedthrough: {} ({name} is this custom agent, declared with `feedthrough = true`; expected feedthrough declarations without a cycle: declare `feedthrough = false` where an agent's outputs depend on its state only)",
                self.cycle
            ),
            None => write!(f, "{}", self.cycle),
        }
    }
}

/// Why an existing path cannot hold a run's results.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum OutProblem {
    #[error("{} is in {}, the shared-memory directory of cosync runs, which runs clean up (expected a results directory elsewhere)", out.display(), shm.display())]
    InShm {
        out: std::path::PathBuf,
        shm: std::path::PathBuf,
    },
    #[error(transparent)]
    File(cosync_results::results_dir::NotADirectory),
}

/// An output directory that cannot be one (exit code 2), named by where it came from.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum OutDirError {
    /// `--out` spelled as no directory of its own can be (`/`, empty, ending in `..`).
    #[error("--out {:?}: {why}", out.to_string_lossy())]
    Spelling {
        out: std::path::PathBuf,
        why: String,
    },
    /// `--out` names a file.
    #[error("--out: {why}")]
    Out { why: OutProblem },
    /// The topology's `simulation.output_dir` names a file; `at` is its FILE:LINE:COLUMN.
    #[error("{at}: simulation.output_dir: {why}; or give the run another directory with --out")]
    OutputDir { at: String, why: OutProblem },
    /// The default `results/<name>` is a file.
    #[error(
        "{why} (the default output directory of topology `{name}`); give the run another directory with --out"
    )]
    Default { why: OutProblem, name: String },
}

impl ExitStatus for Error {
    fn exit_code(&self) -> u8 {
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
            | Self::Placement(_)
            | Self::InProcessCustom(_)
            | Self::CheckpointEvery { .. }
            | Self::CheckpointLanding { .. }
            | Self::DelayCheckpoint { .. }
            | Self::CoSimulationCheckpoint { .. }
            | Self::NoText { .. }
            | Self::Temporary { .. }
            | Self::Events(_)
            | Self::Resume(_) => EXIT_BAD_INPUT,
            #[cfg(feature = "fmi")]
            Self::Fmu(_) => EXIT_BAD_INPUT,
            Self::RunFailed(_) => EXIT_FAILED,
            Self::Interrupted(_) => EXIT_INTERRUPTED,
            Self::HypothesisFails { .. } => EXIT_FAILED,
        }
    }
}

impl Error {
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
            Self::HypothesisFails { .. } => Vec::new(),
            e => vec![format!("error: {e}")],
        }
    }

    /// What to print on stdout, as it is, before the stderr lines.
    pub fn stdout(&self) -> String {
        match self {
            Self::HypothesisFails { report } => report.clone(),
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

#[cfg(test)]
mod tests {
    use super::*;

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
        let e = Error::OutDir(OutDirError::Out {
            why: OutProblem::File(cosync_results::results_dir::NotADirectory { out: "out".into() }),
        });
        assert_eq!(e.exit_code(), EXIT_BAD_INPUT);
        assert_eq!(
            e.lines(),
            [
                "error: --out: out is a file, not a directory (expected a directory for the results, or a path that does not exist yet)"
            ]
        );
        let e = Error::Reference(cosync_core::reference::RunError::CustomAgent {
            participant: "node1".into(),
        });
        assert_eq!(e.exit_code(), EXIT_BAD_INPUT);
        assert_eq!(
            e.lines(),
            ["error: node1 is a custom agent: in-process runs need built-in models"]
        );
    }

    #[test]
    fn a_completed_run_prints_late_errors_on_stderr_and_its_line_on_stdout() {
        let (out, err, code) = outcome_lines(&Outcome::Ran(end(Some("fig2-left: done"))));
        assert_eq!((out, code), (vec!["fig2-left: done".to_string()], 0));
        assert_eq!(err, ["error: plotting out: boom"]);
    }

    #[test]
    fn check_ends_here_with_its_old_streams_and_codes() {
        let e = Error::HypothesisFails {
            report: "report\n".into(),
        };
        assert_eq!(
            (e.exit_code(), e.stdout(), e.lines()),
            (1, "report\n".into(), vec![])
        );
    }
}
