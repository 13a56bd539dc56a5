//! Plug in your own agent: write a node plant or an edge element as a small trait impl, and
//! one call to [`run_plant`] or [`run_edge`] in `main` does everything else — it reads the
//! configuration the coordinator writes on stdin, builds your model from the topology's
//! `params` table, answers the handshake, connects to the run's barrier and iceoryx2
//! services and runs every stage of the run's method in lock step with the other participants (the same
//! stage loop, [`cosync_runtime::agent::serve`], as the built-in agents) and returns how it
//! ended: `main` prints an [`Exit`] on stderr and exits with its code (the SDK never prints).
//!
//! Your plant is a [`PlantModel`], the same trait the built-in plants implement, and it runs
//! in the same [`PlantElement`] (node coupling and controller) as a built-in plant; an edge
//! is an [`EdgeModel`] in an [`EdgeElement`]. The same executable also runs a whole network
//! with its plants in one process, for `coordinator run --in-process`.
//!
//! # What a custom plant computes
//!
//! A custom plant takes the place of a built-in plant at its node and is wired exactly like
//! one: its input ports are `[d_i]` if the node has an exosystem, `y_j` of every neighbour j
//! (ascending) if the node has a controller, and `v_g` of every incident edge element g
//! (ascending) — see [`PlantElement`]. The coordinator hands the agent that wiring
//! ([`NodeWiring`]: the node controller, the weights `a_ij`, the incidence entries `b_ig`) and
//! the agent runs your plant in a [`PlantElement`], the element of every built-in node, so the
//! arithmetic around it is the built-in's:
//!
//! ```text
//! ρ_i = Σ_j a_ij (y_j − y_i)                         (eq. (CouplingAtNode))
//! u_i = controller(ξ_i, k_i, ρ_i) − Σ_g b_ig v_g      (eqs. (ContrAtNode), (OutputCouplingAtEdges))
//! ẋ_i = your derivative(t, x_i, u_i, d_i),  y_i = your output(x_i)
//! ```
//!
//! So the node controller, the exosystem and the edges of that node keep working with your
//! plant; its state is `[your states, controller states]`, its signals `u` (and `rho` with a
//! controller), and its results columns are named like a built-in node's. Your plant's output
//! depends on its state only (no direct feedthrough), as the paper's plants do.
//!
//! # What a custom edge computes
//!
//! A custom edge element g between nodes i (tail) and j receives `[y_i, y_j]`, its [`EdgeElement`]
//! forms `ϱ_g = b_ig y_i + b_jg y_j` (eq. (CouplingAtEdge)) and your model maps it to `v_g`,
//! which enters `u_i` and `u_j` as above. Whether `v_g` depends on `ϱ_g` within a stage is
//! your model's [`EdgeModel::feedthrough`] and must agree with the topology's `feedthrough`
//! key.
//!
//! # Example
//!
//! A FitzHugh–Nagumo neuron as a node plant (`examples/custom-plant` is this, with tests):
//!
//! ```no_run
//! use cosync::sdk::{Params, ParamsError, PlantModel, run_plant};
//! use std::process::ExitCode;
//!
//! struct FitzHughNagumo { a: f64, b: f64, eps: f64 }
//!
//! impl PlantModel for FitzHughNagumo {
//!     fn state_names(&self) -> Vec<String> {
//!         vec!["v".into(), "w".into()]
//!     }
//!     fn initial_state(&self) -> Vec<f64> {
//!         vec![1.0, 0.0]
//!     }
//!     fn output(&self, x: &[f64]) -> f64 {
//!         x[0]
//!     }
//!     fn derivative(&self, _t: f64, x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
//!         let (v, w) = (x[0], x[1]);
//!         dx[0] = v - v * v * v / 3.0 - w + u + d;
//!         dx[1] = self.eps * (v + self.a - self.b * w);
//!     }
//!     fn sigma(&self) -> Option<f64> {
//!         Some(1.0)
//!     }
//! }
//!
//! fn from_params(params: &serde_json::Value) -> Result<FitzHughNagumo, ParamsError> {
//!     let p = Params::new(params);
//!     let model = FitzHughNagumo {
//!         a: p.f64_or("a", 0.7)?,
//!         b: p.f64_or("b", 0.8)?,
//!         eps: p.positive_or("eps", 0.08)?,
//!     };
//!     p.finish()?;
//!     Ok(model)
//! }
//!
//! // Started by the coordinator (or `coordinator check-agent -- <this binary>`).
//! fn main() -> ExitCode {
//!     match run_plant(from_params) {
//!         Ok(()) => ExitCode::SUCCESS,
//!         Err(exit) => {
//!             eprintln!("{exit}");
//!             exit.code()
//!         }
//!     }
//! }
//! ```
//!
//! A [`PlantElement`] is an ordinary [`Element`], so a model can be tested without a
//! coordinator:
//!
//! ```
//! use cosync::sdk::{Element, NodeWiring, PlantElement, PlantModel};
//!
//! struct Integrator;
//! impl PlantModel for Integrator {
//!     fn state_names(&self) -> Vec<String> { vec!["x1".into()] }
//!     fn initial_state(&self) -> Vec<f64> { vec![0.0] }
//!     fn output(&self, x: &[f64]) -> f64 { x[0] }
//!     fn derivative(&self, _t: f64, _x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
//!         dx[0] = u + d;
//!     }
//! }
//!
//! // A disturbed node with one incident edge element (b = 0.5) and no controller.
//! let wiring = NodeWiring {
//!     control: None,
//!     disturbed: true,
//!     neighbor_weights: vec![],
//!     edge_b: vec![0.5],
//!     control_x0: vec![],
//!     extra_inputs: 0,
//! };
//! let mut node = PlantElement::new(Integrator, wiring).unwrap();
//! assert_eq!(node.state_names(), ["x1"]);
//! assert_eq!(node.signal_names(), ["u"]);
//! assert_eq!(node.feedthrough(), [false, false]);
//! let (mut dx, mut signals) = ([0.0], [0.0]);
//! // Inputs: d = 2, v_1 = 4, so u = -0.5 · 4 = -2 and ẋ = u + d = 0.
//! node.derivative(0.0, &[1.0], &[2.0, 4.0], &mut dx, &mut signals);
//! assert_eq!((dx[0], signals[0]), (0.0, -2.0));
//! ```

