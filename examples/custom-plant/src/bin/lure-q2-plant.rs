//! `lure-q2-plant`: the built-in Lur'e plant with q = 2 outputs written against `cosync::sdk`
//! used by tests/mimo.rs to show that a custom q = 2 plant gets the built-in's
//! numbers bit for bit.

use std::process::ExitCode;

fn main() -> ExitCode {
    match cosync::sdk::run_plant(custom_plant::LureQ2::from_params) {
        Ok(()) => ExitCode::SUCCESS,
        Err(exit) => {
            eprintln!("{exit}");
            exit.code()
        }
    }
}
