//! `coordinator plot` and `run --plot`, the plots a control engineer expects: the
//! figures of real runs, one report for both commands, `--columns` and `--t-range`, the
//! reasons for skipped figures, the marker where a failed run stopped, and the mark of
//! custom plants in the legends.

use std::path::Path;

use crate::util::{arg, read_summary, run, run_ok, topology};

/// Lines of `stdout` that belong to the plot report (the count line and the skip lines).
fn report_lines(stdout: &str) -> Vec<&str> {
    stdout
        .lines()
        .filter(|l| l.contains(" files, PNG and SVG) in ") || l.starts_with("skipped "))
        .collect()
}

/// The figure names of the report's count line (`… in DIR/plots: x1, y, …`).
fn drawn(stdout: &str) -> Vec<String> {
    let line = report_lines(stdout)
        .into_iter()
        .find(|l| l.contains(" figure"))
        .unwrap_or_else(|| panic!("no figure count in:\n{stdout}"));
    let list = line.rsplit_once(": ").expect("a list").1;
    list.split(", ").map(str::to_string).collect()
}

/// `skipped <stem>.png: <reason>` for `stem`.
fn skip_reason<'a>(stdout: &'a str, stem: &str) -> &'a str {
    let prefix = format!("skipped {stem}.png: ");
    stdout
        .lines()
        .find_map(|l| l.strip_prefix(prefix.as_str()))
        .unwrap_or_else(|| panic!("{stem}.png is not reported as skipped:\n{stdout}"))
}

/// Every drawn figure is a PNG (> 1 KB) and an SVG; every skipped one has neither.
fn assert_files(dir: &Path, stdout: &str) {
    let plots = dir.join("plots");
    for stem in drawn(stdout) {
        let png = std::fs::read(plots.join(format!("{stem}.png")))
            .unwrap_or_else(|e| panic!("{stem}.png: {e}\n{stdout}"));
        assert!(
            png.len() > 1024 && png.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{stem}.png"
        );
        let svg = std::fs::read_to_string(plots.join(format!("{stem}.svg")))
            .unwrap_or_else(|e| panic!("{stem}.svg: {e}"));
        assert!(svg.contains("<svg") && svg.contains("t [s]"), "{stem}.svg");
    }
    for line in stdout.lines() {
        if let Some(rest) = line.strip_prefix("skipped ") {
            let file = rest.split_once(": ").expect("skip line").0;
            assert!(!plots.join(file).exists(), "{file} left behind:\n{stdout}");
        }
    }
}

/// The contents of an SVG's text elements, trimmed, in order.
pub fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = t.split_once('>')?.1;
            let body = body.split_once("</text>")?.0;
            Some(body.split_whitespace().collect::<Vec<_>>().join(" "))
        })
        .collect()
}

