//! FMUs in the coordinator (issue #14, feature `fmi`, docs/fmi.md): `coordinator check-fmu
//! FILE` (load, instantiate, initialize, evaluate one stage and report, as `check-agent` does
//! for agents), and the FMU lines of `coordinator check`, read from each FMU plant's
//! modelDescription.xml without running anything.

use std::path::PathBuf;

use cosync_core::element::PlantModel;
use cosync_core::topology::{FMU_AGENT, FmuPlantParams, PlantKind, Topology};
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
    /// Seconds that loading, instantiating, initializing and one stage may take together: the
    /// FMU runs in a child process, which is killed after this (a constructor that hangs).
    #[arg(long, default_value_t = 30.0, value_name = "SECONDS")]
    pub timeout: f64,
    /// Internal: this process is the child that loads the FMU.
    #[arg(long, hide = true)]
    pub loader: bool,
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

/// `coordinator check-fmu FILE`: the archive and its description are read here; loading
/// the FMU's code and calling it happens in a child process (this executable with
/// `--loader`), so that an FMU that crashes or hangs is reported, not fatal, and the
/// directory it is extracted to is removed whatever became of the child.
pub fn main(args: CheckFmuArgs) -> Result<Outcome, Error> {
    let (params, found) = prepare(&args)?;
    if args.loader {
        return evaluate(&params, &found);
    }
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        return Err(Error::Refused(format!(
            "--timeout {}: expected a positive number of seconds",
            args.timeout
        )));
    }
    in_child(&args, &params, &found)
}

/// Runs `check-fmu --loader` on the same arguments and reports what became of it.
fn in_child(
    args: &CheckFmuArgs,
    params: &FmuPlantParams,
    found: &Inspection,
) -> Result<Outcome, Error> {
    use std::io::Read;
    use std::os::unix::fs::PermissionsExt;
    use std::os::unix::process::CommandExt;
    let path = &params.path;
    let extract = tempfile::Builder::new()
        .prefix("cosync-check-fmu-")
        .permissions(std::fs::Permissions::from_mode(0o700))
        .tempdir()
        .map_err(|e| Error::Refused(format!("creating a temporary directory: {e}")))?;
    let exe = std::env::current_exe()
        .map_err(|e| Error::Refused(format!("locating the coordinator: {e}")))?;
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("check-fmu").arg(&args.fmu).arg("--loader");
    if let Some(i) = &args.input {
        cmd.args(["--input", i]);
    }
    if let Some(o) = &args.output {
        cmd.args(["--output", o]);
    }
    for p in &args.params {
        cmd.args(["--param", p]);
    }
    if args.ignore_events {
        cmd.arg("--ignore-events");
    }
    let mut child = cmd
        .env(crate::spawn::FMU_EXTRACT_DIR_ENV, extract.path())
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .process_group(0)
        .spawn()
        .map_err(|e| Error::Refused(format!("starting the FMU loader: {e}")))?;
    let drain = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut text = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut text);
            }
            String::from_utf8_lossy(&text).into_owned()
        })
    };
    let out = drain(child.stdout.take().map(|p| Box::new(p) as _));
    let err = drain(child.stderr.take().map(|p| Box::new(p) as _));
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs_f64(args.timeout);
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Some(s),
            Ok(None) if std::time::Instant::now() < deadline => {
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
            _ => break None,
        }
    };
    if status.is_none() {
        // The FMU's own threads or children go with it.
        if let Some(pgid) = rustix::process::Pid::from_raw(child.id() as i32) {
            let _ = rustix::process::kill_process_group(pgid, rustix::process::Signal::KILL);
        }
        let _ = child.kill();
        let _ = child.wait();
    }
    let (out, err) = (
        out.join().unwrap_or_default(),
        err.join().unwrap_or_default(),
    );
    drop(extract);
    let failed = |what: String| {
        let tail: Vec<&str> = err.lines().rev().take(8).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        let stderr = if tail.is_empty() {
            String::new()
        } else {
            format!(
                "\n        its stderr ends with:\n          {}",
                tail.join("\n          ")
            )
        };
        Err(Error::HypothesisFails {
            report: format!(
                "{}\n  FAIL  {what}{stderr}\nfail: the FMU cannot run as a cosync plant\n",
                describe(found, path)
            ),
        })
    };
    match status {
        None => failed(format!(
            "loading, instantiating and one stage did not finish within {} s (--timeout): the process loading the FMU was killed",
            args.timeout
        )),
        Some(s) if s.code().is_none() => failed(format!(
            "the FMU crashed the process that loaded it: it {}",
            crate::spawn::describe_status(s)
        )),
        Some(s) => {
            print!("{out}");
            eprint!("{err}");
            Ok(Outcome::Code(s.code().unwrap_or(1).clamp(0, 255) as u8))
        }
    }
}

/// Everything `check-fmu` reads without running the FMU: the archive, its description, the
/// variables to use.
fn prepare(args: &CheckFmuArgs) -> Result<(FmuPlantParams, Inspection), Error> {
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
                .clone()
                .or_else(|| first(&md, "input"))
                .unwrap_or_default(),
        ],
        output: vec![
            args.output
                .clone()
                .or_else(|| first(&md, "output"))
                .unwrap_or_default(),
        ],
        disturbance: None,
        parameters,
        ignore_events: args.ignore_events,
    };
    let kind = cosync_fmu::kind_of(&params).map_err(refused)?;
    if kind == cosync_fmu::Kind::CoSimulation {
        return Err(Error::Refused(format!(
            "{path}: a Co-Simulation FMU: check-fmu evaluates Model Exchange FMUs (a run steps this one once per step, docs/fmi.md)"
        )));
    }
    let found = cosync_fmu::inspect(&params, None).map_err(refused)?;
    Ok((params, found))
}

/// Loads the FMU in this process, evaluates one stage and reports (the `--loader` child).
fn evaluate(params: &FmuPlantParams, found: &Inspection) -> Result<Outcome, Error> {
    let path = &params.path;
    let mut out = format!("{}\n", describe(found, path));
    let plant = FmuPlant::load(params, None, "check-fmu", 0.0).map_err(refused)?;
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
        "pass: runs as `plant = {{ model = \"fmu\", path = \"{path}\", input = \"{}\", output = \"{}\" }}`\n",
        params.input[0], params.output[0]
    ));
    Ok(Outcome::Report(out))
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
