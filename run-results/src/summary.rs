//! `summary.json` as a type: what a run says about itself, from its first instant
//! (`"status": "running"`) to its end (README.md "Results", docs/failures.md "What is kept").
//!
//! The file is a format: the same run gives the same bytes. It is written through
//! [`serde_json::Value`], whose maps (without serde_json's `preserve_order`) keep their keys
//! sorted, so every object of the file lists its keys in alphabetical order whatever the
//! field order here, as it did when the summary was an untyped `json!` object.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::Value;

/// How the run was integrated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    InProcess,
    /// One process per participant: what a run does unless told otherwise.
    #[default]
    MultiProcess,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Self::InProcess => "in-process",
            Self::MultiProcess => "multi-process",
        }
    }
}

/// Where the run is, or how it ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Running,
    Completed,
    Failed,
    Interrupted,
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// The topology's `name`.
    pub topology: String,
    pub mode: Mode,
    pub status: Status,
    /// The coordinator's pid (a `running` summary whose pid is gone is a killed run).
    pub pid: u32,
    /// UTC, ISO 8601 with milliseconds.
    pub started: String,
    pub h: f64,
    pub steps: u64,
    /// `steps · h`.
    pub t_end: f64,
    pub record_every: u64,
    pub seed: u64,
    pub lambda2: f64,
    pub participants: usize,
    /// A generated graph (`[graph] generator`): how, and its edges (absent for a graph
    /// written out in the file, which lists its edges itself).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub graph: Option<Value>,
    /// The scheduled events (`[[event]]`) the run applies, in step order (absent without).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<EventRecord>,
    /// Everything the final summary adds (absent while the run goes).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub end: Option<End>,
}

/// One applied event of `summary.json` (plots mark `t`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventRecord {
    pub t: f64,
    pub step: u64,
    /// As written in the file, e.g. `remove-edge 2`.
    pub action: String,
}

/// The keys of a final summary.
#[derive(Clone, Debug, Serialize)]
pub struct End {
    /// Records the run produced.
    pub records: u64,
    /// Records in `trajectory.csv` (fewer only when writing it failed).
    pub records_on_disk: u64,
    /// Seconds from the start of the run (after the results folder is prepared) to the end
    /// of its last step, setup of a multi-process run (`setup_s`) included.
    pub wall_s: f64,
    /// Steps per second of the step loop: `steps_completed / (wall_s − setup_s)` (absent when
    /// no step completed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steps_per_s: Option<f64>,
    /// The metrics of the recorded rows (absent when the run has no metrics).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<MetricsSummary>,
    /// Multi-process runs: the processes.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub processes: Option<Processes>,
    /// Leftovers of dead runs this run removed first.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub removed_dead_runs: Vec<String>,
    /// The message printed on stderr (failed runs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failed_participant: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failed_at: Option<Place>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interrupted_at: Option<Place>,
    /// What `plot` reads per node and edge (`cosync_plots::nodes_json`, `edges_json`).
    pub nodes: Value,
    pub edges: Value,
    /// Steps fully integrated, and `steps_completed · h`.
    pub steps_completed: u64,
    pub t_completed: f64,
    /// Per host of a multi-host run: samples its relays sent and received over Zenoh, and
    /// where its participants ran (absent when everything ran here).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hosts: Option<Value>,
    /// An adaptive run's steps: accepted, rejected, the smallest and largest accepted h.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<AdaptiveSteps>,
    /// The event modes the run went through (an FMU's time events), in time order: when and
    /// which participant (absent when there were none).
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub element_events: Vec<ElementEvent>,
}

/// One element's event mode (summary.json's `element_events[]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ElementEvent {
    pub t: f64,
    pub participant: String,
}

/// The steps of an adaptive run (summary.json's `adaptive`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveSteps {
    pub accepted_steps: u64,
    pub rejected_steps: u64,
    pub h_smallest: f64,
    pub h_largest: f64,
}

impl From<&cosync_core::step_control::StepStats> for AdaptiveSteps {
    fn from(s: &cosync_core::step_control::StepStats) -> Self {
        Self {
            accepted_steps: s.accepted,
            rejected_steps: s.rejected,
            h_smallest: s.h_smallest,
            h_largest: s.h_largest,
        }
    }
}

