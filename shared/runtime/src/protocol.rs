//! The participant protocol (docs/protocol.md is the language-neutral statement of it).
//!
//! Setup goes over the participant's stdin and stdout, one JSON document per line:
//! the coordinator writes an [`AgentConfig`], the participant answers a [`Hello`], the
//! coordinator writes a [`Start`]. Only the spawning coordinator holds those pipes, and the
//! participant checks the barrier segment carries the secret of its configuration, so a stray
//! process can neither configure a participant nor join a run. From then on the barrier
//! (control) and iceoryx2 (data) carry the run; every command and sample is tagged and the
//! sequence of commands is fixed by the schedule, see [`round_seq`].
//!
//! The messages here are domain types: they hold `cosync-core`'s participant and plan and
//! know nothing of JSON. Their JSON form is [`crate::wire`]'s (`to_line` / `from_line`).

use crate::plane::{DataPlaneKind, ServiceSpec};
use crate::transport::RunLocation;
use cosync_core::clock::Clock;
use cosync_core::method::Method;
use cosync_core::network::{ElementConfig, Network, ParticipantConfig, ParticipantKind};
use cosync_core::schedule::{Plan, Schedule};
use cosync_core::topology::Location;

/// Version of this protocol; a participant speaking another one is refused at handshake.
pub const PROTOCOL_VERSION: u32 = 1;
/// The version of an adaptive run's lines (docs/protocol.md §5a): protocol 1 plus the decide
/// command and the error reports. A participant that speaks only protocol 1 refuses it at
/// once, so an agent that cannot run an adaptive method never starts one.
pub const ADAPTIVE_PROTOCOL_VERSION: u32 = 2;

/// Whether this build speaks protocol `version`.
pub fn speaks(version: u32) -> bool {
    version == PROTOCOL_VERSION || version == ADAPTIVE_PROTOCOL_VERSION
}

pub use cosync_core::stage_timeout::{MAX_STAGE_TIMEOUT_S, MIN_STAGE_TIMEOUT_S, stage_timeout};

pub use cosync_core::clock::{PRIME_SEQ, SETUP_SEQ};

/// Seq of round `r` (1-based) of stage `s` of step `k`, with `rounds` rounds per stage: read
/// off the stage clock ([`cosync_core::clock::Clock`]) of `method`.
pub fn round_seq(method: Method, k: u64, s: u32, r: u32, rounds: u32) -> u64 {
    Clock::new(method, k, rounds, 1.0).round_seq(k, s, r)
}

/// Seq of the exit command of a run of `steps` steps: the first after the final evaluation
/// (stage 1 of step `steps`).
pub fn exit_seq(method: Method, steps: u64, rounds: u32) -> u64 {
    Clock::new(method, steps, rounds, 1.0).exit().seq
}

/// Facts about the run every participant needs.
#[derive(Clone, Debug, PartialEq)]
pub struct RunInfo {
    /// 16 hex digits; tags every sample.
    pub id: String,
    /// 32 hex digits; must match the barrier segment's.
    pub secret: String,
    pub location: RunLocation,
    /// Path of the barrier segment.
    pub barrier: String,
    /// The coordinator's pid: a participant whose parent is no longer this pid exits.
    pub coordinator_pid: u32,
    /// Seconds between liveness checks while waiting.
    pub wait_slice_s: f64,
}

/// A run id or secret that is not the hex number it must be.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RunInfoError {
    #[error("run id {id:?}: {source}")]
    RunId {
        id: String,
        source: std::num::ParseIntError,
    },
    #[error("secret must be 32 hex digits, got {len}")]
    SecretLength { len: usize },
    #[error("secret: {0}")]
    Secret(#[source] std::num::ParseIntError),
}

impl RunInfo {
    pub fn run_id(&self) -> Result<u64, RunInfoError> {
        u64::from_str_radix(&self.id, 16).map_err(|source| RunInfoError::RunId {
            id: self.id.clone(),
            source,
        })
    }

    pub fn secret_words(&self) -> Result<[u64; 2], RunInfoError> {
        if self.secret.len() != 32 {
            return Err(RunInfoError::SecretLength {
                len: self.secret.len(),
            });
        }
        // 32 bytes that are not all ASCII cannot be split at 16: refused as a bad digit.
        let word = |s: Option<&str>| {
            u64::from_str_radix(s.unwrap_or("-"), 16).map_err(RunInfoError::Secret)
        };
        Ok([word(self.secret.get(..16))?, word(self.secret.get(16..))?])
    }
}

