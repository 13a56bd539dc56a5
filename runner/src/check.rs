//! `coordinator check`: words what [`cosync_core::theory::analyze`] finds about a topology —
//! graph, σ, strong coupling, exosystems, Lur'e conditions, H — and which result of the paper
//! (Theorem 1/2, Prop. 1/2, Cor. 1/2, Remark 1) covers its controllers. Runs nothing. The
//! theory returns typed values; every sentence of the report is written here, and
//! [`run_warnings`] gives `coordinator run` the same sentences. [`crate::api::check`] puts the
//! report together.

use cosync_core::models::{ControllerMode, Exosystem, Plant};
use cosync_core::theory::{
    Analysis, Coverage, Covering, EdgeKind, Facts, Form, Gain, HMatrix, Hypothesis, Members,
    NodeCtl, NodeLawProblem, NotCovered, PlantModel, Status, StrongCoupling, Verdict, Warning,
};

/// Most edges `check` lists of a generated graph (summary.json lists them all).
const MAX_LISTED_EDGES: usize = 2000;

/// A generated graph's lines: how it was drawn, then every edge as `g: from–to` (with its
/// weight when drawn), several per line, numbered as `[[edge]] id` numbers them.
pub(crate) fn generated_lines(t: &cosync_core::topology::Topology) -> Vec<String> {
    use cosync_core::topology::GeneratedWeight;
    let Some(generated) = &t.generated else {
        return Vec::new();
    };
    let mut lines = vec![format!("generated: {}", generated.describe())];
    let weighted = matches!(generated.weight, GeneratedWeight::Uniform { .. });
    let items: Vec<String> = t
        .graph
        .edges
        .iter()
        .take(MAX_LISTED_EDGES)
        .enumerate()
        .map(|(g, e)| {
            let w = if weighted {
                format!(" ({})", num(e.weight))
            } else {
                String::new()
            };
            format!("{}: {}–{}{w}", g + 1, e.i + 1, e.j + 1)
        })
        .collect();
    lines.push(format!(
        "its {} edges (number: from–to{}):",
        t.graph.edges.len(),
        if weighted { " (weight)" } else { "" }
    ));
    let mut line = String::new();
    for item in items {
        if !line.is_empty() && line.len() + item.len() > 96 {
            lines.push(format!("  {line},"));
            line.clear();
        }
        if !line.is_empty() {
            line.push_str(", ");
        }
        line.push_str(&item);
    }
    let rest = t.graph.edges.len().saturating_sub(MAX_LISTED_EDGES);
    if rest > 0 {
        line = format!("{line}, … and {rest} more (summary.json's `graph.edges` lists every edge)");
    }
    lines.push(format!("  {line}"));
    lines
}

/// Puts `lines` (indented as facts) after the report's `graph:` fact line.
pub(crate) fn insert_after_graph_line(report: &mut String, lines: &[String]) {
    if lines.is_empty() {
        return;
    }
    let at = report
        .find("\n  graph: ")
        .and_then(|i| report[i + 1..].find('\n').map(|j| i + 1 + j + 1))
        .unwrap_or(report.len());
    let text: String = lines.iter().map(|l| format!("  {l}\n")).collect();
    report.insert_str(at, &text);
}

/// [`theory::analyze`], with FMU plants whose archives hold the same bytes taken as one plant
/// (feature `fmi`: the core reads no files, so it compares FMU plants by their paths).
pub fn analyze(topology: &cosync_core::topology::Topology) -> Analysis {
    #[cfg(feature = "fmi")]
    if let Some(view) = crate::check_fmu::same_archives_as_one(topology) {
        return cosync_core::theory::analyze(&view);
    }
    cosync_core::theory::analyze(topology)
}

/// What a run should warn about: every failing hypothesis of the covering result (or why
/// no result covers), then the warnings.
pub fn run_warnings(a: &Analysis) -> Vec<String> {
    let result = result_name(&a.verdict.coverage);
    let mut out: Vec<String> = labels(&a.verdict)
        .into_iter()
        .zip(reasons(&a.verdict))
        .map(|(label, f)| match label {
            "cannot tell" => {
                format!("{result}: cannot tell: {f}; synchronization is not guaranteed")
            }
            _ => format!("{result}: {f}; synchronization is not guaranteed"),
        })
        .collect();
    out.extend(a.warnings.iter().map(warning));
    out
}

