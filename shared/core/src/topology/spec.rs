//! The validated, typed form of a topology: what every other part of cosync works from.
//! Produced only by [`super::parse`]; random initial states are already drawn.

use crate::graph::Graph;
use crate::models::{ControllerMode, DynamicEdge, Exosystem, Plant};

/// A place in a topology file, for messages about it.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Location {
    pub file: String,
    /// 1-based line and column.
    pub line: usize,
    pub column: usize,
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}:{}", self.file, self.line, self.column)
    }
}

/// A whole validated topology.
#[derive(Clone, Debug, PartialEq)]
pub struct Topology {
    /// Short name (file stem unless `name` is given).
    pub name: String,
    pub description: String,
    pub simulation: Simulation,
    pub graph: Graph,
    /// One per node, node i + 1 at index i.
    pub nodes: Vec<NodeSpec>,
    /// One per graph edge, in the order of `graph.edges` (edge g + 1 at index g).
    pub edges: Vec<EdgeSpec>,
    /// `[[event]]` entries, sorted by step (file order within a step).
    pub events: Vec<EventSpec>,
    /// Which machine runs each node and edge (all local without `[hosts]`).
    pub placement: Placement,
    /// The output dimension q of every plant (`y_i ∈ ℝ^q`; 1 in the paper's
    /// examples): the same for every node, checked.
    pub q: usize,
    /// How `[graph] generator` built `graph` (`None` for an edge list or incidence matrix).
    pub generated: Option<GeneratedGraph>,
    /// `[[block]]`s, in file order (docs/blocks.md).
    pub blocks: Vec<BlockSpec>,
    /// `[[connection]]`s, in file order, every one checked to join an existing output to an
    /// existing input.
    pub connections: Vec<ConnectionSpec>,
}

/// A `[[block]]`: a built-in block participant with its own name.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockSpec {
    pub name: String,
    pub block: crate::blocks::Block,
    /// Its initial state (the block's states; empty for a stateless block).
    pub x0: Vec<f64>,
    /// Where the entry is (its `name`), for messages.
    pub at: Location,
}

/// A `[[connection]]`: one output drives one input.
#[derive(Clone, Debug, PartialEq)]
pub struct ConnectionSpec {
    pub from: Source,
    pub to: Sink,
    /// Where the entry is (its `from`), for messages.
    pub at: Location,
}

/// An output a connection reads (0-based indices).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// `name.y` of block `block`, output `output`.
    Block { block: usize, output: usize },
    /// `node<i>.y`, the plant output of node `i`.
    Node(usize),
    /// `edge<g>.v`, what edge element `g` computes (before any block replaces it).
    Edge(usize),
    /// `exo<i>.d`, the disturbance of node `i`'s exosystem.
    Exosystem(usize),
}

/// An input a connection drives (0-based indices).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sink {
    /// Input `input` of block `block`.
    Block { block: usize, input: usize },
    /// `node<i>.u`: added to node `i`'s plant input `u_i`.
    Node(usize),
    /// `edge<g>.v`: replaces edge `g`'s `v_g` where its nodes read it.
    Edge(usize),
    /// `edge<g>.y<i>`: replaces node `node`'s output as edge `edge` carries it, i.e. where
    /// the node at the edge's other end (its `ρ`) and the edge's element read it.
    Carried { edge: usize, node: usize },
}

/// A graph built by `[graph] generator` (docs/topology.md, "Generated graphs").
#[derive(Clone, Debug, PartialEq)]
pub struct GeneratedGraph {
    pub family: crate::graph::generate::Family,
    /// The seed of the structure's and the weights' draws (`[graph] seed`, else
    /// `[simulation] seed`).
    pub seed: u64,
    pub weight: GeneratedWeight,
}

/// The edge weight of a generated graph.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GeneratedWeight {
    Fixed(f64),
    /// Drawn per edge, uniform in `[lo, hi)`, from stream
    /// [`super::STREAM_GRAPH_WEIGHT`] in edge order.
    Uniform {
        lo: f64,
        hi: f64,
    },
}

impl GeneratedGraph {
    /// `watts-strogatz (k = 4, p = 0.1), weight 1, seed 7`, as `check` prints it.
    pub fn describe(&self) -> String {
        let params = self.family.parameters();
        let params = if params.is_empty() {
            String::new()
        } else {
            format!(" ({params})")
        };
        let weight = match self.weight {
            GeneratedWeight::Fixed(w) => format!("weight {w}"),
            GeneratedWeight::Uniform { lo, hi } => format!("weights uniform in [{lo}, {hi})"),
        };
        let seed =
            if self.family.is_random() || matches!(self.weight, GeneratedWeight::Uniform { .. }) {
                format!(", seed {}", self.seed)
            } else {
                String::new()
            };
        format!("{}{params}, {weight}{seed}", self.family.name())
    }
}

