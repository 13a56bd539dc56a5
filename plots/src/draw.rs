//! Draws a [`Figure`] onto a plotters backend.
//!
//! Axes, grid, text and legend are plotters'. The data lines are not: plotters draws a line
//! wider than one pixel as one polygon per segment with truncated corners, which makes a
//! smooth curve jitter and breaks steep short segments (dips on a log axis) into dots and
//! bars. Lines are therefore decimated per pixel column ([`super::decimate`]), mapped to
//! pixels, and, on a bitmap, rasterised here as one continuous Bresenham polyline with a
//! 2×2 pixel brush (1×1 for the thin lines past ten colours; no anti-aliasing, no gaps). An SVG gets the same pixel polyline as one
//! `stroke-width: 2` path, which the viewer joins.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::decimate::{LOG_FLOOR, decimate, segments};
use super::figures::{Figure, Panel};
use super::info::Stop;

/// Figure width in pixels.
pub const WIDTH: u32 = 1000;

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
const STOP_RED: RGBColor = RGBColor(200, 0, 0);
const GREY: RGBColor = RGBColor(120, 120, 120);
const EVENT_BLUE: RGBColor = RGBColor(40, 90, 200);
/// Dash pattern in pixels (on, off).
const DASH: (f64, f64) = (9.0, 6.0);

