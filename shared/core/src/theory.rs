//! Which result of the paper covers a topology, and whether its hypotheses hold — decided
//! from the topology alone, without running anything (`coordinator check`, SPEC §7).
//!
//! The facts: connectivity, λ2, σ of every plant, strong coupling `λ2 > σ`, `S + Sᵀ ≤ 0` of
//! every exosystem (eq. (Exosystem_Dissipation)), the Lur'e conditions `AᵀP + PA ≤ 0`,
//! `PB = Cᵀ` when P is known, Prop. 4's complete graph `a_ij = a`, and `H = (B⁺ ⊗ I)R`
//! (Lemma 3). The verdict maps the controllers to Theorem 1 (eq. (ContrAtNode)) and its
//! reduced forms, Theorem 2 (eq. (ContrAtEdge)), Prop. 3/4, Cor. 1/2 or Remark 1's baseline.
//! Every result also assumes bounded closed-loop solutions; that premise is reported as a
//! warning when the ISS argument for Lur'e plants (φ → ±∞, eventually increasing) does not
//! give it. Pure: no IO.

use crate::graph::Graph;
use crate::models::{ControllerMode, DynamicEdge, EdgeDynamics, Exosystem, Plant};
use crate::topology::{EdgeSpec, NodeLaw, PlantKind, Topology};
use nalgebra::DMatrix;

/// Relative tolerance of the matrix checks (`AᵀP + PA ≤ 0`, `PB = Cᵀ`).
const MATRIX_TOL: f64 = 1e-9;

/// One result of the paper and whether its hypotheses hold for the topology.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// The result, e.g. `Theorem 1 (eq. (ContrAtNode))`.
    pub result: String,
    /// All hypotheses hold (bounded solutions are assumed, as the paper does).
    pub holds: bool,
    /// `result` names a result of the paper whose hypotheses were checked; `false` when no
    /// result covers the configuration (`result` then says why in short, e.g. `no coupling`).
    pub covered: bool,
    /// The hypotheses that fail or cannot be verified, one sentence each.
    pub failing: Vec<String>,
}

/// What [`analyze`] found.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Findings {
    /// The facts, one printable line each (the H matrix takes one line per row).
    pub lines: Vec<String>,
    /// The result that covers the configuration (normally one); a configuration no result
    /// covers still gets a verdict naming the nearest result, or `no coupling`, with
    /// `holds = false`.
    pub verdicts: Vec<Verdict>,
    /// Cautions that are not hypotheses of the verdict (e.g. boundedness not guaranteed).
    pub warnings: Vec<String>,
}

impl Findings {
    /// A result covers the configuration and all its hypotheses hold (`check` exit code 0).
    pub fn all_hold(&self) -> bool {
        !self.verdicts.is_empty() && self.verdicts.iter().all(|v| v.holds)
    }

    /// What a run should warn about: every failing hypothesis, then [`Findings::warnings`].
    pub fn run_warnings(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .verdicts
            .iter()
            .flat_map(|v| {
                v.failing
                    .iter()
                    .map(move |f| format!("{}: {f}; synchronization is not guaranteed", v.result))
            })
            .collect();
        out.extend(self.warnings.iter().cloned());
        out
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
/// [`Plant::storage_matrix`]; `None` when P is not known.
pub fn lure_check(plant: &Plant) -> Option<LureCheck> {
    let p = plant.storage_matrix()?;
    let (a, b, c, _) = plant.lure_form();
    let n = b.len();
    let a = DMatrix::from_row_slice(n, n, &a);
    let p = DMatrix::from_row_slice(n, n, &p);
    let m = a.transpose() * &p + &p * &a;
    let sym = (&m + m.transpose()) * 0.5;
    let max_eig = sym
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let b = DMatrix::from_column_slice(n, 1, &b);
    let c = DMatrix::from_column_slice(n, 1, &c);
    let pb_error = (&p * b - &c).norm();
    let scale = 1.0 + a.abs().max() * p.abs().max() * n as f64;
    Some(LureCheck {
        max_eig,
        pb_error,
        lmi_holds: max_eig <= MATRIX_TOL * scale,
        pb_holds: pb_error <= MATRIX_TOL * (1.0 + c.norm()),
    })
}

/// Analyses a validated topology (see the module doc).
pub fn analyze(topology: &Topology) -> Findings {
    let mut cx = Cx::new(topology);
    cx.facts();
    let verdict = cx.verdict();
    let strong = cx.strong_line();
    if let Some(line) = cx.lines.iter_mut().find(|l| l.is_empty()) {
        *line = strong;
    }
    Findings {
        lines: cx.lines,
        verdicts: vec![verdict],
        warnings: cx.warnings,
    }
}

/// How the verdict uses the strong coupling condition `λ2 > σ`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum StrongUse {
    /// Adaptive laws, Cor. 1/2, Remark 1, or no result at all.
    NotNeeded,
    /// Static unit gains, Prop. 3/4: `λ2 > σ` itself.
    Needed,
    /// Static gains other than 1: `gain·λ2 > σ` (its own line).
    Scaled,
}

/// A node's controller, as far as the theory cares.
#[derive(Clone, Copy, Debug, PartialEq)]
enum NodeCtl {
    None,
    Theorem1 {
        mode: ControllerMode,
        gamma: f64,
        gain: f64,
    },
    EdgeWise {
        gamma: f64,
        internal_model: bool,
    },
}

struct Cx<'t> {
    t: &'t Topology,
    graph: &'t Graph,
    lambda2: f64,
    /// σ of the network: `Some` when every plant is built in (the largest σ if they differ).
    sigma: Option<f64>,
    /// 0-based disturbed nodes.
    disturbed: Vec<usize>,
    ctl: Vec<NodeCtl>,
    /// Whether the verdict needed `λ2 > σ` itself, for the wording of its fact line.
    strong_use: std::cell::Cell<StrongUse>,
    /// Hypotheses on the plants and exosystems shared by every result.
    plant_failing: Vec<String>,
    exo_failing: Vec<String>,
    lines: Vec<String>,
    warnings: Vec<String>,
}

impl<'t> Cx<'t> {
    fn new(t: &'t Topology) -> Self {
        let graph = &t.graph;
        let ctl = t
            .nodes
            .iter()
            .map(|n| match n.controller.as_ref().map(|c| &c.law) {
                None => NodeCtl::None,
                Some(NodeLaw::Theorem1 { mode, gamma, gain }) => NodeCtl::Theorem1 {
                    mode: *mode,
                    gamma: *gamma,
                    gain: *gain,
                },
                Some(NodeLaw::EdgeWiseAdaptive {
                    gamma,
                    internal_model,
                }) => NodeCtl::EdgeWise {
                    gamma: *gamma,
                    internal_model: *internal_model,
                },
            })
            .collect();
        // σ of every plant (built in, or a custom plant's stated `sigma`); the largest if
        // they differ, unknown when one is.
        let sigma = t
            .nodes
            .iter()
            .map(|n| n.plant.kind.sigma())
            .collect::<Option<Vec<f64>>>()
            .map(|s| s.into_iter().fold(f64::MIN, f64::max));
        Self {
            t,
            graph,
            lambda2: graph.lambda2(),
            sigma,
            disturbed: (0..graph.n)
                .filter(|&i| t.nodes[i].exosystem.is_some())
                .collect(),
            ctl,
            strong_use: std::cell::Cell::new(StrongUse::NotNeeded),
            plant_failing: Vec::new(),
            exo_failing: Vec::new(),
            lines: Vec::new(),
            warnings: Vec::new(),
        }
    }

