//! Plug in your own agent: write a node plant or an edge element as a small trait impl, and
//! one call to [`run_plant`] or [`run_edge`] in `main` does everything else — it reads the
//! configuration the coordinator writes on stdin, builds your model from the topology's
//! `params` table, answers the handshake, connects to the run's barrier and iceoryx2
//! services and runs every RK4 stage in lock step with the other participants (the same
//! stage loop, [`cosync_runtime::agent::serve`], as the built-in agents), prints errors on stderr and
//! exits with the right code.
//!
//! # What a custom plant computes
//!
//! A custom plant takes the place of a built-in plant at its node and is wired exactly like
//! one: its input ports are `[d_i]` if the node has an exosystem, `y_j` of every neighbour j
//! (ascending) if the node has a controller, and `v_g` of every incident edge element g
//! (ascending) — see [`cosync_core::element::PlantElement`]. The coordinator hands the agent that
//! wiring ([`cosync_core::network::NodeWiring`]: the node controller, the weights `a_ij`, the
//! incidence entries `b_ig`) and the adapter of this module runs the built-in node
//! controller around your plant, with the same arithmetic as a built-in node:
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
//! A custom edge element g between nodes i (tail) and j receives `[y_i, y_j]`, the adapter
//! forms `ϱ_g = b_ig y_i + b_jg y_j` (eq. (CouplingAtEdge)) and your model maps it to `v_g`,
//! which enters `u_i` and `u_j` as above. Whether `v_g` depends on `ϱ_g` within a stage is
//! your model's [`Edge::feedthrough`] and must agree with the topology's `feedthrough` key.
//!
//! # Example
//!
//! A FitzHugh–Nagumo neuron as a node plant (`examples/custom-plant` is this, with tests):
//!
//! ```no_run
//! use cosync::sdk::{Params, Plant, run_plant};
//!
//! struct FitzHughNagumo { a: f64, b: f64, eps: f64 }
//!
//! impl Plant for FitzHughNagumo {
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
//! fn main() {
//!     // Started by the coordinator (or `coordinator check-agent -- <this binary>`).
//!     run_plant(|params: &serde_json::Value| {
//!         let p = Params::new(params);
//!         let model = FitzHughNagumo {
//!             a: p.f64_or("a", 0.7)?,
//!             b: p.f64_or("b", 0.8)?,
//!             eps: p.positive_or("eps", 0.08)?,
//!         };
//!         p.finish()?;
//!         Ok::<_, String>(model)
//!     })
//! }
//! ```
//!
//! The adapter is an ordinary [`Element`], so a model can be tested without a coordinator:
//!
//! ```
//! use cosync_core::element::Element;
//! use cosync_core::network::NodeWiring;
//! use cosync::sdk::{Plant, PlantAdapter};
//!
//! struct Integrator;
//! impl Plant for Integrator {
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
//! };
//! let mut node = PlantAdapter::new(Integrator, wiring).unwrap();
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

use cosync_core::element::{Element, NodeControl, NodeCoupling};
use cosync_core::network::{CustomElement, ElementConfig, NodeWiring, ParticipantKind};
use cosync_runtime::agent::{self, AgentError};
use cosync_runtime::protocol::AgentConfig;

/// A node plant, paper eq. (System): `ẋ = f(t, x, u, d)`, `y = h(x)`, with scalar input `u`,
/// disturbance `d` and output `y`.
///
/// The methods take `&self`: a stage evaluation must be a pure function of its arguments, so
/// that a run is reproducible and agrees with any other implementation of the same
/// equations. Arithmetic is yours; cosync runs classic RK4 with the run's fixed step around
/// it.
pub trait Plant {
    /// Names of the state components, e.g. `x1`, `x2` (columns `node<i>.<name>` of the
    /// results). They must be distinct from the controller's (`xi1`…, `k`, `k_1`…).
    fn state_names(&self) -> Vec<String>;
    /// The initial state used when the topology gives no `x0` (same length as the names).
    fn initial_state(&self) -> Vec<f64>;
    /// Output `y = h(x)`, from the plant state only.
    fn output(&self, x: &[f64]) -> f64;
    /// `ẋ = f(t, x, u, d)` into `dx` (as long as `x`). `u` is the node controller's output
    /// minus the edges' `Σ_g b_ig v_g`; `d` is the exosystem's output, 0 without one.
    fn derivative(&self, t: f64, x: &[f64], u: f64, d: f64, dx: &mut [f64]);
    /// The shortage of passivity σ of eq. (Dissipation), if known: the plant is
    /// incrementally output-feedback passive, `Ṡ ≤ σ |Δy|² + Δy Δu` for some storage S.
    /// Theorem 1's adaptive gains need no value of σ, static coupling needs `gain · λ2 > σ`.
    /// It does not change the run: the SDK sends it in the hello, `check-agent` prints it,
    /// and a run whose topology states another `sigma` for this plant is refused.
    /// `coordinator check` starts no agent and reads σ from the topology's `sigma` key.
    fn sigma(&self) -> Option<f64> {
        None
    }
}

