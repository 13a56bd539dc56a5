//! The facts about a topology that the results depend on (docs/model.md#which-result-covers-a-network): the graph and λ2, σ and
//! the Lur'e conditions of every distinct plant, the exosystems, the controllers, Prop. 2's
//! complete graph and `H = (B⁺ ⊗ I)R` (Lemma 3). Typed; `coordinator check` words them.

use super::hypothesis::{LureCheck, lure_check};
use crate::graph::{DENSE_MAX_NODES, Graph};
use crate::models::{ControllerMode, DynamicEdge, Exosystem, Plant};
use crate::topology::{EdgeSpec, NodeLaw, PlantKind, Topology};
use nalgebra::DMatrix;

/// What the theory reads off a topology before it classifies the controllers.
#[derive(Clone, Debug, PartialEq)]
pub struct Facts {
    pub nodes: usize,
    pub edges: usize,
    /// Connected components of the graph (1: connected).
    pub components: usize,
    pub lambda2: f64,
    /// σ of the network: the largest σ of the plants (a custom plant's stated `sigma`);
    /// `None` when a custom plant has none.
    pub sigma: Option<f64>,
    /// The distinct plants, in the order of their first node.
    pub plants: Vec<PlantGroup>,
    /// The disturbed nodes (with an exosystem), ascending.
    pub disturbed: Vec<usize>,
    /// The distinct exosystems, in the order of their first node.
    pub exosystems: Vec<ExosystemGroup>,
    /// Each node's controller.
    pub node_controllers: Vec<NodeCtl>,
    /// Each edge's kind.
    pub edge_kinds: Vec<EdgeKind>,
    /// Prop. 2 / Cor. 2's complete graph with `a_ij = a` (`Some(a)`), reported when dynamic
    /// edges meet disturbances or node internal models.
    pub complete_graph: Option<Option<f64>>,
    /// `H = (B⁺ ⊗ I)R`, when any node is disturbed.
    pub h: Option<HMatrix>,
}

/// Nodes that carry the same plant model.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantGroup {
    pub nodes: Vec<usize>,
    pub model: PlantModel,
}

#[derive(Clone, Debug, PartialEq)]
pub enum PlantModel {
    /// A custom agent, with the topology's `sigma`.
    Custom { command: String, sigma: Option<f64> },
    /// A built-in plant whose σ the theory cannot derive (an equation plant), with the
    /// topology's `sigma` and how `check` names the plant.
    Stated { plant: Plant, sigma: Option<f64> },
    BuiltIn {
        plant: Plant,
        sigma: f64,
        /// The Lur'e conditions with the plant's P (`None`: no P known).
        lure: Option<LureCheck>,
        /// φ → ±∞ and eventually increasing (the paper's ISS argument for bounded
        /// solutions applies).
        eventually_increasing: bool,
    },
}

/// Nodes that carry the same exosystem.
#[derive(Clone, Debug, PartialEq)]
pub struct ExosystemGroup {
    pub nodes: Vec<usize>,
    pub exosystem: Exosystem,
    /// `S + Sᵀ ≤ 0`.
    pub dissipative: bool,
    /// Largest eigenvalue of `(S + Sᵀ)/2`.
    pub max_eig: f64,
}

/// A node's controller, as far as the theory cares.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NodeCtl {
    None,
    /// eq. (ContrAtNode) in one of its modes.
    Theorem1 {
        mode: ControllerMode,
        gamma: f64,
        gain: f64,
    },
    /// Remark 1's edge-wise adaptive law.
    EdgeWise {
        gamma: f64,
        internal_model: bool,
    },
}

/// An edge, as far as the theory cares.
#[derive(Clone, Debug, PartialEq)]
pub enum EdgeKind {
    Plain,
    /// eq. (ContrAtEdge) in one of its modes.
    Controller {
        mode: ControllerMode,
        delta: f64,
        gain: f64,
    },
    Dynamic(DynamicEdge),
    Custom {
        command: String,
    },
}

/// `H = (B⁺ ⊗ I)R`, rows `H_g` of eq. (ContrAtEdge).
#[derive(Clone, Debug, PartialEq)]
pub enum HMatrix {
    /// Not computed: H is dense and needs the dense N×N L⁺ (topology validation refuses the
    /// edge controllers that would use it on a graph this large).
    TooLarge {
        max_nodes: usize,
    },
    Computed(DMatrix<f64>),
}

impl NodeCtl {
    pub(super) fn of(law: Option<&NodeLaw>) -> Self {
        match law {
            None => Self::None,
            Some(NodeLaw::Theorem1 { mode, gamma, gain }) => Self::Theorem1 {
                mode: *mode,
                gamma: *gamma,
                gain: *gain,
            },
            Some(NodeLaw::EdgeWiseAdaptive {
                gamma,
                internal_model,
            }) => Self::EdgeWise {
                gamma: *gamma,
                internal_model: *internal_model,
            },
        }
    }
}

