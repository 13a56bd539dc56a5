//! `vdp-plant`: the built-in Van der Pol plant written against `cosync::sdk`, used by the
//! tests to show that a custom plant gets the same numbers as a built-in one, bit for bit.

use std::process::ExitCode;

fn main() -> ExitCode {
    match cosync::sdk::run_plant(custom_plant::VanDerPol::from_params) {
        Ok(()) => ExitCode::SUCCESS,
        Err(exit) => {
            eprintln!("{exit}");
            exit.code()
        }
    }
}