use std::cell::RefCell;
use std::collections::BTreeSet;
use std::fmt::Display;
use std::io::IsTerminal;
use std::process::ExitCode;

pub use cosync_core::element::{
    EdgeElement, EdgeModel, Element, NodeControl, PlantElement, PlantModel, WiringError,
};
pub use cosync_core::network::NodeWiring;
use cosync_core::network::{CustomElement, ElementConfig, ParticipantConfig, ParticipantKind};
use cosync_runtime::agent::{self, AgentError};
/// The configuration the coordinator writes on an agent's stdin, for [`serve_plant`] and
/// [`serve_edge`].
pub use cosync_runtime::protocol::AgentConfig;

/// The topology's `params` table with typed look-ups. Every key read is remembered, so
/// that [`Params::finish`] can refuse keys the model does not know (a typo never falls back
/// to a default silently).
pub struct Params<'a> {
    value: &'a serde_json::Value,
    read: RefCell<BTreeSet<String>>,
}

/// What is wrong with a `params` table, naming the key and what was expected.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ParamsError {
    /// `params.eps: expected a number > 0, found -1`.
    #[error("params.{key}: expected {expected}, found {found}")]
    Expected {
        key: String,
        expected: String,
        found: String,
    },
    /// `params.v: expected an array of finite numbers` (an element is not one).
    #[error("params.{key}: expected {expected}")]
    Invalid { key: String, expected: String },
    /// `params.mode: missing: expected a string`.
    #[error("params.{key}: missing: expected {expected}")]
    Missing { key: String, expected: String },
    /// `params` is not a table.
    #[error("params: expected a table, found {found}")]
    NotATable { found: String },
    /// Keys no getter read.
    #[error(
        "params: unknown key{} {} (this model accepts: {})",
        if unknown.len() > 1 { "s" } else { "" },
        unknown.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", "),
        if accepted.is_empty() { "none".to_string() } else { accepted.join(", ") }
    )]
    UnknownKeys {
        unknown: Vec<String>,
        accepted: Vec<String>,
    },
}

impl ParamsError {
    /// `params.<key>: expected <expected>, found <found>`, for a model's own constraints
    /// (`ParamsError::expected("b", "a number >= 0", b)`).
    pub fn expected(key: &str, expected: impl Display, found: impl Display) -> Self {
        Self::Expected {
            key: key.to_string(),
            expected: expected.to_string(),
            found: found.to_string(),
        }
    }
}

impl<'a> Params<'a> {
    pub fn new(value: &'a serde_json::Value) -> Self {
        Self {
            value,
            read: RefCell::new(BTreeSet::new()),
        }
    }

