//! Topology parsing: the four paper scenarios (paper §V, docs/scenarios.md) parse to what the paper
//! says, initial states are reproducible, and malformed files are rejected with the right
//! field, line and message.

use cosync_core::graph::Edge;
use cosync_core::models::{ControllerMode, EdgeDynamics, Exosystem, Nonlinearity, Plant};
use cosync_core::plants::Builtin;
use cosync_core::plants::lure::Lure;
use cosync_core::topology::{
    EdgeSpec, NodeLaw, PlantKind, STREAM_EDGE, STREAM_EXOSYSTEM, STREAM_PLANT, Topology,
    TopologyError, parse, uniform_draws,
};

fn scenario_text(name: &str) -> String {
    let path = format!(
        "{}/../../topologies/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn scenario(name: &str) -> Topology {
    let text = scenario_text(name);
    let file = format!("topologies/{name}.toml");
    parse(&text, &file, Some("topologies")).unwrap_or_else(|e| panic!("{e}"))
}

/// Paper §V: the plant, exosystem and edge states are uniform in [-3, 3] from seed 2015.
fn draw(kind: u64, id: usize, n: usize) -> Vec<f64> {
    uniform_draws(2015, kind, id as u64, -3.0, 3.0, n)
}

fn check_paper_plants_and_simulation(t: &Topology) {
    assert_eq!(t.simulation.h, 0.01);
    assert_eq!(t.simulation.t_end, 100.0);
    assert_eq!(t.simulation.steps, 10_000);
    assert_eq!(t.simulation.record_every, 10);
    assert_eq!(t.simulation.seed, 2015);
    assert_eq!(t.simulation.stage_timeout_s, 10.0);
    assert_eq!(t.simulation.output_dir, None);
    assert_eq!(t.nodes.len(), 4);
    for (k, node) in t.nodes.iter().enumerate() {
        assert_eq!(node.plant.kind, PlantKind::BuiltIn(Plant::van_der_pol(1.0)));
        assert_eq!(node.plant.x0, draw(STREAM_PLANT, k + 1, 2));
        assert!(node.plant.x0.iter().all(|v| (-3.0..=3.0).contains(v)));
    }
}

fn check_paper_disturbances(t: &Topology) {
    for (k, node) in t.nodes.iter().enumerate() {
        let exo = node.exosystem.as_ref().expect("every node is disturbed");
        let expected = if k < 2 {
            Exosystem::constant()
        } else {
            Exosystem::harmonic(1.0)
        };
        assert_eq!(exo.model, expected, "node {}", k + 1);
        assert_eq!(exo.w0, draw(STREAM_EXOSYSTEM, k + 1, expected.m));
    }
}

/// 0.3 B̄ of paper §V, column by column.
fn g1_incidence() -> Vec<[f64; 4]> {
    vec![
        [1.0, -1.0, 0.0, 0.0],
        [0.0, 3.0, -3.0, 0.0],
        [0.0, 2.0, 0.0, -2.0],
        [0.0, 0.0, 1.0, -1.0],
        [2.0, 0.0, 0.0, -2.0],
    ]
    .into_iter()
    .map(|c| c.map(|v| 0.3 * v))
    .collect()
}

fn check_incidence(t: &Topology, columns: &[[f64; 4]]) {
    let b = t.graph.incidence();
    assert_eq!((b.nrows(), b.ncols()), (4, columns.len()));
    for (g, col) in columns.iter().enumerate() {
        for r in 0..4 {
            assert!(
                (b[(r, g)] - col[r]).abs() < 1e-12,
                "B[{r}][{g}] = {}",
                b[(r, g)]
            );
        }
    }
}

fn check_g1(t: &Topology) {
    assert_eq!(t.graph.n, 4);
    assert_eq!(t.graph.n_edges(), 5);
    assert_eq!(
        t.graph.edges[1],
        Edge {
            i: 2,
            j: 1,
            weight: 0.81
        }
    );
    check_incidence(t, &g1_incidence());
    // L = 0.09 L̄ (paper §V).
    let l_bar = [
        [5.0, -1.0, 0.0, -4.0],
        [-1.0, 14.0, -9.0, -4.0],
        [0.0, -9.0, 10.0, -1.0],
        [-4.0, -4.0, -1.0, 9.0],
    ];
    let l = t.graph.laplacian();
    for r in 0..4 {
        for c in 0..4 {
            assert!((l[(r, c)] - 0.09 * l_bar[r][c]).abs() < 1e-12);
        }
    }
}

fn check_g2(t: &Topology) {
    assert_eq!(t.graph.n, 4);
    assert_eq!(t.graph.n_edges(), 6);
    assert!(t.graph.edges.iter().all(|e| e.weight == 1.0));
    check_incidence(
        t,
        &[
            [1.0, -1.0, 0.0, 0.0],
            [1.0, 0.0, -1.0, 0.0],
            [1.0, 0.0, 0.0, -1.0],
            [0.0, 1.0, 0.0, -1.0],
            [0.0, 1.0, -1.0, 0.0],
            [0.0, 0.0, 1.0, -1.0],
        ],
    );
}

/// Paper §V: edges 1–3 (at node 1) integrators, 4–6 first-order lags, η(0) uniform.
fn check_g2_dynamic_edges(t: &Topology) {
    assert_eq!(t.edges.len(), 6);
    for (g, e) in t.edges.iter().enumerate() {
        let EdgeSpec::Dynamic { model, state0 } = e else {
            panic!("edge {} is {e:?}", g + 1)
        };
        let expected = if g < 3 {
            EdgeDynamics::Integrator
        } else {
            EdgeDynamics::Lag
        };
        assert_eq!(model.dynamics, expected, "edge {}", g + 1);
        assert_eq!(model.adaptive_delta, None);
        assert_eq!(state0, &draw(STREAM_EDGE, g + 1, 1));
        assert!(e.is_element());
    }
}

#[test]
fn fig2_left_is_theorem_1_on_g1() {
    let t = scenario("fig2-left");
    assert_eq!(t.name, "fig2-left");
    assert!(t.description.contains("Theorem 1"));
    check_paper_plants_and_simulation(&t);
    check_paper_disturbances(&t);
    check_g1(&t);
    for (k, node) in t.nodes.iter().enumerate() {
        let c = node.controller.as_ref().expect("controller at every node");
        assert_eq!(
            c.law,
            NodeLaw::Theorem1 {
                mode: ControllerMode::Full,
                gamma: 1.0,
                gain: 1.0
            }
        );
        // [ξ (m_i); k], all zero (paper §V).
        let m = if k < 2 { 1 } else { 2 };
        assert_eq!(c.state0, vec![0.0; m + 1]);
    }
    assert!(t.edges.iter().all(|e| *e == EdgeSpec::Plain));
    assert_eq!(t, scenario("fig2-left"), "parsing is deterministic");
}

#[test]
fn fig2_right_is_theorem_2_on_g1() {
    let t = scenario("fig2-right");
    check_paper_plants_and_simulation(&t);
    check_paper_disturbances(&t);
    check_g1(&t);
    assert!(t.nodes.iter().all(|n| n.controller.is_none()));
    assert_eq!(t.edges.len(), 5);
    for e in &t.edges {
        // [ζ (m = 1 + 1 + 2 + 2); κ], all zero.
        assert_eq!(
            *e,
            EdgeSpec::Controller {
                mode: ControllerMode::Full,
                delta: 1.0,
                gain: 1.0,
                state0: vec![0.0; 7]
            }
        );
    }
    // Same seed, same streams: the same plant and exosystem initial states as Fig. 2 left.
    let left = scenario("fig2-left");
    for (a, b) in t.nodes.iter().zip(&left.nodes) {
        assert_eq!(a.plant, b.plant);
        assert_eq!(a.exosystem, b.exosystem);
    }
}

#[test]
fn fig3_left_is_prop_3_on_g2() {
    let t = scenario("fig3-left");
    check_paper_plants_and_simulation(&t);
    check_g2(&t);
    assert!(
        t.nodes
            .iter()
            .all(|n| n.exosystem.is_none() && n.controller.is_none())
    );
    check_g2_dynamic_edges(&t);
    let EdgeSpec::Dynamic { model, .. } = &t.edges[1] else {
        unreachable!()
    };
    assert_eq!(model.dynamics, EdgeDynamics::Integrator, "edge 2");
}

#[test]
fn fig3_right_is_prop_4_on_g2() {
    let t = scenario("fig3-right");
    check_paper_plants_and_simulation(&t);
    check_paper_disturbances(&t);
    check_g2(&t);
    check_g2_dynamic_edges(&t);
    for (k, node) in t.nodes.iter().enumerate() {
        let c = node.controller.as_ref().unwrap();
        assert_eq!(
            c.law,
            NodeLaw::Theorem1 {
                mode: ControllerMode::InternalModel,
                gamma: 1.0,
                gain: 0.0
            }
        );
        assert_eq!(c.state0, vec![0.0; if k < 2 { 1 } else { 2 }]);
    }
    assert_eq!(t.edges, scenario("fig3-left").edges);
}

#[test]
fn incidence_form_equals_edge_list() {
    let text = scenario_text("fig2-left");
    let start = text.find("edges = [").unwrap();
    let end = start + text[start..].find("\n]\n").unwrap() + 3;
    let with_incidence = format!(
        "{}incidence = [[1, 0, 0, 0, 2], [-1, 3, 2, 0, 0], [0, -3, 0, 1, 0], [0, 0, -2, -1, -2]]\nincidence_scale = 0.3\n{}",
        &text[..start],
        &text[end..]
    );
    let a = parse(&with_incidence, "x.toml", None).unwrap();
    let b = scenario("fig2-left");
    assert_eq!(a.graph.n_edges(), 5);
    for (ea, eb) in a.graph.edges.iter().zip(&b.graph.edges) {
        assert_eq!((ea.i, ea.j), (eb.i, eb.j));
        assert!((ea.weight - eb.weight).abs() < 1e-12);
    }
    assert_eq!(a.nodes, b.nodes);
}

#[test]
fn name_defaults_to_the_file_stem() {
    let text = scenario_text("fig3-left").replace("name = \"fig3-left\"", "");
    let t = parse(&text, "some/dir/my-run.toml", None).unwrap();
    assert_eq!(t.name, "my-run");
}

// ---- other models ----------------------------------------------------------------------

const HEAD: &str = "[simulation]\nh = 0.01\nt_end = 1.0\n[graph]\nnodes = 2\nedges = [{ from = 2, to = 1, weight = 2.0 }]\n";

fn parse_ok(rest: &str) -> Topology {
    let text = format!("{HEAD}{rest}");
    parse(&text, "t.toml", Some("topologies")).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

#[test]
fn chua_defaults_and_lure_plant() {
    let t = parse_ok(
        r#"
[node_defaults]
plant = { model = "chua", x0 = [0.1, 0.2, 0.3] }
[[node]]
id = 2
plant = { model = "lure", a = [[0, 1], [-1, 0]], b = [0, 1], c = [0, 1], p = [[1, 0], [0, 1]], phi = { kind = "piecewise-linear", slopes = [-1.0, 2.0], breakpoints = [1.5] }, x0 = { uniform = [0, 1] } }
"#,
    );
    assert_eq!(
        t.nodes[0].plant.kind,
        PlantKind::BuiltIn(Plant::chua_default())
    );
    assert_eq!(t.nodes[0].plant.x0, vec![0.1, 0.2, 0.3]);
    let PlantKind::BuiltIn(Plant::Family(Builtin::Lure(Lure { a, b, c, phi, p }))) =
        &t.nodes[1].plant.kind
    else {
        panic!()
    };
    assert_eq!(a, &vec![0.0, 1.0, -1.0, 0.0]);
    assert_eq!(
        (b.as_slice(), c.as_slice()),
        ([0.0, 1.0].as_slice(), [0.0, 1.0].as_slice())
    );
    assert_eq!(
        phi,
        &Nonlinearity::PiecewiseLinear {
            slopes: vec![-1.0, 2.0],
            breakpoints: vec![1.5]
        }
    );
    assert_eq!(p.as_deref(), Some([1.0, 0.0, 0.0, 1.0].as_slice()));
    // Seed defaults to 0; node 2's stream.
    assert_eq!(
        t.nodes[1].plant.x0,
        uniform_draws(0, STREAM_PLANT, 2, 0.0, 1.0, 2)
    );
}

#[test]
fn linear_exosystem_and_edge_wise_adaptive_layout() {
    let t = parse_ok(
        r#"
[node_defaults]
plant = { model = "van-der-pol", x0 = [0, 0] }
exosystem = { model = "linear", s = [[-1, 2], [-2, -0.5]], r = [1, 1], w0 = [1, 2] }
controller = { mode = "edge-wise-adaptive", gamma = 2.0, internal_model = true, xi0 = [0.5, 0.25], k0 = 3.0 }
[[node]]
id = 2
exosystem = { model = "none" }
controller = { mode = "edge-wise-adaptive", k0 = 4.0 }
"#,
    );
    let n1 = &t.nodes[0];
    assert_eq!(
        n1.exosystem.as_ref().unwrap().model,
        Exosystem::linear(vec![-1.0, 2.0, -2.0, -0.5], vec![1.0, 1.0])
    );
    let c1 = n1.controller.as_ref().unwrap();
    assert_eq!(
        c1.law,
        NodeLaw::EdgeWiseAdaptive {
            gamma: 2.0,
            internal_model: true
        }
    );
    // [ξ (2); one k_ij per neighbour (node 1 has one)].
    assert_eq!(c1.state0, vec![0.5, 0.25, 3.0]);
    assert!(t.nodes[1].exosystem.is_none());
    assert_eq!(t.nodes[1].controller.as_ref().unwrap().state0, vec![4.0]);
}

#[test]
fn edge_kinds_merge_and_adaptive_dynamic_edges() {
    let t = parse_ok(
        r#"
[node_defaults]
plant = { model = "van-der-pol", x0 = [0, 0] }
exosystem = { model = "harmonic", omega = 2.0, w0 = [1, 0] }
[edge_defaults]
controller = { mode = "static", gain = 0.5 }
[[edge]]
id = 1
dynamics = { model = "lag", eta0 = [0.5], adaptive = { delta = 2.0, kappa0 = 0.1 } }
"#,
    );
    let EdgeSpec::Dynamic { model, state0 } = &t.edges[0] else {
        panic!("{:?}", t.edges[0])
    };
    assert_eq!(model.dynamics, EdgeDynamics::Lag);
    assert_eq!(model.adaptive_delta, Some(2.0));
    assert_eq!(state0, &vec![0.5, 0.1]);

    let t = parse_ok(
        r#"
[node_defaults]
plant = { model = "van-der-pol", x0 = [0, 0] }
exosystem = { model = "constant", w0 = [1] }
[edge_defaults]
controller = { mode = "internal-model", gain = 0.5, zeta0 = { uniform = [-1, 1] } }
"#,
    );
    let EdgeSpec::Controller {
        mode, gain, state0, ..
    } = &t.edges[0]
    else {
        panic!()
    };
    assert_eq!((*mode, *gain), (ControllerMode::InternalModel, 0.5));
    assert_eq!(state0, &uniform_draws(0, STREAM_EDGE, 1, -1.0, 1.0, 2));
}

#[test]
fn custom_agents_resolve_paths_and_keep_params() {
    let text = format!(
        "{HEAD}{}",
        r#"
[node_defaults]
plant = { model = "van-der-pol", x0 = [0, 0] }
[[node]]
id = 1
plant = { model = "custom", command = "./agents/my.py", args = ["-v"], working_dir = "runs/a", params = { k = 1.5, tag = "x", list = [1, 2] }, x0 = [1, 2, 3] }
[edge_defaults]
custom = { command = "python3" }
"#
    );
    let t = parse(&text, "dir/t.toml", Some("dir")).unwrap();
    let PlantKind::Custom(agent) = &t.nodes[0].plant.kind else {
        panic!()
    };
    assert_eq!(agent.command, "dir/agents/my.py");
    assert_eq!(agent.args, vec!["-v".to_string()]);
    assert_eq!(agent.working_dir.as_deref(), Some("dir/runs/a"));
    assert_eq!(
        agent.params,
        serde_json::json!({ "k": 1.5, "tag": "x", "list": [1, 2] })
    );
    assert_eq!(agent.x0, Some(vec![1.0, 2.0, 3.0]));
    assert_eq!(t.nodes[0].plant.x0, vec![1.0, 2.0, 3.0]);
    assert_eq!((agent.location.line, agent.location.column), (12, 39));
    assert_eq!(agent.location.file, "dir/t.toml");
    let EdgeSpec::Custom(edge) = &t.edges[0] else {
        panic!()
    };
    assert_eq!(edge.command, "python3");
    assert_eq!(edge.params, serde_json::json!({}));
    assert_eq!(edge.x0, None);
}

// ---- malformed input -------------------------------------------------------------------

/// A valid two-node document, one key per line so cases can replace a line:
/// 1 `[simulation]`, 2 `h`, 3 `t_end`, 4 `[graph]`, 5 `nodes`, 6 `edges`, 7 `[node_defaults]`,
/// 8 `plant`. Appended text starts at line 9.
const BASE: [&str; 8] = [
    "[simulation]",
    "h = 0.01",
    "t_end = 1.0",
    "[graph]",
    "nodes = 2",
    "edges = [{ from = 2, to = 1 }]",
    "[node_defaults]",
    "plant = { model = \"van-der-pol\", x0 = [0.0, 1.0] }",
];

fn doc(replace: &[(usize, &str)], append: &str) -> String {
    let mut lines: Vec<String> = BASE.iter().map(|s| s.to_string()).collect();
    for &(line, text) in replace {
        lines[line - 1] = text.to_string();
    }
    let mut out = lines.join("\n");
    out.push('\n');
    out.push_str(append);
    out
}

const LURE: &str = "plant = { model = \"lure\", b = [0, 1], c = [0, 1], phi = { kind = \"cubic\", c3 = 1.0, c1 = 0.0 }, x0 = [0, 0], ";

struct Case {
    what: &'static str,
    text: String,
    field: &'static str,
    line: usize,
    message: &'static str,
}

fn case(
    what: &'static str,
    text: String,
    field: &'static str,
    line: usize,
    message: &'static str,
) -> Case {
    Case {
        what,
        text,
        field,
        line,
        message,
    }
}

fn malformed_cases() -> Vec<Case> {
    let n1 = |body: &str| format!("[[node]]\nid = 1\n{body}\n");
    vec![
        case(
            "TOML syntax error",
            doc(&[(2, "h = = 0.01")], ""),
            "simulation",
            2,
            "expected",
        ),
        case(
            "unknown field",
            doc(&[(3, "tend = 1.0")], ""),
            "simulation.tend",
            3,
            "unknown field `tend`, expected one of",
        ),
        case(
            "unknown field in an inline table",
            doc(
                &[(
                    8,
                    "plant = { model = \"van-der-pol\", nuu = 1, x0 = [0, 0] }",
                )],
                "",
            ),
            "node_defaults.plant.nuu",
            8,
            "`nu`",
        ),
        case(
            "missing key",
            doc(&[(2, "")], ""),
            "simulation.h",
            1,
            "missing `h`: expected the step size",
        ),
        case(
            "missing table",
            doc(&[(4, ""), (5, ""), (6, "")], ""),
            "graph",
            1,
            "missing table `[graph]`",
        ),
        case(
            "wrong type",
            doc(&[(5, "nodes = \"two\"")], ""),
            "graph.nodes",
            5,
            "expected an integer",
        ),
        case(
            "unknown plant model",
            doc(&[(8, "plant = { model = \"duffing\", x0 = [0, 0] }")], ""),
            "node_defaults.plant.model",
            8,
            "unknown plant model `duffing`: expected one of `van-der-pol`",
        ),
        case(
            "unknown controller mode",
            doc(&[], &n1("controller = { mode = \"fancy\" }")),
            "node[1].controller.mode",
            11,
            "expected one of `full`, `adaptive`",
        ),
        case(
            "x0 wrong length",
            doc(
                &[(8, "plant = { model = \"van-der-pol\", x0 = [0.0] }")],
                "",
            ),
            "node_defaults.plant.x0",
            8,
            "expected 2 numbers",
        ),
        case(
            "uniform with lo >= hi",
            doc(
                &[(
                    8,
                    "plant = { model = \"van-der-pol\", x0 = { uniform = [3, -3] } }",
                )],
                "",
            ),
            "node_defaults.plant.x0.uniform",
            8,
            "expected `[lo, hi]` with lo < hi",
        ),
        case(
            "ragged matrix",
            doc(&[(8, &format!("{LURE}a = [[0, 1], [-1]] }}"))], ""),
            "node_defaults.plant.a[2]",
            8,
            "expected 2 numbers in every row",
        ),
        case(
            "non-symmetric p",
            doc(
                &[(
                    8,
                    &format!("{LURE}a = [[0, 1], [-1, 0]], p = [[1, 0.5], [0, 1]] }}"),
                )],
                "",
            ),
            "node_defaults.plant.p[2][1]",
            8,
            "expected a symmetric matrix",
        ),
        case(
            "p not positive definite",
            doc(
                &[(
                    8,
                    &format!("{LURE}a = [[0, 1], [-1, 0]], p = [[1, 0], [0, -1]] }}"),
                )],
                "",
            ),
            "node_defaults.plant.p",
            8,
            "expected a positive definite matrix",
        ),
        case(
            "self-loop",
            doc(&[(6, "edges = [{ from = 2, to = 2 }]")], ""),
            "graph.edges[1].to",
            6,
            "expected two distinct nodes",
        ),
        case(
            "duplicate edge",
            doc(
                &[(6, "edges = [{ from = 2, to = 1 }, { from = 1, to = 2 }]")],
                "",
            ),
            "graph.edges[2]",
            6,
            "at most one edge per pair of nodes",
        ),
        case(
            "weight <= 0",
            doc(&[(6, "edges = [{ from = 2, to = 1, weight = 0.0 }]")], ""),
            "graph.edges[1].weight",
            6,
            "expected a finite number > 0, found 0",
        ),
        case(
            "edge to a missing node",
            doc(&[(6, "edges = [{ from = 3, to = 1 }]")], ""),
            "graph.edges[1].from",
            6,
            "expected a node number in 1..=2",
        ),
        case(
            "disconnected graph",
            doc(&[(5, "nodes = 3")], ""),
            "graph.edges",
            6,
            "not connected; its components are {1, 2}, {3} (expected a connected graph)",
        ),
        case(
            "both edges and incidence",
            doc(
                &[(
                    6,
                    "edges = [{ from = 2, to = 1 }]\nincidence = [[1.0], [-1.0]]",
                )],
                "",
            ),
            "graph.incidence",
            7,
            "expected exactly one of `edges` and `incidence`",
        ),
        case(
            "bad incidence column",
            doc(&[(6, "incidence = [[1.0], [1.0]]")], ""),
            "graph.incidence[2][1]",
            6,
            "more than one positive entry",
        ),
        case(
            "incidence with the wrong number of rows",
            doc(&[(6, "incidence = [[1.0, -1.0]]")], ""),
            "graph.incidence",
            6,
            "expected 2 rows (one row per node (graph.nodes = 2), one column per edge), found 1",
        ),
        case(
            "negative gamma",
            doc(
                &[],
                &n1("controller = { mode = \"adaptive\", gamma = -1.0 }"),
            ),
            "node[1].controller.gamma",
            11,
            "expected a finite number > 0, found -1",
        ),
        case(
            "h <= 0",
            doc(&[(2, "h = -0.01")], ""),
            "simulation.h",
            2,
            "expected a finite number > 0, found -0.01",
        ),
        case(
            "h not a number",
            doc(&[(2, "h = nan")], ""),
            "simulation.h",
            2,
            "expected a finite number > 0, found NaN",
        ),
        case(
            "t_end < h",
            doc(&[(3, "t_end = 0.001")], ""),
            "simulation.t_end",
            3,
            "expected a number >= h = 0.01",
        ),
        case(
            "t_end not a whole number of steps",
            doc(&[(3, "t_end = 1.005")], ""),
            "simulation.t_end",
            3,
            "t_end must be a whole number of steps",
        ),
        case(
            "record_every = 0",
            doc(&[(3, "t_end = 1.0\nrecord_every = 0")], ""),
            "simulation.record_every",
            4,
            "expected an integer >= 1, found 0",
        ),
        case(
            "S + Sᵀ not negative semidefinite",
            doc(
                &[],
                &n1("exosystem = { model = \"linear\", s = [[0.1]], r = [1.0], w0 = [0.0] }"),
            ),
            "node[1].exosystem.s",
            11,
            "S + Sᵀ must be negative semidefinite (largest eigenvalue of the symmetric part is 0.1)",
        ),
        case(
            "harmonic with omega = 0",
            doc(
                &[],
                &n1("exosystem = { model = \"harmonic\", omega = 0, w0 = [0, 0] }"),
            ),
            "node[1].exosystem.omega",
            11,
            "expected a finite number != 0, found 0",
        ),
        case(
            "parameter not applicable to the model",
            doc(
                &[],
                &n1("exosystem = { model = \"constant\", omega = 1.0, w0 = [0.0] }"),
            ),
            "node[1].exosystem.omega",
            11,
            "parameter `omega` does not apply to exosystem model `constant` (it takes `w0`)",
        ),
        case(
            "gamma in a static mode",
            doc(&[], &n1("controller = { mode = \"static\", gamma = 1.0 }")),
            "node[1].controller.gamma",
            11,
            "does not apply to node controller mode `static` (it takes `gain`)",
        ),
        case(
            "internal model without an exosystem at the node",
            doc(&[], &n1("controller = { mode = \"full\" }")),
            "node[1].controller.mode",
            11,
            "mode `full` needs an exosystem at node 1 for its internal model (or use mode `adaptive`)",
        ),
        case(
            "Theorem 2 internal model without any exosystem",
            doc(&[], "[edge_defaults]\ncontroller = { mode = \"full\" }\n"),
            "edge_defaults.controller.mode",
            10,
            "Theorem 2's internal model needs at least one exosystem in the network (or use mode `adaptive`)",
        ),
        case(
            "node id out of range",
            doc(&[], "[[node]]\nid = 3\n"),
            "node[3].id",
            10,
            "expected a node number in 1..=2",
        ),
        case(
            "duplicate node id",
            doc(&[], "[[node]]\nid = 1\n[[node]]\nid = 1\n"),
            "node[1].id",
            12,
            "node 1 already has an entry at line 9 (expected each id at most once)",
        ),
        case(
            "node entry without id",
            doc(&[], "[[node]]\n"),
            "node[1].id",
            9,
            "missing `id`: expected a node number",
        ),
        case(
            "node without a plant",
            doc(&[(7, ""), (8, "")], ""),
            "node[1].plant",
            5,
            "node 1 has no plant: expected `plant`",
        ),
        case(
            "edge id out of range",
            doc(&[], "[[edge]]\nid = 2\n"),
            "edge[2].id",
            10,
            "expected an edge number in 1..=1 (the graph has 1 edge), found 2",
        ),
        case(
            "two kinds on one edge",
            doc(
                &[],
                "[[edge]]\nid = 1\ncontroller = { mode = \"adaptive\" }\ndynamics = { model = \"lag\", eta0 = [0] }\n",
            ),
            "edge[1].dynamics",
            12,
            "at most one of `controller`, `dynamics`, `custom`",
        ),
        case(
            "dynamic edge eta0 of the wrong length",
            doc(
                &[],
                "[edge_defaults]\ndynamics = { model = \"integrator\", eta0 = [0, 1] }\n",
            ),
            "edge_defaults.dynamics.eta0",
            10,
            "expected 1 number",
        ),
        case(
            "breakpoints not increasing",
            doc(
                &[(
                    8,
                    "plant = { model = \"lure\", a = [[0]], b = [1], c = [1], x0 = [0], phi = { kind = \"piecewise-linear\", slopes = [1, 2, 3], breakpoints = [2, 1] } }",
                )],
                "",
            ),
            "node_defaults.plant.phi.breakpoints[2]",
            8,
            "strictly increasing",
        ),
        case(
            "chua tau_star <= tau_b",
            doc(
                &[(
                    8,
                    "plant = { model = \"chua\", tau_b = 2.0, tau_star = 1.5, x0 = [0, 0, 0] }",
                )],
                "",
            ),
            "node_defaults.plant.tau_star",
            8,
            "expected a number > tau_b = 2, found 1.5",
        ),
        case(
            "uniform x0 for a custom agent",
            doc(
                &[(
                    8,
                    "plant = { model = \"custom\", command = \"a\", x0 = { uniform = [0, 1] } }",
                )],
                "",
            ),
            "node_defaults.plant.x0",
            8,
            "expected an explicit array of numbers",
        ),
    ]
}

#[test]
fn malformed_inputs_are_rejected_with_field_line_and_expectation() {
    let cases = malformed_cases();
    assert!(cases.len() >= 20);
    let mut failures = Vec::new();
    for c in &cases {
        match parse(&c.text, "bad.toml", None) {
            Ok(_) => failures.push(format!("{}: accepted\n{}", c.what, c.text)),
            Err(e) => {
                let TopologyError {
                    location,
                    field,
                    message,
                } = &e;
                if field != c.field
                    || location.line != c.line
                    || !message.contains(c.message)
                    || location.file != "bad.toml"
                    || location.column == 0
                {
                    failures.push(format!(
                        "{}: got `{e}`, want field `{}` line {} message containing `{}`",
                        c.what, c.field, c.line, c.message
                    ));
                }
                assert!(e.to_string().starts_with(&format!(
                    "bad.toml:{}:{}: {field}: ",
                    location.line, location.column
                )));
            }
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn columns_point_at_the_offending_value() {
    let e = parse(&doc(&[(2, "h = -0.01")], ""), "bad.toml", None).unwrap_err();
    assert_eq!((e.location.line, e.location.column), (2, 5));
    assert_eq!(
        e.to_string(),
        "bad.toml:2:5: simulation.h: expected a finite number > 0, found -0.01"
    );
    let e = parse(
        &doc(&[(6, "edges = [{ from = 2, to = 1, weight = -1 }]")], ""),
        "b",
        None,
    )
    .unwrap_err();
    assert_eq!((e.location.line, e.location.column), (6, 39));
}

/// Cheap stand-in for the proptest elsewhere: every truncation and some byte flips of a real
/// scenario file must give Ok or Err, never a panic.
#[test]
fn never_panics_on_mangled_scenarios() {
    for name in ["fig2-left", "fig3-right"] {
        let text = scenario_text(name);
        let bytes = text.as_bytes();
        for cut in 0..bytes.len() {
            if text.is_char_boundary(cut) {
                let _ = parse(&text[..cut], "x.toml", None);
            }
        }
        let replacements = [b'0', b'-', b'"', b'[', b']', b'=', b'\n', b'9', b'x', b'.'];
        for k in (0..bytes.len()).step_by(3) {
            let mut mangled = bytes.to_vec();
            mangled[k] = replacements[k % replacements.len()];
            if let Ok(s) = std::str::from_utf8(&mangled) {
                let _ = parse(s, "x.toml", None);
            }
        }
    }
}

#[test]
fn the_documented_example_parses() {
    let path = format!("{}/../../docs/topology.md", env!("CARGO_MANIFEST_DIR"));
    let md = std::fs::read_to_string(path).unwrap();
    let start = md.find("```toml\n").unwrap() + "```toml\n".len();
    let end = start + md[start..].find("```").unwrap();
    let t = parse(&md[start..end], "docs/example.toml", None).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(t.name, "example");
    assert_eq!(t.graph.n_edges(), 5);
    assert!(t.nodes[3].controller.is_none());
    assert_eq!(t.edges[4], EdgeSpec::Plain);
    assert!(matches!(t.edges[0], EdgeSpec::Dynamic { .. }));
}