/// Line 1 on a participant's stdin.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentConfig {
    pub protocol: u32,
    pub run: RunInfo,
    /// This participant's index (its barrier slot).
    pub index: usize,
    pub participant: ParticipantConfig,
    pub h: f64,
    pub steps: u64,
    pub record_every: u64,
    /// This participant's scheduled changes (`[[event]]`), in step order.
    pub events: Vec<cosync_core::event::Change>,
    /// The step a resumed run continues from (0 for a run from the start); the
    /// participant's `x0` is then its state at that step (docs/protocol.md, resume).
    pub first_step: u64,
    /// The step-size control of an adaptive method (protocol 2), `None` otherwise.
    pub control: Option<cosync_core::step_control::StepControl>,
    /// An adaptive run's first attempted step, when the participant cannot plan it from the
    /// start alone (a resumed run's controller, scheduled events of other participants);
    /// `None`: the controller's first step from `control`.
    pub first_h: Option<f64>,
    /// A resumed run: the participant's discrete state at the checkpoint
    /// ([`cosync_core::element::Element::discrete_state`]'s bytes), restored into its element
    /// before the hello; `None` when the checkpoint holds none for it.
    pub discrete_state: Option<Vec<u8>>,
    /// `--checkpoint-every`: a participant whose element has a discrete state writes it into
    /// this folder at every checkpoint step (docs/checkpoints.md).
    pub checkpoint: Option<Checkpoints>,
}

/// Where a participant writes its discrete state for the checkpoints, and how often.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Checkpoints {
    /// The results folder (the checkpoints' own).
    pub dir: std::path::PathBuf,
    /// Every this many steps (the run's `--checkpoint-every`).
    pub every: u64,
}

/// Line 1 on a participant's stdout.
#[derive(Clone, Debug, PartialEq)]
pub struct Hello {
    pub protocol: u32,
    /// The secret of the configuration, echoed.
    pub secret: String,
    pub name: String,
    pub states: Vec<String>,
    pub outputs: Vec<String>,
    pub signals: Vec<String>,
    /// Per input port: do the outputs depend on it in the same stage?
    pub feedthrough: Vec<bool>,
    /// The initial state the participant will integrate from.
    pub x0: Vec<f64>,
    /// Optional: a plant's σ of eq. (Dissipation) as the model states it (the SDK sends
    /// `Plant::sigma()`). The coordinator refuses a run whose topology states another `sigma`.
    pub sigma: Option<f64>,
    /// The data planes this participant can use besides publish–subscribe, which every
    /// participant can (an agent that does not say is publish–subscribe only).
    pub data_planes: Vec<DataPlaneKind>,
    /// The element has discrete events ([`cosync_core::element::Element::has_events`]).
    pub events: bool,
}

/// One input port's wiring.
#[derive(Clone, Debug, PartialEq)]
pub struct InputWiring {
    pub service: ServiceSpec,
    /// Name of the publishing participant.
    pub source: String,
}

/// Line 2 on a participant's stdin: wiring, the schedule and the integration method.
#[derive(Clone, Debug, PartialEq)]
pub struct Start {
    pub plan: Plan,
    /// Rounds per stage.
    pub rounds: u32,
    /// The method every participant integrates with (its stages are the clock's).
    pub method: Method,
    pub output: ServiceSpec,
    pub inputs: Vec<InputWiring>,
    pub records: ServiceSpec,
    /// The plane of `output` and `inputs` (records are always publish–subscribe).
    pub data_plane: DataPlaneKind,
    /// Some participant has events: everyone steps attempt by attempt, whatever the method.
    pub events: bool,
}

/// Every participant's start line and the coordinator's record service.
#[derive(Clone, Debug, PartialEq)]
pub struct StartLines {
    pub lines: Vec<Start>,
    /// The records service as the coordinator subscribes to it.
    pub records: ServiceSpec,
}

/// What sizing a run's services needs to know of one participant: its name, the
/// participants its input ports read (in port order), and from its hello the length of its
/// output and of its record.
#[derive(Clone, Copy, Debug)]
pub struct Wiring<'a> {
    pub name: &'a str,
    pub inputs: &'a [usize],
    pub outputs: usize,
    pub record_len: usize,
}

