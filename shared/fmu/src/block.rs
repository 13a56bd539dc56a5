//! [`FmuBlock`]: an FMU as a block with named connectors (docs/fmi.md, "FMUs as blocks").
//!
//! A block's element receives, as every element does, one flat `inputs` slice (its input
//! ports' sources' outputs concatenated); the wiring gives, for each of the block's named
//! inputs in its declared order, the index of its value in that slice, or none (unconnected:
//! the input keeps the FMU's start value). Outputs are published in the declared order.
//!
//! A Model Exchange FMU runs stage-exact: at every stage the time, the continuous states and
//! the connected inputs are set and the outputs (only the inputs the outputs depend on are
//! set before they are read) or the derivatives read. A Co-Simulation FMU is stepped once per
//! step with its inputs held, as the Co-Simulation plant is ([`crate::CsPlant`]): its states
//! are its outputs. Loading, instantiation and initialisation are the plant path's.

mod connectors;
mod error;

use std::cell::RefCell;
use std::path::Path;
use std::rc::Rc;

use cosync_core::element::Element;

pub use connectors::{BlockInspection, Connector};
pub use error::{BlockError, Causality};

use crate::cs::{CsClock, CsStage, slope};
use crate::description::Kind;
use crate::ffi::{Function, Instance, Status};
use crate::plant::{Inspection, Loaded, StageFault, call_failed, instantiate, nominals_of};
use crate::{Archive, FmuError};

/// What a block is made of: its connectors by FMU variable name and its input wiring.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BlockSpec {
    /// Input connectors (variables of causality `input`), in the block's declared order.
    pub inputs: Vec<String>,
    /// Output connectors (causality `output`), published in this order.
    pub outputs: Vec<String>,
    /// Start values of `parameter` variables, set before initialisation.
    pub parameters: Vec<(String, f64)>,
    /// For each input, the index of its value in the element's flat `inputs` slice; `None`:
    /// unconnected, the FMU's start value stays.
    pub input_index: Vec<Option<usize>>,
}

/// The connected inputs of one kind of call: value references and their slots in the flat
/// inputs slice, in the block's input order.
#[derive(Clone, Debug, Default)]
struct Wires {
    vr: Vec<u32>,
    slot: Vec<usize>,
}

/// A Co-Simulation block's step: the stage clock, the inputs held over the step, the slope
/// of each output.
struct CsStep {
    clock: CsClock,
    held: Vec<f64>,
    slope: Vec<f64>,
    y: Vec<f64>,
}

/// An FMU as a block (see the module documentation).
pub struct FmuBlock {
    instance: Instance,
    path: String,
    state_names: Vec<String>,
    initial: Vec<f64>,
    nominals: Option<Vec<f64>>,
    input_names: Vec<String>,
    output_names: Vec<String>,
    output_vr: Vec<u32>,
    /// Per declared input, whether an output of the block depends on it within a stage.
    input_feedthrough: Vec<bool>,
    /// Per declared input, its slot in the flat inputs slice ([`BlockSpec::input_index`]).
    input_index: Vec<Option<usize>>,
    /// Every connected input (set before a derivative) and the feedthrough ones (set before
    /// the outputs are read).
    all: Wires,
    through: Wires,
    /// Scratch for the input values of a call, so that a stage allocates nothing.
    values: Vec<f64>,
    /// Per input port, whether it is feedthrough, once [`Self::set_port_widths`] said how
    /// wide the ports are.
    ports: Option<Vec<bool>>,
    cs: Option<CsStep>,
    fault: Rc<RefCell<Option<StageFault>>>,
}

impl FmuBlock {
    /// Reads the FMU at `path` as a block ([`BlockInspection`]), without loading it.
    pub fn inspect(path: &Path) -> Result<BlockInspection, BlockError> {
        Ok(BlockInspection::read(path)?)
    }