/// An edge element, driven by `ϱ_g = b_ig y_i + b_jg y_j` (eq. (CouplingAtEdge)) and
/// publishing `v_g`.
pub trait Edge {
    /// Names of the state components (columns `edge<g>.<name>`; may be empty).
    fn state_names(&self) -> Vec<String>;
    /// The initial state used when the topology gives no `x0`.
    fn initial_state(&self) -> Vec<f64>;
    /// Whether [`Edge::output`] reads `varrho` (direct feedthrough). When false, `output`
    /// is called with `varrho = NaN`, so that a model that reads it anyway is caught at
    /// once (a non-finite output stops the run, naming it).
    fn feedthrough(&self) -> bool;
    /// `v_g` from the edge state and, with feedthrough, the same stage's `ϱ_g`.
    fn output(&self, x: &[f64], varrho: f64) -> f64;
    /// The state derivative from `ϱ_g` of the same stage.
    fn derivative(&self, t: f64, x: &[f64], varrho: f64, dx: &mut [f64]);
}

/// A [`Plant`] with the node controller and wiring of its node: the [`Element`] a custom
/// plant agent runs, computing what [`cosync_core::element::PlantElement`] computes for a built-in
/// plant (the same operations in the same order).
pub struct PlantAdapter<P> {
    plant: P,
    wiring: NodeWiring,
    /// Plant state dimension.
    n: usize,
    /// Dimension of the controller's internal model.
    m: usize,
}

impl<P: Plant> PlantAdapter<P> {
    /// Checks that the wiring fits together (controller state length) and wraps the plant.
    pub fn new(plant: P, wiring: NodeWiring) -> Result<Self, String> {
        let n = plant.state_names().len();
        let init = plant.initial_state().len();
        if init != n {
            return Err(format!(
                "the plant names {n} states but its initial state has {init} values"
            ));
        }
        let m = match &wiring.control {
            Some(NodeControl::Theorem1(c)) => c.state_dim() - usize::from(c.mode.is_adaptive()),
            Some(NodeControl::EdgeWiseAdaptive { internal_model, .. }) => {
                internal_model.as_ref().map_or(0, |e| e.m)
            }
            None => 0,
        };
        let adapter = Self {
            plant,
            wiring,
            n,
            m,
        };
        let control_dim = adapter.control_names().len();
        if adapter.wiring.control_x0.len() != control_dim {
            return Err(format!(
                "the node controller has {control_dim} states but its initial state has {} values",
                adapter.wiring.control_x0.len()
            ));
        }
        Ok(adapter)
    }

    /// The wrapped plant.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// Input ports: `[d]`, neighbours, incident edge elements.
    pub fn ports(&self) -> usize {
        usize::from(self.wiring.disturbed)
            + self.wiring.neighbor_weights.len()
            + self.wiring.edge_b.len()
    }

    fn control_names(&self) -> Vec<String> {
        match &self.wiring.control {
            Some(NodeControl::Theorem1(c)) => c.state_names(),
            Some(NodeControl::EdgeWiseAdaptive { .. }) => (1..=self.m)
                .map(|k| format!("xi{k}"))
                .chain((1..=self.wiring.neighbor_weights.len()).map(|k| format!("k_{k}")))
                .collect(),
            None => Vec::new(),
        }
    }

    /// The full initial state `[plant, controller]` from the plant's own initial state.
    pub fn initial_state(&self) -> Vec<f64> {
        let mut x0 = self.plant.initial_state();
        x0.extend_from_slice(&self.wiring.control_x0);
        x0
    }
}

