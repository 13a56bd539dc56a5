//! The typed theory on the paper's scenarios: one [`Verdict`] per scenario, failing
//! hypotheses with their numbers. (The wording is tested in `runner/src/check.rs`.)

use super::*;
use crate::models::{ControllerMode, Nonlinearity, Plant};
use crate::topology::parse;

fn load(text: &str) -> Topology {
    parse(text, "test.toml", None).unwrap_or_else(|e| panic!("{e}"))
}

fn scenario(name: &str) -> &'static str {
    match name {
        "fig2-left" => include_str!("../../../../topologies/fig2-left.toml"),
        "fig2-right" => include_str!("../../../../topologies/fig2-right.toml"),
        "fig3-left" => include_str!("../../../../topologies/fig3-left.toml"),
        "fig3-right" => include_str!("../../../../topologies/fig3-right.toml"),
        "baseline-static" => include_str!("../../../../topologies/baseline-static.toml"),
        "baseline-static-undisturbed" => {
            include_str!("../../../../topologies/baseline-static-undisturbed.toml")
        }
        "baseline-adaptive" => include_str!("../../../../topologies/baseline-adaptive.toml"),
        "baseline-internal-model" => {
            include_str!("../../../../topologies/baseline-internal-model.toml")
        }
        "baseline-no-control" => include_str!("../../../../topologies/baseline-no-control.toml"),
        "remark1" => include_str!("../../../../topologies/remark1.toml"),
        "cor1" => include_str!("../../../../topologies/cor1.toml"),
        "cor2" => include_str!("../../../../topologies/cor2.toml"),
        "chua-network" => include_str!("../../../../topologies/chua-network.toml"),
        "lure-example" => include_str!("../../../../topologies/lure-example.toml"),
        "custom-plant" => include_str!("../../../../examples/custom-plant/topology.toml"),
        _ => unreachable!("{name}"),
    }
}

fn failing(a: &Analysis) -> Vec<&Hypothesis> {
    a.verdict.failing().collect()
}

/// λ2 of G1 (paper §V: 0.4 rounded).
const G1_LAMBDA2: f64 = 0.398_860;

#[test]
fn theory_verdict_per_paper_scenario() {
    use Covering::*;
    let theorem1_full = Theorem1 {
        form: Form::Full,
        every_node: true,
    };
    let cases = [
        ("fig2-left", theorem1_full, true),
        (
            "fig2-right",
            Theorem2 {
                form: Form::Full,
                every_edge: true,
            },
            true,
        ),
        ("fig3-left", Prop1, true),
        ("fig3-right", Prop2, true),
        ("cor1", Cor1, true),
        ("cor2", Cor2, true),
        ("chua-network", theorem1_full, true),
        ("lure-example", theorem1_full, true),
        ("custom-plant", theorem1_full, true),
        (
            "baseline-static",
            Theorem1 {
                form: Form::Static(Gain::Unit),
                every_node: true,
            },
            false,
        ),
        (
            "baseline-adaptive",
            Theorem1 {
                form: Form::Adaptive,
                every_node: true,
            },
            false,
        ),
        (
            "baseline-internal-model",
            Theorem1 {
                form: Form::InternalModel(Gain::Unit),
                every_node: true,
            },
            false,
        ),
        ("remark1", Remark1, false),
    ];
    for (name, covering, holds) in cases {
        let t = load(scenario(name));
        let a = analyze(&t);
        assert_eq!(a.verdict.coverage, Coverage::Covered(covering), "{name}");
        assert_eq!(a.verdict.holds(), holds, "{name}: {:?}", failing(&a));
        assert_eq!(a.all_hold(), holds, "{name}");
        assert_eq!(a.verdict.failing().next().is_none(), holds, "{name}");
        // The structural classification alone gives the same result (metrics uses it).
        assert_eq!(classify(&t), a.verdict.coverage, "{name}");
    }
    let a = analyze(&load(scenario("baseline-no-control")));
    assert_eq!(
        a.verdict.coverage,
        Coverage::NotCovered(NotCovered::NoCoupling)
    );
    assert!(!a.verdict.holds() && !a.verdict.covered());
    assert!(a.verdict.hypotheses.is_empty());
}