/// The start lines of a run of `network` with `method`, whose participants said `hellos`, on
/// `sched`, its outputs on `plane` (see [`start_lines_wired`]).
pub fn start_lines(
    network: &Network,
    hellos: &[Hello],
    sched: &Schedule,
    method: Method,
    plane: DataPlaneKind,
) -> StartLines {
    let wiring: Vec<Wiring> = network
        .participants
        .iter()
        .zip(hellos)
        .map(|(p, h)| Wiring {
            name: &p.name,
            inputs: &p.inputs,
            outputs: h.outputs.len(),
            record_len: h.states.len() + h.outputs.len() + h.signals.len(),
        })
        .collect();
    let mut lines = start_lines_wired(&wiring, sched, method, plane);
    // One participant with events makes the whole network step attempt by attempt.
    let events = hellos.iter().any(|h| h.events);
    for line in &mut lines.lines {
        line.events = events;
    }
    lines
}

/// The data plane a run asked for `requested` uses: publish–subscribe unless every
/// participant's hello says it can use the requested one.
pub fn agreed_plane(requested: DataPlaneKind, hellos: &[Hello]) -> DataPlaneKind {
    if requested == DataPlaneKind::PubSub
        || hellos.iter().all(|h| h.data_planes.contains(&requested))
    {
        requested
    } else {
        DataPlaneKind::PubSub
    }
}

/// Sizes every service from the wiring: one output service per participant (one publisher,
/// a subscriber per reader — at least one, so the coordinator or `check-agent` can read an
/// output nobody else does — 4 samples of buffer), one records service (every participant
/// publishes, the coordinator reads up to two steps' worth). The one sizing of a run's
/// services: `coordinator run` and `coordinator check-agent` both call it.
pub fn start_lines_wired(
    wiring: &[Wiring],
    sched: &Schedule,
    method: Method,
    plane: DataPlaneKind,
) -> StartLines {
    let n = wiring.len();
    let mut readers = vec![0usize; n];
    for p in wiring {
        for &s in p.inputs {
            readers[s] += 1;
        }
    }
    let out_spec = |q: usize| ServiceSpec {
        name: format!("out/{}", wiring[q].name),
        len: wiring[q].outputs,
        max_publishers: 1,
        max_subscribers: readers[q].max(1),
        buffer: 4,
    };
    let records = ServiceSpec {
        name: "records".into(),
        len: 0,
        max_publishers: n,
        max_subscribers: 1,
        buffer: 2 * n + 2,
    };
    let lines = wiring
        .iter()
        .enumerate()
        .map(|(i, p)| Start {
            plan: sched.plans[i].clone(),
            rounds: sched.rounds as u32,
            method,
            output: out_spec(i),
            inputs: p
                .inputs
                .iter()
                .map(|&s| InputWiring {
                    service: out_spec(s),
                    source: wiring[s].name.to_string(),
                })
                .collect(),
            records: ServiceSpec {
                len: p.record_len,
                ..records.clone()
            },
            data_plane: plane,
            events: false,
        })
        .collect();
    StartLines { lines, records }
}

/// Why the coordinator refuses a participant's hello. Every variant but
/// [`TopologyX0`](Self::TopologyX0) and [`Sigma`](Self::Sigma) is the agent's fault; those two
/// are bad input in the topology ([`HelloError::is_bad_input`]), reported against its field.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum HelloError {
    #[error("speaks protocol version {got}, this coordinator {PROTOCOL_VERSION}")]
    Version { got: u32 },
    #[error("handshake secret does not match this run")]
    Secret,
    #[error("calls itself {got:?}, its configuration names it {expected:?}")]
    Name { got: String, expected: String },
    #[error("declares feedthrough for {declared} inputs, it has {inputs}")]
    Feedthrough { declared: usize, inputs: usize },
    #[error("declares {declared} outputs, a {kind:?} has exactly {expected} (q = {expected})")]
    Outputs {
        declared: usize,
        kind: ParticipantKind,
        /// The network's output dimension q.
        expected: usize,
    },
    #[error("declares {states} states but an initial state of length {x0}")]
    X0Length { states: usize, x0: usize },
    /// A custom agent's topology `x0` (its own states, without the node controller's) does
    /// not have as many numbers as the agent declares states.
    #[error(
        "{location}: {field}: expected {} number{} (the agent declares the states {}), found {found}",
        states.len(),
        if states.len() == 1 { "" } else { "s" },
        states.join(", ")
    )]
    TopologyX0 {
        location: Location,
        /// `node[i].plant.x0` or `edge[g].custom.x0`.
        field: String,
        /// The agent's own states (the controller's removed).
        states: Vec<String>,
        found: usize,
    },
    #[error(
        "{location}: {field}: the topology states σ = {stated}, but the agent's own σ (its hello, Plant::sigma()) is {own} (expected the agent's value, or no `sigma`)"
    )]
    Sigma {
        location: Location,
        /// `node[i].plant.sigma`.
        field: String,
        stated: f64,
        own: f64,
    },
    #[error("its initial state differs from the topology's")]
    X0Differs,
}

