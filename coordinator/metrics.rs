//! Numbers computed from the recorded rows while they are written: the output sync error
//! `max_i |y_i - ȳ|` over time and what the summary reports about it.

use cosync::record::Layout;
use serde_json::{Value, json};

/// Accumulates per-record metrics.
pub struct Metrics {
    /// Column (in a row without `t`) of each node's output y.
    y_cols: Vec<usize>,
    /// Recorded (t, sync error).
    pub sync: Vec<(f64, f64)>,
    last_values: Vec<f64>,
    last_t: f64,
}

impl Metrics {
    pub fn new(layout: &Layout, nodes: usize) -> Self {
        let y_cols = (1..=nodes)
            .filter_map(|i| layout.column(&format!("node{i}"), "y"))
            .collect();
        Self {
            y_cols,
            sync: Vec::new(),
            last_values: Vec::new(),
            last_t: 0.0,
        }
    }

    /// `max_i |y_i - ȳ|` of one row.
    pub fn sync_error(&self, values: &[f64]) -> f64 {
        if self.y_cols.is_empty() {
            return 0.0;
        }
        let mut mean = 0.0;
        for &c in &self.y_cols {
            mean += values[c];
        }
        mean /= self.y_cols.len() as f64;
        self.y_cols
            .iter()
            .map(|&c| (values[c] - mean).abs())
            .fold(0.0, f64::max)
    }

    pub fn observe(&mut self, _step: u64, t: f64, values: &[f64]) {
        let e = self.sync_error(values);
        self.sync.push((t, e));
        self.last_values.clear();
        self.last_values.extend_from_slice(values);
        self.last_t = t;
    }

    /// The first recorded time after which the sync error stays below `tol`.
    pub fn settles_below(&self, tol: f64) -> Option<f64> {
        let mut since = None;
        for &(t, e) in &self.sync {
            if e < tol {
                since.get_or_insert(t);
            } else {
                since = None;
            }
        }
        since
    }

    /// The sync error at the last record at or before `t`.
    pub fn at(&self, t: f64) -> Option<f64> {
        self.sync
            .iter()
            .take_while(|(tt, _)| *tt <= t + 1e-9)
            .last()
            .filter(|(tt, _)| (*tt - t).abs() < 0.5 * (t.abs() * 1e-9 + 1e-6) || *tt <= t)
            .map(|(_, e)| *e)
    }

    /// The summary's metric fields.
    pub fn summary(&self, t_end: f64) -> Value {
        let checkpoints: serde_json::Map<String, Value> = [10.0, 25.0, 50.0, 100.0]
            .iter()
            .filter(|&&t| t <= t_end + 1e-9)
            .filter_map(|&t| self.at(t).map(|e| (format!("{t}"), json!(e))))
            .collect();
        json!({
            "sync_error_final": self.sync.last().map(|(_, e)| *e),
            "sync_error_at": checkpoints,
            "settles_below_1e-3": self.settles_below(1e-3),
            "settles_below_1e-6": self.settles_below(1e-6),
        })
    }
}
