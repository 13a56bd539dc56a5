//! FMUs as cosync plants (docs/fmi.md). [`FmuPlant`] loads an FMI 2.0 or 3.0
//! Model Exchange FMU and implements cosync-core's [`PlantModel`]: at every RK4 stage it sets
//! time, continuous states and input and reads the derivatives and the output; the RK4
//! update stays cosync's. [`inspect`] reads an FMU without running it (for `check`).
//! [`FmuBlock`] runs an FMU as a block with named connectors (not yet reachable from a
//! topology; docs/fmi.md, "FMUs as blocks").
//! All FFI is in `ffi.rs`, the crate's only `unsafe` (tests/invariants.rs checks it).

#![deny(unsafe_code)]

mod archive;
mod block;
mod cs;
mod description;
#[allow(unsafe_code)]
pub mod ffi;
mod plant;
mod state;

use cosync_core::element::DiscreteStateError;

pub use archive::{Archive, MAX_ARCHIVE_BYTES};
pub use block::{BlockError, BlockInspection, BlockSpec, Causality, Connector, FmuBlock};
pub use cs::CsPlant;
pub use description::{FmiVersion, Kind, ModelDescription, Variable};
pub use ffi::{LoadError, Status};
pub use plant::{
    EXTRACT_DIR_ENV, FmuPlant, Inspection, StageFault, inspect, inspect_as_run, kind_of,
};

/// The platform directory of binaries this build loads (FMI 3.0's name).
pub const PLATFORM: &str = "x86_64-linux";
/// The same platform as FMI 2.0 names it.
pub const PLATFORM_FMI2: &str = "linux64";

/// Why an FMU cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    #[error("cannot read FMU {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path} is not an FMU: not a zip archive")]
    NotAZip { path: String },
    #[error("{path}: archive member {member}: {why}")]
    BadMember {
        path: String,
        member: String,
        why: String,
    },
    #[error("{path} is not an FMU: it has no modelDescription.xml")]
    NoDescription { path: String },
    #[error("{path}: modelDescription.xml: {why}")]
    Description { path: String, why: String },
    #[error("{path}: FMI version \"{version}\" is not supported (cosync loads FMI 2.0 and 3.0)")]
    UnsupportedVersion { path: String, version: String },
    #[error("{path}: {why}")]
    UnsupportedKind { path: String, why: String },
    #[error(
        "{path}: no binary for this platform: expected binaries/{platform}/{identifier}.so (the FMU has {found})"
    )]
    NoBinary {
        path: String,
        platform: &'static str,
        identifier: String,
        found: String,
    },
    #[error("{path}: {why}")]
    Variable { path: String, why: String },
    #[error(
        "{path}: `x0 = {{ uniform = … }}` was not drawn (the coordinator draws it when it reads the topology)"
    )]
    UndrawnStates { path: String },
    #[error("{path}: the FMU has {states} continuous state(s) but x0 has {values} value(s)")]
    StateCount {
        path: String,
        states: usize,
        values: usize,
    },
    #[error("cannot extract FMU {path}: {source}")]
    Extract {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Load { path: String, source: LoadError },
    #[error(
        "{path}: the nominal of continuous state {state} (`{name}`) is {value} after initialization; expected a positive finite number"
    )]
    Nominal {
        path: String,
        state: usize,
        name: String,
        value: f64,
    },
    #[error("{path}: {function} returned {status} {when}")]
    Call {
        path: String,
        function: &'static str,
        status: Status,
        when: String,
    },
}

/// An FMU plant of either kind, as [`cosync_core::element::PlantModel`].
pub enum AnyPlant {
    ModelExchange(FmuPlant),
    CoSimulation(CsPlant),
}

impl AnyPlant {
    /// Loads the FMU of `params` as Model Exchange when it has that kind, else as
    /// Co-Simulation.
    pub fn load(
        params: &cosync_core::topology::FmuPlantParams,
        instance_name: &str,
        t0: f64,
    ) -> Result<Self, FmuError> {
        Ok(match kind_of(params)? {
            Kind::ModelExchange => {
                Self::ModelExchange(FmuPlant::load(params, None, instance_name, t0)?)
            }
            Kind::CoSimulation => Self::CoSimulation(CsPlant::load(params, instance_name, t0)?),
        })
    }