/// A multi-process run's processes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Processes {
    pub processes: usize,
    pub pids: Vec<u32>,
    /// Spawn until every service is connected (absent when setup did not finish).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub setup_s: Option<f64>,
    /// `setup_s` phase by phase (absent when setup did not finish).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub setup_phases: Option<SetupPhases>,
    /// Absent for a run that failed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rounds_per_stage: Option<u32>,
    /// The planes that carried the run (absent for a run that failed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub planes: Option<Planes>,
}

/// Which plane carried what: `{"control": "futex-barrier", "data": "blackboard" | "pubsub",
/// "records": "pubsub"}`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Planes {
    pub control: &'static str,
    pub data: &'static str,
    pub records: &'static str,
}

impl Planes {
    /// A local run's planes, its outputs on `data`.
    pub fn of(data: cosync_runtime::plane::DataPlaneKind) -> Self {
        Self {
            control: "futex-barrier",
            data: data.name(),
            records: cosync_runtime::plane::DataPlaneKind::PubSub.name(),
        }
    }
}

/// How long each phase of a run's setup took, in seconds (they add up to `setup_s`): where a
/// large run's start goes (with 1,024 participants setup is seconds, worth seeing where).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SetupPhases {
    /// Spawning every participant process.
    pub spawn_s: f64,
    /// Until every participant's hello line arrived (their exec, start-up and handshake).
    pub hello_s: f64,
    /// The start lines, then until every participant reported its services connected.
    pub connect_s: f64,
    /// The priming command (the outputs at t = 0) and the coordinator's own connections.
    pub prime_s: f64,
}

/// Where in a run something happened.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum At {
    /// Spawning and the stdin/stdout handshake.
    Start,
    /// Connecting the iceoryx2 services.
    Setup,
    /// Level-0 participants publishing their outputs of step 0.
    Prime,
    /// One round of one stage.
    Round {
        step: u64,
        stage: u32,
        round: u32,
        t: f64,
    },
}

/// Where a run stopped: a stage round (`step`, `stage`, `round`, `t`), a step boundary
/// (`step`, `t`) or a phase of the start (`phase`: `start`, `setup`, `prime`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Place {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phase: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub round: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t: Option<f64>,
}

impl Place {
    /// A step boundary, or a stage of a step without a round (the in-process run).
    pub fn step(step: u64, t: f64) -> Self {
        Self {
            step: Some(step),
            t: Some(t),
            ..Self::default()
        }
    }
}

impl From<At> for Place {
    fn from(at: At) -> Self {
        let phase = |p| Self {
            phase: Some(p),
            ..Self::default()
        };
        match at {
            At::Round {
                step,
                stage,
                round,
                t,
            } => Self {
                step: Some(step),
                stage: Some(stage),
                round: Some(round),
                t: Some(t),
                phase: None,
            },
            At::Start => phase("start"),
            At::Setup => phase("setup"),
            At::Prime => Self {
                step: Some(0),
                t: Some(0.0),
                ..phase("prime")
            },
        }
    }
}

/// The metric keys (`crate::metrics::Metrics::summary`): `null` where a value does not exist
/// (or is not finite, as `json!` writes it). A key metrics.rs adds that is not typed here
/// yet is kept in `other`, so the file never loses one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetricsSummary {
    /// max_i |y_i − ȳ| at the last record.
    pub sync_error_final: Option<f64>,
    /// At t = 10, 25, 50, 100, as far as the run reached; keyed by the time's text.
    pub sync_error_at: BTreeMap<String, Option<f64>>,
    #[serde(rename = "settles_below_1e-3")]
    pub settles_below_1e_3: Option<f64>,
    #[serde(rename = "settles_below_1e-6")]
    pub settles_below_1e_6: Option<f64>,
    pub x1_spread_final: Option<f64>,
    /// The last value of every adaptive gain, by column name.
    pub gains_final: BTreeMap<String, Option<f64>>,
    pub lyapunov: Option<LyapunovSummary>,
    #[serde(flatten)]
    pub other: BTreeMap<String, Value>,
}

/// V (or W) of docs/model.md#lyapunov-functions over the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LyapunovSummary {
    pub kind: String,
    pub k_star: Option<f64>,
    pub sigma: Option<f64>,
    pub initial: Option<f64>,
    #[serde(rename = "final")]
    pub final_: Option<f64>,
    pub max_increase: Option<f64>,
    #[serde(flatten)]
    pub other: BTreeMap<String, Value>,
}

impl MetricsSummary {
    /// Reads the object `Metrics::summary` returns (metrics.rs builds it with `json!`).
    pub fn from_value(v: Value) -> Result<Self, serde_json::Error> {
        serde_json::from_value(v)
    }
}