impl HelloError {
    /// Whether the topology, not the agent, is at fault (exit code 2).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, Self::TopologyX0 { .. } | Self::Sigma { .. })
    }
}

/// The topology field of participant `p`'s `what` (`node[3].plant.x0`, `edge[2].custom.x0`).
fn topology_field(p: &ParticipantConfig, what: &str) -> String {
    match p.kind {
        ParticipantKind::Edge => format!("edge[{}].custom.{what}", p.id),
        ParticipantKind::Block => format!("block[{}].{what}", p.id),
        _ => format!("node[{}].plant.{what}", p.id),
    }
}

/// How many outputs participant `p` publishes: q for a built-in plant or edge,
/// a custom plant's `outputs` (1 for a custom edge).
fn expected_outputs(p: &ParticipantConfig) -> usize {
    use cosync_core::element::EdgeModel;
    match &p.element {
        ElementConfig::Plant(e) => e.plant.outputs(),
        ElementConfig::Edge(e) => e.law.outputs(),
        ElementConfig::Exosystem(e) => e.model.q(),
        ElementConfig::Block(b) => b.block.output_names().len(),
        ElementConfig::Custom(c) => c.outputs,
    }
}

/// Checks participant `p`'s hello against its configuration and this run's `secret`, in the
/// order a reader would: protocol, secret, name, ports, dimensions, then what the topology
/// states about a custom agent (its `x0` length, its `sigma`) and the initial state.
/// `protocol` is the version of the run's configuration lines (an adaptive run's is
/// [`ADAPTIVE_PROTOCOL_VERSION`]), which the hello must answer in.
pub fn check_hello(
    hello: &Hello,
    p: &ParticipantConfig,
    secret: &str,
    protocol: u32,
) -> Result<(), HelloError> {
    if hello.protocol != protocol {
        return Err(HelloError::Version {
            got: hello.protocol,
        });
    }
    if hello.secret != secret {
        return Err(HelloError::Secret);
    }
    if hello.name != p.name {
        return Err(HelloError::Name {
            got: hello.name.clone(),
            expected: p.name.clone(),
        });
    }
    if hello.feedthrough.len() != p.inputs.len() {
        return Err(HelloError::Feedthrough {
            declared: hello.feedthrough.len(),
            inputs: p.inputs.len(),
        });
    }
    let expected = expected_outputs(p);
    if hello.outputs.len() != expected && p.kind != ParticipantKind::Exosystem {
        return Err(HelloError::Outputs {
            declared: hello.outputs.len(),
            kind: p.kind,
            expected,
        });
    }
    if hello.x0.len() != hello.states.len() {
        return Err(HelloError::X0Length {
            states: hello.states.len(),
            x0: hello.x0.len(),
        });
    }
    if let ElementConfig::Custom(c) = &p.element {
        if !p.x0.is_empty() && hello.states.len() != p.x0.len() {
            // The topology's x0 is the plant's (or edge's) own states; cosync appends the
            // node controller's. Bad input, reported against the field written.
            let extra = c.node.as_ref().map_or(0, |w| w.control_x0.len());
            let own = hello.states.len().saturating_sub(extra);
            return Err(HelloError::TopologyX0 {
                location: c.location.clone(),
                field: topology_field(p, "x0"),
                states: hello.states[..own].to_vec(),
                found: p.x0.len().saturating_sub(extra),
            });
        }
        if let (Some(stated), Some(own)) = (c.sigma, hello.sigma)
            && stated != own
        {
            return Err(HelloError::Sigma {
                location: c.location.clone(),
                field: topology_field(p, "sigma"),
                stated,
                own,
            });
        }
    }
    if !p.x0.is_empty() && hello.x0 != p.x0 {
        return Err(HelloError::X0Differs);
    }
    Ok(())
}