/// A scheduled change (`[[event]]`), applied at the boundary before step `step`'s first
/// stage (t = step · h), identically in both run modes.
#[derive(Clone, Debug, PartialEq)]
pub struct EventSpec {
    pub t: f64,
    pub step: u64,
    pub action: EventAction,
    /// Where the entry is (its `t`), for messages.
    pub at: Location,
}

/// What an event does.
#[derive(Clone, Debug, PartialEq)]
pub enum EventAction {
    /// The edge (0-based index) stops coupling: its weight is 0 until restored.
    RemoveEdge { edge: usize },
    /// The edge (0-based) couples again with its weight.
    RestoreEdge { edge: usize },
    /// A numeric topology value by its dotted path (as `run --set`), e.g. `node[2].plant.nu`.
    Set { key: String, value: f64 },
    /// A participant's state component: set to a value, or an impulse added to it.
    SetState {
        participant: String,
        state: String,
        op: StateOp,
    },
}

/// How `set-state` changes a state component.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StateOp {
    Set(f64),
    Add(f64),
}

impl EventAction {
    /// The action as written in the file, e.g. `remove-edge 2`, `set node[1].plant.nu = 2`.
    pub fn describe(&self) -> String {
        match self {
            Self::RemoveEdge { edge } => format!("remove-edge {}", edge + 1),
            Self::RestoreEdge { edge } => format!("restore-edge {}", edge + 1),
            Self::Set { key, value } => format!("set {key} = {value}"),
            Self::SetState {
                participant,
                state,
                op: StateOp::Set(v),
            } => format!("set-state {participant}.{state} = {v}"),
            Self::SetState {
                participant,
                state,
                op: StateOp::Add(v),
            } => format!("set-state {participant}.{state} += {v}"),
        }
    }
}

/// `[hosts]` and the `host` of every node (with its exosystem) and edge.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Placement {
    /// The declared hosts, sorted by name.
    pub hosts: Vec<HostSpec>,
    /// Per node (node i + 1 at index i): index into `hosts`, `None` for the coordinator's machine.
    pub node_host: Vec<Option<usize>>,
    /// Per graph edge, as `node_host`.
    pub edge_host: Vec<Option<usize>>,
}

impl Placement {
    /// Whether anything runs on another machine.
    pub fn is_distributed(&self) -> bool {
        self.node_host
            .iter()
            .chain(&self.edge_host)
            .any(Option::is_some)
    }
}

/// One `[hosts]` entry: a machine running `coordinator host`.
#[derive(Clone, Debug, PartialEq)]
pub struct HostSpec {
    pub name: String,
    /// Zenoh endpoint of its daemon, `tcp/<address>:<port>`.
    pub connect: String,
    /// The host's key file, resolved against the topology file's directory.
    pub key_file: String,
    /// Where the entry was written.
    pub location: Location,
}

/// Integration and output settings (`[simulation]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Simulation {
    /// Step size h > 0.
    pub h: f64,
    /// Horizon; `steps = round(t_end / h)`.
    pub t_end: f64,
    pub steps: u64,
    /// Record every this many steps (≥ 1); the final step is always recorded.
    pub record_every: u64,
    /// Seed of the uniform initial states.
    pub seed: u64,
    /// Output directory as written in the file (relative to the current directory), if any.
    pub output_dir: Option<String>,
    /// How long the coordinator waits for one stage round before it declares a participant hung.
    pub stage_timeout_s: f64,
    /// The integration method (`method`, classic RK4 unless written).
    pub method: crate::method::Method,
    /// The step-size control of an adaptive method (`rtol`, `atol`, `h_max`, `h_min`; `h` is
    /// the first step): `Some` exactly when `method` is adaptive.
    pub control: Option<crate::step_control::StepControl>,
}

/// One node: its plant, optional exosystem and optional node controller.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeSpec {
    pub plant: PlantSpec,
    pub exosystem: Option<ExosystemSpec>,
    pub controller: Option<NodeControllerSpec>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum PlantKind {
    BuiltIn(Plant),
    /// A user's own agent executable (issue: plug in your own agent).
    Custom(CustomAgent),
}

