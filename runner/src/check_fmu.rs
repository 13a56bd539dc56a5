//! FMUs in the coordinator (issue #14, feature `fmi`, docs/fmi.md): `coordinator check-fmu
//! FILE` (load, instantiate, initialize, evaluate one stage and report, as `check-agent` does
//! for agents), and the FMU lines of `coordinator check`, read from each FMU plant's
//! modelDescription.xml without running anything.

use std::path::PathBuf;

use cosync_core::element::PlantModel;
use cosync_core::topology::{
    FMU_AGENT, FmuPlantParams, PlantKind, STREAM_PLANT, Topology, TopologyError, uniform_draws,
};
use cosync_fmu::{FmuError, FmuPlant, Inspection};

use crate::error::{Error, Outcome};

#[derive(clap::Args)]
pub struct CheckFmuArgs {
    /// The `.fmu` file.
    pub fmu: PathBuf,
    /// The input variable that would receive u + d (default: the FMU's first real input).
    #[arg(long)]
    pub input: Option<String>,
    /// The output variable read as y (default: the FMU's first real output).
    #[arg(long)]
    pub output: Option<String>,
    /// A real parameter's start value, `NAME=VALUE` (repeatable).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// Run an FMU that declares events as if it had none (the topology's `events = "ignore"`).
    #[arg(long)]
    pub ignore_events: bool,
}

fn refused(e: FmuError) -> Error {
    Error::Refused(e.to_string())
}

fn first(inspection_md: &cosync_fmu::ModelDescription, causality: &str) -> Option<String> {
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

fn describe(found: &Inspection, path: &str) -> String {
    let md = &found.description;
    format!(
        "FMU {path}: model `{}`, FMI {}, kinds {}; binary {} present; {} state(s) {}; inputs {}; outputs {}; parameters {}; {} event indicator(s)",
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
    )
}

/// `coordinator check-fmu FILE`.
pub fn main(args: CheckFmuArgs) -> Result<Outcome, Error> {
    let path = args.fmu.display().to_string();
    let archive = cosync_fmu::Archive::open(&args.fmu).map_err(refused)?;
    let md_text = archive
        .read("modelDescription.xml")
        .ok_or_else(|| refused(FmuError::NoDescription { path: path.clone() }))?
        .map_err(refused)?;
    let md = cosync_fmu::ModelDescription::parse(&path, &String::from_utf8_lossy(&md_text))
        .map_err(refused)?;
    let mut parameters = Vec::new();
    for p in &args.params {
        let parsed = p
            .split_once('=')
            .and_then(|(k, v)| Some((k.trim().to_string(), v.trim().parse::<f64>().ok()?)));
        let Some(kv) = parsed else {
            return Err(Error::Refused(format!(
                "--param {p}: expected NAME=VALUE with a number"
            )));
        };
        parameters.push(kv);
    }
    let params = FmuPlantParams {
        path: path.clone(),
        input: vec![
            args.input
                .or_else(|| first(&md, "input"))
                .unwrap_or_default(),
        ],
        output: vec![
            args.output
                .or_else(|| first(&md, "output"))
                .unwrap_or_default(),
        ],
        disturbance: None,
        parameters,
        ignore_events: args.ignore_events,
        x0_uniform: None,
    };
    let kind = cosync_fmu::kind_of(&params).map_err(refused)?;
    if kind == cosync_fmu::Kind::CoSimulation {
        return Err(Error::Refused(format!(
            "{path}: a Co-Simulation FMU: check-fmu evaluates Model Exchange FMUs (a run steps this one once per step, docs/fmi.md)"
        )));
    }
    let found = cosync_fmu::inspect(&params, None).map_err(refused)?;
    let mut out = format!("{}\n", describe(&found, &path));
    let plant = FmuPlant::load(&params, None, "check-fmu", 0.0).map_err(refused)?;
    let x0 = plant.initial_state();
    out.push_str(&format!(
        "  ok    loaded, instantiated and initialized at t = 0: initial states {x0:?}\n"
    ));
    let mut dx = vec![0.0; x0.len()];
    plant.derivative(0.0, &x0, 0.0, 0.0, &mut dx);
    let y = plant.output(&x0);
    let fault = plant.fault().borrow().clone();
    if let Some(f) = fault {
        out.push_str(&format!(
            "  FAIL  evaluating at t = 0, {} = 0: {f}\n",
            params.input[0]
        ));
        return Err(Error::HypothesisFails {
            report: format!("{out}fail: the FMU cannot run as a cosync plant\n"),
        });
    }
    if dx.iter().chain([&y]).any(|v| !v.is_finite()) {
        out.push_str(&format!(
            "  FAIL  evaluating at t = 0, {} = 0: non-finite values: derivatives {dx:?}, {} = {y}\n",
            params.input[0], params.output[0]
        ));
        return Err(Error::HypothesisFails {
            report: format!("{out}fail: the FMU cannot run as a cosync plant\n"),
        });
    }
    out.push_str(&format!(
        "  ok    one stage at t = 0, {} = 0: derivatives {dx:?}, {} = {y}\n",
        params.input[0], params.output[0]
    ));
    out.push_str(&format!(
        "pass: runs as `{}`\n",
        suggested_line(&md, &params)
    ));
    Ok(Outcome::Report(out))
}

/// The topology line of a checked FMU: its input, the next real input as `disturbance` (the
/// FMU then adds `u + d` itself), its output, and every real parameter with its start value
/// (or the `--param` given), so that nothing check-fmu listed is left out.
fn suggested_line(md: &cosync_fmu::ModelDescription, params: &FmuPlantParams) -> String {
    let quote = |s: &str| format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""));
    let mut line = format!(
        "plant = {{ model = \"fmu\", path = {}, input = {}",
        quote(&params.path),
        quote(&params.input[0])
    );
    let disturbance = md
        .variables
        .iter()
        .find(|v| v.causality == "input" && v.is_real() && v.name != params.input[0]);
    if let Some(d) = disturbance {
        line.push_str(&format!(", disturbance = {}", quote(&d.name)));
    }
    line.push_str(&format!(", output = {}", quote(&params.output[0])));
    let parameters: Vec<String> = md
        .variables
        .iter()
        .filter(|v| v.causality == "parameter" && v.is_real())
        .map(|v| {
            let given = params.parameters.iter().find(|(k, _)| *k == v.name);
            let value = given.map(|(_, x)| *x).or(v.start).unwrap_or(0.0);
            let key = if v
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                v.name.clone()
            } else {
                quote(&v.name)
            };
            format!("{key} = {value:?}")
        })
        .collect();
    if !parameters.is_empty() {
        line.push_str(&format!(", parameters = {{ {} }}", parameters.join(", ")));
    }
    if params.ignore_events {
        line.push_str(", events = \"ignore\"");
    }
    line.push_str(" }");
    line
}

