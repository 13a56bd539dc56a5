//! `edge-agent`: one edge controller or dynamic edge as its own process.
fn main() {
    std::process::exit(cosync::agent::main_builtin(
        cosync::network::ParticipantKind::Edge,
    ));
}