/// Why a participant refuses its start line.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum StartError {
    #[error("start wires {wired} input ports, the configuration lists {inputs}")]
    Inputs { wired: usize, inputs: usize },
    #[error("start plans {rounds} rounds per stage")]
    NoRounds { rounds: u32 },
    #[error("start plan {plan:?} does not fit {rounds} rounds per stage")]
    Plan { plan: Plan, rounds: u32 },
}

/// Checks a start line against the participant's configuration: one service per input port
/// and a plan whose rounds exist (level 0 publishes at the end of the previous stage, so it
/// has no output round; any other level publishes no later than its derivative round).
pub fn check_start(start: &Start, p: &ParticipantConfig) -> Result<(), StartError> {
    if start.inputs.len() != p.inputs.len() {
        return Err(StartError::Inputs {
            wired: start.inputs.len(),
            inputs: p.inputs.len(),
        });
    }
    if start.rounds == 0 {
        return Err(StartError::NoRounds {
            rounds: start.rounds,
        });
    }
    let plan = &start.plan;
    let rounds = start.rounds as usize;
    let fits = (1..=rounds).contains(&plan.derivative_round)
        && match plan.output_round {
            None => plan.level == 0,
            Some(r) => plan.level > 0 && r >= 1 && r <= plan.derivative_round,
        };
    if !fits {
        return Err(StartError::Plan {
            plan: plan.clone(),
            rounds: start.rounds,
        });
    }
    Ok(())
}

#[cfg(test)]
mod message_tests {
    use super::*;

    use cosync_core::element::{ExosystemElement, NodeControl};
    use cosync_core::models::{ControllerMode, Exosystem, NodeController};
    use cosync_core::network::{CustomElement, NodeWiring};
    use cosync_core::topology::CustomAgent;

    const SECRET: &str = "0123456789abcdef0123456789abcdef";

    /// A custom plant at node 3 with one controller state, its topology x0 (2 plant states
    /// + 1) and σ = 1.
    fn custom_plant() -> ParticipantConfig {
        let control = NodeControl::Theorem1(NodeController {
            mode: ControllerMode::Adaptive,
            gamma: 1.0,
            gain: 1.0,
            internal_model: None,
        });
        ParticipantConfig {
            name: "node3".into(),
            kind: ParticipantKind::Plant,
            id: 3,
            element: ElementConfig::Custom(CustomElement {
                agent: CustomAgent {
                    command: "agent".into(),
                    args: Vec::new(),
                    working_dir: None,
                    params: serde_json::json!({}),
                    feedthrough: false,
                    x0: Some(vec![1.0, 2.0]),
                    sigma: Some(1.0),
                    location: Location {
                        file: "t.toml".into(),
                        line: 4,
                        column: 9,
                    },
                    field: "node[3].plant.command".into(),
                    outputs: 1,
                },
                node: Some(NodeWiring {
                    control: Some(control),
                    disturbed: false,
                    neighbor_weights: vec![1.0],
                    edge_b: Vec::new(),
                    control_x0: vec![0.0],
                    extra_inputs: 0,
                }),
                edge: None,
            }),
            x0: vec![1.0, 2.0, 0.0],
            inputs: vec![0],
        }
    }

    fn good_hello() -> Hello {
        Hello {
            protocol: PROTOCOL_VERSION,
            secret: SECRET.into(),
            name: "node3".into(),
            states: vec!["v".into(), "w".into(), "k".into()],
            outputs: vec!["y".into()],
            signals: vec!["u".into(), "rho".into()],
            feedthrough: vec![false],
            x0: vec![1.0, 2.0, 0.0],
            sigma: Some(1.0),
            data_planes: Vec::new(),
            events: false,
        }
    }

