//! `participant.element` of a `[[block]]`: [`cosync_core::blocks::BlockElement`] in protocol
//! 1's JSON, `{"element": "block", "block": {"kind": "gain", "k": 2}, "pick": [0], "stages": 4}`.

use super::InvalidConfig;
use cosync_core::blocks as b;
use serde::{Deserialize, Serialize};

/// [`b::BlockElement`] without its run-time history (rebuilt empty by the agent).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlockElement {
    pub block: Block,
    pub pick: Vec<usize>,
    pub stages: u32,
}

/// [`b::Block`], tagged by `"kind"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Block {
    Gain {
        k: f64,
    },
    Sum {
        weights: Vec<f64>,
    },
    Saturation {
        lo: f64,
        hi: f64,
    },
    Lag {
        tau: f64,
        k: f64,
    },
    Delay {
        steps: u64,
        initial: f64,
    },
    Step {
        at: f64,
        before: f64,
        after: f64,
    },
    Sine {
        amplitude: f64,
        omega: f64,
        phase: f64,
        offset: f64,
    },
    Table {
        t: Vec<f64>,
        y: Vec<f64>,
    },
    /// An FMU block's names: it runs as a custom participant of `fmu-agent`, so this form
    /// only completes the mapping (the places of its keys are not carried).
    Fmu {
        path: String,
        inputs: Vec<String>,
        outputs: Vec<String>,
        parameters: Vec<(String, f64)>,
    },
}

impl From<&b::BlockElement> for BlockElement {
    fn from(e: &b::BlockElement) -> Self {
        let block = match &e.block {
            b::Block::Gain { k } => Block::Gain { k: *k },
            b::Block::Sum { weights } => Block::Sum {
                weights: weights.clone(),
            },
            b::Block::Saturation { lo, hi } => Block::Saturation { lo: *lo, hi: *hi },
            b::Block::Lag { tau, k } => Block::Lag { tau: *tau, k: *k },
            b::Block::Delay { steps, initial } => Block::Delay {
                steps: *steps,
                initial: *initial,
            },
            b::Block::Step { at, before, after } => Block::Step {
                at: *at,
                before: *before,
                after: *after,
            },
            b::Block::Sine {
                amplitude,
                omega,
                phase,
                offset,
            } => Block::Sine {
                amplitude: *amplitude,
                omega: *omega,
                phase: *phase,
                offset: *offset,
            },
            b::Block::Table { t, y } => Block::Table {
                t: t.clone(),
                y: y.clone(),
            },
            b::Block::Fmu(d) => Block::Fmu {
                path: d.path.clone(),
                inputs: d.inputs.clone(),
                outputs: d.outputs.clone(),
                parameters: d.parameters.clone(),
            },
        };
        Self {
            block,
            pick: e.pick.clone(),
            stages: e.stages,
        }
    }
}

/// Checks the lengths the block's arithmetic indexes by.
impl TryFrom<BlockElement> for b::BlockElement {
    type Error = InvalidConfig;
    fn try_from(e: BlockElement) -> Result<Self, InvalidConfig> {
        let block = match e.block {
            Block::Gain { k } => b::Block::Gain { k },
            Block::Sum { weights } => {
                if weights.is_empty() {
                    return Err(InvalidConfig::Length {
                        field: "block.weights",
                        expected: 1,
                        found: 0,
                    });
                }
                b::Block::Sum { weights }
            }
            Block::Saturation { lo, hi } => b::Block::Saturation { lo, hi },
            Block::Lag { tau, k } => b::Block::Lag { tau, k },
            Block::Delay { steps, initial } => {
                if steps == 0 || e.stages == 0 {
                    return Err(InvalidConfig::Length {
                        field: "block.steps",
                        expected: 1,
                        found: 0,
                    });
                }
                b::Block::Delay { steps, initial }
            }
            Block::Step { at, before, after } => b::Block::Step { at, before, after },
            Block::Sine {
                amplitude,
                omega,
                phase,
                offset,
            } => b::Block::Sine {
                amplitude,
                omega,
                phase,
                offset,
            },
            Block::Table { t, y } => {
                if t.is_empty() {
                    return Err(InvalidConfig::Length {
                        field: "block.t",
                        expected: 1,
                        found: 0,
                    });
                }
                if y.len() != t.len() {
                    return Err(InvalidConfig::Length {
                        field: "block.y",
                        expected: t.len(),
                        found: y.len(),
                    });
                }
                b::Block::Table { t, y }
            }
            Block::Fmu {
                path,
                inputs,
                outputs,
                parameters,
            } => {
                let at = |n: usize| vec![cosync_core::topology::Location::default(); n];
                b::Block::Fmu(Box::new(cosync_core::topology::FmuBlockDecl {
                    inputs_at: at(inputs.len()),
                    outputs_at: at(outputs.len()),
                    path,
                    inputs,
                    outputs,
                    parameters,
                    path_at: Default::default(),
                    parameters_at: Default::default(),
                    feedthrough: Vec::new(),
                    co_simulation: false,
                }))
            }
        };
        let inputs = block.input_names().len();
        if e.pick.len() != inputs {
            return Err(InvalidConfig::Length {
                field: "pick",
                expected: inputs,
                found: e.pick.len(),
            });
        }
        Ok(b::BlockElement::new(block, e.pick, e.stages))
    }
}
