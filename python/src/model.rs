//! Python plants and edges on the Rust participant loop: a Python object becomes a
//! `cosync::sdk::PlantModel` / `EdgeModel`, and `serve_plant` / `serve_edge` are the SDK's
//! `run_plant` / `run_edge` (handshake, barrier, iceoryx2 ports, the node controller, the
//! run's method and stage loop, and `--in-process` runs of the whole network), calling Python
//! only for the model's `f` and `h`.
//!
//! The interpreter lock stays taken while an agent serves: the process has no other Python
//! work, and each stage calls the model. A model that raises during a run ends the agent
//! with the traceback on stderr (where the coordinator quotes it) and exit code 1: a stage
//! has no way to continue without the model's numbers.

use cosync::sdk::{EdgeModel, PlantModel};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyFloat, PyList, PyTuple};
use std::cell::RefCell;

use crate::params::Params;

/// A declaration of the model: an attribute, a property, or a method without arguments.
fn declared<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let value = obj.getattr(name)?;
    if value.is_callable() {
        value.call0()
    } else {
        Ok(value)
    }
}

fn class_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "model".into())
}

/// Ends the agent: a stage cannot go on without the model's numbers.
fn fatal(py: Python<'_>, err: PyErr, what: &str) -> ! {
    err.print(py);
    eprintln!("error: {what}");
    std::process::exit(1)
}

/// Copies what the model returned, a float or a sequence of floats, into `out`, or ends the
/// agent naming `what`.
fn fill(py: Python<'_>, got: PyResult<Bound<'_, PyAny>>, out: &mut [f64], what: &str) {
    match got.and_then(|v| read_floats(&v, out)) {
        Ok(Ok(())) => {}
        Ok(Err(found)) => fatal(
            py,
            PyValueError::new_err(format!(
                "{what} returned {found} values, expected {}",
                out.len()
            )),
            &format!("{what} returned the wrong number of values"),
        ),
        Err(e) => fatal(py, e, &format!("{what} failed (traceback above)")),
    }
}

/// Reads a float or a sequence of floats into `out`; `Ok(Err(n))`: it held `n` values, not
/// `out.len()`. A float, a list or a tuple — what a model returns at almost every stage — is
/// read in place, item by item: no intermediate `Vec`, and no failed conversion on the way
/// (a failed `extract` builds a Python exception, which cost more than the model's own
/// arithmetic). Anything else (a NumPy array, an int) takes the general conversion. Every
/// path reads each item with the same `float()` conversion, so the values are the same.
fn read_floats(v: &Bound<'_, PyAny>, out: &mut [f64]) -> PyResult<Result<(), usize>> {
    if let Ok(x) = v.cast::<PyFloat>() {
        return Ok(match out {
            [only] => {
                *only = x.value();
                Ok(())
            }
            _ => Err(1),
        });
    }
    if let Ok(list) = v.cast::<PyList>() {
        if list.len() != out.len() {
            return Ok(Err(list.len()));
        }
        for (slot, item) in out.iter_mut().zip(list.iter()) {
            *slot = item.extract()?;
        }
        return Ok(Ok(()));
    }
    if let Ok(tuple) = v.cast::<PyTuple>() {
        if tuple.len() != out.len() {
            return Ok(Err(tuple.len()));
        }
        for (slot, item) in out.iter_mut().zip(tuple.iter()) {
            *slot = item.extract()?;
        }
        return Ok(Ok(()));
    }
    let values = match v.extract::<f64>() {
        Ok(x) => vec![x],
        Err(_) => v.extract::<Vec<f64>>()?,
    };
    if values.len() != out.len() {
        return Ok(Err(values.len()));
    }
    out.copy_from_slice(&values);
    Ok(Ok(()))
}

fn floats<'py>(py: Python<'py>, x: &[f64]) -> Bound<'py, PyList> {
    PyList::new(py, x).unwrap_or_else(|e| fatal(py, e, "building a list of floats"))
}

/// The plant's last output and the state it was computed from. Each stage asks for `h` of
/// the same state twice (for the published output, then for the coupling inside the
/// derivative): the second answer is the first, without calling Python again. `h` is a
/// function of `x` (the model's contract, paper eq. (System)), and the state is compared bit
/// for bit, so the numbers are those of calling it again.
#[derive(Default)]
struct LastOutput {
    x: Vec<f64>,
    y: Vec<f64>,
}

impl LastOutput {
    fn get(&self, x: &[f64], y: &mut [f64]) -> bool {
        let same = self.y.len() == y.len()
            && self.x.len() == x.len()
            && self
                .x
                .iter()
                .zip(x)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        if same {
            y.copy_from_slice(&self.y);
        }
        same
    }