    /// Everything printed before the verdict; fills `plant_failing` and `exo_failing`.
    fn facts(&mut self) {
        let g = self.graph;
        let connected = if g.is_connected() {
            "connected".to_string()
        } else {
            format!(
                "NOT connected ({} components)",
                g.connected_components().len()
            )
        };
        self.lines.push(format!(
            "graph: {} nodes, {} edges, {connected}; λ2 = {:.6}",
            g.n,
            g.n_edges(),
            self.lambda2
        ));
        if !g.is_connected() {
            self.plant_failing
                .push("the graph is not connected (every result assumes it is)".into());
        }
        self.plants();
        // Worded by `strong_line` once the verdict says whether it needs the condition.
        self.lines.push(String::new());
        self.exosystems();
        self.controllers_line();
        self.edges_line();
        let dynamic = self
            .t
            .edges
            .iter()
            .any(|e| matches!(e, EdgeSpec::Dynamic { .. }));
        let node_im = self
            .ctl
            .iter()
            .any(|c| matches!(c, NodeCtl::Theorem1 { mode, .. } if mode.has_internal_model()));
        if dynamic && (node_im || !self.disturbed.is_empty()) {
            self.lines.push(format!(
                "complete graph with a_ij = a (Prop. 4 / Cor. 2): {}",
                match g.complete_uniform_weight() {
                    Some(a) => format!("yes, a = {}", num(a)),
                    None => "no".into(),
                }
            ));
        }
        if !self.disturbed.is_empty() {
            self.h_matrix();
        }
    }

    fn plants(&mut self) {
        // Group nodes with identical plants (custom agents: same command, arguments, params
        // and σ; their initial states may differ, as built-in plants' do).
        let mut groups: Vec<(&PlantKind, Vec<usize>)> = Vec::new();
        for (i, node) in self.t.nodes.iter().enumerate() {
            match groups
                .iter_mut()
                .find(|(k, _)| k.same_model(&node.plant.kind))
            {
                Some((_, ids)) => ids.push(i),
                None => groups.push((&node.plant.kind, vec![i])),
            }
        }
        if groups.len() > 1 {
            self.plant_failing
                .push("the plants differ (eq. (System) has the same f and h at every node)".into());
        }
        for (kind, ids) in groups {
            let who = nodes(&ids);
            let plant = match kind {
                PlantKind::Custom(c) => {
                    match c.sigma {
                        Some(sigma) => self.lines.push(format!(
                            "{who}: custom agent `{}`: σ = {} (the topology's `sigma`; iOFP, eq. (Dissipation), is taken as stated, not verified)",
                            c.command,
                            num(sigma)
                        )),
                        None => {
                            self.lines.push(format!(
                                "{who}: custom agent `{}`: σ unknown (no `sigma` in the topology)",
                                c.command
                            ));
                            self.plant_failing.push(format!(
                                "{who}: custom agent without `sigma`, so iOFP (eq. (Dissipation)) is not established: add `sigma = <σ>` to the plant (what its Plant::sigma() returns)"
                            ));
                        }
                    }
                    continue;
                }
                PlantKind::BuiltIn(p) => p,
            };
            let sigma = plant.sigma();
            self.lines.push(format!(
                "{who}: {}: σ = {}",
                describe_plant(plant),
                num(sigma)
            ));
            if !sigma.is_finite() {
                self.plant_failing.push(format!(
                    "{who}: φ' is unbounded below, so the plant is not iOFP (eq. (Dissipation))"
                ));
            }
            let (_, _, _, phi) = plant.lure_form();
            match lure_check(plant) {
                Some(lc) => {
                    self.lines.push(format!(
                        "{who}: Lur'e form with P = {}: max eig(AᵀP + PA) = {} ({}), ‖PB − Cᵀ‖ = {} ({})",
                        show_matrix(&plant.storage_matrix().unwrap_or_default()),
                        num(lc.max_eig),
                        if lc.lmi_holds { "≤ 0 holds" } else { "> 0 fails" },
                        num(lc.pb_error),
                        if lc.pb_holds { "PB = Cᵀ holds" } else { "PB ≠ Cᵀ fails" },
                    ));
                    if !lc.holds() {
                        self.plant_failing.push(format!(
                            "{who}: the Lur'e conditions AᵀP + PA ≤ 0, PB = Cᵀ fail for the given P, so iOFP with σ = {} is not established",
                            num(sigma)
                        ));
                    }
                }
                None => {
                    self.lines.push(format!(
                        "{who}: Lur'e form without P: AᵀP + PA ≤ 0, PB = Cᵀ not checked"
                    ));
                    self.plant_failing.push(format!(
                        "{who}: no storage matrix P given, so iOFP with σ = {} (AᵀP + PA ≤ 0, PB = Cᵀ) is not verified",
                        num(sigma)
                    ));
                }
            }
            if !phi.is_eventually_increasing() {
                self.warnings.push(format!(
                    "{who}: φ is not eventually increasing with φ(τ) → ±∞, so the ISS argument of the paper's section on solution boundedness does not guarantee bounded solutions, which every result assumes"
                ));
            }
        }
    }

    fn exosystems(&mut self) {
        if self.disturbed.is_empty() {
            self.lines.push("exosystems: none (d ≡ 0)".into());
            return;
        }
        // Nodes with identical exosystems share one line (a line per node would print
        // 100,000 lines for a large network).
        let mut groups: Vec<(&Exosystem, Vec<usize>)> = Vec::new();
        for &i in &self.disturbed {
            let Some(exo) = self.t.nodes[i].exosystem.as_ref().map(|e| &e.model) else {
                continue;
            };
            match groups.iter_mut().find(|(e, _)| *e == exo) {
                Some((_, ids)) => ids.push(i),
                None => groups.push((exo, vec![i])),
            }
        }
        for (exo, ids) in groups {
            let who = nodes(&ids);
            let ok = exo.is_dissipative();
            self.lines.push(format!(
                "{who}: exosystem {}: S + Sᵀ ≤ 0 {} (largest eigenvalue of (S + Sᵀ)/2 = {})",
                describe_exo(exo),
                if ok { "holds" } else { "fails" },
                num(exo.dissipation_margin())
            ));
            if !ok {
                self.exo_failing.push(format!(
                    "{who}: the exosystem violates S + Sᵀ ≤ 0 (eq. (Exosystem_Dissipation))"
                ));
            }
        }
    }

