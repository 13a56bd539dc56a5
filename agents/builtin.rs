//! The `main` of every built-in agent, shared by `plant-agent`, `exosystem-agent`,
//! `edge-agent` and the coordinator's hidden `__agent` (each includes this file): the library
//! runs the participant and prints nothing; this prints its one line and gives the exit code.

use cosync_core::network::ParticipantKind;
use cosync_runtime::agent::{Finished, main_builtin};

/// Runs the built-in agent of `kind`; the exit code.
pub fn run(kind: ParticipantKind) -> u8 {
    match main_builtin(kind) {
        Ok(Finished::BuildId(id)) => {
            println!("{id}");
            0
        }
        Ok(Finished::Run) => 0,
        Err(exit) => {
            // The line first: `conclude` then marks the barrier failed, which wakes the
            // coordinator, and it reads this line from the agent's stderr.
            eprintln!("{exit}");
            exit.conclude()
        }
    }
}