impl Summary {
    /// The file's text: pretty, keys sorted (see the module's doc), numbers round-trip
    /// exactly, a newline at the end.
    pub fn text(&self) -> Result<String, serde_json::Error> {
        let mut value = serde_json::to_value(self)?;
        clean_times(&mut value, self.h);
        Ok(serde_json::to_string_pretty(&value)? + "\n")
    }
}

/// The summary's times: on the step grid, each is written as trajectory.csv writes its `t`
/// (`cosync_core::record::clean_time`: `55.8`, never the product `55.800000000000004`).
const TIME_KEYS: &[&str] = &[
    "t_end",
    "t_completed",
    "settles_below_1e-3",
    "settles_below_1e-6",
];

/// Replaces every time of the summary ([`TIME_KEYS`], `failed_at.t`, `interrupted_at.t`,
/// `events[].t`) by its grid form.
fn clean_times(summary: &mut Value, h: f64) {
    fn clean(v: Option<&mut Value>, h: f64) {
        if let Some(v) = v
            && let Some(t) = v.as_f64()
            && v.is_f64()
        {
            *v = serde_json::json!(cosync_core::record::clean_time(t, h));
        }
    }
    for key in TIME_KEYS {
        clean(summary.get_mut(*key), h);
    }
    for place in ["failed_at", "interrupted_at"] {
        clean(summary.get_mut(place).and_then(|p| p.get_mut("t")), h);
    }
    if let Some(Value::Array(events)) = summary.get_mut("element_events") {
        for e in events {
            clean(e.get_mut("t"), h);
        }
    }
    if let Some(Value::Array(events)) = summary.get_mut("events") {
        for e in events {
            clean(e.get_mut("t"), h);
        }
    }
}

/// The summary's `graph` of a generated graph: `generator`, its parameters, `seed`,
/// `weight` (a number, or `{"uniform": [lo, hi]}`), and `edges` as `[from, to, weight]`
/// triples, 1-based, edge g at position g (the numbering of `[[edge]] id` and `check`).
pub fn graph_json(topology: &cosync_core::topology::Topology) -> Option<Value> {
    use cosync_core::graph::generate::Family;
    use cosync_core::topology::GeneratedWeight;
    let generated = topology.generated.as_ref()?;
    let mut o = serde_json::json!({
        "generator": generated.family.name(),
        "nodes": topology.graph.n,
        "seed": generated.seed,
        "weight": match generated.weight {
            GeneratedWeight::Fixed(w) => serde_json::json!(w),
            GeneratedWeight::Uniform { lo, hi } => serde_json::json!({ "uniform": [lo, hi] }),
        },
        "edges": topology
            .graph
            .edges
            .iter()
            .map(|e| serde_json::json!([e.i + 1, e.j + 1, e.weight]))
            .collect::<Vec<_>>(),
    });
    match generated.family {
        Family::Grid { rows, cols } => {
            o["rows"] = serde_json::json!(rows);
            o["cols"] = serde_json::json!(cols);
        }
        Family::ErdosRenyi { p } => o["p"] = serde_json::json!(p),
        Family::WattsStrogatz { k, p } => {
            o["k"] = serde_json::json!(k);
            o["p"] = serde_json::json!(p);
        }
        Family::BarabasiAlbert { m } => o["m"] = serde_json::json!(m),
        Family::Ring | Family::Path | Family::Star | Family::Complete => {}
    }
    Some(o)
}

