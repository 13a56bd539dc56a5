//! `coordinator plot DIR`: figures of a finished run, drawn from `DIR/trajectory.csv` (and
//! `DIR/lyapunov.csv` when present) into `DIR/plots/` as PNG and SVG: `x1` (x_{i,1}(t)), `y`
//! (y_i(t)), `eta` (η_g(t), with dynamic edges), `gains` (adaptive gains, when any),
//! `sync_error` (max_i |y_i − ȳ|, log scale) and `lyapunov` (V(t) or W(t)).
//!
//! Text is drawn with DejaVu Sans, embedded in the executable (`assets/fonts/`, licence in
//! `assets/fonts/LICENSE-DejaVu.txt`), so no font or system library is needed at run time.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, anyhow, bail};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::metrics::is_gain;

/// DejaVu Sans (Bitstream Vera licence, see assets/fonts/LICENSE-DejaVu.txt).
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// Figure size in pixels.
const SIZE: (u32, u32) = (1000, 600);
/// Zeros on a log axis are drawn at this value.
const LOG_FLOOR: f64 = 1e-16;
/// Points per series after min/max decimation (two per bucket): plenty for 1000 px.
const BUCKETS: usize = 1500;

/// Tableau 10: distinct, colour-blind friendly.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Registers the embedded font as plotters' `sans-serif` (once per process).
fn register_fonts() -> anyhow::Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS).is_ok()
    });
    if ok {
        Ok(())
    } else {
        bail!("the embedded DejaVu Sans font could not be loaded")
    }
}

/// A CSV file as named columns.
struct Table {
    header: Vec<String>,
    columns: Vec<Vec<f64>>,
}

impl Table {
    fn read(path: &Path) -> anyhow::Result<Self> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_path(path)
            .with_context(|| format!("reading {}", path.display()))?;
        let header: Vec<String> = reader
            .headers()
            .with_context(|| format!("reading {}", path.display()))?
            .iter()
            .map(str::to_string)
            .collect();
        let mut columns = vec![Vec::new(); header.len()];
        for (r, record) in reader.records().enumerate() {
            let record = record.with_context(|| format!("{}: row {}", path.display(), r + 2))?;
            for (c, field) in record.iter().enumerate() {
                let v: f64 = field.trim().parse().map_err(|e| {
                    anyhow!(
                        "{}:{}: column {}: {field:?} is not a number: {e}",
                        path.display(),
                        r + 2,
                        header.get(c).map_or("?", String::as_str)
                    )
                })?;
                columns[c].push(v);
            }
        }
        Ok(Self { header, columns })
    }

    fn column(&self, name: &str) -> Option<&[f64]> {
        self.header
            .iter()
            .position(|h| h == name)
            .map(|c| self.columns[c].as_slice())
    }

    fn t(&self) -> anyhow::Result<&[f64]> {
        self.column("t").ok_or_else(|| anyhow!("no `t` column"))
    }
}

/// One line of a figure.
struct Series {
    label: String,
    points: Vec<(f64, f64)>,
}

/// One figure, written as `<stem>.png` and `<stem>.svg`.
struct Figure {
    stem: &'static str,
    title: String,
    y_label: String,
    series: Vec<Series>,
    log_y: bool,
    /// Horizontal reference lines (value, label), drawn dashed in grey.
    references: Vec<(f64, String)>,
}

/// Keeps, for each of `buckets` runs of consecutive points, the smallest and the largest (in
/// time order): the envelope of an oscillation survives, unlike plain subsampling.
fn decimate(points: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    if points.len() <= 2 * buckets {
        return points.to_vec();
    }
    let per = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets + 2);
    for chunk in points.chunks(per) {
        let (mut lo, mut hi) = (0, 0);
        for (k, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = k;
            }
            if p.1 > chunk[hi].1 {
                hi = k;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    if out.last() != points.last() {
        out.extend(points.last());
    }
    out
}

fn series(t: &[f64], values: &[f64], label: String) -> Series {
    Series {
        label,
        points: t
            .iter()
            .zip(values)
            .filter(|(t, v)| t.is_finite() && v.is_finite())
            .map(|(&t, &v)| (t, v))
            .collect(),
    }
}

/// Columns `<prefix><k>.<quantity>` for k = 1, 2, … while they exist.
fn numbered<'a>(table: &'a Table, prefix: &str, quantity: &str) -> Vec<(usize, &'a [f64])> {
    (1..)
        .map_while(|k| {
            table
                .column(&format!("{prefix}{k}.{quantity}"))
                .map(|c| (k, c))
        })
        .collect()
}

