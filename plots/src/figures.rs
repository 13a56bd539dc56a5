//! Which figures a run gets, what each one shows, and why a figure is left out.
//!
//! Every figure of [`STEMS`] is either drawn or reported as skipped with a reason, so the
//! user never has to guess why a file is missing.

use regex::Regex;

use super::data::Table;
use super::info::RunInfo;
use super::nodes::NodeSet;
use super::summary;
use crate::metrics::is_gain;

/// Every figure, in the order they are drawn and reported.
pub const STEMS: [&str; 14] = [
    "x1",
    "y",
    "error",
    "error_map",
    "sync_error",
    "control",
    "disturbance",
    "edges",
    "eta",
    "gains",
    "lyapunov",
    "step_size",
    "blocks",
    "columns",
];

/// One line of a panel.
#[derive(Debug)]
pub struct Series {
    pub label: String,
    /// The CSV columns the line is computed from (what `--columns` matches).
    pub sources: Vec<String>,
    pub points: Vec<(f64, f64)>,
    /// Palette index: node i and edge g keep one colour across figures.
    pub color: usize,
    /// Drawn dashed (an estimate beside the signal it estimates).
    pub dashed: bool,
    /// The node or edge the line belongs to (what `--nodes` selects and what a summary
    /// panel of many nodes aggregates); `None` for a line of the whole network.
    pub member: Option<Member>,
    /// Drawn thicker and in front (the worst node of a summary panel).
    pub highlight: bool,
}

/// Whose line a [`Series`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Member {
    Node(usize),
    Edge(usize),
}

impl Series {
    fn of(mut self, member: Member) -> Self {
        self.member = Some(member);
        self
    }
}

/// A shaded range between two curves (the spread of many nodes' lines).
#[derive(Debug)]
pub struct Band {
    pub label: String,
    /// `(t, lo, hi)` per record.
    pub points: Vec<(f64, f64, f64)>,
    /// Opacity of the fill: the inner (interquartile) band is darker than the outer.
    pub opacity: f64,
}

/// A node × time map of one non-negative quantity, coloured on a log scale.
#[derive(Debug)]
pub struct HeatMap {
    pub t: Vec<f64>,
    /// One row per node, top to bottom: its number and its values at `t`.
    pub rows: Vec<(usize, Vec<f64>)>,
    /// What the colour shows (`|y_i − ȳ|`).
    pub label: String,
}

/// One plot area; a figure stacks its panels over one shared time axis.
#[derive(Debug)]
pub struct Panel {
    pub y_label: String,
    pub series: Vec<Series>,
    pub log_y: bool,
    /// Horizontal reference lines (value, label), drawn dashed in grey.
    pub references: Vec<(f64, String)>,
    /// Shaded ranges drawn under the lines.
    pub bands: Vec<Band>,
    /// Instead of lines: a node × time colour map.
    pub heat: Option<HeatMap>,
}

/// One figure, written as `<stem>.png` and `<stem>.svg`.
#[derive(Debug)]
pub struct Figure {
    pub stem: &'static str,
    pub title: String,
    pub panels: Vec<Panel>,
}

/// A figure that is not drawn, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Skip {
    pub stem: &'static str,
    pub reason: String,
}

/// Why a figure is not drawn (its text is the reason `plot` prints).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Why {
    #[error("trajectory.csv has no `t` column")]
    NoTime,
    #[error("trajectory.csv has no node<i>.* column")]
    NoNodeColumns,
    #[error("the plants record no state ({first} is their first column)")]
    NoStates { first: String },
    #[error("the plants name their first state differently ({0} and {1})")]
    StateNamesDiffer(String, String),
    #[error("trajectory.csv has no node<i>.y column")]
    NoOutputs,
    #[error("{0} node output(s): nothing to synchronize")]
    TooFewNodes(usize),
    #[error("{0} nodes drawn (at most {SUMMARY_ABOVE}): error.png shows each one's line")]
    FewNodesForMap(usize),
    #[error("trajectory.csv has no node<i>.u column")]
    NoControl,
    #[error("no disturbances (no exosystem, so no d_i)")]
    NoDisturbances,
    #[error("no edge elements (edges only couple the nodes statically)")]
    NoEdgeElements,
    #[error("no dynamic edges (no η_g)")]
    NoDynamicEdges,
    #[error("no adaptive gains (no k_i, k_ij or κ_g column)")]
    NoGains,
    #[error("no Lyapunov function: custom plants do not tell their storage matrix P")]
    NoLyapunovCustom,
    #[error(
        "no Lyapunov function applies (Theorem 1's full controllers at every node, or \
         Theorem 2's at every edge, with one P for every plant): no lyapunov.csv"
    )]
    NoLyapunov,
    #[error("lyapunov.csv has no `t` and `V` columns")]
    NoLyapunovColumns,
    #[error("a fixed-step method (only adaptive methods write steps.csv)")]
    FixedStep,
    #[error("steps.csv has no `t`, `h`, `error` and `accepted` columns")]
    NoStepColumns,
    #[error("no blocks (no [[block]] in the topology)")]
    NoBlocks,
    #[error("no column of trajectory.csv matches --columns {pattern}")]
    NoColumnMatches { pattern: String },
    #[error("no line of it is computed from a column matching --columns {pattern}")]
    NoLineMatches { pattern: String },
    #[error("no line of it belongs to a node of --nodes")]
    NoSelectedNode,
    #[error("no finite value in the records (or in --t-range)")]
    NoFiniteValue,
}

/// Above this many nodes (or edges) in one panel, the panel shows their spread instead of
/// a line each: past six lines, colours repeat and the lines hide each other.
pub const SUMMARY_ABOVE: usize = 6;

