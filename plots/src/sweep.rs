//! `coordinator plot DIR` on a sweep's folder: each metric of `sweep.csv` against each swept
//! parameter (one PNG and SVG per pair in DIR/plots/).
//!
//! Seeds are replicates, never a parameter: per parameter value the figure draws the median
//! over the seeds as a line, their interquartile range as a band and every replicate as a
//! point. With a second swept parameter, each of its values is a line of its own colour.
//! A case that failed, or a metric that has no value in a completed case (a threshold the
//! sync error never went below), is marked with a red × on the figure's top edge at its
//! parameter value and counted in the legend: no case is dropped silently. A metric
//! spanning more than two decades gets a log axis.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::draw::{LEGEND_WIDTH, PALETTE, Sample, legend};
use super::text;

/// What the sweep plot wrote.
pub struct SweepReport {
    pub files: Vec<PathBuf>,
    pub skipped: Vec<String>,
}

/// The header and rows of sweep.csv (quoted fields may hold commas, quotes and line breaks;
/// rows of another length are kept as they are, so a damaged file still shows what it has).
fn table(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut records = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes())
        .into_records()
        .map_while(Result::ok)
        .map(|r| r.iter().map(str::to_string).collect::<Vec<String>>());
    let header = records.next().unwrap_or_default();
    (header, records.collect())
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

/// One parameter value of one line: the replicates' values and the cases without one.
#[derive(Debug, Default, PartialEq)]
pub struct Point {
    pub values: Vec<f64>,
    /// Completed cases with no value of the metric (never settled, or not recorded).
    pub unsettled: usize,
    /// Cases that did not complete.
    pub failed: usize,
}

impl Point {
    /// `(q1, median, q3)` of the values; `None` without values.
    pub fn quartiles(&self) -> Option<(f64, f64, f64)> {
        let mut v = self.values.clone();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let q = |f: f64| {
            let pos = f * (v.len() - 1) as f64;
            let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
            v[lo] + (pos - lo as f64) * (v[hi] - v[lo])
        };
        Some((q(0.25), q(0.5), q(0.75)))
    }
}

/// A line of a sweep figure: the other parameters' values (`gamma=2`, or empty), and per
/// value of the x parameter its point.
pub type Line = (String, Vec<(f64, Point)>);

/// The lines of metric column `m` against parameter column `p`: the cases grouped by the
/// other parameters (never by `seed`, whose cases are replicates), each group by its value
/// of `p`; rows whose `p` is not a number are left to the caller's count.
pub fn lines(
    header: &[String],
    rows: &[Vec<String>],
    params: &[usize],
    status: usize,
    p: usize,
    m: usize,
) -> Vec<Line> {
    let mut groups: BTreeMap<String, BTreeMap<u64, (f64, Point)>> = BTreeMap::new();
    for r in rows {
        let Some(x) = r.get(p).and_then(|x| x.parse::<f64>().ok()) else {
            continue;
        };
        let key = params
            .iter()
            .filter(|&&q| q != p)
            .map(|&q| {
                let name = header[q].rsplit('.').next().unwrap_or(&header[q]);
                format!("{name}={}", r.get(q).map_or("", String::as_str))
            })
            .collect::<Vec<_>>()
            .join(", ");
        let point = &mut groups
            .entry(key)
            .or_default()
            .entry(x.to_bits())
            .or_insert_with(|| (x, Point::default()))
            .1;
        let completed = r.get(status).is_some_and(|s| s == "completed");
        match r.get(m).and_then(|v| v.parse::<f64>().ok()) {
            Some(v) if completed && v.is_finite() => point.values.push(v),
            _ if completed => point.unsettled += 1,
            _ => point.failed += 1,
        }
    }
    groups
        .into_iter()
        .map(|(k, pts)| {
            let mut pts: Vec<(f64, Point)> = pts.into_values().collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            (k, pts)
        })
        .collect()
}

