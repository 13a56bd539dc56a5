//! `exosystem-agent`: one node's disturbance generator as its own process.
fn main() {
    std::process::exit(cosync::agent::main_builtin(
        cosync::network::ParticipantKind::Exosystem,
    ));
}