    /// The raw value of `key`, if given.
    pub fn get(&self, key: &str) -> Option<&'a serde_json::Value> {
        self.read.borrow_mut().insert(key.to_string());
        self.value.get(key)
    }

    /// A finite number, or `default` when absent.
    pub fn f64_or(&self, key: &str, default: f64) -> Result<f64, ParamsError> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => v
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| ParamsError::expected(key, "a finite number", v)),
        }
    }

    /// A finite number > 0, or `default` when absent.
    pub fn positive_or(&self, key: &str, default: f64) -> Result<f64, ParamsError> {
        let x = self.f64_or(key, default)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(ParamsError::expected(key, "a number > 0", x))
        }
    }

    /// An array of finite numbers, or `default` when absent.
    pub fn vec_or(&self, key: &str, default: &[f64]) -> Result<Vec<f64>, ParamsError> {
        match self.get(key) {
            None => Ok(default.to_vec()),
            Some(serde_json::Value::Array(items)) => items
                .iter()
                .map(|v| v.as_f64().filter(|x| x.is_finite()))
                .collect::<Option<Vec<f64>>>()
                .ok_or_else(|| ParamsError::Invalid {
                    key: key.to_string(),
                    expected: "an array of finite numbers".into(),
                }),
            Some(v) => Err(ParamsError::expected(key, "an array of numbers", v)),
        }
    }

    /// A string, or `default` when absent (`params.key: expected a string, found 3`).
    pub fn string_or(&self, key: &str, default: &str) -> Result<String, ParamsError> {
        match self.get(key) {
            None => Ok(default.to_string()),
            Some(serde_json::Value::String(v)) => Ok(v.clone()),
            Some(v) => Err(wrong_type(key, "a string", v)),
        }
    }

    /// A string that must be given (`params.key: missing: expected a string`).
    pub fn string(&self, key: &str) -> Result<String, ParamsError> {
        match self.get(key) {
            None => Err(ParamsError::Missing {
                key: key.to_string(),
                expected: "a string".into(),
            }),
            Some(serde_json::Value::String(v)) => Ok(v.clone()),
            Some(v) => Err(wrong_type(key, "a string", v)),
        }
    }

    /// A boolean (`true`/`false`, not `1` or `"yes"`), or `default` when absent.
    pub fn bool_or(&self, key: &str, default: bool) -> Result<bool, ParamsError> {
        match self.get(key) {
            None => Ok(default),
            Some(serde_json::Value::Bool(b)) => Ok(*b),
            Some(v) => Err(wrong_type(key, "a boolean (true or false)", v)),
        }
    }

    /// Refuses keys that no look-up asked for, naming the accepted ones.
    pub fn finish(&self) -> Result<(), ParamsError> {
        let read = self.read.borrow();
        let Some(table) = self.value.as_object() else {
            return match self.value {
                serde_json::Value::Null => Ok(()),
                v => Err(ParamsError::NotATable {
                    found: v.to_string(),
                }),
            };
        };
        let unknown: Vec<String> = table
            .keys()
            .filter(|k| !read.contains(k.as_str()))
            .cloned()
            .collect();
        if unknown.is_empty() {
            return Ok(());
        }
        Err(ParamsError::UnknownKeys {
            unknown,
            accepted: read.iter().cloned().collect(),
        })
    }
}

/// `params.key: expected <what>, found a number (3)`: the JSON type found, and the value.
fn wrong_type(key: &str, what: &str, found: &serde_json::Value) -> ParamsError {
    let kind = match found {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "a table",
    };
    ParamsError::expected(key, what, format!("{kind} ({found})"))
}

/// Why a configuration does not fit this agent (exit code 2, before the handshake).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("this executable runs {runs} participants; the configuration is for {} {got}", if *got == "plant" { "a" } else { "an" })]
    WrongKind {
        runs: &'static str,
        got: &'static str,
    },
    #[error("the configuration is for a built-in model, not a custom agent")]
    BuiltIn,
    #[error("the configuration carries no {0} wiring (is the coordinator older than this agent?)")]
    NoWiring(&'static str),
    #[error(
        "the topology declares feedthrough = true, but a cosync::sdk plant's output depends on its state only: remove `feedthrough` (or set it to false)"
    )]
    PlantFeedthrough,
    #[error(
        "the topology declares feedthrough = {declared}, but this edge's output {} ϱ within a stage: set `feedthrough = {}`",
        if *declared { "does not depend on" } else { "depends on" },
        !declared
    )]
    EdgeFeedthrough { declared: bool },
    /// The model's `build(params)` refused the parameters: its message.
    #[error("{0}")]
    Params(String),
    #[error(transparent)]
    Wiring(#[from] WiringError),
    #[error("the wiring describes {wiring} input ports but the configuration lists {listed}")]
    Ports { wiring: usize, listed: usize },
    #[error("an edge element has 2 inputs, the configuration lists {0}")]
    EdgePorts(usize),
    /// `x0` of the topology has the wrong length, counted against the model's own states.
    #[error(
        "{location}{field}: expected {} number{} (the state{} {} of this {whose}), found {written}",
        names.len(),
        if names.len() == 1 { "" } else { "s" },
        if names.len() == 1 { "" } else { "s" },
        names.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", ")
    )]
    InitialState {
        /// `file:line:column: `, or empty.
        location: String,
        field: String,
        whose: &'static str,
        names: Vec<String>,
        written: usize,
    },
    /// A resumed run: the element's discrete state could not be restored, or it cannot have
    /// one (an FMU with events that cannot serialise its state).
    #[error(transparent)]
    DiscreteState(#[from] cosync_core::element::DiscreteStateError),
    /// A resumed run whose checkpoint holds no discrete state for an element with events.
    #[error(
        "it has events, and the checkpoint holds no discrete state for it (written by a build that did not save them); expected a checkpoint written by this cosync, or a run without --resume"
    )]
    NoDiscreteState,
}

/// A resumed run: the element's discrete state from the checkpoint, restored before the
/// hello; an element with events that has none in the checkpoint is refused (exit code 2).
pub(crate) fn restore(saved: Option<&[u8]>, element: &mut dyn Element) -> Result<(), ConfigError> {
    match saved {
        Some(bytes) => Ok(element.restore_discrete_state(bytes)?),
        None if element.has_events() => {
            // An element that cannot save one says so here.
            element.discrete_state()?;
            Err(ConfigError::NoDiscreteState)
        }
        None => Ok(()),
    }
}