impl<P: Plant> Element for PlantAdapter<P> {
    fn state_names(&self) -> Vec<String> {
        let mut names = self.plant.state_names();
        names.extend(self.control_names());
        names
    }

    fn output_names(&self) -> Vec<String> {
        vec!["y".into()]
    }

    fn signal_names(&self) -> Vec<String> {
        let mut names = vec!["u".to_string()];
        if self.wiring.control.is_some() {
            names.push("rho".into());
        }
        names
    }

    fn feedthrough(&self) -> Vec<bool> {
        vec![false; self.ports()]
    }

    fn outputs(&mut self, _t: f64, x: &[f64], _inputs: &[f64], out: &mut [f64]) {
        out[0] = self.plant.output(&x[..self.n]);
    }

    fn sigma(&self) -> Option<f64> {
        self.plant.sigma()
    }

    // The node side is `NodeCoupling`, shared with `PlantElement`, so a custom plant with a
    // built-in plant's equations gives its numbers bit for bit (tested below and in
    // tests/agents.rs).
    fn derivative(
        &mut self,
        t: f64,
        x: &[f64],
        inputs: &[f64],
        dx: &mut [f64],
        signals: &mut [f64],
    ) {
        let w = &self.wiring;
        let (xp, xc) = x.split_at(self.n);
        let (dxp, dxc) = dx.split_at_mut(self.n);
        let y = self.plant.output(xp);
        let coupling = NodeCoupling {
            control: w.control.as_ref(),
            im_dim: self.m,
            disturbed: w.disturbed,
            neighbor_weights: &w.neighbor_weights,
            edge_b: &w.edge_b,
        };
        let node = coupling.evaluate(y, inputs, xc, dxc);
        self.plant.derivative(t, xp, node.u, node.d, dxp);
        node.write_signals(signals);
    }
}

/// An [`Edge`] with its incidence entries: the [`Element`] a custom edge agent runs.
pub struct EdgeAdapter<E> {
    edge: E,
    b: (f64, f64),
    feedthrough: bool,
}

impl<E: Edge> EdgeAdapter<E> {
    pub fn new(edge: E, b: (f64, f64)) -> Result<Self, String> {
        let (n, init) = (edge.state_names().len(), edge.initial_state().len());
        if init != n {
            return Err(format!(
                "the edge names {n} states but its initial state has {init} values"
            ));
        }
        let feedthrough = edge.feedthrough();
        Ok(Self {
            edge,
            b,
            feedthrough,
        })
    }

    /// The wrapped model.
    pub fn edge(&self) -> &E {
        &self.edge
    }

    #[inline]
    fn varrho(&self, inputs: &[f64]) -> f64 {
        cosync_core::element::varrho(self.b, inputs)
    }
}

impl<E: Edge> Element for EdgeAdapter<E> {
    fn state_names(&self) -> Vec<String> {
        self.edge.state_names()
    }
    fn output_names(&self) -> Vec<String> {
        vec!["v".into()]
    }
    fn signal_names(&self) -> Vec<String> {
        vec!["varrho".into()]
    }
    fn feedthrough(&self) -> Vec<bool> {
        vec![self.feedthrough; 2]
    }
    fn outputs(&mut self, _t: f64, x: &[f64], inputs: &[f64], out: &mut [f64]) {
        let varrho = if self.feedthrough {
            self.varrho(inputs)
        } else {
            f64::NAN
        };
        out[0] = self.edge.output(x, varrho);
    }
    fn derivative(
        &mut self,
        t: f64,
        x: &[f64],
        inputs: &[f64],
        dx: &mut [f64],
        signals: &mut [f64],
    ) {
        let varrho = self.varrho(inputs);
        self.edge.derivative(t, x, varrho, dx);
        signals[0] = varrho;
    }
}

