//! Running a co-simulation from code: what `coordinator run`, `check` and `sweep` do, as
//! functions that print nothing, never exit the process and return typed values.
//!
//! A [`Scenario`] is a validated topology — read from a file, parsed from a string, or built
//! in code — with its overrides (`--set`, `--seed`) applied. [`run`] runs it multi-process or
//! in-process ([`RunOptions`]), writing the usual results directory or none ([`Output`]),
//! telling an [`Observer`] its messages and every recorded row, stopping at the next step
//! boundary when its [`Cancel`] is triggered, and returning the summary and, on request, the
//! recorded trajectory ([`RunReport`]). [`check`] judges a scenario against the paper's
//! hypotheses; [`crate::sweep::sweep`] runs the cartesian product of overrides.
//!
//! ```
//! use cosync_runner::{Mode, Observer, Output, RunOptions, Scenario, Status};
//!
//! // The paper's Fig. 2 left scenario, 20 steps, integrated in this process, no files.
//! let scenario = Scenario::builtin()
//!     .with_overrides(["simulation.t_end=0.2"], Some(7))?;
//! let options = RunOptions {
//!     mode: Mode::InProcess,
//!     output: Output::None,
//!     keep_trajectory: true,
//!     ..RunOptions::default()
//! };
//! struct Rows(u64);
//! impl Observer for Rows {
//!     fn row(&mut self, _step: u64, _t: f64, _values: &[f64]) {
//!         self.0 += 1;
//!     }
//! }
//! let mut rows = Rows(0);
//! let report = cosync_runner::run(&scenario, &options, &mut rows)?;
//! assert_eq!(report.summary.status, Status::Completed);
//! assert_eq!(report.summary.seed, 7);
//! let trajectory = report.trajectory.expect("kept");
//! assert_eq!(trajectory.columns[0], "t");
//! assert_eq!(trajectory.rows.len() as u64, rows.0);
//! # Ok::<(), cosync_runner::Error>(())
//! ```

use std::path::{Path, PathBuf};

use cosync_core::topology::Topology;
use cosync_runtime::plane::DataPlaneKind;

pub use crate::cancel::Cancel;
use crate::error::Error;
use crate::load::Source;
use crate::overrides::Set;
use crate::placement::HostOverride;

pub use cosync_results::summary::{Mode, Status, Summary};

/// A validated topology with its overrides applied: what a run, a check or a sweep case runs.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub(crate) source: Source,
    pub(crate) sets: Vec<Set>,
    pub(crate) topology: Topology,
    /// Built in code: there is no text to apply overrides or `set` events to.
    pub(crate) from_code: bool,
}

impl Scenario {
    /// Reads and validates the topology file at `path` (at most 16 MiB, or
    /// `COSYNC_MAX_TOPOLOGY_BYTES`).
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, Error> {
        Self::read(Some(path.as_ref()), None, Vec::new())
    }

    /// Reads `path` (the paper's Fig. 2 left scenario when `None`), refusing files larger
    /// than `max_bytes` (`None`: 16 MiB, or `COSYNC_MAX_TOPOLOGY_BYTES`), and validates it
    /// with `sets` applied (as `coordinator run` does: a `--set` may repair the file).
    pub fn read(
        path: Option<&Path>,
        max_bytes: Option<u64>,
        sets: Vec<Set>,
    ) -> Result<Self, Error> {
        Self::from_source(Source::read(path, max_bytes)?, sets)
    }

    /// Parses and validates a topology's text; `name` is what messages call it (as a file
    /// name), and relative `command` paths resolve from the working directory.
    pub fn from_text(text: &str, name: &str) -> Result<Self, Error> {
        let source = Source {
            name: name.to_string(),
            text: text.to_string(),
            base: None,
        };
        Self::from_source(source, Vec::new())
    }

    /// The paper's Fig. 2 left scenario, the topology `coordinator run` runs without a file.
    pub fn builtin() -> Self {
        Self::read(None, None, Vec::new()).expect("the embedded default topology is valid")
    }

    /// A topology built (or changed) in code. Overrides and `set` events edit a topology's
    /// text, so this scenario takes neither: change the value itself instead.
    pub fn from_topology(topology: Topology) -> Self {
        Self {
            source: Source {
                name: topology.name.clone(),
                text: String::new(),
                base: None,
            },
            sets: Vec::new(),
            topology,
            from_code: true,
        }
    }

    fn from_source(source: Source, sets: Vec<Set>) -> Result<Self, Error> {
        let topology = crate::overrides::parse(&source, &sets)?;
        Ok(Self {
            source,
            sets,
            topology,
            from_code: false,
        })
    }

