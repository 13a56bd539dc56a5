//! The hypotheses of the paper's results, each a typed value with the numbers it was decided
//! on, and the Lur'e conditions `AᵀP + PA ≤ 0`, `PB = Cᵀ` of a plant (eq. (LureSystem)).

use crate::models::{ControllerMode, Plant};
use nalgebra::DMatrix;

/// Relative tolerance of the matrix checks (`AᵀP + PA ≤ 0`, `PB = Cᵀ`).
const MATRIX_TOL: f64 = 1e-9;

/// Whether a hypothesis holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    Holds,
    Fails,
    /// It cannot be decided from the topology (a σ or a P that is not given).
    Unknown,
}

/// The members a hypothesis speaks of (0-based ids).
#[derive(Clone, Debug, PartialEq)]
pub enum Members {
    Nodes(Vec<usize>),
    Edges(Vec<usize>),
}

impl Members {
    pub fn ids(&self) -> &[usize] {
        match self {
            Self::Nodes(ids) | Self::Edges(ids) => ids,
        }
    }
}

/// The strong coupling condition `gain·λ2 > σ`: `gain = 1` for Props. 1/2 and unit static
/// gains; the smallest static gain for Theorem 1/2's reduced forms (`K ≥ g_min I` in the
/// proof, so `g_min·λ2 > σ` suffices).
#[derive(Clone, Debug, PartialEq)]
pub struct StrongCoupling {
    pub gain: f64,
    pub lambda2: f64,
    /// σ of the network (the largest σ of the plants); `None` when a custom plant has no
    /// `sigma`.
    pub sigma: Option<f64>,
    /// The members with a static gain, when the condition comes from static gains.
    pub members: Option<Members>,
    /// Only some of the result's members have a static gain (the others are adaptive).
    pub partial: bool,
}

impl StrongCoupling {
    /// `gain·λ2` (λ2 itself for gain 1).
    pub fn lhs(&self) -> f64 {
        if self.gain == 1.0 {
            self.lambda2
        } else {
            self.gain * self.lambda2
        }
    }

    pub fn status(&self) -> Status {
        match self.sigma {
            None => Status::Unknown,
            Some(sigma) if self.lhs() > sigma => Status::Holds,
            Some(_) => Status::Fails,
        }
    }
}

/// Why a node's law is not Prop. 2's node internal model (mode `internal-model`, gain 0).
#[derive(Clone, Debug, PartialEq)]
pub enum NodeLawProblem {
    /// `internal-model` with a gain ≠ 0: eq. (PhysicalLink_Contr_Disturbance) has no static term.
    StaticTerm { gain: f64 },
    /// A disturbed node without a controller.
    MissingInternalModel,
    /// A Theorem 1 mode other than `internal-model`.
    OtherMode { mode: ControllerMode },
    /// Remark 1's edge-wise adaptive law.
    EdgeWise,
}

/// One hypothesis of a result of the paper (or one every result shares), with what it was
/// decided on. Ids are 0-based.
#[derive(Clone, Debug, PartialEq)]
pub enum Hypothesis {
    /// The graph is connected (every result assumes it).
    Connected { components: usize },
    /// eq. (System): the same f and h at every node; `models` distinct plants, `built_in` of
    /// them built-in. Two different built-in plants differ; a custom or FMU plant cannot be
    /// compared with another plant (its equations are not known), so then it is unknown.
    IdenticalPlants { models: usize, built_in: usize },
    /// iOFP of a custom plant (eq. (Dissipation)), taken as stated with the topology's
    /// `sigma`; not established without one.
    StatedSigma {
        nodes: Vec<usize>,
        sigma: Option<f64>,
    },
    /// σ is finite (φ' bounded below), else the plant is not iOFP.
    FiniteSigma { nodes: Vec<usize>, sigma: f64 },
    /// iOFP with σ through the Lur'e conditions for the given P; `check = None`: no P given.
    LureConditions {
        nodes: Vec<usize>,
        sigma: f64,
        check: Option<LureCheck>,
    },
    /// `S + Sᵀ ≤ 0` (eq. (Exosystem_Dissipation)), with the largest eigenvalue of `(S + Sᵀ)/2`.
    ExosystemDissipative {
        nodes: Vec<usize>,
        dissipative: bool,
        max_eig: f64,
    },
    /// `gain·λ2 > σ`.
    StrongCoupling(StrongCoupling),
    /// Every node carries the result's node law (Theorem 1: eq. (ContrAtNode); Remark 1).
    NodeControllers { missing: Vec<usize> },
    /// Every edge carries eq. (ContrAtEdge) (Theorem 2, `u = -(B ⊗ I)v`).
    EdgeControllers { missing: Vec<usize> },
    /// Theorem 1: every disturbed node has ξ_i (eq. (ContrAtNode_IntModel)); `modes` are
    /// the (distinct) modes of the nodes that lack it.
    NodeInternalModels {
        missing: Vec<usize>,
        modes: Vec<ControllerMode>,
    },
    /// Theorem 2 with disturbances: every edge controller has ζ_g (eq. (ContrAtEdge_IntModel)).
    EdgeInternalModels {
        disturbed: Vec<usize>,
        missing: Vec<usize>,
    },
    /// Props. 1/2, Cors. 1/2: every edge is dynamic (`u_i = -Σ_g b_ig v_g`).
    DynamicEdges { plain: Vec<usize> },
    /// An adaptive dynamic edge stays input strictly passive while `κ_g ≥ 0`; these start
    /// with `κ_g(0) < 0`.
    PassiveAdaptiveEdges { negative: Vec<usize> },
    /// Node controllers beside dynamic edges are Prop. 2 / Cor. 2's node internal models,
    /// which need disturbances.
    DisturbancesForNodeModels { disturbed: bool },
    /// Prop. 2 / Cor. 2: these nodes' law is not the node internal model (always fails).
    Prop2NodeLaw {
        nodes: Vec<usize>,
        problem: NodeLawProblem,
    },
    /// Prop. 2 / Cor. 2: the graph is complete with `a_ij = a` (`weight = Some(a)`).
    CompleteGraph { weight: Option<f64> },
    /// Remark 1: `γ_ij = γ_ji`, `k_ij(0) = k_ji(0)` (eq. (ContrAtNode_SymmetryCondition));
    /// the edges where it fails.
    Symmetry { asymmetric: Vec<usize> },
    /// Remark 1: disturbed nodes carry the local internal model.
    EdgeWiseInternalModels { missing: Vec<usize> },
    /// Remark 1's literature result covers no disturbances (the disturbed nodes).
    NoDisturbances { disturbed: Vec<usize> },
}

