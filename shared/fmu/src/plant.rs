//! [`FmuPlant`]: a Model Exchange FMU as a [`PlantModel`].

use std::cell::RefCell;
use std::path::Path;
use std::rc::Rc;

use cosync_core::element::{DiscreteStateError, EventError, PlantModel};
use cosync_core::topology::FmuPlantParams;

use crate::description::{Kind, ModelDescription};
use crate::ffi::{Instance, Instantiate, Status};
use crate::{Archive, FmuError, PLATFORM, PLATFORM_FMI2};

/// What [`inspect`] found: everything knowable without loading the binary.
#[derive(Clone, Debug)]
pub struct Inspection {
    pub description: ModelDescription,
    /// `binaries/x86_64-linux/<identifier>.so`.
    pub binary: String,
    /// The kind cosync would run.
    pub kind: Kind,
    pub state_names: Vec<String>,
    /// The value references of `input`, `disturbance` and `output`, in channel order (one
    /// each for q = 1, q each for q outputs).
    pub input_vr: Vec<u32>,
    pub disturbance_vr: Option<Vec<u32>>,
    pub output_vr: Vec<u32>,
    pub parameter_vrs: Vec<(u32, f64)>,
}

pub(crate) fn md_of(archive: &Archive) -> Result<ModelDescription, FmuError> {
    let path = archive.path().to_string();
    let bytes = archive
        .read("modelDescription.xml")
        .ok_or_else(|| FmuError::NoDescription { path: path.clone() })??;
    let text = String::from_utf8(bytes).map_err(|_| FmuError::Description {
        path: path.clone(),
        why: "not UTF-8".into(),
    })?;
    ModelDescription::parse(&path, &text)
}

/// Reads the FMU of `params` and checks it against them: archive, modelDescription.xml,
/// version, kind, the binary for this platform, the `input`/`output`/`disturbance` variables
/// and their causality, the parameters, events, the state count against `x0`.
pub fn inspect(params: &FmuPlantParams, x0: Option<&[f64]>) -> Result<Inspection, FmuError> {
    let archive = Archive::open(Path::new(&params.path))?;
    inspect_archive(&archive, params, x0)
}

fn inspect_archive(
    archive: &Archive,
    params: &FmuPlantParams,
    x0: Option<&[f64]>,
) -> Result<Inspection, FmuError> {
    inspect_archive_kind(archive, params, x0, Kind::ModelExchange)
}

/// [`inspect`] as the kind the FMU runs as ([`kind_of`]).
pub fn inspect_as_run(params: &FmuPlantParams, x0: Option<&[f64]>) -> Result<Inspection, FmuError> {
    let kind = kind_of(params)?;
    let archive = Archive::open(Path::new(&params.path))?;
    inspect_archive_kind(&archive, params, x0, kind)
}

/// The kind an FMU runs as: Model Exchange when it has it, else Co-Simulation.
pub fn kind_of(params: &FmuPlantParams) -> Result<Kind, FmuError> {
    let archive = Archive::open(Path::new(&params.path))?;
    let md = md_of(&archive)?;
    Ok(
        if md.model_exchange.is_none() && md.co_simulation.is_some() {
            Kind::CoSimulation
        } else {
            Kind::ModelExchange
        },
    )
}

