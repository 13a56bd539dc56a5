//! The messages of a run's handshake, built the way the coordinator (runner/src/drive.rs)
//! and the agents (shared/runtime/src/agent.rs) build them, for the snapshot and round-trip
//! tests.

use cosync_core::network::{ElementConfig, Network, ParticipantKind};
use cosync_runtime::plane::DataPlaneKind;
use cosync_runtime::protocol::{AgentConfig, Hello, PROTOCOL_VERSION, RunInfo, Start};
use cosync_runtime::transport::RunLocation;

/// The networks whose messages are snapshot: the paper's figures with node and with edge
/// controllers, Chua plants, dynamic edges, Remark 1's edge-wise adaptive law, a Lur'e plant,
/// the custom-plant example, a network with custom edge elements and Fig. 2 left with blocks.
pub const TOPOLOGIES: &[&str] = &[
    "fig2-left",
    "fig3-right",
    "chua-network",
    "cor1",
    "remark1",
    "lure-example",
    "custom-plant",
    "custom-edge",
    "fig2-left-blocks",
];

/// Custom edge elements (with `args` and a `working_dir`) on the G2 graph of cor1.
const CUSTOM_EDGE: &str = r#"
name = "custom-edge"

[simulation]
h = 0.01
t_end = 1.0
record_every = 10
seed = 7

[graph]
nodes = 3
edges = [ { from = 1, to = 2 }, { from = 2, to = 3, weight = 0.5 } ]

[node_defaults]
plant = { model = "van-der-pol", nu = 1.0, x0 = { uniform = [-3.0, 3.0] } }
controller = { mode = "adaptive", gamma = 1.0 }

[edge_defaults]
custom = { command = "lag-edge", args = ["--fast", "2"], working_dir = "agents/run", params = { k = 1.5, tag = "x" }, feedthrough = true, x0 = [0.1] }

[[edge]]
id = 2
custom = { command = "./edge.py", feedthrough = true }
"#;

fn source(name: &str) -> (String, String) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    match name {
        "custom-edge" => (CUSTOM_EDGE.to_string(), "custom-edge.toml".into()),
        "fig2-left-blocks" => (
            std::fs::read_to_string(format!("{root}/examples/blocks/fig2-left-blocks.toml"))
                .expect("examples/blocks/fig2-left-blocks.toml"),
            "examples/blocks/fig2-left-blocks.toml".into(),
        ),
        "custom-plant" => (
            std::fs::read_to_string(format!("{root}/examples/custom-plant/topology.toml"))
                .expect("examples/custom-plant/topology.toml"),
            "examples/custom-plant/topology.toml".into(),
        ),
        _ => (
            std::fs::read_to_string(format!("{root}/topologies/{name}.toml"))
                .unwrap_or_else(|e| panic!("topologies/{name}.toml: {e}")),
            format!("topologies/{name}.toml"),
        ),
    }
}

/// The network of one of [`TOPOLOGIES`].
pub fn network(name: &str) -> Network {
    let (text, file) = source(name);
    let topology = cosync_core::topology::parse(&text, &file, Some("base"))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    Network::build(&topology)
}

pub fn run_info() -> RunInfo {
    RunInfo {
        id: "00c0ffee12345678".into(),
        secret: "0123456789abcdef00112233445566ff".into(),
        location: RunLocation {
            root: "/tmp/cosync-snapshot/run".into(),
            prefix: "cosync_00c0ffee_".into(),
        },
        barrier: "/tmp/cosync-snapshot/run/barrier".into(),
        coordinator_pid: 4242,
        wait_slice_s: 0.2,
    }
}

pub fn config(network: &Network, index: usize) -> AgentConfig {
    AgentConfig {
        control: None,
        protocol: PROTOCOL_VERSION,
        run: run_info(),
        index,
        participant: network.participants[index].clone(),
        h: 0.01,
        steps: 250,
        record_every: 10,
        events: Vec::new(),
        first_step: 0,
        first_h: None,
        discrete_state: None,
        checkpoint: None,
    }
}

/// The hello an agent sends: a built-in's from its element (as `agent::serve`), a custom
/// agent's made up from its declarations (its element is known only to itself).
pub fn hello(config: &AgentConfig) -> Hello {
    let p = &config.participant;
    let (states, outputs, signals, feedthrough, sigma) = match p.element.build() {
        Some(e) => (
            e.state_names(),
            e.output_names(),
            e.signal_names(),
            e.feedthrough(),
            e.sigma(),
        ),
        None => {
            let ElementConfig::Custom(c) = &p.element else {
                unreachable!("only custom elements have no built-in element")
            };
            let n = if p.x0.is_empty() { 2 } else { p.x0.len() };
            let signals = match p.kind {
                ParticipantKind::Edge => vec!["varrho".to_string()],
                _ => vec!["u".to_string(), "rho".to_string()],
            };
            (
                (1..=n).map(|k| format!("s{k}")).collect(),
                vec!["y".to_string()],
                signals,
                vec![c.feedthrough; p.inputs.len()],
                c.sigma,
            )
        }
    };
    let x0 = if p.x0.is_empty() {
        (0..states.len())
            .map(|k| 0.25 * k as f64 - 1.0 / 3.0)
            .collect()
    } else {
        p.x0.clone()
    };
    Hello {
        protocol: PROTOCOL_VERSION,
        secret: config.run.secret.clone(),
        name: p.name.clone(),
        states,
        outputs,
        signals,
        feedthrough,
        x0,
        sigma,
        // A built-in agent can use the blackboard; the made-up custom agent says nothing, as
        // one on another language binding does (its run then uses publish–subscribe).
        data_planes: if p.element.build().is_some() {
            vec![DataPlaneKind::Blackboard]
        } else {
            Vec::new()
        },
        events: false,
    }
}

/// The start lines, sized by the run's one sizing ([`cosync_runtime::protocol::start_lines`],
/// which runner/src/drive.rs and check-agent call), so the snapshots pin it too.
pub fn starts(network: &Network, hellos: &[Hello]) -> Vec<Start> {
    let ft: Vec<Vec<bool>> = hellos.iter().map(|h| h.feedthrough.clone()).collect();
    let sched =
        cosync_core::network::schedule(&network.participants, &ft).expect("no algebraic loop");
    let plane = cosync_runtime::protocol::agreed_plane(DataPlaneKind::default(), hellos);
    cosync_runtime::protocol::start_lines(network, hellos, &sched, Default::default(), plane).lines
}

/// Every handshake line of every participant of `name`, as the wire carries them.
pub fn messages(name: &str) -> String {
    let network = network(name);
    let configs: Vec<AgentConfig> = (0..network.participants.len())
        .map(|i| config(&network, i))
        .collect();
    let hellos: Vec<Hello> = configs.iter().map(hello).collect();
    let starts = starts(&network, &hellos);
    let mut text = String::new();
    for ((c, h), s) in configs.iter().zip(&hellos).zip(&starts) {
        text.push_str(&format!("{} config: {}\n", c.participant.name, c.to_line()));
        text.push_str(&format!("{} hello: {}\n", c.participant.name, h.to_line()));
        text.push_str(&format!("{} start: {}\n", c.participant.name, s.to_line()));
    }
    text
}
