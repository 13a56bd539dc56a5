//! `AgentConfig.participant`: one participant of the run, what it computes (its element and
//! the models inside) and its wiring, in protocol 1's JSON. Each type mirrors a domain type of
//! `cosync-core` field for field and converts to and from it explicitly; the domain types
//! carry no serde derives, so renaming a field there cannot change what goes over the pipe.

use super::InvalidConfig;
use cosync_core::edges::Family as EdgeFamily;
use cosync_core::element as el;
use cosync_core::models as m;
use cosync_core::network as net;
use cosync_core::plants::{Builtin, Family};
use cosync_core::topology as topo;
use serde::{Deserialize, Serialize};

/// `participant`: [`net::ParticipantConfig`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Participant {
    pub name: String,
    pub kind: ParticipantKind,
    pub id: usize,
    pub element: Element,
    pub x0: Vec<f64>,
    pub inputs: Vec<usize>,
}

/// `participant.kind`: [`net::ParticipantKind`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ParticipantKind {
    Plant,
    Exosystem,
    Edge,
    Block,
}

/// `participant.element`, tagged by `"element"`: [`net::ElementConfig`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "element", rename_all = "kebab-case")]
pub enum Element {
    Plant(PlantElement),
    Exosystem(ExosystemElement),
    Edge(EdgeElement),
    Block(super::block::BlockElement),
    Custom(CustomElement),
}

/// [`el::PlantElement`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlantElement {
    pub plant: Plant,
    pub control: Option<NodeControl>,
    pub disturbed: bool,
    pub neighbor_weights: Vec<f64>,
    pub edge_b: Vec<f64>,
    /// Absent when 0 (no block drives the node), so a network without blocks sends the
    /// bytes it always sent.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub extra_inputs: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// Builds [`Plant`] from the plant families' list (`cosync_core::for_each_plant_family!`):
/// one variant per registered family carrying that family's own wire form, and the
/// conversions of those variants.
macro_rules! wire_plant {
    ($($variant:ident = $name:literal => $ty:ty),* $(,)?) => {
        /// A built-in plant, tagged by `"model"`: [`m::Plant`].
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "model")]
        pub enum Plant {
            $(
                #[serde(rename = $name)]
                $variant(<$ty as Family>::Wire),
            )*
        }

        impl From<&m::Plant> for Plant {
            fn from(p: &m::Plant) -> Self {
                match p.builtin() {
                    $(Builtin::$variant(p) => Plant::$variant(p.to_wire()),)*
                }
            }
        }

        impl TryFrom<Plant> for m::Plant {
            type Error = InvalidConfig;
            fn try_from(p: Plant) -> Result<Self, InvalidConfig> {
                Ok(match p {
                    $(Plant::$variant(w) => {
                        Self::Family(Builtin::$variant(<$ty as Family>::from_wire(w)?))
                    })*
                })
            }
        }
    };
}

cosync_core::for_each_plant_family!(wire_plant);

/// A Lur'e nonlinearity, tagged by `"kind"`: [`m::Nonlinearity`] (its families' wire form).
pub use cosync_core::plants::phi::Wire as Nonlinearity;

/// A node controller, tagged by `"law"`: [`el::NodeControl`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "kebab-case")]
pub enum NodeControl {
    Theorem1(NodeController),
    EdgeWiseAdaptive {
        gamma: f64,
        internal_model: Option<Exosystem>,
    },
}

/// [`m::NodeController`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NodeController {
    pub mode: ControllerMode,
    pub gamma: f64,
    pub gain: f64,
    pub internal_model: Option<Exosystem>,
}

/// [`m::ControllerMode`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerMode {
    Full,
    Adaptive,
    InternalModel,
    Static,
}

/// [`m::Exosystem`]: `{"m", "s": [S row-major], "r": [R]}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Exosystem {
    pub m: usize,
    pub s: Vec<f64>,
    pub r: Vec<f64>,
}

/// [`el::ExosystemElement`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExosystemElement {
    pub model: Exosystem,
}

/// [`el::EdgeElement`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EdgeElement {
    pub law: EdgeLaw,
    /// `[b_ig, b_jg]`.
    pub b: [f64; 2],
}