/// The topology's `params` table with typed look-ups. Every key read is remembered, so
/// that [`Params::finish`] can refuse keys the model does not know (a typo never falls back
/// to a default silently).
pub struct Params<'a> {
    value: &'a serde_json::Value,
    read: RefCell<BTreeSet<String>>,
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
    pub fn f64_or(&self, key: &str, default: f64) -> Result<f64, String> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => v
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("params.{key}: expected a finite number, found {v}")),
        }
    }

    /// A finite number > 0, or `default` when absent.
    pub fn positive_or(&self, key: &str, default: f64) -> Result<f64, String> {
        let x = self.f64_or(key, default)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(format!("params.{key}: expected a number > 0, found {x}"))
        }
    }

    /// An array of finite numbers, or `default` when absent.
    pub fn vec_or(&self, key: &str, default: &[f64]) -> Result<Vec<f64>, String> {
        match self.get(key) {
            None => Ok(default.to_vec()),
            Some(serde_json::Value::Array(items)) => items
                .iter()
                .map(|v| v.as_f64().filter(|x| x.is_finite()))
                .collect::<Option<Vec<f64>>>()
                .ok_or_else(|| format!("params.{key}: expected an array of finite numbers")),
            Some(v) => Err(format!(
                "params.{key}: expected an array of numbers, found {v}"
            )),
        }
    }

    /// A string, or `default` when absent (`params.key: expected a string, found 3`).
    pub fn string_or(&self, key: &str, default: &str) -> Result<String, String> {
        match self.get(key) {
            None => Ok(default.to_string()),
            Some(serde_json::Value::String(v)) => Ok(v.clone()),
            Some(v) => Err(wrong_type(key, "a string", v)),
        }
    }

    /// A string that must be given (`params.key: missing: expected a string`).
    pub fn string(&self, key: &str) -> Result<String, String> {
        match self.get(key) {
            None => Err(format!("params.{key}: missing: expected a string")),
            Some(serde_json::Value::String(v)) => Ok(v.clone()),
            Some(v) => Err(wrong_type(key, "a string", v)),
        }
    }

    /// A boolean (`true`/`false`, not `1` or `"yes"`), or `default` when absent.
    pub fn bool_or(&self, key: &str, default: bool) -> Result<bool, String> {
        match self.get(key) {
            None => Ok(default),
            Some(serde_json::Value::Bool(b)) => Ok(*b),
            Some(v) => Err(wrong_type(key, "a boolean (true or false)", v)),
        }
    }

    /// Refuses keys that no look-up asked for, naming the accepted ones.
    pub fn finish(&self) -> Result<(), String> {
        let read = self.read.borrow();
        let Some(table) = self.value.as_object() else {
            return match self.value {
                serde_json::Value::Null => Ok(()),
                v => Err(format!("params: expected a table, found {v}")),
            };
        };
        let unknown: Vec<&str> = table
            .keys()
            .map(String::as_str)
            .filter(|k| !read.contains(*k))
            .collect();
        if unknown.is_empty() {
            return Ok(());
        }
        let accepted: Vec<&str> = read.iter().map(String::as_str).collect();
        Err(format!(
            "params: unknown key{} {} (this model accepts: {})",
            if unknown.len() > 1 { "s" } else { "" },
            unknown
                .iter()
                .map(|k| format!("`{k}`"))
                .collect::<Vec<_>>()
                .join(", "),
            if accepted.is_empty() {
                "none".to_string()
            } else {
                accepted.join(", ")
            }
        ))
    }
}

/// `params.key: expected <what>, found a number (3)`: the JSON type found, and the value.
fn wrong_type(key: &str, what: &str, found: &serde_json::Value) -> String {
    let kind = match found {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "a table",
    };
    format!("params.{key}: expected {what}, found {kind} ({found})")
}

/// Why an SDK agent stopped.
#[derive(Debug, thiserror::Error)]
pub enum SdkError {
    /// The configuration does not fit this agent (wrong kind, bad params, wrong x0 length,
    /// feedthrough declaration): exit code 2, before the handshake.
    #[error("{0}")]
    Config(String),
    /// The run failed after the handshake started: exit code 1.
    #[error(transparent)]
    Agent(#[from] AgentError),
}

impl SdkError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            Self::Config(_) => 2,
            Self::Agent(_) => 1,
        }
    }
}

fn custom_element(config: &AgentConfig, kind: ParticipantKind) -> Result<&CustomElement, String> {
    let p = &config.participant;
    let word = |k: ParticipantKind| match k {
        ParticipantKind::Plant => "plant",
        ParticipantKind::Exosystem => "exosystem",
        ParticipantKind::Edge => "edge",
    };
    if p.kind != kind {
        return Err(format!(
            "this executable runs {} participants; the configuration is for {} {}",
            word(kind),
            if p.kind == ParticipantKind::Plant {
                "a"
            } else {
                "an"
            },
            word(p.kind)
        ));
    }
    match &p.element {
        ElementConfig::Custom(c) => Ok(c),
        _ => Err("the configuration is for a built-in model, not a custom agent".into()),
    }
}

