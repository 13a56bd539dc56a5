//! Draws a [`HeatMap`]: one row per node, time to the right, the value's decade as colour
//! (a viridis-like scale: dark is small, yellow is large), with a colour bar in the legend
//! column.
//!
//! Cells are bins of the time axis (at most [`BINS`], fewer when the records are fewer),
//! each holding the largest value of its records, so a short burst never disappears
//! between pixels. Neighbouring cells of one colour step are drawn as one rectangle, which
//! keeps the SVG small.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::draw::{format_tick, markers, stop_entry};
use super::figures::HeatMap;
use super::info::Stop;
use super::text;

/// Time bins across the map.
const BINS: usize = 400;
/// Colour steps of the scale.
const STEPS: usize = 48;
/// Decades shown below the largest value; smaller values get the darkest colour.
const DECADES: f64 = 8.0;

/// Anchors of the colour scale (viridis at 0, ¼, ½, ¾, 1).
const ANCHORS: [(f64, f64, f64); 5] = [
    (68.0, 1.0, 84.0),
    (59.0, 82.0, 139.0),
    (33.0, 145.0, 140.0),
    (94.0, 201.0, 98.0),
    (253.0, 231.0, 37.0),
];

/// The colour of `f` ∈ [0, 1].
fn colour(f: f64) -> RGBColor {
    let f = f.clamp(0.0, 1.0) * (ANCHORS.len() - 1) as f64;
    let k = (f.floor() as usize).min(ANCHORS.len() - 2);
    let u = f - k as f64;
    let (a, b) = (ANCHORS[k], ANCHORS[k + 1]);
    let mix = |x: f64, y: f64| (x + u * (y - x)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The colour scale's decades: `[lo, hi]` of log10 of the values.
pub fn decades(map: &HeatMap) -> (f64, f64) {
    let max = map
        .rows
        .iter()
        .flat_map(|(_, v)| v)
        .filter(|v| v.is_finite() && **v > 0.0)
        .fold(0.0f64, |a, &b| a.max(b));
    if max <= 0.0 {
        return (-1.0, 0.0);
    }
    let hi = max.log10().ceil();
    let min = map
        .rows
        .iter()
        .flat_map(|(_, v)| v)
        .filter(|v| v.is_finite() && **v > 0.0)
        .fold(f64::INFINITY, |a, &b| a.min(b));
    let lo = min.log10().floor().max(hi - DECADES).min(hi - 1.0);
    (lo, hi)
}

/// The colour step (0 … STEPS − 1) of `v`; `None` for a value that is not finite.
fn step(v: f64, (lo, hi): (f64, f64)) -> Option<usize> {
    if !v.is_finite() {
        return None;
    }
    let f = if v > 0.0 {
        (v.log10() - lo) / (hi - lo)
    } else {
        0.0
    };
    Some(((f.clamp(0.0, 1.0) * (STEPS - 1) as f64).round()) as usize)
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

/// Draws `map` into `area`, its colour bar into `legend`.
pub fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    legend: &DrawingArea<DB, Shift>,
    map: &HeatMap,
    (x0, x1): (f64, f64),
    stop: Option<&Stop>,
    events: &[(f64, String)],
    bitmap: bool,
) -> anyhow::Result<()> {
    let n = map.rows.len().max(1);
    let labels: Vec<usize> = map.rows.iter().map(|(i, _)| *i).collect();
    let mut chart = ChartBuilder::on(area)
        .margin(14)
        .margin_right(6)
        .x_label_area_size(48)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, 0.0..n as f64)
        .map_err(err)?;
    // Row k (top = 0) spans y ∈ [n − k − 1, n − k]; a tick at its middle names its node.
    let row_label = |y: &f64| {
        let k = n as f64 - y - 0.5;
        let r = k.round();
        if (k - r).abs() < 1e-6 && r >= 0.0 {
            labels
                .get(r as usize)
                .map_or(String::new(), |i| i.to_string())
        } else {
            String::new()
        }
    };
    let every = n.div_ceil(16);
    let ticks: Vec<f64> = (0..n)
        .step_by(every)
        .map(|k| n as f64 - k as f64 - 0.5)
        .collect();
    chart
        .configure_mesh()
        .disable_y_mesh()
        .disable_x_mesh()
        .x_desc("t [s]")
        .y_desc("node")
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 19))
        .x_label_formatter(&|v: &f64| format_tick(*v))
        .x_labels(12)
        .y_labels(0)
        .draw()
        .map_err(err)?;
    let plot = chart.plotting_area();
    let base = plot.get_base_pixel();
    let pixels = plot.strip_coord_spec();
    let (width, height) = plot.dim_in_pixel();
    let to_px = |p: (f64, f64)| {
        let (a, b) = plot.map_coordinate(&p);
        (a - base.0, b - base.1)
    };
    // Node numbers at the left of their rows (plotters' tick labels cannot be placed at
    // row middles of a continuous axis).
    let frame = area.strip_coord_spec();
    let (ox, oy) = (
        base.0 - area.get_base_pixel().0,
        base.1 - area.get_base_pixel().1,
    );
    for y in ticks {
        let (_, py) = to_px((x0, y));
        let label = row_label(&y);
        let w = (label.chars().count() * 9) as i32;
        frame
            .draw(&Text::new(
                label,
                (ox - 8 - w, oy + py - 8),
                ("sans-serif", 16).into_font(),
            ))
            .map_err(err)?;
    }
    let scale = decades(map);
    let bins = BINS.min(map.t.len().max(1)).min(width as usize).max(1);
    let bin = |t: f64| (((t - x0) / (x1 - x0) * bins as f64) as usize).min(bins - 1);
    for (k, (_, values)) in map.rows.iter().enumerate() {
        let mut cells: Vec<Option<f64>> = vec![None; bins];
        for (&t, &v) in map.t.iter().zip(values) {
            if t < x0 || t > x1 || !v.is_finite() {
                continue;
            }
            let c = &mut cells[bin(t)];
            *c = Some(c.map_or(v, |m: f64| m.max(v)));
        }
        let (y_top, y_bottom) = ((n - k) as f64, (n - k - 1) as f64);
        let mut c = 0;
        while c < bins {
            let Some(s) = cells[c].and_then(|v| step(v, scale)) else {
                c += 1;
                continue;
            };
            let mut e = c + 1;
            while e < bins && cells[e].and_then(|v| step(v, scale)) == Some(s) {
                e += 1;
            }
            let tx = |b: usize| x0 + (x1 - x0) * b as f64 / bins as f64;
            let (a, b) = (to_px((tx(c), y_top)), to_px((tx(e), y_bottom)));
            pixels
                .draw(&Rectangle::new(
                    [a, b],
                    colour(s as f64 / (STEPS - 1) as f64).filled(),
                ))
                .map_err(err)?;
            c = e;
        }
    }
    markers(
        &pixels,
        |t| to_px((t, 0.0)).0,
        height,
        (x0, x1),
        stop,
        events,
        bitmap,
    )?;
    colour_bar(legend, map, scale, oy, height as i32)?;
    if let Some((_, label)) = stop_entry(stop) {
        legend
            .draw(&Text::new(
                label,
                (10, oy + height as i32 - 18),
                ("sans-serif", 14).into_font().color(&RGBColor(200, 0, 0)),
            ))
            .map_err(err)?;
    }
    Ok(())
}