#[test]
fn theory_lyapunov_function_follows_the_verdict() {
    let lyapunov = |text: &str| classify(&load(text)).lyapunov();
    assert_eq!(
        lyapunov(scenario("fig2-left")),
        Some(LyapunovFunction::Theorem1)
    );
    assert_eq!(
        lyapunov(scenario("fig2-right")),
        Some(LyapunovFunction::Theorem2)
    );
    for name in ["fig3-left", "fig3-right", "baseline-adaptive", "remark1"] {
        assert_eq!(lyapunov(scenario(name)), None, "{name}");
    }
    // One node `adaptive` among `full` ones: still Theorem 1's full form, but V has no
    // ξ term for that node, so no Lyapunov function is evaluated.
    let mixed = scenario("fig2-left").replace(
        "[[node]]\nid = 3\n",
        "[[node]]\nid = 3\ncontroller = { mode = \"adaptive\", gamma = 1.0 }\n",
    );
    let a = analyze(&load(&mixed));
    assert_eq!(
        a.verdict.coverage,
        Coverage::Covered(Covering::Theorem1 {
            form: Form::FullAndAdaptive,
            every_node: true
        })
    );
    assert_eq!(a.verdict.coverage.lyapunov(), None);
    // A plain edge among Theorem 2's controllers: not every edge carries eq. (ContrAtEdge).
    let plain = format!(
        "{}\n[[edge]]\nid = 2\ncontroller = {{ mode = \"none\" }}\n",
        scenario("fig2-right")
    );
    let a = analyze(&load(&plain));
    assert_eq!(
        a.verdict.coverage,
        Coverage::Covered(Covering::Theorem2 {
            form: Form::Full,
            every_edge: false
        })
    );
    assert_eq!(a.verdict.coverage.lyapunov(), None);
    assert_eq!(
        failing(&a),
        [&Hypothesis::EdgeControllers { missing: vec![1] }]
    );
}

#[test]
fn theory_g1_static_fails_with_its_numbers() {
    let a = analyze(&load(scenario("baseline-static")));
    let f = failing(&a);
    assert_eq!(f.len(), 2, "{f:?}");
    assert_eq!(
        f[0],
        &Hypothesis::NodeInternalModels {
            missing: vec![0, 1, 2, 3],
            modes: vec![ControllerMode::Static],
        }
    );
    let Hypothesis::StrongCoupling(s) = f[1] else {
        panic!("{f:?}")
    };
    assert_eq!(s.status(), Status::Fails);
    assert_eq!((s.gain, s.sigma), (1.0, Some(1.0)));
    assert!((s.lambda2 - G1_LAMBDA2).abs() < 1e-6, "{s:?}");
    assert_eq!(s.members, Some(Members::Nodes(vec![0, 1, 2, 3])));
    assert!(!s.partial);
    // The facts carry the same numbers, and H of Lemma 3 (5 edges × m = 6).
    assert!((a.facts.lambda2 - G1_LAMBDA2).abs() < 1e-6);
    assert_eq!(a.facts.sigma, Some(1.0));
    let Some(HMatrix::Computed(h)) = &a.facts.h else {
        panic!("{:?}", a.facts.h)
    };
    assert_eq!((h.nrows(), h.ncols()), (5, 6));
    // The undisturbed variant fails only the strong coupling condition.
    let a = analyze(&load(scenario("baseline-static-undisturbed")));
    let f = failing(&a);
    assert!(matches!(f[..], [Hypothesis::StrongCoupling(_)]), "{:?}", f);
    assert!(a.facts.h.is_none() && a.facts.exosystems.is_empty());
}

#[test]
fn theory_fig2_right_does_not_need_strong_coupling() {
    let a = analyze(&load(scenario("fig2-right")));
    assert!(a.verdict.holds());
    // λ2 < σ, but Theorem 2's adaptive law does not need it: no such hypothesis.
    assert_eq!(a.verdict.strong_coupling(), None);
    assert!(a.facts.lambda2 < 1.0 && a.facts.sigma == Some(1.0));
    assert!(a.warnings.is_empty());
}

#[test]
fn theory_fig3_hypotheses_hold_with_their_numbers() {
    let a = analyze(&load(scenario("fig3-left")));
    let s = a.verdict.strong_coupling().expect("Prop. 1 needs λ2 > σ");
    assert_eq!(s.status(), Status::Holds);
    assert!(
        (s.lambda2 - 4.0).abs() < 1e-12 && s.sigma == Some(1.0),
        "{s:?}"
    );
    assert!(a.facts.complete_graph.is_none());
    let a = analyze(&load(scenario("fig3-right")));
    assert_eq!(a.facts.complete_graph, Some(Some(1.0)));
    assert!(
        a.verdict
            .hypotheses
            .contains(&Hypothesis::CompleteGraph { weight: Some(1.0) })
    );
}

