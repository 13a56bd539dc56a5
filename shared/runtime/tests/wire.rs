//! The JSON of protocol 1 as the coordinator and the agents write it today, pinned by insta
//! snapshots (`snapshots/` beside this file): every message of the handshake (`AgentConfig`,
//! `Hello`, `Start`) for every participant of a few representative networks. The snapshots
//! were taken before the wire types were split from the domain types and must never change
//! for protocol 1: a renamed field in a model or in `cosync-core` that reaches the wire fails
//! here. `examples/python-agent` and `python/cosync_agent` read these very field names.

#[path = "wire/messages.rs"]
mod messages;
#[path = "wire/roundtrip.rs"]
mod roundtrip;

use messages::{TOPOLOGIES, messages};

fn check(name: &str) {
    let text = messages(name);
    insta::assert_snapshot!(name, text);
}

#[test]
fn every_snapshot_topology_is_checked() {
    // Each topology below has its own test; this pins the list so none is dropped silently.
    assert_eq!(
        TOPOLOGIES,
        &[
            "fig2-left",
            "fig3-right",
            "chua-network",
            "cor1",
            "remark1",
            "lure-example",
            "custom-plant",
            "custom-edge",
        ]
    );
}

#[test]
fn fig2_left_messages() {
    check("fig2-left");
}

#[test]
fn fig3_right_messages() {
    check("fig3-right");
}

#[test]
fn chua_network_messages() {
    check("chua-network");
}

#[test]
fn cor1_dynamic_edge_messages() {
    check("cor1");
}

#[test]
fn remark1_edge_wise_adaptive_messages() {
    check("remark1");
}

#[test]
fn lure_example_messages() {
    check("lure-example");
}

#[test]
fn custom_plant_messages() {
    check("custom-plant");
}

#[test]
fn custom_edge_messages() {
    check("custom-edge");
}
