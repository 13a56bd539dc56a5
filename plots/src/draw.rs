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
use super::text;

/// Figure width in pixels: the panels and, right of them, their legends.
pub const WIDTH: u32 = 1200;

/// Tableau 10: distinct, colour-blind friendly.
pub const PALETTE: [RGBColor; 10] = [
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

/// Width of the legend column right of every panel (legends never cover data).
pub const LEGEND_WIDTH: u32 = 280;
/// Title font size and line height.
const TITLE_FONT: u32 = 22;
const TITLE_LINE: u32 = 28;
/// Legend font size and line height.
const LEGEND_FONT: u32 = 15;
const LEGEND_LINE: i32 = 19;

/// Height of the panels in pixels: one panel 560, each further panel adds room.
fn panels_height(panels: usize) -> u32 {
    if panels <= 1 {
        560
    } else {
        60 + 250 * panels as u32
    }
}

/// The figure's title as drawn: the run's name, then the figure's words with their
/// subscripts (a run name keeps its underscores), and how the run ended.
fn full_title(fig: &Figure, stop: Option<&Stop>) -> String {
    let title = match fig.title.split_once(": ") {
        Some((name, rest)) => format!("{name}: {}", text::subscripts(rest)),
        None => text::subscripts(&fig.title),
    };
    match stop {
        Some(s) => format!("{title} — {}", s.title()),
        None => title,
    }
}

/// Pixel width of `text` in the sans-serif font at `size` (an estimate of 0.6 em per
/// character when the font cannot measure).
fn text_width(text: &str, size: u32) -> u32 {
    FontDesc::new(FontFamily::SansSerif, size as f64, FontStyle::Normal)
        .box_size(text)
        .map_or(
            (text.chars().count() as f64 * 0.6 * size as f64) as u32,
            |b| b.0,
        )
}

/// The title's lines: wrapped at spaces to the figure's width.
pub fn title_lines(fig: &Figure, stop: Option<&Stop>) -> Vec<String> {
    text::wrap(&full_title(fig, stop), WIDTH - 40, |l| {
        text_width(l, TITLE_FONT)
    })
}

/// The figure's size in pixels: room for every title line and every panel.
pub fn size(fig: &Figure, stop: Option<&Stop>) -> (u32, u32) {
    let lines = title_lines(fig, stop).len() as u32;
    (
        WIDTH,
        16 + TITLE_LINE * lines + panels_height(fig.panels.len()),
    )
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
    for b in &panel.bands {
        for &(_, l, h) in &b.points {
            for y in [l, h] {
                let y = if panel.log_y { y.max(LOG_FLOOR) } else { y };
                if y.is_finite() {
                    lo = lo.min(y);
                    hi = hi.max(y);
                }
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

/// The shared time axis: the finite times of every line and map, and the stop marker.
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
    for h in fig.panels.iter().filter_map(|p| p.heat.as_ref()) {
        for &x in h.t.iter().filter(|x| x.is_finite()) {
            lo = lo.min(x);
            hi = hi.max(x);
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

/// Strokes a pixel polyline `width` px wide (1 to 3): rasterised here on a bitmap, one
/// path in an SVG.
pub fn stroke<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    points: &[(i32, i32)],
    color: RGBColor,
    bitmap: bool,
    width: u32,
) -> anyhow::Result<()> {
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
    let brush: Vec<(i32, i32)> = (0..width as i32)
        .flat_map(|dx| (0..width as i32).map(move |dy| (dx, dy)))
        .collect();
    let mut put = |x: i32, y: i32| {
        for &(dx, dy) in &brush {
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

/// Draws `fig` (title, panels stacked over one time axis, legends beside them, stop
/// marker) onto `root`, which is [`size`] large.
pub fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &Figure,
    stop: Option<&Stop>,
    events: &[(f64, String)],
    bitmap: bool,
) -> anyhow::Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let lines = title_lines(fig, stop);
    let title_height = 16 + TITLE_LINE * lines.len() as u32;
    let (head, body) = root.split_vertically(title_height);
    for (k, line) in lines.iter().enumerate() {
        let w = text_width(line, TITLE_FONT) as i32;
        head.draw(&Text::new(
            line.clone(),
            ((WIDTH as i32 - w) / 2, 10 + TITLE_LINE as i32 * k as i32),
            ("sans-serif", TITLE_FONT).into_font(),
        ))
        .map_err(err)?;
    }
    let xr = x_range(fig, stop);
    let areas = body.split_evenly((fig.panels.len().max(1), 1));
    for (panel, area) in fig.panels.iter().zip(&areas) {
        let (chart, legend) = area.split_horizontally(WIDTH - LEGEND_WIDTH);
        if let Some(heat) = &panel.heat {
            super::heatmap::draw(&chart, &legend, heat, xr, stop, events, bitmap)?;
        } else {
            draw_panel(&chart, &legend, panel, xr, stop, events, bitmap)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// What a legend entry shows before its label.
pub enum Sample {
    Line {
        color: RGBColor,
        dashed: bool,
        width: u32,
    },
    Band(f64),
    Stop,
    /// A replicate's point.
    Circle,
    /// A case without a value.
    Cross,
}

/// The stop marker's legend label: `failed at t = 2.5 (step 250): node3`.
fn stop_label(stop: &Stop) -> String {
    let mut label = format!("{} at t = {}", stop.what(), format_tick(stop.t));
    if let Some(k) = stop.step {
        label.push_str(&format!(" (step {k})"));
    }
    if let Some(p) = &stop.participant {
        label.push_str(&format!(": {p}"));
    }
    label
}

/// Draws legend entries top-down in `area` (the column right of a panel), each label
/// wrapped at spaces to the column; entries that do not fit are counted in a last line.
pub fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Sample, String)],
    top: i32,
) -> anyhow::Result<()> {
    let (_, h) = area.dim_in_pixel();
    let font = ("sans-serif", LEGEND_FONT).into_font();
    let text_x = 44;
    let wrapped: Vec<Vec<String>> = entries
        .iter()
        .map(|(_, l)| {
            text::wrap(l, LEGEND_WIDTH - text_x as u32 - 24, |s| {
                text_width(s, LEGEND_FONT)
            })
        })
        .collect();
    let mut y = top;
    for (k, ((sample, _), lines)) in entries.iter().zip(&wrapped).enumerate() {
        let needed = LEGEND_LINE * lines.len() as i32;
        let room_for_more = LEGEND_LINE * i32::from(k + 1 < entries.len());
        if y + needed + room_for_more > h as i32 {
            area.draw(&Text::new(
                format!("… and {} more", entries.len() - k),
                (text_x, y),
                font.clone(),
            ))
            .map_err(err)?;
            break;
        }
        let mid = y + LEGEND_LINE / 2 - 2;
        match sample {
            Sample::Line {
                color,
                dashed,
                width,
            } => {
                let st = color.stroke_width(*width);
                let pieces: &[(i32, i32)] = if *dashed {
                    &[(6, 15), (21, 30)]
                } else {
                    &[(6, 36)]
                };
                for &(a, b) in pieces {
                    area.draw(&PathElement::new(vec![(a, mid), (b, mid)], st))
                        .map_err(err)?;
                }
            }
            Sample::Band(opacity) => {
                area.draw(&Rectangle::new(
                    [(6, mid - 6), (36, mid + 6)],
                    PALETTE[0].mix(*opacity).filled(),
                ))
                .map_err(err)?;
            }
            Sample::Circle => {
                area.draw(&Circle::new((21, mid), 3, PALETTE[0].stroke_width(1)))
                    .map_err(err)?;
            }
            Sample::Cross => {
                area.draw(&Cross::new((21, mid), 6, STOP_RED.stroke_width(2)))
                    .map_err(err)?;
            }
            Sample::Stop => {
                for (a, b) in [(mid - 8, mid - 3), (mid + 1, mid + 6)] {
                    area.draw(&PathElement::new(
                        vec![(21, a), (21, b)],
                        STOP_RED.stroke_width(2),
                    ))
                    .map_err(err)?;
                }
            }
        }
        for (j, line) in lines.iter().enumerate() {
            area.draw(&Text::new(
                line.clone(),
                (text_x, y + LEGEND_LINE * j as i32),
                font.clone(),
            ))
            .map_err(err)?;
        }
        y += needed + 4;
    }
    Ok(())
}

/// Scheduled events (a dashed blue line each, labelled with its action) and the stop
/// marker (dashed red), on a plotting area of `height` pixels where `col(t)` is t's column.
pub fn markers<DB: DrawingBackend>(
    pixels: &DrawingArea<DB, Shift>,
    col: impl Fn(f64) -> i32,
    height: u32,
    (x0, x1): (f64, f64),
    stop: Option<&Stop>,
    events: &[(f64, String)],
    bitmap: bool,
) -> anyhow::Result<()> {
    for (t, action) in events.iter().filter(|(t, _)| *t >= x0 && *t <= x1) {
        let c = col(*t);
        for d in dashes(&[(c, 0), (c, height as i32 - 1)]) {
            stroke(pixels, &d, EVENT_BLUE, bitmap, 1)?;
        }
        pixels
            .draw(&Text::new(
                action.clone(),
                (c + 4, 4),
                ("sans-serif", 13).into_font().color(&EVENT_BLUE),
            ))
            .map_err(err)?;
    }
    if let Some(stop) = stop {
        let c = col(stop.t);
        for d in dashes(&[(c, 0), (c, height as i32 - 1)]) {
            stroke(pixels, &d, STOP_RED, bitmap, 2)?;
        }
    }
    Ok(())
}

/// The legend entry of the stop marker, when there is one.
pub fn stop_entry(stop: Option<&Stop>) -> Option<(Sample, String)> {
    stop.map(|s| (Sample::Stop, stop_label(s)))
}

/// The outline of a band in pixels: per pixel column the lowest `lo` and highest `hi`,
/// upper edge left to right then lower edge back; one polygon per run of finite records.
fn band_polygons(
    points: &[(f64, f64, f64)],
    log_y: bool,
    (x0, x1): (f64, f64),
    width: u32,
    to_px: impl Fn(f64, f64) -> (i32, i32),
) -> Vec<Vec<(i32, i32)>> {
    let clamp = |y: f64| if log_y { y.max(LOG_FLOOR) } else { y };
    let mut polygons = Vec::new();
    let mut columns: Vec<(f64, f64, f64)> = Vec::new();
    let mut flush = |columns: &mut Vec<(f64, f64, f64)>| {
        if columns.len() > 1 {
            let mut poly: Vec<(i32, i32)> = columns.iter().map(|&(t, _, h)| to_px(t, h)).collect();
            poly.extend(columns.iter().rev().map(|&(t, l, _)| to_px(t, l)));
            polygons.push(poly);
        }
        columns.clear();
    };
    let mut last_col = None;
    for &(t, lo, hi) in points {
        let (lo, hi) = (clamp(lo), clamp(hi));
        if !(t.is_finite() && lo.is_finite() && hi.is_finite()) || t < x0 || t > x1 {
            flush(&mut columns);
            last_col = None;
            continue;
        }
        let c = ((t - x0) / (x1 - x0) * width as f64) as i64;
        match columns.last_mut() {
            Some(last) if last_col == Some(c) => {
                last.1 = last.1.min(lo);
                last.2 = last.2.max(hi);
            }
            _ => columns.push((t, lo, hi)),
        }
        last_col = Some(c);
    }
    flush(&mut columns);
    polygons
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    legend_area: &DrawingArea<DB, Shift>,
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
        .margin_right(6)
        .x_label_area_size(48)
        .y_label_area_size(90);
    let y_desc = text::subscripts(&panel.y_label);
    let mut entries: Vec<(Sample, String)> = Vec::new();
    let top: i32;
    macro_rules! body {
        ($chart:ident, $yfmt:expr) => {{
            $chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(y_desc.as_str())
                .label_style(("sans-serif", 16))
                .axis_desc_style(("sans-serif", 19))
                .x_label_formatter(&|v: &f64| format_tick(on_scale(*v, x1 - x0)))
                .y_label_formatter($yfmt)
                .x_labels(12)
                .y_labels(if panel.log_y { 10 } else { 8 })
                .light_line_style(WHITE)
                .bold_line_style(RGBColor(225, 225, 225))
                .draw()
                .map_err(err)?;
            let plot = $chart.plotting_area();
            let base = plot.get_base_pixel();
            top = base.1 - area.get_base_pixel().1;
            let pixels = plot.strip_coord_spec();
            let (width, height) = plot.dim_in_pixel();
            let to_px = |p: &(f64, f64)| {
                let (a, b) = plot.map_coordinate(p);
                (a - base.0, b - base.1)
            };
            for b in &panel.bands {
                for poly in band_polygons(&b.points, panel.log_y, (x0, x1), width, |t, y| {
                    to_px(&(t, y))
                }) {
                    pixels
                        .draw(&Polygon::new(poly, PALETTE[0].mix(b.opacity).filled()))
                        .map_err(err)?;
                }
                entries.push((Sample::Band(b.opacity), b.label.clone()));
            }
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
            // Highlighted lines last, so that they lie on top.
            let order = panel
                .series
                .iter()
                .filter(|s| !s.highlight)
                .chain(panel.series.iter().filter(|s| s.highlight));
            for s in order {
                let color = PALETTE[s.color % PALETTE.len()];
                // Past ten lines, thinner lines tell the repeated colours apart.
                let brush = if s.highlight {
                    3
                } else if s.color >= PALETTE.len() {
                    1
                } else {
                    2
                };
                for seg in segments(&s.points, panel.log_y) {
                    let mut px: Vec<(i32, i32)> = decimate(&seg, (x0, x1), width as usize)
                        .iter()
                        .map(to_px)
                        .collect();
                    px.dedup();
                    if s.dashed {
                        for d in dashes(&px) {
                            stroke(&pixels, &d, color, bitmap, brush)?;
                        }
                    } else {
                        stroke(&pixels, &px, color, bitmap, brush)?;
                    }
                }
            }
            markers(
                &pixels,
                |t| to_px(&(t, if panel.log_y { y1 } else { y0 })).0,
                height,
                (x0, x1),
                stop,
                events,
                bitmap,
            )?;
            for s in &panel.series {
                entries.push((
                    Sample::Line {
                        color: PALETTE[s.color % PALETTE.len()],
                        dashed: s.dashed,
                        width: if s.highlight {
                            3
                        } else if s.color >= PALETTE.len() {
                            1
                        } else {
                            2
                        },
                    },
                    text::subscripts(&s.label),
                ));
            }
        }};
    }
    if panel.log_y {
        let mut chart = builder
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
            .map_err(err)?;
        body!(chart, &|v: &f64| text::power_of_ten(*v));
    } else {
        let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?;
        body!(chart, &|v: &f64| format_tick(on_scale(*v, y1 - y0)));
    }
    entries.extend(stop_entry(stop));
    legend(legend_area, &entries, top)
}

/// A tick at `v` on an axis spanning `span`: the grid's zero, computed as a sum of steps,
/// comes out as float noise (`5.55e-17` on a [−0.5, 0.5] axis), which is 0 at that scale.
fn on_scale(v: f64, span: f64) -> f64 {
    if v.abs() <= 1e-9 * span.abs() { 0.0 } else { v }
}

/// A compact tick label (`10⁻⁶`-style outside 10⁻³ … 10⁵).
pub fn format_tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        let sign = if v < 0.0 { "−" } else { "" };
        format!("{sign}{}", text::power_of_ten(a))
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
    fn tick_labels() {
        assert_eq!(format_tick(0.5), "0.5");
        assert_eq!(format_tick(2.0), "2");
        assert_eq!(format_tick(-0.0), "0");
        assert_eq!(format_tick(1e-6), "10⁻⁶");
        assert_eq!(format_tick(-2.5e6), "−2.5·10⁶");
        // Float noise at the grid's zero is 0 at the axis's scale; small ticks of a small
        // axis are not.
        assert_eq!(format_tick(on_scale(5.551115123125783e-17, 1.0)), "0");
        assert_eq!(format_tick(on_scale(1e-6, 1e-5)), "10⁻⁶");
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
                    member: None,
                    highlight: false,
                }],
                log_y: true,
                references: vec![(1e-6, String::new())],
                bands: Vec::new(),
                heat: None,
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