/// A figure's title and panels, or why it is not drawn.
pub type Built = Result<(String, Vec<Panel>), Why>;

/// What [`select`] reads.
pub struct Inputs<'a> {
    pub trajectory: &'a Table,
    pub lyapunov: Option<&'a Table>,
    /// steps.csv of an adaptive run: every attempted step.
    pub steps: Option<&'a Table>,
    pub info: &'a RunInfo,
    /// `--columns REGEX`: only lines computed from a matching column, plus `columns.png`.
    pub columns: Option<&'a Regex>,
    /// `--nodes 1,3-5`: only these nodes' lines.
    pub nodes: Option<&'a NodeSet>,
}

fn series(t: &[f64], values: &[f64], label: String, sources: Vec<String>, color: usize) -> Series {
    Series {
        label,
        sources,
        points: t.iter().copied().zip(values.iter().copied()).collect(),
        color,
        dashed: false,
        member: None,
        highlight: false,
    }
}

pub fn panel(y_label: &str, series: Vec<Series>) -> Panel {
    Panel {
        y_label: y_label.into(),
        series,
        log_y: false,
        references: Vec::new(),
        bands: Vec::new(),
        heat: None,
    }
}

/// Columns `<prefix><k>.<quantity>` for k = 1, 2, … (gaps allowed: only some nodes are
/// disturbed), with their names.
fn numbered<'a>(table: &'a Table, prefix: &str, quantity: &str) -> Vec<(usize, String, &'a [f64])> {
    table
        .header
        .iter()
        .zip(&table.columns)
        .filter_map(|(h, c)| {
            let (who, q) = h.split_once('.')?;
            let k: usize = who.strip_prefix(prefix)?.parse().ok()?;
            (q == quantity).then(|| (k, h.clone(), c.as_slice()))
        })
        .collect()
}

/// Per output channel, the columns `<prefix><k>.<quantity><c>` as [`numbered`]
/// gives them, with the channel's suffix for labels (`,1`); for q = 1 the one group
/// `<prefix><k>.<quantity>` with an empty suffix.
pub type ColumnGroup<'a> = Vec<(usize, String, &'a [f64])>;
fn channels<'a>(table: &'a Table, prefix: &str, quantity: &str) -> Vec<(String, ColumnGroup<'a>)> {
    let scalar = numbered(table, prefix, quantity);
    if !scalar.is_empty() {
        return vec![(String::new(), scalar)];
    }
    (1..)
        .map(|c| {
            (
                format!(",{c}"),
                numbered(table, prefix, &format!("{quantity}{c}")),
            )
        })
        .take_while(|(_, cols)| !cols.is_empty())
        .collect()
}

/// `node 3`, with a mark when node 3's plant is a custom agent.
fn node_label(info: &RunInfo, i: usize) -> String {
    match info.nodes.get(&i) {
        Some(n) if n.is_custom() => format!("node {i} [custom]"),
        _ => format!("node {i}"),
    }
}

/// `node3.k` → node 3, `edge2.kappa` → edge 2.
fn member_of(column: &str) -> Option<Member> {
    let who = column.split_once('.')?.0;
    if let Some(i) = who.strip_prefix("node") {
        return i.parse().ok().map(Member::Node);
    }
    who.strip_prefix("edge")?.parse().ok().map(Member::Edge)
}

/// A readable legend entry for a gain column: `k (node 2)`, `k_3 (node 1)`, `κ (edge 4)`.
pub fn gain_label(column: &str) -> String {
    let (who, q) = column.split_once('.').unwrap_or((column, ""));
    let who = who
        .strip_prefix("node")
        .map(|n| format!("node {n}"))
        .or_else(|| who.strip_prefix("edge").map(|g| format!("edge {g}")))
        .unwrap_or_else(|| who.to_string());
    let q = if q == "kappa" { "κ" } else { q };
    format!("{q} ({who})")
}