    pub fn fault(&self) -> std::rc::Rc<std::cell::RefCell<Option<StageFault>>> {
        match self {
            Self::ModelExchange(p) => p.fault(),
            Self::CoSimulation(p) => p.fault(),
        }
    }
}

impl cosync_core::element::PlantModel for AnyPlant {
    fn state_names(&self) -> Vec<String> {
        match self {
            Self::ModelExchange(p) => p.state_names(),
            Self::CoSimulation(p) => p.state_names(),
        }
    }
    fn initial_state(&self) -> Vec<f64> {
        match self {
            Self::ModelExchange(p) => p.initial_state(),
            Self::CoSimulation(p) => p.initial_state(),
        }
    }
    fn output(&self, x: &[f64]) -> f64 {
        match self {
            Self::ModelExchange(p) => p.output(x),
            Self::CoSimulation(p) => p.output(x),
        }
    }
    fn derivative(&self, t: f64, x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
        match self {
            Self::ModelExchange(p) => p.derivative(t, x, u, d, dx),
            Self::CoSimulation(p) => p.derivative(t, x, u, d, dx),
        }
    }
    fn outputs(&self) -> usize {
        match self {
            Self::ModelExchange(p) => p.outputs(),
            Self::CoSimulation(p) => p.outputs(),
        }
    }
    fn output_q(&self, x: &[f64], y: &mut [f64]) {
        match self {
            Self::ModelExchange(p) => p.output_q(x, y),
            Self::CoSimulation(p) => p.output_q(x, y),
        }
    }
    fn derivative_q(&self, t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        match self {
            Self::ModelExchange(p) => p.derivative_q(t, x, u, d, dx),
            Self::CoSimulation(p) => p.derivative_q(t, x, u, d, dx),
        }
    }
    fn has_events(&self) -> bool {
        match self {
            Self::ModelExchange(p) => p.has_events(),
            Self::CoSimulation(_) => false,
        }
    }
    fn next_event_time(&self) -> Option<f64> {
        match self {
            Self::ModelExchange(p) => p.next_event_time(),
            Self::CoSimulation(_) => None,
        }
    }
    fn event(&self, t: f64, x: &mut [f64]) -> Result<(), cosync_core::element::EventError> {
        match self {
            Self::ModelExchange(p) => p.event(t, x),
            Self::CoSimulation(_) => Ok(()),
        }
    }
    fn crossing(
        &self,
        t0: f64,
        x0: &[f64],
        t1: f64,
        x1: &[f64],
    ) -> Result<Option<f64>, cosync_core::element::EventError> {
        match self {
            Self::ModelExchange(p) => p.crossing(t0, x0, t1, x1),
            Self::CoSimulation(_) => Ok(None),
        }
    }
    fn accepted(&self) {
        if let Self::ModelExchange(p) = self {
            p.accepted();
        }
    }
    fn step_completed(&self, t: f64, x: &[f64]) -> Result<bool, cosync_core::element::EventError> {
        match self {
            Self::ModelExchange(p) => p.step_completed(t, x),
            Self::CoSimulation(_) => Ok(false),
        }
    }
    fn nominals(&self) -> Option<Vec<f64>> {
        match self {
            Self::ModelExchange(p) => p.nominals(),
            Self::CoSimulation(_) => None,
        }
    }
    fn discrete_state(&self) -> Result<Option<Vec<u8>>, DiscreteStateError> {
        match self {
            Self::ModelExchange(p) => p.discrete_state(),
            Self::CoSimulation(_) => Ok(None),
        }
    }
    fn restore_discrete_state(&self, bytes: &[u8]) -> Result<(), DiscreteStateError> {
        match self {
            Self::ModelExchange(p) => p.restore_discrete_state(bytes),
            Self::CoSimulation(_) => Err(DiscreteStateError::None),
        }
    }
}

impl FmuError {
    /// Whether the error is in the FMU file itself (bad input), not in running it.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, Self::Call { .. } | Self::Extract { .. })
    }
}
