//! Which result of the paper covers the controllers of a topology ([`classify`], structural:
//! no numbers) and whether its hypotheses hold ([`Verdict`]).
//!
//! Theorem 1 (eq. (ContrAtNode)) and its reduced forms at the nodes, Theorem 2
//! (eq. (ContrAtEdge)) at the edges, Props. 1/2 and Cors. 1/2 for dynamic edges, Remark 1's
//! edge-wise adaptive baseline; or why none applies.

use super::facts::{EdgeKind, Facts, NodeCtl};
use super::hypothesis::{Hypothesis, Members, NodeLawProblem, Status, StrongCoupling};
use crate::models::ControllerMode;
use crate::topology::{EdgeSpec, Topology};

/// The result that covers a configuration, or why none does.
#[derive(Clone, Debug, PartialEq)]
pub enum Coverage {
    Covered(Covering),
    NotCovered(NotCovered),
}

/// A result of the paper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Covering {
    /// Theorem 1 (eq. (ContrAtNode)) and its reduced forms. `every_node`: no node lacks the
    /// controller.
    Theorem1 { form: Form, every_node: bool },
    /// Theorem 2 (eq. (ContrAtEdge)) and its reduced forms. `every_edge`: no plain edge.
    Theorem2 { form: Form, every_edge: bool },
    /// Dynamic edges, no disturbances (needs `λ2 > σ`).
    Prop1,
    /// Adaptive dynamic edges, no disturbances.
    Cor1,
    /// Dynamic edges + node internal models, complete graph (needs `λ2 > σ`).
    Prop2,
    /// Adaptive dynamic edges + node internal models, complete graph.
    Cor2,
    /// Remark 1's edge-wise adaptive baseline of [Bai13, Shafi14].
    Remark1,
}

/// Which form of one controller family (Theorem 1 at the nodes, Theorem 2 at the edges) the
/// members use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Form {
    /// Every member `adaptive` (no internal model; no disturbances).
    Adaptive,
    /// Every member `full`.
    Full,
    /// `full` and `adaptive` members (the full form of the result).
    FullAndAdaptive,
    /// Every member `internal-model` with a static gain.
    InternalModel(Gain),
    /// Every member `static`.
    Static(Gain),
    /// Adaptive and static-gain members.
    Mixed,
}

/// The static gain of a reduced form, as its formula writes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gain {
    /// 1 (or no static member).
    Unit,
    /// The same gain ≠ 1 on every static member.
    Uniform(f64),
    /// Different gains.
    Varying,
}

/// Why no result of the paper covers a configuration.
#[derive(Clone, Debug, PartialEq)]
pub enum NotCovered {
    /// No node controller, edge controller or dynamic edge: the nodes do not interact.
    NoCoupling,
    /// Custom edge agents (0-based edges): the theory does not know their dynamics.
    CustomEdges {
        edges: Vec<usize>,
    },
    /// Equation edges (0-based): their passivity is not derived from arbitrary equations.
    EquationEdges {
        edges: Vec<usize>,
    },
    EdgeControllersAndDynamicEdges,
    NodeAndEdgeControllers,
    /// Remark 1's law at some nodes, eq. (ContrAtNode) at others.
    MixedNodeLaws,
}

/// The Lyapunov function a result's proof gives (docs/model.md#lyapunov-functions), when a run can evaluate it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LyapunovFunction {
    /// Theorem 1's `V` (every node in mode `full`).
    Theorem1,
    /// Theorem 2's `W` (every edge in mode `full`).
    Theorem2,
}

impl Coverage {
    /// The Lyapunov function of the covering result's proof: Theorem 1's V when every node
    /// runs eq. (ContrAtNode) in mode `full` (plain edges), Theorem 2's W when every edge
    /// runs eq. (ContrAtEdge) in mode `full` (no node controller).
    pub fn lyapunov(&self) -> Option<LyapunovFunction> {
        match self {
            Self::Covered(Covering::Theorem1 {
                form: Form::Full,
                every_node: true,
            }) => Some(LyapunovFunction::Theorem1),
            Self::Covered(Covering::Theorem2 {
                form: Form::Full,
                every_edge: true,
            }) => Some(LyapunovFunction::Theorem2),
            _ => None,
        }
    }
}

/// The covering result and its hypotheses, in the order they are reported: those every
/// result shares (graph, plants, exosystems), then the result's own.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    pub coverage: Coverage,
    /// Every hypothesis checked, holding or not (empty when no result covers).
    pub hypotheses: Vec<Hypothesis>,
}

