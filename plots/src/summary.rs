//! Figures of many nodes: the spread of their lines as bands with the farthest node drawn
//! on top, and the node × time map of `|y_i − ȳ|`.
//!
//! Past [`SUMMARY_ABOVE`] lines a panel is unreadable (colours repeat, lines cover each
//! other, the legend would need a line per node), so the panel shows per record the range
//! of the nodes' values (min – max) and their middle half (25–75 %), their median, and the
//! one node farthest from the nodes' mean in the RMS sense, named in the legend. Which node
//! lags is what a reader looks for; the heat map shows when every other node does.

use super::figures::{
    Band, Built, ColumnGroup, HeatMap, Member, Panel, SUMMARY_ABOVE, Series, Why, panel,
};
use super::nodes::NodeSet;

/// The `q`-quantile of sorted `v` (linear between neighbours).
fn quantile(v: &[f64], q: f64) -> f64 {
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (pos - lo as f64) * (v[hi] - v[lo])
}

/// `(min, q1, median, q3, max)` of the finite values; `None` when there is none.
fn spread(values: impl Iterator<Item = f64>) -> Option<[f64; 5]> {
    let mut v: Vec<f64> = values.filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some([
        v[0],
        quantile(&v, 0.25),
        quantile(&v, 0.5),
        quantile(&v, 0.75),
        v[v.len() - 1],
    ])
}

/// The index (into `lines`) of the line farthest from the lines' mean, in RMS over records.
fn farthest(lines: &[&Series]) -> Option<usize> {
    let rows = lines.iter().map(|s| s.points.len()).min()?;
    let mean: Vec<f64> = (0..rows)
        .map(|r| {
            let v: Vec<f64> = lines
                .iter()
                .map(|s| s.points[r].1)
                .filter(|v| v.is_finite())
                .collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        })
        .collect();
    let rms = |s: &Series| {
        let (sum, n) = s.points[..rows]
            .iter()
            .zip(&mean)
            .filter(|((_, v), m)| v.is_finite() && m.is_finite())
            .fold((0.0, 0usize), |(a, n), ((_, v), m)| {
                (a + (v - m).powi(2), n + 1)
            });
        if n == 0 { 0.0 } else { sum / n as f64 }
    };
    (0..lines.len()).max_by(|&a, &b| rms(lines[a]).total_cmp(&rms(lines[b])))
}

fn noun(member: Member, count: usize) -> &'static str {
    match (member, count) {
        (Member::Node(_), 1) => "node",
        (Member::Node(_), _) => "nodes",
        (Member::Edge(_), 1) => "edge",
        (Member::Edge(_), _) => "edges",
    }
}

/// Replaces the lines of a panel of more than [`SUMMARY_ABOVE`] nodes (or edges) by their
/// bands, median and farthest member; a panel of fewer is left as it is. Dashed lines (the
/// estimates beside the signals) keep their median and the farthest member's estimate.
pub fn summarize(p: &mut Panel) {
    let solid: Vec<&Series> = p
        .series
        .iter()
        .filter(|s| s.member.is_some() && !s.dashed)
        .collect();
    let Some(kind) = solid.first().and_then(|s| s.member) else {
        return;
    };
    if solid.len() <= SUMMARY_ABOVE {
        return;
    }
    let count = solid.len();
    let rows = solid.iter().map(|s| s.points.len()).min().unwrap_or(0);
    let t: Vec<f64> = solid[0].points[..rows].iter().map(|p| p.0).collect();
    let per_row = |lines: &[&Series]| -> Vec<Option<[f64; 5]>> {
        (0..rows)
            .map(|r| spread(lines.iter().map(|s| s.points[r].1)))
            .collect()
    };
    let stats = per_row(&solid);
    let band = |label: String, lo: usize, hi: usize, opacity: f64| Band {
        label,
        points: t
            .iter()
            .zip(&stats)
            .map(|(&t, s)| s.map_or((t, f64::NAN, f64::NAN), |s| (t, s[lo], s[hi])))
            .collect(),
        opacity,
    };
    let bands = vec![
        band(
            format!("min – max of {count} {}", noun(kind, count)),
            0,
            4,
            0.16,
        ),
        band("middle half (25–75 %)".into(), 1, 3, 0.32),
    ];
    let median = |stats: &[Option<[f64; 5]>], dashed: bool, label: String| Series {
        label,
        sources: Vec::new(),
        points: t
            .iter()
            .zip(stats)
            .map(|(&t, s)| (t, s.map_or(f64::NAN, |s| s[2])))
            .collect(),
        color: 0,
        dashed,
        member: None,
        highlight: false,
    };
    let worst = farthest(&solid).and_then(|k| solid[k].member);
    let mut lines = vec![median(&stats, false, "median".into())];
    let dashed: Vec<&Series> = p
        .series
        .iter()
        .filter(|s| s.member.is_some() && s.dashed)
        .collect();
    if !dashed.is_empty() {
        lines.push(median(&per_row(&dashed), true, "median (estimates)".into()));
    }
    let take = |s: &Series, label: String| Series {
        label,
        sources: s.sources.clone(),
        points: s.points.clone(),
        color: 3,
        dashed: s.dashed,
        member: s.member,
        highlight: true,
    };
    for s in p
        .series
        .iter()
        .filter(|s| s.member.is_some() && s.member == worst)
    {
        let label = if s.dashed {
            s.label.clone()
        } else {
            format!("{}, the farthest from the mean", s.label)
        };
        lines.push(take(s, label));
    }
    let rest = p.series.drain(..).filter(|s| s.member.is_none());
    let mut series: Vec<Series> = rest.collect();
    series.extend(lines);
    p.series = series;
    p.bands = bands;
}