/// The figures of a run, and the skipped ones with their reasons (both in [`STEMS`] order).
pub fn select(inp: &Inputs) -> (Vec<Figure>, Vec<Skip>) {
    let mut figs = Vec::new();
    let mut skips = Vec::new();
    let mut add = |stem: &'static str, built: Built| match built {
        Ok((title, panels)) => figs.push(Figure {
            stem,
            title,
            panels,
        }),
        Err(why) => skips.push(Skip {
            stem,
            reason: why.to_string(),
        }),
    };
    let table = inp.trajectory;
    let info = inp.info;
    let name = &info.name;
    let Ok(t) = table.t() else {
        for stem in STEMS {
            add(stem, Err(Why::NoTime));
        }
        return (figs, skips);
    };
    // One group of columns per output channel (q = 1: one group, the `y` columns).
    let y_channels = channels(table, "node", "y");
    let ys = y_channels
        .first()
        .map(|(_, c)| c.clone())
        .unwrap_or_default();

    add("x1", first_states(table, info, t));

    add(
        "y",
        if ys.is_empty() {
            Err(Why::NoOutputs)
        } else {
            Ok((
                format!("{name}: outputs y_i(t)"),
                y_channels
                    .iter()
                    .map(|(ch, ys)| {
                        panel(
                            &format!("y_i{ch}"),
                            ys.iter()
                                .map(|(i, h, c)| {
                                    series(t, c, node_label(info, *i), vec![h.clone()], i - 1)
                                        .of(Member::Node(*i))
                                })
                                .collect(),
                        )
                    })
                    .collect(),
            ))
        },
    );

    let means: Vec<Vec<f64>> = y_channels
        .iter()
        .map(|(_, ys)| {
            (0..t.len())
                .map(|r| ys.iter().map(|(_, _, c)| c[r]).sum::<f64>() / ys.len() as f64)
                .collect()
        })
        .collect();
    let mean: Vec<f64> = means.first().cloned().unwrap_or_default();
    let few = || Err(Why::TooFewNodes(ys.len()));
    add(
        "error",
        if ys.len() < 2 {
            few()
        } else {
            Ok((
                format!("{name}: output errors y_i − ȳ"),
                y_channels
                    .iter()
                    .zip(&means)
                    .map(|((ch, ys), mean)| {
                        panel(
                            &format!("y_i{ch} − ȳ{ch}"),
                            ys.iter()
                                .map(|(i, h, c)| {
                                    let e: Vec<f64> =
                                        c.iter().zip(mean).map(|(y, m)| y - m).collect();
                                    series(t, &e, node_label(info, *i), vec![h.clone()], i - 1)
                                        .of(Member::Node(*i))
                                })
                                .collect(),
                        )
                    })
                    .collect(),
            ))
        },
    );

    add(
        "error_map",
        if ys.len() < 2 {
            few()
        } else {
            summary::error_map(name, t, &y_channels, &means, inp.nodes)
        },
    );

    add(
        "sync_error",
        if ys.len() < 2 {
            few()
        } else {
            let q = y_channels.len();
            let sync: Vec<f64> = (0..t.len())
                .map(|r| {
                    if q == 1 {
                        return ys
                            .iter()
                            .map(|(_, _, c)| (c[r] - mean[r]).abs())
                            .fold(0.0, f64::max);
                    }
                    // max_i ‖y_i − ȳ‖ over the q channels.
                    (0..ys.len())
                        .map(|i| {
                            y_channels
                                .iter()
                                .zip(&means)
                                .map(|((_, cols), m)| {
                                    cols.get(i).map_or(0.0, |(_, _, c)| (c[r] - m[r]).powi(2))
                                })
                                .sum::<f64>()
                                .sqrt()
                        })
                        .fold(0.0, f64::max)
                })
                .collect();
            let label = if q == 1 {
                "max_i |y_i − ȳ|"
            } else {
                "max_i ‖y_i − ȳ‖"
            };
            let sources = y_channels
                .iter()
                .flat_map(|(_, ys)| ys.iter().map(|(_, h, _)| h.clone()))
                .collect();
            Ok((
                format!("{name}: output sync error"),
                vec![Panel {
                    y_label: label.into(),
                    series: vec![series(t, &sync, label.into(), sources, 0)],
                    log_y: true,
                    references: vec![(1e-3, "10⁻³".into()), (1e-6, "10⁻⁶".into())],
                    bands: Vec::new(),
                    heat: None,
                }],
            ))
        },
    );

    // One panel per output channel (q = 1: one).
    let node_panel = |quantity: &str, y_label: &str| {
        let groups = channels(table, "node", quantity);
        (!groups.is_empty()).then(|| {
            groups
                .iter()
                .map(|(ch, cols)| {
                    panel(
                        &format!("{y_label}{ch}"),
                        cols.iter()
                            .map(|(i, h, c)| {
                                series(t, c, node_label(info, *i), vec![h.clone()], i - 1)
                                    .of(Member::Node(*i))
                            })
                            .collect(),
                    )
                })
                .collect::<Vec<Panel>>()
        })
    };
    add(
        "control",
        match (node_panel("u", "u_i"), node_panel("rho", "ρ_i")) {
            (None, _) => Err(Why::NoControl),
            (Some(u), rho) => {
                let what = if rho.is_some() {
                    "control inputs u_i and couplings ρ_i"
                } else {
                    "control inputs u_i (no node controller: no ρ_i)"
                };
                Ok((
                    format!("{name}: {what}"),
                    u.into_iter().chain(rho.into_iter().flatten()).collect(),
                ))
            }
        },
    );

    add("disturbance", disturbances(table, info, t));

    let edge_panels: Vec<Panel> = [
        ("v", "v_g", "edge outputs v_g"),
        ("varrho", "ϱ_g", "ϱ_g"),
        ("eta", "η_g", "η_g"),
        ("kappa", "κ_g", "κ_g"),
    ]
    .iter()
    .flat_map(|(q, y_label, _)| {
        // κ_g is one gain per edge; v, ϱ, η have one column per channel.
        let groups = if *q == "kappa" {
            vec![(String::new(), numbered(table, "edge", q))]
        } else {
            channels(table, "edge", q)
        };
        groups
            .into_iter()
            .filter(|(_, cols)| !cols.is_empty())
            .map(|(ch, cols)| {
                panel(
                    &format!("{y_label}{ch}"),
                    cols.iter()
                        .map(|(g, h, c)| {
                            series(t, c, format!("edge {g}"), vec![h.clone()], g - 1)
                                .of(Member::Edge(*g))
                        })
                        .collect(),
                )
            })
            .collect::<Vec<Panel>>()
    })
    .collect();
    add(
        "edges",
        if edge_panels.is_empty() {
            Err(Why::NoEdgeElements)
        } else {
            let what: Vec<&str> = edge_panels.iter().map(|p| p.y_label.as_str()).collect();
            Ok((
                format!("{name}: edge signals {}", what.join(", ")),
                edge_panels,
            ))
        },
    );

    let eta = numbered(table, "edge", "eta");
    add(
        "eta",
        if eta.is_empty() {
            Err(Why::NoDynamicEdges)
        } else {
            Ok((
                format!("{name}: dynamic edge states η_g(t)"),
                vec![panel(
                    "η_g",
                    eta.iter()
                        .map(|(g, h, c)| {
                            series(t, c, format!("edge {g}"), vec![h.clone()], g - 1)
                                .of(Member::Edge(*g))
                        })
                        .collect(),
                )],
            ))
        },
    );

    let gains: Vec<Series> = table
        .header
        .iter()
        .zip(&table.columns)
        .filter(|(h, _)| h.split_once('.').is_some_and(|(_, q)| is_gain(q)))
        .enumerate()
        .map(|(k, (h, c))| {
            let s = series(t, c, gain_label(h), vec![h.clone()], k);
            match member_of(h) {
                Some(m) => s.of(m),
                None => s,
            }
        })
        .collect();
    add(
        "gains",
        if gains.is_empty() {
            Err(Why::NoGains)
        } else {
            Ok((
                format!("{name}: adaptive gains"),
                vec![panel("gain", gains)],
            ))
        },
    );

    add("lyapunov", lyapunov(inp.lyapunov, info));
    add("step_size", step_size(inp.steps, info));
    add("blocks", blocks(table, info, t));

    if let Some(re) = inp.columns {
        let matched: Vec<Series> = table
            .header
            .iter()
            .zip(&table.columns)
            .filter(|(h, _)| *h != "t" && re.is_match(h))
            .enumerate()
            .map(|(k, (h, c))| series(t, c, h.clone(), vec![h.clone()], k))
            .collect();
        add(
            "columns",
            if matched.is_empty() {
                Err(Why::NoColumnMatches {
                    pattern: re.to_string(),
                })
            } else {
                Ok((
                    format!("{name}: columns matching {re}"),
                    vec![panel("value", matched)],
                ))
            },
        );
    }

    if let Some(re) = inp.columns {
        figs.retain_mut(|f| {
            if f.stem != "columns" {
                for p in &mut f.panels {
                    p.series
                        .retain(|s| s.sources.iter().any(|c| re.is_match(c)));
                }
                f.panels
                    .retain(|p| !p.series.is_empty() || p.heat.is_some());
            }
            if f.panels.is_empty() {
                skips.push(Skip {
                    stem: f.stem,
                    reason: Why::NoLineMatches {
                        pattern: re.to_string(),
                    }
                    .to_string(),
                });
            }
            !f.panels.is_empty()
        });
    }
    if let Some(nodes) = inp.nodes {
        figs.retain_mut(|f| {
            for p in &mut f.panels {
                p.series.retain(|s| match s.member {
                    Some(Member::Node(i)) => nodes.contains(i),
                    _ => true,
                });
            }
            f.panels
                .retain(|p| !p.series.is_empty() || p.heat.is_some());
            if f.panels.is_empty() {
                skips.push(Skip {
                    stem: f.stem,
                    reason: Why::NoSelectedNode.to_string(),
                });
            }
            !f.panels.is_empty()
        });
    }
    for f in &mut figs {
        for p in &mut f.panels {
            summary::summarize(p);
        }
    }
    figs.retain(|f| {
        let lines = f
            .panels
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| &s.points)
            .any(|p| p.0.is_finite() && p.1.is_finite());
        let heat = f
            .panels
            .iter()
            .filter_map(|p| p.heat.as_ref())
            .flat_map(|h| &h.rows)
            .any(|(_, v)| v.iter().any(|v| v.is_finite()));
        let any = lines || heat;
        if !any {
            skips.push(Skip {
                stem: f.stem,
                reason: Why::NoFiniteValue.to_string(),
            });
        }
        any
    });
    let order = |stem: &str| STEMS.iter().position(|s| *s == stem);
    skips.sort_by_key(|s| order(s.stem));
    (figs, skips)
}

