//! From samples to the polylines that are drawn.
//!
//! Decimation is by pixel column (the "M4" scheme): the points that fall into one column of
//! the plot keep their first, smallest, largest and last value, in time order. A line drawn
//! through them covers exactly the pixels the full line covers, and consecutive columns join
//! where the data joins. (Buckets of a fixed number of samples, as before, straddle pixel
//! columns and make a smooth curve zig-zag by a pixel: the jitter that `y.png` showed.)
//!
//! Non-finite values end a line, and the next finite value starts a new one, instead of
//! being joined across. On a log axis, values at or below the floor are drawn at the floor,
//! so a line stays continuous where the error is exactly zero.

/// Values on a log axis are drawn at no less than this.
pub const LOG_FLOOR: f64 = 1e-16;

/// `points` (in time order) split into runs of finite points; on a log axis each `y` is
/// clamped to `LOG_FLOOR` first (and `-inf`, `NaN` still split).
pub fn segments(points: &[(f64, f64)], log_y: bool) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current = Vec::new();
    for &(x, y) in points {
        let y = if log_y && y.is_finite() {
            y.max(LOG_FLOOR)
        } else {
            y
        };
        if x.is_finite() && y.is_finite() {
            current.push((x, y));
        } else if !current.is_empty() {
            out.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// First, min, max and last point of each of `columns` equal columns of `[x0, x1]`, in time
/// order (a column with one point keeps one). Points outside `[x0, x1]` are dropped.
pub fn decimate(points: &[(f64, f64)], (x0, x1): (f64, f64), columns: usize) -> Vec<(f64, f64)> {
    let columns = columns.max(1);
    let width = x1 - x0;
    if width.is_nan() || width <= 0.0 || points.len() <= 4 * columns {
        return points
            .iter()
            .copied()
            .filter(|p| p.0 >= x0 && p.0 <= x1)
            .collect();
    }
    let column_of = |x: f64| (((x - x0) / width * columns as f64) as usize).min(columns - 1);
    let mut out = Vec::with_capacity(4 * columns);
    let mut start = 0;
    let inside: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|p| p.0 >= x0 && p.0 <= x1)
        .collect();
    while start < inside.len() {
        let c = column_of(inside[start].0);
        let mut end = start + 1;
        while end < inside.len() && column_of(inside[end].0) == c {
            end += 1;
        }
        let run = &inside[start..end];
        let (mut lo, mut hi) = (0, 0);
        for (k, p) in run.iter().enumerate() {
            if p.1 < run[lo].1 {
                lo = k;
            }
            if p.1 > run[hi].1 {
                hi = k;
            }
        }
        let mut keep = [0, lo, hi, run.len() - 1];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for k in keep {
            if k != last {
                out.push(run[k]);
                last = k;
            }
        }
        start = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_extremes_ends_and_order() {
        let pts: Vec<(f64, f64)> = (0..100_000)
            .map(|k| (k as f64 * 1e-3, (k as f64 * 1e-3).sin()))
            .collect();
        let d = decimate(&pts, (0.0, 100.0), 500);
        assert!(d.len() <= 4 * 500, "{}", d.len());
        assert_eq!(d.first(), pts.first());
        assert_eq!(d.last(), pts.last());
        let max = d.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let min = d.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert!((max - 1.0).abs() < 1e-6 && (min + 1.0).abs() < 1e-6);
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
    }

    /// A monotone ramp decimates to a monotone polyline: no zig-zag between columns.
    #[test]
    fn a_monotone_signal_stays_monotone() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|k| (k as f64, (k as f64 * 7.3).sqrt()))
            .collect();
        let d = decimate(&pts, (0.0, 9_999.0), 300);
        assert!(d.len() < pts.len());
        assert!(d.windows(2).all(|w| w[0].1 <= w[1].1), "a ramp zig-zags");
        // Each pixel column keeps its first and last sample, so the line joins columns.
        let col = |x: f64| ((x / 9_999.0 * 300.0) as usize).min(299);
        for w in d.windows(2) {
            assert!(
                col(w[1].0) <= col(w[0].0) + 1,
                "a column was skipped at {w:?}"
            );
        }
    }

    #[test]
    fn the_time_window_is_respected() {
        let pts: Vec<(f64, f64)> = (0..50_000).map(|k| (k as f64, 1.0)).collect();
        let d = decimate(&pts, (1000.0, 2000.0), 10);
        assert!(d.iter().all(|p| (1000.0..=2000.0).contains(&p.0)));
        assert_eq!((d[0].0, d[d.len() - 1].0), (1000.0, 2000.0));
    }

    #[test]
    fn log_axis_clamps_zeros_and_non_finite_values_split() {
        let pts = [
            (0.0, 1.0),
            (1.0, 0.0),
            (2.0, -1e-3),
            (3.0, f64::NAN),
            (4.0, 1e-3),
            (5.0, f64::INFINITY),
        ];
        let s = segments(&pts, true);
        assert_eq!(
            s,
            vec![
                vec![(0.0, 1.0), (1.0, LOG_FLOOR), (2.0, LOG_FLOOR)],
                vec![(4.0, 1e-3)]
            ]
        );
        let lin = segments(&pts, false);
        assert_eq!(lin[0], vec![(0.0, 1.0), (1.0, 0.0), (2.0, -1e-3)]);
    }
}