/// The kind `want` of `md` (Model Exchange, else Co-Simulation when the FMU has only that and
/// `want` is Co-Simulation) and the binary for this platform in `archive`.
pub(crate) fn kind_and_binary(
    archive: &Archive,
    md: &ModelDescription,
    want: Kind,
) -> Result<(Kind, String), FmuError> {
    let path = archive.path().to_string();
    let (kind, identifier) = match (&md.model_exchange, &md.co_simulation) {
        (Some(id), _) if want == Kind::ModelExchange => (Kind::ModelExchange, id.clone()),
        (_, Some(id)) if want == Kind::CoSimulation => (Kind::CoSimulation, id.clone()),
        (_, Some(_)) => {
            return Err(FmuError::UnsupportedKind {
                path,
                why: "a Co-Simulation-only FMU where Model Exchange is needed".into(),
            });
        }
        (Some(_), None) => {
            return Err(FmuError::UnsupportedKind {
                path,
                why: "a Model-Exchange-only FMU where Co-Simulation is needed".into(),
            });
        }
        (None, None) => {
            return Err(FmuError::UnsupportedKind {
                path,
                why: format!(
                    "FMU kind {} is not supported (cosync runs Model Exchange FMUs)",
                    if md.other_kinds.is_empty() {
                        "none".to_string()
                    } else {
                        md.other_kinds.join(", ")
                    }
                ),
            });
        }
    };
    // FMI 2.0 names the platform `linux64`, FMI 3.0 `x86_64-linux`; either is accepted.
    let platforms = match md.version {
        crate::FmiVersion::V2 => [PLATFORM_FMI2, PLATFORM],
        crate::FmiVersion::V3 => [PLATFORM, PLATFORM_FMI2],
    };
    let binary = platforms
        .iter()
        .map(|p| format!("binaries/{p}/{identifier}.so"))
        .find(|b| archive.contains(b))
        .unwrap_or_else(|| format!("binaries/{}/{identifier}.so", platforms[0]));
    if !archive.contains(&binary) {
        let found: Vec<&str> = archive
            .names()
            .filter(|n| n.starts_with("binaries/") && !n.ends_with('/'))
            .collect();
        return Err(FmuError::NoBinary {
            path,
            platform: platforms[0],
            identifier,
            found: if found.is_empty() {
                "no binaries".into()
            } else {
                found.join(", ")
            },
        });
    }
    Ok((kind, binary))
}

/// [`inspect`] for the kind `want` (Model Exchange, else Co-Simulation when the FMU has only
/// that and `want` is Co-Simulation).
pub(crate) fn inspect_archive_kind(
    archive: &Archive,
    params: &FmuPlantParams,
    x0: Option<&[f64]>,
    want: Kind,
) -> Result<Inspection, FmuError> {
    let path = archive.path().to_string();
    let md = md_of(archive)?;
    let (kind, binary) = kind_and_binary(archive, &md, want)?;
    let var = |name: &str, key: &str, causality: &[&str]| -> Result<u32, FmuError> {
        let Some(v) = md.variable(name) else {
            let mut candidates: Vec<&str> = md
                .variables
                .iter()
                .filter(|v| causality.contains(&v.causality.as_str()))
                .map(|v| v.name.as_str())
                .collect();
            candidates.truncate(10);
            return Err(FmuError::Variable {
                path: path.clone(),
                why: format!(
                    "`{key} = \"{name}\"`: the FMU has no variable `{name}` (its {} variables: {})",
                    causality.join("/"),
                    if candidates.is_empty() {
                        "none".to_string()
                    } else {
                        candidates.join(", ")
                    }
                ),
            });
        };
        if !causality.contains(&v.causality.as_str()) {
            return Err(FmuError::Variable {
                path: path.clone(),
                why: format!(
                    "`{key} = \"{name}\"`: variable `{name}` has causality \"{}\", expected \"{}\"",
                    v.causality,
                    causality.join("\" or \"")
                ),
            });
        }
        if !v.is_real() {
            return Err(FmuError::Variable {
                path: path.clone(),
                why: format!(
                    "`{key} = \"{name}\"`: variable `{name}` is {}, expected a real (Real/Float64) variable",
                    v.type_name
                ),
            });
        }
        Ok(v.value_reference)
    };
    let vars = |names: &[String], key: &str, causality: &[&str]| -> Result<Vec<u32>, FmuError> {
        names.iter().map(|n| var(n, key, causality)).collect()
    };
    let input_vr = vars(&params.input, "input", &["input"])?;
    let disturbance_vr = match &params.disturbance {
        Some(d) => Some(vars(d, "disturbance", &["input"])?),
        None => None,
    };
    let output_vr = vars(&params.output, "output", &["output"])?;
    if kind == Kind::CoSimulation && output_vr.len() > 1 {
        return Err(FmuError::UnsupportedKind {
            path,
            why: format!(
                "a Co-Simulation FMU with q = {} outputs: cosync runs Co-Simulation FMUs with one output only (use a Model Exchange FMU for q > 1)",
                output_vr.len()
            ),
        });
    }
    let parameter_vrs = params
        .parameters
        .iter()
        .map(|(k, x)| Ok((var(k, &format!("parameters.{k}"), &["parameter"])?, *x)))
        .collect::<Result<Vec<_>, FmuError>>()?;
    if params.x0_uniform.is_some() && x0.is_none() {
        return Err(FmuError::UndrawnStates { path });
    }
    if let Some(x0) = x0
        && x0.len() != md.states.len()
    {
        return Err(FmuError::StateCount {
            path,
            states: md.states.len(),
            values: x0.len(),
        });
    }
    let state_names = md
        .states
        .iter()
        .map(|&(s, _)| md.variables[s].name.clone())
        .collect();
    Ok(Inspection {
        description: md,
        binary,
        kind,
        state_names,
        input_vr,
        disturbance_vr,
        output_vr,
        parameter_vrs,
    })
}

