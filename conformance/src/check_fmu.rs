//! `coordinator check-fmu FILE` (feature `fmi`, docs/fmi.md): load an FMU, instantiate and
//! initialize it, evaluate one stage and report whether it runs as a cosync plant, as
//! `check-agent` does for agents.

use std::path::PathBuf;

use cosync_core::element::PlantModel;
use cosync_core::topology::FmuPlantParams;
use cosync_fmu::{FmuError, FmuPlant};
use cosync_runner::check_fmu::{describe, first};
use cosync_runner::error::Outcome;

/// How `check-fmu` ends when the FMU does not pass.
#[derive(Debug, thiserror::Error)]
pub enum CheckFmuError {
    /// The FMU cannot be read or loaded (exit 2).
    #[error(transparent)]
    Fmu(#[from] FmuError),
    /// A `--param` that is no `NAME=VALUE` (exit 2).
    #[error("--param {arg}: expected NAME=VALUE with a number")]
    Param { arg: String },
    /// A Co-Simulation FMU (exit 2).
    #[error(
        "{path}: a Co-Simulation FMU: check-fmu evaluates Model Exchange FMUs (a run steps this one once per step, docs/fmi.md)"
    )]
    CoSimulation { path: String },
    /// The FMU loads but cannot run as a plant (exit 1); the report, for stdout, says why.
    #[error("the FMU cannot run as a cosync plant")]
    Fails { report: String },
}

impl cosync_core::exit::ExitStatus for CheckFmuError {
    fn exit_code(&self) -> u8 {
        match self {
            Self::Fails { .. } => cosync_core::exit::EXIT_FAILED,
            _ => cosync_core::exit::EXIT_BAD_INPUT,
        }
    }
}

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

/// `coordinator check-fmu FILE`.
pub fn main(args: CheckFmuArgs) -> Result<Outcome, CheckFmuError> {
    let path = args.fmu.display().to_string();
    let archive = cosync_fmu::Archive::open(&args.fmu)?;
    let md_text = archive
        .read("modelDescription.xml")
        .ok_or_else(|| FmuError::NoDescription { path: path.clone() })??;
    let md = cosync_fmu::ModelDescription::parse(&path, &String::from_utf8_lossy(&md_text))?;
    let mut parameters = Vec::new();
    for p in &args.params {
        let parsed = p
            .split_once('=')
            .and_then(|(k, v)| Some((k.trim().to_string(), v.trim().parse::<f64>().ok()?)));
        let Some(kv) = parsed else {
            return Err(CheckFmuError::Param { arg: p.clone() });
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
    };
    let kind = cosync_fmu::kind_of(&params)?;
    if kind == cosync_fmu::Kind::CoSimulation {
        return Err(CheckFmuError::CoSimulation { path });
    }
    let found = cosync_fmu::inspect(&params, None)?;
    let mut out = format!("{}\n", describe(&found, &path));
    let plant = FmuPlant::load(&params, None, "check-fmu", 0.0)?;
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
        return Err(CheckFmuError::Fails {
            report: format!("{out}fail: the FMU cannot run as a cosync plant\n"),
        });
    }
    if dx.iter().chain([&y]).any(|v| !v.is_finite()) {
        out.push_str(&format!(
            "  FAIL  evaluating at t = 0, {} = 0: non-finite values: derivatives {dx:?}, {} = {y}\n",
            params.input[0], params.output[0]
        ));
        return Err(CheckFmuError::Fails {
            report: format!("{out}fail: the FMU cannot run as a cosync plant\n"),
        });
    }
    out.push_str(&format!(
        "  ok    one stage at t = 0, {} = 0: derivatives {dx:?}, {} = {y}\n",
        params.input[0], params.output[0]
    ));
    out.push_str(&format!(
        "pass: runs as `plant = {{ model = \"fmu\", path = \"{path}\", input = \"{}\", output = \"{}\" }}`\n",
        params.input[0], params.output[0]
    ));
    Ok(Outcome::Report(out))
}
