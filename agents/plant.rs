//! `plant-agent`: one node's plant and node controller as its own process.
fn main() {
    std::process::exit(cosync::agent::main_builtin(
        cosync::network::ParticipantKind::Plant,
    ));
}