    /// Loads the FMU at `path` as the block `spec` describes, instantiated with the file's
    /// stem as instance name and initialised at t = 0.
    pub fn open(path: &Path, spec: BlockSpec) -> Result<Self, BlockError> {
        let name = path
            .file_stem()
            .map_or_else(|| "block".into(), |s| s.to_string_lossy().into_owned());
        Self::open_at(path, spec, &name, 0.0)
    }

    /// [`Self::open`] as `instance_name`, initialised at `t0`. The archive is extracted to a
    /// temporary directory removed again once the FMU is initialised, as for plants.
    pub fn open_at(
        path: &Path,
        spec: BlockSpec,
        instance_name: &str,
        t0: f64,
    ) -> Result<Self, BlockError> {
        let archive = Archive::open(path)?;
        let found = BlockInspection::of_archive(&archive)?;
        let shown = found.path.clone();
        if let Some(what) = &found.events {
            return Err(BlockError::Events {
                path: shown,
                what: what.clone(),
            });
        }
        if spec.input_index.len() != spec.inputs.len() {
            return Err(BlockError::IndexCount {
                path: shown,
                inputs: spec.inputs.len(),
                indices: spec.input_index.len(),
            });
        }
        let vrs = |names: &[String], role| -> Result<Vec<u32>, BlockError> {
            let mut seen = std::collections::BTreeSet::new();
            names
                .iter()
                .map(|n| {
                    if !seen.insert(n.as_str()) {
                        return Err(BlockError::Duplicate {
                            path: shown.clone(),
                            role,
                            name: n.clone(),
                        });
                    }
                    Ok(found.connector(n, role)?.value_reference)
                })
                .collect()
        };
        let input_vr = vrs(&spec.inputs, Causality::Input)?;
        let output_vr = vrs(&spec.outputs, Causality::Output)?;
        let parameter_vrs = spec
            .parameters
            .iter()
            .map(|(n, x)| {
                Ok((
                    found.connector(n, Causality::Parameter)?.value_reference,
                    *x,
                ))
            })
            .collect::<Result<Vec<_>, BlockError>>()?;
        let input_feedthrough: Vec<bool> = spec
            .inputs
            .iter()
            .map(|i| spec.outputs.iter().any(|o| found.depends(o, i)))
            .collect();
        let (mut all, mut through) = (Wires::default(), Wires::default());
        for (k, slot) in spec.input_index.iter().enumerate() {
            if let Some(slot) = *slot {
                all.vr.push(input_vr[k]);
                all.slot.push(slot);
                if input_feedthrough[k] {
                    through.vr.push(input_vr[k]);
                    through.slot.push(slot);
                }
            }
        }
        let kind = found.kind;
        let plant_view = Inspection {
            description: found.description.clone(),
            binary: found.binary.clone(),
            kind,
            state_names: found.states.clone(),
            input_vr,
            disturbance_vr: None,
            output_vr: output_vr.clone(),
            parameter_vrs,
        };
        let Loaded {
            mut instance,
            dir,
            path: shown,
        } = instantiate(&archive, &plant_view, kind, instance_name)?;
        let call = |when: &str| call_failed(&shown, when);
        let discrete = instance
            .initialize(t0)
            .map_err(call("during initialization"))?;
        let (state_names, initial, nominals, cs) = match kind {
            Kind::ModelExchange => {
                if let Some(t) = discrete.next_event_time.filter(|t| t.is_finite()) {
                    return Err(BlockError::Events {
                        path: shown,
                        what: format!("it defines a time event at t = {t} after initialization"),
                    });
                }
                let mut initial = vec![0.0; found.states.len()];
                let mut nominal = vec![1.0; initial.len()];
                if !initial.is_empty() {
                    instance
                        .get_states(&mut initial)
                        .map_err(call("reading the initial states"))?;
                    instance
                        .get_nominals(&mut nominal)
                        .map_err(call("reading the nominals of the continuous states"))?;
                }
                let nominals =
                    nominals_of(nominal).map_err(|(state, value)| FmuError::Nominal {
                        path: shown.clone(),
                        state: state + 1,
                        name: found.states[state].clone(),
                        value,
                    })?;
                (found.states.clone(), initial, nominals, None)
            }
            Kind::CoSimulation => {
                let mut y = vec![0.0; output_vr.len()];
                if !y.is_empty() {
                    instance
                        .get_real(&output_vr, &mut y)
                        .map_err(call("reading the initial outputs"))?;
                }
                let names = spec.outputs.iter().map(|o| format!("cs_{o}")).collect();
                let cs = CsStep {
                    clock: CsClock::new(t0),
                    held: vec![0.0; all.vr.len()],
                    slope: vec![0.0; y.len()],
                    y: y.clone(),
                };
                (names, y, None, Some(cs))
            }
        };
        drop(dir);
        Ok(Self {
            instance,
            path: shown,
            state_names,
            initial,
            nominals,
            input_names: spec.inputs,
            output_names: spec.outputs,
            output_vr,
            input_feedthrough,
            input_index: spec.input_index,
            values: vec![0.0; all.vr.len()],
            all,
            through,
            ports: None,
            cs,
            fault: Rc::new(RefCell::new(None)),
        })
    }

