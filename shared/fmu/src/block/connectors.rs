//! What a block's topology needs of an FMU before anything is spawned: its connectors
//! (variables of causality input, output and parameter, with type and start value), its
//! kind and states, whether it has events a block cannot handle, and which outputs depend
//! on which inputs (modelDescription.xml's ModelStructure). Nothing is loaded or run.

use std::path::Path;

use super::error::{BlockError, Causality};
use crate::description::{FmiVersion, Kind, ModelDescription, Variable};
use crate::plant::{kind_and_binary, md_of};
use crate::{Archive, FmuError};

/// One variable a block can connect.
#[derive(Clone, Debug, PartialEq)]
pub struct Connector {
    pub name: String,
    pub causality: Causality,
    /// `Real` (2.0), `Float64` (3.0), `Integer`, `Boolean`, … as the description names it.
    pub type_name: String,
    /// Whether cosync can set or read it (a real variable); the others are refused when a
    /// block names them.
    pub real: bool,
    pub start: Option<f64>,
}

/// An FMU read as a block, without loading its binary.
#[derive(Clone, Debug)]
pub struct BlockInspection {
    /// The archive's path, for messages.
    pub path: String,
    pub version: FmiVersion,
    /// The kind a block runs: Model Exchange when the FMU has it, else Co-Simulation.
    pub kind: Kind,
    /// The binary for this platform, `binaries/<platform>/<identifier>.so`.
    pub binary: String,
    /// The continuous states (Model Exchange) in the FMU's order; a Co-Simulation block's
    /// states are its outputs instead (`cs_<output>`).
    pub states: Vec<String>,
    /// Every input, output and parameter variable, in modelDescription.xml's order.
    pub connectors: Vec<Connector>,
    /// Why the FMU cannot be a block, when it declares events (event indicators, or
    /// `completedIntegratorStep` needed); time events show only at initialization.
    pub events: Option<String>,
    pub(crate) description: ModelDescription,
}

impl BlockInspection {
    /// Reads the FMU at `path`: archive, modelDescription.xml, kind, binary, connectors.
    pub fn read(path: &Path) -> Result<Self, FmuError> {
        let archive = Archive::open(path)?;
        Self::of_archive(&archive)
    }

    pub(crate) fn of_archive(archive: &Archive) -> Result<Self, FmuError> {
        let md = md_of(archive)?;
        let want = if md.model_exchange.is_none() && md.co_simulation.is_some() {
            Kind::CoSimulation
        } else {
            Kind::ModelExchange
        };
        let (kind, binary) = kind_and_binary(archive, &md, want)?;
        let events = (kind == Kind::ModelExchange)
            .then(|| static_events(&md))
            .flatten();
        let connectors = md
            .variables
            .iter()
            .filter_map(|v| {
                Some(Connector {
                    name: v.name.clone(),
                    causality: Causality::of(&v.causality)?,
                    type_name: v.type_name.clone(),
                    real: v.is_real(),
                    start: v.start,
                })
            })
            .collect();
        let states = match kind {
            Kind::ModelExchange => md
                .states
                .iter()
                .map(|&(s, _)| md.variables[s].name.clone())
                .collect(),
            Kind::CoSimulation => Vec::new(),
        };
        Ok(Self {
            path: archive.path().to_string(),
            version: md.version,
            kind,
            binary,
            states,
            connectors,
            events,
            description: md,
        })
    }

    /// The variable `name` as a connector of `role`: it exists, has that causality and is
    /// real.
    pub fn connector(&self, name: &str, role: Causality) -> Result<&Variable, BlockError> {
        let md = &self.description;
        let Some(v) = md.variable(name) else {
            let mut candidates: Vec<String> = md
                .variables
                .iter()
                .filter(|v| v.causality == role.as_str())
                .map(|v| v.name.clone())
                .collect();
            candidates.truncate(10);
            return Err(BlockError::UnknownConnector {
                path: self.path.clone(),
                role,
                name: name.to_string(),
                candidates,
            });
        };
        if v.causality != role.as_str() {
            return Err(BlockError::WrongCausality {
                path: self.path.clone(),
                role,
                name: name.to_string(),
                causality: v.causality.clone(),
            });
        }
        if !v.is_real() {
            return Err(BlockError::NotReal {
                path: self.path.clone(),
                role,
                name: name.to_string(),
                type_name: v.type_name.clone(),
            });
        }
        Ok(v)
    }

    /// Whether output `output` depends on input `input` within a stage (direct
    /// feedthrough), from the ModelStructure's output dependencies: an output whose
    /// `dependencies` attribute is absent, or that the ModelStructure does not list, depends
    /// on everything, as both standards say. Not known variables: false. A Co-Simulation
    /// block's outputs are held states, so they never depend on an input within a stage.
    pub fn depends(&self, output: &str, input: &str) -> bool {
        if self.kind == Kind::CoSimulation {
            return false;
        }
        let md = &self.description;
        let index = |name: &str| md.variables.iter().position(|v| v.name == name);
        let (Some(o), Some(i)) = (index(output), index(input)) else {
            return false;
        };
        match md.output_dependencies.iter().find(|(out, _)| *out == o) {
            Some((_, Some(deps))) => deps.contains(&i),
            Some((_, None)) | None => true,
        }
    }
}

/// The events a description declares that a block cannot handle, if any.
fn static_events(md: &ModelDescription) -> Option<String> {
    if md.event_indicators > 0 {
        return Some(format!(
            "it declares {} event indicator(s)",
            md.event_indicators
        ));
    }
    md.needs_completed_step.then(|| {
        match md.version {
            FmiVersion::V2 => "it needs fmi2CompletedIntegratorStep (its <ModelExchange> does not say completedIntegratorStepNotNeeded=\"true\")",
            FmiVersion::V3 => "it needs fmi3CompletedIntegratorStep (needsCompletedIntegratorStep=\"true\")",
        }
        .to_string()
    })
}