impl Verdict {
    /// A result of the paper covers the configuration.
    pub fn covered(&self) -> bool {
        matches!(self.coverage, Coverage::Covered(_))
    }

    /// A result covers the configuration and all its hypotheses hold (bounded solutions
    /// are assumed, as the paper does).
    pub fn holds(&self) -> bool {
        self.covered() && self.hypotheses.iter().all(Hypothesis::holds)
    }

    /// The hypotheses that fail or cannot be verified (none when no result covers the
    /// configuration: the reason is the [`NotCovered`] value).
    pub fn failing(&self) -> impl Iterator<Item = &Hypothesis> {
        self.hypotheses
            .iter()
            .filter(|h| h.status() != Status::Holds)
    }

    /// How the result uses the strong coupling condition (its hypothesis, if any).
    pub fn strong_coupling(&self) -> Option<&StrongCoupling> {
        self.hypotheses.iter().find_map(|h| match h {
            Hypothesis::StrongCoupling(s) => Some(s),
            _ => None,
        })
    }
}

fn ids_where<T>(items: &[T], f: impl Fn(&T) -> bool) -> Vec<usize> {
    items
        .iter()
        .enumerate()
        .filter(|(_, e)| f(e))
        .map(|(g, _)| g)
        .collect()
}

/// `(id, mode, gain)` of a family's members → their form.
fn form(modes: &[(usize, ControllerMode, f64)]) -> Form {
    let all = |f: fn(ControllerMode) -> bool| modes.iter().all(|&(_, m, _)| f(m));
    let fixed = fixed_gains(modes);
    let gain = match fixed.first() {
        None => Gain::Unit,
        Some(&(_, first)) if fixed.iter().all(|&(_, g)| g == first) => {
            if first == 1.0 {
                Gain::Unit
            } else {
                Gain::Uniform(first)
            }
        }
        Some(_) => Gain::Varying,
    };
    if all(|m| m == ControllerMode::Adaptive) {
        Form::Adaptive
    } else if all(|m| m == ControllerMode::Full) {
        Form::Full
    } else if all(ControllerMode::is_adaptive) {
        Form::FullAndAdaptive
    } else if all(|m| m == ControllerMode::InternalModel) {
        Form::InternalModel(gain)
    } else if all(|m| m == ControllerMode::Static) {
        Form::Static(gain)
    } else {
        Form::Mixed
    }
}

/// `(id, gain)` of the members with a fixed (non-adaptive) gain.
fn fixed_gains(modes: &[(usize, ControllerMode, f64)]) -> Vec<(usize, f64)> {
    modes
        .iter()
        .filter(|(_, m, _)| !m.is_adaptive())
        .map(|&(id, _, g)| (id, g))
        .collect()
}

fn node_modes(ctl: &[NodeCtl]) -> Vec<(usize, ControllerMode, f64)> {
    ctl.iter()
        .enumerate()
        .filter_map(|(i, c)| match c {
            NodeCtl::Theorem1 { mode, gain, .. } => Some((i, *mode, *gain)),
            _ => None,
        })
        .collect()
}

fn edge_modes(edges: &[EdgeKind]) -> Vec<(usize, ControllerMode, f64)> {
    edges
        .iter()
        .enumerate()
        .filter_map(|(g, s)| match s {
            EdgeKind::Controller { mode, gain, .. } => Some((g, *mode, *gain)),
            _ => None,
        })
        .collect()
}

/// Which result covers the topology's controllers (structural: no numbers are computed).
pub fn classify(t: &Topology) -> Coverage {
    let ctl: Vec<NodeCtl> = t
        .nodes
        .iter()
        .map(|n| NodeCtl::of(n.controller.as_ref().map(|c| &c.law)))
        .collect();
    let edges: Vec<EdgeKind> = t.edges.iter().map(EdgeKind::of).collect();
    let disturbed = t.nodes.iter().any(|n| n.exosystem.is_some());
    classify_parts(&ctl, &edges, disturbed)
}

