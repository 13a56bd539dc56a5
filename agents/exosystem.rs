//! `exosystem-agent`: one node's disturbance generator as its own process.

#[path = "builtin.rs"]
mod builtin;

fn main() -> std::process::ExitCode {
    builtin::run(cosync_core::network::ParticipantKind::Exosystem).into()
}
