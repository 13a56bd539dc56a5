//! `vdp-plant`: the built-in Van der Pol plant written against `cosync::sdk`, used by the
//! tests to show that a custom plant gets the same numbers as a built-in one, bit for bit.

fn main() {
    cosync::sdk::run_plant(custom_plant::VanDerPol::from_params)
}
