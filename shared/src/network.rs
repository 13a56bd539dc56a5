//! From a validated topology to the participants of a run: who exists, what each one
//! computes, and whose outputs each one reads. The same list drives the in-process reference
//! and the multi-process run.

use crate::element::{EdgeElement, EdgeLaw, Element, ExosystemElement, NodeControl, PlantElement};
use crate::models::{EdgeController, Exosystem, NodeController, StackedExosystem};
use crate::topology::{CustomAgent, EdgeSpec, NodeLaw, PlantKind, Topology};
use serde::{Deserialize, Serialize};

/// The three kinds of participant process.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ParticipantKind {
    /// A node plant with its node controller.
    Plant,
    Exosystem,
    /// An edge controller or dynamic edge.
    Edge,
}

impl ParticipantKind {
    pub fn prefix(self) -> &'static str {
        match self {
            Self::Plant => "node",
            Self::Exosystem => "exo",
            Self::Edge => "edge",
        }
    }
}

/// What a participant computes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "element", rename_all = "kebab-case")]
pub enum ElementConfig {
    Plant(PlantElement),
    Exosystem(ExosystemElement),
    Edge(EdgeElement),
    /// A user's executable: its dynamics are known only to itself.
    Custom(CustomAgent),
}

impl ElementConfig {
    /// The element of a built-in model; `None` for a custom agent.
    pub fn build(&self) -> Option<Box<dyn Element>> {
        match self {
            Self::Plant(p) => Some(Box::new(p.clone())),
            Self::Exosystem(e) => Some(Box::new(e.clone())),
            Self::Edge(e) => Some(Box::new(e.clone())),
            Self::Custom(_) => None,
        }
    }
}

/// One participant of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParticipantConfig {
    /// `node3`, `exo3`, `edge5`: kind prefix and the paper's 1-based number.
    pub name: String,
    pub kind: ParticipantKind,
    /// 1-based node or edge number.
    pub id: usize,
    pub element: ElementConfig,
    /// Initial state (empty for a custom agent that brings its own).
    pub x0: Vec<f64>,
    /// Input ports: the participant index whose output feeds each port, in port order.
    pub inputs: Vec<usize>,
}

/// The participants of a run and the graph quantities they were built from.
#[derive(Clone, Debug)]
pub struct Network {
    pub participants: Vec<ParticipantConfig>,
    pub lambda2: f64,
    /// `H = (B⁺ ⊗ I_q) R` (E × m), when any exosystem exists.
    pub h: Option<nalgebra::DMatrix<f64>>,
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
        let any_exo = exo_models.iter().any(Option::is_some);
        let h = any_exo.then(|| graph.h_matrix(&r_blocks));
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
                graph.neighbors(i)
            } else {
                Vec::new()
            };
            inputs.extend(neighbors.iter().map(|(j, _)| *j));
            let incident: Vec<(usize, f64)> = graph
                .incident_edges(i)
                .into_iter()
                .filter(|(g, _)| edge_index[*g].is_some())
                .collect();
            inputs.extend(incident.iter().map(|(g, _)| edge_index[*g].unwrap_or(0)));
            let mut x0 = node.plant.x0.clone();
            if let Some(c) = &node.controller {
                x0.extend_from_slice(&c.state0);
            }
            let element = match &node.plant.kind {
                PlantKind::BuiltIn(plant) => ElementConfig::Plant(PlantElement {
                    plant: plant.clone(),
                    control,
                    disturbed: exo_index[i].is_some(),
                    neighbor_weights: neighbors.iter().map(|(_, a)| *a).collect(),
                    edge_b: incident.iter().map(|(_, b)| *b).collect(),
                }),
                PlantKind::Custom(agent) => ElementConfig::Custom(agent.clone()),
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
                    let h_row = match (&h, mode.has_internal_model()) {
                        (Some(h), true) => h.row(g).iter().copied().collect(),
                        _ => Vec::new(),
                    };
                    let law = EdgeLaw::Controller(EdgeController {
                        mode: *mode,
                        delta: *delta,
                        gain: *gain,
                        h_row,
                        internal_model: stacked.clone(),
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
                    ElementConfig::Custom(agent.clone()),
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
        Self {
            participants,
            lambda2: graph.lambda2(),
            h,
        }
    }
}
