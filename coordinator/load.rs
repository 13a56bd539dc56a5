//! Reading topology files: the only place cosync reads one.

use std::path::Path;

use cosync::topology::{self, Topology};

/// The embedded default scenario: the paper's Fig. 2 left (Theorem 1 at the nodes on G1).
pub const DEFAULT_TOPOLOGY: &str = include_str!("../topologies/fig2-left.toml");
pub const DEFAULT_NAME: &str = "fig2-left.toml (embedded default)";

/// Reads and validates a topology; the error is the message to print (exit code 2).
pub fn load(path: Option<&Path>) -> Result<Topology, String> {
    match path {
        None => topology::parse(DEFAULT_TOPOLOGY, DEFAULT_NAME, None).map_err(|e| e.to_string()),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("{}: cannot read the topology: {e}", path.display()))?;
            let base = path.parent().map(|p| p.to_string_lossy().into_owned());
            topology::parse(&text, &path.display().to_string(), base.as_deref())
                .map_err(|e| e.to_string())
        }
    }
}