/// The colour bar: the scale from 10^hi (top) to 10^lo (bottom), labelled per decade.
fn colour_bar<DB: DrawingBackend>(
    legend: &DrawingArea<DB, Shift>,
    map: &HeatMap,
    (lo, hi): (f64, f64),
    top: i32,
    height: i32,
) -> anyhow::Result<()> {
    let label = text::subscripts(&map.label);
    legend
        .draw(&Text::new(label, (10, top), ("sans-serif", 16).into_font()))
        .map_err(err)?;
    let (y0, y1) = (top + 28, top + height - 30);
    let span = (y1 - y0).max(1);
    for s in 0..STEPS {
        let a = y0 + span * (STEPS - 1 - s) as i32 / STEPS as i32;
        let b = y0 + span * (STEPS - s) as i32 / STEPS as i32;
        legend
            .draw(&Rectangle::new(
                [(10, a), (34, b)],
                colour(s as f64 / (STEPS - 1) as f64).filled(),
            ))
            .map_err(err)?;
    }
    let decades = (hi - lo).round() as i32;
    let every = (decades / 8).max(1);
    for d in (0..=decades).step_by(every as usize) {
        let y = y1 - span * d / decades.max(1);
        let mut label = text::power_of_ten(10f64.powi(lo as i32 + d));
        if d == 0 {
            label = format!("≤ {label}");
        }
        legend
            .draw(&PathElement::new(vec![(34, y), (40, y)], BLACK))
            .map_err(err)?;
        legend
            .draw(&Text::new(
                label,
                (44, y - 8),
                ("sans-serif", 15).into_font(),
            ))
            .map_err(err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_spans_the_values_decades_and_at_most_eight() {
        let map = HeatMap {
            t: vec![0.0, 1.0],
            rows: vec![(1, vec![3.0, 1e-12]), (2, vec![0.0, f64::NAN])],
            label: String::new(),
        };
        assert_eq!(decades(&map), (-7.0, 1.0));
        assert_eq!(step(10.0, (-7.0, 1.0)), Some(STEPS - 1));
        assert_eq!(step(1e-7, (-7.0, 1.0)), Some(0));
        assert_eq!(step(1e-3, (-7.0, 1.0)), Some(24));
        assert_eq!(step(0.0, (-7.0, 1.0)), Some(0));
        assert_eq!(step(f64::NAN, (-7.0, 1.0)), None);
        assert_eq!(colour(0.0), RGBColor(68, 1, 84));
        assert_eq!(colour(1.0), RGBColor(253, 231, 37));
    }
}