    /// Applies `seed` (as `--seed`: the seed of the uniform initial states), then every
    /// `KEY.PATH=VALUE` (as `--set`, in order) to the topology's text and validates it again.
    pub fn with_overrides<S: AsRef<str>>(
        self,
        sets: impl IntoIterator<Item = S>,
        seed: Option<u64>,
    ) -> Result<Self, Error> {
        let mut all: Vec<Set> = seed.map(Set::seed).into_iter().collect();
        for s in sets {
            all.push(Set::parse(s.as_ref())?);
        }
        self.with_sets(all)
    }

    /// Applies parsed overrides ([`Set::parse`], [`Set::seed`]), in order, after those
    /// applied already.
    pub fn with_sets(mut self, sets: Vec<Set>) -> Result<Self, Error> {
        if sets.is_empty() {
            return Ok(self);
        }
        if self.from_code {
            return Err(Error::NoText {
                what: sets[0].origin.clone(),
            });
        }
        self.sets.extend(sets);
        self.topology = crate::overrides::parse(&self.source, &self.sets)?;
        Ok(self)
    }

    /// The validated topology, overrides applied.
    pub fn topology(&self) -> &Topology {
        &self.topology
    }

    /// The overrides applied, in order.
    pub fn sets(&self) -> &[Set] {
        &self.sets
    }

    /// `FILE:LINE:COLUMN` of a key of the topology's text, for messages.
    pub(crate) fn locate_key(&self, keys: &[&str]) -> String {
        self.source.locate_key(keys)
    }
}

/// Where a run writes its results.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Output {
    /// The topology's `simulation.output_dir`, else `results/<name>` (`coordinator run`
    /// without `--out`).
    #[default]
    Default,
    /// This directory (`--out DIR`): `trajectory.csv`, `summary.json`, `lyapunov.csv` when it
    /// applies, `logs/`, as `coordinator run --out DIR` writes them.
    Dir(PathBuf),
    /// No results directory: the files go to a temporary directory removed when the run
    /// returns; keep the trajectory in memory with [`RunOptions::keep_trajectory`].
    None,
}

/// How to run a scenario; the defaults are those of `coordinator run`.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Multi-process (one process per participant, the default) or in-process.
    pub mode: Mode,
    pub output: Output,
    /// This many steps instead of `t_end / h` (`--steps`).
    pub steps: Option<u64>,
    /// Record every this many steps instead of the topology's `record_every`.
    pub record_every: Option<u64>,
    /// Seconds to wait for one stage round before a participant counts as hung.
    pub stage_timeout: Option<f64>,
    /// Write `checkpoint-<step>.bin` every this many steps (a multiple of the recording
    /// interval; docs/checkpoints.md).
    pub checkpoint_every: Option<u64>,
    /// Continue from this checkpoint (of the same topology and overrides).
    pub resume: Option<PathBuf>,
    /// Addresses of `[hosts]` entries over the topology's (`--host NAME=ENDPOINT`).
    pub hosts: Vec<HostOverride>,
    /// Draw the figures into `OUT/plots/` after the run.
    pub plot: bool,
    /// With [`RunOptions::plot`]: only these nodes' lines (`--nodes 1,3-5`).
    pub plot_nodes: Option<cosync_plots::NodeSet>,
    /// Keep every recorded row in [`RunReport::trajectory`].
    pub keep_trajectory: bool,
    /// Stops the run at the next step boundary when triggered.
    pub cancel: Option<Cancel>,
    /// Show the multi-process run's progress bar on stderr (only on a terminal, for runs of
    /// 2000 steps or more): the command line's choice, off for code.
    pub progress_bar: bool,
    /// The plane of the participants' outputs on this machine (`--data-plane`): the
    /// blackboard unless asked otherwise. A run with another host, or with an agent that
    /// cannot use the blackboard, uses publish–subscribe; the summary's `planes` says which.
    pub data_plane: DataPlaneKind,
}

/// What a run tells its caller while it goes. Every method does nothing by default.
pub trait Observer {
    /// A warning or note for the user, as `coordinator run` prints it on stderr
    /// (`warning: …`, `note: …`).
    fn message(&mut self, _line: &str) {}
    /// The run is planned and about to take its results directory and start: from here on
    /// an interrupt stops it at a step boundary (`coordinator run` installs its Ctrl-C
    /// handler here).
    fn started(&mut self) {}
    /// The trajectory's columns (`t` first), before the first row.
    fn begin(&mut self, _columns: &[String]) {}
    /// A recorded row: its step, time and values (one per column after `t`). Call
    /// [`Cancel::cancel`] from here to stop the run at the next step boundary.
    fn row(&mut self, _step: u64, _t: f64, _values: &[f64]) {}
}

