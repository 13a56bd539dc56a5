//! `edge-agent`: one edge controller or dynamic edge as its own process.
//! The library does the work and prints nothing; this prints its one line and exits.

use cosync_runtime::agent::{Finished, main_builtin};
use std::process::ExitCode;

fn main() -> ExitCode {
    match main_builtin(cosync_core::network::ParticipantKind::Edge) {
        Ok(Finished::BuildId(id)) => println!("{id}"),
        Ok(Finished::Run) => {}
        Err(exit) => {
            eprintln!("{exit}");
            return ExitCode::from(exit.conclude());
        }
    }
    ExitCode::SUCCESS
}