/// The initial state to run from: the topology's (checked for length), else the model's.
///
/// `names` are the model's own states; `extra` states follow them in the configuration's x0
/// (a node controller's, which cosync appends: the user writes only the plant's). A wrong
/// length is reported against the topology field the user wrote, counting the model's own
/// states only.
fn initial_state(
    config: &AgentConfig,
    names: &[String],
    extra: usize,
    own: Vec<f64>,
) -> Result<Vec<f64>, String> {
    let given = &config.participant.x0;
    if given.is_empty() {
        return Ok(own);
    }
    let written = given.len().saturating_sub(extra);
    if given.len() < extra || written != names.len() {
        let n = names.len();
        let list: Vec<String> = names.iter().map(|s| format!("`{s}`")).collect();
        let (field, whose) = x0_field(config);
        let location = match &config.participant.element {
            ElementConfig::Custom(c) if !c.location.file.is_empty() => format!("{}: ", c.location),
            _ => String::new(),
        };
        return Err(format!(
            "{location}{field}: expected {n} number{} (the state{} {} of this {whose}), found {written}",
            if n == 1 { "" } else { "s" },
            if n == 1 { "" } else { "s" },
            list.join(", ")
        ));
    }
    Ok(given.clone())
}

/// The topology field of a custom participant's x0 (`node[2].plant.x0`, `edge[3].custom.x0`)
/// and what it is, from the participant's name (`node2`, `edge3`).
fn x0_field(config: &AgentConfig) -> (String, &'static str) {
    let name = &config.participant.name;
    let number = |prefix: &str| {
        name.strip_prefix(prefix)
            .filter(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
            .map(str::to_string)
    };
    match (config.participant.kind, number("node"), number("edge")) {
        (ParticipantKind::Plant, Some(i), _) => (format!("node[{i}].plant.x0"), "plant"),
        (ParticipantKind::Edge, _, Some(g)) => (format!("edge[{g}].custom.x0"), "edge"),
        (ParticipantKind::Edge, _, _) => ("x0".into(), "edge"),
        _ => ("x0".into(), "plant"),
    }
}

/// Builds the custom plant of `config` with `build(params)`: the configuration to serve
/// (with the full initial state filled in) and the element.
pub fn plant_element<P, F, E>(
    config: &AgentConfig,
    build: F,
) -> Result<(AgentConfig, PlantAdapter<P>), String>
where
    P: Plant,
    F: FnOnce(&serde_json::Value) -> Result<P, E>,
    E: Display,
{
    let custom = custom_element(config, ParticipantKind::Plant)?;
    let Some(wiring) = custom.node.clone() else {
        return Err(
            "the configuration carries no node wiring (is the coordinator older than this agent?)"
                .into(),
        );
    };
    if custom.feedthrough {
        return Err("the topology declares feedthrough = true, but a cosync::sdk plant's output depends on its state only: remove `feedthrough` (or set it to false)".into());
    }
    let plant = build(&custom.params).map_err(|e| e.to_string())?;
    let adapter = PlantAdapter::new(plant, wiring)?;
    let ports = adapter.ports();
    if ports != config.participant.inputs.len() {
        return Err(format!(
            "the wiring describes {ports} input ports but the configuration lists {}",
            config.participant.inputs.len()
        ));
    }
    let own = adapter.plant().state_names();
    let extra = adapter.state_names().len() - own.len();
    let x0 = initial_state(config, &own, extra, adapter.initial_state())?;
    let mut config = config.clone();
    config.participant.x0 = x0;
    Ok((config, adapter))
}

/// Builds the custom edge element of `config` with `build(params)`.
pub fn edge_element<M, F, E>(
    config: &AgentConfig,
    build: F,
) -> Result<(AgentConfig, EdgeAdapter<M>), String>
where
    M: Edge,
    F: FnOnce(&serde_json::Value) -> Result<M, E>,
    E: Display,
{
    let custom = custom_element(config, ParticipantKind::Edge)?;
    let Some(wiring) = custom.edge.clone() else {
        return Err(
            "the configuration carries no edge wiring (is the coordinator older than this agent?)"
                .into(),
        );
    };
    let model = build(&custom.params).map_err(|e| e.to_string())?;
    let adapter = EdgeAdapter::new(model, wiring.b)?;
    if adapter.feedthrough != custom.feedthrough {
        return Err(format!(
            "the topology declares feedthrough = {}, but this edge's output {} ϱ within a stage: set `feedthrough = {}`",
            custom.feedthrough,
            if adapter.feedthrough {
                "depends on"
            } else {
                "does not depend on"
            },
            adapter.feedthrough
        ));
    }
    if config.participant.inputs.len() != 2 {
        return Err(format!(
            "an edge element has 2 inputs, the configuration lists {}",
            config.participant.inputs.len()
        ));
    }
    let x0 = initial_state(
        config,
        &adapter.edge.state_names(),
        0,
        adapter.edge.initial_state(),
    )?;
    let mut config = config.clone();
    config.participant.x0 = x0;
    Ok((config, adapter))
}

/// Builds the plant and runs the participant to the end (what [`run_plant`] does, without
/// reading stdin for the configuration or exiting).
pub fn serve_plant<P, F, E>(config: &AgentConfig, build: F) -> Result<(), SdkError>
where
    P: Plant,
    F: FnOnce(&serde_json::Value) -> Result<P, E>,
    E: Display,
{
    let (config, mut element) = plant_element(config, build).map_err(SdkError::Config)?;
    serve(&config, &mut element)
}

/// Builds the edge model and runs the participant to the end.
pub fn serve_edge<M, F, E>(config: &AgentConfig, build: F) -> Result<(), SdkError>
where
    M: Edge,
    F: FnOnce(&serde_json::Value) -> Result<M, E>,
    E: Display,
{
    let (config, mut element) = edge_element(config, build).map_err(SdkError::Config)?;
    serve(&config, &mut element)
}

fn serve(config: &AgentConfig, element: &mut dyn Element) -> Result<(), SdkError> {
    agent::serve(config, element).map_err(|e| {
        agent::fail_barrier(config);
        SdkError::Agent(e)
    })
}

/// The whole `main` of a custom plant agent: reads the configuration from stdin, builds the
/// plant with `build(params)` (`params` is the topology's `params` table as JSON; return an
/// error to refuse it), runs the participant and exits: code 0 when the run ended normally,
/// 1 when it failed, 2 when the configuration does not fit. Errors are printed on stderr as
/// `<name>: error: <reason>`, where the coordinator shows them.
pub fn run_plant<P, F, E>(build: F) -> !
where
    P: Plant,
    F: FnOnce(&serde_json::Value) -> Result<P, E>,
    E: Display,
{
    run_main(|config| serve_plant(config, build))
}

/// The whole `main` of a custom edge agent; see [`run_plant`].
pub fn run_edge<M, F, E>(build: F) -> !
where
    M: Edge,
    F: FnOnce(&serde_json::Value) -> Result<M, E>,
    E: Display,
{
    run_main(|config| serve_edge(config, build))
}

fn run_main(serve: impl FnOnce(&AgentConfig) -> Result<(), SdkError>) -> ! {
    let program = std::env::args().next().unwrap_or_else(|| "agent".into());
    if std::io::stdin().is_terminal() {
        eprintln!(
            "{program}: a cosync agent: the coordinator starts it from a topology file; to try it alone, run `coordinator check-agent -- {program}`"
        );
        std::process::exit(2);
    }
    let config = match agent::read_config() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{program}: error: {e}");
            std::process::exit(2);
        }
    };
    let code = match serve(&config) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("{}: error: {e}", config.participant.name);
            e.exit_code()
        }
    };
    std::process::exit(code)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cosync_core::element::PlantElement;
    use cosync_core::models::{ControllerMode, Exosystem, NodeController};
    use cosync_core::network::{EdgeWiring, ParticipantConfig};
    use cosync_core::topology::{CustomAgent, Location};

    /// Van der Pol written against the SDK, with the built-in's arithmetic.
    struct Vdp {
        nu: f64,
    }

    impl Plant for Vdp {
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

    /// The adapter computes exactly what `PlantElement` computes, for every controller.
    #[test]
    fn adapter_matches_the_built_in_plant_element_bit_for_bit() {
        for control in controls() {
            let builtin = PlantElement {
                plant: cosync_core::models::Plant::VanDerPol { nu: 1.1 },
                control: control.clone(),
                disturbed: true,
                neighbor_weights: vec![0.09, 0.36],
                edge_b: vec![-0.3, 0.6],
            };
            let dim = builtin.state_names().len();
            let wiring = NodeWiring {
                control: control.clone(),
                disturbed: true,
                neighbor_weights: vec![0.09, 0.36],
                edge_b: vec![-0.3, 0.6],
                control_x0: vec![0.0; dim - 2],
            };
            let mut adapter = PlantAdapter::new(Vdp { nu: 1.1 }, wiring).expect("adapter");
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
        assert_eq!(p.f64_or("x", 0.0), Ok(1.5));
        assert_eq!(p.f64_or("n", 0.0), Ok(2.0));
        assert_eq!(p.f64_or("absent", 7.0), Ok(7.0));
        assert_eq!(
            p.positive_or("neg", 1.0),
            Err("params.neg: expected a number > 0, found -1".into())
        );
        assert_eq!(p.vec_or("v", &[]), Ok(vec![1.0, 2.0]));
        assert!(p.vec_or("bad_v", &[]).is_err());
        assert_eq!(p.string_or("name", "x"), Ok("fhn".into()));
        assert_eq!(p.string_or("absent_s", "dflt"), Ok("dflt".into()));
        assert_eq!(p.string("name"), Ok("fhn".into()));
        assert_eq!(
            p.string("missing"),
            Err("params.missing: missing: expected a string".into())
        );
        assert_eq!(
            p.string_or("x", ""),
            Err("params.x: expected a string, found a number (1.5)".into())
        );
        assert_eq!(p.bool_or("on", false), Ok(true));
        assert_eq!(p.bool_or("absent_b", true), Ok(true));
        assert_eq!(
            p.bool_or("name", false),
            Err("params.name: expected a boolean (true or false), found a string (\"fhn\")".into())
        );
        assert_eq!(
            p.bool_or("n", false),
            Err("params.n: expected a boolean (true or false), found a number (2)".into())
        );
        assert_eq!(p.get("x"), Some(&serde_json::json!(1.5)));
        // Every key was read: nothing unknown.
        assert_eq!(p.finish(), Ok(()));
        let q = Params::new(&v);
        q.bool_or("on", false).unwrap();
        let e = q.finish().unwrap_err();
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
            Ok::<_, String>(Vdp { nu })
        };
        let cfg = config(
            element(serde_json::json!({"nu": 2.0}), false),
            ParticipantKind::Plant,
            vec![1, 2],
        );
        let (served, adapter) = plant_element(&cfg, build).expect("builds");
        assert_eq!(served.participant.x0, [0.5, -0.25, 0.25]);
        assert_eq!(adapter.plant().nu, 2.0);
        assert_eq!(adapter.state_names(), ["x1", "x2", "k"]);

        let err = |cfg: &AgentConfig| plant_element(cfg, build).err().expect("refused");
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
    impl Edge for Lag {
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
        let mut honest = EdgeAdapter::new(Lag { ft: true }, (-0.5, 0.5)).unwrap();
        let mut out = [0.0];
        honest.outputs(0.0, &[1.0], &[2.0, 4.0], &mut out);
        assert_eq!(out[0], 2.0);
        let (mut dx, mut sig) = ([0.0], [0.0]);
        honest.derivative(0.0, &[1.0], &[2.0, 4.0], &mut dx, &mut sig);
        assert_eq!((dx[0], sig[0]), (0.0, 1.0));
        // A model that declares no feedthrough but reads ϱ gets NaN: caught as non-finite.
        let mut liar = EdgeAdapter::new(Lag { ft: false }, (-0.5, 0.5)).unwrap();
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
        let build = |_: &serde_json::Value| Ok::<_, String>(Lag { ft: true });
        assert!(edge_element(&cfg(true), build).is_ok());
        let e = edge_element(&cfg(false), build).err().expect("refused");
        assert!(e.contains("set `feedthrough = true`"), "{e}");
    }
}