    fn controllers_line(&mut self) {
        let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
        for (i, c) in self.ctl.iter().enumerate() {
            let name = match c {
                NodeCtl::None => "none".to_string(),
                NodeCtl::Theorem1 { mode, gamma, gain } => match mode {
                    ControllerMode::Full | ControllerMode::Adaptive => {
                        format!("{} (γ = {})", mode.name(), num(*gamma))
                    }
                    _ => format!("{} (gain {})", mode.name(), num(*gain)),
                },
                NodeCtl::EdgeWise {
                    gamma,
                    internal_model,
                } => format!(
                    "edge-wise-adaptive (γ = {}{})",
                    num(*gamma),
                    if *internal_model {
                        ", internal model"
                    } else {
                        ""
                    }
                ),
            };
            push_group(&mut groups, name, i);
        }
        let parts: Vec<String> = groups
            .iter()
            .map(|(name, ids)| format!("{name} at {}", nodes(ids)))
            .collect();
        self.lines
            .push(format!("node controllers: {}", parts.join("; ")));
    }

    fn edges_line(&mut self) {
        let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
        for (g, e) in self.t.edges.iter().enumerate() {
            let name = match e {
                EdgeSpec::Plain => "plain".to_string(),
                EdgeSpec::Controller {
                    mode, delta, gain, ..
                } => match mode {
                    ControllerMode::Full | ControllerMode::Adaptive => {
                        format!("controller {} (δ = {})", mode.name(), num(*delta))
                    }
                    _ => format!("controller {} (gain {})", mode.name(), num(*gain)),
                },
                EdgeSpec::Dynamic { model, .. } => describe_dynamic(model),
                EdgeSpec::Custom(c) => format!("custom agent `{}`", c.command),
            };
            push_group(&mut groups, name, g);
        }
        let parts: Vec<String> = groups
            .iter()
            .map(|(name, ids)| format!("{name} on {}", edges(ids)))
            .collect();
        self.lines.push(format!("edges: {}", parts.join("; ")));
    }

    fn h_matrix(&mut self) {
        if self.graph.n > crate::graph::DENSE_MAX_NODES {
            // H is dense (E × m) and needs the dense N×N L⁺; topology validation refuses the
            // edge controllers that would use it on a graph this large.
            self.lines.push(format!(
                "H = (B⁺ ⊗ I)R: not computed above {} nodes (no edge controller with an internal model uses it)",
                crate::graph::DENSE_MAX_NODES
            ));
            return;
        }
        let r_blocks: Vec<Vec<f64>> = self
            .t
            .nodes
            .iter()
            .map(|n| {
                n.exosystem
                    .as_ref()
                    .map_or_else(Vec::new, |e| e.model.r.clone())
            })
            .collect();
        let h = self.graph.h_matrix(&r_blocks);
        self.lines.push(format!(
            "H = (B⁺ ⊗ I)R ({}×{}, rows H_g of eq. (ContrAtEdge); Lemma 3: B H = Π R):",
            h.nrows(),
            h.ncols()
        ));
        for r in 0..h.nrows() {
            let row: Vec<String> = h
                .row(r)
                .iter()
                .map(|&v| format!("{:>8}", fixed4(v)))
                .collect();
            self.lines
                .push(format!("  H_{:<3} [{} ]", r + 1, row.join("")));
        }
    }

    /// The fact line of `λ2 > σ`, saying whether the covering result needs it, so that a
    /// condition that is not met never reads as a failure of a result that holds.
    fn strong_line(&self) -> String {
        let text = match self.strong(1.0) {
            Ok(s) => s,
            Err(s) => s,
        };
        let met = self.strong(1.0).is_ok();
        let tail = match (self.strong_use.get(), met) {
            (StrongUse::Needed, true) => "holds (needed by the result below)",
            (StrongUse::Needed, false) => "fails (needed by the result below)",
            (StrongUse::Scaled, true) => {
                "holds (the result below needs the gain-scaled condition, see the gain line)"
            }
            (StrongUse::Scaled, false) => {
                "not met (the result below needs the gain-scaled condition, see the gain line)"
            }
            (StrongUse::NotNeeded, true) => "holds (not needed by the result below)",
            (StrongUse::NotNeeded, false) => "not met, and not needed by the result below",
        };
        format!("strong coupling λ2 > σ: {text}: {tail}")
    }

    /// `λ2 = 0.398860 < σ = 1: fails`, with a gain factor when it is not 1.
    fn strong_text(&self, gain: f64) -> String {
        match self.strong(gain) {
            Ok(s) => format!("{s}: holds"),
            Err(s) => format!("{s}: fails"),
        }
    }

    /// `Ok(description)` when `gain·λ2 > σ`, `Err(description)` otherwise.
    fn strong(&self, gain: f64) -> Result<String, String> {
        let Some(sigma) = self.sigma else {
            return Err(
                "σ unknown (a custom plant without `sigma`), so λ2 > σ cannot be checked".into(),
            );
        };
        let (lhs, name) = if gain == 1.0 {
            (self.lambda2, format!("λ2 = {:.6}", self.lambda2))
        } else {
            let v = gain * self.lambda2;
            (
                v,
                format!("gain·λ2 = {} × {:.6} = {:.6}", num(gain), self.lambda2, v),
            )
        };
        let cmp = if lhs > sigma {
            ">"
        } else if lhs == sigma {
            "="
        } else {
            "<"
        };
        let text = format!("{name} {cmp} σ = {}", num(sigma));
        if lhs > sigma { Ok(text) } else { Err(text) }
    }

    fn strong_failing(&self, gain: f64, who: &str) -> Option<String> {
        self.strong_use.set(if gain == 1.0 {
            StrongUse::Needed
        } else {
            StrongUse::Scaled
        });
        self.strong(gain).err().map(|s| {
            if s.starts_with("σ unknown") {
                s
            } else if gain == 1.0 {
                format!("strong coupling λ2 > σ {who}does not hold: {s}")
            } else {
                format!("strong coupling gain·λ2 > σ {who}does not hold: {s}")
            }
        })
    }

    /// The static-gain part of Theorem 1/2's reduced forms: `K ≥ g_min I` in the proof, so
    /// `g_min·λ2 > σ` suffices. Pushes a line when `g_min ≠ 1` and the failing hypothesis;
    /// returns the gain as written in the result's formula (`""` for 1, `"0.5·"`, `"g·"`).
    fn fixed_gains(
        &mut self,
        fixed: &[(usize, f64)],
        total: usize,
        name: fn(&[usize]) -> String,
        failing: &mut Vec<String>,
    ) -> String {
        let Some(&(_, first)) = fixed.first() else {
            return String::new();
        };
        let gmin = fixed.iter().map(|&(_, g)| g).fold(f64::INFINITY, f64::min);
        let ids: Vec<usize> = fixed.iter().map(|&(k, _)| k).collect();
        let who = if fixed.len() == total {
            String::new()
        } else {
            format!("(static gains on {}) ", name(&ids))
        };
        if gmin != 1.0 {
            self.lines.push(format!(
                "smallest static gain {} on {}: {}",
                num(gmin),
                name(&ids),
                self.strong_text(gmin)
            ));
        }
        failing.extend(self.strong_failing(gmin, &who));
        if fixed.iter().all(|&(_, g)| g == first) {
            if first == 1.0 {
                String::new()
            } else {
                format!("{}·", num(first))
            }
        } else {
            "gain·".into()
        }
    }