/// A readable legend entry for a gain column: `k (node 2)`, `k_3 (node 1)`, `κ (edge 4)`.
fn gain_label(column: &str) -> String {
    let (who, q) = column.split_once('.').unwrap_or((column, ""));
    let who = who
        .strip_prefix("node")
        .map(|n| format!("node {n}"))
        .or_else(|| who.strip_prefix("edge").map(|g| format!("edge {g}")))
        .unwrap_or_else(|| who.to_string());
    let q = if q == "kappa" { "κ" } else { q };
    format!("{q} ({who})")
}

fn figures(table: &Table, lyapunov: Option<&Table>, name: &str, kind: &str) -> Vec<Figure> {
    let Ok(t) = table.t() else {
        return Vec::new();
    };
    let mut figs = Vec::new();
    let x1 = numbered(table, "node", "x1");
    if !x1.is_empty() {
        figs.push(Figure {
            stem: "x1",
            title: format!("{name}: first plant state x_i,1(t)"),
            y_label: "x_i,1".into(),
            series: x1
                .iter()
                .map(|(i, c)| series(t, c, format!("node {i}")))
                .collect(),
            log_y: false,
            references: Vec::new(),
        });
    }
    let ys = numbered(table, "node", "y");
    if !ys.is_empty() {
        figs.push(Figure {
            stem: "y",
            title: format!("{name}: outputs y_i(t)"),
            y_label: "y_i".into(),
            series: ys
                .iter()
                .map(|(i, c)| series(t, c, format!("node {i}")))
                .collect(),
            log_y: false,
            references: Vec::new(),
        });
    }
    let eta = numbered(table, "edge", "eta");
    if !eta.is_empty() {
        figs.push(Figure {
            stem: "eta",
            title: format!("{name}: dynamic edge states η_g(t)"),
            y_label: "η_g".into(),
            series: eta
                .iter()
                .map(|(g, c)| series(t, c, format!("edge {g}")))
                .collect(),
            log_y: false,
            references: Vec::new(),
        });
    }
    let gains: Vec<Series> = table
        .header
        .iter()
        .zip(&table.columns)
        .filter(|(h, _)| h.split_once('.').is_some_and(|(_, q)| is_gain(q)))
        .map(|(h, c)| series(t, c, gain_label(h)))
        .collect();
    if !gains.is_empty() {
        figs.push(Figure {
            stem: "gains",
            title: format!("{name}: adaptive gains"),
            y_label: "gain".into(),
            series: gains,
            log_y: false,
            references: Vec::new(),
        });
    }
    if !ys.is_empty() {
        let sync: Vec<f64> = (0..t.len())
            .map(|r| {
                let mean = ys.iter().map(|(_, c)| c[r]).sum::<f64>() / ys.len() as f64;
                let e = ys
                    .iter()
                    .map(|(_, c)| (c[r] - mean).abs())
                    .fold(0.0, f64::max);
                e.max(LOG_FLOOR)
            })
            .collect();
        figs.push(Figure {
            stem: "sync_error",
            title: format!("{name}: output sync error"),
            y_label: "max_i |y_i − ȳ|".into(),
            series: vec![series(t, &sync, "max_i |y_i − ȳ|".into())],
            log_y: true,
            references: vec![(1e-3, "1e-3".into()), (1e-6, "1e-6".into())],
        });
    }
    if let Some(l) = lyapunov
        && let (Ok(lt), Some(v)) = (l.t(), l.column("V"))
    {
        let (symbol, which) = match kind {
            "theorem2" => ("W", "Theorem 2"),
            "theorem1" => ("V", "Theorem 1"),
            _ => ("V", "Lyapunov function"),
        };
        figs.push(Figure {
            stem: "lyapunov",
            title: format!("{name}: {which} Lyapunov function {symbol}(t)"),
            y_label: symbol.into(),
            series: vec![series(lt, v, format!("{symbol}(t)"))],
            log_y: false,
            references: Vec::new(),
        });
    }
    figs
}