/// Figure height in pixels: one panel 600, each further panel adds room.
pub fn height(panels: usize) -> u32 {
    if panels <= 1 {
        600
    } else {
        100 + 250 * panels as u32
    }
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

/// `[lo, hi]` of every finite y (clamped on a log axis), padded; never empty.
pub fn y_range(panel: &Panel) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &panel.series {
        for seg in segments(&s.points, panel.log_y) {
            for (_, y) in seg {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    if panel.log_y {
        for &(v, _) in &panel.references {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() || !hi.is_finite() {
        return if panel.log_y {
            (1e-3, 1.0)
        } else {
            (-1.0, 1.0)
        };
    }
    if panel.log_y {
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

/// The shared time axis: the finite times of every line, and the stop marker.
pub fn x_range(fig: &Figure, stop: Option<&Stop>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in fig.panels.iter().flat_map(|p| &p.series) {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
    }
    if let Some(s) = stop {
        lo = lo.min(s.t);
        hi = hi.max(s.t);
    }
    if !lo.is_finite() || hi <= lo {
        (lo.min(0.0), lo.max(0.0) + 1.0)
    } else if stop.is_some_and(|s| s.t >= hi) {
        // Room to the right of the marker, so that it does not hide in the frame.
        (lo, hi + 0.02 * (hi - lo))
    } else {
        (lo, hi)
    }
}

/// The corner whose box (a third of the width, as high as the legend) holds the fewest
/// data points, so the legend hides as little as possible.
fn legend_corner(panel: &Panel, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> SeriesLabelPosition {
    let fy = |y: f64| {
        if panel.log_y {
            (y.max(LOG_FLOOR).ln() - y0.ln()) / (y1.ln() - y0.ln())
        } else {
            (y - y0) / (y1 - y0)
        }
    };
    let height = (0.08 * (legend_entries(panel.series.len()) + 2) as f64 + 0.04).min(0.9);
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let mut counts = [0usize; 4];
    for s in &panel.series {
        for &(x, y) in &s.points {
            if !(x.is_finite() && y.is_finite()) {
                continue;
            }
            let (u, v) = ((x - x0) / (x1 - x0), fy(y));
            for (k, &(_, right, upper)) in corners.iter().enumerate() {
                let in_x = if right { u > 0.65 } else { u < 0.35 };
                let in_y = if upper { v > 1.0 - height } else { v < height };
                counts[k] += usize::from(in_x && in_y);
            }
        }
    }
    let best = (0..4).min_by_key(|&k| counts[k]).unwrap_or(0);
    corners[best].0.clone()
}

/// How many lines get their own legend entry: all up to 12, else the first 10 and a
/// "… and N more lines" entry (a legend of 64 nodes would cover the plot).
pub fn legend_entries(lines: usize) -> usize {
    if lines <= 12 { lines } else { 10 }
}

/// A pixel polyline cut into dashes (`DASH`), continuing the pattern across vertices.
pub fn dashes(points: &[(i32, i32)]) -> Vec<Vec<(i32, i32)>> {
    let (on, off) = DASH;
    let mut out = Vec::new();
    let mut current: Vec<(i32, i32)> = Vec::new();
    let mut phase = 0.0; // distance into the current on+off period
    for w in points.windows(2) {
        let (a, b) = (
            (w[0].0 as f64, w[0].1 as f64),
            (w[1].0 as f64, w[1].1 as f64),
        );
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let at = |s: f64| {
            let f = if len > 0.0 { s / len } else { 0.0 };
            (
                (a.0 + f * (b.0 - a.0)).round() as i32,
                (a.1 + f * (b.1 - a.1)).round() as i32,
            )
        };
        let mut s = 0.0;
        while s < len {
            let drawing = phase < on;
            let left = if drawing {
                on - phase
            } else {
                on + off - phase
            };
            let step = left.min(len - s);
            if drawing {
                if current.is_empty() {
                    current.push(at(s));
                }
                current.push(at(s + step));
            }
            s += step;
            phase += step;
            if phase >= on && drawing && current.len() > 1 {
                out.push(std::mem::take(&mut current));
            }
            if phase >= on + off {
                phase = 0.0;
            }
        }
    }
    if current.len() > 1 {
        out.push(current);
    }
    out
}

/// The pixels of the segment a→b (Bresenham: 8-connected, one pixel per step).
pub fn bresenham(a: (i32, i32), b: (i32, i32), mut put: impl FnMut(i32, i32)) {
    let (dx, dy) = ((b.0 - a.0).abs(), -(b.1 - a.1).abs());
    let (sx, sy) = (
        if a.0 < b.0 { 1 } else { -1 },
        if a.1 < b.1 { 1 } else { -1 },
    );
    let (mut x, mut y, mut e) = (a.0, a.1, dx + dy);
    loop {
        put(x, y);
        if (x, y) == b {
            break;
        }
        let e2 = 2 * e;
        if e2 >= dy {
            e += dy;
            x += sx;
        }
        if e2 <= dx {
            e += dx;
            y += sy;
        }
    }
}

/// Strokes a pixel polyline 2 px wide (1 px when `thin`): rasterised here on a bitmap, one
/// path in an SVG.
fn stroke<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    points: &[(i32, i32)],
    color: RGBColor,
    bitmap: bool,
    thin: bool,
) -> anyhow::Result<()> {
    let width = if thin { 1 } else { 2 };
    if points.is_empty() {
        return Ok(());
    }
    if !bitmap {
        if points.len() == 1 {
            return area
                .draw(&Circle::new(points[0], 1, color.filled()))
                .map_err(err);
        }
        return area
            .draw(&PathElement::new(
                points.to_vec(),
                color.stroke_width(width),
            ))
            .map_err(err);
    }
    let (w, h) = area.dim_in_pixel();
    let mut result = Ok(());
    let brush: &[(i32, i32)] = if thin {
        &[(0, 0)]
    } else {
        &[(0, 0), (1, 0), (0, 1), (1, 1)]
    };
    let mut put = |x: i32, y: i32| {
        for &(dx, dy) in brush {
            let (px, py) = (x + dx, y + dy);
            if px >= 0 && py >= 0 && (px as u32) < w && (py as u32) < h && result.is_ok() {
                result = area.draw_pixel((px, py), &color);
            }
        }
    };
    if points.len() == 1 {
        put(points[0].0, points[0].1);
    }
    for seg in points.windows(2) {
        bresenham(seg[0], seg[1], &mut put);
    }
    result.map_err(err)
}

/// Draws `fig` (title, panels stacked over one time axis, stop marker) onto `root`.
pub fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &Figure,
    stop: Option<&Stop>,
    events: &[(f64, String)],
    bitmap: bool,
) -> anyhow::Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let title = match stop {
        Some(s) => format!("{} — {}", fig.title, s.title()),
        None => fig.title.clone(),
    };
    let body = root.titled(&title, ("sans-serif", 24)).map_err(err)?;
    let xr = x_range(fig, stop);
    let areas = body.split_evenly((fig.panels.len().max(1), 1));
    for (panel, area) in fig.panels.iter().zip(&areas) {
        draw_panel(area, panel, xr, stop, events, bitmap)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    (x0, x1): (f64, f64),
    stop: Option<&Stop>,
    events: &[(f64, String)],
    bitmap: bool,
) -> anyhow::Result<()> {
    let (y0, y1) = y_range(panel);
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(90);
    macro_rules! body {
        ($chart:ident, $yfmt:expr) => {{
            $chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(panel.y_label.as_str())
                .label_style(("sans-serif", 16))
                .axis_desc_style(("sans-serif", 19))
                .x_label_formatter(&|v: &f64| format_tick(*v))
                .y_label_formatter($yfmt)
                .x_labels(12)
                .y_labels(if panel.log_y { 10 } else { 8 })
                .light_line_style(WHITE)
                .bold_line_style(RGBColor(225, 225, 225))
                .draw()
                .map_err(err)?;
            let plot = $chart.plotting_area();
            let base = plot.get_base_pixel();
            let pixels = plot.strip_coord_spec();
            let (width, height) = plot.dim_in_pixel();
            let to_px = |p: &(f64, f64)| {
                let (a, b) = plot.map_coordinate(p);
                (a - base.0, b - base.1)
            };
            for (v, label) in &panel.references {
                let row = to_px(&(x0, *v)).1;
                for d in dashes(&[(0, row), (width as i32 - 1, row)]) {
                    pixels
                        .draw(&PathElement::new(d, GREY.stroke_width(1)))
                        .map_err(err)?;
                }
                pixels
                    .draw(&Text::new(
                        label.clone(),
                        (5, row + 2),
                        ("sans-serif", 14).into_font().color(&GREY),
                    ))
                    .map_err(err)?;
            }
            for s in &panel.series {
                let color = PALETTE[s.color % PALETTE.len()];
                // Past ten lines, thinner lines tell the repeated colours apart.
                let thin = s.color >= PALETTE.len();
                for seg in segments(&s.points, panel.log_y) {
                    let mut px: Vec<(i32, i32)> = decimate(&seg, (x0, x1), width as usize)
                        .iter()
                        .map(to_px)
                        .collect();
                    px.dedup();
                    if s.dashed {
                        for d in dashes(&px) {
                            stroke(&pixels, &d, color, bitmap, thin)?;
                        }
                    } else {
                        stroke(&pixels, &px, color, bitmap, thin)?;
                    }
                }
            }
            // Scheduled events: a dashed vertical line at each, labelled with its action.
            for (t, action) in events.iter().filter(|(t, _)| *t >= x0 && *t <= x1) {
                let col = to_px(&(*t, if panel.log_y { y1 } else { y0 })).0;
                for d in dashes(&[(col, 0), (col, height as i32 - 1)]) {
                    stroke(&pixels, &d, EVENT_BLUE, bitmap, true)?;
                }
                pixels
                    .draw(&Text::new(
                        action.clone(),
                        (col + 4, 4),
                        ("sans-serif", 13).into_font().color(&EVENT_BLUE),
                    ))
                    .map_err(err)?;
            }
            if let Some(stop) = stop {
                let col = to_px(&(stop.t, if panel.log_y { y1 } else { y0 })).0;
                for d in dashes(&[(col, 0), (col, height as i32 - 1)]) {
                    stroke(&pixels, &d, STOP_RED, bitmap, false)?;
                }
            }
            let listed = legend_entries(panel.series.len());
            for s in &panel.series[..listed] {
                let color = PALETTE[s.color % PALETTE.len()];
                let dashed = s.dashed;
                let width = if s.color >= PALETTE.len() { 1 } else { 2 };
                $chart
                    .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                    .map_err(err)?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| {
                        let st = color.stroke_width(width);
                        let (a, b) = if dashed {
                            ((0, 9), (15, 24))
                        } else {
                            ((0, 12), (12, 24))
                        };
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(a.0, 0), (a.1, 0)], st)
                            + PathElement::new(vec![(b.0, 0), (b.1, 0)], st)
                    });
            }
            if listed < panel.series.len() {
                $chart
                    .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                    .map_err(err)?
                    .label(format!("… and {} more lines", panel.series.len() - listed))
                    .legend(|(x, y)| EmptyElement::at((x, y)));
            }
            if let Some(stop) = stop {
                let mut label = format!("{} at t = {}", stop.what(), format_tick(stop.t));
                if let Some(k) = stop.step {
                    label.push_str(&format!(" (step {k})"));
                }
                if let Some(p) = &stop.participant {
                    label.push_str(&format!(": {p}"));
                }
                $chart
                    .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                    .map_err(err)?
                    .label(label)
                    .legend(|(x, y)| {
                        let st = STOP_RED.stroke_width(2);
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(12, -7), (12, -2)], st)
                            + PathElement::new(vec![(12, 2), (12, 7)], st)
                    });
            }
            $chart
                .configure_series_labels()
                .position(legend_corner(panel, (x0, x1), (y0, y1)))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(160, 160, 160))
                .label_font(("sans-serif", 15))
                .draw()
                .map_err(err)?;
        }};
    }
    if panel.log_y {
        let mut chart = builder
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
            .map_err(err)?;
        body!(chart, &|v: &f64| format!("{v:.0e}"));
    } else {
        let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?;
        body!(chart, &|v: &f64| format_tick(*v));
    }
    Ok(())
}

