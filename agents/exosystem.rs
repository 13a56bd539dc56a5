//! `exosystem-agent`: one node's disturbance generator as its own process.
fn main() {
    std::process::exit(cosync_runtime::agent::main_builtin(
        cosync_core::network::ParticipantKind::Exosystem,
    ));
}