/// `coordinator check`'s lines for the topology's FMU plants, read from their
/// modelDescription.xml (nothing is loaded or run); a bad FMU is bad input (exit 2).
pub fn topology_lines(topology: &Topology) -> Result<Vec<String>, Error> {
    let mut lines = Vec::new();
    for (i, node) in topology.nodes.iter().enumerate() {
        let PlantKind::Custom(agent) = &node.plant.kind else {
            continue;
        };
        if agent.command != FMU_AGENT {
            continue;
        }
        let params = FmuPlantParams::from_json(&agent.params)
            .map_err(|e| Error::Refused(format!("{}: {}: {e}", agent.location, agent.field)))?;
        let found = cosync_fmu::inspect_as_run(&params, agent.x0.as_deref())
            .map_err(|e| Error::Refused(format!("{}: {}: {e}", agent.location, agent.field)))?;
        lines.push(format!(
            "node {}: {}",
            i + 1,
            describe(&found, &params.path)
        ));
    }
    Ok(lines)
}

/// Inserts [`topology_lines`] after the report's first line (the topology's name).
pub fn add_to_report(topology: &Topology, report: &mut String) -> Result<(), Error> {
    let lines = topology_lines(topology)?;
    if lines.is_empty() {
        return Ok(());
    }
    let at = report.find('\n').map_or(report.len(), |i| i + 1);
    let text: String = lines.iter().map(|l| format!("  {l}\n")).collect();
    report.insert_str(at, &text);
    Ok(())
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
                let bytes = std::fs::read(&params.path).ok()?;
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

/// `run`'s warnings about FMU plants: a Co-Simulation FMU is not stage-exact.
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
        }
    }
    out
}