/// The first plant state of every node (`x1` for built-in plants; a custom plant's first
/// state has the agent's name for it, so the figure needs one name on every node).
fn first_states(table: &Table, info: &RunInfo, t: &[f64]) -> Built {
    let mut firsts: Vec<(usize, &String, &[f64])> = Vec::new();
    for (h, c) in table.header.iter().zip(&table.columns) {
        let Some((who, _)) = h.split_once('.') else {
            continue;
        };
        let Some(i) = who
            .strip_prefix("node")
            .and_then(|i| i.parse::<usize>().ok())
        else {
            continue;
        };
        if firsts.iter().all(|(j, _, _)| *j != i) {
            firsts.push((i, h, c));
        }
    }
    if firsts.is_empty() {
        return Err(Why::NoNodeColumns);
    }
    let q = |h: &str| {
        h.split_once('.')
            .map_or(String::new(), |(_, q)| q.to_string())
    };
    let q0 = q(firsts[0].1);
    if ["y", "u", "rho"].contains(&q0.as_str()) {
        return Err(Why::NoStates {
            first: firsts[0].1.clone(),
        });
    }
    if let Some(other) = firsts.iter().find(|(_, h, _)| q(h) != q0) {
        return Err(Why::StateNamesDiffer(firsts[0].1.clone(), other.1.clone()));
    }
    let title = if q0 == "x1" {
        "first plant state x_i,1(t)".to_string()
    } else {
        format!("first plant state {q0}_i(t)")
    };
    Ok((
        format!("{}: {title}", info.name),
        vec![panel(
            &if q0 == "x1" {
                "x_i,1".to_string()
            } else {
                format!("{q0}_i")
            },
            firsts
                .iter()
                .map(|(i, h, c)| {
                    series(t, c, node_label(info, *i), vec![(*h).clone()], i - 1)
                        .of(Member::Node(*i))
                })
                .collect(),
        )],
    ))
}