fn empty(ids: &[usize]) -> Status {
    if ids.is_empty() {
        Status::Holds
    } else {
        Status::Fails
    }
}

fn holds_if(ok: bool) -> Status {
    if ok { Status::Holds } else { Status::Fails }
}

impl Hypothesis {
    pub fn status(&self) -> Status {
        match self {
            Self::Connected { components } => holds_if(*components <= 1),
            Self::IdenticalPlants { models, built_in } => match (*models, *built_in) {
                (0 | 1, _) => Status::Holds,
                (_, 2..) => Status::Fails,
                _ => Status::Unknown,
            },
            Self::StatedSigma { sigma, .. } => match sigma {
                Some(_) => Status::Holds,
                None => Status::Unknown,
            },
            Self::FiniteSigma { sigma, .. } => holds_if(sigma.is_finite()),
            Self::LureConditions { check, .. } => match check {
                Some(c) => holds_if(c.holds()),
                None => Status::Unknown,
            },
            Self::ExosystemDissipative { dissipative, .. } => holds_if(*dissipative),
            Self::StrongCoupling(s) => s.status(),
            Self::NodeControllers { missing }
            | Self::EdgeControllers { missing }
            | Self::NodeInternalModels { missing, .. }
            | Self::EdgeInternalModels { missing, .. }
            | Self::EdgeWiseInternalModels { missing } => empty(missing),
            Self::DynamicEdges { plain } => empty(plain),
            Self::PassiveAdaptiveEdges { negative } => empty(negative),
            Self::DisturbancesForNodeModels { disturbed } => holds_if(*disturbed),
            Self::Prop2NodeLaw { .. } => Status::Fails,
            Self::CompleteGraph { weight } => holds_if(weight.is_some()),
            Self::Symmetry { asymmetric } => empty(asymmetric),
            Self::NoDisturbances { disturbed } => empty(disturbed),
        }
    }

    pub fn holds(&self) -> bool {
        self.status() == Status::Holds
    }
}

/// The Lur'e conditions of one plant with a known P (paper eq. (LureSystem): the linear part
/// is passive).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LureCheck {
    /// Largest eigenvalue of `AᵀP + PA` (≤ 0 required).
    pub max_eig: f64,
    /// `‖PB − Cᵀ‖` (0 required).
    pub pb_error: f64,
    pub lmi_holds: bool,
    pub pb_holds: bool,
}

impl LureCheck {
    pub fn holds(&self) -> bool {
        self.lmi_holds && self.pb_holds
    }
}

/// `AᵀP + PA ≤ 0` and `PB = Cᵀ` for the plant's Lur'e form ([`Plant::lure_form`]) and
/// [`Plant::storage_matrix`]; `None` when P is not known. With q outputs B is
/// n×q and C q×n, and `PB = Cᵀ` is a matrix equation.
pub fn lure_check(plant: &Plant) -> Option<LureCheck> {
    let p = plant.storage_matrix()?;
    let (a, b, c, _) = plant.lure_form();
    let n = a.len().isqrt();
    let q = b.len() / n.max(1);
    let a = DMatrix::from_row_slice(n, n, &a);
    let p = DMatrix::from_row_slice(n, n, &p);
    let m = a.transpose() * &p + &p * &a;
    let sym = (&m + m.transpose()) * 0.5;
    let max_eig = sym
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let b = DMatrix::from_row_slice(n, q, &b);
    let c = DMatrix::from_row_slice(q, n, &c).transpose();
    let pb_error = (&p * b - &c).norm();
    let scale = 1.0 + a.abs().max() * p.abs().max() * n as f64;
    Some(LureCheck {
        max_eig,
        pb_error,
        lmi_holds: max_eig <= MATRIX_TOL * scale,
        pb_holds: pb_error <= MATRIX_TOL * (1.0 + c.norm()),
    })
}
