//! What a run records: one row per recorded step, `t` then, per participant in order, its
//! state, outputs and signals at stage 1 of that step. Shared by both run modes so their
//! results have the same columns in the same order.

use serde::{Deserialize, Serialize};

/// Names of one participant's recorded quantities.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shape {
    pub name: String,
    pub states: Vec<String>,
    pub outputs: Vec<String>,
    pub signals: Vec<String>,
}

impl Shape {
    pub fn record_len(&self) -> usize {
        self.states.len() + self.outputs.len() + self.signals.len()
    }
}

/// Column layout of a record row.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Layout {
    pub shapes: Vec<Shape>,
    /// Start of each participant's block inside a row (after `t`).
    pub offsets: Vec<usize>,
    pub width: usize,
    /// Participant name → index in `shapes` (the first of that name), so that looking every
    /// participant up is O(N), not O(N²), on a large network.
    by_name: std::collections::HashMap<String, usize>,
}

impl Layout {
    pub fn new(shapes: Vec<Shape>) -> Self {
        let mut offsets = Vec::with_capacity(shapes.len());
        let mut width = 0;
        for s in &shapes {
            offsets.push(width);
            width += s.record_len();
        }
        let mut by_name = std::collections::HashMap::with_capacity(shapes.len());
        for (k, s) in shapes.iter().enumerate() {
            by_name.entry(s.name.clone()).or_insert(k);
        }
        Self {
            shapes,
            offsets,
            width,
            by_name,
        }
    }

    /// `t`, then `<participant>.<quantity>` for every quantity, e.g. `node1.x1`, `edge2.kappa`.
    pub fn columns(&self) -> Vec<String> {
        let mut cols = vec!["t".to_string()];
        for s in &self.shapes {
            for q in s.states.iter().chain(&s.outputs).chain(&s.signals) {
                cols.push(format!("{}.{}", s.name, q));
            }
        }
        cols
    }

    /// Index of a column (without `t`) by name, for metrics.
    pub fn column(&self, participant: &str, quantity: &str) -> Option<usize> {
        let p = *self.by_name.get(participant)?;
        let s = &self.shapes[p];
        let q = s
            .states
            .iter()
            .chain(&s.outputs)
            .chain(&s.signals)
            .position(|n| n == quantity)?;
        Some(self.offsets[p] + q)
    }
}

/// Whether step `k` of a run with `steps` steps is recorded.
pub fn is_recorded(k: u64, record_every: u64, steps: u64) -> bool {
    k.is_multiple_of(record_every) || k == steps
}

/// Time of step `k`: `k h` (never accumulated, so both modes agree exactly).
pub fn step_time(k: u64, h: f64) -> f64 {
    k as f64 * h
}

/// Receives the recorded rows of a run as they are produced.
pub trait RecordSink {
    /// Called once before the first row, when the layout is known.
    fn begin(&mut self, layout: &Layout) -> Result<(), String>;
    /// One row: `values` has `Layout::width` entries (without `t`).
    fn record(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), String>;
}
