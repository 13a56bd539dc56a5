//! The exceptions of the package: one base class, `cosync.Error`, with the process exit code
//! `coordinator` would have ended with (`exit_code`: 2 bad input, 1 failed, 130
//! interrupted), and `cosync.InputError` (also a `ValueError`) for bad input found before
//! anything ran: the message names the file, line, field and what was expected.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    _native,
    Error,
    PyException,
    "A cosync command failed; `exit_code` is what `coordinator` would have exited with."
);
create_exception!(
    _native,
    InputError,
    Error,
    "Bad input (a topology, an override, an option), found before anything ran (exit code 2)."
);

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    Ok(())
}

/// The exception for an error of the runner: its lines as the message, its exit code on
/// the exception.
pub fn raise(
    e: &(impl std::fmt::Display + cosync_core::exit::ExitStatus),
    lines: Vec<String>,
) -> PyErr {
    let code = e.exit_code();
    let message = if lines.is_empty() {
        e.to_string()
    } else {
        lines
            .iter()
            .map(|l| l.strip_prefix("error: ").unwrap_or(l))
            .collect::<Vec<_>>()
            .join("\n")
    };
    let err = if code == cosync_core::exit::EXIT_BAD_INPUT {
        InputError::new_err(message)
    } else {
        Error::new_err(message)
    };
    Python::attach(|py| {
        let _ = err.value(py).setattr("exit_code", code);
    });
    err
}

/// A refusal of an argument given from Python (exit code 2, as a bad option).
pub fn bad_argument(message: impl Into<String>) -> PyErr {
    let err = InputError::new_err(message.into());
    Python::attach(|py| {
        let _ = err
            .value(py)
            .setattr("exit_code", cosync_core::exit::EXIT_BAD_INPUT);
    });
    err
}