impl EdgeKind {
    pub(super) fn of(e: &EdgeSpec) -> Self {
        match e {
            EdgeSpec::Plain => Self::Plain,
            EdgeSpec::Controller {
                mode, delta, gain, ..
            } => Self::Controller {
                mode: *mode,
                delta: *delta,
                gain: *gain,
            },
            EdgeSpec::Dynamic { model, .. } => Self::Dynamic(model.clone()),
            EdgeSpec::Custom(c) => Self::Custom {
                command: c.command.clone(),
            },
        }
    }
}

/// σ of every plant (built in, or a custom plant's stated `sigma`); the largest if they
/// differ, `None` when one is unknown.
pub(super) fn network_sigma(t: &Topology) -> Option<f64> {
    t.nodes
        .iter()
        .map(|n| n.plant.kind.sigma())
        .collect::<Option<Vec<f64>>>()
        .map(|s| s.into_iter().fold(f64::MIN, f64::max))
}

pub(super) fn facts(t: &Topology) -> Facts {
    let g = &t.graph;
    let node_controllers: Vec<NodeCtl> = t
        .nodes
        .iter()
        .map(|n| NodeCtl::of(n.controller.as_ref().map(|c| &c.law)))
        .collect();
    let disturbed: Vec<usize> = (0..g.n)
        .filter(|&i| t.nodes[i].exosystem.is_some())
        .collect();
    let dynamic = t
        .edges
        .iter()
        .any(|e| matches!(e, EdgeSpec::Dynamic { .. }));
    let node_im = node_controllers
        .iter()
        .any(|c| matches!(c, NodeCtl::Theorem1 { mode, .. } if mode.has_internal_model()));
    Facts {
        nodes: g.n,
        edges: g.n_edges(),
        components: g.connected_components().len(),
        lambda2: g.lambda2(),
        sigma: network_sigma(t),
        plants: plants(t),
        exosystems: exosystems(t, &disturbed),
        complete_graph: (dynamic && (node_im || !disturbed.is_empty()))
            .then(|| g.complete_uniform_weight()),
        h: (!disturbed.is_empty()).then(|| h_matrix(t, g)),
        disturbed,
        node_controllers,
        edge_kinds: t.edges.iter().map(EdgeKind::of).collect(),
    }
}

/// Groups nodes with identical plants (custom agents: same command, arguments, params and
/// σ; their initial states may differ, as built-in plants' do).
fn plants(t: &Topology) -> Vec<PlantGroup> {
    let mut groups: Vec<(&PlantKind, Vec<usize>)> = Vec::new();
    for (i, node) in t.nodes.iter().enumerate() {
        match groups
            .iter_mut()
            .find(|(k, _)| k.same_model(&node.plant.kind))
        {
            Some((_, ids)) => ids.push(i),
            None => groups.push((&node.plant.kind, vec![i])),
        }
    }
    groups
        .into_iter()
        .map(|(kind, nodes)| PlantGroup {
            nodes,
            model: match kind {
                PlantKind::Custom(c) => PlantModel::Custom {
                    command: c.command.clone(),
                    sigma: c.sigma,
                },
                PlantKind::BuiltIn(p) if !p.has_lure_form() => PlantModel::Stated {
                    plant: p.clone(),
                    sigma: p.known_sigma(),
                },
                PlantKind::BuiltIn(p) => PlantModel::BuiltIn {
                    plant: p.clone(),
                    sigma: p.sigma(),
                    lure: lure_check(p),
                    eventually_increasing: p.lure_form().3.is_eventually_increasing(),
                },
            },
        })
        .collect()
}

/// Nodes with identical exosystems share one group (a line per node would print 100,000
/// lines for a large network).
fn exosystems(t: &Topology, disturbed: &[usize]) -> Vec<ExosystemGroup> {
    let mut groups: Vec<(&Exosystem, Vec<usize>)> = Vec::new();
    for &i in disturbed {
        let Some(exo) = t.nodes[i].exosystem.as_ref().map(|e| &e.model) else {
            continue;
        };
        match groups.iter_mut().find(|(e, _)| *e == exo) {
            Some((_, ids)) => ids.push(i),
            None => groups.push((exo, vec![i])),
        }
    }
    groups
        .into_iter()
        .map(|(exo, nodes)| ExosystemGroup {
            nodes,
            exosystem: exo.clone(),
            dissipative: exo.is_dissipative(),
            max_eig: exo.dissipation_margin(),
        })
        .collect()
}

fn h_matrix(t: &Topology, g: &Graph) -> HMatrix {
    if g.n > DENSE_MAX_NODES {
        return HMatrix::TooLarge {
            max_nodes: DENSE_MAX_NODES,
        };
    }
    let r_blocks: Vec<Vec<f64>> = t
        .nodes
        .iter()
        .map(|n| {
            n.exosystem
                .as_ref()
                .map_or_else(Vec::new, |e| e.model.r.clone())
        })
        .collect();
    // E q × m with q outputs: block row g is H_g.
    HMatrix::Computed(g.h_matrix_q(&r_blocks, t.q))
}
