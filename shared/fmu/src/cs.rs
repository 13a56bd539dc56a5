//! [`CsPlant`]: a Co-Simulation FMU as a node plant, stepped once per cosync step with its
//! inputs held over the step. **Not stage-exact** (docs/fmi.md): the FMU integrates the step
//! with its own solver, seeing `u` and `d` of the step's first stage only.
//!
//! It fits the stage clock as a plant with one state, the FMU's output `y`: at a step's first
//! stage the state derivative is 0 and the inputs are kept; at the second (t + h/2, which
//! gives h) the FMU takes its step `fmi*DoStep(t, h)` and the remaining stages return
//! `c = 6/5 (y(t + h) - y(t)) / h`, so that classic RK4's update `y + h/6 (0 + 2c + 2c + c)`
//! lands on the FMU's `y(t + h)` (to rounding; every step starts again from the recorded y).
//! This relies on the element seeing its stages in order, once each, as both run modes do.

use std::cell::RefCell;
use std::path::Path;
use std::rc::Rc;

use cosync_core::element::PlantModel;
use cosync_core::topology::FmuPlantParams;

use crate::description::Kind;
use crate::ffi::Instance;
use crate::plant::{Loaded, StageFault, call_failed, inspect_archive_kind, instantiate};
use crate::{Archive, FmuError};

/// Where a Co-Simulation FMU is in the step its element is called through: what its
/// derivative call of a stage does (shared by [`CsPlant`] and the Co-Simulation
/// [`crate::FmuBlock`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum CsStage {
    /// The step's first stage: keep the inputs, the derivative is 0.
    Hold,
    /// The second stage: the FMU takes its step `DoStep(t0, h)`; the derivative is the slope.
    Step { t0: f64, h: f64 },
    /// The remaining stages: the slope again.
    Rest,
}

/// Counts the stage calls of a Co-Simulation FMU's element (see the module documentation).
pub(crate) struct CsClock {
    calls: u64,
    t0: f64,
}

impl CsClock {
    pub(crate) fn new(t0: f64) -> Self {
        Self { calls: 0, t0 }
    }

    /// The stage of the derivative call at `t`.
    pub(crate) fn stage(&mut self, t: f64) -> CsStage {
        let stage = self.calls % 4;
        self.calls += 1;
        match stage {
            0 => {
                self.t0 = t;
                CsStage::Hold
            }
            1 => CsStage::Step {
                t0: self.t0,
                h: 2.0 * (t - self.t0),
            },
            _ => CsStage::Rest,
        }
    }
}

/// The derivative of a held state `x` that classic RK4's update `x + h/6 (0 + 2c + 2c + c)`
/// turns into the FMU's `y1`: `c = 6/5 (y1 - x) / h`.
pub(crate) fn slope(y1: f64, x: f64, h: f64) -> f64 {
    1.2 * (y1 - x) / h
}

struct Step {
    clock: CsClock,
    held: [f64; 2],
    slope: f64,
}

/// A Co-Simulation FMU as a node plant (see the module documentation).
pub struct CsPlant {
    instance: RefCell<Instance>,
    state: String,
    initial: f64,
    input: Vec<u32>,
    output: [u32; 1],
    step: RefCell<Step>,
    fault: Rc<RefCell<Option<StageFault>>>,
}

impl CsPlant {
    /// Loads, instantiates and initializes the Co-Simulation FMU of `params` at `t0`.
    pub fn load(params: &FmuPlantParams, instance_name: &str, t0: f64) -> Result<Self, FmuError> {
        let archive = Archive::open(Path::new(&params.path))?;
        let found = inspect_archive_kind(&archive, params, None, Kind::CoSimulation)?;
        let Loaded {
            mut instance,
            dir,
            path,
        } = instantiate(&archive, &found, Kind::CoSimulation, instance_name)?;
        let call = |when: &str| call_failed(&path, when);
        instance
            .initialize(t0)
            .map_err(call("during initialization"))?;
        let mut y = [0.0];
        instance
            .get_real(&found.output_vr, &mut y)
            .map_err(call("reading the initial output"))?;
        drop(dir);
        // q = 1 only (inspect refuses a Co-Simulation FMU with q > 1 outputs).
        let mut input = found.input_vr;
        input.extend(found.disturbance_vr.into_iter().flatten());
        Ok(Self {
            instance: RefCell::new(instance),
            state: format!("cs_{}", params.output[0]),
            initial: y[0],
            input,
            output: [found.output_vr[0]],
            step: RefCell::new(Step {
                clock: CsClock::new(t0),
                held: [0.0; 2],
                slope: 0.0,
            }),
            fault: Rc::new(RefCell::new(None)),
        })
    }

    /// Where the first failed FMU call is kept (see [`crate::FmuPlant::fault`]).
    pub fn fault(&self) -> Rc<RefCell<Option<StageFault>>> {
        Rc::clone(&self.fault)
    }
}

impl PlantModel for CsPlant {
    fn state_names(&self) -> Vec<String> {
        vec![self.state.clone()]
    }

    fn initial_state(&self) -> Vec<f64> {
        vec![self.initial]
    }

    fn output(&self, x: &[f64]) -> f64 {
        x[0]
    }

    fn derivative(&self, t: f64, x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
        let mut step = self.step.borrow_mut();
        match step.clock.stage(t) {
            CsStage::Hold => {
                step.held = [u, d];
                dx[0] = 0.0;
            }
            CsStage::Step { t0, h } => {
                let [u, d] = step.held;
                let values = if self.input.len() == 2 {
                    [u, d]
                } else {
                    [u + d, 0.0]
                };
                let mut inst = self.instance.borrow_mut();
                let mut y = [f64::NAN];
                let r = inst
                    .set_real(&self.input, &values[..self.input.len()])
                    .and_then(|()| inst.do_step(t0, h))
                    .and_then(|()| inst.get_real(&self.output, &mut y));
                if let Err((function, status)) = r {
                    let mut slot = self.fault.borrow_mut();
                    if slot.is_none() {
                        *slot = Some(StageFault {
                            function,
                            status,
                            t: t0,
                        });
                    }
                    y[0] = f64::NAN;
                }
                step.slope = slope(y[0], x[0], h);
                dx[0] = step.slope;
            }
            CsStage::Rest => dx[0] = step.slope,
        }
    }
}