fn classify_parts(ctl: &[NodeCtl], edges: &[EdgeKind], disturbed: bool) -> Coverage {
    use Coverage::{Covered, NotCovered as No};
    let custom = ids_where(edges, |s| matches!(s, EdgeKind::Custom { .. }));
    let ctrl = ids_where(edges, |s| matches!(s, EdgeKind::Controller { .. }));
    let dynamic: Vec<_> = edges
        .iter()
        .filter_map(|s| match s {
            EdgeKind::Dynamic(model) => Some(model),
            _ => None,
        })
        .collect();
    let any_node_ctl = ctl.iter().any(|c| *c != NodeCtl::None);
    if !custom.is_empty() {
        return No(NotCovered::CustomEdges { edges: custom });
    }
    let equations = ids_where(
        edges,
        |s| matches!(s, EdgeKind::Dynamic(m) if !m.dynamics.passive()),
    );
    if !equations.is_empty() {
        return No(NotCovered::EquationEdges { edges: equations });
    }
    if !ctrl.is_empty() && !dynamic.is_empty() {
        return No(NotCovered::EdgeControllersAndDynamicEdges);
    }
    if !ctrl.is_empty() {
        if any_node_ctl {
            return No(NotCovered::NodeAndEdgeControllers);
        }
        return Covered(Covering::Theorem2 {
            form: form(&edge_modes(edges)),
            every_edge: ctrl.len() == edges.len(),
        });
    }
    if !dynamic.is_empty() {
        let all_adaptive = dynamic.iter().all(|m| m.adaptive_delta.is_some());
        let with_im = disturbed || any_node_ctl;
        return Covered(match (with_im, all_adaptive) {
            (false, false) => Covering::Prop1,
            (false, true) => Covering::Cor1,
            (true, false) => Covering::Prop2,
            (true, true) => Covering::Cor2,
        });
    }
    if any_node_ctl {
        let edgewise = ctl.iter().any(|c| matches!(c, NodeCtl::EdgeWise { .. }));
        let theorem1 = ctl.iter().any(|c| matches!(c, NodeCtl::Theorem1 { .. }));
        return match (edgewise, theorem1) {
            (true, true) => No(NotCovered::MixedNodeLaws),
            (true, false) => Covered(Covering::Remark1),
            _ => Covered(Covering::Theorem1 {
                form: form(&node_modes(ctl)),
                every_node: ctl.iter().all(|c| *c != NodeCtl::None),
            }),
        };
    }
    No(NotCovered::NoCoupling)
}

/// The hypotheses every result shares: a connected graph, identical iOFP plants, and
/// (with disturbances) dissipative exosystems.
fn shared_hypotheses(f: &Facts) -> Vec<Hypothesis> {
    use super::facts::PlantModel;
    let mut out = vec![
        Hypothesis::Connected {
            components: f.components,
        },
        Hypothesis::IdenticalPlants {
            models: f.plants.len(),
            built_in: f
                .plants
                .iter()
                .filter(|g| matches!(g.model, PlantModel::BuiltIn { .. }))
                .count(),
        },
    ];
    for group in &f.plants {
        let nodes = group.nodes.clone();
        match &group.model {
            PlantModel::Custom { sigma, .. } | PlantModel::Stated { sigma, .. } => {
                out.push(Hypothesis::StatedSigma {
                    nodes,
                    sigma: *sigma,
                })
            }
            PlantModel::BuiltIn { sigma, lure, .. } => {
                out.push(Hypothesis::FiniteSigma {
                    nodes: nodes.clone(),
                    sigma: *sigma,
                });
                out.push(Hypothesis::LureConditions {
                    nodes,
                    sigma: *sigma,
                    check: *lure,
                });
            }
        }
    }
    for e in &f.exosystems {
        out.push(Hypothesis::ExosystemDissipative {
            nodes: e.nodes.clone(),
            dissipative: e.dissipative,
            max_eig: e.max_eig,
        });
    }
    out
}

/// The covering result ([`classify`]) with every hypothesis it needs, decided on `facts`.
pub fn verdict(t: &Topology, facts: &Facts) -> Verdict {
    let coverage = classify_parts(
        &facts.node_controllers,
        &facts.edge_kinds,
        !facts.disturbed.is_empty(),
    );
    let Coverage::Covered(covering) = coverage else {
        return Verdict {
            coverage,
            hypotheses: Vec::new(),
        };
    };
    let mut hypotheses = shared_hypotheses(facts);
    let cx = Cx { t, f: facts };
    match covering {
        Covering::Theorem1 { .. } => cx.theorem1(&mut hypotheses),
        Covering::Theorem2 { .. } => cx.theorem2(&mut hypotheses),
        Covering::Prop1 | Covering::Cor1 | Covering::Prop2 | Covering::Cor2 => {
            cx.dynamic_edges(covering, &mut hypotheses)
        }
        Covering::Remark1 => cx.remark1(&mut hypotheses),
    }
    Verdict {
        coverage,
        hypotheses,
    }
}

