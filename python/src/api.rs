//! `load`, `check`, `run`, `sweep` over `cosync_runner::api`: the functions `coordinator
//! run`, `check` and `sweep` call, so a run from Python writes the files and computes the
//! numbers the command line does. The Python layer (python/cosync/__init__.py) turns
//! keyword arguments into these calls and the results into NumPy arrays and dataclasses.

use std::path::PathBuf;

use cosync_runner::{Cancel, Mode, Observer, Output, RunOptions, Scenario};
use numpy::{IntoPyArray, ndarray::Array2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{bad_argument, raise};

/// Python's value of a JSON value (through `json.loads`, which reads every float of
/// serde_json's shortest form back to the same f64).
pub fn json_to_py(py: Python<'_>, v: &serde_json::Value) -> PyResult<Py<PyAny>> {
    json_text_to_py(py, &v.to_string())
}

fn json_text_to_py(py: Python<'_>, text: &str) -> PyResult<Py<PyAny>> {
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

fn runner_error(e: cosync_runner::Error) -> PyErr {
    let lines = e.lines();
    raise(&e, lines)
}

/// A validated topology with its overrides applied (`cosync.load`).
#[pyclass(name = "Scenario", module = "cosync._native", frozen)]
pub struct PyScenario {
    pub inner: Scenario,
}

#[pymethods]
impl PyScenario {
    /// The topology's `name`.
    #[getter]
    fn name(&self) -> String {
        self.inner.topology().name.clone()
    }

    /// Number of nodes.
    #[getter]
    fn nodes(&self) -> usize {
        self.inner.topology().nodes.len()
    }

    /// Step size h.
    #[getter]
    fn h(&self) -> f64 {
        self.inner.topology().simulation.h
    }

    /// Steps of a run (`t_end / h`).
    #[getter]
    fn steps(&self) -> u64 {
        self.inner.topology().simulation.steps
    }

    /// The overrides applied, as `--set`/`--seed` wrote them.
    #[getter]
    fn overrides(&self) -> Vec<String> {
        self.inner.sets().iter().map(|s| s.origin.clone()).collect()
    }

    /// This scenario with more overrides (`KEY.PATH=VALUE` texts, as `--set`) and a seed.
    #[pyo3(signature = (sets, seed=None))]
    fn with_overrides(&self, sets: Vec<String>, seed: Option<u64>) -> PyResult<Self> {
        let inner = self
            .inner
            .clone()
            .with_overrides(sets, seed)
            .map_err(runner_error)?;
        Ok(Self { inner })
    }

    fn __repr__(&self) -> String {
        let t = self.inner.topology();
        format!(
            "Scenario({:?}: {} nodes, h = {}, {} steps)",
            t.name,
            t.nodes.len(),
            t.simulation.h,
            t.simulation.steps
        )
    }
}

/// Reads and validates a topology file (`None`: the paper's Fig. 2 left, the topology
/// `coordinator run` runs without a file), with `sets` and `seed` applied as `--set` and
/// `--seed` are.
#[pyfunction]
#[pyo3(signature = (path, sets, seed=None))]
fn load_file(path: Option<PathBuf>, sets: Vec<String>, seed: Option<u64>) -> PyResult<PyScenario> {
    let mut all: Vec<cosync_runner::overrides::Set> = seed
        .map(cosync_runner::overrides::Set::seed)
        .into_iter()
        .collect();
    for s in &sets {
        all.push(
            cosync_runner::overrides::Set::parse(s)
                .map_err(|e| runner_error(cosync_runner::Error::from(e)))?,
        );
    }
    let inner = Scenario::read(path.as_deref(), None, all).map_err(runner_error)?;
    Ok(PyScenario { inner })
}

/// Parses and validates a topology's TOML text; `name` is what messages call it.
#[pyfunction]
#[pyo3(signature = (text, name, sets, seed=None))]
fn load_text(text: &str, name: &str, sets: Vec<String>, seed: Option<u64>) -> PyResult<PyScenario> {
    let inner = Scenario::from_text(text, name)
        .and_then(|s| s.with_overrides(sets, seed))
        .map_err(runner_error)?;
    Ok(PyScenario { inner })
}

/// `check`'s verdict as values: the report text, whether every hypothesis holds, the
/// covering result's name, and one `(hypothesis, status, why)` per hypothesis.
#[pyfunction]
fn check(py: Python<'_>, scenario: &PyScenario) -> PyResult<Py<PyDict>> {
    let report = cosync_runner::check(&scenario.inner, &[]).map_err(runner_error)?;
    let analysis = cosync_runner::check::analyze(scenario.inner.topology());
    let (result, findings) = cosync_runner::check::findings(&analysis.verdict);
    let out = PyDict::new(py);
    out.set_item("text", report.text)?;
    out.set_item("all_hold", report.all_hold)?;
    out.set_item("result", result)?;
    out.set_item("lambda2", analysis.facts.lambda2)?;
    out.set_item("sigma", analysis.facts.sigma)?;
    let items: Vec<(String, &str, Option<String>)> = findings
        .into_iter()
        .map(|f| {
            let status = match f.status {
                cosync_core::theory::Status::Holds => "holds",
                cosync_core::theory::Status::Fails => "fails",
                cosync_core::theory::Status::Unknown => "unknown",
            };
            (f.hypothesis, status, f.why)
        })
        .collect();
    out.set_item("hypotheses", items)?;
    Ok(out.unbind())
}

/// Tells Python about the run: checks for Ctrl-C (and any other signal Python handles) at
/// every recorded row, calls `progress(step, t, steps)`, and collects the messages. A
/// signal's exception or one raised by `progress` cancels the run at the next step
/// boundary; it is raised once the run has ended cleanly.
struct PyObserver {
    progress: Option<Py<PyAny>>,
    cancel: Cancel,
    steps: u64,
    raised: Option<PyErr>,
    messages: Vec<String>,
}

impl Observer for PyObserver {
    fn message(&mut self, line: &str) {
        self.messages.push(line.to_string());
    }

    fn row(&mut self, step: u64, t: f64, _values: &[f64]) {
        if self.raised.is_some() {
            return;
        }
        Python::attach(|py| {
            let outcome = py.check_signals().and_then(|()| match &self.progress {
                Some(p) => p.call1(py, (step, t, self.steps)).map(drop),
                None => Ok(()),
            });
            if let Err(e) = outcome {
                self.raised = Some(e);
                self.cancel.cancel();
            }
        });
    }
}

/// Runs `scenario` as `coordinator run` does, the interpreter lock released while it goes.
/// `out`: the results directory (`None`: none; the trajectory is kept in memory either way).
/// Returns a dict: `summary` (summary.json's keys), `out`, `columns`, `steps`, `t`,
/// `values` (NumPy), `messages`, `note`, `late_errors`, `plot_report`, and `raised`, the
/// exception that interrupted it (Ctrl-C), if any.
#[pyfunction]
#[pyo3(signature = (scenario, in_process=false, out=None, progress=None, steps=None, record_every=None, stage_timeout=None, checkpoint_every=None, resume=None, plot=false))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    scenario: &PyScenario,
    in_process: bool,
    out: Option<PathBuf>,
    progress: Option<Py<PyAny>>,
    steps: Option<u64>,
    record_every: Option<u64>,
    stage_timeout: Option<f64>,
    checkpoint_every: Option<u64>,
    resume: Option<PathBuf>,
    plot: bool,
) -> PyResult<Py<PyDict>> {
    if plot && out.is_none() {
        return Err(bad_argument(
            "plot=True draws into OUT/plots/: expected an out directory",
        ));
    }
    let cancel = Cancel::new();
    let options = RunOptions {
        mode: if in_process {
            Mode::InProcess
        } else {
            Mode::MultiProcess
        },
        output: out.map_or(Output::None, Output::Dir),
        steps,
        record_every,
        stage_timeout,
        checkpoint_every,
        resume,
        plot,
        keep_trajectory: true,
        cancel: Some(cancel.clone()),
        ..RunOptions::default()
    };
    let mut observer = PyObserver {
        progress,
        cancel,
        steps: steps.unwrap_or(scenario.inner.topology().simulation.steps),
        raised: None,
        messages: Vec::new(),
    };
    let inner = &scenario.inner;
    let ran = py.detach(|| cosync_runner::run(inner, &options, &mut observer));
    let report = ran.map_err(runner_error)?;
    let summary_text = report
        .summary
        .text()
        .map_err(|e| crate::errors::Error::new_err(format!("the summary: {e}")))?;
    let d = PyDict::new(py);
    d.set_item("summary", json_text_to_py(py, &summary_text)?)?;
    d.set_item("out", report.out.as_ref().map(|p| p.display().to_string()))?;
    let recorded = report.trajectory.unwrap_or_default();
    let h = report.summary.h;
    let width = recorded.columns.len().saturating_sub(1);
    let rows = recorded.rows.len();
    let mut step_col = Vec::with_capacity(rows);
    let mut t_col = Vec::with_capacity(rows);
    let mut values = Vec::with_capacity(rows * width);
    for (step, t, row) in &recorded.rows {
        step_col.push(*step);
        // As trajectory.csv writes it: the grid time, not the product k·h.
        t_col.push(cosync_core::record::clean_time(*t, h));
        values.extend_from_slice(row);
    }
    let values = Array2::from_shape_vec((rows, width), values)
        .map_err(|e| crate::errors::Error::new_err(format!("the trajectory: {e}")))?;
    d.set_item("columns", recorded.columns)?;
    d.set_item("steps", step_col.into_pyarray(py))?;
    d.set_item("t", t_col.into_pyarray(py))?;
    d.set_item("values", values.into_pyarray(py))?;
    d.set_item("messages", observer.messages)?;
    d.set_item("note", report.note)?;
    d.set_item("late_errors", report.late_errors)?;
    d.set_item("plot_report", report.plot_report)?;
    d.set_item("raised", observer.raised.map(|e| e.into_value(py)))?;
    Ok(d.unbind())
}

/// `coordinator sweep` with every case run in this process (`cosync_runner::sweep::sweep_here`):
/// `sets` are `KEY.PATH=V1,V2,…` or `KEY.PATH=A..B:N` texts; returns sweep.csv's path and
/// the counts.
#[pyfunction]
#[pyo3(signature = (topology, sets, out, seeds=None, jobs=1, in_process=false, steps=None))]
#[allow(clippy::too_many_arguments)]
fn sweep(
    py: Python<'_>,
    topology: PathBuf,
    sets: Vec<String>,
    out: PathBuf,
    seeds: Option<String>,
    jobs: u64,
    in_process: bool,
    steps: Option<u64>,
) -> PyResult<(String, usize, usize, usize)> {
    let options = cosync_runner::sweep::SweepOptions {
        topology,
        set: sets,
        seeds,
        jobs: jobs.max(1),
        in_process,
        steps,
        out,
        coordinator: PathBuf::new(),
        progress_bar: false,
    };
    let report = py
        .detach(|| cosync_runner::sweep::sweep_here(&options))
        .map_err(|e| raise(&e, Vec::new()))?;
    Ok((
        report.csv.display().to_string(),
        report.cases,
        report.failed,
        report.skipped,
    ))
}

/// Makes built-in participants of multi-process runs start as `python -m cosync._agent
/// KIND` when no separate agent executable is in `COSYNC_BIN_DIR` (this process's own
/// executable is the interpreter, not the coordinator).
#[pyfunction]
fn set_agent_launcher(program: PathBuf, args: Vec<String>) {
    cosync_runner::find::set_self_as_agent(program, args);
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()?;
    m.add_function(wrap_pyfunction!(load_file, m)?)?;
    m.add_function(wrap_pyfunction!(load_text, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(set_agent_launcher, m)?)?;
    Ok(())
}
