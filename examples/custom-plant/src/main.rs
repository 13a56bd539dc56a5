//! `custom-plant`: a FitzHugh–Nagumo neuron as a cosync node plant. The coordinator starts
//! it from `topology.toml` (`plant = { model = "custom", command = ... }`); everything but
//! the model is `cosync::sdk::run_plant`, which prints nothing: this `main` prints its one
//! line on stderr and exits with its code.

use std::process::ExitCode;

fn main() -> ExitCode {
    match cosync::sdk::run_plant(custom_plant::FitzHughNagumo::from_params) {
        Ok(()) => ExitCode::SUCCESS,
        Err(exit) => {
            eprintln!("{exit}");
            exit.code()
        }
    }
}
