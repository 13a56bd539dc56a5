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

/// `t` as a person writes it: the exact decimal product of `half_steps / 2` (a step index,
/// or a stage's `k + ½`) and h as written (its shortest decimal), e.g. `50.3` for step 5030
/// of h = 0.01, where `5030.0 * 0.01` is the f64 `50.300000000000004`. The text reads back to
/// the f64 nearest that product, which is the f64 [`step_time`] computes or one of its two
/// neighbours; the integrator keeps using [`step_time`]. When that decimal is not shorter
/// than the f64's own shortest round-trip form, or not within one ulp of it (an h with no
/// short decimal form, an integer overflow), the f64's round-trip form is written instead.
pub fn time_text(half_steps: u64, h: f64) -> String {
    let t = half_steps as f64 * 0.5 * h;
    let round_trip = format!("{t}");
    match exact_time(half_steps, h) {
        Some(d)
            if d.len() < round_trip.len()
                && d.parse::<f64>()
                    .is_ok_and(|v| v == t || v == t.next_up() || v == t.next_down()) =>
        {
            d
        }
        _ => round_trip,
    }
}

/// The f64 that [`time_text`] reads back to: a time on the step grid as a file that stores
/// f64s (summary.json) keeps it, so that it prints as trajectory.csv's `t` does (`55.8`, not
/// the product `5580.0 * 0.01 = 55.800000000000004`).
pub fn grid_time(half_steps: u64, h: f64) -> f64 {
    let t = half_steps as f64 * 0.5 * h;
    time_text(half_steps, h).parse().unwrap_or(t)
}

/// `t` as [`grid_time`] when it is exactly the f64 product of a step grid point — `k·h`, or
/// a stage's `(k + ½)·h`, as the clock computes them — else `t` itself.
pub fn clean_time(t: f64, h: f64) -> f64 {
    if !(t.is_finite() && t >= 0.0 && h.is_finite() && h > 0.0) {
        return t;
    }
    let half = (2.0 * t / h).round();
    if !(0.0..MAX_EXACT_HALF_STEPS).contains(&half) {
        return t;
    }
    let half_steps = half as u64;
    if half_steps as f64 * 0.5 * h == t {
        grid_time(half_steps, h)
    } else {
        t
    }
}

/// Half-steps below 2⁵³ are exact in f64.
const MAX_EXACT_HALF_STEPS: f64 = 9_007_199_254_740_992.0;

/// The decimal `half_steps · 5 · m · 10^(e−1)` for h = m · 10^e.
fn exact_time(half_steps: u64, h: f64) -> Option<String> {
    if !(h.is_finite() && h > 0.0) {
        return None;
    }
    // Display of an f64 is its shortest round-trip decimal, without an exponent.
    let text = format!("{h}");
    let (int, frac) = text.split_once('.').unwrap_or((&text, ""));
    let m: u128 = format!("{int}{frac}").parse().ok()?;
    let scale = frac.len() + 1;
    let p = m.checked_mul(u128::from(half_steps))?.checked_mul(5)?;
    let digits = p.to_string();
    if p == 0 {
        return Some("0".into());
    }
    let digits = format!(
        "{}{digits}",
        "0".repeat((scale + 1).saturating_sub(digits.len()))
    );
    let (whole, fraction) = digits.split_at(digits.len() - scale);
    let fraction = fraction.trim_end_matches('0');
    Some(if fraction.is_empty() {
        whole.to_string()
    } else {
        format!("{whole}.{fraction}")
    })
}

/// A time `t` in a message, when only the f64 is at hand: the shortest decimal that reads
/// back to `t` or to one of its neighbours (what [`time_text`] gives for `k·h`), so that
/// `50.300000000000004` reads `50.3`.
pub fn human_time(t: f64) -> String {
    if !t.is_finite() {
        return format!("{t}");
    }
    for digits in 1..17 {
        let s = format!("{t:.digits$e}");
        if let Ok(v) = s.parse::<f64>()
            && (v == t || v == t.next_up() || v == t.next_down())
        {
            let p = plain(&s);
            let exact = format!("{t}");
            return if p.len() < exact.len() { p } else { exact };
        }
    }
    format!("{t}")
}

