//! Why an FMU cannot be a block: each refusal names the FMU file and, where one is at
//! fault, the variable, so that a topology's connection can be reported where it is written.

use crate::FmuError;

/// The role a connector plays in a block, which is the FMU causality it must have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Input,
    Output,
    Parameter,
}

impl Causality {
    /// The causality attribute's value in modelDescription.xml.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Input => "input",
            Self::Output => "output",
            Self::Parameter => "parameter",
        }
    }

    /// The causality of a variable, if it is one a block connects.
    pub fn of(causality: &str) -> Option<Self> {
        match causality {
            "input" => Some(Self::Input),
            "output" => Some(Self::Output),
            "parameter" => Some(Self::Parameter),
            _ => None,
        }
    }
}

impl std::fmt::Display for Causality {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Why an FMU cannot be opened as a block with a given [`crate::BlockSpec`].
#[derive(Debug, thiserror::Error)]
pub enum BlockError {
    /// The FMU itself cannot be used (missing file, not a zip, version, kind, binary,
    /// a failed call while loading): the plant path's errors, which name the file.
    #[error(transparent)]
    Fmu(#[from] FmuError),
    #[error(
        "{path}: {role} connector `{name}`: the FMU has no variable `{name}` (its {role} variables: {})",
        list(.candidates)
    )]
    UnknownConnector {
        path: String,
        role: Causality,
        name: String,
        /// The FMU's variables of that causality, at most ten.
        candidates: Vec<String>,
    },
    #[error(
        "{path}: {role} connector `{name}`: variable `{name}` has causality \"{causality}\", expected \"{role}\""
    )]
    WrongCausality {
        path: String,
        role: Causality,
        name: String,
        causality: String,
    },
    #[error(
        "{path}: {role} connector `{name}`: variable `{name}` is {type_name}, expected a real variable (Real in FMI 2.0, Float64 in 3.0)"
    )]
    NotReal {
        path: String,
        role: Causality,
        name: String,
        type_name: String,
    },
    #[error("{path}: {role} connector `{name}` is named twice; expected each once")]
    Duplicate {
        path: String,
        role: Causality,
        name: String,
    },
    #[error(
        "{path}: the block has {inputs} input connector(s) but {indices} input index(es); expected one index (or none, unconnected) per input"
    )]
    IndexCount {
        path: String,
        inputs: usize,
        indices: usize,
    },
    #[error(
        "{path}: input connector `{name}` reads input value {index}, but the ports' widths add up to {width} value(s)"
    )]
    PortWidths {
        path: String,
        name: String,
        index: usize,
        width: usize,
    },
    /// Events are not handled for blocks yet.
    #[error(
        "{path}: {what}; an FMU with events cannot be a block yet (docs/fmi.md, \"FMUs as blocks\")"
    )]
    Events { path: String, what: String },
}

fn list(names: &[String]) -> String {
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

impl BlockError {
    /// Whether the error is in the FMU or the block's description (bad input), not in
    /// running it.
    pub fn is_bad_input(&self) -> bool {
        match self {
            Self::Fmu(e) => e.is_bad_input(),
            _ => true,
        }
    }
}