    #[test]
    fn check_hello_names_each_fault_by_its_variant() {
        let p = custom_plant();
        assert_eq!(
            check_hello(&good_hello(), &p, SECRET, PROTOCOL_VERSION),
            Ok(())
        );
        let fault = |edit: &dyn Fn(&mut Hello)| {
            let mut h = good_hello();
            edit(&mut h);
            check_hello(&h, &p, SECRET, PROTOCOL_VERSION).unwrap_err()
        };
        assert_eq!(fault(&|h| h.protocol = 2), HelloError::Version { got: 2 });
        assert_eq!(fault(&|h| h.secret.clear()), HelloError::Secret);
        assert!(matches!(
            fault(&|h| h.name = "node4".into()),
            HelloError::Name { .. }
        ));
        assert_eq!(
            fault(&|h| h.feedthrough.push(true)),
            HelloError::Feedthrough {
                declared: 2,
                inputs: 1
            }
        );
        assert_eq!(
            fault(&|h| h.outputs.clear()),
            HelloError::Outputs {
                declared: 0,
                kind: ParticipantKind::Plant,
                expected: 1
            }
        );
        assert_eq!(
            fault(&|h| h.x0.pop().map(drop).unwrap_or(())),
            HelloError::X0Length { states: 3, x0: 2 }
        );
        let e = fault(&|h| {
            h.states.insert(0, "z".into());
            h.x0.push(0.0);
        });
        assert!(e.is_bad_input());
        assert_eq!(
            e.to_string(),
            "t.toml:4:9: node[3].plant.x0: expected 3 numbers (the agent declares the states z, v, w), found 2"
        );
        let e = fault(&|h| h.sigma = Some(0.5));
        assert!(e.is_bad_input());
        assert!(
            e.to_string().starts_with(
                "t.toml:4:9: node[3].plant.sigma: the topology states σ = 1, but the agent's own σ"
            ),
            "{e}"
        );
        let e = fault(&|h| h.x0[0] = -1.0);
        assert_eq!(e, HelloError::X0Differs);
        assert!(!e.is_bad_input());
    }

    #[test]
    fn an_exosystem_may_declare_any_number_of_outputs() {
        let p = ParticipantConfig {
            name: "exo1".into(),
            kind: ParticipantKind::Exosystem,
            id: 1,
            element: ElementConfig::Exosystem(ExosystemElement {
                model: Exosystem::constant(),
            }),
            x0: vec![0.5],
            inputs: Vec::new(),
        };
        let hello = Hello {
            name: "exo1".into(),
            states: vec!["w1".into()],
            outputs: vec!["d".into(), "d2".into()],
            signals: Vec::new(),
            feedthrough: Vec::new(),
            x0: vec![0.5],
            sigma: None,
            ..good_hello()
        };
        assert_eq!(check_hello(&hello, &p, SECRET, PROTOCOL_VERSION), Ok(()));
    }

    #[test]
    fn check_start_refuses_a_plan_that_does_not_fit_and_missing_ports() {
        let p = custom_plant();
        let spec = ServiceSpec {
            name: "out/node1".into(),
            len: 1,
            max_publishers: 1,
            max_subscribers: 1,
            buffer: 4,
        };
        let start = |level, output_round, derivative_round, rounds, inputs: usize| Start {
            plan: Plan {
                level,
                output_round,
                derivative_round,
            },
            rounds,
            method: Method::default(),
            output: spec.clone(),
            inputs: (0..inputs)
                .map(|_| InputWiring {
                    service: spec.clone(),
                    source: "node1".into(),
                })
                .collect(),
            records: spec.clone(),
            data_plane: DataPlaneKind::PubSub,
            events: false,
        };
        assert_eq!(check_start(&start(0, None, 1, 1, 1), &p), Ok(()));
        assert_eq!(check_start(&start(1, Some(1), 2, 2, 1), &p), Ok(()));
        assert_eq!(check_start(&start(1, Some(2), 2, 2, 1), &p), Ok(()));
        assert_eq!(
            check_start(&start(0, None, 1, 1, 0), &p),
            Err(StartError::Inputs {
                wired: 0,
                inputs: 1
            })
        );
        assert_eq!(
            check_start(&start(0, None, 1, 0, 1), &p),
            Err(StartError::NoRounds { rounds: 0 })
        );
        for bad in [
            start(0, None, 2, 1, 1),
            start(0, None, 0, 1, 1),
            start(0, Some(1), 1, 1, 1),
            start(1, None, 1, 1, 1),
            start(1, Some(2), 1, 2, 1),
        ] {
            assert!(
                matches!(check_start(&bad, &p), Err(StartError::Plan { .. })),
                "{:?}",
                bad.plan
            );
        }
    }