/// What runs on an edge, tagged by `"kind"`: [`el::EdgeLaw`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum EdgeLaw {
    Controller(EdgeController),
    Dynamic(DynamicEdge),
}

/// [`m::EdgeController`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EdgeController {
    pub mode: ControllerMode,
    pub delta: f64,
    pub gain: f64,
    pub h_row: Vec<f64>,
    pub internal_model: StackedExosystem,
    /// Output dimension q; absent means 1, so q = 1 configurations are the
    /// bytes they always were.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub q: usize,
}

fn one() -> usize {
    1
}

#[allow(clippy::trivially_copy_pass_by_ref)]
fn is_one(q: &usize) -> bool {
    *q == 1
}

/// [`m::StackedExosystem`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StackedExosystem {
    pub blocks: Vec<Exosystem>,
}

/// [`m::DynamicEdge`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DynamicEdge {
    pub dynamics: EdgeDynamics,
    pub adaptive_delta: Option<f64>,
    /// Output dimension q; absent means 1 (q = 1 messages stay as small as they can be).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub q: usize,
}

/// Builds [`EdgeDynamics`] from the edge families' list (`cosync_core::for_each_edge_family!`):
/// a family without data is a bare name (`"lag"`), one with data is `{"<model>": {…}}`
/// carrying that family's own wire form, and the conversions of those variants.
macro_rules! wire_edge_dynamics {
    ($($variant:ident $(($data:ident: $dty:ty => $wty:ty))? = $name:literal => $ty:ty),* $(,)?) => {
        /// [`m::EdgeDynamics`].
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        pub enum EdgeDynamics {
            $(
                #[serde(rename = $name)]
                $variant $(($wty))?,
            )*
        }

        impl From<&m::EdgeDynamics> for EdgeDynamics {
            fn from(d: &m::EdgeDynamics) -> Self {
                match d {
                    $(m::EdgeDynamics::$variant $(($data))? => {
                        Self::$variant $((<$ty as EdgeFamily>::to_wire($data)))?
                    })*
                }
            }
        }

        impl TryFrom<EdgeDynamics> for m::EdgeDynamics {
            type Error = InvalidConfig;
            fn try_from(d: EdgeDynamics) -> Result<Self, InvalidConfig> {
                Ok(match d {
                    $(EdgeDynamics::$variant $(($data))? => {
                        Self::$variant $((<$ty as EdgeFamily>::from_wire($data)?))?
                    })*
                })
            }
        }
    };
}

cosync_core::for_each_edge_family!(wire_edge_dynamics);

/// An equation edge's wire form: the text of its expressions and its parameters.
pub use cosync_core::edges::equations::Wire as EdgeEquations;

/// A custom agent: the topology's declaration flattened into the element object, plus the
/// wiring of its place (exactly one of `node` and `edge`): [`net::CustomElement`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CustomElement {
    #[serde(flatten)]
    pub agent: CustomAgent,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub node: Option<NodeWiring>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge: Option<EdgeWiring>,
}

/// [`topo::CustomAgent`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CustomAgent {
    pub command: String,
    pub args: Vec<String>,
    pub working_dir: Option<String>,
    /// The topology's `params` table, unchanged.
    pub params: serde_json::Value,
    #[serde(default)]
    pub feedthrough: bool,
    pub x0: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<f64>,
    pub location: Location,
    #[serde(default)]
    pub field: String,
    /// A custom plant's output dimension q; absent means 1.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub outputs: usize,
}

/// [`topo::Location`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Location {
    pub file: String,
    pub line: usize,
    pub column: usize,
}

/// [`net::NodeWiring`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NodeWiring {
    pub control: Option<NodeControl>,
    pub disturbed: bool,
    pub neighbor_weights: Vec<f64>,
    pub edge_b: Vec<f64>,
    pub control_x0: Vec<f64>,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub extra_inputs: usize,
}

/// [`net::EdgeWiring`]: `{"b": [b_ig, b_jg]}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EdgeWiring {
    pub b: [f64; 2],
}

// ---------------------------------------------------------------------------------------------
// Domain → wire: total.

impl From<&net::ParticipantConfig> for Participant {
    fn from(p: &net::ParticipantConfig) -> Self {
        Self {
            name: p.name.clone(),
            kind: p.kind.into(),
            id: p.id,
            element: (&p.element).into(),
            x0: p.x0.clone(),
            inputs: p.inputs.clone(),
        }
    }
}