/// One hypothesis of the covering result as a value: what it is (its variant's name,
/// `StrongCoupling`), whether it holds, and the report's sentence when it does not.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    pub hypothesis: String,
    pub status: Status,
    pub why: Option<String>,
}

/// The verdict as values, for code that reads it rather than prints it (the Python
/// package's `check()`): the result's name and each hypothesis, holding or not, in the
/// report's order; when no result covers, one finding `NotCovered` saying why.
pub fn findings(v: &Verdict) -> (String, Vec<Finding>) {
    let result = result_name(&v.coverage);
    let list = match &v.coverage {
        Coverage::NotCovered(why) => vec![Finding {
            hypothesis: "NotCovered".into(),
            status: Status::Fails,
            why: Some(not_covered(why)),
        }],
        Coverage::Covered(c) => v
            .hypotheses
            .iter()
            .map(|h| {
                let debug = format!("{h:?}");
                let name = debug
                    .split(|ch: char| !ch.is_alphanumeric())
                    .next()
                    .unwrap_or_default()
                    .to_string();
                Finding {
                    hypothesis: name,
                    status: h.status(),
                    why: (h.status() != Status::Holds).then(|| failing(h, *c)),
                }
            })
            .collect(),
    };
    (result, list)
}

/// The report: facts, then the verdict, then warnings.
/// The report of `coordinator check` for the topology `name`.
pub fn render(name: &str, a: &Analysis) -> String {
    let mut out = format!("{name}\n");
    for line in fact_lines(&a.facts, &a.verdict) {
        out.push_str(&format!("  {line}\n"));
    }
    out.push_str(&verdict_lines(&a.verdict));
    for w in &a.warnings {
        out.push_str(&format!("warning: {}\n", warning(w)));
    }
    if a.all_hold() {
        out.push_str("(bounded closed-loop solutions assumed, as in the paper)\n");
    }
    out
}

/// One verdict, worded so that it reads correctly on its own: a result whose hypotheses all
/// hold, a result with failing hypotheses (one `fails:` line each), or no result at all (one
/// `why:` line each).
fn verdict_lines(v: &Verdict) -> String {
    let reasons = reasons(v);
    let n = reasons.len();
    let result = result_name(&v.coverage);
    let mut out = match &v.coverage {
        // `not covered by the paper` says it already.
        Coverage::NotCovered(NotCovered::NoCoupling) => {
            format!("result: {result}: no result of the paper applies\n")
        }
        Coverage::NotCovered(_) => format!("result: {result}\n"),
        Coverage::Covered(_) if v.holds() => format!("result: {result}: all hypotheses hold\n"),
        Coverage::Covered(_) => format!(
            "result: {result}: not established: {n} {} not hold\n",
            if n == 1 {
                "hypothesis does"
            } else {
                "hypotheses do"
            }
        ),
    };
    for (label, h) in labels(v).iter().zip(&reasons) {
        out.push_str(&format!("  {label}: {h}\n"));
    }
    out
}

/// The label of each line of [`reasons`]: `fails` for a hypothesis that does not hold,
/// `cannot tell` for one cosync cannot decide, `why` when no result covers.
fn labels(v: &Verdict) -> Vec<&'static str> {
    match &v.coverage {
        Coverage::NotCovered(_) => vec!["why"],
        Coverage::Covered(_) => v
            .failing()
            .map(|h| match h.status() {
                Status::Unknown => "cannot tell",
                _ => "fails",
            })
            .collect(),
    }
}

/// One sentence per failing hypothesis, or why no result covers the configuration.
fn reasons(v: &Verdict) -> Vec<String> {
    match &v.coverage {
        Coverage::NotCovered(why) => vec![not_covered(why)],
        Coverage::Covered(c) => v.failing().map(|h| failing(h, *c)).collect(),
    }
}

