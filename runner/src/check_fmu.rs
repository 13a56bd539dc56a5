//! FMUs in checks and runs (feature `fmi`, docs/fmi.md): the FMU lines of `coordinator
//! check`, read from each FMU plant's modelDescription.xml without running anything, `run`'s
//! warnings, and the description `check-fmu` (in `cosync-conformance`) prints.

use cosync_core::topology::{
    FMU_AGENT, FmuParamsError, FmuPlantParams, PlantKind, STREAM_PLANT, Topology, TopologyError,
    uniform_draws,
};
use cosync_fmu::{FmuError, Inspection};

/// An FMU plant of a topology whose FMU cannot be read (bad input, exit code 2): where its
/// `command` is and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{location}: {field}: {problem}")]
pub struct FmuCheckError {
    pub location: String,
    pub field: String,
    pub problem: Box<FmuProblem>,
}

/// What is wrong with an FMU plant's FMU.
#[derive(Debug, thiserror::Error)]
pub enum FmuProblem {
    #[error(transparent)]
    Params(#[from] FmuParamsError),
    #[error(transparent)]
    Fmu(#[from] FmuError),
}

pub fn first(inspection_md: &cosync_fmu::ModelDescription, causality: &str) -> Option<String> {
    inspection_md
        .variables
        .iter()
        .find(|v| v.causality == causality && v.is_real())
        .map(|v| v.name.clone())
}

fn names(md: &cosync_fmu::ModelDescription, causality: &str) -> String {
    let list: Vec<&str> = md
        .variables
        .iter()
        .filter(|v| v.causality == causality)
        .map(|v| v.name.as_str())
        .collect();
    if list.is_empty() {
        "none".into()
    } else {
        list.join(", ")
    }
}

pub fn describe(found: &Inspection, path: &str) -> String {
    let md = &found.description;
    format!(
        "FMU {path}: model `{}`, FMI {}, kinds {}; binary {} present; {} state(s) {}; inputs {}; outputs {}; parameters {}; {} event indicator(s){}",
        md.model_name,
        md.version,
        md.kinds().join(", "),
        found.binary,
        found.state_names.len(),
        found.state_names.join(", "),
        names(md, "input"),
        names(md, "output"),
        names(md, "parameter"),
        md.event_indicators,
        if md.needs_completed_step {
            "; step events (needs completedIntegratorStep)"
        } else {
            ""
        },
    )
}

/// `coordinator check`'s lines for the topology's FMU plants (each indented and ending in a
/// line end), read from their modelDescription.xml (nothing is loaded or run); a bad FMU is
/// bad input (exit 2).
pub fn topology_lines(topology: &Topology) -> Result<String, FmuCheckError> {
    let mut lines = String::new();
    for (i, node) in topology.nodes.iter().enumerate() {
        let PlantKind::Custom(agent) = &node.plant.kind else {
            continue;
        };
        if agent.command != FMU_AGENT {
            continue;
        }
        let bad = |problem: FmuProblem| FmuCheckError {
            location: agent.location.to_string(),
            field: agent.field.clone(),
            problem: Box::new(problem),
        };
        let params = FmuPlantParams::from_json(&agent.params).map_err(|e| bad(e.into()))?;
        let found =
            cosync_fmu::inspect_as_run(&params, agent.x0.as_deref()).map_err(|e| bad(e.into()))?;
        lines.push_str(&format!(
            "  node {}: {}\n",
            i + 1,
            describe(&found, &params.path)
        ));
    }
    Ok(lines)
}

/// Inserts [`topology_lines`] after the report's first line (the topology's name).
pub fn add_to_report(topology: &Topology, report: &mut String) -> Result<(), FmuCheckError> {
    let text = topology_lines(topology)?;
    if text.is_empty() {
        return Ok(());
    }
    let at = report.find('\n').map_or(report.len(), |i| i + 1);
    report.insert_str(at, &text);
    Ok(())
}

/// `run`'s warnings about FMU plants: a Co-Simulation FMU is not stage-exact, and assumes rk4.
pub fn run_warnings(topology: &Topology) -> Vec<String> {
    let mut out = Vec::new();
    for (i, node) in topology.nodes.iter().enumerate() {
        let PlantKind::Custom(agent) = &node.plant.kind else {
            continue;
        };
        if agent.command != FMU_AGENT {
            continue;
        }
        let Ok(params) = FmuPlantParams::from_json(&agent.params) else {
            continue;
        };
        if let Ok(cosync_fmu::Kind::CoSimulation) = cosync_fmu::kind_of(&params) {
            out.push(format!(
                "warning: node {}: {} is a Co-Simulation FMU: it is stepped once per step with its inputs held over the step, so it is not stage-exact (docs/fmi.md)",
                i + 1,
                params.path
            ));
            let method = topology.simulation.method;
            if method != cosync_core::method::Method::default() {
                out.push(format!(
                    "warning: node {}: {} is a Co-Simulation FMU, whose slope through the stages is chosen for classic RK4's weights: with method `{}` its states are not the FMU's y(t + h) (docs/methods.md)",
                    i + 1,
                    params.path,
                    method.name()
                ));
            }
        }
    }
    out
}

/// The topology with every FMU plant's `x0 = { uniform = [lo, hi] }` drawn: the state
/// count from the FMU's modelDescription.xml, the draws from the node's plant stream, as a
/// built-in plant's `x0` (docs/topology.md, "Initial states"). A bad FMU is bad input here,
/// at the plant's `path`.
pub fn with_uniform_states(mut topology: Topology) -> Result<Topology, TopologyError> {
    let seed = topology.simulation.seed;
    for (i, node) in topology.nodes.iter_mut().enumerate() {
        let PlantKind::Custom(agent) = &mut node.plant.kind else {
            continue;
        };
        if agent.command != FMU_AGENT {
            continue;
        }
        let Ok(mut params) = FmuPlantParams::from_json(&agent.params) else {
            continue;
        };
        let Some((lo, hi)) = params.x0_uniform.take() else {
            continue;
        };
        let found = cosync_fmu::inspect_as_run(&params, None).map_err(|e| TopologyError {
            location: agent.location.clone(),
            field: agent.field.clone(),
            message: format!("{e} (reading the state count for `x0 = {{ uniform = … }}`)"),
        })?;
        let x0 = uniform_draws(
            seed,
            STREAM_PLANT,
            i as u64 + 1,
            lo,
            hi,
            found.state_names.len(),
        );
        agent.params = params.to_json();
        agent.x0 = Some(x0.clone());
        node.plant.x0 = x0;
    }
    Ok(topology)
}

/// The topology as the theory compares its plants: FMU plants whose archives hold the same
/// bytes are one model wherever the file lies (a copy of an FMU is the same f and h), so each
/// FMU path becomes the first path with the same bytes. `None` when no path changes (an
/// archive that cannot be read keeps its path; check's FMU lines report it).
pub fn same_archives_as_one(topology: &Topology) -> Option<Topology> {
    let mut first_of: Vec<(Vec<u8>, String)> = Vec::new();
    let mut read: std::collections::BTreeMap<String, Option<String>> = Default::default();
    let mut view = topology.clone();
    let mut changed = false;
    for node in &mut view.nodes {
        let PlantKind::Custom(agent) = &mut node.plant.kind else {
            continue;
        };
        if agent.command != FMU_AGENT {
            continue;
        }
        let Ok(mut params) = FmuPlantParams::from_json(&agent.params) else {
            continue;
        };
        let canonical = read
            .entry(params.path.clone())
            .or_insert_with(|| {
                // A regular file of archive size only: a FIFO or device is check's FMU
                // lines' to report, not a wait here.
                let bytes = cosync_files::read_regular(
                    std::path::Path::new(&params.path),
                    cosync_fmu::MAX_ARCHIVE_BYTES,
                )
                .ok()?;
                Some(match first_of.iter().find(|(b, _)| *b == bytes) {
                    Some((_, first)) => first.clone(),
                    None => {
                        first_of.push((bytes, params.path.clone()));
                        params.path.clone()
                    }
                })
            })
            .clone();
        if let Some(path) = canonical
            && path != params.path
        {
            params.path = path;
            agent.params = params.to_json();
            changed = true;
        }
    }
    changed.then_some(view)
}
