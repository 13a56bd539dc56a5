//! `coordinator check-fmu FILE` (feature `fmi`, docs/fmi.md): load an FMU, instantiate and
//! initialize it, evaluate one stage and report whether it runs as a cosync plant, as
//! `check-agent` does for agents.

use std::path::PathBuf;

use cosync_core::element::PlantModel;
use cosync_core::topology::FmuPlantParams;
use cosync_fmu::Inspection;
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
    /// `--timeout` that is not a positive number of seconds (exit 2).
    #[error("--timeout {value}: expected a positive number of seconds")]
    Timeout { value: f64 },
    /// The child process that loads the FMU could not be set up (exit 2).
    #[error("{step}: {error}")]
    Loader {
        step: &'static str,
        error: std::io::Error,
    },
}

impl cosync_core::exit::ExitStatus for CheckFmuError {
    fn exit_code(&self) -> u8 {
        match self {
            Self::Fails { .. } => cosync_core::exit::EXIT_FAILED,
            _ => cosync_core::exit::EXIT_BAD_INPUT,
        }
    }
}

/// What `coordinator check-fmu` loads, and how (its options).
#[derive(Debug, Clone)]
pub struct CheckFmuOptions {
    /// The `.fmu` file.
    pub fmu: PathBuf,
    /// The input variable that would receive u + d (default: the FMU's first real input).
    pub input: Option<String>,
    /// The output variable read as y (default: the FMU's first real output).
    pub output: Option<String>,
    /// A real parameter's start value, `NAME=VALUE` (repeatable).
    pub params: Vec<String>,
    /// Run an FMU that declares events as if it had none (the topology's `events = "ignore"`).
    pub ignore_events: bool,
    /// Seconds that loading, instantiating, initializing and one stage may take together: the
    /// FMU runs in a child process, which is killed after this (a constructor that hangs).
    pub timeout: f64,
    /// Internal: this process is the child that loads the FMU.
    pub loader: bool,
}

/// `coordinator check-fmu FILE`: the archive and its description are read here; loading
/// the FMU's code and calling it happens in a child process (this executable with
/// `--loader`), so that an FMU that crashes or hangs is reported, not fatal, and the
/// directory it is extracted to is removed whatever became of the child.
pub fn main(args: CheckFmuOptions) -> Result<Outcome, CheckFmuError> {
    let (params, found) = prepare(&args)?;
    if args.loader {
        return evaluate(&params, &found);
    }
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        return Err(CheckFmuError::Timeout {
            value: args.timeout,
        });
    }
    in_child(&args, &params, &found)
}

/// Runs `check-fmu --loader` on the same arguments and reports what became of it.
fn in_child(
    args: &CheckFmuOptions,
    params: &FmuPlantParams,
    found: &Inspection,
) -> Result<Outcome, CheckFmuError> {
    use std::io::Read;
    use std::os::unix::fs::PermissionsExt;
    use std::os::unix::process::CommandExt;
    let path = &params.path;
    let extract = tempfile::Builder::new()
        .prefix("cosync-check-fmu-")
        .permissions(std::fs::Permissions::from_mode(0o700))
        .tempdir()
        .map_err(|error| CheckFmuError::Loader {
            step: "creating a temporary directory",
            error,
        })?;
    let exe = std::env::current_exe().map_err(|error| CheckFmuError::Loader {
        step: "locating the coordinator",
        error,
    })?;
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
        .env(cosync_runner::spawn::FMU_EXTRACT_DIR_ENV, extract.path())
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .process_group(0)
        .spawn()
        .map_err(|error| CheckFmuError::Loader {
            step: "starting the FMU loader",
            error,
        })?;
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
        Err(CheckFmuError::Fails {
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
            cosync_runner::spawn::describe_status(s)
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
fn prepare(args: &CheckFmuOptions) -> Result<(FmuPlantParams, Inspection), CheckFmuError> {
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
        x0_uniform: None,
    };
    let kind = cosync_fmu::kind_of(&params)?;
    if kind == cosync_fmu::Kind::CoSimulation {
        return Err(CheckFmuError::CoSimulation { path });
    }
    let found = cosync_fmu::inspect(&params, None)?;
    Ok((params, found))
}

/// Loads the FMU in this process, evaluates one stage and reports (the `--loader` child).
fn evaluate(params: &FmuPlantParams, found: &Inspection) -> Result<Outcome, CheckFmuError> {
    let path = &params.path;
    let mut out = format!("{}\n", describe(found, path));
    let plant = FmuPlant::load(params, None, "check-fmu", 0.0)?;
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
        "pass: runs as `{}`\n",
        suggested_line(&found.description, params)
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
