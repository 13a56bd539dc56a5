//! `edge-agent`: one edge controller or dynamic edge as its own process.
fn main() {
    std::process::exit(cosync_runtime::agent::main_builtin(
        cosync_core::network::ParticipantKind::Edge,
    ));
}