/// A compact tick label.
pub fn format_tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" { "0".into() } else { s.into() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bresenham_lines_are_gapless() {
        for (a, b) in [
            ((0, 0), (7, 3)),
            ((5, 9), (1, -20)),
            ((3, 3), (3, 3)),
            ((0, 0), (-4, 0)),
        ] {
            let mut px = Vec::new();
            bresenham(a, b, |x, y| px.push((x, y)));
            assert_eq!(px.first(), Some(&a));
            assert_eq!(px.last(), Some(&b));
            let steps = (b.0 - a.0).abs().max((b.1 - a.1).abs()) as usize;
            assert_eq!(px.len(), steps + 1, "{a:?}→{b:?}");
            assert!(
                px.windows(2)
                    .all(|w| (w[0].0 - w[1].0).abs() <= 1 && (w[0].1 - w[1].1).abs() <= 1),
                "a gap in {px:?}"
            );
        }
    }

    #[test]
    fn dashes_follow_the_pattern_across_vertices() {
        let d = dashes(&[(0, 0), (20, 0), (20, 20)]);
        // 40 px: on 0–9, off 9–15, on 15–24 (turning the corner at 20), off, on 30–39.
        assert_eq!(d[0], vec![(0, 0), (9, 0)]);
        assert_eq!(d[1], vec![(15, 0), (20, 0), (20, 4)]);
        assert_eq!(d.len(), 3);
        assert_eq!(d[2], vec![(20, 10), (20, 19)]);
    }

    #[test]
    fn long_legends_are_cut() {
        assert_eq!(legend_entries(4), 4);
        assert_eq!(legend_entries(12), 12);
        assert_eq!(legend_entries(64), 10);
    }

    #[test]
    fn tick_labels() {
        assert_eq!(format_tick(0.5), "0.5");
        assert_eq!(format_tick(2.0), "2");
        assert_eq!(format_tick(-0.0), "0");
        assert_eq!(format_tick(1e-6), "1.0e-6");
    }

    #[test]
    fn the_time_axis_reaches_a_stop_past_the_last_record() {
        let fig = Figure {
            stem: "y",
            title: String::new(),
            panels: vec![Panel {
                y_label: String::new(),
                series: vec![super::super::figures::Series {
                    label: String::new(),
                    sources: Vec::new(),
                    points: vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0)],
                    color: 0,
                    dashed: false,
                }],
                log_y: true,
                references: vec![(1e-6, String::new())],
            }],
        };
        assert_eq!(x_range(&fig, None), (0.0, 2.0));
        let stop = Stop {
            status: "failed".into(),
            t: 2.5,
            step: Some(250),
            participant: None,
        };
        assert_eq!(x_range(&fig, Some(&stop)), (0.0, 2.5 + 0.05));
        let (lo, hi) = y_range(&fig.panels[0]);
        assert!(lo <= 1e-6 && hi >= 3.0, "{lo} {hi}");
    }
}
