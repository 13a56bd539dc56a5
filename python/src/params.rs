//! `cosync.Params`: the topology's `params` table of a custom plant or edge, with the typed
//! getters of `cosync::sdk::Params` (the same checks and the same messages). Every key read
//! is remembered; after the model's constructor returns, keys it never asked for are
//! refused, so a typo never falls back to a default silently.

use std::collections::BTreeSet;
use std::sync::Mutex;

use cosync::sdk::{Params as SdkParams, ParamsError};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The topology's `params` table of this participant, with typed getters. Each getter
/// raises `ValueError` naming the key and what was expected (`params.eps: expected a
/// number > 0, found -1`).
#[pyclass(module = "cosync._native", frozen)]
pub struct Params {
    value: serde_json::Value,
    read: Mutex<BTreeSet<String>>,
}

fn refuse(e: ParamsError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

impl Params {
    pub fn new(value: serde_json::Value) -> Self {
        Self {
            value,
            read: Mutex::new(BTreeSet::new()),
        }
    }

    /// Runs `f` on the SDK's `Params` of the table, remembering `key` as read.
    fn with<T>(
        &self,
        key: &str,
        f: impl FnOnce(&SdkParams<'_>) -> Result<T, ParamsError>,
    ) -> PyResult<T> {
        self.read
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(key.to_string());
        f(&SdkParams::new(&self.value)).map_err(refuse)
    }

    /// The SDK's refusal of the keys no getter read.
    pub fn finish(&self) -> Result<(), ParamsError> {
        let p = SdkParams::new(&self.value);
        for key in self.read.lock().unwrap_or_else(|e| e.into_inner()).iter() {
            let _ = p.get(key);
        }
        p.finish()
    }
}

#[pymethods]
impl Params {
    /// A finite number, or `default` when absent.
    fn f64_or(&self, key: &str, default: f64) -> PyResult<f64> {
        self.with(key, |p| p.f64_or(key, default))
    }

    /// A finite number > 0, or `default` when absent.
    fn positive_or(&self, key: &str, default: f64) -> PyResult<f64> {
        self.with(key, |p| p.positive_or(key, default))
    }

    /// A list of finite numbers, or `default` when absent.
    fn vec_or(&self, key: &str, default: Vec<f64>) -> PyResult<Vec<f64>> {
        self.with(key, |p| p.vec_or(key, &default))
    }

    /// A string, or `default` when absent.
    fn string_or(&self, key: &str, default: &str) -> Result<String, PyErr> {
        self.with(key, |p| p.string_or(key, default))
    }

    /// A string that must be given.
    fn string(&self, key: &str) -> Result<String, PyErr> {
        self.with(key, |p| p.string(key))
    }

    /// `True` or `False` (not `1` or `"yes"`), or `default` when absent.
    fn bool_or(&self, key: &str, default: bool) -> PyResult<bool> {
        self.with(key, |p| p.bool_or(key, default))
    }

    /// The raw value of `key` (as JSON text parsed by Python's `json`), or `default`.
    #[pyo3(signature = (key, default=None))]
    fn get(&self, py: Python<'_>, key: &str, default: Option<Py<PyAny>>) -> PyResult<Py<PyAny>> {
        let found = self.with(key, |p| Ok(p.get(key).cloned()))?;
        match found {
            None => Ok(default.unwrap_or_else(|| py.None())),
            Some(v) => crate::api::json_to_py(py, &v),
        }
    }

    /// The keys the topology gives, sorted.
    fn keys(&self) -> Vec<String> {
        self.value
            .as_object()
            .map(|o| o.keys().cloned().collect())
            .unwrap_or_default()
    }

    fn __repr__(&self) -> String {
        format!("Params({})", self.value)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Params>()
}
