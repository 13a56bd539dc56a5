//! From a validated topology to the participants of a run: who exists, what each one
//! computes, and whose outputs each one reads. The same list drives the in-process reference
//! and the multi-process run.

use crate::element::{EdgeElement, EdgeLaw, Element, ExosystemElement, NodeControl, PlantElement};
use crate::models::{EdgeController, Exosystem, NodeController, StackedExosystem};
use crate::topology::{CustomAgent, EdgeSpec, NodeLaw, PlantKind, Topology};

/// The three kinds of participant process.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ParticipantKind {
    /// A node plant with its node controller.
    Plant,
    Exosystem,
    /// An edge controller or dynamic edge.
    Edge,
    /// A `[[block]]` (its name is the topology's).
    Block,
}

impl ParticipantKind {
    pub fn prefix(self) -> &'static str {
        match self {
            Self::Plant => "node",
            Self::Exosystem => "exo",
            Self::Edge => "edge",
            Self::Block => "block",
        }
    }
}

/// What a participant computes.
#[derive(Clone, Debug, PartialEq)]
pub enum ElementConfig {
    Plant(PlantElement),
    Exosystem(ExosystemElement),
    Edge(EdgeElement),
    Block(crate::blocks::BlockElement),
    /// A user's executable: its dynamics are known only to itself; the configuration
    /// carries the wiring of its place in the network (see [`CustomElement`]).
    Custom(CustomElement),
}

/// A custom agent (the topology's `command`, `args`, `params`, …, flattened into the same
/// JSON object) and the wiring of its place in the network, so that the agent can compute
/// exactly what a built-in participant at the same place would. Exactly one of `node` and
/// `edge` is set. `cosync::sdk` turns this into an [`Element`].
#[derive(Clone, Debug, PartialEq)]
pub struct CustomElement {
    pub agent: CustomAgent,
    /// A custom plant: the node's wiring, as a built-in [`PlantElement`] has it.
    pub node: Option<NodeWiring>,
    /// A custom edge element: its incidence entries.
    pub edge: Option<EdgeWiring>,
}

/// Field access reads through to the topology's declaration (`c.command`, `c.feedthrough`).
impl std::ops::Deref for CustomElement {
    type Target = CustomAgent;
    fn deref(&self) -> &CustomAgent {
        &self.agent
    }
}

/// The wiring of a custom plant at node i: the fields of [`PlantElement`] other than the
/// plant. Its input ports are laid out exactly as a built-in plant's: `[d_i]` if
/// `disturbed`, then `y_j` of every neighbour in ascending j (only when `control` is set),
/// then `v_g` of every incident edge element in ascending g.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeWiring {
    /// The node controller (`None`: no controller, `u_i = -Σ_g b_ig v_g`).
    pub control: Option<NodeControl>,
    pub disturbed: bool,
    /// `a_ij` of the neighbours whose outputs are inputs (ascending j).
    pub neighbor_weights: Vec<f64>,
    /// `b_ig` of the incident edge elements whose outputs are inputs (ascending g).
    pub edge_b: Vec<f64>,
    /// Initial state of the controller (layout of `control`), to append to the plant's.
    pub control_x0: Vec<f64>,
    /// Trailing input ports whose values are added to `u_i` (blocks driving the node).
    pub extra_inputs: usize,
}

/// The wiring of a custom edge element g between nodes i (tail) and j: its inputs are
/// `[y_i, y_j]` and `ϱ_g = b.0 · y_i + b.1 · y_j` (eq. (CouplingAtEdge)).
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeWiring {
    /// `(b_ig, b_jg)`.
    pub b: (f64, f64),
}

impl ElementConfig {
    /// The element of a built-in model; `None` for a custom agent.
    pub fn build(&self) -> Option<Box<dyn Element>> {
        match self {
            Self::Plant(p) => Some(Box::new(p.clone())),
            Self::Exosystem(e) => Some(Box::new(e.clone())),
            Self::Edge(e) => Some(Box::new(e.clone())),
            Self::Block(b) => Some(Box::new(b.clone())),
            Self::Custom(_) => None,
        }
    }
}

/// One participant of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticipantConfig {
    /// `node3`, `exo3`, `edge5`: kind prefix and the paper's 1-based number.
    pub name: String,
    pub kind: ParticipantKind,
    /// 1-based node or edge number.
    pub id: usize,
    pub element: ElementConfig,
    /// Initial state (empty for a custom agent whose topology entry gives no `x0`: the agent
    /// brings its own). For a custom plant with an `x0`, the topology's plant state followed
    /// by the controller's.
    pub x0: Vec<f64>,
    /// Input ports: the participant index whose output feeds each port, in port order.
    pub inputs: Vec<usize>,
}

