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

struct Step {
    calls: u64,
    t0: f64,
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
                calls: 0,
                t0,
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
        let stage = step.calls % 4;
        step.calls += 1;
        match stage {
            0 => {
                step.t0 = t;
                step.held = [u, d];
                dx[0] = 0.0;
            }
            1 => {
                let h = 2.0 * (t - step.t0);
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
                    .and_then(|()| inst.do_step(step.t0, h))
                    .and_then(|()| inst.get_real(&self.output, &mut y));
                if let Err((function, status)) = r {
                    let mut slot = self.fault.borrow_mut();
                    if slot.is_none() {
                        *slot = Some(StageFault {
                            function,
                            status,
                            t: step.t0,
                        });
                    }
                    y[0] = f64::NAN;
                }
                step.slope = 1.2 * (y[0] - x[0]) / h;
                dx[0] = step.slope;
            }
            _ => dx[0] = step.slope,
        }
    }
}