/// `d_i` of every disturbed node, and beside it (dashed) the internal model's estimate
/// `R_i ξ_i`: Theorem 1's `u_i = -R_i ξ_i + k_i ρ_i` rejects `d_i` as `R_i ξ_i → d_i`.
/// With Theorem 2's edge internal models instead, `u_i = -Σ_g b_ig v_g` holds the estimate
/// `Σ_k w_k · column(prefix k)` row by row (an estimate `R_i ξ_i` or `H_g ζ_g`), with the
/// names of the columns it reads; `None` when one of `prefix1 … prefixK` is not recorded.
fn weighted_columns(
    table: &Table,
    prefix: &str,
    weights: &[f64],
    rows: usize,
) -> Option<(Vec<String>, Vec<f64>)> {
    let columns: Vec<(String, &[f64])> = (1..=weights.len())
        .map(|k| {
            let c = format!("{prefix}{k}");
            table.column(&c).map(|v| (c, v))
        })
        .collect::<Option<_>>()?;
    let sum = (0..rows)
        .map(|r| {
            weights
                .iter()
                .zip(&columns)
                .map(|(w, (_, c))| w * c[r])
                .sum()
        })
        .collect();
    Some((columns.into_iter().map(|(c, _)| c).collect(), sum))
}

/// One panel per block: its outputs and states. A block's columns are those whose participant
/// is not a network one (`node<i>`, `exo<i>`, `edge<g>`), in the order they are recorded.
fn blocks(table: &Table, info: &RunInfo, t: &[f64]) -> Built {
    let network = |p: &str| {
        ["node", "exo", "edge"].iter().any(|prefix| {
            p.strip_prefix(prefix)
                .is_some_and(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_digit()))
        })
    };
    let mut panels: Vec<(String, Vec<Series>)> = Vec::new();
    for (h, c) in table.header.iter().zip(&table.columns) {
        let Some((block, _)) = h.split_once('.') else {
            continue;
        };
        if network(block) {
            continue;
        }
        let k = match panels.iter().position(|(b, _)| b == block) {
            Some(k) => k,
            None => {
                panels.push((block.to_string(), Vec::new()));
                panels.len() - 1
            }
        };
        let color = panels[k].1.len();
        panels[k]
            .1
            .push(series(t, c, h.clone(), vec![h.clone()], color));
    }
    if panels.is_empty() {
        return Err(Why::NoBlocks);
    }
    Ok((
        format!("{}: blocks (one panel per block)", info.name),
        panels.into_iter().map(|(b, s)| panel(&b, s)).collect(),
    ))
}

/// `(B H ζ)_i = Σ_g b_ig H_g ζ_g`, which tends to `d_i − d̄` (`1ᵀB = 0`: the mean `d̄`
/// of the disturbances is common to all nodes and stays in the synchronized motion), so
/// that figure draws `d_i − d̄` against it.
fn disturbances(table: &Table, info: &RunInfo, t: &[f64]) -> Built {
    let ds = numbered(table, "exo", "d");
    let groups = channels(table, "exo", "d");
    if ds.is_empty() && !groups.is_empty() {
        // q > 1: every channel's d_i, one panel per channel.
        return Ok((
            format!(
                "{}: disturbances d_i (one panel per output channel)",
                info.name
            ),
            groups
                .iter()
                .map(|(ch, cols)| {
                    panel(
                        &format!("d_i{ch}"),
                        cols.iter()
                            .map(|(i, h, d)| {
                                series(t, d, node_label(info, *i), vec![h.clone()], i - 1)
                                    .of(Member::Node(*i))
                            })
                            .collect(),
                    )
                })
                .collect(),
        ));
    }
    if ds.is_empty() {
        return Err(Why::NoDisturbances);
    }
    let edge_estimates = edge_estimates(table, info, t);
    if !edge_estimates.is_empty() {
        let n = numbered(table, "node", "y").len().max(ds.len());
        let mean: Vec<f64> = (0..t.len())
            .map(|r| ds.iter().map(|(_, _, d)| d[r]).sum::<f64>() / n as f64)
            .collect();
        let mut lines = Vec::new();
        for (i, sources, est) in edge_estimates {
            let d = ds.iter().find(|(k, _, _)| *k == i);
            let rel: Vec<f64> = (0..t.len())
                .map(|r| d.map_or(0.0, |(_, _, d)| d[r]) - mean[r])
                .collect();
            let mut d_sources: Vec<String> = ds.iter().map(|(_, h, _)| h.clone()).collect();
            d_sources.sort();
            lines.push(
                series(
                    t,
                    &rel,
                    format!("d_{i} − mean(d) ({})", node_label(info, i)),
                    d_sources,
                    i - 1,
                )
                .of(Member::Node(i)),
            );
            let mut s = series(t, &est, format!("(B H ζ)_{i} (estimate)"), sources, i - 1)
                .of(Member::Node(i));
            s.dashed = true;
            lines.push(s);
        }
        return Ok((
            format!(
                "{}: disturbances d_i − mean(d) (solid) and edge internal-model estimates (B H ζ)_i (dashed)",
                info.name
            ),
            vec![panel("d_i − mean(d)", lines)],
        ));
    }
    let mut lines = Vec::new();
    let mut estimates = 0;
    for (i, h, d) in &ds {
        lines.push(
            series(
                t,
                d,
                format!("d_{i} ({})", node_label(info, *i)),
                vec![h.clone()],
                i - 1,
            )
            .of(Member::Node(*i)),
        );
        let Some(r) = info.nodes.get(i).and_then(|n| n.internal_model_r.as_ref()) else {
            continue;
        };
        let Some((sources, est)) = weighted_columns(table, &format!("node{i}.xi"), r, t.len())
        else {
            continue;
        };
        let mut s =
            series(t, &est, format!("R_{i} ξ_{i} (estimate)"), sources, i - 1).of(Member::Node(*i));
        s.dashed = true;
        lines.push(s);
        estimates += 1;
    }
    let title = if estimates > 0 {
        "disturbances d_i (solid) and internal-model estimates R_i ξ_i (dashed)"
    } else {
        "disturbances d_i (no internal model estimates them)"
    };
    Ok((format!("{}: {title}", info.name), vec![panel("d_i", lines)]))
}