#[test]
fn theory_prop4_on_a_ring_fails_only_the_complete_graph() {
    // fig3-right on the 4-ring instead of the complete graph G2.
    let text = scenario("fig3-right").replace(
        "  { from = 3, to = 1 },\n  { from = 4, to = 1 },\n  { from = 4, to = 2 },\n  { from = 3, to = 2 },\n  { from = 4, to = 3 },",
        "  { from = 3, to = 2 },\n  { from = 4, to = 3 },\n  { from = 1, to = 4 },",
    );
    let text = text.replace("[[edge]]\nid = 5\ndynamics = { model = \"lag\", eta0 = { uniform = [-3.0, 3.0] } }\n\n[[edge]]\nid = 6\ndynamics = { model = \"lag\", eta0 = { uniform = [-3.0, 3.0] } }\n", "");
    let t = load(&text);
    assert_eq!(t.graph.n_edges(), 4);
    let a = analyze(&t);
    assert_eq!(a.verdict.coverage, Coverage::Covered(Covering::Prop2));
    // λ2 of the 4-ring is 2 > σ = 1: the complete graph is the only failing hypothesis.
    assert_eq!(failing(&a), [&Hypothesis::CompleteGraph { weight: None }]);
    assert_eq!(a.facts.complete_graph, Some(None));
}

#[test]
fn theory_custom_plants_use_the_stated_sigma() {
    let example = scenario("custom-plant");
    let a = analyze(&load(example));
    assert_eq!(a.facts.sigma, Some(1.0));
    assert!(matches!(
        &a.facts.plants[..],
        [PlantGroup { nodes, model: PlantModel::Custom { sigma: Some(1.0), .. } }] if nodes == &[0, 1, 2, 3]
    ));
    // Without `sigma`: iOFP is unknown, not failed.
    let a = analyze(&load(&example.replace(", sigma = 1.0", "")));
    let f = failing(&a);
    assert_eq!(
        f,
        [&Hypothesis::StatedSigma {
            nodes: vec![0, 1, 2, 3],
            sigma: None
        }]
    );
    assert_eq!(f[0].status(), Status::Unknown);
    assert!(!a.verdict.holds());
    // σ is used: static unit gains on this ring (λ2 = 0.5) hold with σ = 0.25 and fail
    // with σ = 1.
    let static_gain = example.replace(
        "controller = { mode = \"full\", gamma = 1.0 }",
        "controller = { mode = \"internal-model\", gain = 1.0 }",
    );
    let a = analyze(&load(&static_gain.replace("sigma = 1.0", "sigma = 0.25")));
    assert!(a.verdict.holds(), "{:?}", failing(&a));
    let a = analyze(&load(&static_gain));
    let Some(s) = a.verdict.strong_coupling() else {
        panic!()
    };
    assert_eq!(s.status(), Status::Fails);
    assert!(
        (s.lambda2 - 0.5).abs() < 1e-12 && s.sigma == Some(1.0),
        "{s:?}"
    );
    // Without `sigma` the strong coupling condition cannot be decided.
    let a = analyze(&load(&static_gain.replace(", sigma = 1.0", "")));
    assert_eq!(
        a.verdict.strong_coupling().map(StrongCoupling::status),
        Some(Status::Unknown)
    );
    // Different params make different plants.
    let a = analyze(&load(&example.replacen("eps = 0.08", "eps = 0.09", 1)));
    let identical = Hypothesis::IdenticalPlants {
        models: 2,
        built_in: 0,
    };
    assert_eq!(failing(&a), [&identical]);
    // Two custom plants cannot be compared: unknown, not a failure.
    assert_eq!(identical.status(), Status::Unknown);
    let two_built_in = Hypothesis::IdenticalPlants {
        models: 3,
        built_in: 2,
    };
    assert_eq!(two_built_in.status(), Status::Fails);
}

#[test]
fn theory_chua_lure_conditions_hold() {
    let lc = lure_check(&Plant::chua_default()).unwrap();
    assert!(lc.holds(), "{lc:?}");
    assert!(lc.max_eig.abs() < 1e-12 && lc.pb_error < 1e-12, "{lc:?}");
    let a = analyze(&load(scenario("chua-network")));
    assert!(a.all_hold(), "{:?}", failing(&a));
    // A P that breaks PB = Cᵀ is reported with its numbers.
    let bad = Plant::lure(
        vec![0.0, 1.0, -1.0, 0.0],
        vec![0.0, 1.0],
        vec![0.0, 1.0],
        Nonlinearity::Cubic { c3: 1.0, c1: -1.0 },
        Some(vec![2.0, 0.0, 0.0, 2.0]),
    );
    let lc = lure_check(&bad).unwrap();
    assert!(lc.lmi_holds && !lc.pb_holds && (lc.pb_error - 1.0).abs() < 1e-12);
}