/// The node × time map of `|y_i − ȳ|` (`‖y_i − ȳ‖` over the channels when q > 1) for the
/// drawn nodes; skipped with [`SUMMARY_ABOVE`] or fewer, whose lines error.png shows.
pub fn error_map(
    name: &str,
    t: &[f64],
    channels: &[(String, ColumnGroup)],
    means: &[Vec<f64>],
    nodes: Option<&NodeSet>,
) -> Built {
    let Some((_, first)) = channels.first() else {
        return Err(Why::NoOutputs);
    };
    let shown: Vec<(usize, usize)> = first
        .iter()
        .enumerate()
        .filter(|(_, (i, _, _))| nodes.is_none_or(|n| n.contains(*i)))
        .map(|(k, (i, _, _))| (k, *i))
        .collect();
    if shown.len() <= SUMMARY_ABOVE {
        return Err(Why::FewNodesForMap(shown.len()));
    }
    let rows = shown
        .iter()
        .map(|&(k, i)| {
            let v = (0..t.len())
                .map(|r| {
                    channels
                        .iter()
                        .zip(means)
                        .map(|((_, cols), m)| cols.get(k).map_or(0.0, |c| (c.2[r] - m[r]).powi(2)))
                        .sum::<f64>()
                        .sqrt()
                })
                .collect();
            (i, v)
        })
        .collect();
    let what = if channels.len() == 1 {
        "|y_i − ȳ|"
    } else {
        "‖y_i − ȳ‖"
    };
    let mut p = panel("node", Vec::new());
    p.heat = Some(HeatMap {
        t: t.to_vec(),
        rows,
        label: what.into(),
    });
    p.log_y = true;
    Ok((
        format!("{name}: output error {what} of each node over time"),
        vec![p],
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(i: usize, f: impl Fn(f64) -> f64) -> Series {
        Series {
            label: format!("node {i}"),
            sources: vec![format!("node{i}.y")],
            points: (0..5).map(|r| (r as f64, f(r as f64))).collect(),
            color: i - 1,
            dashed: false,
            member: Some(Member::Node(i)),
            highlight: false,
        }
    }

    #[test]
    fn many_lines_become_bands_a_median_and_the_farthest_node() {
        // Nodes 1–9 at y = i, node 1 moved to y = -10: the farthest from the mean.
        let mut p = panel(
            "y",
            (1..=9)
                .map(|i| line(i, move |_| if i == 1 { -10.0 } else { i as f64 }))
                .collect(),
        );
        summarize(&mut p);
        assert_eq!(p.bands.len(), 2);
        assert_eq!(p.bands[0].label, "min – max of 9 nodes");
        assert_eq!(p.bands[0].points[2], (2.0, -10.0, 9.0));
        // Quartiles of -10, 2, …, 9: 3 and 7.
        assert_eq!(p.bands[1].points[0], (0.0, 3.0, 7.0));
        let labels: Vec<&str> = p.series.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels, ["median", "node 1, the farthest from the mean"]);
        assert_eq!(p.series[0].points[4], (4.0, 5.0));
        assert!(p.series[1].highlight);
    }

    #[test]
    fn a_few_lines_stay_lines() {
        let mut p = panel("y", (1..=SUMMARY_ABOVE).map(|i| line(i, |t| t)).collect());
        summarize(&mut p);
        assert!(p.bands.is_empty());
        assert_eq!(p.series.len(), SUMMARY_ABOVE);
    }
}