/// `5.03e1` → `50.3` (a decimal in e-notation, written out).
fn plain(e_notation: &str) -> String {
    let (mantissa, exp) = e_notation.split_once('e').unwrap_or((e_notation, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let negative = mantissa.starts_with('-');
    let mantissa = mantissa.trim_start_matches('-');
    let (int, frac) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    let digits = format!("{int}{frac}");
    let point = int.len() as i32 + exp;
    let body = if point <= 0 {
        format!("0.{}{digits}", "0".repeat((-point) as usize))
    } else if point as usize >= digits.len() {
        format!("{digits}{}", "0".repeat(point as usize - digits.len()))
    } else {
        format!(
            "{}.{}",
            &digits[..point as usize],
            &digits[point as usize..]
        )
    };
    let body = if body.contains('.') {
        body.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        body
    };
    if negative { format!("-{body}") } else { body }
}

/// Why a [`RecordSink`] could not take a row. The sink's own error (its message is shown
/// as is): core does not know how a sink stores rows, so the error is boxed, as
/// `std::io::Error::other` does; [`SinkError::get_ref`] gives it back for a caller that
/// knows the sink and wants to match it. Shared (`Arc`) so that the run's error stays
/// `Clone`; two are equal when they say the same.
#[derive(Clone, Debug, thiserror::Error)]
#[error(transparent)]
pub struct SinkError(std::sync::Arc<dyn std::error::Error + Send + Sync + 'static>);

impl SinkError {
    /// Wraps a sink's error.
    pub fn new(error: impl Into<Box<dyn std::error::Error + Send + Sync + 'static>>) -> Self {
        Self(std::sync::Arc::from(error.into()))
    }

    /// The sink's error (`downcast_ref` it to the sink's own error type).
    pub fn get_ref(&self) -> &(dyn std::error::Error + Send + Sync + 'static) {
        &*self.0
    }
}

impl PartialEq for SinkError {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0) || self.to_string() == other.to_string()
    }
}

/// A sink that describes its failure in words only (a message is all it has).
impl From<String> for SinkError {
    fn from(message: String) -> Self {
        Self::new(message)
    }
}

impl From<&str> for SinkError {
    fn from(message: &str) -> Self {
        Self::new(message)
    }
}

/// Receives the recorded rows of a run as they are produced.
pub trait RecordSink {
    /// Called once before the first row, when the layout is known.
    fn begin(&mut self, layout: &Layout) -> Result<(), SinkError>;
    /// One row: `values` has `Layout::width` entries (without `t`).
    fn record(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), SinkError>;
    /// Each attempted step of an adaptive run, accepted or rejected, as the controller decided
    /// it: its start `t`, its step `h` and its weighted RMS error norm (steps.csv).
    fn attempt(&mut self, _attempt: &crate::step_control::Attempted) {}
    /// After the last row of an adaptive run: its step counters (summary.json).
    fn step_stats(&mut self, _stats: &crate::step_control::StepStats) {}
    /// Participant `participant` (its index) went through event mode at `t` (summary.json's
    /// `element_events`); a row at an event time holds the state after the event.
    fn element_event(&mut self, _t: f64, _participant: usize) {}
    /// Before the row of grid step `step` of a run stepped attempt by attempt: what its
    /// controller carries past that row (a checkpoint taken from the row holds it).
    fn carried(&mut self, _step: u64, _carried: &crate::step_control::Carried) {}
    /// Whether a checkpoint is taken from the row of grid step `step`: then the elements
    /// with a discrete state hand it over ([`Self::discrete_state`]) before that row.
    fn wants_discrete_state(&self, _step: u64) -> bool {
        false
    }
    /// Participant `participant`'s discrete state ([`crate::element::Element::discrete_state`])
    /// at the row of `step`, after that step's event mode: the checkpoint's file.
    fn discrete_state(
        &mut self,
        _step: u64,
        _participant: usize,
        _bytes: &[u8],
    ) -> Result<(), SinkError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_read_as_written() {
        assert_eq!(step_time(5030, 0.01), 50.300000000000004);
        assert_eq!(time_text(2 * 5030, 0.01), "50.3");
        // What summary.json keeps: the f64 of the text, printed shortest.
        assert_eq!(5580.0 * 0.01, 55.800000000000004);
        assert_eq!(format!("{}", clean_time(5580.0 * 0.01, 0.01)), "55.8");
        assert_eq!(
            format!("{}", clean_time(2849.0 * 0.5 * 0.01, 0.01)),
            "14.245"
        );
        assert_eq!(grid_time(2 * 9860, 0.01), 98.6);
        // Off the grid (or not a product the clock computes): unchanged.
        assert_eq!(clean_time(0.123456789, 0.01), 0.123456789);
        assert!(clean_time(f64::NAN, 0.01).is_nan());
        assert_eq!(time_text(0, 0.01), "0");
        assert_eq!(time_text(2 * 10000, 0.01), "100");
        assert_eq!(time_text(2 * 3, 0.1), "0.3");
        assert_eq!(time_text(7, 0.01), "0.035");
        assert_eq!(time_text(2 * 7, 1e-5), "0.00007");
        assert_eq!(time_text(2 * 3, 2.5), "7.5");
        assert_eq!(time_text(2 * 4, 1e20), "400000000000000000000");
        // Every step of a long run: the text is the decimal k·h and reads back to within one
        // ulp of the integrator's t.
        for h in [0.01, 0.005, 0.1, 0.003, 1e-3, 0.2] {
            for k in (0..200_000u64).step_by(37) {
                let t = step_time(k, h);
                let text = time_text(2 * k, h);
                let v: f64 = text.parse().unwrap();
                assert!(
                    v == t || v == t.next_up() || v == t.next_down(),
                    "k = {k}, h = {h}: {text} vs {t:?}"
                );
                assert!(text.len() <= 12, "k = {k}, h = {h}: {text}");
            }
        }
        // h with no short decimal: the f64, round trip.
        let h = 1.0 / 3.0;
        let text = time_text(2 * 3, h);
        assert_eq!(text.parse::<f64>().unwrap(), step_time(3, h));
        assert_eq!(human_time(50.300000000000004), "50.3");
        assert_eq!(human_time(0.0), "0");
        assert_eq!(human_time(1e-7), "0.0000001");
        assert_eq!(human_time(-2.5), "-2.5");
        assert_eq!(human_time(1234.5), "1234.5");
    }
}