    #[test]
    fn run_info_errors_are_typed() {
        let info = |id: &str, secret: &str| RunInfo {
            id: id.into(),
            secret: secret.into(),
            location: RunLocation {
                root: "r".into(),
                prefix: "p".into(),
            },
            barrier: "b".into(),
            coordinator_pid: 1,
            wait_slice_s: 0.2,
        };
        assert_eq!(info("ff", SECRET).run_id(), Ok(255));
        assert!(matches!(
            info("xyz", SECRET).run_id(),
            Err(RunInfoError::RunId { .. })
        ));
        assert_eq!(
            info("1", SECRET).secret_words(),
            Ok([0x0123456789abcdef, 0x0123456789abcdef])
        );
        assert_eq!(
            info("1", "abc").secret_words(),
            Err(RunInfoError::SecretLength { len: 3 })
        );
        assert!(matches!(
            info("1", &"g".repeat(32)).secret_words(),
            Err(RunInfoError::Secret(_))
        ));
        // 32 bytes, not splittable at 16: a bad digit, not a panic.
        let odd = format!("{}é{}", "0".repeat(15), "0".repeat(15));
        assert_eq!(odd.len(), 32);
        assert!(matches!(
            info("1", &odd).secret_words(),
            Err(RunInfoError::Secret(_))
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// check-agent's scripted run: the agent reads two sources nobody else reads, and its
    /// output is read by no participant (check-agent subscribes).
    #[test]
    fn start_lines_size_every_service_from_the_wiring() {
        let names: Vec<String> = ["node1", "exo1", "node2"].map(String::from).to_vec();
        let inputs = [vec![1, 2], Vec::new(), Vec::new()];
        let sched = cosync_core::schedule::plan(
            &names,
            &inputs,
            &[vec![false, true], Vec::new(), Vec::new()],
        )
        .unwrap();
        let wiring: Vec<Wiring> = (0..3)
            .map(|i| Wiring {
                name: &names[i],
                inputs: &inputs[i],
                outputs: 1,
                record_len: if i == 0 { 5 } else { 1 },
            })
            .collect();
        let starts = start_lines_wired(&wiring, &sched, Method::default(), DataPlaneKind::PubSub);
        assert_eq!(
            (starts.records.name.as_str(), starts.records.len),
            ("records", 0)
        );
        assert_eq!(
            (starts.records.max_publishers, starts.records.buffer),
            (3, 8)
        );
        let agent = &starts.lines[0];
        assert_eq!(agent.plan, sched.plans[0]);
        assert_eq!(agent.rounds as usize, sched.rounds);
        assert_eq!(agent.output.name, "out/node1");
        assert_eq!(agent.output.max_subscribers, 1);
        assert_eq!(agent.records.len, 5);
        assert_eq!(starts.lines[1].records.len, 1);
        let read: Vec<(&str, &str, usize)> = agent
            .inputs
            .iter()
            .map(|w| {
                (
                    w.source.as_str(),
                    w.service.name.as_str(),
                    w.service.max_subscribers,
                )
            })
            .collect();
        assert_eq!(read, [("exo1", "out/exo1", 1), ("node2", "out/node2", 1)]);
        // A second reader of node2 raises its subscribers, and only its.
        let inputs = [vec![1, 2], vec![2], Vec::new()];
        let sched = cosync_core::schedule::plan(
            &names,
            &inputs,
            &[vec![false, false], vec![false], Vec::new()],
        )
        .unwrap();
        let wiring: Vec<Wiring> = (0..3)
            .map(|i| Wiring {
                inputs: &inputs[i],
                ..wiring[i]
            })
            .collect();
        let starts = start_lines_wired(&wiring, &sched, Method::default(), DataPlaneKind::PubSub);
        let subs: Vec<usize> = starts
            .lines
            .iter()
            .map(|l| l.output.max_subscribers)
            .collect();
        assert_eq!(subs, [1, 1, 2]);
        assert_eq!(starts.lines[1].inputs[0].service, starts.lines[2].output);
    }

    #[test]
    fn seqs_are_consecutive_and_exit_follows_the_final_evaluation() {
        for method in Method::ALL {
            for rounds in 1..4u32 {
                let mut expected = 3;
                for k in 0..3u64 {
                    for s in 1..=method.stages() {
                        for r in 1..=rounds {
                            assert_eq!(round_seq(method, k, s, r, rounds), expected);
                            expected += 1;
                        }
                    }
                }
                // Final evaluation of a 2-step run: step 2, stage 1, then exit.
                assert_eq!(
                    round_seq(method, 2, 1, rounds, rounds) + 1,
                    exit_seq(method, 2, rounds)
                );
            }
        }
    }
}
