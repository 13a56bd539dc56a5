//! `lag-edge`: the built-in `lag` dynamic edge written against `cosync::sdk`, used by the
//! tests to show that a custom edge gets the same numbers as a built-in one, bit for bit.

use std::process::ExitCode;

fn main() -> ExitCode {
    match cosync::sdk::run_edge(custom_plant::LagEdge::from_params) {
        Ok(()) => ExitCode::SUCCESS,
        Err(exit) => {
            eprintln!("{exit}");
            exit.code()
        }
    }
}