/// `(B H ζ)_i = Σ_g b_ig H_g ζ_g` for every node i incident to an edge with an internal
/// model (node, source columns, values), ascending i; empty without edge internal models.
fn edge_estimates(table: &Table, info: &RunInfo, t: &[f64]) -> Vec<(usize, Vec<String>, Vec<f64>)> {
    let mut per_node: std::collections::BTreeMap<usize, (Vec<String>, Vec<f64>)> =
        Default::default();
    for (g, e) in &info.edges {
        let Some(h) = &e.internal_model_h else {
            continue;
        };
        let Some((zeta, hz)) = weighted_columns(table, &format!("edge{g}.zeta"), h, t.len()) else {
            continue;
        };
        for (node, b) in [(e.nodes.0, e.b.0), (e.nodes.1, e.b.1)] {
            let entry = per_node
                .entry(node)
                .or_insert_with(|| (Vec::new(), vec![0.0; t.len()]));
            entry.0.extend(zeta.iter().cloned());
            for (acc, v) in entry.1.iter_mut().zip(&hz) {
                *acc += b * v;
            }
        }
    }
    per_node.into_iter().map(|(i, (s, v))| (i, s, v)).collect()
}

fn lyapunov(l: Option<&Table>, info: &RunInfo) -> Built {
    let Some(l) = l else {
        let custom = info.nodes.values().any(|n| n.is_custom());
        return Err(if custom {
            Why::NoLyapunovCustom
        } else {
            Why::NoLyapunov
        });
    };
    let (Ok(lt), Some(v)) = (l.t(), l.column("V")) else {
        return Err(Why::NoLyapunovColumns);
    };
    let (symbol, which) = match info.lyapunov_kind.as_str() {
        "theorem2" => ("W", "Theorem 2"),
        "theorem1" => ("V", "Theorem 1"),
        _ => ("V", "Lyapunov function"),
    };
    Ok((
        format!("{}: {which} Lyapunov function {symbol}(t)", info.name),
        vec![panel(
            symbol,
            vec![series(lt, v, format!("{symbol}(t)"), vec!["V".into()], 0)],
        )],
    ))
}

/// An adaptive run's steps: the accepted steps' h over t, and every attempt's error norm
/// against the acceptance line at 1 (the rejected attempts are the points above it).
fn step_size(steps: Option<&Table>, info: &RunInfo) -> Built {
    let steps = steps.ok_or(Why::FixedStep)?;
    let (Ok(t), Some(h), Some(error), Some(accepted)) = (
        steps.t(),
        steps.column("h"),
        steps.column("error"),
        steps.column("accepted"),
    ) else {
        return Err(Why::NoStepColumns);
    };
    let kept = |pick: &dyn Fn(usize) -> bool, values: &[f64]| -> Vec<(f64, f64)> {
        (0..t.len())
            .filter(|&i| pick(i))
            .map(|i| (t[i], values[i]))
            .collect()
    };
    let line = |label: &str, source: &str, points: Vec<(f64, f64)>, color: usize| Series {
        label: label.into(),
        sources: vec![source.into()],
        points,
        color,
        dashed: false,
        member: None,
        highlight: false,
    };
    let rejected = accepted.iter().filter(|&&a| a == 0.0).count();
    let mut h_panel = panel(
        "h",
        vec![line(
            "h of the accepted steps",
            "h",
            kept(&|i| accepted[i] == 1.0, h),
            0,
        )],
    );
    h_panel.log_y = true;
    let mut e_panel = panel(
        "error norm",
        vec![line("every attempt", "error", kept(&|_| true, error), 1)],
    );
    e_panel.log_y = true;
    e_panel
        .references
        .push((1.0, "accepted at or below 1".into()));
    Ok((
        format!(
            "{}: step size h(t) ({} accepted, {rejected} rejected)",
            info.name,
            t.len() - rejected
        ),
        vec![h_panel, e_panel],
    ))
}

#[cfg(test)]
mod tests {
    use super::super::info::NodeInfo;
    use super::*;

    fn table(header: &[&str], rows: usize, f: impl Fn(usize, usize) -> f64) -> Table {
        Table {
            header: header.iter().map(|h| h.to_string()).collect(),
            columns: (0..header.len())
                .map(|c| {
                    (0..rows)
                        .map(|r| if c == 0 { r as f64 } else { f(c, r) })
                        .collect()
                })
                .collect(),
        }
    }

    fn stems(figs: &[Figure]) -> Vec<&str> {
        figs.iter().map(|f| f.stem).collect()
    }