    fn verdict(&mut self) -> Verdict {
        let e = &self.t.edges;
        let custom: Vec<usize> = ids_where(e, |s| matches!(s, EdgeSpec::Custom(_)));
        let ctrl: Vec<usize> = ids_where(e, |s| matches!(s, EdgeSpec::Controller { .. }));
        let dynamic: Vec<usize> = ids_where(e, |s| matches!(s, EdgeSpec::Dynamic { .. }));
        let any_node_ctl = self.ctl.iter().any(|c| *c != NodeCtl::None);
        if !custom.is_empty() {
            return self.not_covered(format!(
                "{} {} a custom agent whose dynamics the theory does not know",
                edges(&custom),
                if custom.len() == 1 { "is" } else { "are" }
            ));
        }
        if !ctrl.is_empty() && !dynamic.is_empty() {
            return self.not_covered(
                "edge controllers and dynamic edges together are not a setup of the paper".into(),
            );
        }
        if !ctrl.is_empty() {
            if any_node_ctl {
                return self.not_covered(
                    "node controllers and edge controllers together are not a setup of the paper (Theorem 1 or Theorem 2, not both)".into(),
                );
            }
            return self.theorem2();
        }
        if !dynamic.is_empty() {
            return self.dynamic_edges();
        }
        if any_node_ctl {
            let edgewise = self
                .ctl
                .iter()
                .any(|c| matches!(c, NodeCtl::EdgeWise { .. }));
            let theorem1 = self
                .ctl
                .iter()
                .any(|c| matches!(c, NodeCtl::Theorem1 { .. }));
            return match (edgewise, theorem1) {
                (true, true) => self.not_covered(
                    "Remark 1's edge-wise adaptive law and eq. (ContrAtNode) are mixed across nodes".into(),
                ),
                (true, false) => self.remark1(),
                _ => self.theorem1(),
            };
        }
        Verdict {
            result: "no coupling".into(),
            holds: false,
            covered: false,
            failing: vec![
                "no node controller, edge controller or dynamic edge: u_i = 0 and the nodes do not interact".into(),
            ],
        }
    }

    fn not_covered(&self, why: String) -> Verdict {
        Verdict {
            result: "not covered by the paper".into(),
            holds: false,
            covered: false,
            failing: vec![why],
        }
    }

    fn finish(&self, result: &str, mut failing: Vec<String>, disturbed: bool) -> Verdict {
        let mut all = self.plant_failing.clone();
        if disturbed {
            all.extend(self.exo_failing.iter().cloned());
        }
        all.append(&mut failing);
        Verdict {
            result: result.into(),
            holds: all.is_empty(),
            covered: true,
            failing: all,
        }
    }

    /// Theorem 1 (eq. (ContrAtNode)) and its reduced forms: adaptive gain only when d ≡ 0,
    /// a static gain when `gain·λ2 > σ` (proof of Theorem 1 with `K ≥ min gain · I`).
    fn theorem1(&mut self) -> Verdict {
        let mut failing = Vec::new();
        let none: Vec<usize> = (0..self.graph.n)
            .filter(|&i| self.ctl[i] == NodeCtl::None)
            .collect();
        if !none.is_empty() {
            failing.push(format!(
                "{} {} no controller (Theorem 1 puts eq. (ContrAtNode) at every node)",
                nodes(&none),
                if none.len() == 1 { "has" } else { "have" }
            ));
        }
        let modes: Vec<(usize, ControllerMode, f64)> = self
            .ctl
            .iter()
            .enumerate()
            .filter_map(|(i, c)| match c {
                NodeCtl::Theorem1 { mode, gain, .. } => Some((i, *mode, *gain)),
                _ => None,
            })
            .collect();
        // Per-node lookups through `ctl` (O(N)), not a search of `modes` per node.
        let lacks_im = |i: usize| matches!(self.ctl[i], NodeCtl::Theorem1 { mode, .. } if !mode.has_internal_model());
        let no_im: Vec<usize> = self
            .disturbed
            .iter()
            .copied()
            .filter(|&i| lacks_im(i))
            .collect();
        if !no_im.is_empty() {
            let mut is_no_im = vec![false; self.graph.n];
            for &i in &no_im {
                is_no_im[i] = true;
            }
            let mode_names = distinct(
                modes
                    .iter()
                    .filter(|(j, _, _)| is_no_im[*j])
                    .map(|(_, m, _)| format!("`{}`", m.name())),
            );
            failing.push(format!(
                "internal model missing: {} {} disturbed but mode {} has no ξ_i (eq. (ContrAtNode_IntModel)); without it the disturbances are not rejected",
                nodes(&no_im),
                if no_im.len() == 1 { "is" } else { "are" },
                mode_names.join(", ")
            ));
        }
        let gain = self.fixed_gains(&fixed_gains_of(&modes), modes.len(), nodes, &mut failing);
        let result = covering_result(&modes, &gain, &THEOREM1_FORMS);
        self.finish(&result, failing, !self.disturbed.is_empty())
    }

    /// Theorem 2 (eq. (ContrAtEdge)) and its reduced forms, analogously to [`Self::theorem1`].
    fn theorem2(&mut self) -> Verdict {
        let mut failing = Vec::new();
        let plain: Vec<usize> = ids_where(&self.t.edges, |s| matches!(s, EdgeSpec::Plain));
        if !plain.is_empty() {
            failing.push(format!(
                "{} {} no controller (Theorem 2 puts eq. (ContrAtEdge) on every edge, u = -(B ⊗ I)v)",
                edges(&plain),
                if plain.len() == 1 { "has" } else { "have" }
            ));
        }
        let modes: Vec<(usize, ControllerMode, f64)> = self
            .t
            .edges
            .iter()
            .enumerate()
            .filter_map(|(g, s)| match s {
                EdgeSpec::Controller { mode, gain, .. } => Some((g, *mode, *gain)),
                _ => None,
            })
            .collect();
        if !self.disturbed.is_empty() {
            let no_im: Vec<usize> = modes
                .iter()
                .filter(|(_, m, _)| !m.has_internal_model())
                .map(|&(g, _, _)| g)
                .collect();
            if !no_im.is_empty() {
                failing.push(format!(
                    "internal model missing: {} {} disturbed but {} carry no ζ_g (eq. (ContrAtEdge_IntModel)), so v = Hw cannot be generated",
                    nodes(&self.disturbed),
                    if self.disturbed.len() == 1 { "is" } else { "are" },
                    edges(&no_im)
                ));
            }
        }
        let gain = self.fixed_gains(&fixed_gains_of(&modes), modes.len(), edges, &mut failing);
        let result = covering_result(&modes, &gain, &THEOREM2_FORMS);
        self.finish(&result, failing, !self.disturbed.is_empty())
    }