    fn set(&mut self, x: &[f64], y: &[f64]) {
        self.x.clear();
        self.x.extend_from_slice(x);
        self.y.clear();
        self.y.extend_from_slice(y);
    }
}

/// A Python `cosync.Plant` as the SDK's plant model.
pub struct PyPlant {
    f: Py<PyAny>,
    h: Py<PyAny>,
    names: Vec<String>,
    x0: Vec<f64>,
    sigma: Option<f64>,
    q: usize,
    last_output: RefCell<LastOutput>,
    /// `FitzHughNagumo.f`, for messages.
    f_name: String,
    h_name: String,
}

/// A Python `cosync.Edge` as the SDK's edge model.
pub struct PyEdge {
    f: Py<PyAny>,
    h: Py<PyAny>,
    names: Vec<String>,
    x0: Vec<f64>,
    feedthrough: bool,
    q: usize,
    f_name: String,
    h_name: String,
}

/// The model's own initial state: `initial_state` when declared (not `None`), else zeros.
fn own_x0(obj: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    let given = declared(obj, "initial_state")?;
    if given.is_none() {
        return Ok(vec![0.0; n]);
    }
    let x0: Vec<f64> = given.extract()?;
    if x0.len() != n {
        return Err(PyValueError::new_err(format!(
            "{} names {n} states but its initial_state has {} values",
            class_name(obj),
            x0.len()
        )));
    }
    Ok(x0)
}

/// `factory(params)`, with the keys it never read refused: the model instance.
fn construct<'py>(
    py: Python<'py>,
    factory: &Py<PyAny>,
    params: &serde_json::Value,
) -> PyResult<(Bound<'py, PyAny>, Py<Params>)> {
    let p = Py::new(py, Params::new(params.clone()))?;
    let obj = factory.bind(py).call1((p.clone_ref(py),))?;
    p.get()
        .finish()
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok((obj, p))
}

/// The message for a model that refused its configuration: a `ValueError`'s text (the
/// model's own refusal, `cosync.ConfigError` included), else the traceback on stderr and
/// the exception.
/// Why the Python model could not be built: the exception the factory or a declared
/// attribute raised. A `ValueError` is the model's own refusal and is shown as its message;
/// any other exception also names its type (and its traceback goes to stderr).
#[derive(Debug)]
struct ModelRefused {
    /// The exception's type, unless it is a `ValueError`.
    kind: Option<String>,
    message: String,
}