    fn reason<'a>(skips: &'a [Skip], stem: &str) -> &'a str {
        &skips
            .iter()
            .find(|s| s.stem == stem)
            .unwrap_or_else(|| panic!("{stem} not skipped: {skips:?}"))
            .reason
    }

    fn theorem1_like() -> (Table, RunInfo) {
        let t = table(
            &[
                "t",
                "node1.x1",
                "node1.xi1",
                "node1.k",
                "node1.y",
                "node1.u",
                "node1.rho",
                "node2.x1",
                "node2.xi1",
                "node2.xi2",
                "node2.k",
                "node2.y",
                "node2.u",
                "node2.rho",
                "exo1.w1",
                "exo1.d",
                "exo2.w1",
                "exo2.w2",
                "exo2.d",
            ],
            20,
            |c, r| (c * 100 + r) as f64,
        );
        let mut info = RunInfo {
            name: "demo".into(),
            ..RunInfo::default()
        };
        info.nodes.insert(
            1,
            NodeInfo {
                plant: "van-der-pol".into(),
                agent: None,
                internal_model_r: Some(vec![1.0]),
            },
        );
        info.nodes.insert(
            2,
            NodeInfo {
                plant: "custom".into(),
                agent: Some("fhn".into()),
                internal_model_r: Some(vec![2.0, -1.0]),
            },
        );
        (t, info)
    }

    #[test]
    fn node_controllers_get_control_disturbance_and_gains_but_no_edge_figures() {
        let (t, info) = theorem1_like();
        let (figs, skips) = select(&Inputs {
            trajectory: &t,
            lyapunov: None,
            steps: None,
            info: &info,
            columns: None,
            nodes: None,
        });
        assert_eq!(
            stems(&figs),
            [
                "x1",
                "y",
                "error",
                "sync_error",
                "control",
                "disturbance",
                "gains"
            ]
        );
        let skipped: Vec<&str> = skips.iter().map(|s| s.stem).collect();
        assert_eq!(
            skipped,
            [
                "error_map",
                "edges",
                "eta",
                "lyapunov",
                "step_size",
                "blocks"
            ]
        );
        assert!(reason(&skips, "blocks").contains("no blocks"), "{skips:?}");
        assert!(
            reason(&skips, "error_map").contains("2 nodes drawn"),
            "{skips:?}"
        );
        assert!(
            reason(&skips, "step_size").contains("fixed-step method"),
            "{skips:?}"
        );
        assert!(
            reason(&skips, "lyapunov").contains("custom plants"),
            "{skips:?}"
        );
        let control = &figs[4];
        assert_eq!(control.panels.len(), 2, "u and ρ panels");
        assert_eq!(control.panels[1].y_label, "ρ_i");
        // The custom plant is marked in the legend, the built-in one is not.
        let labels: Vec<&str> = figs[1].panels[0]
            .series
            .iter()
            .map(|s| s.label.as_str())
            .collect();
        assert_eq!(labels, ["node 1", "node 2 [custom]"]);
        // d_2 against R_2 ξ_2 = 2 ξ_1 - ξ_2, dashed, in node 2's colour.
        let d = &figs[5].panels[0].series;
        assert_eq!(d.len(), 4);
        let est = &d[3];
        assert!(est.dashed && est.color == 1 && est.label.starts_with("R_2 ξ_2"));
        let (xi1, xi2) = (800.0 + 5.0, 900.0 + 5.0);
        assert_eq!(est.points[5], (5.0, 2.0 * xi1 - xi2));
        // The errors sum to zero at every time.
        let e = &figs[2].panels[0].series;
        assert_eq!(e[0].points[3].1 + e[1].points[3].1, 0.0);
    }

    #[test]
    fn edge_controllers_get_edge_panels_and_state_names_must_agree() {
        let t = table(
            &[
                "t",
                "node1.x1",
                "node1.y",
                "node1.u",
                "node2.v",
                "node2.y",
                "node2.u",
                "edge1.zeta1",
                "edge1.kappa",
                "edge1.v",
                "edge1.varrho",
            ],
            5,
            |c, r| (c + r) as f64,
        );
        let info = RunInfo {
            name: "e".into(),
            ..RunInfo::default()
        };
        let (figs, skips) = select(&Inputs {
            trajectory: &t,
            lyapunov: None,
            steps: None,
            info: &info,
            columns: None,
            nodes: None,
        });
        assert!(
            reason(&skips, "x1").contains("node1.x1 and node2.v"),
            "{skips:?}"
        );
        assert!(reason(&skips, "disturbance").contains("no exosystem"));
        assert!(reason(&skips, "eta").contains("no dynamic edges"));
        assert!(reason(&skips, "lyapunov").contains("no Lyapunov function applies"));
        let edges = figs.iter().find(|f| f.stem == "edges").expect("edges");
        let labels: Vec<&str> = edges.panels.iter().map(|p| p.y_label.as_str()).collect();
        assert_eq!(labels, ["v_g", "ϱ_g", "κ_g"]);
        let control = figs.iter().find(|f| f.stem == "control").expect("control");
        assert_eq!(control.panels.len(), 1, "no ρ without node controllers");
        // Every stem is either drawn or skipped, exactly once (no `columns` without --columns).
        let mut all: Vec<&str> = stems(&figs);
        all.extend(skips.iter().map(|s| s.stem));
        all.sort_unstable();
        let mut expected: Vec<&str> = STEMS.iter().copied().filter(|s| *s != "columns").collect();
        expected.sort_unstable();
        assert_eq!(all, expected);
    }

    #[test]
    fn columns_regex_keeps_matching_lines_and_says_what_it_dropped() {
        let (t, info) = theorem1_like();
        let re = Regex::new(r"^node2\.(y|rho)$").unwrap();
        let (figs, skips) = select(&Inputs {
            trajectory: &t,
            lyapunov: None,
            steps: None,
            info: &info,
            columns: Some(&re),
            nodes: None,
        });
        assert_eq!(
            stems(&figs),
            ["y", "error", "sync_error", "control", "columns"]
        );
        let control = figs.iter().find(|f| f.stem == "control").unwrap();
        assert_eq!(control.panels.len(), 1);
        assert_eq!(control.panels[0].y_label, "ρ_i");
        let cols = figs.iter().find(|f| f.stem == "columns").unwrap();
        let labels: Vec<&str> = cols.panels[0]
            .series
            .iter()
            .map(|s| s.label.as_str())
            .collect();
        assert_eq!(labels, ["node2.y", "node2.rho"]);
        assert!(reason(&skips, "gains").contains("--columns"), "{skips:?}");
        assert!(reason(&skips, "x1").contains("--columns"), "{skips:?}");
        let none = Regex::new("nothing").unwrap();
        let (figs, skips) = select(&Inputs {
            trajectory: &t,
            lyapunov: None,
            steps: None,
            info: &info,
            columns: Some(&none),
            nodes: None,
        });
        assert!(figs.is_empty());
        assert!(reason(&skips, "columns").contains("no column"), "{skips:?}");
    }

    /// Two nodes, one edge g = 1 from node 1 to node 2 with `b = (-1, 1)` and `H_1 = [2]`:
    /// `(B H ζ)_1 = -2 ζ`, `(B H ζ)_2 = 2 ζ`, drawn against `d_i − d̄`.
    #[test]
    fn edge_internal_models_estimate_the_disturbances_relative_to_their_mean() {
        let t = table(
            &[
                "t",
                "node1.x1",
                "node1.y",
                "node2.x1",
                "node2.y",
                "exo1.w1",
                "exo1.d",
                "edge1.zeta1",
            ],
            3,
            |c, r| match c {
                6 => 4.0,
                7 => r as f64,
                _ => 0.0,
            },
        );
        let mut info = RunInfo::default();
        info.edges.insert(
            1,
            super::super::info::EdgeInfo {
                nodes: (1, 2),
                b: (-1.0, 1.0),
                internal_model_h: Some(vec![2.0]),
            },
        );
        let (figs, _) = select(&Inputs {
            trajectory: &t,
            lyapunov: None,
            steps: None,
            info: &info,
            columns: None,
            nodes: None,
        });
        let d = figs
            .iter()
            .find(|f| f.stem == "disturbance")
            .expect("disturbance");
        let s = &d.panels[0].series;
        let labels: Vec<&str> = s.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(
            labels,
            [
                "d_1 − mean(d) (node 1)",
                "(B H ζ)_1 (estimate)",
                "d_2 − mean(d) (node 2)",
                "(B H ζ)_2 (estimate)"
            ]
        );
        // d = (4, 0), d̄ = 2.
        assert_eq!(s[0].points[2], (2.0, 2.0));
        assert_eq!(s[2].points[2], (2.0, -2.0));
        assert_eq!(s[1].points[2], (2.0, -4.0));
        assert_eq!(s[3].points[2], (2.0, 4.0));
        assert!(s[1].dashed && !s[0].dashed);
    }

    /// Nine nodes: the per-node figures show bands, a median and the farthest node (not
    /// nine lines), the error map is drawn; `--nodes 2-4` gives three lines and no map.
    #[test]
    fn many_nodes_get_summary_panels_and_nodes_selects_lines() {
        let mut header = vec!["t".to_string()];
        for i in 1..=9 {
            header.extend([format!("node{i}.x1"), format!("node{i}.y")]);
        }
        let header: Vec<&str> = header.iter().map(String::as_str).collect();
        // y_i = i·e^(−t): node 9 is the farthest from the mean.
        let t = table(&header, 10, |c, r| {
            c.div_ceil(2) as f64 * (-(r as f64)).exp()
        });
        let info = RunInfo::default();
        let (figs, skips) = select(&Inputs {
            trajectory: &t,
            lyapunov: None,
            steps: None,
            info: &info,
            columns: None,
            nodes: None,
        });
        for stem in ["x1", "y", "error"] {
            let f = figs.iter().find(|f| f.stem == stem).expect(stem);
            let p = &f.panels[0];
            assert_eq!(p.bands.len(), 2, "{stem}");
            let labels: Vec<&str> = p.series.iter().map(|s| s.label.as_str()).collect();
            assert_eq!(
                labels,
                ["median", "node 9, the farthest from the mean"],
                "{stem}"
            );
        }
        let map = figs.iter().find(|f| f.stem == "error_map").expect("map");
        let heat = map.panels[0].heat.as_ref().expect("a heat map");
        assert_eq!(heat.rows.len(), 9);
        // |y_9 − ȳ| = 4 e^(−t) at t = 0.
        assert_eq!(heat.rows[8], (9, heat.rows[8].1.clone()));
        assert!((heat.rows[8].1[0] - 4.0).abs() < 1e-12);
        assert!(!skips.iter().any(|s| s.stem == "error_map"));

        let some: NodeSet = "2-4".parse().unwrap();
        let (figs, skips) = select(&Inputs {
            trajectory: &t,
            lyapunov: None,
            steps: None,
            info: &info,
            columns: None,
            nodes: Some(&some),
        });
        let e = figs.iter().find(|f| f.stem == "error").expect("error");
        let labels: Vec<&str> = e.panels[0]
            .series
            .iter()
            .map(|s| s.label.as_str())
            .collect();
        assert_eq!(labels, ["node 2", "node 3", "node 4"]);
        assert!(e.panels[0].bands.is_empty());
        assert!(
            reason(&skips, "error_map").contains("3 nodes drawn"),
            "{skips:?}"
        );
        // The network's sync error stays.
        assert!(figs.iter().any(|f| f.stem == "sync_error"));
    }

    #[test]
    fn all_non_finite_values_skip_the_figure() {
        let t = table(
            &["t", "node1.x1", "node1.y", "node2.x1", "node2.y"],
            4,
            |c, _| {
                if c == 1 || c == 3 { f64::NAN } else { 1.0 }
            },
        );
        let info = RunInfo::default();
        let (figs, skips) = select(&Inputs {
            trajectory: &t,
            lyapunov: None,
            steps: None,
            info: &info,
            columns: None,
            nodes: None,
        });
        assert!(!stems(&figs).contains(&"x1"));
        assert!(reason(&skips, "x1").contains("no finite value"));
        assert!(stems(&figs).contains(&"y"));
    }
}
