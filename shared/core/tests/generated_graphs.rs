//! `[graph] generator`: every family parses to its generator's edges, seeded draws are
//! reproducible, generated nodes and edges take defaults and per-id overrides, and bad
//! generator input is refused naming the key (a disconnected draw names its seed).

use cosync_core::graph::generate::Family;
use cosync_core::models::Plant;
use cosync_core::topology::{
    EdgeSpec, GeneratedWeight, PlantKind, STREAM_GRAPH_WEIGHT, Topology, TopologyError, parse,
    uniform_draws,
};

const REST: &str = r#"
[node_defaults]
plant = { model = "van-der-pol", nu = 1.0, x0 = [1.0, 0.0] }
controller = { mode = "static", gain = 1.0 }
"#;

fn text(graph: &str) -> String {
    format!("[simulation]\nh = 0.01\nt_end = 1.0\nseed = 9\n\n[graph]\n{graph}\n{REST}")
}

fn ok(graph: &str) -> Topology {
    parse(&text(graph), "g.toml", None).unwrap_or_else(|e| panic!("{graph}: {e}"))
}

fn bad(graph: &str) -> TopologyError {
    match parse(&text(graph), "g.toml", None) {
        Ok(_) => panic!("accepted:\n{graph}"),
        Err(e) => e,
    }
}

fn pairs(t: &Topology) -> Vec<(usize, usize)> {
    t.graph.edges.iter().map(|e| (e.i, e.j)).collect()
}

#[test]
fn every_family_parses_to_its_generators_edges() {
    let cases = [
        ("generator = \"ring\"\nnodes = 6", Family::Ring, 6),
        ("generator = \"path\"\nnodes = 6", Family::Path, 6),
        ("generator = \"star\"\nnodes = 6", Family::Star, 6),
        ("generator = \"complete\"\nnodes = 6", Family::Complete, 6),
        (
            "generator = \"grid\"\nrows = 2\ncols = 3",
            Family::Grid { rows: 2, cols: 3 },
            6,
        ),
        (
            "generator = \"erdos-renyi\"\nnodes = 12\np = 0.5\nseed = 4",
            Family::ErdosRenyi { p: 0.5 },
            12,
        ),
        (
            "generator = \"watts-strogatz\"\nnodes = 12\nk = 4\np = 0.3\nseed = 4",
            Family::WattsStrogatz { k: 4, p: 0.3 },
            12,
        ),
        (
            "generator = \"barabasi-albert\"\nnodes = 12\nm = 2\nseed = 4",
            Family::BarabasiAlbert { m: 2 },
            12,
        ),
    ];
    for (graph, family, n) in cases {
        let t = ok(graph);
        let g = t.generated.as_ref().expect("generated");
        assert_eq!(g.family, family);
        assert_eq!(t.graph.n, n);
        let seed = if family.is_random() { 4 } else { 9 };
        assert_eq!(g.seed, seed, "{graph}");
        assert_eq!(pairs(&t), family.edges(n, seed).unwrap(), "{graph}");
        assert!(t.graph.edges.iter().all(|e| e.weight == 1.0));
        assert!(t.graph.is_connected());
        assert_eq!(t.nodes.len(), n);
        assert_eq!(t.edges.len(), t.graph.edges.len());
    }
    // The ring's edges as the documentation numbers them: i–i+1, then N–1.
    assert_eq!(
        pairs(&ok("generator = \"ring\"\nnodes = 4")),
        [(0, 1), (1, 2), (2, 3), (3, 0)]
    );
    // Grid: row-major, each node's edge to the right, then down.
    assert_eq!(
        pairs(&ok("generator = \"grid\"\nrows = 2\ncols = 2")),
        [(0, 1), (0, 2), (1, 3), (2, 3)]
    );
}

#[test]
fn the_graph_seed_defaults_to_the_simulation_seed_and_fixes_the_draw() {
    let er = "generator = \"erdos-renyi\"\nnodes = 20\np = 0.4";
    let a = ok(er);
    assert_eq!(a.generated.as_ref().unwrap().seed, 9);
    assert_eq!(pairs(&a), pairs(&ok(er)), "same seed, same graph");
    let other = parse(&text(er).replace("seed = 9", "seed = 10"), "g.toml", None).unwrap();
    assert_ne!(pairs(&a), pairs(&other), "the simulation seed draws it");
    // With its own seed the graph no longer follows the simulation's.
    let own = format!("{er}\nseed = 9");
    let fixed = parse(
        &text(&own).replacen("seed = 9", "seed = 10", 1),
        "g.toml",
        None,
    )
    .unwrap();
    assert_eq!(fixed.simulation.seed, 10);
    assert_eq!(pairs(&fixed), pairs(&a));
}

