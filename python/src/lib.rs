//! `cosync._native`, the extension module of the Python package `cosync` (python/cosync):
//! the Rust crates themselves, bound with PyO3, so that Python runs exactly the code the
//! coordinator runs.
//!
//! - [`api`]: `load`, `check`, `run`, `sweep` over `cosync_runner::api` (the GIL released
//!   while a run goes; Ctrl-C checked from the row callback and turned into the API's
//!   `Cancel`);
//! - [`model`]: Python plants and edges as `cosync::sdk` models, served by the SDK's own
//!   participant loop (`serve_plant`, `serve_edge`), multi-process and `--in-process`;
//! - [`params`]: the topology's `params` table with the SDK's typed getters;
//! - `agent_main`: the built-in agents, for multi-process runs started from Python (whose
//!   own executable is the interpreter, not the coordinator).

use pyo3::prelude::*;

mod api;
mod errors;
mod model;
mod params;

/// Runs the built-in agent `kind` (`plant`, `exosystem`, `edge`, `block`) on this process's stdin
/// and returns its exit code: what `coordinator __agent KIND` does. A multi-process run
/// started from Python starts its built-in participants as `python -m cosync._agent KIND`,
/// which calls this.
#[pyfunction]
fn agent_main(py: Python<'_>, kind: &str) -> PyResult<u8> {
    use cosync_core::network::ParticipantKind;
    let expected = match kind {
        "plant" => ParticipantKind::Plant,
        "exosystem" => ParticipantKind::Exosystem,
        "edge" => ParticipantKind::Edge,
        "block" => ParticipantKind::Block,
        other => {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "agent kind {other:?}: expected plant, exosystem, edge or block"
            )));
        }
    };
    let ended = py.detach(|| cosync_runtime::agent::main_builtin(expected));
    Ok(match ended {
        Ok(cosync_runtime::agent::Finished::BuildId(id)) => {
            println!("{id}");
            0
        }
        Ok(cosync_runtime::agent::Finished::Run) => 0,
        Err(exit) => {
            eprintln!("{exit}");
            exit.conclude()
        }
    })
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("BUILD_ID", cosync_runtime::BUILD_ID)?;
    m.add_function(wrap_pyfunction!(agent_main, m)?)?;
    errors::register(m)?;
    params::register(m)?;
    model::register(m)?;
    api::register(m)?;
    Ok(())
}