fn not_covered(why: &NotCovered) -> String {
    match why {
        NotCovered::NoCoupling => "no node controller, edge controller or dynamic edge: u_i = 0 and the nodes do not interact".into(),
        NotCovered::CustomEdges { edges: ids } => format!(
            "{} {} a custom agent whose dynamics the theory does not know",
            edges(ids),
            is_are(ids)
        ),
        NotCovered::EquationEdges { edges: ids } => format!(
            "{} {} written as equations, whose input strict passivity (Prop. 1) the theory does not derive",
            edges(ids),
            is_are(ids)
        ),
        NotCovered::EdgeControllersAndDynamicEdges => {
            "edge controllers and dynamic edges together are not a setup of the paper".into()
        }
        NotCovered::NodeAndEdgeControllers => "node controllers and edge controllers together are not a setup of the paper (Theorem 1 or Theorem 2, not both)".into(),
        NotCovered::MixedNodeLaws => {
            "Remark 1's edge-wise adaptive law and eq. (ContrAtNode) are mixed across nodes".into()
        }
    }
}

fn warning(w: &Warning) -> String {
    match w {
        Warning::BoundednessNotGuaranteed { nodes: ids } => format!(
            "{}: φ is not eventually increasing with φ(τ) → ±∞, so the ISS argument of the paper's section on solution boundedness does not guarantee bounded solutions, which every result assumes",
            nodes(ids)
        ),
    }
}

fn is_are(ids: &[usize]) -> &'static str {
    if ids.len() == 1 { "is" } else { "are" }
}

fn has_have(ids: &[usize]) -> &'static str {
    if ids.len() == 1 { "has" } else { "have" }
}