#[derive(Clone, Debug, PartialEq)]
pub struct PlantSpec {
    pub kind: PlantKind,
    pub x0: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ExosystemSpec {
    pub model: Exosystem,
    pub w0: Vec<f64>,
}

/// Node controller (Theorem 1 and reduced forms, or Remark 1's edge-wise adaptive baseline).
#[derive(Clone, Debug, PartialEq)]
pub struct NodeControllerSpec {
    pub law: NodeLaw,
    /// Initial controller state in the layout of the law (ξ, then k; zeros by default).
    pub state0: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum NodeLaw {
    /// Theorem 1 in one of its four modes. The internal model is the node's exosystem model.
    Theorem1 {
        mode: ControllerMode,
        gamma: f64,
        gain: f64,
    },
    /// Remark 1: `ρ_i = Σ_j k_ij a_ij (y_j - y_i)`, `k̇_ij = γ (y_i - y_j)²`, `u_i = ρ_i`
    /// (with `internal_model`, `u_i = -R_i ξ_i + ρ_i` and `ξ̇_i = s_i(ξ_i) - R_iᵀ ρ_i`).
    EdgeWiseAdaptive { gamma: f64, internal_model: bool },
}

/// What sits on one graph edge besides its weight.
#[derive(Clone, Debug, PartialEq)]
pub enum EdgeSpec {
    /// Only the static weight a_ij (used by node controllers through ρ).
    Plain,
    /// Theorem 2 edge controller.
    Controller {
        mode: ControllerMode,
        delta: f64,
        gain: f64,
        /// Initial `[ζ; κ]` (zeros by default).
        state0: Vec<f64>,
    },
    /// A dynamic (physical) edge, Props. 1–2 / Cors. 1–2.
    Dynamic {
        model: DynamicEdge,
        state0: Vec<f64>,
    },
    /// A user's own edge executable.
    Custom(CustomAgent),
}

impl CustomAgent {
    /// Whether two agents are the same model: everything but the initial state and where
    /// the entry was written (identical custom plants on every node are one f of eq. (System)).
    pub fn same_model(&self, other: &Self) -> bool {
        self.command == other.command
            && self.args == other.args
            && self.working_dir == other.working_dir
            && self.params == other.params
            && self.feedthrough == other.feedthrough
            && self.sigma == other.sigma
            && self.outputs == other.outputs
    }
}

impl PlantKind {
    /// The same plant model (built-in: same parameters; custom: [`CustomAgent::same_model`]).
    pub fn same_model(&self, other: &Self) -> bool {
        match (self, other) {
            (Self::BuiltIn(a), Self::BuiltIn(b)) => a == b,
            (Self::Custom(a), Self::Custom(b)) => a.same_model(b),
            _ => false,
        }
    }

    /// The output dimension q: the built-in plant's, or a custom plant's `outputs`.
    pub fn outputs(&self) -> usize {
        match self {
            Self::BuiltIn(p) => p.outputs(),
            Self::Custom(c) => c.outputs,
        }
    }

    /// σ of eq. (Dissipation): the built-in plant's, or a custom plant's stated `sigma`.
    pub fn sigma(&self) -> Option<f64> {
        match self {
            Self::BuiltIn(p) => p.known_sigma(),
            Self::Custom(c) => c.sigma,
        }
    }
}

impl EdgeSpec {
    /// Whether this edge is a participant of its own (its output v_g enters u_i).
    pub fn is_element(&self) -> bool {
        !matches!(self, Self::Plain)
    }
}

/// A custom agent executable named by the topology.
#[derive(Clone, Debug, PartialEq)]
pub struct CustomAgent {
    /// Resolved against the topology file's directory when relative and containing a `/`;
    /// otherwise looked up on PATH.
    pub command: String,
    pub args: Vec<String>,
    pub working_dir: Option<String>,
    /// Free-form parameters handed to the agent unchanged (the `params` table, as JSON).
    pub params: serde_json::Value,
    /// Whether the agent's outputs depend directly on its inputs in the same stage (checked
    /// against its handshake; lets the coordinator refuse an algebraic loop before spawning).
    pub feedthrough: bool,
    /// Initial state, if the topology gives one (else the agent's own).
    pub x0: Option<Vec<f64>>,
    /// A custom plant's shortage of passivity σ of eq. (Dissipation) as the topology states
    /// it (`sigma`, what the agent's `Plant::sigma()` returns), for `coordinator check`; the
    /// theory cannot verify it. Always `None` for custom edges.
    pub sigma: Option<f64>,
    /// Where `command` was written, for messages about it.
    pub location: Location,
    /// The dotted field path of `command` (`node[1].plant.command`,
    /// `edge_defaults.custom.command`), for messages about it.
    pub field: String,
    /// A custom plant's output dimension q (`outputs`; 1 by default, and always 1
    /// for custom edges and FMU plants).
    pub outputs: usize,
}