impl std::fmt::Display for ModelRefused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.kind {
            Some(kind) => write!(f, "{kind}: {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}

fn refusal(py: Python<'_>, e: PyErr) -> ModelRefused {
    if e.is_instance_of::<PyValueError>(py) {
        ModelRefused {
            kind: None,
            message: e.value(py).to_string(),
        }
    } else {
        let refused = ModelRefused {
            kind: Some(e.get_type(py).to_string()),
            message: e.value(py).to_string(),
        };
        e.print(py);
        refused
    }
}

fn build_plant(
    py: Python<'_>,
    factory: &Py<PyAny>,
    params: &serde_json::Value,
) -> Result<PyPlant, ModelRefused> {
    let make = || -> PyResult<PyPlant> {
        let (obj, _) = construct(py, factory, params)?;
        let names: Vec<String> = declared(&obj, "state_names")?.extract()?;
        let x0 = own_x0(&obj, names.len())?;
        let sigma: Option<f64> = declared(&obj, "sigma")?.extract()?;
        let q: usize = declared(&obj, "outputs")?.extract()?;
        if q == 0 {
            return Err(PyValueError::new_err(format!(
                "{}.outputs: expected q >= 1, found 0",
                class_name(&obj)
            )));
        }
        let class = class_name(&obj);
        Ok(PyPlant {
            f: obj.getattr("f")?.unbind(),
            h: obj.getattr("h")?.unbind(),
            names,
            x0,
            sigma,
            q,
            last_output: RefCell::default(),
            f_name: format!("{class}.f"),
            h_name: format!("{class}.h"),
        })
    };
    make().map_err(|e| refusal(py, e))
}

fn build_edge(
    py: Python<'_>,
    factory: &Py<PyAny>,
    params: &serde_json::Value,
) -> Result<PyEdge, ModelRefused> {
    let make = || -> PyResult<PyEdge> {
        let (obj, _) = construct(py, factory, params)?;
        let names: Vec<String> = declared(&obj, "state_names")?.extract()?;
        let x0 = own_x0(&obj, names.len())?;
        let feedthrough: bool = declared(&obj, "feedthrough")?.extract()?;
        let q: usize = declared(&obj, "outputs")?.extract()?;
        let class = class_name(&obj);
        Ok(PyEdge {
            f: obj.getattr("f")?.unbind(),
            h: obj.getattr("h")?.unbind(),
            names,
            x0,
            feedthrough,
            q: q.max(1),
            f_name: format!("{class}.f"),
            h_name: format!("{class}.h"),
        })
    };
    make().map_err(|e| refusal(py, e))
}

impl PlantModel for PyPlant {
    fn state_names(&self) -> Vec<String> {
        self.names.clone()
    }
    fn initial_state(&self) -> Vec<f64> {
        self.x0.clone()
    }
    fn sigma(&self) -> Option<f64> {
        self.sigma
    }
    fn outputs(&self) -> usize {
        self.q
    }
    fn output(&self, x: &[f64]) -> f64 {
        let mut y = [0.0];
        self.output_q(x, &mut y);
        y[0]
    }
    fn output_q(&self, x: &[f64], y: &mut [f64]) {
        let mut last = self.last_output.borrow_mut();
        if last.get(x, y) {
            return;
        }
        Python::attach(|py| {
            let got = self.h.bind(py).call1((floats(py, x),));
            fill(py, got, y, &self.h_name);
        });
        last.set(x, y);
    }
    fn derivative(&self, t: f64, x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
        Python::attach(|py| {
            let got = self.f.bind(py).call1((t, floats(py, x), u, d));
            fill(py, got, dx, &self.f_name);
        });
    }
    fn derivative_q(&self, t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        if self.q == 1 {
            return self.derivative(t, x, u[0], d[0], dx);
        }
        Python::attach(|py| {
            let got = self
                .f
                .bind(py)
                .call1((t, floats(py, x), floats(py, u), floats(py, d)));
            fill(py, got, dx, &self.f_name);
        });
    }
}

impl EdgeModel for PyEdge {
    fn state_names(&self) -> Vec<String> {
        self.names.clone()
    }
    fn initial_state(&self) -> Vec<f64> {
        self.x0.clone()
    }
    fn feedthrough(&self) -> bool {
        self.feedthrough
    }
    fn outputs(&self) -> usize {
        self.q
    }
    fn output(&self, x: &[f64], varrho: f64) -> f64 {
        let mut v = [0.0];
        Python::attach(|py| {
            let got = self.h.bind(py).call1((floats(py, x), varrho));
            fill(py, got, &mut v, &self.h_name);
        });
        v[0]
    }
    fn output_q(&self, x: &[f64], varrho: &[f64], v: &mut [f64]) {
        if self.q == 1 {
            v[0] = self.output(x, varrho[0]);
            return;
        }
        Python::attach(|py| {
            let got = self.h.bind(py).call1((floats(py, x), floats(py, varrho)));
            fill(py, got, v, &self.h_name);
        });
    }
    fn derivative(&self, t: f64, x: &[f64], varrho: f64, dx: &mut [f64]) {
        Python::attach(|py| {
            let got = self.f.bind(py).call1((t, floats(py, x), varrho));
            fill(py, got, dx, &self.f_name);
        });
    }
    fn derivative_q(&self, t: f64, x: &[f64], varrho: &[f64], dx: &mut [f64]) {
        if self.q == 1 {
            return self.derivative(t, x, varrho[0], dx);
        }
        Python::attach(|py| {
            let got = self
                .f
                .bind(py)
                .call1((t, floats(py, x), floats(py, varrho)));
            fill(py, got, dx, &self.f_name);
        });
    }
}

/// How an SDK agent ended, as the exit code; its line printed on stderr (the SDK prints
/// nothing, its `main` does: here, this).
fn conclude(ended: Result<(), cosync::sdk::Exit>) -> u8 {
    match ended {
        Ok(()) => 0,
        Err(exit) => {
            eprintln!("{exit}");
            exit.code_number()
        }
    }
}

/// Runs a custom plant agent: `factory(params)` builds the model (a `cosync.Plant`
/// subclass); the configuration is read from stdin, as the coordinator writes it. Returns
/// the exit code (0 completed, 1 failed, 2 a configuration that does not fit).
#[pyfunction]
fn serve_plant(py: Python<'_>, factory: Py<PyAny>) -> u8 {
    conclude(cosync::sdk::run_plant(|params: &serde_json::Value| {
        build_plant(py, &factory, params)
    }))
}

/// Runs a custom edge agent: `factory(params)` builds the model (a `cosync.Edge`
/// subclass). Returns the exit code.
#[pyfunction]
fn serve_edge(py: Python<'_>, factory: Py<PyAny>) -> u8 {
    conclude(cosync::sdk::run_edge(|params: &serde_json::Value| {
        build_edge(py, &factory, params)
    }))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(serve_plant, m)?)?;
    m.add_function(wrap_pyfunction!(serve_edge, m)?)?;
    Ok(())
}