impl From<net::ParticipantKind> for ParticipantKind {
    fn from(k: net::ParticipantKind) -> Self {
        match k {
            net::ParticipantKind::Plant => Self::Plant,
            net::ParticipantKind::Exosystem => Self::Exosystem,
            net::ParticipantKind::Edge => Self::Edge,
            net::ParticipantKind::Block => Self::Block,
        }
    }
}

impl From<&net::ElementConfig> for Element {
    fn from(e: &net::ElementConfig) -> Self {
        match e {
            net::ElementConfig::Plant(p) => Self::Plant(PlantElement {
                plant: (&p.plant).into(),
                control: p.control.as_ref().map(Into::into),
                disturbed: p.disturbed,
                neighbor_weights: p.neighbor_weights.clone(),
                edge_b: p.edge_b.clone(),
                extra_inputs: p.extra_inputs,
            }),
            net::ElementConfig::Exosystem(x) => Self::Exosystem(ExosystemElement {
                model: (&x.model).into(),
            }),
            net::ElementConfig::Edge(x) => Self::Edge(EdgeElement {
                law: (&x.law).into(),
                b: [x.b.0, x.b.1],
            }),
            net::ElementConfig::Block(b) => Self::Block(b.into()),
            net::ElementConfig::Custom(c) => Self::Custom(c.into()),
        }
    }
}

impl From<&el::NodeControl> for NodeControl {
    fn from(c: &el::NodeControl) -> Self {
        match c {
            el::NodeControl::Theorem1(c) => Self::Theorem1(NodeController {
                mode: c.mode.into(),
                gamma: c.gamma,
                gain: c.gain,
                internal_model: c.internal_model.as_ref().map(Into::into),
            }),
            el::NodeControl::EdgeWiseAdaptive {
                gamma,
                internal_model,
            } => Self::EdgeWiseAdaptive {
                gamma: *gamma,
                internal_model: internal_model.as_ref().map(Into::into),
            },
        }
    }
}

impl From<m::ControllerMode> for ControllerMode {
    fn from(mode: m::ControllerMode) -> Self {
        match mode {
            m::ControllerMode::Full => Self::Full,
            m::ControllerMode::Adaptive => Self::Adaptive,
            m::ControllerMode::InternalModel => Self::InternalModel,
            m::ControllerMode::Static => Self::Static,
        }
    }
}

impl From<&m::Exosystem> for Exosystem {
    fn from(e: &m::Exosystem) -> Self {
        Self {
            m: e.m,
            s: e.s.clone(),
            r: e.r.clone(),
        }
    }
}

impl From<&el::EdgeLaw> for EdgeLaw {
    fn from(l: &el::EdgeLaw) -> Self {
        match l {
            el::EdgeLaw::Controller(c) => Self::Controller(EdgeController {
                mode: c.mode.into(),
                delta: c.delta,
                gain: c.gain,
                h_row: c.h_row.clone(),
                internal_model: StackedExosystem {
                    blocks: c.internal_model.blocks.iter().map(Into::into).collect(),
                },
                q: c.q,
            }),
            el::EdgeLaw::Dynamic(d) => Self::Dynamic(DynamicEdge {
                dynamics: (&d.dynamics).into(),
                adaptive_delta: d.adaptive_delta,
                q: d.q,
            }),
        }
    }
}