    /// Whether an output of the block depends on input connector `name` within a stage
    /// (direct feedthrough, from ModelStructure's output dependencies); false for a name
    /// that is not one of the block's inputs, and for every input of a Co-Simulation block
    /// (its outputs are held states).
    pub fn feedthrough_of_input(&self, name: &str) -> bool {
        (self.input_names.iter().position(|n| n == name)).is_some_and(|k| self.input_feedthrough[k])
    }

    /// Tells the block how many input values each of its ports carries, in port order, so
    /// that [`Element::feedthrough`] answers per port (a port is feedthrough when an input
    /// that reads a value of it is). Until then every port counts as feedthrough when any
    /// input is: never wrong, at worst a stage round more than needed.
    pub fn set_port_widths(&mut self, widths: &[usize]) -> Result<(), BlockError> {
        let width: usize = widths.iter().sum();
        let mut ports = vec![false; widths.len()];
        let mut starts = Vec::with_capacity(widths.len());
        let mut at = 0;
        for w in widths {
            starts.push(at);
            at += w;
        }
        for (k, name) in self.input_names.iter().enumerate() {
            let Some(slot) = self.input_index[k] else {
                continue;
            };
            if slot >= width {
                return Err(BlockError::PortWidths {
                    path: self.path.clone(),
                    name: name.clone(),
                    index: slot,
                    width,
                });
            }
            let port = starts.partition_point(|&s| s <= slot) - 1;
            ports[port] |= self.input_feedthrough[k];
        }
        self.ports = Some(ports);
        Ok(())
    }

    /// The initial state: the FMU's continuous states after initialisation (Model
    /// Exchange), or its outputs (Co-Simulation).
    pub fn initial_state(&self) -> Vec<f64> {
        self.initial.clone()
    }

    /// Where the first failed FMU call of a stage is kept (the stage then gets NaN values,
    /// which stop the run naming the participant, step, stage and t).
    pub fn fault(&self) -> Rc<RefCell<Option<StageFault>>> {
        Rc::clone(&self.fault)
    }

    /// The archive's path.
    pub fn path(&self) -> &str {
        &self.path
    }

    fn record(&self, t: f64, (function, status): (Function, Status)) {
        let mut slot = self.fault.borrow_mut();
        if slot.is_none() {
            *slot = Some(StageFault {
                function,
                status,
                t,
            });
        }
    }
}

