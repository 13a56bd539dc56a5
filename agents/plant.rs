//! `plant-agent`: one node's plant and node controller as its own process.

#[path = "builtin.rs"]
mod builtin;

fn main() -> std::process::ExitCode {
    builtin::run(cosync_core::network::ParticipantKind::Plant).into()
}