/// `[lo, hi]` of every finite y, padded; never empty.
fn y_range(fig: &Figure) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &fig.series {
        for &(_, y) in &s.points {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    if fig.log_y {
        for &(v, _) in &fig.references {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() || !hi.is_finite() {
        return if fig.log_y { (1e-3, 1.0) } else { (-1.0, 1.0) };
    }
    if fig.log_y {
        let lo = lo.max(LOG_FLOOR);
        let hi = hi.max(lo * 10.0);
        (lo / 3.0, hi * 3.0)
    } else if hi - lo < 1e-12 * hi.abs().max(1.0) {
        let pad = 0.5 * hi.abs().max(1.0);
        (lo - pad, hi + pad)
    } else {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    }
}

fn x_range(fig: &Figure) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &fig.series {
        if let (Some(a), Some(b)) = (s.points.first(), s.points.last()) {
            lo = lo.min(a.0);
            hi = hi.max(b.0);
        }
    }
    if !lo.is_finite() || hi <= lo {
        (0.0, lo.max(0.0) + 1.0)
    } else {
        (lo, hi)
    }
}

/// The corner whose box (a third of the width, `rows` legend lines high) holds the fewest
/// data points, so the legend hides as little as possible.
fn legend_corner(fig: &Figure, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> SeriesLabelPosition {
    let fy = |y: f64| {
        if fig.log_y {
            (y.max(LOG_FLOOR).ln() - y0.ln()) / (y1.ln() - y0.ln())
        } else {
            (y - y0) / (y1 - y0)
        }
    };
    let height = (0.06 * fig.series.len() as f64 + 0.04).min(0.9);
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let mut counts = [0usize; 4];
    for s in &fig.series {
        for &(x, y) in &s.points {
            let (u, v) = ((x - x0) / (x1 - x0), fy(y));
            for (k, &(_, right, upper)) in corners.iter().enumerate() {
                let in_x = if right { u > 0.7 } else { u < 0.3 };
                let in_y = if upper { v > 1.0 - height } else { v < height };
                counts[k] += usize::from(in_x && in_y);
            }
        }
    }
    let best = (0..4).min_by_key(|&k| counts[k]).unwrap_or(0);
    corners[best].0.clone()
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("{e}")
}

/// Draws one figure onto any plotters backend.
fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure) -> anyhow::Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let (x0, x1) = x_range(fig);
    let (y0, y1) = y_range(fig);
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(&fig.title, ("sans-serif", 26))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(90);
    let decimated: Vec<Vec<(f64, f64)>> = fig
        .series
        .iter()
        .map(|s| decimate(&s.points, BUCKETS))
        .collect();
    let style = |k: usize| {
        let c = PALETTE[k % PALETTE.len()];
        // Past ten series, thinner lines tell the repeated colours apart.
        let w = if k < PALETTE.len() { 2 } else { 1 };
        c.stroke_width(w)
    };
    macro_rules! body {
        ($chart:ident, $yfmt:expr) => {{
            $chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(fig.y_label.as_str())
                .label_style(("sans-serif", 17))
                .axis_desc_style(("sans-serif", 20))
                .x_label_formatter(&|v: &f64| format_tick(*v))
                .y_label_formatter($yfmt)
                .x_labels(12)
                .y_labels(10)
                .light_line_style(WHITE)
                .bold_line_style(RGBColor(225, 225, 225))
                .draw()
                .map_err(err)?;
            for (v, label) in &fig.references {
                let grey = RGBColor(120, 120, 120);
                $chart
                    .draw_series(DashedLineSeries::new(
                        vec![(x0, *v), (x1, *v)],
                        8,
                        6,
                        grey.stroke_width(1),
                    ))
                    .map_err(err)?;
                $chart
                    .draw_series(std::iter::once(Text::new(
                        label.clone(),
                        (x0 + 0.005 * (x1 - x0), *v),
                        ("sans-serif", 15).into_font().color(&grey),
                    )))
                    .map_err(err)?;
            }
            for (k, (s, pts)) in fig.series.iter().zip(&decimated).enumerate() {
                let st = style(k);
                $chart
                    .draw_series(LineSeries::new(pts.iter().copied(), st))
                    .map_err(err)?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], st));
            }
            $chart
                .configure_series_labels()
                .position(legend_corner(fig, (x0, x1), (y0, y1)))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(160, 160, 160))
                .label_font(("sans-serif", 16))
                .draw()
                .map_err(err)?;
        }};
    }
    if fig.log_y {
        let mut chart = builder
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
            .map_err(err)?;
        body!(chart, &|v: &f64| format!("{v:.0e}"));
    } else {
        let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?;
        body!(chart, &|v: &f64| format_tick(*v));
    }
    root.present().map_err(err)?;
    Ok(())
}

