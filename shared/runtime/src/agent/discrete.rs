//! A participant's discrete state at a checkpoint (docs/checkpoints.md): an element with one
//! (an FMU plant with events) writes it into `checkpoint-<step>.<participant>.fmustate` in
//! the checkpoints' folder, after the step's event mode and before it reports the decide
//! done — so the file is whole before the coordinator takes the checkpoint from the row of
//! that step, which it records only after every participant's done. Temporary file, synced,
//! renamed: a killed run leaves whole files only.

use std::io::Write;
use std::path::Path;

use super::AgentError;
use crate::protocol::AgentConfig;
use cosync_core::checkpoint::discrete_file_name;
use cosync_core::element::{DiscreteStateError, Element};

/// After the accepted step that ends on grid step `step` (its row comes next): the
/// element's discrete state into its file, when a checkpoint is taken at `step`.
pub(super) fn save(
    config: &AgentConfig,
    element: &dyn Element,
    step: u64,
) -> Result<(), AgentError> {
    let Some(c) = &config.checkpoint else {
        return Ok(());
    };
    if step <= config.first_step || step > config.steps || !step.is_multiple_of(c.every) {
        return Ok(());
    }
    let bytes = match element.discrete_state() {
        Ok(Some(bytes)) => bytes,
        // No file: a resume from this checkpoint refuses the participant, saying why.
        Ok(None) | Err(DiscreteStateError::Unsupported { .. }) => return Ok(()),
        Err(error) => {
            return Err(AgentError::DiscreteState {
                step,
                error: Box::new(error),
            });
        }
    };
    let path = c
        .dir
        .join(discrete_file_name(step, &config.participant.name));
    write_atomically(&path, &bytes).map_err(|source| AgentError::DiscreteWrite { path, source })
}

fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp{}", std::process::id()));
    let tmp = dir.join(name);
    let written = std::fs::File::create(&tmp).and_then(|mut f| {
        f.write_all(bytes)?;
        f.sync_all()
    });
    if let Err(e) = written.and_then(|()| std::fs::rename(&tmp, path)) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    // The rename is atomic; the coordinator syncs the results folder with its checkpoint.
    Ok(())
}