/// Why an SDK agent stopped.
#[derive(Debug, thiserror::Error)]
pub enum SdkError {
    /// The configuration does not fit this agent (wrong kind, bad params, wrong x0 length,
    /// feedthrough declaration): exit code 2, before the handshake.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The run failed after the handshake started: exit code 1.
    #[error(transparent)]
    Agent(#[from] AgentError),
    /// An in-process run (`coordinator run --in-process`) failed: exit code 1.
    #[error(transparent)]
    InProcess(#[from] cosync_runtime::in_process::ServeError),
}

impl SdkError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Config(_) => 2,
            Self::Agent(_) | Self::InProcess(_) => 1,
        }
    }
}

pub(crate) fn custom_element(
    participant: &ParticipantConfig,
    kind: ParticipantKind,
) -> Result<&CustomElement, ConfigError> {
    let word = |k: ParticipantKind| match k {
        ParticipantKind::Plant => "plant",
        ParticipantKind::Exosystem => "exosystem",
        ParticipantKind::Edge => "edge",
        ParticipantKind::Block => "block",
    };
    if participant.kind != kind {
        return Err(ConfigError::WrongKind {
            runs: word(kind),
            got: word(participant.kind),
        });
    }
    match &participant.element {
        ElementConfig::Custom(c) => Ok(c),
        _ => Err(ConfigError::BuiltIn),
    }
}

/// The initial state to run from: the topology's (checked for length), else the model's.
///
/// `names` are the model's own states; `extra` states follow them in the configuration's x0
/// (a node controller's, which cosync appends: the user writes only the plant's). A wrong
/// length is reported against the topology field the user wrote, counting the model's own
/// states only.
pub(crate) fn initial_state(
    participant: &ParticipantConfig,
    names: Vec<String>,
    extra: usize,
    own: Vec<f64>,
) -> Result<Vec<f64>, ConfigError> {
    let given = &participant.x0;
    if given.is_empty() {
        return Ok(own);
    }
    let written = given.len().saturating_sub(extra);
    if given.len() < extra || written != names.len() {
        let (field, whose) = x0_field(participant);
        let location = match &participant.element {
            ElementConfig::Custom(c) if !c.location.file.is_empty() => format!("{}: ", c.location),
            _ => String::new(),
        };
        return Err(ConfigError::InitialState {
            location,
            field,
            whose,
            names,
            written,
        });
    }
    Ok(given.clone())
}

/// The topology field of a custom participant's x0 (`node[2].plant.x0`, `edge[3].custom.x0`)
/// and what it is, from the participant's name (`node2`, `edge3`).
fn x0_field(participant: &ParticipantConfig) -> (String, &'static str) {
    let name = &participant.name;
    let number = |prefix: &str| {
        name.strip_prefix(prefix)
            .filter(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
            .map(str::to_string)
    };
    match (participant.kind, number("node"), number("edge")) {
        (ParticipantKind::Plant, Some(i), _) => (format!("node[{i}].plant.x0"), "plant"),
        (ParticipantKind::Edge, _, Some(g)) => (format!("edge[{g}].custom.x0"), "edge"),
        (ParticipantKind::Edge, _, _) => ("x0".into(), "edge"),
        (ParticipantKind::Block, _, _) => (format!("block[{}].x0", participant.id), "block"),
        _ => ("x0".into(), "plant"),
    }
}

/// Builds the custom plant of `participant` with `build(params)`: the full initial state
/// (`[plant, controller]`, the topology's or the model's own) and the element.
pub(crate) fn plant_element<P, F, E>(
    participant: &ParticipantConfig,
    build: F,
) -> Result<(Vec<f64>, PlantElement<P>), ConfigError>
where
    P: PlantModel,
    F: FnOnce(&serde_json::Value) -> Result<P, E>,
    E: Display,
{
    let custom = custom_element(participant, ParticipantKind::Plant)?;
    let Some(wiring) = custom.node.clone() else {
        return Err(ConfigError::NoWiring("node"));
    };
    if custom.feedthrough {
        return Err(ConfigError::PlantFeedthrough);
    }
    let plant = build(&custom.params).map_err(|e| ConfigError::Params(e.to_string()))?;
    let mut own = plant.initial_state();
    own.extend_from_slice(&wiring.control_x0);
    let element = PlantElement::new(plant, wiring)?;
    let ports = element.ports();
    if ports != participant.inputs.len() {
        return Err(ConfigError::Ports {
            wiring: ports,
            listed: participant.inputs.len(),
        });
    }
    let names = element.plant.state_names();
    let extra = element.state_names().len() - names.len();
    let x0 = initial_state(participant, names, extra, own)?;
    Ok((x0, element))
}

/// Builds the custom edge element of `participant` with `build(params)`: its initial state
/// and the element.
fn edge_element<M, F, E>(
    participant: &ParticipantConfig,
    build: F,
) -> Result<(Vec<f64>, EdgeElement<M>), ConfigError>
where
    M: EdgeModel,
    F: FnOnce(&serde_json::Value) -> Result<M, E>,
    E: Display,
{
    let custom = custom_element(participant, ParticipantKind::Edge)?;
    let Some(wiring) = custom.edge.clone() else {
        return Err(ConfigError::NoWiring("edge"));
    };
    let model = build(&custom.params).map_err(|e| ConfigError::Params(e.to_string()))?;
    let element = EdgeElement::new(model, wiring.b)?;
    if element.law.feedthrough() != custom.feedthrough {
        return Err(ConfigError::EdgeFeedthrough {
            declared: custom.feedthrough,
        });
    }
    if participant.inputs.len() != 2 {
        return Err(ConfigError::EdgePorts(participant.inputs.len()));
    }
    let x0 = initial_state(
        participant,
        element.law.state_names(),
        0,
        element.law.initial_state(),
    )?;
    Ok((x0, element))
}

/// Builds the plant and runs the participant to the end (what [`run_plant`] does, without
/// reading stdin for the configuration).
pub fn serve_plant<P, F, E>(config: &AgentConfig, build: F) -> Result<(), SdkError>
where
    P: PlantModel,
    F: FnOnce(&serde_json::Value) -> Result<P, E>,
    E: Display,
{
    let (x0, mut element) = plant_element(&config.participant, build)?;
    serve_element(config, x0, &mut element)
}

/// Builds the edge model and runs the participant to the end.
pub fn serve_edge<M, F, E>(config: &AgentConfig, build: F) -> Result<(), SdkError>
where
    M: EdgeModel,
    F: FnOnce(&serde_json::Value) -> Result<M, E>,
    E: Display,
{
    let (x0, mut element) = edge_element(&config.participant, build)?;
    serve_element(config, x0, &mut element)
}

pub(crate) fn serve_element(
    config: &AgentConfig,
    x0: Vec<f64>,
    element: &mut dyn Element,
) -> Result<(), SdkError> {
    if config.first_step > 0 {
        restore(config.discrete_state.as_deref(), element)?;
    }
    let mut config = config.clone();
    config.participant.x0 = x0;
    agent::serve(&config, element).map_err(|e| {
        agent::fail_barrier(&config);
        SdkError::Agent(e)
    })
}

/// Why [`run_plant`] or [`run_edge`] ended without a completed run: its [`Display`] is the
/// one line for stderr (where the coordinator quotes it), [`Exit::code`] the exit code. The
/// agent's `main` prints it; the SDK itself never prints.
#[derive(Debug, thiserror::Error)]
pub enum Exit {
    /// Started by hand on a terminal: says what this is (exit code 2).
    #[error(
        "{program}: a cosync agent: the coordinator starts it from a topology file; to try it alone, run `coordinator check-agent -- {program}`"
    )]
    Terminal { program: String },
    /// The configuration line could not be read (exit code 2).
    #[error("{program}: error: {source}")]
    Unreadable { program: String, source: AgentError },
    /// The participant refused its configuration (2) or its run failed (1).
    #[error("{participant}: error: {source}")]
    Failed {
        participant: String,
        source: SdkError,
    },
}