/// The sentence of a hypothesis that fails or cannot be verified.
fn failing(h: &Hypothesis, covering: Covering) -> String {
    match h {
        Hypothesis::Connected { .. } => {
            "the graph is not connected (every result assumes it is)".into()
        }
        Hypothesis::IdenticalPlants { built_in, .. } if *built_in >= 2 => {
            "the plants differ (eq. (System) has the same f and h at every node)".into()
        }
        Hypothesis::IdenticalPlants { .. } => "the plants may differ: custom and FMU plants are compared by their command, arguments, params and FMU archive bytes, not by their equations, and these differ (eq. (System) has the same f and h at every node)".into(),
        Hypothesis::StatedSigma { nodes: ids, .. } => format!(
            "{}: custom agent without `sigma`, so iOFP (eq. (Dissipation)) is not established: add `sigma = <σ>` to the plant (what its Plant::sigma() returns)",
            nodes(ids)
        ),
        Hypothesis::FiniteSigma { nodes: ids, .. } => format!(
            "{}: φ' is unbounded below, so the plant is not iOFP (eq. (Dissipation))",
            nodes(ids)
        ),
        Hypothesis::LureConditions {
            nodes: ids,
            sigma,
            check: Some(_),
        } => format!(
            "{}: the Lur'e conditions AᵀP + PA ≤ 0, PB = Cᵀ fail for the given P, so iOFP with σ = {} is not established",
            nodes(ids),
            num(*sigma)
        ),
        Hypothesis::LureConditions {
            nodes: ids,
            sigma,
            check: None,
        } => format!(
            "{}: no storage matrix P given, so iOFP with σ = {} (AᵀP + PA ≤ 0, PB = Cᵀ) is not verified",
            nodes(ids),
            num(*sigma)
        ),
        Hypothesis::ExosystemDissipative { nodes: ids, .. } => format!(
            "{}: the exosystem violates S + Sᵀ ≤ 0 (eq. (Exosystem_Dissipation))",
            nodes(ids)
        ),
        Hypothesis::StrongCoupling(s) => strong_failing(s),
        Hypothesis::NodeControllers { missing } => match covering {
            Covering::Remark1 => format!("{} {} no controller", nodes(missing), has_have(missing)),
            _ => format!(
                "{} {} no controller (Theorem 1 puts eq. (ContrAtNode) at every node)",
                nodes(missing),
                has_have(missing)
            ),
        },
        Hypothesis::EdgeControllers { missing } => format!(
            "{} {} no controller (Theorem 2 puts eq. (ContrAtEdge) on every edge, u = -(B ⊗ I)v)",
            edges(missing),
            has_have(missing)
        ),
        Hypothesis::NodeInternalModels { missing, modes } => format!(
            "internal model missing: {} {} disturbed but mode {} has no ξ_i (eq. (ContrAtNode_IntModel)); without it the disturbances are not rejected",
            nodes(missing),
            is_are(missing),
            modes
                .iter()
                .map(|m| format!("`{}`", m.name()))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Hypothesis::EdgeInternalModels { disturbed, missing } => format!(
            "internal model missing: {} {} disturbed but {} carry no ζ_g (eq. (ContrAtEdge_IntModel)), so v = Hw cannot be generated",
            nodes(disturbed),
            is_are(disturbed),
            edges(missing)
        ),
        Hypothesis::DynamicEdges { plain } => format!(
            "{} {} not dynamic (u_i = -Σ_g b_ig v_g over every edge)",
            edges(plain),
            is_are(plain)
        ),
        Hypothesis::PassiveAdaptiveEdges { negative } => format!(
            "{}: κ_g(0) < 0, so v_g = v_1g + κ_g ϱ_g need not be input strictly passive",
            edges(negative)
        ),
        Hypothesis::DisturbancesForNodeModels { .. } => "node controllers with dynamic edges and no disturbance: Prop. 1 / Cor. 1 have none, and Prop. 2 / Cor. 2 only node internal models".into(),
        Hypothesis::Prop2NodeLaw { nodes: ids, problem } => {
            let problem = match problem {
                NodeLawProblem::StaticTerm { gain } => format!(
                    "gain {} ≠ 0, but eq. (PhysicalLink_Contr_Disturbance) has no static term (u_i = -R_i ξ_i - Σ_g b_ig v_g)",
                    num(*gain)
                ),
                NodeLawProblem::MissingInternalModel => "internal model missing: disturbed, but no node internal model (mode `internal-model`, gain 0)".into(),
                NodeLawProblem::OtherMode { mode } => format!(
                    "mode `{}` is not Prop. 2's node internal model (mode `internal-model`, gain 0)",
                    mode.name()
                ),
                NodeLawProblem::EdgeWise => {
                    "Remark 1's edge-wise adaptive law is not Prop. 2's node internal model".into()
                }
            };
            format!("{}: {problem}", nodes(ids))
        }
        Hypothesis::CompleteGraph { .. } => "the graph is not complete with a_ij = a for all i ≠ j (Prop. 2's assumption, needed for ρ = -aN(Π ⊗ I)y)".into(),
        Hypothesis::Symmetry { asymmetric } => format!(
            "the symmetry condition γ_ij = γ_ji, k_ij(0) = k_ji(0) (eq. (ContrAtNode_SymmetryCondition)) fails on {}",
            edges(asymmetric)
        ),
        Hypothesis::EdgeWiseInternalModels { missing } => format!(
            "internal model missing: {} {} disturbed",
            nodes(missing),
            is_are(missing)
        ),
        Hypothesis::NoDisturbances { disturbed } => format!(
            "disturbances at {}: no result covers edge-wise adaptive gains with local internal models ([Bai13] also exchanges internal-model states, Remark 1)",
            nodes(disturbed)
        ),
    }
}

/// `λ2 = 0.398860 < σ = 1` (with the gain factor when it is not 1); `None` when σ is unknown.
fn strong_comparison(s: &StrongCoupling) -> Option<String> {
    let sigma = s.sigma?;
    let lhs = s.lhs();
    let name = if s.gain == 1.0 {
        format!("λ2 = {:.6}", s.lambda2)
    } else {
        format!("gain·λ2 = {} × {:.6} = {:.6}", num(s.gain), s.lambda2, lhs)
    };
    let cmp = if lhs > sigma {
        ">"
    } else if lhs == sigma {
        "="
    } else {
        "<"
    };
    Some(format!("{name} {cmp} σ = {}", num(sigma)))
}

const SIGMA_UNKNOWN: &str =
    "σ unknown (a custom plant without `sigma`), so λ2 > σ cannot be checked";

/// The comparison, or why it cannot be made.
fn strong_text(s: &StrongCoupling) -> String {
    strong_comparison(s).unwrap_or_else(|| SIGMA_UNKNOWN.into())
}

fn strong_failing(s: &StrongCoupling) -> String {
    let Some(text) = strong_comparison(s) else {
        return SIGMA_UNKNOWN.into();
    };
    let who = match &s.members {
        Some(m) if s.partial => format!("(static gains on {}) ", members(m)),
        _ => String::new(),
    };
    if s.gain == 1.0 {
        format!("strong coupling λ2 > σ {who}does not hold: {text}")
    } else {
        format!("strong coupling gain·λ2 > σ {who}does not hold: {text}")
    }
}

fn members(m: &Members) -> String {
    match m {
        Members::Nodes(ids) => nodes(ids),
        Members::Edges(ids) => edges(ids),
    }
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

fn family(form: Form, forms: &FamilyForms) -> String {
    let fill = |text: &str, gain: Gain| {
        let (gain, need) = match gain {
            Gain::Unit => (String::new(), "λ2"),
            Gain::Uniform(g) => (format!("{}·", num(g)), "gain·λ2"),
            Gain::Varying => ("gain·".to_string(), "gain·λ2"),
        };
        text.replace("{gain}", &gain).replace("{need}", need)
    };
    match form {
        Form::Adaptive => forms.adaptive.into(),
        Form::Full | Form::FullAndAdaptive => forms.full.into(),
        Form::InternalModel(g) => fill(forms.internal_model, g),
        Form::Static(g) => fill(forms.static_gain, g),
        Form::Mixed => forms.mixed.into(),
    }
}

/// The result's name as the report's `result:` line and the run's warnings give it.
fn result_name(c: &Coverage) -> String {
    match c {
        Coverage::NotCovered(NotCovered::NoCoupling) => "no coupling".into(),
        Coverage::NotCovered(_) => "not covered by the paper".into(),
        Coverage::Covered(Covering::Theorem1 { form, .. }) => family(*form, &THEOREM1_FORMS),
        Coverage::Covered(Covering::Theorem2 { form, .. }) => family(*form, &THEOREM2_FORMS),
        Coverage::Covered(Covering::Prop1) => {
            "Prop. 1 (dynamic edges, no disturbances; needs λ2 > σ)".into()
        }
        Coverage::Covered(Covering::Cor1) => {
            "Cor. 1 (adaptive dynamic edges, no disturbances)".into()
        }
        Coverage::Covered(Covering::Prop2) => {
            "Prop. 2 (dynamic edges + node internal models, complete graph; needs λ2 > σ)".into()
        }
        Coverage::Covered(Covering::Cor2) => {
            "Cor. 2 (adaptive dynamic edges + node internal models, complete graph)".into()
        }
        Coverage::Covered(Covering::Remark1) => {
            "Remark 1 (edge-wise adaptive baseline of [Bai13, Shafi14])".into()
        }
    }
}

/// The fact lines, in the report's order (the H matrix takes one line per row).
fn fact_lines(f: &Facts, v: &Verdict) -> Vec<String> {
    let mut lines = Vec::new();
    let connected = if f.components <= 1 {
        "connected".to_string()
    } else {
        format!("NOT connected ({} components)", f.components)
    };
    lines.push(format!(
        "graph: {} nodes, {} edges, {connected}; λ2 = {:.6}",
        f.nodes, f.edges, f.lambda2
    ));
    plant_lines(f, &mut lines);
    lines.push(strong_line(f, v));
    if f.disturbed.is_empty() {
        lines.push("exosystems: none (d ≡ 0)".into());
    }
    for e in &f.exosystems {
        lines.push(format!(
            "{}: exosystem {}: S + Sᵀ ≤ 0 {} (largest eigenvalue of (S + Sᵀ)/2 = {})",
            nodes(&e.nodes),
            describe_exo(&e.exosystem),
            if e.dissipative { "holds" } else { "fails" },
            num(e.max_eig)
        ));
    }
    lines.push(controllers_line(f));
    lines.push(edges_line(f));
    if let Some(weight) = f.complete_graph {
        lines.push(format!(
            "complete graph with a_ij = a (Prop. 2 / Cor. 2): {}",
            match weight {
                Some(a) => format!("yes, a = {}", num(a)),
                None => "no".into(),
            }
        ));
    }
    match &f.h {
        None => {}
        Some(HMatrix::TooLarge { max_nodes }) => lines.push(format!(
            "H = (B⁺ ⊗ I)R: not computed above {max_nodes} nodes (no edge controller with an internal model uses it)"
        )),
        Some(HMatrix::Computed(h)) => {
            lines.push(format!(
                "H = (B⁺ ⊗ I)R ({}×{}, rows H_g of eq. (ContrAtEdge); Lemma 3: B H = Π R):",
                h.nrows(),
                h.ncols()
            ));
            // q rows per edge with q outputs: row (g, c) is row c of H_g.
            let q = (h.nrows() / f.edges.max(1)).max(1);
            for r in 0..h.nrows() {
                let row: Vec<String> = h
                    .row(r)
                    .iter()
                    .map(|&v| format!("{:>8}", fixed4(v)))
                    .collect();
                if q == 1 {
                    lines.push(format!("  H_{:<3} [{} ]", r + 1, row.join("")));
                } else {
                    let label = format!("{}.{}", r / q + 1, r % q + 1);
                    lines.push(format!("  H_{label:<5} [{} ]", row.join("")));
                }
            }
        }
    }
    if let Some(s) = v.strong_coupling()
        && s.gain != 1.0
        && let Some(m) = &s.members
    {
        lines.push(format!(
            "smallest static gain {} on {}: {}: {}",
            num(s.gain),
            members(m),
            strong_text(s),
            if s.status() == Status::Holds {
                "holds"
            } else {
                "fails"
            }
        ));
    }
    lines
}

fn plant_lines(f: &Facts, lines: &mut Vec<String>) {
    for group in &f.plants {
        let who = nodes(&group.nodes);
        match &group.model {
            PlantModel::Custom {
                command,
                sigma: Some(sigma),
            } => lines.push(format!(
                "{who}: custom agent `{command}`: σ = {} (the topology's `sigma`; iOFP, eq. (Dissipation), is taken as stated, not verified)",
                num(*sigma)
            )),
            PlantModel::Custom {
                command,
                sigma: None,
            } => lines.push(format!(
                "{who}: custom agent `{command}`: σ unknown (no `sigma` in the topology)"
            )),
            PlantModel::Stated {
                plant,
                sigma: Some(sigma),
            } => lines.push(format!(
                "{who}: {}: σ = {} (the topology's `sigma`; iOFP, eq. (Dissipation), is taken as stated, not verified)",
                describe_plant(plant),
                num(*sigma)
            )),
            PlantModel::Stated { plant, sigma: None } => lines.push(format!(
                "{who}: {}: σ unknown (no `sigma` in the topology)",
                describe_plant(plant)
            )),
            PlantModel::BuiltIn {
                plant, sigma, lure, ..
            } => {
                lines.push(format!("{who}: {}: σ = {}", describe_plant(plant), num(*sigma)));
                match lure {
                    Some(lc) => lines.push(format!(
                        "{who}: Lur'e form with P = {}: max eig(AᵀP + PA) = {} ({}), ‖PB − Cᵀ‖ = {} ({})",
                        show_matrix(&plant.storage_matrix().unwrap_or_default()),
                        num(lc.max_eig),
                        if lc.lmi_holds { "≤ 0 holds" } else { "> 0 fails" },
                        num(lc.pb_error),
                        if lc.pb_holds { "PB = Cᵀ holds" } else { "PB ≠ Cᵀ fails" },
                    )),
                    None => lines.push(format!(
                        "{who}: Lur'e form without P: AᵀP + PA ≤ 0, PB = Cᵀ not checked"
                    )),
                }
            }
        }
    }
}

/// The fact line of `λ2 > σ`, saying whether the covering result needs it, so that a
/// condition that is not met never reads as a failure of a result that holds.
fn strong_line(f: &Facts, v: &Verdict) -> String {
    let unit = StrongCoupling {
        gain: 1.0,
        lambda2: f.lambda2,
        sigma: f.sigma,
        members: None,
        partial: false,
    };
    let met = unit.status() == Status::Holds;
    let tail = match (v.strong_coupling().map(|s| s.gain == 1.0), met) {
        (Some(true), true) => "holds (needed by the result below)",
        (Some(true), false) => "fails (needed by the result below)",
        (Some(false), true) => {
            "holds (the result below needs the gain-scaled condition, see the gain line)"
        }
        (Some(false), false) => {
            "not met (the result below needs the gain-scaled condition, see the gain line)"
        }
        (None, true) => "holds (not needed by the result below)",
        (None, false) => "not met, and not needed by the result below",
    };
    format!("strong coupling λ2 > σ: {}: {tail}", strong_text(&unit))
}

fn controllers_line(f: &Facts) -> String {
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, c) in f.node_controllers.iter().enumerate() {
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
    format!("node controllers: {}", parts.join("; "))
}

fn edges_line(f: &Facts) -> String {
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for (g, e) in f.edge_kinds.iter().enumerate() {
        let name = match e {
            EdgeKind::Plain => "plain".to_string(),
            EdgeKind::Controller { mode, delta, gain } => match mode {
                ControllerMode::Full | ControllerMode::Adaptive => {
                    format!("controller {} (δ = {})", mode.name(), num(*delta))
                }
                _ => format!("controller {} (gain {})", mode.name(), num(*gain)),
            },
            EdgeKind::Dynamic(model) => model.describe(),
            EdgeKind::Custom { command } => format!("custom agent `{command}`"),
        };
        push_group(&mut groups, name, g);
    }
    let parts: Vec<String> = groups
        .iter()
        .map(|(name, ids)| format!("{name} on {}", edges(ids)))
        .collect();
    format!("edges: {}", parts.join("; "))
}

fn push_group(groups: &mut Vec<(String, Vec<usize>)>, name: String, id: usize) {
    match groups.iter_mut().find(|(n, _)| *n == name) {
        Some((_, ids)) => ids.push(id),
        None => groups.push((name, vec![id])),
    }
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
use cosync_core::plants::short_number as num;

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
    p.builtin().describe()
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

#[cfg(test)]
mod tests {
    use super::*;

    fn report(text: &str) -> (String, Analysis) {
        let t =
            cosync_core::topology::parse(text, "test.toml", None).unwrap_or_else(|e| panic!("{e}"));
        let a = cosync_core::theory::analyze(&t);
        (render(&t.name, &a), a)
    }

    #[test]
    fn check_words_the_failing_hypotheses_with_their_numbers() {
        let (text, a) = report(include_str!("../../topologies/baseline-static.toml"));
        assert!(
            text.contains(
                "strong coupling λ2 > σ: λ2 = 0.398860 < σ = 1: fails (needed by the result below)"
            ),
            "{text}"
        );
        assert!(text.contains("H = (B⁺ ⊗ I)R (5×6"), "{text}");
        assert!(
            text.contains("result: static diffusive coupling u_i = ρ_i (Theorem 1's proof with fixed k_i; needs λ2 > σ): not established: 2 hypotheses do not hold"),
            "{text}"
        );
        assert!(
            text.contains("  fails: strong coupling λ2 > σ does not hold: λ2 = 0.398860 < σ = 1\n"),
            "{text}"
        );
        assert!(text.contains("  fails: internal model missing: nodes 1–4 are disturbed but mode `static` has no ξ_i"), "{text}");
        // The run warns with the same sentences, prefixed by the result.
        let w = run_warnings(&a);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w.iter().all(|w| w.starts_with("static diffusive coupling")
            && w.ends_with("; synchronization is not guaranteed")));
    }

    #[test]
    fn check_strong_coupling_line_says_whether_the_result_needs_it() {
        // Theorem 2's adaptive law does not need λ2 > σ: the fact line must not read as a
        // failure next to a verdict that holds.
        let (text, a) = report(include_str!("../../topologies/fig2-right.toml"));
        let line = text
            .lines()
            .find(|l| l.trim_start().starts_with("strong coupling"))
            .unwrap();
        assert!(
            line.contains("λ2 = 0.398860 < σ = 1") && line.contains("not met, and not needed"),
            "{line}"
        );
        assert!(text.contains("result: Theorem 2 (eq. (ContrAtEdge)): all hypotheses hold\n"));
        assert!(text.ends_with("(bounded closed-loop solutions assumed, as in the paper)\n"));
        assert!(run_warnings(&a).is_empty());
        let (text, _) = report(include_str!("../../topologies/fig3-left.toml"));
        assert!(
            text.contains("λ2 = 4.000000 > σ = 1: holds (needed by the result below)"),
            "{text}"
        );
        let (text, _) = report(include_str!("../../topologies/fig3-right.toml"));
        assert!(
            text.contains("complete graph with a_ij = a (Prop. 2 / Cor. 2): yes, a = 1"),
            "{text}"
        );
    }

    #[test]
    fn check_words_custom_plants_and_lure_forms() {
        let example = include_str!("../../examples/custom-plant/topology.toml");
        let (text, _) = report(example);
        assert!(
            text.contains(
                "  nodes 1–4: custom agent `custom-plant`: σ = 1 (the topology's `sigma`"
            ),
            "{text}"
        );
        let (text, a) = report(&example.replace(", sigma = 1.0", ""));
        assert!(
            text.contains("σ unknown (no `sigma` in the topology)"),
            "{text}"
        );
        assert!(text.contains("add `sigma = <σ>`"), "{text}");
        assert_eq!(run_warnings(&a).len(), 1);
        let (text, _) = report(include_str!("../../topologies/chua-network.toml"));
        assert!(
            text.contains("Lur'e form with P = diag(") && text.contains("(PB = Cᵀ holds)"),
            "{text}"
        );
    }

    #[test]
    fn check_words_gain_scaled_strong_coupling_and_no_coupling() {
        let g2 = include_str!("../../topologies/fig3-left.toml")
            .replace("[edge_defaults]", "[unused]")
            .lines()
            .filter(|l| {
                !l.starts_with("dynamics =")
                    && !l.starts_with("[[edge]]")
                    && !l.starts_with("id = ")
            })
            .collect::<Vec<_>>()
            .join("\n")
            .replace("[unused]\n", "")
            .replace(
                "[node_defaults]\n",
                "[node_defaults]\ncontroller = { mode = \"static\", gain = 0.2 }\n",
            );
        let (text, _) = report(&g2);
        assert!(
            text.contains("  smallest static gain 0.2 on nodes 1–4: gain·λ2 = 0.2 × 4.000000 = 0.800000 < σ = 1: fails\n"),
            "{text}"
        );
        assert!(
            text.contains("result: static diffusive coupling u_i = 0.2·ρ_i"),
            "{text}"
        );
        assert!(text.contains("fails: strong coupling gain·λ2 > σ does not hold: gain·λ2 = 0.2 × 4.000000 = 0.800000 < σ = 1"), "{text}");
        let (text, a) = report(include_str!("../../topologies/baseline-no-control.toml"));
        assert!(
            text.contains(
                "result: no coupling: no result of the paper applies\n  why: no node controller"
            ),
            "{text}"
        );
        assert!(run_warnings(&a)[0].starts_with("no coupling: no node controller"));
    }

    #[test]
    fn check_number_formats() {
        assert_eq!(num(1.0), "1");
        assert_eq!(num(-0.0), "0");
        assert_eq!(num(8.0 / 7.0), "1.142857");
        assert_eq!(num(2.2e-16), "2.2e-16");
        assert_eq!(num(f64::INFINITY), "∞");
        assert_eq!(id_list(&[0, 1, 2, 3]), "1–4");
        assert_eq!(id_list(&[0, 1, 3]), "1, 2, 4");
        assert_eq!(nodes(&[2]), "node 3");
        assert_eq!(show_matrix(&[1.0, 0.0, 0.0, 2.0]), "diag(1, 2)");
        assert_eq!(show_matrix(&[1.0, 0.0, 0.0, 1.0]), "I");
    }
}
