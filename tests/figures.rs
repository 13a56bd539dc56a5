//! The committed error-against-work figure (docs/figures/error-vs-work/, made by
//! scripts/error-vs-work.py) is drawn from the CSV beside it and the docs show it. Running the
//! script takes every method at several settings, so here only its outputs are read: a figure
//! edited by hand, or a CSV regenerated without its figure, fails.

use std::collections::BTreeMap;
use std::path::Path;

use regex::Regex;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(repo().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// One CSV row: method, setting, evaluations, error, accepted, rejected.
struct Row {
    method: String,
    evaluations: u64,
    error: f64,
    accepted: u64,
    rejected: u64,
}

fn rows() -> Vec<Row> {
    let text = read("docs/figures/error-vs-work/error-vs-work.csv");
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("method,setting,evaluations,error,accepted,rejected")
    );
    // The method is quoted when it holds a comma; no other field does.
    let quoted =
        Regex::new(r#"^(?:"([^"]*)"|([^,]*)),([^,]*),(\d+),([^,]+),(\d+),(\d+)$"#).unwrap();
    lines
        .map(|line| {
            let c = quoted
                .captures(line)
                .unwrap_or_else(|| panic!("not a row: {line}"));
            Row {
                method: c.get(1).or(c.get(2)).unwrap().as_str().to_string(),
                evaluations: c[4].parse().unwrap(),
                error: c[5].parse().unwrap(),
                accepted: c[6].parse().unwrap(),
                rejected: c[7].parse().unwrap(),
            }
        })
        .collect()
}

#[test]
fn the_error_vs_work_csv_counts_the_stages_of_each_method() {
    let stages = BTreeMap::from([
        ("euler", 1),
        ("heun", 2),
        ("rk3", 3),
        ("rk4", 4),
        ("bs32", 4),
        ("dopri5", 7),
    ]);
    let rows = rows();
    assert!(rows.len() >= 30, "{} rows", rows.len());
    for r in &rows {
        let base = r.method.split(',').next().unwrap();
        let s = stages[base];
        let attempts = s * (r.accepted + r.rejected) + 1;
        assert!(
            r.error > 0.0 && r.error < 1.0,
            "{}: error {}",
            r.method,
            r.error
        );
        if base == "bs32" || base == "dopri5" {
            // Plus at most one row evaluation per row (101 rows to t = 10).
            assert!(
                (attempts..=attempts + 101).contains(&r.evaluations),
                "{}: {} evaluations for {} attempts",
                r.method,
                r.evaluations,
                r.accepted + r.rejected
            );
        } else {
            assert_eq!(r.rejected, 0, "{}", r.method);
            assert_eq!(r.evaluations, attempts, "{}", r.method);
        }
    }
}

#[test]
fn the_error_vs_work_figure_plots_every_row_of_its_csv_and_the_docs_show_it() {
    let rows = rows();
    let svg = read("docs/figures/error-vs-work/error-vs-work.svg");
    let mut methods: Vec<&str> = Vec::new();
    for r in &rows {
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
    }
    // One polyline per method in the CSV's order, a vertex per row.
    let polyline = Regex::new(r#"<polyline points="([^"]*)""#).unwrap();
    let lines: Vec<Vec<(f64, f64)>> = polyline
        .captures_iter(&svg)
        .map(|c| {
            c[1].split(' ')
                .map(|p| {
                    let (x, y) = p.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect()
        })
        .collect();
    assert_eq!(lines.len(), methods.len(), "polylines against methods");
    let mut points = Vec::new();
    for (m, line) in methods.iter().zip(&lines) {
        let of: Vec<&Row> = rows.iter().filter(|r| r.method == *m).collect();
        assert_eq!(line.len(), of.len(), "{m}: vertices against rows");
        points.extend(of.into_iter().zip(line.iter().copied()));
    }
    // Log axes keep the order: more work is further right, a larger error higher up (SVG's y
    // grows downwards).
    for (a, pa) in &points {
        for (b, pb) in &points {
            if a.evaluations < b.evaluations {
                assert!(
                    pa.0 < pb.0,
                    "{} {} drawn right of {}",
                    a.method,
                    a.evaluations,
                    b.evaluations
                );
            }
            if a.error < b.error {
                assert!(
                    pa.1 > pb.1,
                    "{} {} drawn above {}",
                    a.method,
                    a.error,
                    b.error
                );
            }
        }
    }
    // The legend names every method (a long name on two lines split after its comma).
    let tag = Regex::new(r"<[^>]*>").unwrap();
    let text = Regex::new(r"<text[^>]*>(.*?)</text>").unwrap();
    let legend: Vec<String> = text
        .captures_iter(&svg)
        .map(|c| tag.replace_all(&c[1], "").to_string())
        .collect();
    for m in &methods {
        assert!(
            legend.contains(&m.replace(", ", ",")),
            "{m} not in the legend {legend:?}"
        );
    }
    assert!(legend.contains(&"fig2-left to t = 10: error against work".to_string()));
    let docs = read("docs/methods.md");
    assert!(docs.contains("](figures/error-vs-work/error-vs-work.svg)"));
    assert!(docs.contains("python3 scripts/error-vs-work.py"));
    assert!(repo().join("scripts/error-vs-work.py").exists());
}