struct Cx<'a> {
    t: &'a Topology,
    f: &'a Facts,
}

impl Cx<'_> {
    /// The static-gain part of Theorem 1/2's reduced forms: `K ≥ g_min I` in the proof, so
    /// `g_min·λ2 > σ` suffices.
    fn fixed_gains(
        &self,
        modes: &[(usize, ControllerMode, f64)],
        members: fn(Vec<usize>) -> Members,
        out: &mut Vec<Hypothesis>,
    ) {
        let fixed = fixed_gains(modes);
        if fixed.is_empty() {
            return;
        }
        let gmin = fixed.iter().map(|&(_, g)| g).fold(f64::INFINITY, f64::min);
        out.push(Hypothesis::StrongCoupling(StrongCoupling {
            gain: gmin,
            lambda2: self.f.lambda2,
            sigma: self.f.sigma,
            members: Some(members(fixed.iter().map(|&(k, _)| k).collect())),
            partial: fixed.len() != modes.len(),
        }));
    }

    /// Theorem 1 (eq. (ContrAtNode)) and its reduced forms: adaptive gain only when d ≡ 0,
    /// a static gain when `gain·λ2 > σ` (proof of Theorem 1 with `K ≥ min gain · I`).
    fn theorem1(&self, out: &mut Vec<Hypothesis>) {
        let ctl = &self.f.node_controllers;
        out.push(Hypothesis::NodeControllers {
            missing: ids_where(ctl, |c| *c == NodeCtl::None),
        });
        let modes = node_modes(ctl);
        // Per-node lookups through `ctl` (O(N)), not a search of `modes` per node.
        let lacks_im = |i: usize| matches!(ctl[i], NodeCtl::Theorem1 { mode, .. } if !mode.has_internal_model());
        let missing: Vec<usize> = self
            .f
            .disturbed
            .iter()
            .copied()
            .filter(|&i| lacks_im(i))
            .collect();
        let mut missing_modes: Vec<ControllerMode> = Vec::new();
        for &i in &missing {
            if let NodeCtl::Theorem1 { mode, .. } = ctl[i]
                && !missing_modes.contains(&mode)
            {
                missing_modes.push(mode);
            }
        }
        out.push(Hypothesis::NodeInternalModels {
            missing,
            modes: missing_modes,
        });
        self.fixed_gains(&modes, Members::Nodes, out);
    }

    /// Theorem 2 (eq. (ContrAtEdge)) and its reduced forms, analogously to [`Self::theorem1`].
    fn theorem2(&self, out: &mut Vec<Hypothesis>) {
        let edges = &self.f.edge_kinds;
        out.push(Hypothesis::EdgeControllers {
            missing: ids_where(edges, |s| matches!(s, EdgeKind::Plain)),
        });
        let modes = edge_modes(edges);
        if !self.f.disturbed.is_empty() {
            out.push(Hypothesis::EdgeInternalModels {
                disturbed: self.f.disturbed.clone(),
                missing: modes
                    .iter()
                    .filter(|(_, m, _)| !m.has_internal_model())
                    .map(|&(g, _, _)| g)
                    .collect(),
            });
        }
        self.fixed_gains(&modes, Members::Edges, out);
    }

    /// Props. 1 and 2, Cors. 1 and 2: dynamic edges, with node internal models when disturbed.
    fn dynamic_edges(&self, covering: Covering, out: &mut Vec<Hypothesis>) {
        out.push(Hypothesis::DynamicEdges {
            plain: ids_where(&self.f.edge_kinds, |s| matches!(s, EdgeKind::Plain)),
        });
        let all_adaptive = matches!(covering, Covering::Cor1 | Covering::Cor2);
        if !all_adaptive {
            // An adaptive edge keeps v_g ϱ_g ≥ v_1g ϱ_g while κ_g ≥ 0 (κ̇_g ≥ 0), so it stays
            // input strictly passive and Prop. 1's inequality still holds.
            let negative = ids_where(&self.t.edges, |s| {
                matches!(s, EdgeSpec::Dynamic { model, state0 }
                    if model.adaptive_delta.is_some() && state0.get(model.q.max(1)).is_some_and(|k| *k < 0.0))
            });
            out.push(Hypothesis::PassiveAdaptiveEdges { negative });
        }
        if matches!(covering, Covering::Prop2 | Covering::Cor2) {
            out.push(Hypothesis::DisturbancesForNodeModels {
                disturbed: !self.f.disturbed.is_empty(),
            });
            // Problems grouped by kind, each listing its nodes.
            let mut problems: Vec<(NodeLawProblem, Vec<usize>)> = Vec::new();
            let mut is_disturbed = vec![false; self.f.nodes];
            for &i in &self.f.disturbed {
                is_disturbed[i] = true;
            }
            for (i, c) in self.f.node_controllers.iter().enumerate() {
                let problem = match *c {
                    NodeCtl::Theorem1 {
                        mode: ControllerMode::InternalModel,
                        gain,
                        ..
                    } if gain != 0.0 => NodeLawProblem::StaticTerm { gain },
                    NodeCtl::Theorem1 {
                        mode: ControllerMode::InternalModel,
                        ..
                    } => continue,
                    NodeCtl::None if is_disturbed[i] => NodeLawProblem::MissingInternalModel,
                    NodeCtl::None => continue,
                    NodeCtl::Theorem1 { mode, .. } => NodeLawProblem::OtherMode { mode },
                    NodeCtl::EdgeWise { .. } => NodeLawProblem::EdgeWise,
                };
                match problems.iter_mut().find(|(p, _)| *p == problem) {
                    Some((_, ids)) => ids.push(i),
                    None => problems.push((problem, vec![i])),
                }
            }
            for (problem, nodes) in problems {
                out.push(Hypothesis::Prop2NodeLaw { nodes, problem });
            }
            out.push(Hypothesis::CompleteGraph {
                weight: self.t.graph.complete_uniform_weight(),
            });
        }
        if !all_adaptive {
            out.push(Hypothesis::StrongCoupling(StrongCoupling {
                gain: 1.0,
                lambda2: self.f.lambda2,
                sigma: self.f.sigma,
                members: None,
                partial: false,
            }));
        }
    }

    /// Remark 1: `ρ_i = Σ_j k_ij a_ij (y_j - y_i)`, `k̇_ij = γ_ij (y_i - y_j)²` with
    /// `k_ij(0) = k_ji(0)`, `γ_ij = γ_ji` (eq. (ContrAtNode_SymmetryCondition)); the
    /// literature's result ([Shafi14]) covers it without disturbances only.
    fn remark1(&self, out: &mut Vec<Hypothesis>) {
        let ctl = &self.f.node_controllers;
        out.push(Hypothesis::NodeControllers {
            missing: ids_where(ctl, |c| *c == NodeCtl::None),
        });
        let graph = &self.t.graph;
        let nbrs = graph.neighbor_lists();
        let asymmetric: Vec<usize> = graph
            .edges
            .iter()
            .enumerate()
            .filter(|(_, e)| {
                match (
                    self.edgewise_k(&nbrs, e.i, e.j),
                    self.edgewise_k(&nbrs, e.j, e.i),
                ) {
                    (Some((gi, ki)), Some((gj, kj))) => gi != gj || ki != kj,
                    _ => false,
                }
            })
            .map(|(g, _)| g)
            .collect();
        out.push(Hypothesis::Symmetry { asymmetric });
        let disturbed = &self.f.disturbed;
        if !disturbed.is_empty() {
            out.push(Hypothesis::EdgeWiseInternalModels {
                missing: disturbed
                    .iter()
                    .copied()
                    .filter(|&i| {
                        matches!(
                            ctl[i],
                            NodeCtl::EdgeWise {
                                internal_model: false,
                                ..
                            }
                        )
                    })
                    .collect(),
            });
        }
        out.push(Hypothesis::NoDisturbances {
            disturbed: disturbed.clone(),
        });
    }

    /// `(γ_i, k_ij(0))` of node i's edge-wise adaptive gain towards neighbour j.
    /// `nbrs`: [`crate::graph::Graph::neighbor_lists`], built once per check.
    fn edgewise_k(&self, nbrs: &[Vec<(usize, f64)>], i: usize, j: usize) -> Option<(f64, f64)> {
        let NodeCtl::EdgeWise {
            gamma,
            internal_model,
        } = self.f.node_controllers[i]
        else {
            return None;
        };
        let node = &self.t.nodes[i];
        let m = if internal_model {
            node.exosystem.as_ref().map_or(0, |e| e.model.m)
        } else {
            0
        };
        let pos = nbrs[i].iter().position(|&(k, _)| k == j)?;
        let k0 = node.controller.as_ref()?.state0.get(m + pos).copied()?;
        Some((gamma, k0))
    }
}