fn svg(dir: &Path, stem: &str) -> String {
    let path = dir.join("plots").join(format!("{stem}.svg"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A short multi-process Theorem 1 run with `--plot`, then `plot` on its directory with and
/// without `--columns`/`--t-range`: the same report, the expected figures and skips, and no
/// stale figure after a narrower plot.
#[test]
fn run_plot_and_plot_report_the_same_figures_and_options_narrow_them() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("fig2-left");
    let (run_stdout, _) = run_ok(&[
        "run",
        arg(&topology("fig2-left")),
        "--steps",
        "500",
        "--out",
        arg(&dir),
        "--plot",
    ]);
    let (plot_stdout, _) = run_ok(&["plot", arg(&dir)]);
    assert_eq!(
        report_lines(&run_stdout),
        report_lines(&plot_stdout),
        "run --plot and plot report differently"
    );
    assert_eq!(
        drawn(&plot_stdout),
        [
            "x1",
            "y",
            "error",
            "sync_error",
            "control",
            "disturbance",
            "gains",
            "lyapunov"
        ]
    );
    assert!(
        plot_stdout.contains("8 figures (16 files, PNG and SVG)"),
        "{plot_stdout}"
    );
    assert!(skip_reason(&plot_stdout, "edges").contains("no edge elements"));
    assert!(skip_reason(&plot_stdout, "eta").contains("no dynamic edges"));
    assert_files(&dir, &plot_stdout);
    // R_i ξ_i is drawn against d_i because the run recorded R_i.
    let summary = read_summary(&dir);
    assert_eq!(
        summary["nodes"][2]["internal_model_r"],
        serde_json::json!([1.0, 0.0])
    );
    let d = svg(&dir, "disturbance");
    assert!(
        d.contains("R₃ ξ₃ (estimate)") && d.contains("d₃ (node 3)"),
        "disturbance.svg"
    );
    assert!(
        svg(&dir, "control").contains("ρᵢ"),
        "control.svg has no ρ panel"
    );

    let (narrow, _) = run_ok(&[
        "plot",
        arg(&dir),
        "--columns",
        r"^node[12]\.(y|u)$",
        "--t-range",
        "1:3.5",
    ]);
    assert_eq!(
        drawn(&narrow),
        ["y", "error", "sync_error", "control", "columns"]
    );
    for stem in ["x1", "disturbance", "gains", "lyapunov"] {
        assert!(
            skip_reason(&narrow, stem).contains("--columns"),
            "{stem}: {narrow}"
        );
    }
    assert_files(&dir, &narrow);
    let y = svg(&dir, "y");
    assert!(
        y.contains("node 2") && !y.contains("node 3"),
        "y.svg holds other nodes"
    );
    let cols = svg(&dir, "columns");
    assert!(
        cols.contains("node1.u") && !cols.contains("node3.y"),
        "columns.svg"
    );
    // A plain `plot` afterwards leaves no columns.png of the narrower one behind.
    let (again, _) = run_ok(&["plot", arg(&dir)]);
    assert_eq!(report_lines(&again), report_lines(&plot_stdout));
    assert!(!dir.join("plots/columns.png").exists() && !dir.join("plots/columns.svg").exists());
    assert_files(&dir, &again);
}

#[test]
fn bad_plot_options_are_bad_input() {
    let out = tempfile::tempdir().unwrap();
    run_ok(&[
        "run",
        arg(&topology("fig3-left")),
        "--in-process",
        "--steps",
        "200",
        "--out",
        arg(out.path()),
    ]);
    for (opt, value, says) in [
        ("--t-range", "5:1", "before the end"),
        ("--t-range", "100:200", "holds no record"),
        ("--t-range", "x", "expected A:B"),
        ("--columns", "node[1", "--columns"),
    ] {
        let ran = run(&["plot", arg(out.path()), opt, value]);
        assert_eq!(ran.code(), Some(2), "{opt} {value}: {}", ran.stderr());
        assert!(
            ran.stderr().contains(says),
            "{opt} {value}: {}",
            ran.stderr()
        );
    }
}

/// Four unstable Lur'e plants that blow up in finite time (ẋ = x/2 + x³ + u).
const BLOW_UP: &str = r#"
name = "blow-up"

[simulation]
h = 0.01
t_end = 20.0
record_every = 5

[graph]
nodes = 4
edges = [{ from = 1, to = 2, weight = 0.2 }, { from = 2, to = 3, weight = 0.2 },
         { from = 3, to = 4, weight = 0.2 }, { from = 4, to = 1, weight = 0.2 }]

[node_defaults]
plant = { model = "lure", a = [[0.5]], b = [1.0], c = [1.0], phi = { kind = "cubic", c3 = -1.0, c1 = 0.0 }, x0 = [0.1] }

[[node]]
id = 1
plant = { model = "lure", a = [[0.5]], b = [1.0], c = [1.0], phi = { kind = "cubic", c3 = -1.0, c1 = 0.0 }, x0 = [0.3] }
"#;

/// A run that fails gets a marker where it stopped, in every figure, and `run --plot`
/// still draws them.
#[test]
fn a_failed_run_is_plotted_with_a_stop_marker() {
    let out = tempfile::tempdir().unwrap();
    let topo = out.path().join("blow-up.toml");
    std::fs::write(&topo, BLOW_UP).unwrap();
    let dir = out.path().join("run");
    let ran = run(&["run", arg(&topo), "--out", arg(&dir), "--plot"]);
    assert_eq!(ran.code(), Some(1), "{}", ran.stderr());
    let summary = read_summary(&dir);
    assert_eq!(summary["status"], "failed", "{summary:#}");
    let step = summary["failed_at"]["step"]
        .as_u64()
        .expect("failed_at.step");
    let stdout = ran.stdout();
    assert!(drawn(&stdout).contains(&"y".to_string()), "{stdout}");
    assert_files(&dir, &stdout);
    let marker = "failed at t = ";
    for stem in drawn(&stdout) {
        let s = svg(&dir, &stem);
        assert!(s.contains(marker), "{stem}.svg has no stop marker");
        assert!(s.contains(&format!("(step {step})")), "{stem}.svg: step");
        assert!(s.contains("run failed"), "{stem}.svg: title");
    }
    // A time range before the failure has no marker.
    let (early, _) = run_ok(&["plot", arg(&dir), "--t-range", ":0.5"]);
    assert!(!svg(&dir, "y").contains(marker), "{early}");
    // A completed run has none either.
    let done = out.path().join("done");
    run_ok(&[
        "run",
        arg(&topology("fig3-left")),
        "--in-process",
        "--steps",
        "100",
        "--out",
        arg(&done),
        "--plot",
    ]);
    assert!(!svg(&done, "y").contains(marker));
}

/// The example crate's `custom-plant` executable (FitzHugh–Nagumo, states `v`, `w`).
fn custom_plant() -> &'static Path {
    &crate::util::examples().custom_plant
}

/// Node 1 is a custom plant (states `v`, `w`), nodes 2–4 are built-in Van der Pol plants
/// (`x1`, `x2`): the legends mark node 1, and the figures that cannot be drawn say why.
#[test]
fn custom_plants_are_marked_and_skipped_figures_say_why() {
    let out = tempfile::tempdir().unwrap();
    let vdp = r#"plant = { model = "van-der-pol", nu = 1.0, x0 = [0.5, -0.5] }"#;
    let topo = out.path().join("mixed.toml");
    std::fs::write(
        &topo,
        format!(
            r#"
name = "mixed"
[simulation]
h = 0.01
t_end = 5.0
record_every = 10
[graph]
nodes = 4
edges = [{{ from = 1, to = 2 }}, {{ from = 2, to = 3 }}, {{ from = 3, to = 4 }}, {{ from = 4, to = 1 }}]
[node_defaults]
controller = {{ mode = "adaptive", gamma = 1.0 }}
[[node]]
id = 1
plant = {{ model = "custom", command = "{}", x0 = [1.0, 0.5] }}
[[node]]
id = 2
{vdp}
[[node]]
id = 3
{vdp}
[[node]]
id = 4
{vdp}
"#,
            custom_plant().display()
        ),
    )
    .unwrap();
    let dir = out.path().join("run");
    run_ok(&["run", arg(&topo), "--out", arg(&dir)]);
    let (stdout, _) = run_ok(&["plot", arg(&dir)]);
    let x1 = skip_reason(&stdout, "x1");
    assert!(x1.contains("node1.v and node2.x1"), "{x1}");
    let lyapunov = skip_reason(&stdout, "lyapunov");
    assert!(lyapunov.contains("custom plants"), "{lyapunov}");
    assert!(skip_reason(&stdout, "disturbance").contains("no exosystem"));
    assert_files(&dir, &stdout);
    for stem in ["y", "error", "control"] {
        let s = svg(&dir, stem);
        assert!(s.contains("node 1 [custom]"), "{stem}.svg: no custom mark");
        assert!(
            !s.contains("node 2 [custom]"),
            "{stem}.svg: built-in marked"
        );
    }
    assert_eq!(read_summary(&dir)["nodes"][0]["plant"], "custom");
}

/// A 64-node ring: the per-node figures show the nodes' spread (bands, median, the farthest
/// node), not 64 lines, and the node × time map of |y_i − ȳ| is drawn; `--nodes` brings
/// back single lines, and a bad list is bad input before anything is drawn or run.
#[test]
fn a_64_node_ring_gets_summary_panels_and_nodes_selects_lines() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("ring");
    let (stdout, _) = run_ok(&[
        "run",
        arg(&topology("ring-64")),
        "--in-process",
        "--steps",
        "300",
        "--out",
        arg(&dir),
        "--plot",
    ]);
    let figures = drawn(&stdout);
    assert!(figures.contains(&"error_map".to_string()), "{stdout}");
    assert_files(&dir, &stdout);
    for stem in ["x1", "y", "error", "control", "disturbance", "gains"] {
        let texts = svg_texts(&svg(&dir, stem));
        let all = texts.join(" ");
        assert!(all.contains("min – max of 64 nodes"), "{stem}.svg: no band");
        assert!(
            all.contains("the farthest from the mean"),
            "{stem}.svg: no worst node: {all}"
        );
        let named = (1..=64)
            .filter(|i| all.contains(&format!("node {i})")) || all.contains(&format!("node {i},")))
            .count();
        // One node named per panel: its farthest.
        let panels = texts.iter().filter(|t| *t == "t [s]").count();
        assert!(named <= panels, "{stem}.svg names {named} nodes: {all}");
    }
    let map = svg(&dir, "error_map");
    assert!(svg_texts(&map).iter().any(|t| t == "|yᵢ − ȳ|"));
    assert!(map.matches("<rect").count() > 64);

    let (some, _) = run_ok(&["plot", arg(&dir), "--nodes", "1,3-5"]);
    assert!(
        skip_reason(&some, "error_map").contains("4 nodes drawn"),
        "{some}"
    );
    let e = svg(&dir, "error");
    let texts = svg_texts(&e);
    assert!(
        !texts.iter().any(|t| t.starts_with("min – max")),
        "a band for four nodes"
    );
    for i in [1, 3, 4, 5] {
        assert!(
            texts.contains(&format!("node {i}")),
            "error.svg lacks node {i}"
        );
    }
    for i in [2, 6] {
        assert!(
            !texts.contains(&format!("node {i}")),
            "error.svg has node {i}"
        );
    }

    for (list, says) in [
        ("5-3", "runs backwards"),
        ("1,x", "\"x\" is not a node number"),
        ("65", "node 65 is not in this run"),
        ("", "empty list"),
    ] {
        let ran = run(&["plot", arg(&dir), "--nodes", list]);
        assert_eq!(ran.code(), Some(2), "--nodes {list:?}: {}", ran.stderr());
        assert!(ran.stderr().contains("--nodes"), "{}", ran.stderr());
        assert!(
            ran.stderr().contains(says),
            "--nodes {list:?}: {}",
            ran.stderr()
        );
        let fresh = out.path().join(format!("run-{}", list.len()));
        let ran = run(&[
            "run",
            arg(&topology("ring-64")),
            "--in-process",
            "--steps",
            "10",
            "--out",
            arg(&fresh),
            "--plot",
            "--nodes",
            list,
        ]);
        assert_eq!(
            ran.code(),
            Some(2),
            "run --nodes {list:?}: {}",
            ran.stderr()
        );
        assert!(
            ran.stderr().contains(says),
            "run --nodes {list:?}: {}",
            ran.stderr()
        );
        assert!(!fresh.exists(), "run --nodes {list:?} ran");
    }
}