/// An observer that ignores everything.
impl Observer for () {}

/// The rows a run recorded, in memory.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recorded {
    /// `t`, then `<participant>.<quantity>`, as in `trajectory.csv`'s header.
    pub columns: Vec<String>,
    /// Per recorded row: its step, its time and one value per column after `t`.
    pub rows: Vec<(u64, f64, Vec<f64>)>,
}

/// How a run that started ended: its summary (as `summary.json`), and what was kept.
#[derive(Clone, Debug)]
pub struct RunReport {
    /// `summary.status` says whether it completed, failed or was interrupted; a failure's
    /// message is in `summary.end`.
    pub summary: Summary,
    /// The results directory (`None` with [`Output::None`]).
    pub out: Option<PathBuf>,
    /// Rows in `trajectory.csv`, and the time of the last one.
    pub records_on_disk: u64,
    pub last_t: Option<f64>,
    /// Errors after the run's end that did not change how it ended (writing the final
    /// summary, plotting).
    pub late_errors: Vec<String>,
    /// The message of the round an interrupt cut short, if any.
    pub note: Option<String>,
    /// Every recorded row, with [`RunOptions::keep_trajectory`].
    pub trajectory: Option<Recorded>,
    /// With [`RunOptions::plot`]: what was drawn and what was skipped, one line each (what
    /// `coordinator run --plot` prints on stdout).
    pub plot_report: Vec<String>,
    /// The directory the run's files went to, for the summary line (`out`, or the temporary
    /// one of [`Output::None`], already removed).
    pub(crate) dir: PathBuf,
}

impl RunReport {
    pub fn status(&self) -> Status {
        self.summary.status
    }
}

/// What [`check`] found: the report `coordinator check` prints, and whether every
/// hypothesis of the covering result holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CheckReport {
    pub text: String,
    pub all_hold: bool,
}

/// Checks `scenario` against the paper's hypotheses without running it (docs/check.md),
/// with `hosts` over the topology's `[hosts]` addresses.
///
/// ```
/// let scenario = cosync_runner::Scenario::builtin();
/// let report = cosync_runner::check(&scenario, &[])?;
/// assert!(report.all_hold, "{}", report.text);
/// assert!(report.text.contains("λ2"), "{}", report.text);
/// # Ok::<(), cosync_runner::Error>(())
/// ```
pub fn check(scenario: &Scenario, hosts: &[HostOverride]) -> Result<CheckReport, Error> {
    let mut topology = scenario.topology.clone();
    crate::placement::apply_overrides(&mut topology.placement, hosts)?;
    let analysis = crate::check::analyze(&topology);
    let mut report = crate::check::render(&topology.name, &analysis);
    crate::check::insert_after_graph_line(&mut report, &crate::check::generated_lines(&topology));
    if !topology.blocks.is_empty() {
        // A feedthrough cycle through blocks is the topology's fault: found before any run.
        let network = cosync_core::network::Network::build(&topology);
        if let Err(cycle) = crate::drive::precheck(&network) {
            return Err(Error::Loop(crate::error::LoopError::locate(
                &network, cycle,
            )));
        }
        let lines = crate::check_blocks::lines(&topology);
        let text: String = lines.iter().map(|l| format!("  {l}\n")).collect();
        let at = report.find("\nresult:").map_or(report.len(), |i| i + 1);
        report.insert_str(at, &text);
    }
    #[cfg(feature = "fmi")]
    crate::check_fmu::add_to_report(&topology, &mut report)?;
    if topology.placement.is_distributed() {
        let network = cosync_core::network::Network::build(&topology);
        let hosts = crate::placement::participant_hosts(&topology, &network);
        for line in crate::placement::report(&topology, &network, &hosts) {
            report.push_str(&line);
            report.push('\n');
        }
    }
    let mut all_hold = analysis.all_hold();
    if !topology.events.is_empty() {
        // Each interval between events has its own network: its hypotheses are judged alone.
        let steps = topology.simulation.steps;
        if let Some(planned) =
            crate::events::plan(&scenario.source, &scenario.sets, &topology, steps)?
        {
            let (text, hold) = crate::events::interval_report(&planned, topology.simulation.h);
            report.push_str(&text);
            all_hold &= hold;
        }
    }
    Ok(CheckReport {
        text: report,
        all_hold,
    })
}