    /// Props. 3 and 4, Cors. 1 and 2: dynamic edges, with node internal models when disturbed.
    fn dynamic_edges(&self) -> Verdict {
        let mut failing = Vec::new();
        let plain: Vec<usize> = ids_where(&self.t.edges, |s| matches!(s, EdgeSpec::Plain));
        if !plain.is_empty() {
            failing.push(format!(
                "{} {} not dynamic (u_i = -Σ_g b_ig v_g over every edge)",
                edges(&plain),
                if plain.len() == 1 { "is" } else { "are" }
            ));
        }
        let dyns: Vec<(usize, &DynamicEdge, &[f64])> = self
            .t
            .edges
            .iter()
            .enumerate()
            .filter_map(|(g, s)| match s {
                EdgeSpec::Dynamic { model, state0 } => Some((g, model, state0.as_slice())),
                _ => None,
            })
            .collect();
        let all_adaptive = dyns.iter().all(|(_, m, _)| m.adaptive_delta.is_some());
        if !all_adaptive {
            // An adaptive edge keeps v_g ϱ_g ≥ v_1g ϱ_g while κ_g ≥ 0 (κ̇_g ≥ 0), so it stays
            // input strictly passive and Prop. 3's inequality still holds.
            let negative: Vec<usize> = dyns
                .iter()
                .filter(|(_, m, s)| {
                    m.adaptive_delta.is_some() && s.get(1).is_some_and(|k| *k < 0.0)
                })
                .map(|&(g, _, _)| g)
                .collect();
            if !negative.is_empty() {
                failing.push(format!(
                    "{}: κ_g(0) < 0, so v_g = v_1g + κ_g ϱ_g need not be input strictly passive",
                    edges(&negative)
                ));
            }
        }
        let disturbed = !self.disturbed.is_empty();
        let any_node_ctl = self.ctl.iter().any(|c| *c != NodeCtl::None);
        let with_im = disturbed || any_node_ctl;
        let result = match (with_im, all_adaptive) {
            (false, false) => "Prop. 3 (dynamic edges, no disturbances; needs λ2 > σ)",
            (false, true) => "Cor. 1 (adaptive dynamic edges, no disturbances)",
            (true, false) => {
                "Prop. 4 (dynamic edges + node internal models, complete graph; needs λ2 > σ)"
            }
            (true, true) => {
                "Cor. 2 (adaptive dynamic edges + node internal models, complete graph)"
            }
        };
        if with_im {
            if !disturbed {
                failing.push(
                    "node controllers with dynamic edges and no disturbance: Prop. 3 / Cor. 1 have none, and Prop. 4 / Cor. 2 only node internal models".into(),
                );
            }
            // Problems grouped by kind, each listing its nodes.
            let mut problems: Vec<(String, Vec<usize>)> = Vec::new();
            for (i, c) in self.ctl.iter().enumerate() {
                let d = self.disturbed.contains(&i);
                let problem = match *c {
                    NodeCtl::Theorem1 {
                        mode: ControllerMode::InternalModel,
                        gain,
                        ..
                    } if gain != 0.0 => format!(
                        "gain {} ≠ 0, but eq. (PhysicalLink_Contr_Disturbance) has no static term (u_i = -R_i ξ_i - Σ_g b_ig v_g)",
                        num(gain)
                    ),
                    NodeCtl::Theorem1 {
                        mode: ControllerMode::InternalModel,
                        ..
                    } => continue,
                    NodeCtl::None if d => "internal model missing: disturbed, but no node internal model (mode `internal-model`, gain 0)".into(),
                    NodeCtl::None => continue,
                    NodeCtl::Theorem1 { mode, .. } => format!(
                        "mode `{}` is not Prop. 4's node internal model (mode `internal-model`, gain 0)",
                        mode.name()
                    ),
                    NodeCtl::EdgeWise { .. } => "Remark 1's edge-wise adaptive law is not Prop. 4's node internal model".into(),
                };
                push_group(&mut problems, problem, i);
            }
            for (problem, ids) in problems {
                failing.push(format!("{}: {problem}", nodes(&ids)));
            }
            if self.graph.complete_uniform_weight().is_none() {
                failing.push(
                    "the graph is not complete with a_ij = a for all i ≠ j (Prop. 4's assumption, needed for ρ = -aN(Π ⊗ I)y)".into(),
                );
            }
        }
        if !all_adaptive {
            failing.extend(self.strong_failing(1.0, ""));
        }
        self.finish(result, failing, disturbed)
    }

    /// Remark 1: `ρ_i = Σ_j k_ij a_ij (y_j - y_i)`, `k̇_ij = γ_ij (y_i - y_j)²` with
    /// `k_ij(0) = k_ji(0)`, `γ_ij = γ_ji` (eq. (ContrAtNode_SymmetryCondition)); the
    /// literature's result ([Shafi14]) covers it without disturbances only.
    fn remark1(&self) -> Verdict {
        let mut failing = Vec::new();
        let none: Vec<usize> = (0..self.graph.n)
            .filter(|&i| self.ctl[i] == NodeCtl::None)
            .collect();
        if !none.is_empty() {
            failing.push(format!(
                "{} {} no controller",
                nodes(&none),
                if none.len() == 1 { "has" } else { "have" }
            ));
        }
        let mut asym = Vec::new();
        let nbrs = self.graph.neighbor_lists();
        for (g, e) in self.graph.edges.iter().enumerate() {
            let (Some((gi, ki)), Some((gj, kj))) = (
                self.edgewise_k(&nbrs, e.i, e.j),
                self.edgewise_k(&nbrs, e.j, e.i),
            ) else {
                continue;
            };
            if gi != gj || ki != kj {
                asym.push(g);
            }
        }
        if !asym.is_empty() {
            failing.push(format!(
                "the symmetry condition γ_ij = γ_ji, k_ij(0) = k_ji(0) (eq. (ContrAtNode_SymmetryCondition)) fails on {}",
                edges(&asym)
            ));
        }
        if !self.disturbed.is_empty() {
            let no_im: Vec<usize> = self
                .disturbed
                .iter()
                .copied()
                .filter(|&i| {
                    matches!(
                        self.ctl[i],
                        NodeCtl::EdgeWise {
                            internal_model: false,
                            ..
                        }
                    )
                })
                .collect();
            if !no_im.is_empty() {
                failing.push(format!(
                    "internal model missing: {} {} disturbed",
                    nodes(&no_im),
                    if no_im.len() == 1 { "is" } else { "are" }
                ));
            }
            failing.push(format!(
                "disturbances at {}: no result covers edge-wise adaptive gains with local internal models ([Bai13] also exchanges internal-model states, Remark 1)",
                nodes(&self.disturbed)
            ));
        }
        self.finish(
            "Remark 1 (edge-wise adaptive baseline of [Bai13, Shafi14])",
            failing,
            !self.disturbed.is_empty(),
        )
    }

