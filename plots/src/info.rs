//! What the figures need to know about a run beyond its CSV files, read from `summary.json`:
//! the run's name, its Lyapunov function's kind, where a failed or interrupted run stopped,
//! and, per node, whether the plant is a custom agent and the internal model's `R_i` (so
//! that the disturbance figure can draw `R_i ξ_i` against `d_i`). `run` records the node
//! facts in the summary's `nodes` array ([`nodes_json`]); older results without it still
//! plot, without the estimate lines and the custom-plant marks.

use std::collections::BTreeMap;
use std::path::Path;

use cosync_core::element::{EdgeLaw, NodeControl};
use cosync_core::network::{ElementConfig, Network, ParticipantKind};
use serde_json::{Value, json};

/// One node's facts, as `run` records them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeInfo {
    /// `van-der-pol`, `chua`, `lure`, or `custom`.
    pub plant: String,
    /// The file name of a custom plant's command (no directory: results stay portable).
    pub agent: Option<String>,
    /// `R_i` of the node's internal model, when its controller has one.
    pub internal_model_r: Option<Vec<f64>>,
}

impl NodeInfo {
    pub fn is_custom(&self) -> bool {
        self.plant == "custom"
    }
}

/// Where a run that did not complete stopped.
#[derive(Clone, Debug, PartialEq)]
pub struct Stop {
    /// `failed`, `interrupted`, `running` (a run killed outright), …
    pub status: String,
    pub t: f64,
    pub step: Option<u64>,
    /// The participant the run blames (`failed_participant`).
    pub participant: Option<String>,
}

impl Stop {
    /// For the title: `run failed`, `run interrupted`, `run not finished` (a summary that
    /// still says `running`: the coordinator was killed, or the run goes on).
    pub fn title(&self) -> String {
        match self.status.as_str() {
            "running" => "run not finished".into(),
            s => format!("run {s}"),
        }
    }

    /// For the marker's legend entry, before ` at t = …`.
    pub fn what(&self) -> &str {
        match self.status.as_str() {
            "running" => "last record",
            s => s,
        }
    }
}

/// The run facts the figures use.
#[derive(Clone, Debug, Default)]
pub struct RunInfo {
    pub name: String,
    /// `theorem1`, `theorem2` or empty.
    pub lyapunov_kind: String,
    pub stop: Option<Stop>,
    /// Node number (1-based) → facts; empty for results written before `nodes` existed.
    pub nodes: BTreeMap<usize, NodeInfo>,
    /// Edge number (1-based) → facts of its element.
    pub edges: BTreeMap<usize, EdgeInfo>,
    /// The run's scheduled events (`[[event]]`): time and action, marked on every figure.
    pub events: Vec<(f64, String)>,
}

/// One edge element's facts: its endpoints (tail first), `(b_ig, b_jg)`, and `H_g` when it
/// runs Theorem 2's internal model.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EdgeInfo {
    pub nodes: (usize, usize),
    pub b: (f64, f64),
    pub internal_model_h: Option<Vec<f64>>,
}

/// The summary's `edges` array: `{"edge": g, "nodes": [i, j], "b": [b_ig, b_jg],
/// "internal_model_h": […]}` for every edge element.
pub fn edges_json(network: &Network) -> Value {
    let ps = &network.participants;
    let edges: Vec<Value> = ps
        .iter()
        .filter(|p| p.kind == ParticipantKind::Edge)
        .map(|p| {
            let ends: Vec<usize> = p
                .inputs
                .iter()
                .filter_map(|&k| ps.get(k))
                .map(|q| q.id)
                .collect();
            let (b, h) = match &p.element {
                ElementConfig::Edge(e) => {
                    let h = match &e.law {
                        EdgeLaw::Controller(c) if c.mode.has_internal_model() => {
                            Some(c.h_row.clone())
                        }
                        _ => None,
                    };
                    (Some(e.b), h)
                }
                ElementConfig::Custom(c) => (c.edge.as_ref().map(|w| w.b), None),
                _ => (None, None),
            };
            let mut o = json!({ "edge": p.id, "nodes": ends });
            if let Some(b) = b {
                o["b"] = json!([b.0, b.1]);
            }
            if let Some(h) = h {
                o["internal_model_h"] = json!(h);
            }
            o
        })
        .collect();
    Value::Array(edges)
}

/// The summary's `nodes` array: `{"node": i, "plant": …, "agent": …, "internal_model_r": […]}`.
pub fn nodes_json(network: &Network) -> Value {
    let nodes: Vec<Value> = network
        .participants
        .iter()
        .filter(|p| p.kind == ParticipantKind::Plant)
        .map(|p| {
            let (plant, agent, control) = match &p.element {
                ElementConfig::Plant(e) => {
                    let model = serde_json::to_value(
                        cosync_runtime::wire::participant::Plant::from(&e.plant),
                    )
                    .ok()
                    .and_then(|v| v["model"].as_str().map(str::to_string))
                    .unwrap_or_default();
                    (model, None, e.control.as_ref())
                }
                ElementConfig::Custom(c) => {
                    let agent = Path::new(&c.command)
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned());
                    let control = c.node.as_ref().and_then(|w| w.control.as_ref());
                    ("custom".to_string(), agent, control)
                }
                _ => (String::new(), None, None),
            };
            let r = control.and_then(|c| match c {
                NodeControl::Theorem1(c) if c.mode.has_internal_model() => {
                    c.internal_model.as_ref().map(|m| m.r.clone())
                }
                NodeControl::EdgeWiseAdaptive {
                    internal_model: Some(m),
                    ..
                } => Some(m.r.clone()),
                _ => None,
            });
            let mut o = json!({ "node": p.id, "plant": plant });
            if let Some(a) = agent {
                o["agent"] = json!(a);
            }
            if let Some(r) = r {
                o["internal_model_r"] = json!(r);
            }
            o
        })
        .collect();
    Value::Array(nodes)
}

