//! Built-in blocks: small signal-processing participants that a topology wires with
//! `[[connection]]`s to each other and to the paper network's signals (docs/blocks.md). Each
//! kind is a pure function of its inputs and state, written once here and run by the same
//! [`BlockElement`] in both run modes.

mod element;

pub use element::BlockElement;

/// What a block computes. Every built-in kind has one output, `y`; an FMU block has the
/// outputs it names.
#[derive(Clone, Debug, PartialEq)]
pub enum Block {
    /// `y = k·u`.
    Gain { k: f64 },
    /// `y = Σ_i w_i·u_i` over the inputs `u1 … un` (n = `weights.len()`), summed in input order.
    Sum { weights: Vec<f64> },
    /// `y = min(max(u, lo), hi)`.
    Saturation { lo: f64, hi: f64 },
    /// First-order lag, state `x`: `ẋ = (k·u − x)/tau`, `y = x`.
    Lag { tau: f64, k: f64 },
    /// Transport delay of `steps` whole steps: `y(t) = u(t − steps·h)` at every stage time,
    /// `initial` before `t = steps·h` (the value of `u` before the run).
    Delay { steps: u64, initial: f64 },
    /// `y = before` for `t < at`, `after` from `at` on.
    Step { at: f64, before: f64, after: f64 },
    /// `y = offset + amplitude·sin(omega·t + phase)`.
    Sine {
        amplitude: f64,
        omega: f64,
        phase: f64,
        offset: f64,
    },
    /// Linear interpolation in a table of strictly increasing times `t` and values `y`,
    /// constant beyond its ends.
    Table { t: Vec<f64>, y: Vec<f64> },
    /// An FMU with named connectors (docs/fmi.md, "FMUs as blocks"): run by `fmu-agent` as
    /// a custom participant, never by [`BlockElement`]; its states and feedthrough are the
    /// FMU's, known once it is read.
    Fmu(Box<crate::topology::FmuBlockDecl>),
}

impl Block {
    /// The kind's name in a topology (`kind = "gain"`).
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Gain { .. } => "gain",
            Self::Sum { .. } => "sum",
            Self::Saturation { .. } => "saturation",
            Self::Lag { .. } => "lag",
            Self::Delay { .. } => "delay",
            Self::Step { .. } => "step",
            Self::Sine { .. } => "sine",
            Self::Table { .. } => "table",
            Self::Fmu(_) => "fmu",
        }
    }

    /// Every kind's name, for messages.
    pub const KINDS: [&'static str; 9] = [
        "gain",
        "sum",
        "saturation",
        "lag",
        "delay",
        "step",
        "sine",
        "table",
        "fmu",
    ];

    /// The names of the block's inputs, in the order of its input ports.
    pub fn input_names(&self) -> Vec<String> {
        match self {
            Self::Gain { .. } | Self::Saturation { .. } | Self::Lag { .. } | Self::Delay { .. } => {
                vec!["u".to_string()]
            }
            Self::Sum { weights } => (1..=weights.len()).map(|k| format!("u{k}")).collect(),
            Self::Step { .. } | Self::Sine { .. } | Self::Table { .. } => Vec::new(),
            Self::Fmu(d) => d.inputs.clone(),
        }
    }

    /// The names of the block's outputs.
    pub fn output_names(&self) -> Vec<String> {
        match self {
            Self::Fmu(d) => d.outputs.clone(),
            _ => vec!["y".to_string()],
        }
    }

    /// The names of its continuous states (none known for an FMU before it is read).
    pub fn state_names(&self) -> Vec<String> {
        match self {
            Self::Lag { .. } => vec!["x".to_string()],
            _ => Vec::new(),
        }
    }

    /// Whether `y` depends on the inputs in the same stage (the schedule orders those blocks
    /// after their sources within a stage; a lag and a delay break a loop).
    pub fn feedthrough(&self) -> bool {
        matches!(
            self,
            Self::Gain { .. } | Self::Sum { .. } | Self::Saturation { .. }
        )
    }

    /// Whether the block keeps a history outside its state vector (the delay): such a block
    /// needs a fixed-step run without events and cannot be checkpointed.
    pub fn has_history(&self) -> bool {
        matches!(self, Self::Delay { .. })
    }

    /// A source's value at `t` (no inputs, no state).
    fn source(&self, t: f64) -> f64 {
        match self {
            Self::Step { at, before, after } => {
                if t < *at {
                    *before
                } else {
                    *after
                }
            }
            Self::Sine {
                amplitude,
                omega,
                phase,
                offset,
            } => offset + amplitude * (omega * t + phase).sin(),
            Self::Table { t: ts, y } => interpolate(ts, y, t),
            _ => f64::NAN,
        }
    }
}

/// Linear interpolation of `(ts, ys)` at `t` (`ts` strictly increasing, at least one point),
/// constant beyond the ends.
fn interpolate(ts: &[f64], ys: &[f64], t: f64) -> f64 {
    let n = ts.len();
    if t <= ts[0] {
        return ys[0];
    }
    if t >= ts[n - 1] {
        return ys[n - 1];
    }
    // The first point after t: ts[k - 1] <= t < ts[k].
    let k = ts.partition_point(|&s| s <= t);
    let (t0, t1, y0, y1) = (ts[k - 1], ts[k], ys[k - 1], ys[k]);
    y0 + (y1 - y0) * ((t - t0) / (t1 - t0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_interpolates_linearly_and_holds_its_ends() {
        let (t, y) = (vec![0.0, 1.0, 3.0], vec![0.0, 2.0, -2.0]);
        let b = Block::Table { t, y };
        assert_eq!(b.source(-1.0), 0.0);
        assert_eq!(b.source(0.5), 1.0);
        assert_eq!(b.source(1.0), 2.0);
        assert_eq!(b.source(2.0), 0.0);
        assert_eq!(b.source(3.0), -2.0);
        assert_eq!(b.source(9.0), -2.0);
    }

    #[test]
    fn a_step_switches_at_its_time() {
        let b = Block::Step {
            at: 1.0,
            before: -1.0,
            after: 4.0,
        };
        assert_eq!((b.source(0.999), b.source(1.0)), (-1.0, 4.0));
    }

    #[test]
    fn only_gain_sum_and_saturation_feed_through() {
        let kinds = [
            (Block::Gain { k: 1.0 }, true),
            (Block::Sum { weights: vec![1.0] }, true),
            (Block::Saturation { lo: 0.0, hi: 1.0 }, true),
            (Block::Lag { tau: 1.0, k: 1.0 }, false),
            (
                Block::Delay {
                    steps: 1,
                    initial: 0.0,
                },
                false,
            ),
        ];
        for (b, ft) in kinds {
            assert_eq!(b.feedthrough(), ft, "{}", b.kind());
        }
    }
}
