//! `coordinator report DIR` and `run --report`: one self-contained HTML page per run (its
//! data, summary and `check` verdict inline, nothing fetched) or per sweep (its case table),
//! and, in headless Chromium, the page's parsed data equal to trajectory.csv value for value.

use std::path::Path;
use std::process::Command;

use crate::util::{arg, run, run_ok, topology};

fn page(dir: &Path) -> String {
    let path = dir.join("report.html");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `run --report` writes the page with the verdict; `report DIR` rewrites it (without the
/// verdict unless given --topology); a sweep gets its case table; a folder of neither is
/// bad input.
#[test]
fn run_report_and_report_write_one_page_for_a_run_and_a_sweep() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("fig2-left");
    let (stdout, _) = run_ok(&[
        "run",
        arg(&topology("fig2-left")),
        "--in-process",
        "--steps",
        "300",
        "--out",
        arg(&dir),
        "--report",
    ]);
    assert!(stdout.contains("report: "), "{stdout}");
    let html = page(&dir);
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(html.contains(header), "the trajectory is not in the page");
    assert!(html.contains("Theorem 1"), "no check verdict");
    assert!(html.contains("<th>lambda2</th>"), "no summary");
    for outside in ["http://", "https://", " src=", "@import", "url("] {
        assert!(!html.contains(outside), "{outside:?} in the page");
    }

    let (again, _) = run_ok(&["report", arg(&dir)]);
    assert!(again.contains("report.html"), "{again}");
    assert!(
        page(&dir).contains("--topology FILE"),
        "no word on the missing verdict"
    );
    run_ok(&[
        "report",
        arg(&dir),
        "--topology",
        arg(&topology("fig2-left")),
    ]);
    assert!(page(&dir).contains("Theorem 1"));

    let sweep = out.path().join("sweep");
    run_ok(&[
        "sweep",
        arg(&topology("fig2-left")),
        "--set",
        "node_defaults.controller.gamma=1,1e300",
        "--steps",
        "100",
        "--in-process",
        "-q",
        "--out",
        arg(&sweep),
    ]);
    run_ok(&["report", arg(&sweep)]);
    let table = page(&sweep);
    assert!(table.contains("2 cases: 1 completed, 1 failed"), "{table}");
    assert_eq!(table.matches("<tr class=\"failed\">").count(), 1, "{table}");

    let empty = tempfile::tempdir().unwrap();
    let ran = run(&["report", arg(empty.path())]);
    assert_eq!(ran.code(), Some(2), "{}", ran.stderr());
    assert!(
        ran.stderr()
            .contains("neither trajectory.csv nor sweep.csv")
    );
}

const CHROMIUM: &str = "/usr/bin/chromium";

/// Headless Chromium on `url` with `extra` flags, a fresh profile, no network services;
/// returns stdout.
fn chromium(profile: &Path, url: &str, extra: &[&str]) -> String {
    assert!(
        Path::new(CHROMIUM).is_file(),
        "{CHROMIUM} is missing: apt-get install chromium"
    );
    let out = Command::new(CHROMIUM)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-dev-shm-usage",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(url)
        .output()
        .expect("chromium starts");
    assert!(
        out.status.success(),
        "chromium: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8")
}

fn unescape(html: &str) -> String {
    html.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&amp;", "&")
}

/// fig2-left's report in headless Chromium: the page's script writes back every value it
/// parsed (`#selftest`), and they are trajectory.csv's, bit for bit; a screenshot of the
/// page is a PNG.
#[test]
#[ignore = "needs Chromium (/usr/bin/chromium); .ci/run runs it"]
fn needs_chromium_the_report_of_fig2_left_holds_trajectory_csv() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("fig2-left");
    run_ok(&[
        "run",
        arg(&topology("fig2-left")),
        "--in-process",
        "-q",
        "--out",
        arg(&dir),
        "--report",
    ]);
    let url = format!("file://{}#selftest", dir.join("report.html").display());
    let profile = out.path().join("profile");
    let dom = chromium(&profile, &url, &["--dump-dom"]);
    let start = dom
        .find("id=\"cosync-selftest\"")
        .unwrap_or_else(|| panic!("no self-test element in the DOM:\n{dom}"));
    let body = &dom[start..];
    let body = &body[body.find('>').expect("tag end") + 1..];
    let body = unescape(&body[..body.find("</pre>").expect("</pre>")]);
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let expected: Vec<Vec<&str>> = csv
        .lines()
        .map(|l| l.split(',').filter(|f| !f.is_empty()).collect())
        .collect();
    let got: Vec<Vec<&str>> = body.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(got.len(), expected.len(), "rows");
    assert!(got.len() > 1000, "fig2-left records {} rows", got.len());
    assert_eq!(got[0], expected[0], "header");
    let mut values = 0;
    for (r, (g, e)) in got.iter().zip(&expected).enumerate().skip(1) {
        assert_eq!(g.len(), e.len(), "row {r}");
        for (c, (g, e)) in g.iter().zip(e).enumerate() {
            let (g, e): (f64, f64) = (g.parse().unwrap(), e.parse().unwrap());
            assert_eq!(
                g.to_bits(),
                e.to_bits(),
                "row {r}, column {}: the page has {g}, trajectory.csv {e}",
                expected[0][c]
            );
            values += 1;
        }
    }
    assert!(values > 30_000, "{values} values");

    let shot = out.path().join("report.png");
    chromium(
        &profile,
        &url,
        &[
            &format!("--screenshot={}", shot.display()),
            "--window-size=1200,1400",
            "--hide-scrollbars",
        ],
    );
    let png = std::fs::read(&shot).expect("a screenshot");
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    assert!(png.len() > 20_000, "a screenshot of {} bytes", png.len());
}