/// Reads `dir/summary.json` (missing or unreadable: defaults, the directory's name).
pub fn read(dir: &Path) -> RunInfo {
    let summary: Option<Value> = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok());
    let fallback = || {
        dir.canonicalize()
            .ok()
            .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "run".into())
    };
    let Some(s) = summary else {
        return RunInfo {
            name: fallback(),
            ..RunInfo::default()
        };
    };
    from_summary(&s, fallback)
}

fn from_summary(s: &Value, fallback: impl FnOnce() -> String) -> RunInfo {
    let name = s["topology"]
        .as_str()
        .map(str::to_string)
        .unwrap_or_else(fallback);
    let lyapunov_kind = s["lyapunov"]["kind"].as_str().unwrap_or_default().into();
    let status = s["status"].as_str().unwrap_or("completed");
    let stop = (status != "completed").then(|| {
        let at = s
            .get("failed_at")
            .or_else(|| s.get("interrupted_at"))
            .unwrap_or(&Value::Null);
        Stop {
            status: status.to_string(),
            t: at["t"]
                .as_f64()
                .or_else(|| s["t_completed"].as_f64())
                .unwrap_or(f64::NAN),
            step: at["step"]
                .as_u64()
                .or_else(|| s["steps_completed"].as_u64()),
            participant: s["failed_participant"].as_str().map(str::to_string),
        }
    });
    let nodes = s["nodes"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|n| {
                    let id = n["node"].as_u64()? as usize;
                    let r = n["internal_model_r"]
                        .as_array()
                        .map(|r| r.iter().map(|v| v.as_f64().unwrap_or(f64::NAN)).collect());
                    Some((
                        id,
                        NodeInfo {
                            plant: n["plant"].as_str().unwrap_or_default().into(),
                            agent: n["agent"].as_str().map(str::to_string),
                            internal_model_r: r,
                        },
                    ))
                })
                .collect()
        })
        .unwrap_or_default();
    let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let edges = s["edges"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|e| {
                    let g = e["edge"].as_u64()? as usize;
                    let ends = e["nodes"].as_array()?;
                    let b = e["b"].as_array()?;
                    let (i, j) = (ends.first()?.as_u64()?, ends.get(1)?.as_u64()?);
                    Some((
                        g,
                        EdgeInfo {
                            nodes: (i as usize, j as usize),
                            b: (f(b.first()?), f(b.get(1)?)),
                            internal_model_h: e["internal_model_h"]
                                .as_array()
                                .map(|h| h.iter().map(f).collect()),
                        },
                    ))
                })
                .collect()
        })
        .unwrap_or_default();
    let events = s["events"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|e| Some((e["t"].as_f64()?, e["action"].as_str()?.to_string())))
                .collect()
        })
        .unwrap_or_default();
    RunInfo {
        name,
        lyapunov_kind,
        stop,
        nodes,
        edges,
        events,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_run_has_a_stop_and_nodes_are_read() {
        let s = json!({
            "topology": "x", "status": "failed", "lyapunov": null,
            "failed_at": {"step": 321, "stage": 2, "round": 0, "t": 3.21},
            "steps_completed": 320, "t_completed": 3.2, "failed_participant": "node2",
            "nodes": [
                {"node": 1, "plant": "van-der-pol", "internal_model_r": [1.0, 0.0]},
                {"node": 2, "plant": "custom", "agent": "fhn"}
            ],
            "edges": [{"edge": 1, "nodes": [2, 1], "b": [-0.3, 0.3], "internal_model_h": [0.5]},
                      {"edge": 2, "nodes": [1, 2], "b": [1.0, -1.0]}]
        });
        let info = from_summary(&s, || unreachable!());
        let stop = info.stop.expect("a stop");
        assert_eq!(
            (stop.status.as_str(), stop.t, stop.step),
            ("failed", 3.21, Some(321))
        );
        assert_eq!(info.nodes[&1].internal_model_r, Some(vec![1.0, 0.0]));
        assert!(!info.nodes[&1].is_custom());
        assert!(info.nodes[&2].is_custom());
        assert_eq!(info.nodes[&2].agent.as_deref(), Some("fhn"));
        let e = &info.edges[&1];
        assert_eq!((e.nodes, e.b), ((2, 1), (-0.3, 0.3)));
        assert_eq!(e.internal_model_h, Some(vec![0.5]));
        assert_eq!(info.edges[&2].internal_model_h, None);
    }

    #[test]
    fn a_failure_before_the_first_step_falls_back_to_t_completed() {
        let s = json!({"status": "failed", "failed_at": {"phase": "setup"},
                       "steps_completed": 0, "t_completed": 0.0});
        let info = from_summary(&s, || "dir".into());
        assert_eq!(info.name, "dir");
        let stop = info.stop.expect("a stop");
        assert_eq!((stop.t, stop.step), (0.0, Some(0)));
        let done = from_summary(&json!({"status": "completed"}), || "d".into());
        assert!(done.stop.is_none());
        let running = from_summary(&json!({"status": "running"}), || "d".into());
        let stop = running.stop.expect("a stop");
        assert!(
            stop.t.is_nan(),
            "no time known: plot_dir uses the last record's"
        );
        assert_eq!(
            (stop.title().as_str(), stop.what()),
            ("run not finished", "last record")
        );
    }
}
