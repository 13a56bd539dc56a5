//! FMU blocks (`[[block]] kind = "fmu"`, feature `fmi`) checked against their FMUs when a
//! topology is loaded, before anything runs: the archive is read (not loaded), every named
//! connector must be a real variable of the causality its role needs, parameters must be
//! parameters, an FMU with events is refused and a given `x0` must have the FMU's state
//! count. Each refusal is bad input (exit 2) at the place in the topology file that names
//! the variable. Each block's feedthrough per input is kept for the schedule's check before
//! anything is spawned (a loop of feedthrough FMUs is the topology's fault).

use cosync_core::blocks::Block;
use cosync_core::topology::{FmuBlockDecl, Location, Topology, TopologyError};
use cosync_fmu::{BlockError, BlockInspection, Causality, FmuBlock, Kind};

/// `topology` with each FMU block's feedthrough read from its FMU, or the first FMU block
/// that its FMU does not fit, as a topology error.
pub fn checked(mut topology: Topology) -> Result<Topology, TopologyError> {
    for (k, spec) in topology.blocks.iter_mut().enumerate() {
        let Block::Fmu(decl) = &mut spec.block else {
            continue;
        };
        let field = format!("block[{}]", k + 1);
        let found = inspect(decl, &field)?;
        let bad = |location: &Location, field: String, e: BlockError| TopologyError {
            location: location.clone(),
            field,
            message: e.to_string(),
        };
        for (j, (name, at)) in decl.inputs.iter().zip(&decl.inputs_at).enumerate() {
            found
                .connector(name, Causality::Input)
                .map_err(|e| bad(at, format!("{field}.inputs[{}]", j + 1), e))?;
        }
        for (j, (name, at)) in decl.outputs.iter().zip(&decl.outputs_at).enumerate() {
            found
                .connector(name, Causality::Output)
                .map_err(|e| bad(at, format!("{field}.outputs[{}]", j + 1), e))?;
        }
        for (name, _) in &decl.parameters {
            found
                .connector(name, Causality::Parameter)
                .map_err(|e| bad(&decl.parameters_at, format!("{field}.parameters.{name}"), e))?;
        }
        decl.co_simulation = found.kind == Kind::CoSimulation;
        // A Co-Simulation block's states are its held outputs.
        let states: Vec<String> = match found.kind {
            Kind::ModelExchange => found.states.clone(),
            Kind::CoSimulation => decl.outputs.iter().map(|o| format!("cs_{o}")).collect(),
        };
        if !spec.x0.is_empty() && spec.x0.len() != states.len() {
            return Err(TopologyError {
                location: spec.at.clone(),
                field: format!("{field}.x0"),
                message: format!(
                    "expected {} number(s), the FMU's states ({}) in its order, found {}",
                    states.len(),
                    if states.is_empty() {
                        "none".to_string()
                    } else {
                        states.join(", ")
                    },
                    spec.x0.len()
                ),
            });
        }
        decl.feedthrough = (decl.inputs.iter())
            .map(|i| decl.outputs.iter().any(|o| found.depends(o, i)))
            .collect();
    }
    Ok(topology)
}

/// The block's FMU read, or why it cannot be a block (missing or bad archive, events).
fn inspect(decl: &FmuBlockDecl, field: &str) -> Result<BlockInspection, TopologyError> {
    let bad = |e: BlockError| TopologyError {
        location: decl.path_at.clone(),
        field: format!("{field}.path"),
        message: e.to_string(),
    };
    let found = FmuBlock::inspect(std::path::Path::new(&decl.path)).map_err(bad)?;
    if let Some(what) = &found.events {
        return Err(bad(BlockError::Events {
            path: found.path.clone(),
            what: what.clone(),
        }));
    }
    Ok(found)
}