/// An FMU call that failed during a stage: the function, its status and the time set.
#[derive(Clone, Debug, PartialEq)]
pub struct StageFault {
    pub function: &'static str,
    pub status: Status,
    pub t: f64,
}

impl std::fmt::Display for StageFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} returned {} at t = {}",
            self.function, self.status, self.t
        )
    }
}

/// An FMU extracted to a temporary directory, instantiated and given its parameters: where
/// loading either kind starts. Drop `dir` once the FMU is initialized (the binary stays
/// mapped), so that nothing is left behind even if the FMU later crashes the process.
pub(crate) struct Loaded {
    pub instance: Instance,
    pub dir: tempfile::TempDir,
    /// The archive's path, for messages.
    pub path: String,
}

/// The environment variable naming the directory FMUs are extracted in. The coordinator
/// sets it to a directory of the run that it removes on every path — also when the FMU hangs
/// in its constructor or crashes the process before its own clean-up could run.
pub const EXTRACT_DIR_ENV: &str = "COSYNC_FMU_EXTRACT_DIR";

/// A new owner-only (0700, whatever the umask) directory for one extracted FMU, in
/// [`EXTRACT_DIR_ENV`] when set, else in the system's temporary directory.
fn extraction_dir() -> std::io::Result<tempfile::TempDir> {
    use std::os::unix::fs::PermissionsExt;
    let mut builder = tempfile::Builder::new();
    builder
        .prefix("cosync-fmu-")
        .permissions(std::fs::Permissions::from_mode(0o700));
    match std::env::var_os(EXTRACT_DIR_ENV) {
        Some(root) => builder.tempdir_in(root),
        None => builder.tempdir(),
    }
}

/// Extracts `archive`, instantiates its binary as `kind` and sets `found`'s parameters.
pub(crate) fn instantiate(
    archive: &Archive,
    found: &Inspection,
    kind: Kind,
    instance_name: &str,
) -> Result<Loaded, FmuError> {
    let path = archive.path().to_string();
    let dir = extraction_dir().map_err(|source| FmuError::Extract {
        path: path.clone(),
        source,
    })?;
    archive.extract(dir.path())?;
    let resources = format!("file://{}/resources/", dir.path().display());
    let mut instance = Instantiate {
        binary: &dir.path().join(&found.binary),
        version: found.description.version,
        kind,
        instance_name,
        token: &found.description.token,
        resources: &resources,
        serialize_state: found.description.can_serialize_state && kind == Kind::ModelExchange,
    }
    .run()
    .map_err(|source| FmuError::Load {
        path: path.clone(),
        source,
    })?;
    let (vrs, values): (Vec<u32>, Vec<f64>) = found.parameter_vrs.iter().copied().unzip();
    if !vrs.is_empty() {
        instance
            .set_real(&vrs, &values)
            .map_err(call_failed(&path, "setting parameters"))?;
    }
    Ok(Loaded {
        instance,
        dir,
        path,
    })
}

