//! A block as a participant: [`Block`]'s arithmetic behind the [`Element`] trait, with the
//! wiring that finds each named input in the participant's flat input slice.

use super::Block;
use crate::element::Element;

/// A block participant. Each named input is one input port (the outputs of the connected
/// source, concatenated with the other ports' as every element receives them); `pick[k]` is
/// where input `k`'s value sits in that flat slice.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockElement {
    pub block: Block,
    /// Per named input (the block's input order): its index in the flat input slice.
    pub pick: Vec<usize>,
    /// The run's stages per step (a delay's history holds `steps × stages` values).
    pub stages: u32,
    /// A delay's history: the input of each of the last `steps × stages` stages.
    history: Vec<f64>,
    /// Derivative evaluations so far: stage `n` reads and writes `history[n mod len]`.
    calls: usize,
}

impl BlockElement {
    pub fn new(block: Block, pick: Vec<usize>, stages: u32) -> Self {
        let history = match &block {
            Block::Delay { steps, initial } => {
                let len = usize::try_from(*steps).unwrap_or(usize::MAX) * stages as usize;
                vec![*initial; len.max(1)]
            }
            _ => Vec::new(),
        };
        Self {
            block,
            pick,
            stages,
            history,
            calls: 0,
        }
    }

    #[inline]
    fn input(&self, inputs: &[f64], k: usize) -> f64 {
        inputs[self.pick[k]]
    }

    /// The output at stage state `x`, from the feedthrough inputs.
    fn output(&self, t: f64, x: &[f64], inputs: &[f64]) -> f64 {
        match &self.block {
            Block::Gain { k } => k * self.input(inputs, 0),
            Block::Sum { weights } => {
                let mut y = 0.0;
                for (k, w) in weights.iter().enumerate() {
                    y += w * self.input(inputs, k);
                }
                y
            }
            Block::Saturation { lo, hi } => self.input(inputs, 0).max(*lo).min(*hi),
            Block::Lag { .. } => x[0],
            Block::Delay { .. } => self.history[self.calls % self.history.len()],
            source => source.source(t),
        }
    }
}

impl Element for BlockElement {
    fn state_names(&self) -> Vec<String> {
        self.block.state_names()
    }
    fn output_names(&self) -> Vec<String> {
        self.block.output_names()
    }
    fn signal_names(&self) -> Vec<String> {
        Vec::new()
    }
    fn feedthrough(&self) -> Vec<bool> {
        vec![self.block.feedthrough(); self.pick.len()]
    }
    fn outputs(&mut self, t: f64, x: &[f64], inputs: &[f64], out: &mut [f64]) {
        out[0] = self.output(t, x, inputs);
    }
    fn derivative(
        &mut self,
        _t: f64,
        x: &[f64],
        inputs: &[f64],
        dx: &mut [f64],
        _signals: &mut [f64],
    ) {
        match &self.block {
            Block::Lag { tau, k } => dx[0] = (k * self.input(inputs, 0) - x[0]) / tau,
            Block::Delay { .. } => {
                let slot = self.calls % self.history.len();
                self.history[slot] = self.input(inputs, 0);
            }
            _ => {}
        }
        self.calls += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn out(e: &mut BlockElement, t: f64, x: &[f64], inputs: &[f64]) -> f64 {
        let mut y = [0.0];
        e.outputs(t, x, inputs, &mut y);
        y[0]
    }

    #[test]
    fn inputs_are_picked_from_the_flat_slice() {
        let mut sum = BlockElement::new(
            Block::Sum {
                weights: vec![1.0, -2.0],
            },
            vec![2, 0],
            4,
        );
        assert_eq!(out(&mut sum, 0.0, &[], &[10.0, 99.0, 1.0]), 1.0 - 20.0);
        let mut sat = BlockElement::new(Block::Saturation { lo: -1.0, hi: 0.5 }, vec![1], 4);
        assert_eq!(out(&mut sat, 0.0, &[], &[0.0, 3.0]), 0.5);
        assert_eq!(out(&mut sat, 0.0, &[], &[0.0, -3.0]), -1.0);
        assert_eq!(out(&mut sat, 0.0, &[], &[0.0, 0.25]), 0.25);
    }

    #[test]
    fn a_lag_relaxes_towards_k_times_its_input() {
        let mut lag = BlockElement::new(Block::Lag { tau: 2.0, k: 3.0 }, vec![0], 4);
        let mut dx = [0.0];
        lag.derivative(0.0, &[1.0], &[1.0], &mut dx, &mut []);
        assert_eq!(dx[0], (3.0 - 1.0) / 2.0);
        assert_eq!(out(&mut lag, 0.0, &[1.5], &[7.0]), 1.5);
    }

    /// Stage n of a delay by d steps of S stages returns the input of stage n − d·S.
    #[test]
    fn a_delay_returns_the_input_of_the_same_stage_steps_earlier() {
        let (steps, stages) = (2_u64, 3_u32);
        let mut delay = BlockElement::new(
            Block::Delay {
                steps,
                initial: -7.0,
            },
            vec![0],
            stages,
        );
        let lag = (steps * u64::from(stages)) as usize;
        let mut seen = Vec::new();
        for n in 0..20 {
            seen.push(out(&mut delay, 0.0, &[], &[n as f64]));
            delay.derivative(0.0, &[], &[n as f64], &mut [], &mut []);
        }
        for (n, y) in seen.iter().enumerate() {
            let expected = if n < lag { -7.0 } else { (n - lag) as f64 };
            assert_eq!(*y, expected, "stage {n}");
        }
    }
}
