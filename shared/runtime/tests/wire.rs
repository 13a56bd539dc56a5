//! The JSON of protocol 1 as the coordinator and the agents write it today, pinned by insta
//! snapshots (`snapshots/` beside this file): every message of the handshake (`AgentConfig`,
//! `Hello`, `Start`) for every participant of a few representative networks. The snapshots
//! were taken before the wire types were split from the domain types and change only by
//! deliberate additions an older agent ignores (the start line's `method`, the tableau an agent
//! integrates with): a renamed field in a model or in `cosync-core` that reaches the wire fails
//! here. Agents in other languages read these very field names.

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
            "fig2-left-blocks",
        ]
    );
}

/// Blocks: their own element (`"element": "block"`) and the nodes' added inputs
/// (`extra_inputs`, absent from every snapshot above, where it is 0).
#[test]
fn blocks_messages() {
    check("fig2-left-blocks");
}

/// The plant families' own wire forms, beside the older models' (whose snapshots above are
/// unchanged by the families' seam).
#[test]
fn plant_family_messages() {
    check("fitzhugh-nagumo");
    check("equations-vdp");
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

/// The in-process custom run's request (`coordinator run --in-process` with custom plants)
/// and every kind of reply line, pinned like the handshake: the Rust agent and the
/// coordinator of one build both read them, and a change is a protocol change.
/// The `method` object of the start line for every method: what an agent in another language
/// integrates with (docs/protocol.md, docs/methods.md).
#[test]
fn method_messages() {
    use cosync_core::method::Method;
    let text: String = Method::ALL
        .iter()
        .map(|&m| {
            let wire = cosync_runtime::wire::method::Method::from(m);
            format!("{}\n", serde_json::to_string(&wire).unwrap())
        })
        .collect();
    insta::assert_snapshot!("methods", text);
}

#[test]
fn in_process_messages() {
    use cosync_core::record::Shape;
    use cosync_core::reference::RunParams;
    use cosync_runtime::in_process::{End, Reply, Request};

    let network = messages::network("custom-plant");
    let mut request = Request::new(
        &network.participants,
        RunParams {
            h: 0.01,
            steps: 2000,
            record_every: 10,
            method: Default::default(),
            control: None,
        },
    );
    request.in_process.coordinator_pid = 4242;
    let mut text = format!("request: {}\n", request.to_line());
    let begin = Reply::Begin {
        shapes: vec![Shape {
            name: "node1".into(),
            states: vec!["x1".into(), "x2".into()],
            outputs: vec!["y".into()],
            signals: vec!["u".into()],
        }],
    };
    let row = Reply::Row {
        step: 10,
        t: 0.1,
        values: vec![0.1 + 0.2, -0.0, f64::MIN_POSITIVE / 3.0, -1e300],
    };
    let ends = [
        End::Completed { steps: 2000 },
        End::Interrupted { step: 17 },
        End::NonFinite {
            participant: "node3".into(),
            variable: "x1".into(),
            value: f64::INFINITY,
            step: 5,
            stage: 3,
            t: 0.05,
        },
        End::Failed {
            message: "algebraic loop: node1 -> edge1 -> node1".into(),
        },
    ];
    let replies: Vec<Reply> = [begin, row]
        .into_iter()
        .chain(ends.into_iter().map(Reply::End))
        .collect();
    for reply in &replies {
        let line = reply.to_line();
        text.push_str(&format!("reply: {line}\n"));
        // Read back as the coordinator reads it; f64 compared by bits.
        assert_eq!(
            format!("{:?}", Reply::from_line(&line).unwrap()),
            format!("{reply:?}")
        );
    }
    assert_eq!(
        Request::parse(&request.to_line()).unwrap().unwrap(),
        request
    );
    insta::assert_snapshot!("in-process", text);
}