    /// `(γ_i, k_ij(0))` of node i's edge-wise adaptive gain towards neighbour j.
    /// `nbrs`: [`Graph::neighbor_lists`], built once per check (not once per call).
    fn edgewise_k(&self, nbrs: &[Vec<(usize, f64)>], i: usize, j: usize) -> Option<(f64, f64)> {
        let NodeCtl::EdgeWise {
            gamma,
            internal_model,
        } = self.ctl[i]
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

fn ids_where(edges: &[EdgeSpec], f: impl Fn(&EdgeSpec) -> bool) -> Vec<usize> {
    edges
        .iter()
        .enumerate()
        .filter(|(_, e)| f(e))
        .map(|(g, _)| g)
        .collect()
}

fn push_group(groups: &mut Vec<(String, Vec<usize>)>, name: String, id: usize) {
    match groups.iter_mut().find(|(n, _)| *n == name) {
        Some((_, ids)) => ids.push(id),
        None => groups.push((name, vec![id])),
    }
}

fn distinct(items: impl Iterator<Item = String>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for s in items {
        if !out.contains(&s) {
            out.push(s);
        }
    }
    out
}

/// `node 3`, `nodes 1–4`, `nodes 1, 3` (0-based in, 1-based out).
fn nodes(ids: &[usize]) -> String {
    plural("node", ids)
}

fn edges(ids: &[usize]) -> String {
    plural("edge", ids)
}

fn plural(word: &str, ids: &[usize]) -> String {
    if ids.len() == 1 {
        format!("{word} {}", ids[0] + 1)
    } else {
        format!("{word}s {}", id_list(ids))
    }
}

/// 1-based, runs of three or more as `a–b`.
fn id_list(ids: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut k = 0;
    while k < ids.len() {
        let mut end = k;
        while end + 1 < ids.len() && ids[end + 1] == ids[end] + 1 {
            end += 1;
        }
        if end >= k + 2 {
            parts.push(format!("{}–{}", ids[k] + 1, ids[end] + 1));
        } else {
            for id in &ids[k..=end] {
                parts.push((id + 1).to_string());
            }
        }
        k = end + 1;
    }
    // A scattered list of a large network is cut short (the lines stay readable).
    const MAX_PARTS: usize = 20;
    if parts.len() > MAX_PARTS {
        let tail = parts.split_off(parts.len() - 3);
        parts.truncate(MAX_PARTS - 4);
        return format!(
            "{}, …, {} ({} in all)",
            parts.join(", "),
            tail.join(", "),
            ids.len()
        );
    }
    parts.join(", ")
}

/// Short number: up to six decimals, trailing zeros dropped; tiny values in e-notation.
fn num(x: f64) -> String {
    if x.is_infinite() {
        return if x > 0.0 { "∞".into() } else { "-∞".into() };
    }
    if x == 0.0 {
        return "0".into();
    }
    if x.abs() < 1e-4 {
        return format!("{x:.1e}");
    }
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// Four decimals for matrix entries, `0` for (near) zero.
fn fixed4(x: f64) -> String {
    if x.abs() < 5e-13 {
        "0".into()
    } else {
        format!("{x:.4}")
    }
}

/// A small square matrix (row-major): `I`, `diag(…)` or `[[…], […]]`.
fn show_matrix(p: &[f64]) -> String {
    let n = (p.len() as f64).sqrt().round() as usize;
    if n * n != p.len() || n == 0 {
        return format!("{p:?}");
    }
    let diagonal = (0..n).all(|r| (0..n).all(|c| r == c || p[r * n + c] == 0.0));
    if diagonal {
        let d: Vec<f64> = (0..n).map(|k| p[k * n + k]).collect();
        if d.iter().all(|&v| v == 1.0) {
            return "I".into();
        }
        let d: Vec<String> = d.into_iter().map(num).collect();
        return format!("diag({})", d.join(", "));
    }
    let rows: Vec<String> = (0..n)
        .map(|r| {
            let row: Vec<String> = (0..n).map(|c| num(p[r * n + c])).collect();
            format!("[{}]", row.join(", "))
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

fn describe_plant(p: &Plant) -> String {
    match p {
        Plant::VanDerPol { nu } => format!("van-der-pol (ν = {})", num(*nu)),
        Plant::Chua { c1, c2, .. } => format!("chua (c1 = {}, c2 = {})", num(*c1), num(*c2)),
        Plant::Lure { b, .. } => format!("lure (n = {})", b.len()),
    }
}

fn describe_exo(e: &Exosystem) -> String {
    if e.m == 1 && e.s == [0.0] && e.r == [1.0] {
        return "constant (m = 1)".into();
    }
    if e.m == 2 && e.s[0] == 0.0 && e.s[3] == 0.0 && e.s[1] == -e.s[2] && e.r == [1.0, 0.0] {
        return format!("harmonic (ω = {}, m = 2)", num(e.s[1]));
    }
    format!("linear (m = {})", e.m)
}

fn describe_dynamic(m: &DynamicEdge) -> String {
    let kind = match m.dynamics {
        EdgeDynamics::Integrator => "integrator",
        EdgeDynamics::Lag => "lag",
    };
    let adaptive = m
        .adaptive_delta
        .map_or(String::new(), |d| format!(" + adaptive κ (δ = {})", num(d)));
    format!("dynamic {kind}{adaptive} (input strictly passive, Ψ_g = ½η_g²)")
}

/// How the paper names each form of one controller family (Theorem 1 at the nodes,
/// Theorem 2 at the edges); `{gain}` and `{need}` are filled in for the static-gain forms.
struct FamilyForms {
    adaptive: &'static str,
    full: &'static str,
    internal_model: &'static str,
    static_gain: &'static str,
    mixed: &'static str,
}

const THEOREM1_FORMS: FamilyForms = FamilyForms {
    adaptive: "Theorem 1, adaptive form u_i = k_i ρ_i (no disturbances)",
    full: "Theorem 1 (eq. (ContrAtNode))",
    internal_model: "Theorem 1, internal model with static gain u_i = -R_i ξ_i + {gain}ρ_i (needs {need} > σ)",
    static_gain: "static diffusive coupling u_i = {gain}ρ_i (Theorem 1's proof with fixed k_i; needs {need} > σ)",
    mixed: "Theorem 1 with adaptive and static-gain nodes (static gains need gain·λ2 > σ)",
};

const THEOREM2_FORMS: FamilyForms = FamilyForms {
    adaptive: "Theorem 2, adaptive form v_g = κ_g ϱ_g (no disturbances)",
    full: "Theorem 2 (eq. (ContrAtEdge))",
    internal_model: "Theorem 2, internal model with static gain v_g = H_g ζ_g + {gain}ϱ_g (needs {need} > σ)",
    static_gain: "static diffusive coupling at the edges v_g = {gain}ϱ_g (Theorem 2's proof with fixed κ_g; needs {need} > σ)",
    mixed: "Theorem 2 with adaptive and static-gain edges (static gains need gain·λ2 > σ)",
};

/// `(id, gain)` of the members with a fixed (non-adaptive) gain.
fn fixed_gains_of(modes: &[(usize, ControllerMode, f64)]) -> Vec<(usize, f64)> {
    modes
        .iter()
        .filter(|(_, m, _)| !m.is_adaptive())
        .map(|&(id, _, g)| (id, g))
        .collect()
}

/// The result that covers a family whose members use `modes`.
fn covering_result(
    modes: &[(usize, ControllerMode, f64)],
    gain: &str,
    forms: &FamilyForms,
) -> String {
    let all = |f: fn(ControllerMode) -> bool| modes.iter().all(|&(_, m, _)| f(m));
    let need = if gain.is_empty() { "λ2" } else { "gain·λ2" };
    let fill = |text: &str| text.replace("{gain}", gain).replace("{need}", need);
    if all(|m| m == ControllerMode::Adaptive) {
        forms.adaptive.to_string()
    } else if all(ControllerMode::is_adaptive) {
        forms.full.to_string()
    } else if all(|m| m == ControllerMode::InternalModel) {
        fill(forms.internal_model)
    } else if all(|m| m == ControllerMode::Static) {
        fill(forms.static_gain)
    } else {
        forms.mixed.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::topology::parse;

    fn load(text: &str) -> Topology {
        parse(text, "test.toml", None).unwrap_or_else(|e| panic!("{e}"))
    }

    fn only(f: &Findings) -> &Verdict {
        assert_eq!(f.verdicts.len(), 1, "{:?}", f.verdicts);
        &f.verdicts[0]
    }

    #[test]
    fn theory_g1_static_flags_weak_coupling() {
        let f = analyze(&load(include_str!(
            "../../../topologies/baseline-static.toml"
        )));
        let v = only(&f);
        assert!(!v.holds && !f.all_hold());
        assert!(v.result.starts_with("static diffusive coupling"), "{v:?}");
        assert!(
            v.failing
                .iter()
                .any(|s| s.contains("λ2 = 0.398860 < σ = 1") && s.contains("does not hold")),
            "{v:?}"
        );
        assert!(
            v.failing
                .iter()
                .any(|s| s.contains("internal model missing"))
        );
        let text = f.lines.join("\n");
        assert!(text.contains("λ2 = 0.398860 < σ = 1: fails"), "{text}");
        assert!(text.contains("H = (B⁺ ⊗ I)R (5×6"), "{text}");
        // The undisturbed variant fails only the strong coupling condition.
        let f = analyze(&load(include_str!(
            "../../../topologies/baseline-static-undisturbed.toml"
        )));
        assert_eq!(only(&f).failing.len(), 1, "{:?}", f.verdicts);
    }

    #[test]
    fn theory_fig2_left_theorem1_holds() {
        let f = analyze(&load(include_str!("../../../topologies/fig2-left.toml")));
        let v = only(&f);
        assert!(v.result.starts_with("Theorem 1"), "{v:?}");
        assert!(v.holds && f.all_hold(), "{v:?}");
        assert!(v.failing.is_empty());
        let text = f.lines.join("\n");
        assert!(text.contains("S + Sᵀ ≤ 0 holds"), "{text}");
        assert!(text.contains("P = I"), "{text}");
        assert!(f.run_warnings().is_empty(), "{:?}", f.run_warnings());
    }

    #[test]
    fn theory_fig2_right_theorem2_holds() {
        let f = analyze(&load(include_str!("../../../topologies/fig2-right.toml")));
        assert!(only(&f).result.starts_with("Theorem 2"), "{:?}", f.verdicts);
        assert!(f.all_hold());
        // λ2 < σ is not met, but Theorem 2's adaptive law does not need it: the fact line
        // must not read as a failure next to a verdict that holds.
        let line = f
            .lines
            .iter()
            .find(|l| l.starts_with("strong coupling"))
            .unwrap();
        assert!(
            line.contains("λ2 = 0.398860 < σ = 1") && line.contains("not needed"),
            "{line}"
        );
        assert!(!line.contains("fails"), "{line}");
    }

    #[test]
    fn theory_identical_custom_plants_with_sigma() {
        // The shipped example: four identical custom plants, one without `x0`, σ stated.
        let example = include_str!("../../../examples/custom-plant/topology.toml");
        let f = analyze(&load(example));
        let v = only(&f);
        assert!(v.result.starts_with("Theorem 1") && v.holds, "{v:?}");
        assert!(
            f.lines
                .iter()
                .any(|l| l.starts_with("nodes 1–4: custom agent") && l.contains("σ = 1")),
            "{:?}",
            f.lines
        );
        // Without `sigma`: iOFP not established, and the message says what to add.
        let f = analyze(&load(&example.replace(", sigma = 1.0", "")));
        let v = only(&f);
        assert!(!v.holds, "{v:?}");
        assert_eq!(v.failing.len(), 1, "{v:?}");
        assert!(v.failing[0].contains("add `sigma = <σ>`"), "{v:?}");
        // σ is used: static unit gains on this ring (λ2 = 0.5) hold with σ = 0.25 and fail
        // with σ = 1.
        let static_gain = example.replace(
            "controller = { mode = \"full\", gamma = 1.0 }",
            "controller = { mode = \"internal-model\", gain = 1.0 }",
        );
        let f = analyze(&load(&static_gain.replace("sigma = 1.0", "sigma = 0.25")));
        assert!(f.all_hold(), "{:?}", f.verdicts);
        let f = analyze(&load(&static_gain));
        assert!(
            only(&f)
                .failing
                .iter()
                .any(|s| s.contains("λ2 = 0.500000 < σ = 1")),
            "{:?}",
            f.verdicts
        );
        // Different params make different plants.
        let f = analyze(&load(&example.replacen("eps = 0.08", "eps = 0.09", 1)));
        assert!(
            only(&f).failing.iter().any(|s| s.contains("plants differ")),
            "{:?}",
            f.verdicts
        );
    }

    #[test]
    fn theory_fig3_left_prop3_holds() {
        let f = analyze(&load(include_str!("../../../topologies/fig3-left.toml")));
        let v = only(&f);
        assert!(v.result.starts_with("Prop. 3"), "{v:?}");
        assert!(v.holds, "{v:?}");
        assert!(
            f.lines
                .iter()
                .any(|l| l.contains("λ2 = 4.000000 > σ = 1: holds")),
            "{:?}",
            f.lines
        );
    }

    #[test]
    fn theory_fig3_right_prop4_holds() {
        let f = analyze(&load(include_str!("../../../topologies/fig3-right.toml")));
        let v = only(&f);
        assert!(v.result.starts_with("Prop. 4") && v.holds, "{v:?}");
        assert!(
            f.lines
                .iter()
                .any(|l| l.contains("a_ij = a") && l.contains("yes, a = 1"))
        );
    }

    #[test]
    fn theory_prop4_on_a_ring_flags_the_complete_graph() {
        // fig3-right on the 4-ring instead of the complete graph G2.
        let text = include_str!("../../../topologies/fig3-right.toml").replace(
            "  { from = 3, to = 1 },\n  { from = 4, to = 1 },\n  { from = 4, to = 2 },\n  { from = 3, to = 2 },\n  { from = 4, to = 3 },",
            "  { from = 3, to = 2 },\n  { from = 4, to = 3 },\n  { from = 1, to = 4 },",
        );
        let text = text.replace("[[edge]]\nid = 5\ndynamics = { model = \"lag\", eta0 = { uniform = [-3.0, 3.0] } }\n\n[[edge]]\nid = 6\ndynamics = { model = \"lag\", eta0 = { uniform = [-3.0, 3.0] } }\n", "");
        let t = load(&text);
        assert_eq!(t.graph.n_edges(), 4);
        let f = analyze(&t);
        let v = only(&f);
        assert!(v.result.starts_with("Prop. 4") && !v.holds, "{v:?}");
        assert!(
            v.failing.iter().any(|s| s.contains("not complete")),
            "{v:?}"
        );
        // λ2 of the 4-ring is 2 > σ = 1: the complete graph is the only failing hypothesis.
        assert_eq!(v.failing.len(), 1, "{v:?}");
    }

    #[test]
    fn theory_chua_lure_conditions_hold() {
        let lc = lure_check(&Plant::chua_default()).unwrap();
        assert!(lc.holds(), "{lc:?}");
        assert!(lc.max_eig.abs() < 1e-12 && lc.pb_error < 1e-12, "{lc:?}");
        let f = analyze(&load(include_str!("../../../topologies/chua-network.toml")));
        assert!(f.all_hold(), "{:?}", f.verdicts);
        assert!(
            f.lines
                .iter()
                .any(|l| l.contains("Lur'e form") && l.contains("PB = Cᵀ holds"))
        );
        // A P that breaks PB = Cᵀ is reported.
        let bad = Plant::Lure {
            a: vec![0.0, 1.0, -1.0, 0.0],
            b: vec![0.0, 1.0],
            c: vec![0.0, 1.0],
            phi: crate::models::Nonlinearity::Cubic { c3: 1.0, c1: -1.0 },
            p: Some(vec![2.0, 0.0, 0.0, 2.0]),
        };
        let lc = lure_check(&bad).unwrap();
        assert!(lc.lmi_holds && !lc.pb_holds && (lc.pb_error - 1.0).abs() < 1e-12);
    }

    #[test]
    fn theory_lure_example_holds() {
        let f = analyze(&load(include_str!("../../../topologies/lure-example.toml")));
        assert!(f.all_hold(), "{:?}", f.verdicts);
        assert!(only(&f).result.starts_with("Theorem 1"));
    }

    #[test]
    fn theory_reduced_forms_and_baselines() {
        let check = |text: &str, result: &str, holds: bool, needle: &str| {
            let f = analyze(&load(text));
            let v = only(&f);
            assert!(v.result.starts_with(result), "{v:?}");
            assert_eq!(v.holds, holds, "{v:?}");
            assert!(
                v.failing.iter().any(|s| s.contains(needle)) || needle.is_empty(),
                "{v:?}"
            );
        };
        let t = |name: &str| match name {
            "adaptive" => include_str!("../../../topologies/baseline-adaptive.toml"),
            "im" => include_str!("../../../topologies/baseline-internal-model.toml"),
            "none" => include_str!("../../../topologies/baseline-no-control.toml"),
            "remark1" => include_str!("../../../topologies/remark1.toml"),
            "cor1" => include_str!("../../../topologies/cor1.toml"),
            "cor2" => include_str!("../../../topologies/cor2.toml"),
            _ => unreachable!(),
        };
        check(
            t("adaptive"),
            "Theorem 1, adaptive form",
            false,
            "internal model missing",
        );
        check(
            t("im"),
            "Theorem 1, internal model",
            false,
            "λ2 = 0.398860 < σ = 1",
        );
        check(t("none"), "no coupling", false, "do not interact");
        check(t("remark1"), "Remark 1", false, "[Bai13]");
        check(t("cor1"), "Cor. 1", true, "");
        check(t("cor2"), "Cor. 2", true, "");
    }

    #[test]
    fn theory_static_gain_scales_lambda2() {
        // G2 (λ2 = 4) with plain edges and u_i = g ρ_i: holds iff 4g > σ = 1.
        let g2 = include_str!("../../../topologies/fig3-left.toml")
            .replace("[edge_defaults]", "[unused]")
            .lines()
            .filter(|l| {
                !l.starts_with("dynamics =")
                    && !l.starts_with("[[edge]]")
                    && !l.starts_with("id = ")
            })
            .collect::<Vec<_>>()
            .join("\n");
        let with_gain = |g: &str| {
            let text = g2.replace("[unused]\n", "").replace(
                "[node_defaults]\n",
                &format!("[node_defaults]\ncontroller = {{ mode = \"static\", gain = {g} }}\n"),
            );
            analyze(&load(&text))
        };
        let f = with_gain("0.5");
        assert!(f.all_hold(), "{:?}", f.verdicts);
        assert!(
            only(&f).result.contains("u_i = 0.5·ρ_i"),
            "{:?}",
            f.verdicts
        );
        assert!(
            f.lines
                .iter()
                .any(|l| l.contains("gain·λ2 = 0.5 × 4.000000 = 2.000000 > σ = 1: holds")),
            "{:?}",
            f.lines
        );
        let f = with_gain("0.2");
        assert!(!f.all_hold());
        assert!(
            only(&f).failing[0].contains("0.800000 < σ = 1"),
            "{:?}",
            f.verdicts
        );
    }

    #[test]
    fn theory_unverifiable_plants() {
        let lure = include_str!("../../../topologies/lure-example.toml");
        let no_p = lure.replace(
            ", p = [[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
            "",
        );
        let f = analyze(&load(&no_p));
        assert!(!f.all_hold());
        assert!(
            only(&f).failing[0].contains("no storage matrix P"),
            "{:?}",
            f.verdicts
        );
        // φ(τ) = -τ³: σ = ∞, not iOFP, and no boundedness from the ISS argument.
        let cubic = no_p.replace(
            "phi = { kind = \"piecewise-linear\", slopes = [-1.5, 2.0], breakpoints = [1.0] }",
            "phi = { kind = \"cubic\", c3 = -1.0, c1 = 0.0 }",
        );
        let f = analyze(&load(&cubic));
        assert!(f.lines.iter().any(|l| l.contains("σ = ∞")), "{:?}", f.lines);
        assert!(only(&f).failing.iter().any(|s| s.contains("not iOFP")));
        assert!(
            f.warnings.iter().any(|w| w.contains("bounded solutions")),
            "{:?}",
            f.warnings
        );
        assert!(f.run_warnings().len() > f.warnings.len());
    }

    #[test]
    fn theory_number_formats() {
        assert_eq!(num(1.0), "1");
        assert_eq!(num(-0.0), "0");
        assert_eq!(num(8.0 / 7.0), "1.142857");
        assert_eq!(num(2.2e-16), "2.2e-16");
        assert_eq!(id_list(&[0, 1, 2, 3]), "1–4");
        assert_eq!(id_list(&[0, 1, 3]), "1, 2, 4");
        assert_eq!(nodes(&[2]), "node 3");
        assert_eq!(show_matrix(&[1.0, 0.0, 0.0, 2.0]), "diag(1, 2)");
    }
}
