//! Domain → wire → JSON → wire → domain is the identity, bit for bit in every f64 (the
//! participants' arithmetic must see exactly the coordinator's numbers): on every message of
//! the snapshot networks, and on arbitrary messages (proptest) with any finite f64,
//! subnormals and -0.0 included. Also: what the wire refuses.

use crate::messages as common;
use cosync_core::element::{EdgeElement, EdgeLaw, ExosystemElement, NodeControl, PlantElement};
use cosync_core::method::Method;
use cosync_core::models::{
    ControllerMode, DynamicEdge, EdgeController, EdgeDynamics, Exosystem, NodeController,
    Nonlinearity, Plant, StackedExosystem,
};
use cosync_core::network::{
    CustomElement, EdgeWiring, ElementConfig, NodeWiring, ParticipantConfig, ParticipantKind,
};
use cosync_core::schedule::Plan;
use cosync_core::topology::{CustomAgent, Location};
use cosync_runtime::plane::{DataPlaneKind, ServiceSpec};
use cosync_runtime::protocol::{AgentConfig, Hello, InputWiring, RunInfo, Start};
use cosync_runtime::transport::RunLocation;
use cosync_runtime::wire::method::MethodError;
use cosync_runtime::wire::{ConfigError, InvalidConfig, StartLineError};
use proptest::prelude::*;

/// Equal, and equal in every bit: `Debug` prints each f64 as its shortest round-trip form,
/// so it tells -0.0 from 0.0 and any two distinct finite values apart (`==` alone does not).
fn assert_identical<T: PartialEq + std::fmt::Debug>(back: &T, orig: &T) {
    assert_eq!(back, orig);
    assert_eq!(format!("{back:?}"), format!("{orig:?}"));
}

fn round_trip_config(c: &AgentConfig) -> AgentConfig {
    AgentConfig::from_line(&c.to_line()).unwrap_or_else(|e| panic!("{e}: {}", c.to_line()))
}

#[test]
fn every_snapshot_message_survives_the_round_trip() {
    for name in common::TOPOLOGIES {
        survives_the_round_trip(name);
    }
}

/// The plant families' wire forms (`cosync_core::plants`): what the agent rebuilds is the
/// coordinator's plant, every f64 and every expression tree identical.
#[test]
fn the_plant_families_survive_the_round_trip() {
    for name in ["fitzhugh-nagumo", "equations-vdp"] {
        survives_the_round_trip(name);
    }
}