/// The participants of a run and the graph quantities they were built from.
#[derive(Clone, Debug)]
pub struct Network {
    pub participants: Vec<ParticipantConfig>,
    pub lambda2: f64,
    /// `H = (B⁺ ⊗ I_q) R` (E q × m), when any exosystem exists.
    pub h: Option<nalgebra::DMatrix<f64>>,
}

/// The lock-step schedule of `participants` with each one's feedthrough per input
/// (`schedule::plan` over their names and input wiring).
pub fn schedule(
    participants: &[ParticipantConfig],
    feedthrough: &[Vec<bool>],
) -> Result<crate::schedule::Schedule, crate::schedule::AlgebraicLoop> {
    let names: Vec<String> = participants.iter().map(|p| p.name.clone()).collect();
    let sources: Vec<Vec<usize>> = participants.iter().map(|p| p.inputs.clone()).collect();
    crate::schedule::plan(&names, &sources, feedthrough)
}

impl Network {
    /// Builds every participant: plants `node1..nodeN` first, then `exo<i>` for each disturbed
    /// node, then `edge<g>` for each edge that carries an element.
    pub fn build(topology: &Topology) -> Self {
        let graph = &topology.graph;
        let n = graph.n;
        let exo_models: Vec<Option<&Exosystem>> = topology
            .nodes
            .iter()
            .map(|node| node.exosystem.as_ref().map(|e| &e.model))
            .collect();
        let r_blocks: Vec<Vec<f64>> = exo_models
            .iter()
            .map(|e| e.map_or_else(Vec::new, |e| e.r.clone()))
            .collect();
        // H is dense (E × m): computed only when an edge controller with an internal model
        // uses its rows (topology validation refuses that above DENSE_MAX_NODES nodes).
        let any_exo = exo_models.iter().any(Option::is_some);
        let h_needed = topology
            .edges
            .iter()
            .any(|e| matches!(e, EdgeSpec::Controller { mode, .. } if mode.has_internal_model()));
        let q = topology.q;
        let h = (any_exo && h_needed).then(|| graph.h_matrix_q(&r_blocks, q));
        let stacked = StackedExosystem {
            blocks: exo_models.iter().flatten().map(|e| (*e).clone()).collect(),
        };

        // Participant indices, fixed before wiring.
        let mut exo_index = vec![None; n];
        let mut next = n;
        for (i, e) in exo_models.iter().enumerate() {
            if e.is_some() {
                exo_index[i] = Some(next);
                next += 1;
            }
        }
        let mut edge_index = vec![None; graph.n_edges()];
        for (g, spec) in topology.edges.iter().enumerate() {
            if spec.is_element() {
                edge_index[g] = Some(next);
                next += 1;
            }
        }

        // Every node's neighbours and incident edges in O(N + E) (not O(E) per node).
        let mut neighbor_lists = graph.neighbor_lists();
        let mut incident_lists = graph.incident_edge_lists();
        let mut participants = Vec::with_capacity(next);
        for (i, node) in topology.nodes.iter().enumerate() {
            let control = node.controller.as_ref().map(|c| match &c.law {
                NodeLaw::Theorem1 { mode, gamma, gain } => NodeControl::Theorem1(NodeController {
                    mode: *mode,
                    gamma: *gamma,
                    gain: *gain,
                    internal_model: exo_models[i].cloned(),
                }),
                NodeLaw::EdgeWiseAdaptive {
                    gamma,
                    internal_model,
                } => NodeControl::EdgeWiseAdaptive {
                    gamma: *gamma,
                    internal_model: if *internal_model {
                        exo_models[i].cloned()
                    } else {
                        None
                    },
                },
            });
            let mut inputs = Vec::new();
            if let Some(e) = exo_index[i] {
                inputs.push(e);
            }
            let neighbors = if control.is_some() {
                std::mem::take(&mut neighbor_lists[i])
            } else {
                Vec::new()
            };
            inputs.extend(neighbors.iter().map(|(j, _)| *j));
            let incident: Vec<(usize, f64)> = std::mem::take(&mut incident_lists[i])
                .into_iter()
                .filter(|(g, _)| edge_index[*g].is_some())
                .collect();
            inputs.extend(incident.iter().map(|(g, _)| edge_index[*g].unwrap_or(0)));
            let control_x0 = node
                .controller
                .as_ref()
                .map_or_else(Vec::new, |c| c.state0.clone());
            let mut x0 = node.plant.x0.clone();
            x0.extend_from_slice(&control_x0);
            let disturbed = exo_index[i].is_some();
            let neighbor_weights: Vec<f64> = neighbors.iter().map(|(_, a)| *a).collect();
            let edge_b: Vec<f64> = incident.iter().map(|(_, b)| *b).collect();
            let element = match &node.plant.kind {
                PlantKind::BuiltIn(plant) => ElementConfig::Plant(PlantElement {
                    plant: plant.clone(),
                    control,
                    disturbed,
                    neighbor_weights,
                    edge_b,
                    extra_inputs: 0,
                }),
                PlantKind::Custom(agent) => {
                    // Without an x0 in the topology the agent brings its own plant state:
                    // the full initial state is then unknown here (the controller's part
                    // travels in the wiring).
                    if agent.x0.is_none() {
                        x0.clear();
                    }
                    ElementConfig::Custom(CustomElement {
                        agent: agent.clone(),
                        node: Some(NodeWiring {
                            control,
                            disturbed,
                            neighbor_weights,
                            edge_b,
                            control_x0,
                            extra_inputs: 0,
                        }),
                        edge: None,
                    })
                }
            };
            participants.push(ParticipantConfig {
                name: format!("node{}", i + 1),
                kind: ParticipantKind::Plant,
                id: i + 1,
                element,
                x0,
                inputs,
            });
        }
        for (i, node) in topology.nodes.iter().enumerate() {
            if let Some(exo) = &node.exosystem {
                participants.push(ParticipantConfig {
                    name: format!("exo{}", i + 1),
                    kind: ParticipantKind::Exosystem,
                    id: i + 1,
                    element: ElementConfig::Exosystem(ExosystemElement {
                        model: exo.model.clone(),
                    }),
                    x0: exo.w0.clone(),
                    inputs: Vec::new(),
                });
            }
        }
        for (g, spec) in topology.edges.iter().enumerate() {
            let edge = graph.edges[g];
            let b = graph.b(g);
            let (element, x0) = match spec {
                EdgeSpec::Plain => continue,
                EdgeSpec::Controller {
                    mode,
                    delta,
                    gain,
                    state0,
                } => {
                    // H_g: rows g q .. g q + q of H, row-major (q = 1: row g).
                    let h_row = match (&h, mode.has_internal_model()) {
                        (Some(h), true) => (0..q)
                            .flat_map(|c| h.row(g * q + c).iter().copied().collect::<Vec<_>>())
                            .collect(),
                        _ => Vec::new(),
                    };
                    let law = EdgeLaw::Controller(EdgeController {
                        mode: *mode,
                        delta: *delta,
                        gain: *gain,
                        h_row,
                        q,
                        // Used only with an internal model; a copy of every exosystem per
                        // edge otherwise would make memory O(E · m).
                        internal_model: if mode.has_internal_model() {
                            stacked.clone()
                        } else {
                            StackedExosystem { blocks: Vec::new() }
                        },
                    });
                    (ElementConfig::Edge(EdgeElement { law, b }), state0.clone())
                }
                EdgeSpec::Dynamic { model, state0 } => (
                    ElementConfig::Edge(EdgeElement {
                        law: EdgeLaw::Dynamic(model.clone()),
                        b,
                    }),
                    state0.clone(),
                ),
                EdgeSpec::Custom(agent) => (
                    ElementConfig::Custom(CustomElement {
                        agent: agent.clone(),
                        node: None,
                        edge: Some(EdgeWiring { b }),
                    }),
                    agent.x0.clone().unwrap_or_default(),
                ),
            };
            participants.push(ParticipantConfig {
                name: format!("edge{}", g + 1),
                kind: ParticipantKind::Edge,
                id: g + 1,
                element,
                x0,
                inputs: vec![edge.i, edge.j],
            });
        }
        wire_blocks(topology, &mut participants, &exo_index, &edge_index);
        Self {
            participants,
            lambda2: graph.lambda2(),
            h,
        }
    }
}

