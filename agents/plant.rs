//! `plant-agent`: one node's plant and node controller as its own process.
fn main() {
    std::process::exit(cosync_runtime::agent::main_builtin(
        cosync_core::network::ParticipantKind::Plant,
    ));
}