impl From<&net::CustomElement> for CustomElement {
    fn from(c: &net::CustomElement) -> Self {
        let a = &c.agent;
        Self {
            agent: CustomAgent {
                command: a.command.clone(),
                args: a.args.clone(),
                working_dir: a.working_dir.clone(),
                params: a.params.clone(),
                feedthrough: a.feedthrough,
                x0: a.x0.clone(),
                sigma: a.sigma,
                location: Location {
                    file: a.location.file.clone(),
                    line: a.location.line,
                    column: a.location.column,
                },
                field: a.field.clone(),
                outputs: a.outputs,
            },
            node: c.node.as_ref().map(|w| NodeWiring {
                control: w.control.as_ref().map(Into::into),
                disturbed: w.disturbed,
                neighbor_weights: w.neighbor_weights.clone(),
                edge_b: w.edge_b.clone(),
                control_x0: w.control_x0.clone(),
                extra_inputs: w.extra_inputs,
            }),
            edge: c.edge.as_ref().map(|w| EdgeWiring { b: [w.b.0, w.b.1] }),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Wire → domain: checks what the domain's arithmetic relies on (slice lengths), so that a
// configuration that does not fit its models is an error at the handshake, not a panic in
// the first stage.

fn length(field: &'static str, expected: usize, found: usize) -> Result<(), InvalidConfig> {
    if expected == found {
        Ok(())
    } else {
        Err(InvalidConfig::Length {
            field,
            expected,
            found,
        })
    }
}

impl TryFrom<Participant> for net::ParticipantConfig {
    type Error = InvalidConfig;
    fn try_from(p: Participant) -> Result<Self, InvalidConfig> {
        let kind: net::ParticipantKind = p.kind.into();
        // A custom block (an FMU block) is wired by its params alone: no node or edge.
        let element = match p.element {
            Element::Custom(c) if kind == net::ParticipantKind::Block => {
                if c.node.is_some() || c.edge.is_some() {
                    return Err(InvalidConfig::BlockWiring);
                }
                net::ElementConfig::Custom(custom_element(c)?)
            }
            e => e.try_into()?,
        };
        Ok(Self {
            name: p.name,
            kind,
            id: p.id,
            element,
            x0: p.x0,
            inputs: p.inputs,
        })
    }
}

impl From<ParticipantKind> for net::ParticipantKind {
    fn from(k: ParticipantKind) -> Self {
        match k {
            ParticipantKind::Plant => Self::Plant,
            ParticipantKind::Exosystem => Self::Exosystem,
            ParticipantKind::Edge => Self::Edge,
            ParticipantKind::Block => Self::Block,
        }
    }
}

impl TryFrom<Element> for net::ElementConfig {
    type Error = InvalidConfig;
    fn try_from(e: Element) -> Result<Self, InvalidConfig> {
        Ok(match e {
            Element::Plant(p) => Self::Plant(el::PlantElement {
                plant: p.plant.try_into()?,
                control: p.control.map(TryInto::try_into).transpose()?,
                disturbed: p.disturbed,
                neighbor_weights: p.neighbor_weights,
                edge_b: p.edge_b,
                extra_inputs: p.extra_inputs,
            }),
            Element::Exosystem(x) => Self::Exosystem(el::ExosystemElement {
                model: x.model.try_into()?,
            }),
            Element::Edge(x) => Self::Edge(el::EdgeElement {
                law: x.law.try_into()?,
                b: (x.b[0], x.b[1]),
            }),
            Element::Block(b) => Self::Block(b.try_into()?),
            Element::Custom(c) => Self::Custom(c.try_into()?),
        })
    }
}

impl TryFrom<NodeControl> for el::NodeControl {
    type Error = InvalidConfig;
    fn try_from(c: NodeControl) -> Result<Self, InvalidConfig> {
        Ok(match c {
            NodeControl::Theorem1(c) => Self::Theorem1(m::NodeController {
                mode: c.mode.into(),
                gamma: c.gamma,
                gain: c.gain,
                internal_model: c.internal_model.map(TryInto::try_into).transpose()?,
            }),
            NodeControl::EdgeWiseAdaptive {
                gamma,
                internal_model,
            } => Self::EdgeWiseAdaptive {
                gamma,
                internal_model: internal_model.map(TryInto::try_into).transpose()?,
            },
        })
    }
}

impl From<ControllerMode> for m::ControllerMode {
    fn from(mode: ControllerMode) -> Self {
        match mode {
            ControllerMode::Full => Self::Full,
            ControllerMode::Adaptive => Self::Adaptive,
            ControllerMode::InternalModel => Self::InternalModel,
            ControllerMode::Static => Self::Static,
        }
    }
}

impl TryFrom<Exosystem> for m::Exosystem {
    type Error = InvalidConfig;
    fn try_from(e: Exosystem) -> Result<Self, InvalidConfig> {
        let q = (e.r.len() / e.m.max(1)).max(1);
        length("internal_model.r", q * e.m, e.r.len())?;
        length("internal_model.s", e.m * e.m, e.s.len())?;
        Ok(Self {
            m: e.m,
            s: e.s,
            r: e.r,
        })
    }
}

impl TryFrom<EdgeLaw> for el::EdgeLaw {
    type Error = InvalidConfig;
    fn try_from(l: EdgeLaw) -> Result<Self, InvalidConfig> {
        Ok(match l {
            EdgeLaw::Controller(c) => {
                let internal_model = m::StackedExosystem {
                    blocks: c
                        .internal_model
                        .blocks
                        .into_iter()
                        .map(TryInto::try_into)
                        .collect::<Result<_, _>>()?,
                };
                let mode: m::ControllerMode = c.mode.into();
                if mode.has_internal_model() {
                    length("law.h_row", c.q * internal_model.dim(), c.h_row.len())?;
                }
                Self::Controller(m::EdgeController {
                    mode,
                    delta: c.delta,
                    gain: c.gain,
                    h_row: c.h_row,
                    internal_model,
                    q: c.q,
                })
            }
            EdgeLaw::Dynamic(d) => Self::Dynamic(m::DynamicEdge {
                dynamics: d.dynamics.try_into()?,
                adaptive_delta: d.adaptive_delta,
                q: d.q,
            }),
        })
    }
}

impl TryFrom<CustomElement> for net::CustomElement {
    type Error = InvalidConfig;
    fn try_from(c: CustomElement) -> Result<Self, InvalidConfig> {
        if c.node.is_some() == c.edge.is_some() {
            return Err(InvalidConfig::CustomWiring {
                both: c.node.is_some(),
            });
        }
        custom_element(c)
    }
}

/// [`net::CustomElement`] of whichever wiring `c` carries (checked by the caller).
fn custom_element(c: CustomElement) -> Result<net::CustomElement, InvalidConfig> {
    let a = c.agent;
    let node = c
        .node
        .map(|w| -> Result<_, InvalidConfig> {
            Ok(net::NodeWiring {
                control: w.control.map(TryInto::try_into).transpose()?,
                disturbed: w.disturbed,
                neighbor_weights: w.neighbor_weights,
                edge_b: w.edge_b,
                control_x0: w.control_x0,
                extra_inputs: w.extra_inputs,
            })
        })
        .transpose()?;
    let edge = c.edge.map(|w| net::EdgeWiring {
        b: (w.b[0], w.b[1]),
    });
    Ok(net::CustomElement {
        agent: topo::CustomAgent {
            command: a.command,
            args: a.args,
            working_dir: a.working_dir,
            params: a.params,
            feedthrough: a.feedthrough,
            x0: a.x0,
            sigma: a.sigma,
            location: topo::Location {
                file: a.location.file,
                line: a.location.line,
                column: a.location.column,
            },
            field: a.field,
            outputs: a.outputs,
        },
        node,
        edge,
    })
}

#[cfg(test)]
mod edge_dynamics_tests {
    use super::EdgeDynamics;
    use cosync_core::models as m;

    /// Families without data are bare names, one with data an object named by its model.
    #[test]
    fn edge_dynamics_keep_their_json() {
        let lag = EdgeDynamics::from(&m::EdgeDynamics::Lag);
        assert_eq!(serde_json::to_string(&lag).unwrap(), "\"lag\"");
        let integrator = EdgeDynamics::from(&m::EdgeDynamics::Integrator);
        assert_eq!(
            serde_json::to_string(&integrator).unwrap(),
            "\"integrator\""
        );
        let eq = m::EdgeEquations::build(
            vec!["eta".into()],
            vec!["-a*eta + varrho".into()],
            vec!["eta + varrho".into()],
            [("a".to_string(), 2.0)].into(),
        )
        .unwrap();
        let wire = EdgeDynamics::from(&m::EdgeDynamics::Equations(Box::new(eq.clone())));
        let json = serde_json::to_string(&wire).unwrap();
        assert_eq!(
            json,
            r#"{"equations":{"states":["eta"],"f":["-a*eta + varrho"],"v":["eta + varrho"],"params":{"a":2.0}}}"#
        );
        let back: EdgeDynamics = serde_json::from_str(&json).unwrap();
        assert_eq!(
            m::EdgeDynamics::try_from(back).unwrap(),
            m::EdgeDynamics::Equations(Box::new(eq))
        );
    }
}
