//! `custom-plant`: a FitzHugh–Nagumo neuron as a cosync node plant. The coordinator starts
//! it from `topology.toml` (`plant = { model = "custom", command = ... }`); everything but
//! the model is `cosync::sdk::run_plant`.

fn main() {
    cosync::sdk::run_plant(custom_plant::FitzHughNagumo::from_params)
}