#[test]
fn theory_reduced_forms_and_baselines_fail_what_they_lack() {
    let a = analyze(&load(scenario("baseline-adaptive")));
    assert!(matches!(
        failing(&a)[..],
        [Hypothesis::NodeInternalModels { missing, modes }]
            if missing == &[0, 1, 2, 3] && modes == &[ControllerMode::Adaptive]
    ));
    let a = analyze(&load(scenario("baseline-internal-model")));
    assert!(matches!(
        failing(&a)[..],
        [Hypothesis::StrongCoupling(StrongCoupling {
            gain: 1.0,
            sigma: Some(1.0),
            ..
        })]
    ));
    let a = analyze(&load(scenario("remark1")));
    assert_eq!(
        failing(&a),
        [&Hypothesis::NoDisturbances {
            disturbed: vec![0, 1, 2, 3]
        }]
    );
    // Without disturbances and with a node whose γ differs, the symmetry fails on the
    // node's edges (node 2: edges 1–3 of G1).
    let undisturbed = scenario("remark1")
        .lines()
        .filter(|l| !l.starts_with("exosystem ="))
        .collect::<Vec<_>>()
        .join("\n")
        .replace(", internal_model = true", "")
        .replace(
            "[[node]]\nid = 2\n",
            "[[node]]\nid = 2\ncontroller = { mode = \"edge-wise-adaptive\", gamma = 2.0 }\n",
        );
    let a = analyze(&load(&undisturbed));
    assert_eq!(
        failing(&a),
        [&Hypothesis::Symmetry {
            asymmetric: vec![0, 1, 2]
        }]
    );
}

#[test]
fn theory_static_gain_scales_lambda2() {
    // G2 (λ2 = 4) with plain edges and u_i = g ρ_i: holds iff 4g > σ = 1.
    let g2 = scenario("fig3-left")
        .replace("[edge_defaults]", "[unused]")
        .lines()
        .filter(|l| {
            !l.starts_with("dynamics =") && !l.starts_with("[[edge]]") && !l.starts_with("id = ")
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
    let a = with_gain("0.5");
    assert!(a.all_hold(), "{:?}", failing(&a));
    assert_eq!(
        a.verdict.coverage,
        Coverage::Covered(Covering::Theorem1 {
            form: Form::Static(Gain::Uniform(0.5)),
            every_node: true
        })
    );
    let s = a.verdict.strong_coupling().unwrap();
    assert_eq!(s.gain, 0.5);
    assert!((s.lhs() - 2.0).abs() < 1e-12, "{s:?}");
    let a = with_gain("0.2");
    let Some(Hypothesis::StrongCoupling(s)) = a.verdict.failing().next() else {
        panic!("{:?}", failing(&a))
    };
    assert_eq!(s.status(), Status::Fails);
    assert!((s.lhs() - 0.8).abs() < 1e-12, "{s:?}");
}

#[test]
fn theory_unverifiable_plants_are_unknown_or_failing() {
    let lure = scenario("lure-example");
    let no_p = lure.replace(
        ", p = [[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
        "",
    );
    let a = analyze(&load(&no_p));
    let f = failing(&a);
    assert!(
        matches!(f[..], [Hypothesis::LureConditions { check: None, .. }]),
        "{f:?}"
    );
    assert_eq!(f[0].status(), Status::Unknown);
    // φ(τ) = -τ³: σ = ∞, not iOFP, and no boundedness from the ISS argument.
    let cubic = no_p.replace(
        "phi = { kind = \"piecewise-linear\", slopes = [-1.5, 2.0], breakpoints = [1.0] }",
        "phi = { kind = \"cubic\", c3 = -1.0, c1 = 0.0 }",
    );
    let a = analyze(&load(&cubic));
    assert!(
        failing(&a).iter().any(|h| matches!(
            h,
            Hypothesis::FiniteSigma { sigma, .. } if sigma.is_infinite()
        )),
        "{:?}",
        failing(&a)
    );
    assert_eq!(
        a.warnings,
        [Warning::BoundednessNotGuaranteed {
            nodes: (0..a.facts.nodes).collect()
        }]
    );
}