impl Exit {
    /// The exit code: 2 for a configuration that does not fit, 1 for a failed run.
    pub fn code(&self) -> ExitCode {
        ExitCode::from(self.code_number())
    }

    /// [`Exit::code`] as a number.
    pub fn code_number(&self) -> u8 {
        match self {
            Self::Terminal { .. } | Self::Unreadable { .. } => 2,
            Self::Failed { source, .. } => source.exit_code(),
        }
    }
}

/// The whole work of a custom plant agent: reads the configuration from stdin, builds the
/// plant with `build(params)` (`params` is the topology's `params` table as JSON; return an
/// error to refuse it) and runs the participant to its end. `Ok(())` when the run ended
/// normally; otherwise an [`Exit`] for `main` to print on stderr and to exit with:
///
/// ```no_run
/// # struct M; impl cosync::sdk::PlantModel for M {
/// #   fn state_names(&self) -> Vec<String> { vec!["x1".into()] }
/// #   fn initial_state(&self) -> Vec<f64> { vec![0.0] }
/// #   fn output(&self, x: &[f64]) -> f64 { x[0] }
/// #   fn derivative(&self, _t: f64, _x: &[f64], u: f64, d: f64, dx: &mut [f64]) { dx[0] = u + d; }
/// # }
/// # fn from_params(_: &serde_json::Value) -> Result<M, cosync::sdk::ParamsError> { Ok(M) }
/// fn main() -> std::process::ExitCode {
///     match cosync::sdk::run_plant(from_params) {
///         Ok(()) => std::process::ExitCode::SUCCESS,
///         Err(exit) => {
///             eprintln!("{exit}");
///             exit.code()
///         }
///     }
/// }
/// ```
///
/// `build` is called once per custom plant this process computes: once in a multi-process
/// run, once per node whose plant is this executable when the coordinator runs the whole
/// network in this process (`coordinator run --in-process`).
pub fn run_plant<P, F, E>(mut build: F) -> Result<(), Exit>
where
    P: PlantModel + 'static,
    F: FnMut(&serde_json::Value) -> Result<P, E>,
    E: Display,
{
    let program = std::env::args().next().unwrap_or_else(|| "agent".into());
    if std::io::stdin().is_terminal() {
        return Err(Exit::Terminal { program });
    }
    let line = agent::read_line().map_err(|source| Exit::Unreadable {
        program: program.clone(),
        source,
    })?;
    if let Some(request) = cosync_runtime::in_process::Request::parse(&line) {
        let request = request.map_err(|source| Exit::Unreadable {
            program: program.clone(),
            source,
        })?;
        let mut no_blocks = |p: &ParticipantConfig| {
            custom_element(p, ParticipantKind::Plant)?;
            Err(ConfigError::BuiltIn)
        };
        return crate::in_process::serve(&request, &mut build, &mut no_blocks).map_err(|failed| {
            Exit::Failed {
                participant: failed.participant.unwrap_or(program),
                source: failed.source,
            }
        });
    }
    let config = agent::parse_config(&line).map_err(|source| Exit::Unreadable {
        program: program.clone(),
        source,
    })?;
    serve_plant(&config, build).map_err(|source| Exit::Failed {
        participant: config.participant.name.clone(),
        source,
    })
}