pub fn plot(dir: &Path) -> anyhow::Result<SweepReport> {
    super::register_fonts()?;
    let path = dir.join("sweep.csv");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let (header, rows) = table(&text);
    let col = |name: &str| header.iter().position(|h| h == name);
    let status = col("status").context("sweep.csv has no status column")?;
    let seed = col("seed");
    // The swept parameters; `seed` gives replicates, not a parameter.
    let params: Vec<usize> = (1..status).filter(|&c| Some(c) != seed).collect();
    let replicates = seed.map_or(1, |s| {
        let mut seeds: Vec<&str> = rows
            .iter()
            .filter_map(|r| r.get(s))
            .map(String::as_str)
            .collect();
        seeds.sort_unstable();
        seeds.dedup();
        seeds.len()
    });
    let metrics: Vec<usize> = (status + 1..header.len())
        .filter(|&c| header[c] != "error")
        .collect();
    let out = dir.join("plots");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut report = SweepReport {
        files: Vec::new(),
        skipped: Vec::new(),
    };
    if params.is_empty() {
        report.skipped.push(format!(
            "every metric: only the seed varies ({replicates} replicates of one case; sweep.csv lists them)"
        ));
    }
    for &p in &params {
        for &m in &metrics {
            let lines = lines(&header, &rows, &params, status, p, m);
            let mut xs: Vec<u64> = lines
                .iter()
                .flat_map(|(_, pts)| pts.iter().map(|(x, _)| x.to_bits()))
                .collect();
            xs.sort_unstable();
            xs.dedup();
            if xs.len() < 2 {
                report.skipped.push(format!(
                    "{} vs {}: fewer than two numeric parameter values",
                    header[m], header[p]
                ));
                continue;
            }
            let stem = format!("{}-vs-{}", clean(&header[m]), clean(&header[p]));
            let figure = SweepFigure {
                lines: &lines,
                x_name: &header[p],
                y_name: &header[m],
                replicates,
            };
            let png = out.join(format!("{stem}.png"));
            draw(BitMapBackend::new(&png, SIZE).into_drawing_area(), &figure)
                .with_context(|| format!("drawing {}", png.display()))?;
            let svg = out.join(format!("{stem}.svg"));
            draw(SVGBackend::new(&svg, SIZE).into_drawing_area(), &figure)
                .with_context(|| format!("drawing {}", svg.display()))?;
            report.files.extend([png, svg]);
        }
    }
    Ok(report)
}

/// Pixel size of a sweep figure (the legend column included).
const SIZE: (u32, u32) = (1100, 580);
const RED: RGBColor = RGBColor(200, 0, 0);

struct SweepFigure<'a> {
    lines: &'a [Line],
    x_name: &'a str,
    y_name: &'a str,
    replicates: usize,
}

/// Whether `values` (all > 0) span more than two decades.
fn wants_log(values: impl Iterator<Item = f64> + Clone) -> bool {
    let positive = values.clone().all(|v| v > 0.0);
    let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(l, h), v| (l.min(v), h.max(v)));
    positive && hi / lo > 100.0
}