/// A compact linear-axis tick label.
fn format_tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" { "0".into() } else { s.into() }
    }
}

/// The run's name for titles: `topology` of `summary.json`, else the directory's name.
fn run_info(dir: &Path) -> (String, String) {
    let summary: Option<serde_json::Value> = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok());
    let name = summary
        .as_ref()
        .and_then(|s| s["topology"].as_str().map(str::to_string))
        .or_else(|| {
            dir.canonicalize()
                .ok()
                .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
        })
        .unwrap_or_else(|| "run".into());
    let kind = summary
        .as_ref()
        .and_then(|s| s["lyapunov"]["kind"].as_str().map(str::to_string))
        .unwrap_or_default();
    (name, kind)
}

/// Draws every figure of the run in `dir` into `dir/plots/`; returns the files written.
pub fn plot_dir(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    register_fonts()?;
    let trajectory = Table::read(&dir.join("trajectory.csv"))?;
    if trajectory.t()?.is_empty() {
        bail!(
            "{}: no records to plot",
            dir.join("trajectory.csv").display()
        );
    }
    let lpath = dir.join("lyapunov.csv");
    let lyapunov = if lpath.is_file() {
        Some(Table::read(&lpath)?)
    } else {
        None
    };
    let (name, kind) = run_info(dir);
    let out = dir.join("plots");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut written = Vec::new();
    for fig in figures(&trajectory, lyapunov.as_ref(), &name, &kind) {
        let png = out.join(format!("{}.png", fig.stem));
        draw(BitMapBackend::new(&png, SIZE).into_drawing_area(), &fig)
            .with_context(|| format!("drawing {}", png.display()))?;
        written.push(png);
        let svg = out.join(format!("{}.svg", fig.stem));
        draw(SVGBackend::new(&svg, SIZE).into_drawing_area(), &fig)
            .with_context(|| format!("drawing {}", svg.display()))?;
        written.push(svg);
    }
    Ok(written)
}

/// `coordinator plot DIR`: draws the figures and returns the exit code (2: no trajectory.csv).
pub fn main(dir: &Path) -> u8 {
    if !dir.join("trajectory.csv").is_file() {
        eprintln!(
            "error: {}: no trajectory.csv (expected the output directory of `coordinator run`)",
            dir.display()
        );
        return crate::run::EXIT_BAD_INPUT;
    }
    match plot_dir(dir) {
        Ok(files) => {
            println!(
                "{} figures ({} files) in {}",
                files.len() / 2,
                files.len(),
                dir.join("plots").display()
            );
            0
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            crate::run::EXIT_FAILED
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_extremes_and_ends() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|k| (k as f64, (k as f64 * 0.01).sin()))
            .collect();
        let d = decimate(&pts, 100);
        assert!(d.len() <= 202);
        assert_eq!(d.first(), pts.first());
        assert_eq!(d.last(), pts.last());
        let max = d.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        assert!((max - 1.0).abs() < 1e-6);
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn labels() {
        assert_eq!(gain_label("node2.k"), "k (node 2)");
        assert_eq!(gain_label("node1.k_3"), "k_3 (node 1)");
        assert_eq!(gain_label("edge4.kappa"), "κ (edge 4)");
        assert_eq!(format_tick(0.5), "0.5");
        assert_eq!(format_tick(2.0), "2");
        assert_eq!(format_tick(-0.0), "0");
    }
}
