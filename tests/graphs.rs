//! Generated graphs (`[graph] generator`) through the real coordinator: every family runs,
//! `check` prints its λ2 and lists its edges, summary.json carries the edges, and the same
//! seed gives the same graph while another seed gives another.

use crate::util::{run, show};
use cosync_core::graph::{Edge, Graph};
use std::path::Path;

/// Every family, small, with its parameters.
const FAMILIES: &[(&str, &str)] = &[
    ("ring", "nodes = 7"),
    ("path", "nodes = 7"),
    ("star", "nodes = 7"),
    ("complete", "nodes = 7"),
    ("grid", "rows = 3\ncols = 3"),
    ("erdos-renyi", "nodes = 12\np = 0.4"),
    ("watts-strogatz", "nodes = 12\nk = 4\np = 0.3"),
    ("barabasi-albert", "nodes = 12\nm = 2"),
];

fn write(dir: &Path, name: &str, params: &str, seed: u64) -> std::path::PathBuf {
    let file = dir.join(format!("{name}-{seed}.toml"));
    let text = format!(
        "name = \"{name}\"\n[simulation]\nh = 0.01\nt_end = 0.1\nrecord_every = 5\nseed = 1\n\n[graph]\ngenerator = \"{name}\"\n{params}\nseed = {seed}\nweight = {{ uniform = [0.5, 1.5] }}\n\n[node_defaults]\nplant = {{ model = \"van-der-pol\", nu = 1.0, x0 = {{ uniform = [-3.0, 3.0] }} }}\ncontroller = {{ mode = \"adaptive\", gamma = 1.0 }}\n"
    );
    std::fs::write(&file, text).unwrap();
    file
}

/// `coordinator check FILE`'s stdout (exit 0: adaptive node laws need no λ2 > σ).
fn check(file: &Path) -> String {
    let args = ["check".as_ref(), file.as_os_str()];
    let ran = run(&args);
    assert_eq!(ran.code(), Some(0), "{}\n{}", show(&args), ran.stderr());
    ran.stdout()
}

/// The `λ2 = …` of check's graph line.
fn printed_lambda2(report: &str) -> String {
    let line = report
        .lines()
        .find(|l| l.trim_start().starts_with("graph: "))
        .unwrap_or_else(|| panic!("no graph line:\n{report}"));
    line.rsplit("λ2 = ").next().unwrap().to_string()
}

#[test]
fn every_generator_runs_and_check_prints_its_lambda2() {
    let dir = tempfile::tempdir().unwrap();
    for (name, params) in FAMILIES {
        let file = write(dir.path(), name, params, 3);
        let report = check(&file);
        assert!(
            report.contains(&format!("  generated: {name}")),
            "{name}:\n{report}"
        );
        let out = dir.path().join(format!("out-{name}"));
        let args = [
            "run".as_ref(),
            file.as_os_str(),
            "--in-process".as_ref(),
            "-q".as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ];
        let ran = run(&args);
        assert_eq!(ran.code(), Some(0), "{}\n{}", show(&args), ran.stderr());
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        let graph = &summary["graph"];
        assert_eq!(graph["generator"], *name);
        assert_eq!(graph["seed"], 3);
        let n = graph["nodes"].as_u64().unwrap() as usize;
        let edges: Vec<Edge> = graph["edges"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| Edge {
                i: e[0].as_u64().unwrap() as usize - 1,
                j: e[1].as_u64().unwrap() as usize - 1,
                weight: e[2].as_f64().unwrap(),
            })
            .collect();
        assert!(
            report.contains(&format!("its {} edges", edges.len())),
            "{name}:\n{report}"
        );
        for (g, e) in edges.iter().enumerate() {
            let item = format!("{}: {}–{} (", g + 1, e.i + 1, e.j + 1);
            assert!(report.contains(&item), "{name}: no `{item}`:\n{report}");
        }
        // λ2 of the edges summary.json lists, computed here, is the one check printed.
        let lambda2 = Graph::new(n, edges).unwrap().lambda2();
        assert_eq!(summary["lambda2"].as_f64().unwrap(), lambda2, "{name}");
        assert_eq!(printed_lambda2(&report), format!("{lambda2:.6}"), "{name}");
    }
}

#[test]
fn the_same_seed_gives_the_same_graph() {
    let dir = tempfile::tempdir().unwrap();
    for (name, params) in FAMILIES {
        let edges = |seed| {
            let report = check(&write(dir.path(), name, params, seed));
            let at = report.find("  its ").expect("edge list");
            let end = report[at..]
                .find("  nodes ")
                .map_or(report.len(), |e| at + e);
            report[at..end].to_string()
        };
        let a = edges(11);
        assert_eq!(a, edges(11), "{name}: seed 11 twice");
        // Another seed draws other structure (random families) and other weights (all).
        assert_ne!(a, edges(12), "{name}: seeds 11 and 12");
    }
}