/// A running summary, for tests of the modules that write it.
#[cfg(test)]
pub fn example() -> Summary {
    tests::running()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    pub(super) fn running() -> Summary {
        Summary {
            topology: "fig2-left".into(),
            mode: Mode::MultiProcess,
            status: Status::Running,
            pid: 42,
            started: "2026-12-15T13:29:37.123Z".into(),
            h: 0.01,
            steps: 100,
            t_end: 1.0,
            record_every: 10,
            seed: 7,
            lambda2: 0.5857864376269049,
            participants: 3,
            graph: None,
            events: Vec::new(),
            end: None,
        }
    }

    /// The running summary as the untyped `json!` of run.rs wrote it.
    #[test]
    fn the_running_summary_is_the_json_it_replaced() {
        let s = running();
        let old = json!({
            "topology": "fig2-left",
            "mode": "multi-process",
            "status": "running",
            "pid": 42,
            "started": "2026-12-15T13:29:37.123Z",
            "h": 0.01,
            "steps": 100,
            "t_end": 1.0,
            "record_every": 10,
            "seed": 7,
            "lambda2": 0.5857864376269049,
            "participants": 3,
        });
        let text = s.text().unwrap();
        assert_eq!(text, serde_json::to_string_pretty(&old).unwrap() + "\n");
        // Sorted keys: `h` before `lambda2` before `mode`.
        assert!(text.find("\"h\"").unwrap() < text.find("\"lambda2\"").unwrap());
    }

    #[test]
    fn a_failed_summary_has_its_keys_and_no_others() {
        let metrics = json!({
            "sync_error_final": 0.25,
            "sync_error_at": { "10": 0.5 },
            "settles_below_1e-3": null,
            "settles_below_1e-6": null,
            "x1_spread_final": 1.5,
            "gains_final": { "node1.k": 2.0 },
            "lyapunov": { "kind": "V", "k_star": 1.0, "sigma": 0.5, "initial": 3.0,
                          "final": 2.0, "max_increase": -0.1 },
        });
        let mut s = running();
        s.status = Status::Failed;
        s.end = Some(End {
            records: 11,
            records_on_disk: 11,
            wall_s: 0.5,
            steps_per_s: None,
            metrics: Some(MetricsSummary::from_value(metrics.clone()).unwrap()),
            processes: Some(Processes {
                processes: 3,
                pids: vec![1, 2, 3],
                setup_s: None,
                setup_phases: None,
                rounds_per_stage: None,
                planes: None,
            }),
            removed_dead_runs: Vec::new(),
            error: Some("node3 died".into()),
            failed_participant: Some("node3".into()),
            failed_at: Some(At::Prime.into()),
            interrupted_at: None,
            nodes: json!([]),
            edges: json!([]),
            steps_completed: 0,
            t_completed: 0.0,
            hosts: None,
            adaptive: None,
            element_events: Vec::new(),
        });
        let v: Value = serde_json::from_str(&s.text().unwrap()).unwrap();
        let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        keys.sort_unstable();
        let mut want = vec![
            "topology",
            "mode",
            "status",
            "pid",
            "started",
            "h",
            "steps",
            "t_end",
            "record_every",
            "seed",
            "lambda2",
            "participants",
            "records",
            "records_on_disk",
            "wall_s",
            "sync_error_final",
            "sync_error_at",
            "settles_below_1e-3",
            "settles_below_1e-6",
            "x1_spread_final",
            "gains_final",
            "lyapunov",
            "processes",
            "pids",
            "error",
            "failed_participant",
            "failed_at",
            "nodes",
            "edges",
            "steps_completed",
            "t_completed",
        ];
        want.sort_unstable();
        assert_eq!(keys, want);
        assert_eq!(v["status"], "failed");
        assert_eq!(
            v["failed_at"],
            json!({ "phase": "prime", "step": 0, "t": 0.0 })
        );
        assert_eq!(v["lyapunov"], metrics["lyapunov"]);
        // `t` of the prime phase stays a float, as `json!` wrote it.
        assert!(s.text().unwrap().contains("\"t\": 0.0"));
    }

    #[test]
    fn metrics_round_trip_exactly_and_unknown_keys_are_kept() {
        let m = json!({
            "sync_error_final": null, "sync_error_at": {}, "settles_below_1e-3": 25.0,
            "settles_below_1e-6": null, "x1_spread_final": null, "gains_final": {},
            "lyapunov": null,
        });
        let typed = MetricsSummary::from_value(m.clone()).unwrap();
        assert_eq!(serde_json::to_value(&typed).unwrap(), m);
        let mut extra = m;
        extra["new_metric"] = json!(1);
        let typed = MetricsSummary::from_value(extra.clone()).unwrap();
        assert_eq!(typed.other["new_metric"], json!(1));
        assert_eq!(serde_json::to_value(&typed).unwrap(), extra);
        assert!(MetricsSummary::from_value(json!({ "sync_error_final": "x" })).is_err());
    }

    #[test]
    fn places_read_as_before() {
        let round = At::Round {
            step: 3,
            stage: 2,
            round: 1,
            t: 0.035,
        };
        let v = |p: Place| serde_json::to_value(p).unwrap();
        assert_eq!(
            v(round.into()),
            json!({ "step": 3, "stage": 2, "round": 1, "t": 0.035 })
        );
        assert_eq!(v(At::Setup.into()), json!({ "phase": "setup" }));
        assert_eq!(v(Place::step(5, 0.05)), json!({ "step": 5, "t": 0.05 }));
    }
}
