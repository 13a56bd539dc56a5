//! Feedthrough declarations that form a cycle are an algebraic loop: the coordinator refuses
//! the topology, naming the cycle, before it spawns anything.

use crate::util;

/// Node 1's custom plant declares direct feedthrough from its inputs (edge 1's `v`), and
/// edge 1's custom element from its inputs (the endpoint outputs `y`): node1 → edge1 → node1.
#[test]
fn feedthrough_cycle_is_refused_before_spawning() {
    let dir = tempfile::tempdir().expect("tempdir");
    let marker = dir.path().join("spawned");
    // If anything were spawned, this agent would leave a marker file behind.
    let agent = dir.path().join("agent.sh");
    std::fs::write(
        &agent,
        format!("#!/bin/sh\ntouch {}\nexit 1\n", marker.display()),
    )
    .unwrap();
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&agent, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let topology = dir.path().join("loop.toml");
    std::fs::write(
        &topology,
        r#"[simulation]
h = 0.01
t_end = 1.0

[graph]
nodes = 2
edges = [{ from = 1, to = 2, weight = 1.0 }]

[node_defaults]
plant = { model = "van-der-pol", nu = 1.0, x0 = [0.1, 0.2] }

[[node]]
id = 1
plant = { model = "custom", command = "./agent.sh", feedthrough = true, x0 = [0.0, 0.0] }

[[edge]]
id = 1
custom = { command = "./agent.sh", feedthrough = true }
"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    let ran = util::run(&["run", util::arg(&topology), "--out", util::arg(&out)]);
    assert_eq!(ran.code(), Some(2), "exit code; stderr:\n{}", ran.stderr());
    assert!(
        ran.stderr().contains("algebraic loop"),
        "stderr:\n{}",
        ran.stderr()
    );
    assert!(
        ran.stderr().contains("node1 -> edge1 -> node1")
            || ran.stderr().contains("edge1 -> node1 -> edge1"),
        "the cycle is named; stderr:\n{}",
        ran.stderr()
    );
    assert!(!marker.exists(), "an agent was spawned");
    assert!(!out.join("logs").exists(), "participant logs were created");
}