fn padded((lo, hi): (f64, f64), log: bool) -> (f64, f64) {
    if log {
        (lo / 1.5, hi * 1.5)
    } else if hi <= lo {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        (lo - d, hi + d)
    } else {
        let d = 0.05 * (hi - lo);
        (lo - d, hi + d)
    }
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &SweepFigure) -> anyhow::Result<()> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("{e}");
    root.fill(&WHITE).map_err(e)?;
    let xs = fig
        .lines
        .iter()
        .flat_map(|(_, pts)| pts.iter().map(|p| p.0));
    let ys = fig
        .lines
        .iter()
        .flat_map(|(_, pts)| pts.iter().flat_map(|p| p.1.values.iter().copied()));
    let log_x = wants_log(xs.clone());
    let log_y = wants_log(ys.clone());
    let range = |v: &mut dyn Iterator<Item = f64>| {
        v.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
            (l.min(x), h.max(x))
        })
    };
    let (x0, x1) = padded(range(&mut xs.clone()), log_x);
    // No case with a value (none settled): an axis of 0 … 1 under the × marks.
    let (y0, y1) = match range(&mut ys.clone()) {
        (lo, hi) if lo <= hi => padded((lo, hi), log_y),
        _ => (0.0, 1.0),
    };
    let title = format!(
        "{} against {}: median and interquartile range over {} seed{}",
        fig.y_name,
        fig.x_name,
        fig.replicates,
        if fig.replicates == 1 { "" } else { "s" }
    );
    let title_lines = text::wrap(&title, SIZE.0 - 40, |l| {
        FontDesc::new(FontFamily::SansSerif, 21.0, FontStyle::Normal)
            .box_size(l)
            .map_or(l.len() as u32 * 12, |b| b.0)
    });
    let (head, body) = root.split_vertically(14 + 26 * title_lines.len() as u32);
    for (k, l) in title_lines.iter().enumerate() {
        head.draw(&Text::new(
            l.clone(),
            (20, 8 + 26 * k as i32),
            ("sans-serif", 21).into_font(),
        ))
        .map_err(e)?;
    }
    let (area, legend_area) = body.split_horizontally(SIZE.0 - LEGEND_WIDTH);
    let unsettled: usize = fig
        .lines
        .iter()
        .flat_map(|(_, p)| p)
        .map(|p| p.1.unsettled)
        .sum();
    let failed: usize = fig
        .lines
        .iter()
        .flat_map(|(_, p)| p)
        .map(|p| p.1.failed)
        .sum();
    let mut entries: Vec<(Sample, String)> = Vec::new();
    let top: i32;
    macro_rules! body {
        ($chart:ident) => {{
            let fmt = |v: &f64| super::draw::format_tick(*v);
            let logfmt = |v: &f64| text::power_of_ten(*v);
            $chart
                .configure_mesh()
                .x_desc(fig.x_name)
                .y_desc(fig.y_name)
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 17))
                .x_label_formatter(if log_x { &logfmt } else { &fmt })
                .y_label_formatter(if log_y { &logfmt } else { &fmt })
                .light_line_style(WHITE)
                .bold_line_style(RGBColor(225, 225, 225))
                .draw()
                .map_err(e)?;
            top = $chart.plotting_area().get_base_pixel().1 - area.get_base_pixel().1;
            for (k, (name, pts)) in fig.lines.iter().enumerate() {
                let color = PALETTE[k % PALETTE.len()];
                let q: Vec<(f64, (f64, f64, f64))> = pts
                    .iter()
                    .filter_map(|(x, p)| p.quartiles().map(|q| (*x, q)))
                    .collect();
                if q.len() > 1 {
                    let mut poly: Vec<(f64, f64)> = q.iter().map(|(x, q)| (*x, q.2)).collect();
                    poly.extend(q.iter().rev().map(|(x, q)| (*x, q.0)));
                    $chart
                        .draw_series(std::iter::once(Polygon::new(
                            poly,
                            color.mix(0.22).filled(),
                        )))
                        .map_err(e)?;
                }
                $chart
                    .draw_series(LineSeries::new(
                        q.iter().map(|(x, q)| (*x, q.1)),
                        color.stroke_width(2),
                    ))
                    .map_err(e)?;
                $chart
                    .draw_series(
                        pts.iter()
                            .flat_map(|(x, p)| p.values.iter().map(move |v| (*x, *v)))
                            .map(|p| Circle::new(p, 3, color.stroke_width(1))),
                    )
                    .map_err(e)?;
                // Cases without a value: a red × on the top edge, with their count.
                for (x, p) in pts.iter().filter(|(_, p)| p.unsettled + p.failed > 0) {
                    let what = match (p.unsettled, p.failed) {
                        (u, 0) => format!("{u}/{}", u + p.values.len()),
                        (0, f) => format!("{f} failed"),
                        (u, f) => format!("{u}/{} + {f} failed", u + p.values.len() + f),
                    };
                    $chart
                        .draw_series(std::iter::once(
                            EmptyElement::at((*x, y1))
                                + Cross::new((0, 0), 6, RED.stroke_width(2))
                                + Text::new(
                                    what,
                                    (9, -2),
                                    ("sans-serif", 14).into_font().color(&RED),
                                ),
                        ))
                        .map_err(e)?;
                }
                let label = if name.is_empty() {
                    "median".to_string()
                } else {
                    format!("median, {name}")
                };
                entries.push((
                    Sample::Line {
                        color,
                        dashed: false,
                        width: 2,
                    },
                    label,
                ));
            }
            entries.push((Sample::Band(0.22), "25–75 % of the seeds".into()));
            entries.push((Sample::Circle, "one seed's value".into()));
            if unsettled + failed > 0 {
                let mut what = Vec::new();
                if unsettled > 0 {
                    what.push(format!("{unsettled} never settled"));
                }
                if failed > 0 {
                    what.push(format!("{failed} failed"));
                }
                entries.push((
                    Sample::Cross,
                    format!(
                        "cases without a value: {} (n/m at a ×: n of m seeds)",
                        what.join(", ")
                    ),
                ));
            }
        }};
    }
    let mut builder = ChartBuilder::on(&area);
    builder
        .margin(14)
        .margin_right(6)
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
    legend(&legend_area, &entries, top)?;
    root.present().map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(case: &str, gamma: &str, seed: &str, status: &str, v: &str) -> Vec<String> {
        [case, gamma, seed, status, v]
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    #[test]
    fn seeds_are_replicates_and_cases_without_a_value_are_counted() {
        let header: Vec<String> = ["case", "gamma", "seed", "status", "settles"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let rows = vec![
            row("a", "1", "1", "completed", "3"),
            row("b", "1", "2", "completed", "5"),
            row("c", "1", "3", "completed", "4"),
            row("d", "4", "1", "completed", ""),
            row("e", "4", "2", "failed", ""),
            row("f", "4", "3", "completed", "9"),
        ];
        let l = lines(&header, &rows, &[1], 3, 1, 4);
        assert_eq!(l.len(), 1, "seed is no parameter: one line");
        let (name, pts) = &l[0];
        assert!(name.is_empty());
        assert_eq!(pts.len(), 2);
        assert_eq!(pts[0].0, 1.0);
        assert_eq!(pts[0].1.quartiles(), Some((3.5, 4.0, 4.5)));
        assert_eq!(
            pts[1].1,
            Point {
                values: vec![9.0],
                unsettled: 1,
                failed: 1
            }
        );
    }
}