/// Time and states (time alone for a model without states), then the inputs `wires` reads
/// from `inputs` (a value outside the slice is NaN, which stops the run).
fn set_stage(
    instance: &mut Instance,
    values: &mut [f64],
    wires: &Wires,
    t: f64,
    x: &[f64],
    inputs: &[f64],
) -> Result<(), (Function, Status)> {
    if x.is_empty() {
        instance.set_time(t)?;
    } else {
        instance.set_time_and_states(t, x)?;
    }
    if wires.vr.is_empty() {
        return Ok(());
    }
    let values = &mut values[..wires.vr.len()];
    for (v, &s) in values.iter_mut().zip(&wires.slot) {
        *v = inputs.get(s).copied().unwrap_or(f64::NAN);
    }
    instance.set_real(&wires.vr, values)
}

impl Element for FmuBlock {
    fn state_names(&self) -> Vec<String> {
        self.state_names.clone()
    }

    fn output_names(&self) -> Vec<String> {
        self.output_names.clone()
    }

    fn signal_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// Per port once [`FmuBlock::set_port_widths`] was called; before, one entry per input
    /// value up to the highest one read, each true when any input is feedthrough (a port
    /// carries at least one value, so every port is covered).
    fn feedthrough(&self) -> Vec<bool> {
        if let Some(ports) = &self.ports {
            return ports.clone();
        }
        let any = self.input_feedthrough.iter().any(|&f| f);
        let width = self.all.slot.iter().max().map_or(0, |&s| s + 1);
        vec![any; width]
    }

    fn outputs(&mut self, t: f64, x: &[f64], inputs: &[f64], out: &mut [f64]) {
        if self.cs.is_some() {
            out.copy_from_slice(x);
            return;
        }
        let inst = &mut self.instance;
        let r = set_stage(inst, &mut self.values, &self.through, t, x, inputs).and_then(|()| {
            if out.is_empty() {
                Ok(())
            } else {
                inst.get_real(&self.output_vr, out)
            }
        });
        if let Err(e) = r {
            self.record(t, e);
            out.fill(f64::NAN);
        }
    }

    fn derivative(
        &mut self,
        t: f64,
        x: &[f64],
        inputs: &[f64],
        dx: &mut [f64],
        _signals: &mut [f64],
    ) {
        if let Some(cs) = &mut self.cs {
            match cs.clock.stage(t) {
                CsStage::Hold => {
                    for (v, &s) in cs.held.iter_mut().zip(&self.all.slot) {
                        *v = inputs.get(s).copied().unwrap_or(f64::NAN);
                    }
                    dx.fill(0.0);
                }
                CsStage::Step { t0, h } => {
                    let inst = &mut self.instance;
                    let r = (if cs.held.is_empty() {
                        Ok(())
                    } else {
                        inst.set_real(&self.all.vr, &cs.held)
                    })
                    .and_then(|()| inst.do_step(t0, h))
                    .and_then(|()| {
                        if cs.y.is_empty() {
                            Ok(())
                        } else {
                            inst.get_real(&self.output_vr, &mut cs.y)
                        }
                    });
                    if let Err((function, status)) = r {
                        let mut slot = self.fault.borrow_mut();
                        if slot.is_none() {
                            *slot = Some(StageFault {
                                function,
                                status,
                                t: t0,
                            });
                        }
                        cs.y.fill(f64::NAN);
                    }
                    for ((c, &y1), &x) in cs.slope.iter_mut().zip(&cs.y).zip(x) {
                        *c = slope(y1, x, h);
                    }
                    dx.copy_from_slice(&cs.slope);
                }
                CsStage::Rest => dx.copy_from_slice(&cs.slope),
            }
            return;
        }
        let inst = &mut self.instance;
        let r = set_stage(inst, &mut self.values, &self.all, t, x, inputs).and_then(|()| {
            if dx.is_empty() {
                Ok(())
            } else {
                inst.get_derivatives(dx)
            }
        });
        if let Err(e) = r {
            self.record(t, e);
            dx.fill(f64::NAN);
        }
    }

    fn nominals(&self) -> Option<Vec<f64>> {
        self.nominals.clone()
    }
}
