//! `edge-agent`: one edge controller or dynamic edge as its own process.

#[path = "../agents/builtin.rs"]
mod builtin;

fn main() -> std::process::ExitCode {
    builtin::run(cosync_core::network::ParticipantKind::Edge).into()
}
