//! FMUs as cosync plants (issue #14, docs/fmi.md). [`FmuPlant`] loads an FMI 2.0 or 3.0
//! Model Exchange FMU and implements cosync-core's [`PlantModel`]: at every RK4 stage it sets
//! time, continuous states and input and reads the derivatives and the output; the RK4
//! update stays cosync's. [`inspect`] reads an FMU without running it (for `check`).
//! All FFI is in `ffi.rs`, the crate's only `unsafe` (tests/invariants.rs checks it).

#![deny(unsafe_code)]

mod archive;
mod description;
#[allow(unsafe_code)]
pub mod ffi;
mod plant;

pub use archive::Archive;
pub use description::{FmiVersion, Kind, ModelDescription, Variable};
pub use ffi::{LoadError, Status};
pub use plant::{FmuPlant, Inspection, StageFault, inspect};

/// The platform directory of binaries this build loads.
pub const PLATFORM: &str = "x86_64-linux";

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
        "{path}: the FMU declares {count} event indicator(s); cosync does not handle FMU events. To run it anyway, treating it as purely continuous, write `events = \"ignore\"`"
    )]
    Events { path: String, count: usize },
    #[error(
        "{path}: the FMU defines a time event at t = {time} after initialization; cosync does not handle FMU events (write `events = \"ignore\"` to run it anyway)"
    )]
    TimeEvent { path: String, time: f64 },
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
    #[error("{path}: {function} returned {status} {when}")]
    Call {
        path: String,
        function: &'static str,
        status: Status,
        when: String,
    },
}

impl FmuError {
    /// Whether the error is in the FMU file itself (bad input), not in running it.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, Self::Call { .. } | Self::Extract { .. })
    }
}