/// Appends the `[[block]]` participants after every network participant (so the network's
/// indices, and a network without blocks, are unchanged) and applies the connections: a
/// block's input ports, an edge signal replaced where its nodes read it, and the signals added
/// to a node's `u_i` as trailing ports of the node.
fn wire_blocks(
    topology: &Topology,
    participants: &mut Vec<ParticipantConfig>,
    exo_index: &[Option<usize>],
    edge_index: &[Option<usize>],
) {
    use crate::blocks::BlockElement;
    use crate::topology::{Sink, Source};
    if topology.blocks.is_empty() && topology.connections.is_empty() {
        return;
    }
    let base = participants.len();
    let q = topology.q;
    // The participant whose output a source is, and the value's place among its outputs.
    let place = |source: Source| -> (usize, usize, usize) {
        match source {
            Source::Block { block, output } => (
                base + block,
                output,
                topology.blocks[block].block.output_names().len(),
            ),
            Source::Node(i) => (i, 0, q),
            Source::Edge(g) => (edge_index[g].unwrap_or(usize::MAX), 0, q),
            Source::Exosystem(i) => (exo_index[i].unwrap_or(usize::MAX), 0, q),
        }
    };
    let stages = topology.simulation.method.stages();
    for (b, spec) in topology.blocks.iter().enumerate() {
        let mut inputs = Vec::new();
        let mut pick = Vec::new();
        let mut widths = Vec::new();
        let mut offset = 0;
        for input in 0..spec.block.input_names().len() {
            let to = Sink::Block { block: b, input };
            if let Some(c) = topology.connections.iter().find(|c| c.to == to) {
                let (source, output, width) = place(c.from);
                inputs.push(source);
                pick.push(offset + output);
                widths.push(width);
                offset += width;
            }
        }
        let element = match &spec.block {
            crate::blocks::Block::Fmu(decl) => ElementConfig::Custom(fmu_block(
                decl,
                spec,
                b,
                crate::topology::FmuBlockConfig {
                    path: decl.path.clone(),
                    inputs: decl.inputs.clone(),
                    outputs: decl.outputs.clone(),
                    parameters: decl.parameters.clone(),
                    input_index: pick,
                    port_widths: widths,
                    feedthrough: decl.feedthrough.clone(),
                },
            )),
            block => ElementConfig::Block(BlockElement::new(block.clone(), pick, stages)),
        };
        participants.push(ParticipantConfig {
            name: spec.name.clone(),
            kind: ParticipantKind::Block,
            id: b + 1,
            element,
            x0: spec.x0.clone(),
            inputs,
        });
    }
    // Replacements are found in the wiring as the network built it, so that one replacement's
    // source is never taken for another's target.
    let built: Vec<Vec<usize>> = participants[..base]
        .iter()
        .map(|p| p.inputs.clone())
        .collect();
    let mut replace = |participant: usize, target: usize, source: usize| {
        for (k, port) in built[participant].iter().enumerate() {
            if *port == target {
                participants[participant].inputs[k] = source;
            }
        }
    };
    // An edge's signal replaced: its nodes read the connection's source instead.
    for c in &topology.connections {
        if let Sink::Edge(g) = c.to {
            let (source, _, _) = place(c.from);
            let edge = edge_index[g].unwrap_or(usize::MAX);
            let e = topology.graph.edges[g];
            replace(e.i, edge, source);
            replace(e.j, edge, source);
        }
    }
    // A node's output replaced where an edge carries it: at the other end's neighbour port
    // (node indices appear in a node's inputs only there) and at the edge element's input.
    for c in &topology.connections {
        if let Sink::Carried { edge: g, node } = c.to {
            let (source, _, _) = place(c.from);
            let e = topology.graph.edges[g];
            let other = if e.i == node { e.j } else { e.i };
            replace(other, node, source);
            if let Some(element) = edge_index[g] {
                replace(element, node, source);
            }
        }
    }
    // Signals added to u_i: trailing ports, in connection order.
    for c in &topology.connections {
        if let Sink::Node(i) = c.to {
            let (source, _, _) = place(c.from);
            let node = &mut participants[i];
            node.inputs.push(source);
            match &mut node.element {
                ElementConfig::Plant(p) => p.extra_inputs += 1,
                ElementConfig::Custom(CustomElement {
                    node: Some(wiring), ..
                }) => wiring.extra_inputs += 1,
                _ => {}
            }
        }
    }
}

/// An FMU block as the custom participant `fmu-agent` runs: no node or edge wiring (its
/// input wiring is in its params), its feedthrough declared in its hello from the FMU's
/// output dependencies, its states the FMU's unless the topology gives an `x0`.
fn fmu_block(
    decl: &crate::topology::FmuBlockDecl,
    spec: &crate::topology::BlockSpec,
    b: usize,
    config: crate::topology::FmuBlockConfig,
) -> CustomElement {
    CustomElement {
        agent: CustomAgent {
            command: crate::topology::FMU_AGENT.to_string(),
            args: Vec::new(),
            working_dir: None,
            params: config.to_json(),
            feedthrough: false,
            x0: (!spec.x0.is_empty()).then(|| spec.x0.clone()),
            sigma: None,
            location: decl.path_at.clone(),
            field: format!("block[{}].path", b + 1),
            outputs: decl.outputs.len(),
        },
        node: None,
        edge: None,
    }
}