/// The error of a failed FMU call made `when` (e.g. "during initialization").
pub(crate) fn call_failed(
    path: &str,
    when: &str,
) -> impl FnOnce((&'static str, Status)) -> FmuError + use<> {
    let (path, when) = (path.to_string(), when.to_string());
    move |(function, status)| FmuError::Call {
        path,
        function,
        status,
        when,
    }
}

/// A Model Exchange FMU as a node plant.
pub struct FmuPlant {
    instance: RefCell<Instance>,
    state_names: Vec<String>,
    initial: Vec<f64>,
    /// The input value references, then the disturbance ones when given.
    input: Vec<u32>,
    output: Vec<u32>,
    /// Whether `disturbance` variables are given (then `input` holds 2 q references).
    separate: bool,
    /// `u + d` or `(u, d)` of a q > 1 stage, so that the stage allocates nothing.
    values: RefCell<Vec<f64>>,
    /// The time of the last stage set, for [`PlantModel::output`] (which has no `t`).
    t: RefCell<f64>,
    fault: Rc<RefCell<Option<StageFault>>>,
    /// The FMU defined a time event after initialization, declares event indicators or needs
    /// completedIntegratorStep (and events are not ignored).
    has_events: bool,
    /// Its next time event, from initialization or the last event update.
    next_event: RefCell<Option<f64>>,
    /// Its event indicators at the committed state (None until the first attempt reads them)
    /// and at the last attempt's end.
    z_start: RefCell<Option<Vec<f64>>>,
    z_end: RefCell<Vec<f64>>,
    /// The FMU needs `completedIntegratorStep` after every accepted step (and events are not
    /// ignored): it may ask for a step event there.
    step_events: bool,
    /// The nominals of the continuous states, read at initialization and after every event
    /// that says they changed; `None` while all are 1.
    nominals: RefCell<Option<Vec<f64>>>,
    /// The archive's path, for messages.
    path: String,
    /// The FMI version, for the capability named when the FMU cannot serialise its state.
    version: crate::FmiVersion,
}

/// `nominal` unless every value is 1 (the norm without nominals, bit for bit), or the index
/// and value of the first that is not a positive finite number.
pub(crate) fn nominals_of(nominal: Vec<f64>) -> Result<Option<Vec<f64>>, (usize, f64)> {
    if let Some((i, &v)) = (nominal.iter().enumerate()).find(|(_, v)| !(v.is_finite() && **v > 0.0))
    {
        return Err((i, v));
    }
    Ok(nominal.iter().any(|&v| v != 1.0).then_some(nominal))
}

impl FmuPlant {
    /// Loads, instantiates and initializes the FMU of `params` as `instance_name` at `t0`.
    /// The archive is extracted to a temporary directory that is removed again once the FMU
    /// is initialized (the loaded binary stays mapped), so nothing is left behind even if the
    /// FMU later crashes the process.
    pub fn load(
        params: &FmuPlantParams,
        x0: Option<&[f64]>,
        instance_name: &str,
        t0: f64,
    ) -> Result<Self, FmuError> {
        let archive = Archive::open(Path::new(&params.path))?;
        let found = inspect_archive(&archive, params, x0)?;
        let Loaded {
            mut instance,
            dir,
            path,
        } = instantiate(&archive, &found, found.kind, instance_name)?;
        let call = |when: &str| call_failed(&path, when);
        let discrete = instance
            .initialize(t0)
            .map_err(call("during initialization"))?;
        // Time events are handled unless the topology says to ignore them; an FMU that
        // defines none after initialization never has one (FMI defines them only there and
        // in event updates).
        let next_event =
            (discrete.next_event_time).filter(|t| t.is_finite() && !params.ignore_events);
        let indicators = if params.ignore_events {
            0
        } else {
            found.description.event_indicators
        };
        let mut initial = vec![0.0; found.state_names.len()];
        instance
            .get_states(&mut initial)
            .map_err(call("reading the initial states"))?;
        let mut nominal = vec![1.0; initial.len()];
        if !nominal.is_empty() {
            instance
                .get_nominals(&mut nominal)
                .map_err(call("reading the nominals of the continuous states"))?;
        }
        let nominals = nominals_of(nominal).map_err(|(state, value)| FmuError::Nominal {
            path: path.clone(),
            state: state + 1,
            name: found.state_names[state].clone(),
            value,
        })?;
        let step_events = found.description.needs_completed_step && !params.ignore_events;
        drop(dir);
        let separate = found.disturbance_vr.is_some();
        let mut input = found.input_vr;
        input.extend(found.disturbance_vr.into_iter().flatten());
        Ok(Self {
            instance: RefCell::new(instance),
            state_names: found.state_names,
            initial,
            values: RefCell::new(vec![0.0; input.len()]),
            input,
            output: found.output_vr,
            separate,
            t: RefCell::new(t0),
            fault: Rc::new(RefCell::new(None)),
            has_events: next_event.is_some() || indicators > 0 || step_events,
            step_events,
            nominals: RefCell::new(nominals),
            z_start: RefCell::new(None),
            z_end: RefCell::new(vec![0.0; indicators]),
            next_event: RefCell::new(next_event),
            path,
            version: found.description.version,
        })
    }

    /// Where the first failed FMU call of a stage is kept (the stage then gets NaN values,
    /// which stop the run naming the participant, step, stage and t).
    pub fn fault(&self) -> Rc<RefCell<Option<StageFault>>> {
        Rc::clone(&self.fault)
    }

    /// The error of a failed FMU call in event handling: it stops the run naming the model.
    fn event_call_failed(&self, (function, status): (&'static str, Status)) -> EventError {
        EventError::Call {
            model: self.path.clone(),
            function,
            status: status.to_string(),
        }
    }

    fn record(&self, t: f64, (function, status): (&'static str, Status)) {
        let mut slot = self.fault.borrow_mut();
        if slot.is_none() {
            *slot = Some(StageFault {
                function,
                status,
                t,
            });
        }
    }
}

impl FmuPlant {
    fn state_call_failed(&self, (function, status): (&'static str, Status)) -> DiscreteStateError {
        DiscreteStateError::Call {
            model: self.path.clone(),
            function,
            status: status.to_string(),
        }
    }
}

impl PlantModel for FmuPlant {
    /// The FMU's serialised state and what cosync keeps beside it (the next time event, the
    /// indicators at the step's start, the nominals, the time): [`crate::state`].
    fn discrete_state(&self) -> Result<Option<Vec<u8>>, DiscreteStateError> {
        if !self.has_events {
            return Ok(None);
        }
        let mut inst = self.instance.borrow_mut();
        if !inst.can_serialize_state() {
            return Err(DiscreteStateError::Unsupported {
                model: self.path.clone(),
                missing: crate::description::state_capability(self.version),
            });
        }
        let fmu = inst
            .serialize_state()
            .map_err(|e| self.state_call_failed(e))?;
        Ok(Some(
            crate::state::Saved {
                t: *self.t.borrow(),
                next_event: *self.next_event.borrow(),
                z_start: self.z_start.borrow().clone(),
                nominals: self.nominals.borrow().clone(),
                fmu,
            }
            .encode(),
        ))
    }

    fn restore_discrete_state(&self, bytes: &[u8]) -> Result<(), DiscreteStateError> {
        let mut inst = self.instance.borrow_mut();
        if !self.has_events {
            return Err(DiscreteStateError::None);
        }
        if !inst.can_serialize_state() {
            return Err(DiscreteStateError::Unsupported {
                model: self.path.clone(),
                missing: crate::description::state_capability(self.version),
            });
        }
        let saved =
            crate::state::Saved::decode(bytes).map_err(|why| DiscreteStateError::Malformed {
                model: self.path.clone(),
                why,
            })?;
        if saved
            .z_start
            .as_ref()
            .is_some_and(|z| z.len() != self.z_end.borrow().len())
            || saved
                .nominals
                .as_ref()
                .is_some_and(|n| n.len() != self.initial.len())
        {
            return Err(DiscreteStateError::Malformed {
                model: self.path.clone(),
                why: "its indicators or nominals have another length",
            });
        }
        inst.deserialize_state(&saved.fmu)
            .map_err(|e| self.state_call_failed(e))?;
        *self.t.borrow_mut() = saved.t;
        *self.next_event.borrow_mut() = saved.next_event;
        *self.z_start.borrow_mut() = saved.z_start;
        *self.nominals.borrow_mut() = saved.nominals;
        Ok(())
    }

    fn has_events(&self) -> bool {
        self.has_events
    }

    fn next_event_time(&self) -> Option<f64> {
        *self.next_event.borrow()
    }

    /// Event mode at `t` on the step's end state `x` (the inputs are the last stage's): the
    /// FMU's event iteration, then its continuous states read back if it changed them, and
    /// its next time event kept.
    fn event(&self, t: f64, x: &mut [f64]) -> Result<(), EventError> {
        *self.t.borrow_mut() = t;
        let mut inst = self.instance.borrow_mut();
        let failed = |call| self.event_call_failed(call);
        inst.set_time_and_states(t, x).map_err(failed)?;
        let d = inst.event_update().map_err(failed)?;
        if d.terminate {
            return Err(EventError::Terminate {
                model: self.path.clone(),
                t,
            });
        }
        if d.values_changed {
            inst.get_states(x).map_err(failed)?;
        }
        if d.nominals_changed && !x.is_empty() {
            let mut nominal = vec![1.0; x.len()];
            inst.get_nominals(&mut nominal).map_err(failed)?;
            *self.nominals.borrow_mut() =
                nominals_of(nominal).map_err(|(state, value)| EventError::Nominal {
                    model: self.path.clone(),
                    state: state + 1,
                    value,
                    t,
                })?;
        }
        *self.next_event.borrow_mut() = d.next_event_time.filter(|e| e.is_finite());
        // The indicators after the event are the next step's start.
        let mut z = self.z_end.borrow_mut();
        if !z.is_empty() {
            inst.set_time_and_states(t, x).map_err(failed)?;
            inst.get_event_indicators(&mut z).map_err(failed)?;
            *self.z_start.borrow_mut() = Some(z.clone());
        }
        Ok(())
    }

    /// The earliest linear estimate `t0 + (t1 − t0)·z0/(z0 − z1)` over the indicators whose
    /// sign (z > 0 or not) differs between the attempt's start and its end.
    fn crossing(
        &self,
        t0: f64,
        x0: &[f64],
        t1: f64,
        x1: &[f64],
    ) -> Result<Option<f64>, EventError> {
        let mut z1 = self.z_end.borrow_mut();
        if z1.is_empty() {
            return Ok(None);
        }
        let mut inst = self.instance.borrow_mut();
        let failed = |call| self.event_call_failed(call);
        let mut start = self.z_start.borrow_mut();
        if start.is_none() {
            let mut z0 = vec![0.0; z1.len()];
            inst.set_time_and_states(t0, x0).map_err(failed)?;
            inst.get_event_indicators(&mut z0).map_err(failed)?;
            *start = Some(z0);
        }
        inst.set_time_and_states(t1, x1).map_err(failed)?;
        inst.get_event_indicators(&mut z1).map_err(failed)?;
        let z0 = start.as_deref().unwrap_or_default();
        let mut earliest: Option<f64> = None;
        for (&a, &b) in z0.iter().zip(z1.iter()) {
            if (a > 0.0) != (b > 0.0) {
                let at = t0 + (t1 - t0) * (a / (a - b)).clamp(0.0, 1.0);
                earliest = Some(earliest.map_or(at, |e| e.min(at)));
            }
        }
        Ok(earliest)
    }

    fn accepted(&self) {
        let z1 = self.z_end.borrow();
        if !z1.is_empty() {
            *self.z_start.borrow_mut() = Some(z1.clone());
        }
    }

    /// `completedIntegratorStep` at the accepted step's end `(t, x)` when the FMU needs it:
    /// its enterEventMode is a step event at `t`.
    fn step_completed(&self, t: f64, x: &[f64]) -> Result<bool, EventError> {
        if !self.step_events {
            return Ok(false);
        }
        *self.t.borrow_mut() = t;
        let mut inst = self.instance.borrow_mut();
        let failed = |call| self.event_call_failed(call);
        inst.set_time_and_states(t, x).map_err(failed)?;
        let (enter, terminate) = inst.completed_integrator_step().map_err(failed)?;
        if terminate {
            return Err(EventError::Terminate {
                model: self.path.clone(),
                t,
            });
        }
        Ok(enter)
    }

    fn nominals(&self) -> Option<Vec<f64>> {
        self.nominals.borrow().clone()
    }

    fn state_names(&self) -> Vec<String> {
        self.state_names.clone()
    }

    fn initial_state(&self) -> Vec<f64> {
        self.initial.clone()
    }

    fn output(&self, x: &[f64]) -> f64 {
        let t = *self.t.borrow();
        let mut inst = self.instance.borrow_mut();
        let mut y = [f64::NAN];
        let read = inst
            .set_time_and_states(t, x)
            .and_then(|()| inst.get_real(&self.output, &mut y));
        if let Err(e) = read {
            drop(inst);
            self.record(t, e);
            return f64::NAN;
        }
        y[0]
    }

    fn derivative(&self, t: f64, x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
        *self.t.borrow_mut() = t;
        let mut inst = self.instance.borrow_mut();
        // With a separate disturbance variable the FMU adds `u` and `d` itself (in the
        // built-in plants' order); otherwise its input receives `u + d`.
        let values = [u + d, d];
        let (values, one) = if self.input.len() == 2 {
            ([u, d], 2)
        } else {
            (values, 1)
        };
        let r = inst
            .set_time_and_states(t, x)
            .and_then(|()| inst.set_real(&self.input, &values[..one]))
            .and_then(|()| inst.get_derivatives(dx));
        if let Err(e) = r {
            drop(inst);
            self.record(t, e);
            dx.fill(f64::NAN);
        }
    }

    fn outputs(&self) -> usize {
        self.output.len()
    }

    fn output_q(&self, x: &[f64], y: &mut [f64]) {
        if self.output.len() == 1 {
            y[0] = self.output(x);
            return;
        }
        let t = *self.t.borrow();
        let mut inst = self.instance.borrow_mut();
        let read = inst
            .set_time_and_states(t, x)
            .and_then(|()| inst.get_real(&self.output, y));
        if let Err(e) = read {
            drop(inst);
            self.record(t, e);
            y.fill(f64::NAN);
        }
    }

    fn derivative_q(&self, t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        let q = self.output.len();
        if q == 1 {
            self.derivative(t, x, u[0], d[0], dx);
            return;
        }
        *self.t.borrow_mut() = t;
        // As for q = 1: separate disturbance variables receive d, else input c gets u_c + d_c.
        let mut values = self.values.borrow_mut();
        if self.separate {
            values[..q].copy_from_slice(u);
            values[q..].copy_from_slice(d);
        } else {
            for (v, (u, d)) in values.iter_mut().zip(u.iter().zip(d)) {
                *v = u + d;
            }
        }
        let mut inst = self.instance.borrow_mut();
        let r = inst
            .set_time_and_states(t, x)
            .and_then(|()| inst.set_real(&self.input, &values))
            .and_then(|()| inst.get_derivatives(dx));
        if let Err(e) = r {
            drop(inst);
            self.record(t, e);
            dx.fill(f64::NAN);
        }
    }
}