#[test]
fn uniform_weights_are_drawn_per_edge_from_their_own_stream() {
    let t = ok("generator = \"complete\"\nnodes = 5\nweight = { uniform = [0.5, 2.0] }\nseed = 3");
    let w: Vec<f64> = t.graph.edges.iter().map(|e| e.weight).collect();
    assert_eq!(w, uniform_draws(3, STREAM_GRAPH_WEIGHT, 0, 0.5, 2.0, 10));
    assert!(w.iter().all(|x| (0.5..2.0).contains(x)));
    assert_eq!(
        t.generated.unwrap().weight,
        GeneratedWeight::Uniform { lo: 0.5, hi: 2.0 }
    );
    let fixed = ok("generator = \"path\"\nnodes = 3\nweight = 0.25");
    assert!(fixed.graph.edges.iter().all(|e| e.weight == 0.25));
}

#[test]
fn generated_nodes_and_edges_take_defaults_and_overrides_by_number() {
    let graph = "generator = \"star\"\nnodes = 5";
    let source = format!(
        "{}\n[[node]]\nid = 3\nplant = {{ model = \"van-der-pol\", nu = 2.0, x0 = [0.0, 1.0] }}\n\n[edge_defaults]\ncontroller = {{ mode = \"adaptive\", delta = 1.0 }}\n\n[[edge]]\nid = 2\ndynamics = {{ model = \"integrator\", eta0 = [0.0] }}\n",
        text(graph)
    );
    let t = parse(&source, "g.toml", None).unwrap_or_else(|e| panic!("{e}"));
    for (k, node) in t.nodes.iter().enumerate() {
        let nu = if k == 2 { 2.0 } else { 1.0 };
        assert_eq!(
            node.plant.kind,
            PlantKind::BuiltIn(Plant::van_der_pol(nu)),
            "node {}",
            k + 1
        );
    }
    for (g, e) in t.edges.iter().enumerate() {
        let dynamic = matches!(e, EdgeSpec::Dynamic { .. });
        assert_eq!(dynamic, g == 1, "edge {}: {e:?}", g + 1);
    }
}

#[test]
fn a_disconnected_draw_is_refused_naming_its_seed() {
    let e = bad("generator = \"erdos-renyi\"\nnodes = 30\np = 0.02\nseed = 5");
    assert_eq!(e.field, "graph.generator");
    assert_eq!(e.location.line, 7);
    assert!(e.message.contains("drawn with seed 5"), "{}", e.message);
    assert!(e.message.contains("is not connected"), "{}", e.message);
    assert!(e.message.contains("larger `p`"), "{}", e.message);
}

#[test]
fn bad_generator_input_names_the_key() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "generator = \"tree\"\nnodes = 4",
            "graph.generator",
            "expected one of `ring`",
        ),
        (
            "generator = \"ring\"\nnodes = 4\nedges = [{ from = 1, to = 2 }]",
            "graph.edges",
            "expected either `generator` or `edges`",
        ),
        (
            "generator = \"ring\"\nnodes = 4\np = 0.5",
            "graph.p",
            "does not apply to generator `ring`",
        ),
        (
            "nodes = 2\nedges = [{ from = 1, to = 2 }]\nseed = 3",
            "graph.seed",
            "applies only with `generator`",
        ),
        (
            "generator = \"erdos-renyi\"\nnodes = 4",
            "graph.p",
            "missing `p`",
        ),
        (
            "generator = \"erdos-renyi\"\nnodes = 4\np = 1.5",
            "graph.p",
            "0 < p <= 1",
        ),
        (
            "generator = \"watts-strogatz\"\nnodes = 8\nk = 3\np = 0.1",
            "graph.k",
            "even number",
        ),
        (
            "generator = \"watts-strogatz\"\nnodes = 4\nk = 4\np = 0.1",
            "graph.nodes",
            "at least 5 nodes",
        ),
        (
            "generator = \"barabasi-albert\"\nnodes = 4\nm = 0",
            "graph.m",
            "m >= 1",
        ),
        (
            "generator = \"grid\"\nnodes = 5\nrows = 2\ncols = 3",
            "graph.nodes",
            "nodes = rows·cols",
        ),
        ("generator = \"path\"", "graph.nodes", "missing `nodes`"),
        (
            "generator = \"path\"\nnodes = 1",
            "graph.nodes",
            "at least 2 nodes",
        ),
        (
            "generator = \"complete\"\nnodes = 3000",
            "graph.nodes",
            "at most 2000000 are generated",
        ),
        (
            "generator = \"path\"\nnodes = 3\nweight = -1.0",
            "graph.weight",
            "> 0",
        ),
        (
            "generator = \"path\"\nnodes = 3\nweight = { uniform = [0.0, 1.0] }",
            "graph.weight.uniform",
            "0 < lo < hi",
        ),
    ];
    for (graph, field, needle) in cases {
        let e = bad(graph);
        assert_eq!(e.field, *field, "{graph}: {e}");
        assert!(e.message.contains(needle), "{graph}: {e}");
        assert!(e.location.line >= 6, "{graph}: {e}");
    }
}