/// The whole work of a custom edge agent; see [`run_plant`].
pub fn run_edge<M, F, E>(build: F) -> Result<(), Exit>
where
    M: EdgeModel,
    F: FnOnce(&serde_json::Value) -> Result<M, E>,
    E: Display,
{
    let program = std::env::args().next().unwrap_or_else(|| "agent".into());
    if std::io::stdin().is_terminal() {
        return Err(Exit::Terminal { program });
    }
    let config = agent::read_config().map_err(|source| Exit::Unreadable { program, source })?;
    serve_edge(&config, build).map_err(|source| Exit::Failed {
        participant: config.participant.name.clone(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use cosync_core::models::{ControllerMode, Exosystem, NodeController};
    use cosync_core::network::{EdgeWiring, ParticipantConfig};
    use cosync_core::topology::{CustomAgent, Location};

    /// Van der Pol written against the SDK, with the built-in's arithmetic.
    struct Vdp {
        nu: f64,
    }

    impl PlantModel for Vdp {
        fn state_names(&self) -> Vec<String> {
            vec!["x1".into(), "x2".into()]
        }
        fn initial_state(&self) -> Vec<f64> {
            vec![0.5, -0.25]
        }
        fn output(&self, x: &[f64]) -> f64 {
            x[1]
        }
        fn derivative(&self, _t: f64, x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
            let (x1, x2) = (x[0], x[1]);
            dx[0] = x2;
            dx[1] = -x1 + self.nu * (x2 - x2 * x2 * x2 / 3.0) + u + d;
        }
    }

    fn controls() -> Vec<Option<NodeControl>> {
        let harmonic = Exosystem::harmonic(1.3);
        let theorem1 = |mode| {
            Some(NodeControl::Theorem1(NodeController {
                mode,
                gamma: 0.7,
                gain: 1.5,
                internal_model: Some(harmonic.clone()),
            }))
        };
        vec![
            None,
            theorem1(ControllerMode::Full),
            theorem1(ControllerMode::Adaptive),
            theorem1(ControllerMode::InternalModel),
            theorem1(ControllerMode::Static),
            Some(NodeControl::EdgeWiseAdaptive {
                gamma: 0.9,
                internal_model: Some(harmonic.clone()),
            }),
            Some(NodeControl::EdgeWiseAdaptive {
                gamma: 0.9,
                internal_model: None,
            }),
        ]
    }

    /// A `PlantElement` over an SDK model computes exactly what it computes over the built-in
    /// model with the same equations, for every controller.
    #[test]
    fn sdk_plant_matches_the_built_in_plant_element_bit_for_bit() {
        for control in controls() {
            let builtin = PlantElement {
                plant: cosync_core::models::Plant::van_der_pol(1.1),
                control: control.clone(),
                disturbed: true,
                neighbor_weights: vec![0.09, 0.36],
                edge_b: vec![-0.3, 0.6],
                extra_inputs: 0,
            };
            let dim = builtin.state_names().len();
            let wiring = NodeWiring {
                control: control.clone(),
                disturbed: true,
                neighbor_weights: vec![0.09, 0.36],
                edge_b: vec![-0.3, 0.6],
                control_x0: vec![0.0; dim - 2],
                extra_inputs: 0,
            };
            let mut adapter = PlantElement::new(Vdp { nu: 1.1 }, wiring).expect("adapter");
            let mut builtin = builtin;
            assert_eq!(adapter.state_names(), builtin.state_names());
            assert_eq!(adapter.signal_names(), builtin.signal_names());
            assert_eq!(adapter.feedthrough(), builtin.feedthrough());
            let x: Vec<f64> = (0..dim).map(|k| 0.37 * k as f64 - 0.81).collect();
            let inputs = [0.42, -1.7, 2.3, 0.11, -0.57];
            let (mut da, mut db) = (vec![0.0; dim], vec![0.0; dim]);
            let n_sig = builtin.signal_names().len();
            let (mut sa, mut sb) = (vec![0.0; n_sig], vec![0.0; n_sig]);
            adapter.derivative(0.3, &x, &inputs, &mut da, &mut sa);
            builtin.derivative(0.3, &x, &inputs, &mut db, &mut sb);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&da), bits(&db), "derivative with {control:?}");
            assert_eq!(bits(&sa), bits(&sb), "signals with {control:?}");
            let (mut oa, mut ob) = ([0.0], [0.0]);
            adapter.outputs(0.3, &x, &inputs, &mut oa);
            builtin.outputs(0.3, &x, &inputs, &mut ob);
            assert_eq!(oa[0].to_bits(), ob[0].to_bits());
        }
    }

    fn config(element: ElementConfig, kind: ParticipantKind, inputs: Vec<usize>) -> AgentConfig {
        AgentConfig {
            control: None,
            protocol: cosync_runtime::protocol::PROTOCOL_VERSION,
            run: cosync_runtime::protocol::RunInfo {
                id: "0000000000000001".into(),
                secret: "0".repeat(32),
                location: cosync_runtime::transport::RunLocation {
                    root: "/tmp".into(),
                    prefix: "x_".into(),
                },
                barrier: "/nonexistent".into(),
                coordinator_pid: 1,
                wait_slice_s: 0.2,
            },
            index: 0,
            participant: ParticipantConfig {
                name: "node1".into(),
                kind,
                id: 1,
                element,
                x0: Vec::new(),
                inputs,
            },
            h: 0.01,
            steps: 10,
            record_every: 1,
            events: Vec::new(),
            first_step: 0,
            first_h: None,
            discrete_state: None,
            checkpoint: None,
        }
    }

    fn agent(params: serde_json::Value, feedthrough: bool) -> CustomAgent {
        CustomAgent {
            command: "./agent".into(),
            args: Vec::new(),
            working_dir: None,
            params,
            feedthrough,
            x0: None,
            sigma: None,
            location: Location::default(),
            field: String::new(),
            outputs: 1,
        }
    }

    /// The configuration a custom agent reads survives the JSON round trip, wiring included.
    #[test]
    fn custom_element_round_trips_through_json() {
        let element = ElementConfig::Custom(CustomElement {
            agent: agent(
                serde_json::json!({"a": 0.7, "nested": {"k": [1, 2]}}),
                false,
            ),
            node: Some(NodeWiring {
                control: controls()[1].clone(),
                disturbed: true,
                neighbor_weights: vec![0.1 + 0.2, 1.0 / 3.0],
                edge_b: vec![],
                control_x0: vec![0.0, 0.0, 0.0],
                extra_inputs: 0,
            }),
            edge: None,
        });
        // Through protocol 1's wire types (cosync_runtime::wire), as the coordinator sends it.
        use cosync_runtime::wire::participant::Element as Wire;
        let json = |e: &ElementConfig| serde_json::to_string(&Wire::from(e)).unwrap();
        let back = |t: &str| ElementConfig::try_from(serde_json::from_str::<Wire>(t).unwrap());
        let text = json(&element);
        assert!(
            text.starts_with(r#"{"element":"custom","command":"./agent""#),
            "{text}"
        );
        assert_eq!(back(&text), Ok(element));
        let edge = ElementConfig::Custom(CustomElement {
            agent: agent(serde_json::json!({}), true),
            node: None,
            edge: Some(EdgeWiring { b: (-0.3, 0.3) }),
        });
        let text = json(&edge);
        assert!(text.contains(r#""edge":{"b":[-0.3,0.3]}"#), "{text}");
        assert_eq!(back(&text), Ok(edge));
    }

    #[test]
    fn params_getters_read_each_type_and_name_the_wrong_one() {
        let v = serde_json::json!({
            "x": 1.5, "n": 2, "neg": -1.0, "v": [1.0, 2.0], "name": "fhn", "on": true,
            "bad_v": [1.0, "a"]
        });
        let p = Params::new(&v);
        let text = |r: Result<String, ParamsError>| r.map_err(|e| e.to_string());
        assert_eq!(p.f64_or("x", 0.0), Ok(1.5));
        assert_eq!(p.f64_or("n", 0.0), Ok(2.0));
        assert_eq!(p.f64_or("absent", 7.0), Ok(7.0));
        assert_eq!(
            p.positive_or("neg", 1.0).map_err(|e| e.to_string()),
            Err("params.neg: expected a number > 0, found -1".into())
        );
        assert_eq!(p.vec_or("v", &[]), Ok(vec![1.0, 2.0]));
        assert!(p.vec_or("bad_v", &[]).is_err());
        assert_eq!(p.string_or("name", "x"), Ok("fhn".into()));
        assert_eq!(p.string_or("absent_s", "dflt"), Ok("dflt".into()));
        assert_eq!(p.string("name"), Ok("fhn".into()));
        assert_eq!(
            text(p.string("missing")),
            Err("params.missing: missing: expected a string".into())
        );
        assert_eq!(
            text(p.string_or("x", "")),
            Err("params.x: expected a string, found a number (1.5)".into())
        );
        assert_eq!(p.bool_or("on", false), Ok(true));
        assert_eq!(p.bool_or("absent_b", true), Ok(true));
        assert_eq!(
            p.bool_or("name", false).map_err(|e| e.to_string()),
            Err("params.name: expected a boolean (true or false), found a string (\"fhn\")".into())
        );
        assert_eq!(
            p.bool_or("n", false).map_err(|e| e.to_string()),
            Err("params.n: expected a boolean (true or false), found a number (2)".into())
        );
        assert_eq!(p.get("x"), Some(&serde_json::json!(1.5)));
        // Every key was read: nothing unknown.
        assert_eq!(p.finish(), Ok(()));
        let q = Params::new(&v);
        q.bool_or("on", false).unwrap();
        let e = q.finish().unwrap_err().to_string();
        assert!(e.starts_with("params: unknown keys `bad_v`, `n`"), "{e}");
        assert!(e.ends_with("(this model accepts: on)"), "{e}");
    }

    #[test]
    fn plant_element_fills_in_the_initial_state_and_checks_the_configuration() {
        let wiring = NodeWiring {
            control: controls()[2].clone(),
            disturbed: true,
            neighbor_weights: vec![0.5],
            edge_b: vec![],
            control_x0: vec![0.25],
            extra_inputs: 0,
        };
        let element = |params, feedthrough| {
            ElementConfig::Custom(CustomElement {
                agent: agent(params, feedthrough),
                node: Some(wiring.clone()),
                edge: None,
            })
        };
        let build = |p: &serde_json::Value| {
            let p = Params::new(p);
            let nu = p.positive_or("nu", 1.0)?;
            p.finish()?;
            Ok::<_, ParamsError>(Vdp { nu })
        };
        let cfg = config(
            element(serde_json::json!({"nu": 2.0}), false),
            ParticipantKind::Plant,
            vec![1, 2],
        );
        let (x0, adapter) = plant_element(&cfg.participant, build).expect("builds");
        assert_eq!(x0, [0.5, -0.25, 0.25]);
        assert_eq!(adapter.plant.nu, 2.0);
        assert_eq!(adapter.state_names(), ["x1", "x2", "k"]);

        let err = |cfg: &AgentConfig| {
            plant_element(&cfg.participant, build)
                .err()
                .expect("refused")
                .to_string()
        };
        let typo = config(
            element(serde_json::json!({"mu": 2.0}), false),
            ParticipantKind::Plant,
            vec![1, 2],
        );
        assert_eq!(
            err(&typo),
            "params: unknown key `mu` (this model accepts: nu)"
        );
        let bad = config(
            element(serde_json::json!({"nu": -1}), false),
            ParticipantKind::Plant,
            vec![1, 2],
        );
        assert_eq!(err(&bad), "params.nu: expected a number > 0, found -1");
        let ft = config(
            element(serde_json::json!({}), true),
            ParticipantKind::Plant,
            vec![1, 2],
        );
        assert!(err(&ft).contains("feedthrough = true"), "{}", err(&ft));
        let mut short = cfg.clone();
        short.participant.x0 = vec![1.0, 2.0];
        // Counted against the plant's own states: the controller's `k` is cosync's.
        assert!(
            err(&short).ends_with("node[1].plant.x0: expected 2 numbers (the states `x1`, `x2` of this plant), found 1"),
            "{}",
            err(&short)
        );
        let mut long = cfg.clone();
        long.participant.x0 = vec![1.0, 2.0, 3.0, 0.25];
        assert!(err(&long).contains("found 3"), "{}", err(&long));
        let ports = config(
            element(serde_json::json!({}), false),
            ParticipantKind::Plant,
            vec![1],
        );
        assert!(err(&ports).contains("2 input ports"), "{}", err(&ports));
        let edge = config(
            element(serde_json::json!({}), false),
            ParticipantKind::Edge,
            vec![1, 2],
        );
        assert_eq!(
            err(&edge),
            "this executable runs plant participants; the configuration is for an edge"
        );
    }

    struct Lag {
        ft: bool,
    }
    impl EdgeModel for Lag {
        fn state_names(&self) -> Vec<String> {
            vec!["eta".into()]
        }
        fn initial_state(&self) -> Vec<f64> {
            vec![0.0]
        }
        fn feedthrough(&self) -> bool {
            self.ft
        }
        fn output(&self, x: &[f64], varrho: f64) -> f64 {
            x[0] + varrho
        }
        fn derivative(&self, _t: f64, x: &[f64], varrho: f64, dx: &mut [f64]) {
            dx[0] = -x[0] + varrho;
        }
    }

    #[test]
    fn edge_adapter_forms_varrho_and_hides_it_without_feedthrough() {
        let mut honest = EdgeElement::new(Lag { ft: true }, (-0.5, 0.5)).unwrap();
        let mut out = [0.0];
        honest.outputs(0.0, &[1.0], &[2.0, 4.0], &mut out);
        assert_eq!(out[0], 2.0);
        let (mut dx, mut sig) = ([0.0], [0.0]);
        honest.derivative(0.0, &[1.0], &[2.0, 4.0], &mut dx, &mut sig);
        assert_eq!((dx[0], sig[0]), (0.0, 1.0));
        // A model that declares no feedthrough but reads ϱ gets NaN: caught as non-finite.
        let mut liar = EdgeElement::new(Lag { ft: false }, (-0.5, 0.5)).unwrap();
        liar.outputs(0.0, &[1.0], &[2.0, 4.0], &mut out);
        assert!(out[0].is_nan());
        assert_eq!(liar.feedthrough(), [false, false]);

        let cfg = |ft| {
            config(
                ElementConfig::Custom(CustomElement {
                    agent: agent(serde_json::json!({}), ft),
                    node: None,
                    edge: Some(EdgeWiring { b: (-0.5, 0.5) }),
                }),
                ParticipantKind::Edge,
                vec![0, 1],
            )
        };
        let build = |_: &serde_json::Value| Ok::<_, ParamsError>(Lag { ft: true });
        assert!(edge_element(&cfg(true).participant, build).is_ok());
        let e = edge_element(&cfg(false).participant, build)
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("set `feedthrough = true`"), "{e}");
    }
}
