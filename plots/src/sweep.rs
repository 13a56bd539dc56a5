//! `coordinator plot DIR` on a sweep's folder: each metric of `sweep.csv` against each swept
//! parameter (one PNG and SVG per pair in DIR/plots/), completed cases as points joined in
//! parameter order (one line per other-parameter combination would need a legend per pair:
//! here every case is a point, and the median per parameter value a line). A metric spanning
//! more than two decades gets a log axis.

use std::path::{Path, PathBuf};

use anyhow::Context;
use plotters::prelude::*;

/// What the sweep plot wrote.
pub struct SweepReport {
    pub files: Vec<PathBuf>,
    pub skipped: Vec<String>,
}

/// Splits one CSV line (fields quoted by sweep.csv when they hold commas or quotes).
fn fields(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

fn clean(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

pub fn plot(dir: &Path) -> anyhow::Result<SweepReport> {
    super::register_fonts()?;
    let path = dir.join("sweep.csv");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header = fields(lines.next().unwrap_or_default());
    let rows: Vec<Vec<String>> = lines.map(fields).collect();
    let col = |name: &str| header.iter().position(|h| h == name);
    let status = col("status").context("sweep.csv has no status column")?;
    let params: Vec<usize> = (1..status).collect();
    let metrics: Vec<usize> = (status + 1..header.len())
        .filter(|&c| header[c] != "error")
        .collect();
    let completed: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r.get(status).is_some_and(|s| s == "completed"))
        .collect();
    let out = dir.join("plots");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut report = SweepReport {
        files: Vec::new(),
        skipped: Vec::new(),
    };
    for &p in &params {
        for &m in &metrics {
            let mut pts: Vec<(f64, f64)> = completed
                .iter()
                .filter_map(|r| {
                    let x = r.get(p)?.parse::<f64>().ok()?;
                    let y = r.get(m)?.parse::<f64>().ok()?;
                    (x.is_finite() && y.is_finite()).then_some((x, y))
                })
                .collect();
            if pts.len() < 2 {
                report.skipped.push(format!(
                    "{} vs {}: fewer than two numeric values",
                    header[m], header[p]
                ));
                continue;
            }
            pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
            let stem = format!("{}-vs-{}", clean(&header[m]), clean(&header[p]));
            let png = out.join(format!("{stem}.png"));
            draw(
                BitMapBackend::new(&png, (900, 560)).into_drawing_area(),
                &pts,
                &header[p],
                &header[m],
            )
            .with_context(|| format!("drawing {}", png.display()))?;
            let svg = out.join(format!("{stem}.svg"));
            draw(
                SVGBackend::new(&svg, (900, 560)).into_drawing_area(),
                &pts,
                &header[p],
                &header[m],
            )
            .with_context(|| format!("drawing {}", svg.display()))?;
            report.files.extend([png, svg]);
        }
    }
    Ok(report)
}

/// Whether `values` (all > 0) span more than two decades.
fn wants_log(values: impl Iterator<Item = f64> + Clone) -> bool {
    let positive = values.clone().all(|v| v > 0.0);
    let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(l, h), v| (l.min(v), h.max(v)));
    positive && hi / lo > 100.0
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    pts: &[(f64, f64)],
    x_name: &str,
    y_name: &str,
) -> anyhow::Result<()> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("{e}");
    root.fill(&WHITE).map_err(e)?;
    let (mut x0, mut x1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p.0), h.max(p.0))
        });
    let (mut y0, mut y1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p.1), h.max(p.1))
        });
    let log_x = wants_log(pts.iter().map(|p| p.0));
    let log_y = wants_log(pts.iter().map(|p| p.1));
    if x1 <= x0 {
        x0 -= 0.5;
        x1 += 0.5;
    }
    if y1 <= y0 {
        let d = if y0 == 0.0 { 1.0 } else { y0.abs() * 0.1 };
        y0 -= d;
        y1 += d;
    }
    // The median of the cases at each parameter value, joined.
    let mut medians: Vec<(f64, f64)> = Vec::new();
    let mut i = 0;
    while i < pts.len() {
        let j = pts[i..].iter().take_while(|p| p.0 == pts[i].0).count() + i;
        let ys: Vec<f64> = pts[i..j].iter().map(|p| p.1).collect();
        let m = if ys.len() % 2 == 1 {
            ys[ys.len() / 2]
        } else {
            0.5 * (ys[ys.len() / 2 - 1] + ys[ys.len() / 2])
        };
        medians.push((pts[i].0, m));
        i = j;
    }
    let title = format!("{y_name} vs {x_name}");
    let blue = RGBColor(31, 119, 180);
    macro_rules! body {
        ($chart:ident) => {{
            $chart
                .configure_mesh()
                .x_desc(x_name)
                .y_desc(y_name)
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 17))
                .draw()
                .map_err(e)?;
            $chart
                .draw_series(LineSeries::new(
                    medians.iter().copied(),
                    blue.stroke_width(2),
                ))
                .map_err(e)?;
            $chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, blue.filled())))
                .map_err(e)?;
        }};
    }
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(title, ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(90);
    match (log_x, log_y) {
        (false, false) => {
            let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(e)?;
            body!(chart);
        }
        (true, false) => {
            let mut chart = builder
                .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                .map_err(e)?;
            body!(chart);
        }
        (false, true) => {
            let mut chart = builder
                .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                .map_err(e)?;
            body!(chart);
        }
        (true, true) => {
            let mut chart = builder
                .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
                .map_err(e)?;
            body!(chart);
        }
    }
    root.present().map_err(e)?;
    Ok(())
}