fn survives_the_round_trip(name: &str) {
    {
        let network = common::network(name);
        let configs: Vec<AgentConfig> = (0..network.participants.len())
            .map(|i| common::config(&network, i))
            .collect();
        let hellos: Vec<Hello> = configs.iter().map(common::hello).collect();
        for c in &configs {
            assert_identical(&round_trip_config(c), c);
        }
        for h in &hellos {
            assert_identical(&Hello::from_line(&h.to_line()).unwrap(), h);
        }
        for s in common::starts(&network, &hellos) {
            assert_identical(&Start::from_line(&s.to_line()).unwrap(), &s);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Arbitrary messages.

fn num() -> impl Strategy<Value = f64> {
    use proptest::num::f64 as f;
    f::POSITIVE | f::NEGATIVE | f::NORMAL | f::SUBNORMAL | f::ZERO
}

fn nums(len: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(num(), len)
}

fn text() -> impl Strategy<Value = String> {
    "\\PC{0,8}"
}

fn mode() -> impl Strategy<Value = ControllerMode> {
    prop_oneof![
        Just(ControllerMode::Full),
        Just(ControllerMode::Adaptive),
        Just(ControllerMode::InternalModel),
        Just(ControllerMode::Static),
    ]
}

fn exosystem() -> impl Strategy<Value = Exosystem> {
    (1usize..4)
        .prop_flat_map(|m| (nums(m * m), nums(m)).prop_map(move |(s, r)| Exosystem { m, s, r }))
}

fn nonlinearity() -> impl Strategy<Value = Nonlinearity> {
    prop_oneof![
        (num(), num()).prop_map(|(c3, c1)| Nonlinearity::Cubic { c3, c1 }),
        (0usize..4).prop_flat_map(
            |k| (nums(k + 1), nums(k)).prop_map(|(slopes, breakpoints)| {
                Nonlinearity::PiecewiseLinear {
                    slopes,
                    breakpoints,
                }
            })
        ),
    ]
}

fn plant() -> impl Strategy<Value = Plant> {
    prop_oneof![
        num().prop_map(Plant::van_der_pol),
        (num(), num(), nonlinearity()).prop_map(|(c1, c2, phi)| Plant::chua(c1, c2, phi)),
        (1usize..4).prop_flat_map(|n| {
            (
                nums(n * n),
                nums(n),
                nums(n),
                nonlinearity(),
                prop::option::of(nums(n * n)),
            )
                .prop_map(|(a, b, c, phi, p)| Plant::lure(a, b, c, phi, p))
        }),
    ]
}

fn node_control() -> impl Strategy<Value = NodeControl> {
    prop_oneof![
        (mode(), num(), num(), prop::option::of(exosystem())).prop_map(
            |(mode, gamma, gain, internal_model)| {
                NodeControl::Theorem1(NodeController {
                    mode,
                    gamma,
                    gain,
                    internal_model,
                })
            }
        ),
        (num(), prop::option::of(exosystem())).prop_map(|(gamma, internal_model)| {
            NodeControl::EdgeWiseAdaptive {
                gamma,
                internal_model,
            }
        }),
    ]
}

fn edge_law() -> impl Strategy<Value = EdgeLaw> {
    prop_oneof![
        (
            mode(),
            num(),
            num(),
            prop::collection::vec(exosystem(), 0..3)
        )
            .prop_flat_map(|(mode, delta, gain, blocks)| {
                let internal_model = StackedExosystem { blocks };
                nums(internal_model.dim()).prop_map(move |h_row| {
                    EdgeLaw::Controller(EdgeController {
                        mode,
                        delta,
                        gain,
                        h_row,
                        internal_model: internal_model.clone(),
                        q: 1,
                    })
                })
            }),
        (
            prop_oneof![Just(EdgeDynamics::Integrator), Just(EdgeDynamics::Lag)],
            prop::option::of(num())
        )
            .prop_map(|(dynamics, adaptive_delta)| EdgeLaw::Dynamic(DynamicEdge {
                dynamics,
                adaptive_delta,
                q: 1,
            })),
        num().prop_map(|c| {
            let equations = cosync_core::models::EdgeEquations::build(
                vec!["p".into(), "w".into()],
                vec!["w".into(), "-c*p - w^2 + varrho".into()],
                vec!["p + tanh(varrho)".into()],
                [("c".to_string(), c)].into(),
            )
            .expect("valid equations");
            EdgeLaw::Dynamic(DynamicEdge {
                dynamics: EdgeDynamics::Equations(Box::new(equations)),
                adaptive_delta: None,
                q: 1,
            })
        }),
    ]
}

fn custom_agent() -> impl Strategy<Value = CustomAgent> {
    (
        (
            text(),
            prop::collection::vec(text(), 0..3),
            prop::option::of(text()),
        ),
        (num(), text(), any::<bool>()),
        (prop::option::of(nums(2)), prop::option::of(num())),
        (text(), 0usize..1000, 0usize..1000, text()),
    )
        .prop_map(
            |(
                (command, args, working_dir),
                (k, tag, feedthrough),
                (x0, sigma),
                (file, line, column, field),
            )| {
                CustomAgent {
                    command,
                    args,
                    working_dir,
                    params: serde_json::json!({ "k": k, "tag": tag, "nested": { "v": [k] } }),
                    feedthrough,
                    x0,
                    sigma,
                    location: Location { file, line, column },
                    field,
                    outputs: 1,
                }
            },
        )
}

fn element() -> impl Strategy<Value = ElementConfig> {
    let node_wiring = (
        prop::option::of(node_control()),
        any::<bool>(),
        nums(2),
        nums(1),
        nums(2),
    )
        .prop_map(
            |(control, disturbed, neighbor_weights, edge_b, control_x0)| NodeWiring {
                control,
                disturbed,
                neighbor_weights,
                edge_b,
                control_x0,
                extra_inputs: 0,
            },
        );
    prop_oneof![
        (
            plant(),
            prop::option::of(node_control()),
            any::<bool>(),
            nums(3),
            nums(2)
        )
            .prop_map(|(plant, control, disturbed, neighbor_weights, edge_b)| {
                ElementConfig::Plant(PlantElement {
                    plant,
                    control,
                    disturbed,
                    neighbor_weights,
                    edge_b,
                    extra_inputs: 0,
                })
            }),
        exosystem().prop_map(|model| ElementConfig::Exosystem(ExosystemElement { model })),
        (edge_law(), num(), num())
            .prop_map(|(law, b0, b1)| ElementConfig::Edge(EdgeElement { law, b: (b0, b1) })),
        (custom_agent(), node_wiring).prop_map(|(agent, w)| ElementConfig::Custom(CustomElement {
            agent,
            node: Some(w),
            edge: None,
        })),
        (custom_agent(), num(), num()).prop_map(|(agent, b0, b1)| ElementConfig::Custom(
            CustomElement {
                agent,
                node: None,
                edge: Some(EdgeWiring { b: (b0, b1) }),
            }
        )),
    ]
}

fn participant() -> impl Strategy<Value = ParticipantConfig> {
    (
        text(),
        prop_oneof![
            Just(ParticipantKind::Plant),
            Just(ParticipantKind::Exosystem),
            Just(ParticipantKind::Edge)
        ],
        0usize..10_000,
        element(),
        prop::collection::vec(num(), 0..5),
        prop::collection::vec(0usize..10_000, 0..5),
    )
        .prop_map(|(name, kind, id, element, x0, inputs)| ParticipantConfig {
            name,
            kind,
            id,
            element,
            x0,
            inputs,
        })
}

fn agent_config() -> impl Strategy<Value = AgentConfig> {
    (
        (text(), text(), text(), text(), text()),
        (any::<u32>(), num(), 0usize..10_000),
        participant(),
        (num(), any::<u64>(), any::<u64>()),
    )
        .prop_map(
            |(
                (id, secret, root, prefix, barrier),
                (pid, slice, index),
                participant,
                (h, steps, every),
            )| {
                AgentConfig {
                    control: None,
                    protocol: 1,
                    run: RunInfo {
                        id,
                        secret,
                        location: RunLocation { root, prefix },
                        barrier,
                        coordinator_pid: pid,
                        wait_slice_s: slice,
                    },
                    index,
                    participant,
                    h,
                    steps,
                    record_every: every,
                    events: Vec::new(),
                    first_step: 0,
                    first_h: None,
                    discrete_state: None,
                    checkpoint: None,
                }
            },
        )
}

fn names() -> impl Strategy<Value = Vec<String>> {
    prop::collection::vec(text(), 0..4)
}

fn hello() -> impl Strategy<Value = Hello> {
    (
        (any::<u32>(), text(), text()),
        (names(), names(), names()),
        prop::collection::vec(any::<bool>(), 0..4),
        prop::collection::vec(num(), 0..4),
        (prop::option::of(num()), any::<bool>(), any::<bool>()),
    )
        .prop_map(
            |(
                (protocol, secret, name),
                (states, outputs, signals),
                feedthrough,
                x0,
                (sigma, board, events),
            )| {
                Hello {
                    protocol,
                    secret,
                    name,
                    states,
                    outputs,
                    signals,
                    feedthrough,
                    x0,
                    sigma,
                    data_planes: if board {
                        vec![DataPlaneKind::Blackboard]
                    } else {
                        Vec::new()
                    },
                    events,
                }
            },
        )
}

fn service() -> impl Strategy<Value = ServiceSpec> {
    (
        text(),
        any::<u32>(),
        any::<u32>(),
        any::<u32>(),
        any::<u32>(),
    )
        .prop_map(
            |(name, len, max_publishers, max_subscribers, buffer)| ServiceSpec {
                name,
                len: len as usize,
                max_publishers: max_publishers as usize,
                max_subscribers: max_subscribers as usize,
                buffer: buffer as usize,
            },
        )
}

fn start() -> impl Strategy<Value = Start> {
    (
        (0usize..100, prop::option::of(0usize..100), 0usize..100),
        (any::<u32>(), prop::sample::select(Method::ALL.to_vec())),
        service(),
        prop::collection::vec((service(), text()), 0..4),
        (service(), any::<bool>(), any::<bool>()),
    )
        .prop_map(
            |(
                (level, output_round, derivative_round),
                (rounds, method),
                output,
                inputs,
                (records, board, events),
            )| Start {
                plan: Plan {
                    level,
                    output_round,
                    derivative_round,
                },
                rounds,
                method,
                output,
                inputs: inputs
                    .into_iter()
                    .map(|(service, source)| InputWiring { service, source })
                    .collect(),
                records,
                data_plane: if board {
                    DataPlaneKind::Blackboard
                } else {
                    DataPlaneKind::PubSub
                },
                events,
            },
        )
}

proptest! {
    #[test]
    fn any_config_survives_the_round_trip(c in agent_config()) {
        assert_identical(&round_trip_config(&c), &c);
    }

    #[test]
    fn any_hello_survives_the_round_trip(h in hello()) {
        assert_identical(&Hello::from_line(&h.to_line()).unwrap(), &h);
    }

    #[test]
    fn any_start_survives_the_round_trip(s in start()) {
        assert_identical(&Start::from_line(&s.to_line()).unwrap(), &s);
    }
}

// ---------------------------------------------------------------------------------------------
// What the wire refuses.

/// fig3-right's node 1 configuration as JSON, for editing.
fn node1_json() -> serde_json::Value {
    let network = common::network("fig3-right");
    serde_json::from_str(&common::config(&network, 0).to_line()).unwrap()
}

#[test]
fn another_protocol_version_is_named_before_any_missing_field() {
    let e = AgentConfig::from_line(r#"{"protocol": 3}"#).unwrap_err();
    assert!(matches!(e, ConfigError::Version { got: 3 }), "{e:?}");
    assert_eq!(
        e.to_string(),
        "coordinator speaks protocol 3, this agent 1 (and 2 for adaptive methods)"
    );
}

#[test]
fn a_config_missing_a_field_is_refused_naming_it() {
    let mut v = node1_json();
    v.as_object_mut().unwrap().remove("record_every");
    let e = AgentConfig::from_line(&v.to_string()).unwrap_err();
    assert!(matches!(e, ConfigError::Json(_)), "{e:?}");
    assert!(
        e.to_string().contains("missing field `record_every`"),
        "{e}"
    );
}

#[test]
fn an_internal_model_of_the_wrong_size_is_refused_at_the_handshake() {
    let mut v = node1_json();
    v["participant"]["element"]["control"]["internal_model"]["m"] = 2.into();
    let e = AgentConfig::from_line(&v.to_string()).unwrap_err();
    assert!(
        matches!(
            e,
            ConfigError::Invalid(InvalidConfig::Length {
                field: "internal_model.r",
                expected: 2,
                found: 1
            })
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "configuration is not valid: participant.element: internal_model.r: expected 2 numbers, found 1"
    );
}

#[test]
fn a_custom_element_must_carry_exactly_one_wiring() {
    let network = common::network("custom-plant");
    let mut v: serde_json::Value =
        serde_json::from_str(&common::config(&network, 0).to_line()).unwrap();
    let node = v["participant"]["element"]["node"].clone();
    v["participant"]["element"]["edge"] = serde_json::json!({ "b": [1.0, -1.0] });
    let e = AgentConfig::from_line(&v.to_string()).unwrap_err();
    assert!(
        matches!(
            e,
            ConfigError::Invalid(InvalidConfig::CustomWiring { both: true })
        ),
        "{e:?}"
    );
    let element = v["participant"]["element"].as_object_mut().unwrap();
    element.remove("edge");
    element.remove("node");
    let e = AgentConfig::from_line(&v.to_string()).unwrap_err();
    assert!(
        matches!(
            e,
            ConfigError::Invalid(InvalidConfig::CustomWiring { both: false })
        ),
        "{e:?}"
    );
    v["participant"]["element"]["node"] = node;
    assert!(AgentConfig::from_line(&v.to_string()).is_ok());
}

/// fig2-left's first start line as JSON, for editing.
fn start1_json() -> serde_json::Value {
    let network = common::network("fig2-left");
    let hellos: Vec<Hello> = (0..network.participants.len())
        .map(|i| common::hello(&common::config(&network, i)))
        .collect();
    serde_json::from_str(&common::starts(&network, &hellos)[0].to_line()).unwrap()
}

#[test]
fn a_start_line_with_a_method_this_agent_does_not_run_is_refused() {
    let mut v = start1_json();
    assert_eq!(v["method"]["name"], "rk4");
    assert!(Start::from_line(&v.to_string()).is_ok());
    v["method"]["name"] = "rk9".into();
    let e = Start::from_line(&v.to_string()).unwrap_err();
    assert!(
        matches!(&e, StartLineError::Method(MethodError::Unknown { name }) if name == "rk9"),
        "{e:?}"
    );
    // A known name with other coefficients would not compute what the coordinator expects.
    let mut v = start1_json();
    v["method"]["b"]["num"][1] = 3.into();
    let e = Start::from_line(&v.to_string()).unwrap_err();
    assert!(
        matches!(&e, StartLineError::Method(MethodError::Differs { name }) if name == "rk4"),
        "{e:?}"
    );
    let mut v = start1_json();
    v.as_object_mut().unwrap().remove("method");
    let e = Start::from_line(&v.to_string()).unwrap_err();
    assert!(e.to_string().contains("missing field `method`"), "{e}");
}

/// An FMU block is a custom participant wired by its params alone: its configuration goes
/// over the wire and back unchanged, and a block carrying node or edge wiring is refused.
#[test]
fn an_fmu_block_is_a_custom_element_without_node_or_edge_wiring() {
    let text = r#"
[simulation]
h = 0.01
t_end = 1.0
[graph]
nodes = 1
edges = []
[node_defaults]
plant = { model = "equations", states = ["x"], f = ["u"], y = "x", x0 = [0.0] }
[[block]]
name = "amp"
kind = "fmu"
path = "gain2.fmu"
inputs = ["u"]
outputs = ["y"]
parameters = { k = 3.0 }
[[connection]]
from = "node1.y"
to = "amp.u"
[[connection]]
from = "amp.y"
to = "node1.u"
"#;
    let topology = cosync_core::topology::parse(text, "t.toml", Some("base")).unwrap();
    let network = cosync_core::network::Network::build(&topology);
    let index = network.participants.len() - 1;
    let config = common::config(&network, index);
    let p = &config.participant;
    assert_eq!((p.kind, p.name.as_str()), (ParticipantKind::Block, "amp"));
    let ElementConfig::Custom(c) = &p.element else {
        panic!("{:?}", p.element);
    };
    assert!(c.node.is_none() && c.edge.is_none());
    let params = cosync_core::topology::FmuBlockConfig::from_json(&c.params).unwrap();
    assert_eq!(params.path, "base/gain2.fmu");
    assert_eq!((params.input_index, params.port_widths), (vec![0], vec![1]));
    assert_eq!(params.parameters, vec![("k".to_string(), 3.0)]);
    let back = AgentConfig::from_line(&config.to_line()).unwrap();
    assert_identical(&back, &config);
    let mut v: serde_json::Value = serde_json::from_str(&config.to_line()).unwrap();
    v["participant"]["element"]["edge"] = serde_json::json!({ "b": [1.0, -1.0] });
    let e = AgentConfig::from_line(&v.to_string()).unwrap_err();
    assert!(
        matches!(e, ConfigError::Invalid(InvalidConfig::BlockWiring)),
        "{e:?}"
    );
}
