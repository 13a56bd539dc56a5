//! The FMI C API: **the only module with `unsafe`** in cosync-fmu (tests/invariants.rs checks
//! it). It loads an FMU's shared library, resolves the functions cosync calls (FMI 2.0 and
//! 3.0, Model Exchange and Co-Simulation) and wraps each in a safe method of [`Instance`]
//! that checks lengths and turns the returned status into a `Result`. The declarations are
//! written here from the standards' C signatures (fmi2Functions.h, fmi3Functions.h): a
//! dozen functions, which is why no bindgen-generated crate is used (docs/fmi.md).

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::Path;

use crate::description::{FmiVersion, Kind};

/// An FMI status other than OK and Warning (both versions number them alike).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Status(pub c_int);

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self.0 {
            2 => "Discard",
            3 => "Error",
            4 => "Fatal",
            5 => "Pending",
            _ => "an unknown status",
        })
    }
}

fn check(status: c_int) -> Result<(), Status> {
    if status == 0 || status == 1 {
        Ok(())
    } else {
        Err(Status(status))
    }
}

/// Why a library or instance could not be made.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("cannot load {path}: {source}")]
    Open {
        path: String,
        source: libloading::Error,
    },
    #[error("{path} does not export {symbol}")]
    Symbol { path: String, symbol: String },
    #[error("{function} returned NULL (the FMU refused to instantiate)")]
    Instantiate { function: &'static str },
    #[error("a string for the FMU contains a NUL byte")]
    Nul,
}

type Fmi2Component = *mut c_void;

#[repr(C)]
struct Fmi2Callbacks {
    logger: extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char),
    allocate: extern "C" fn(usize, usize) -> *mut c_void,
    free: extern "C" fn(*mut c_void),
    step_finished: *const c_void,
    environment: *mut c_void,
}

#[repr(C)]
#[derive(Default)]
struct Fmi2EventInfo {
    new_discrete_states_needed: c_int,
    terminate_simulation: c_int,
    nominals_changed: c_int,
    values_changed: c_int,
    next_event_time_defined: c_int,
    next_event_time: f64,
}

unsafe extern "C" {
    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

// The FMI 2.0 logger is variadic in C; cosync ignores its messages, and on x86-64 System V a
// non-variadic callee reading none of the variadic arguments is called correctly.
extern "C" fn fmi2_logger(
    _env: *mut c_void,
    _name: *const c_char,
    _status: c_int,
    _category: *const c_char,
    _message: *const c_char,
) {
}
extern "C" fn fmi2_allocate(n: usize, size: usize) -> *mut c_void {
    // SAFETY: calloc has no preconditions; the FMU owns (and frees) what it returns.
    unsafe { calloc(n, size) }
}
extern "C" fn fmi2_free(p: *mut c_void) {
    // SAFETY: `p` was returned by fmi2_allocate (the FMI contract of freeMemory) or is NULL.
    unsafe { free(p) }
}
extern "C" fn fmi3_log(
    _env: *mut c_void,
    _status: c_int,
    _category: *const c_char,
    _m: *const c_char,
) {
}

macro_rules! functions {
    ($name:ident { $($field:ident : $sym:literal : fn($($arg:ty),*) $(-> $ret:ty)?;)* }) => {
        #[allow(non_snake_case)]
        struct $name {
            $($field: unsafe extern "C" fn($($arg),*) $(-> $ret)?,)*
        }
        impl $name {
            fn load(lib: &libloading::Library, path: &str) -> Result<Self, LoadError> {
                Ok(Self {
                    $($field: {
                        // SAFETY: the FMI standard fixes this symbol's C signature, which the
                        // field's type spells out.
                        let f = unsafe { lib.get::<unsafe extern "C" fn($($arg),*) $(-> $ret)?>($sym) };
                        *f.map_err(|_| LoadError::Symbol {
                            path: path.to_string(),
                            symbol: String::from_utf8_lossy(&$sym[..$sym.len() - 1]).into_owned(),
                        })?
                    },)*
                })
            }
        }
    };
}

functions!(Fmi2Common {
    instantiate: b"fmi2Instantiate\0": fn(*const c_char, c_int, *const c_char, *const c_char, *const Fmi2Callbacks, c_int, c_int) -> Fmi2Component;
    free_instance: b"fmi2FreeInstance\0": fn(Fmi2Component);
    setup_experiment: b"fmi2SetupExperiment\0": fn(Fmi2Component, c_int, f64, f64, c_int, f64) -> c_int;
    enter_initialization: b"fmi2EnterInitializationMode\0": fn(Fmi2Component) -> c_int;
    exit_initialization: b"fmi2ExitInitializationMode\0": fn(Fmi2Component) -> c_int;
    terminate: b"fmi2Terminate\0": fn(Fmi2Component) -> c_int;
    get_real: b"fmi2GetReal\0": fn(Fmi2Component, *const u32, usize, *mut f64) -> c_int;
    set_real: b"fmi2SetReal\0": fn(Fmi2Component, *const u32, usize, *const f64) -> c_int;
    get_version: b"fmi2GetVersion\0": fn() -> *const c_char;
});

functions!(Fmi2Me {
    enter_event_mode: b"fmi2EnterEventMode\0": fn(Fmi2Component) -> c_int;
    get_event_indicators: b"fmi2GetEventIndicators\0": fn(Fmi2Component, *mut f64, usize) -> c_int;
    new_discrete_states: b"fmi2NewDiscreteStates\0": fn(Fmi2Component, *mut Fmi2EventInfo) -> c_int;
    enter_continuous_time_mode: b"fmi2EnterContinuousTimeMode\0": fn(Fmi2Component) -> c_int;
    set_time: b"fmi2SetTime\0": fn(Fmi2Component, f64) -> c_int;
    set_continuous_states: b"fmi2SetContinuousStates\0": fn(Fmi2Component, *const f64, usize) -> c_int;
    get_derivatives: b"fmi2GetDerivatives\0": fn(Fmi2Component, *mut f64, usize) -> c_int;
    get_continuous_states: b"fmi2GetContinuousStates\0": fn(Fmi2Component, *mut f64, usize) -> c_int;
    completed_integrator_step: b"fmi2CompletedIntegratorStep\0": fn(Fmi2Component, c_int, *mut c_int, *mut c_int) -> c_int;
    get_nominals: b"fmi2GetNominalsOfContinuousStates\0": fn(Fmi2Component, *mut f64, usize) -> c_int;
});

functions!(Fmi2Cs {
    do_step: b"fmi2DoStep\0": fn(Fmi2Component, f64, f64, c_int) -> c_int;
});

// The FMU state functions: optional, loaded only for an FMU that declares them
// (`canGetAndSetFMUstate` and `canSerializeFMUstate`).
functions!(Fmi2State {
    get_state: b"fmi2GetFMUstate\0": fn(Fmi2Component, *mut *mut c_void) -> c_int;
    set_state: b"fmi2SetFMUstate\0": fn(Fmi2Component, *mut c_void) -> c_int;
    free_state: b"fmi2FreeFMUstate\0": fn(Fmi2Component, *mut *mut c_void) -> c_int;
    serialized_size: b"fmi2SerializedFMUstateSize\0": fn(Fmi2Component, *mut c_void, *mut usize) -> c_int;
    serialize: b"fmi2SerializeFMUstate\0": fn(Fmi2Component, *mut c_void, *mut u8, usize) -> c_int;
    deserialize: b"fmi2DeSerializeFMUstate\0": fn(Fmi2Component, *const u8, usize, *mut *mut c_void) -> c_int;
});

functions!(Fmi3State {
    get_state: b"fmi3GetFMUState\0": fn(*mut c_void, *mut *mut c_void) -> c_int;
    set_state: b"fmi3SetFMUState\0": fn(*mut c_void, *mut c_void) -> c_int;
    free_state: b"fmi3FreeFMUState\0": fn(*mut c_void, *mut *mut c_void) -> c_int;
    serialized_size: b"fmi3SerializedFMUStateSize\0": fn(*mut c_void, *mut c_void, *mut usize) -> c_int;
    serialize: b"fmi3SerializeFMUState\0": fn(*mut c_void, *mut c_void, *mut u8, usize) -> c_int;
    deserialize: b"fmi3DeserializeFMUState\0": fn(*mut c_void, *const u8, usize, *mut *mut c_void) -> c_int;
});

/// The FMU state functions of either version (the same shapes), with their names for messages.
enum StateFns<'a> {
    V2(&'a Fmi2State),
    V3(&'a Fmi3State),
}

/// Largest serialised FMU state read (a guard against a size no state has).
pub const MAX_STATE_BYTES: usize = 1 << 30;

functions!(Fmi3Common {
    instantiate_me: b"fmi3InstantiateModelExchange\0": fn(*const c_char, *const c_char, *const c_char, bool, bool, *mut c_void, extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char)) -> *mut c_void;
    instantiate_cs: b"fmi3InstantiateCoSimulation\0": fn(*const c_char, *const c_char, *const c_char, bool, bool, bool, bool, *const u32, usize, *mut c_void, extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char), *const c_void) -> *mut c_void;
    free_instance: b"fmi3FreeInstance\0": fn(*mut c_void);
    enter_initialization: b"fmi3EnterInitializationMode\0": fn(*mut c_void, bool, f64, f64, bool, f64) -> c_int;
    exit_initialization: b"fmi3ExitInitializationMode\0": fn(*mut c_void) -> c_int;
    terminate: b"fmi3Terminate\0": fn(*mut c_void) -> c_int;
    get_float64: b"fmi3GetFloat64\0": fn(*mut c_void, *const u32, usize, *mut f64, usize) -> c_int;
    set_float64: b"fmi3SetFloat64\0": fn(*mut c_void, *const u32, usize, *const f64, usize) -> c_int;
    update_discrete_states: b"fmi3UpdateDiscreteStates\0": fn(*mut c_void, *mut bool, *mut bool, *mut bool, *mut bool, *mut bool, *mut f64) -> c_int;
    get_version: b"fmi3GetVersion\0": fn() -> *const c_char;
});

functions!(Fmi3Me {
    enter_event_mode: b"fmi3EnterEventMode\0": fn(*mut c_void) -> c_int;
    get_event_indicators: b"fmi3GetEventIndicators\0": fn(*mut c_void, *mut f64, usize) -> c_int;
    enter_continuous_time_mode: b"fmi3EnterContinuousTimeMode\0": fn(*mut c_void) -> c_int;
    set_time: b"fmi3SetTime\0": fn(*mut c_void, f64) -> c_int;
    set_continuous_states: b"fmi3SetContinuousStates\0": fn(*mut c_void, *const f64, usize) -> c_int;
    get_derivatives: b"fmi3GetContinuousStateDerivatives\0": fn(*mut c_void, *mut f64, usize) -> c_int;
    get_continuous_states: b"fmi3GetContinuousStates\0": fn(*mut c_void, *mut f64, usize) -> c_int;
    completed_integrator_step: b"fmi3CompletedIntegratorStep\0": fn(*mut c_void, bool, *mut bool, *mut bool) -> c_int;
    get_nominals: b"fmi3GetNominalsOfContinuousStates\0": fn(*mut c_void, *mut f64, usize) -> c_int;
});

functions!(Fmi3Cs {
    enter_step_mode: b"fmi3EnterStepMode\0": fn(*mut c_void) -> c_int;
    do_step: b"fmi3DoStep\0": fn(*mut c_void, f64, f64, bool, *mut bool, *mut bool, *mut bool, *mut f64) -> c_int;
});

enum Api {
    V2 {
        common: Fmi2Common,
        me: Option<Fmi2Me>,
        cs: Option<Fmi2Cs>,
        state: Option<Fmi2State>,
        _callbacks: Box<Fmi2Callbacks>,
    },
    V3 {
        common: Fmi3Common,
        me: Option<Fmi3Me>,
        cs: Option<Fmi3Cs>,
        state: Option<Fmi3State>,
    },
}

/// What an event iteration left: the next time event, whether the FMU asks to stop, and
/// whether it changed its continuous states (then they are read again).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Discrete {
    pub next_event_time: Option<f64>,
    pub terminate: bool,
    pub values_changed: bool,
    /// The nominals of the continuous states changed (then they are read again).
    pub nominals_changed: bool,
}

/// An event iteration that does not settle within this many updates is an error: the FMU
/// keeps asking for new discrete states at one time instant.
pub const MAX_EVENT_ITERATIONS: usize = 1000;

/// FMI 2.0's event iteration: `fmi2NewDiscreteStates` until no new discrete states are needed.
///
/// # Safety
/// `c` is a live Model Exchange component of `f`'s library, in event mode.
unsafe fn iterate2(f: &Fmi2Me, c: Fmi2Component) -> Result<Discrete, (Function, Status)> {
    let mut d = Discrete::default();
    for _ in 0..MAX_EVENT_ITERATIONS {
        let mut info = Fmi2EventInfo::default();
        // SAFETY: as the function's contract; `info` is a local.
        check(unsafe { (f.new_discrete_states)(c, &mut info) })
            .map_err(|s| ("fmi2NewDiscreteStates", s))?;
        d.values_changed |= info.values_changed != 0;
        d.nominals_changed |= info.nominals_changed != 0;
        d.terminate |= info.terminate_simulation != 0;
        d.next_event_time = (info.next_event_time_defined != 0).then_some(info.next_event_time);
        if info.new_discrete_states_needed == 0 || d.terminate {
            return Ok(d);
        }
    }
    Err(("fmi2NewDiscreteStates", Status(3)))
}

/// FMI 3.0's event iteration: `fmi3UpdateDiscreteStates` until no update is needed.
///
/// # Safety
/// `c` is a live Model Exchange instance of `f`'s library, in event mode.
unsafe fn iterate3(f: &Fmi3Common, c: *mut c_void) -> Result<Discrete, (Function, Status)> {
    let mut d = Discrete::default();
    for _ in 0..MAX_EVENT_ITERATIONS {
        let (mut needed, mut terminate, mut nominals, mut values, mut defined, mut next) =
            (false, false, false, false, false, 0.0);
        // SAFETY: as the function's contract; the out-pointers point at locals.
        check(unsafe {
            (f.update_discrete_states)(
                c,
                &mut needed,
                &mut terminate,
                &mut nominals,
                &mut values,
                &mut defined,
                &mut next,
            )
        })
        .map_err(|s| ("fmi3UpdateDiscreteStates", s))?;
        d.values_changed |= values;
        d.nominals_changed |= nominals;
        d.terminate |= terminate;
        d.next_event_time = defined.then_some(next);
        if !needed || d.terminate {
            return Ok(d);
        }
    }
    Err(("fmi3UpdateDiscreteStates", Status(3)))
}

/// One instantiated FMU. Freed (and its library unloaded) on drop.
pub struct Instance {
    api: Api,
    component: *mut c_void,
    kind: Kind,
    // Declared last: dropped after the instance is freed.
    _library: libloading::Library,
}

/// The shared library `binary` as an FMU of `version`, instantiated as `kind`.
pub struct Instantiate<'a> {
    pub binary: &'a Path,
    pub version: FmiVersion,
    pub kind: Kind,
    pub instance_name: &'a str,
    pub token: &'a str,
    /// `file://` URI of the extracted `resources/` directory.
    pub resources: &'a str,
    /// The description declares FMU state serialisation: its functions are loaded (and a
    /// missing one is a load error).
    pub serialize_state: bool,
}

impl Instantiate<'_> {
    pub fn run(self) -> Result<Instance, LoadError> {
        let path = self.binary.display().to_string();
        // SAFETY: loading a library runs its initialisers; an FMU's binary is code the user
        // chose to run, and this process runs nothing else of value alongside it (one process
        // per FMU instance in a multi-process run).
        let library =
            unsafe { libloading::Library::new(self.binary) }.map_err(|source| LoadError::Open {
                path: path.clone(),
                source,
            })?;
        let name = CString::new(self.instance_name).map_err(|_| LoadError::Nul)?;
        let token = CString::new(self.token).map_err(|_| LoadError::Nul)?;
        let resources = CString::new(self.resources).map_err(|_| LoadError::Nul)?;
        let me = self.kind == Kind::ModelExchange;
        let (api, component) = match self.version {
            FmiVersion::V2 => {
                let common = Fmi2Common::load(&library, &path)?;
                let me_fns = if me {
                    Some(Fmi2Me::load(&library, &path)?)
                } else {
                    None
                };
                let cs_fns = if me {
                    None
                } else {
                    Some(Fmi2Cs::load(&library, &path)?)
                };
                let callbacks = Box::new(Fmi2Callbacks {
                    logger: fmi2_logger,
                    allocate: fmi2_allocate,
                    free: fmi2_free,
                    step_finished: std::ptr::null(),
                    environment: std::ptr::null_mut(),
                });
                // SAFETY: every pointer is a live NUL-terminated string or the boxed callbacks,
                // which the instance keeps alive as long as the component exists.
                let component = unsafe {
                    (common.instantiate)(
                        name.as_ptr(),
                        if me { 0 } else { 1 },
                        token.as_ptr(),
                        resources.as_ptr(),
                        &*callbacks,
                        0,
                        0,
                    )
                };
                let state = if self.serialize_state {
                    Some(Fmi2State::load(&library, &path)?)
                } else {
                    None
                };
                let api = Api::V2 {
                    common,
                    me: me_fns,
                    cs: cs_fns,
                    state,
                    _callbacks: callbacks,
                };
                (api, component)
            }
            FmiVersion::V3 => {
                let common = Fmi3Common::load(&library, &path)?;
                let me_fns = if me {
                    Some(Fmi3Me::load(&library, &path)?)
                } else {
                    None
                };
                let cs_fns = if me {
                    None
                } else {
                    Some(Fmi3Cs::load(&library, &path)?)
                };
                // SAFETY: live NUL-terminated strings, a logger of the standard's signature.
                let component = unsafe {
                    if me {
                        (common.instantiate_me)(
                            name.as_ptr(),
                            token.as_ptr(),
                            resources.as_ptr(),
                            false,
                            false,
                            std::ptr::null_mut(),
                            fmi3_log,
                        )
                    } else {
                        (common.instantiate_cs)(
                            name.as_ptr(),
                            token.as_ptr(),
                            resources.as_ptr(),
                            false,
                            false,
                            false,
                            false,
                            std::ptr::null(),
                            0,
                            std::ptr::null_mut(),
                            fmi3_log,
                            std::ptr::null(),
                        )
                    }
                };
                let state = if self.serialize_state {
                    Some(Fmi3State::load(&library, &path)?)
                } else {
                    None
                };
                (
                    Api::V3 {
                        common,
                        me: me_fns,
                        cs: cs_fns,
                        state,
                    },
                    component,
                )
            }
        };
        if component.is_null() {
            return Err(LoadError::Instantiate {
                function: match (self.version, me) {
                    (FmiVersion::V2, _) => "fmi2Instantiate",
                    (FmiVersion::V3, true) => "fmi3InstantiateModelExchange",
                    (FmiVersion::V3, false) => "fmi3InstantiateCoSimulation",
                },
            });
        }
        Ok(Instance {
            api,
            component,
            kind: self.kind,
            _library: library,
        })
    }
}

/// The name of an FMI function of this instance's version, for messages.
pub type Function = &'static str;

impl Instance {
    pub fn version_string(&self) -> String {
        // SAFETY: both functions return a static NUL-terminated string per the standard.
        let p = unsafe {
            match &self.api {
                Api::V2 { common, .. } => (common.get_version)(),
                Api::V3 { common, .. } => (common.get_version)(),
            }
        };
        if p.is_null() {
            return String::new();
        }
        // SAFETY: non-null, NUL-terminated (above).
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }

    /// Sets real variables (`vrs.len() == values.len()`).
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), (Function, Status)> {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: both arrays hold `vrs.len()` elements; the component is live.
        match &self.api {
            Api::V2 { common, .. } => check(unsafe {
                (common.set_real)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
            })
            .map_err(|s| ("fmi2SetReal", s)),
            Api::V3 { common, .. } => check(unsafe {
                (common.set_float64)(
                    self.component,
                    vrs.as_ptr(),
                    vrs.len(),
                    values.as_ptr(),
                    values.len(),
                )
            })
            .map_err(|s| ("fmi3SetFloat64", s)),
        }
    }

    /// Reads real variables into `out` (`vrs.len() == out.len()`).
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), (Function, Status)> {
        assert_eq!(vrs.len(), out.len());
        // SAFETY: both arrays hold `vrs.len()` elements; the component is live.
        match &self.api {
            Api::V2 { common, .. } => check(unsafe {
                (common.get_real)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
            })
            .map_err(|s| ("fmi2GetReal", s)),
            Api::V3 { common, .. } => check(unsafe {
                (common.get_float64)(
                    self.component,
                    vrs.as_ptr(),
                    vrs.len(),
                    out.as_mut_ptr(),
                    out.len(),
                )
            })
            .map_err(|s| ("fmi3GetFloat64", s)),
        }
    }

    /// Initialization at `t0` (parameters are set before), then, for Model Exchange, the
    /// event iteration the standard requires before continuous-time mode and entering that
    /// mode; for FMI 3.0 Co-Simulation, step mode.
    pub fn initialize(&mut self, t0: f64) -> Result<Discrete, (Function, Status)> {
        let c = self.component;
        let me = self.kind == Kind::ModelExchange;
        // SAFETY: the component is live; the out-pointers point at locals.
        unsafe {
            match &self.api {
                Api::V2 {
                    common, me: me_fns, ..
                } => {
                    check((common.setup_experiment)(c, 0, 0.0, t0, 0, 0.0))
                        .map_err(|s| ("fmi2SetupExperiment", s))?;
                    check((common.enter_initialization)(c))
                        .map_err(|s| ("fmi2EnterInitializationMode", s))?;
                    check((common.exit_initialization)(c))
                        .map_err(|s| ("fmi2ExitInitializationMode", s))?;
                    let Some(f) = me_fns.as_ref().filter(|_| me) else {
                        return Ok(Discrete::default());
                    };
                    let d = iterate2(f, c)?;
                    check((f.enter_continuous_time_mode)(c))
                        .map_err(|s| ("fmi2EnterContinuousTimeMode", s))?;
                    Ok(d)
                }
                Api::V3 {
                    common,
                    me: me_fns,
                    cs,
                    ..
                } => {
                    check((common.enter_initialization)(c, false, 0.0, t0, false, 0.0))
                        .map_err(|s| ("fmi3EnterInitializationMode", s))?;
                    check((common.exit_initialization)(c))
                        .map_err(|s| ("fmi3ExitInitializationMode", s))?;
                    if let Some(cs) = cs {
                        check((cs.enter_step_mode)(c)).map_err(|s| ("fmi3EnterStepMode", s))?;
                        return Ok(Discrete::default());
                    }
                    let Some(f) = me_fns else {
                        return Ok(Discrete::default());
                    };
                    let d = iterate3(common, c)?;
                    check((f.enter_continuous_time_mode)(c))
                        .map_err(|s| ("fmi3EnterContinuousTimeMode", s))?;
                    Ok(d)
                }
            }
        }
    }

    /// Model Exchange event mode at the time and states set last: enter event mode, update
    /// the discrete states until the FMU needs no more updates, back to continuous-time mode.
    pub fn event_update(&mut self) -> Result<Discrete, (Function, Status)> {
        let c = self.component;
        // SAFETY: the component is live and in continuous-time mode (the state every stage
        // leaves it in); the out-pointers point at locals.
        unsafe {
            match &self.api {
                Api::V2 { me: Some(f), .. } => {
                    check((f.enter_event_mode)(c)).map_err(|s| ("fmi2EnterEventMode", s))?;
                    let d = iterate2(f, c)?;
                    check((f.enter_continuous_time_mode)(c))
                        .map_err(|s| ("fmi2EnterContinuousTimeMode", s))?;
                    Ok(d)
                }
                Api::V3 {
                    common,
                    me: Some(f),
                    ..
                } => {
                    check((f.enter_event_mode)(c)).map_err(|s| ("fmi3EnterEventMode", s))?;
                    let d = iterate3(common, c)?;
                    check((f.enter_continuous_time_mode)(c))
                        .map_err(|s| ("fmi3EnterContinuousTimeMode", s))?;
                    Ok(d)
                }
                _ => Ok(Discrete::default()),
            }
        }
    }

    /// Model Exchange: the time alone (a model without continuous states, which has none to
    /// set).
    pub fn set_time(&mut self, t: f64) -> Result<(), (Function, Status)> {
        let c = self.component;
        // SAFETY: the component is live.
        unsafe {
            match &self.api {
                Api::V2 { me: Some(f), .. } => {
                    check((f.set_time)(c, t)).map_err(|s| ("fmi2SetTime", s))
                }
                Api::V3 { me: Some(f), .. } => {
                    check((f.set_time)(c, t)).map_err(|s| ("fmi3SetTime", s))
                }
                _ => Err(("fmiSetTime", Status(3))),
            }
        }
    }

    /// Model Exchange: time, then continuous states.
    pub fn set_time_and_states(&mut self, t: f64, x: &[f64]) -> Result<(), (Function, Status)> {
        let c = self.component;
        // SAFETY: the component is live; `x` holds `x.len()` values.
        unsafe {
            match &self.api {
                Api::V2 { me: Some(f), .. } => {
                    check((f.set_time)(c, t)).map_err(|s| ("fmi2SetTime", s))?;
                    check((f.set_continuous_states)(c, x.as_ptr(), x.len()))
                        .map_err(|s| ("fmi2SetContinuousStates", s))
                }
                Api::V3 { me: Some(f), .. } => {
                    check((f.set_time)(c, t)).map_err(|s| ("fmi3SetTime", s))?;
                    check((f.set_continuous_states)(c, x.as_ptr(), x.len()))
                        .map_err(|s| ("fmi3SetContinuousStates", s))
                }
                _ => Err(("fmiSetContinuousStates", Status(3))),
            }
        }
    }

    /// Model Exchange: the state derivatives into `dx`.
    /// The event indicators at the time and states set last (Model Exchange).
    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), (Function, Status)> {
        let c = self.component;
        // SAFETY: the component is live; `z` holds `z.len()` values.
        unsafe {
            match &self.api {
                Api::V2 { me: Some(f), .. } => {
                    check((f.get_event_indicators)(c, z.as_mut_ptr(), z.len()))
                        .map_err(|s| ("fmi2GetEventIndicators", s))
                }
                Api::V3 { me: Some(f), .. } => {
                    check((f.get_event_indicators)(c, z.as_mut_ptr(), z.len()))
                        .map_err(|s| ("fmi3GetEventIndicators", s))
                }
                _ => Err(("fmiGetEventIndicators", Status(3))),
            }
        }
    }

    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), (Function, Status)> {
        let c = self.component;
        // SAFETY: the component is live; `dx` holds `dx.len()` values.
        unsafe {
            match &self.api {
                Api::V2 { me: Some(f), .. } => {
                    check((f.get_derivatives)(c, dx.as_mut_ptr(), dx.len()))
                        .map_err(|s| ("fmi2GetDerivatives", s))
                }
                Api::V3 { me: Some(f), .. } => {
                    check((f.get_derivatives)(c, dx.as_mut_ptr(), dx.len()))
                        .map_err(|s| ("fmi3GetContinuousStateDerivatives", s))
                }
                _ => Err(("fmiGetDerivatives", Status(3))),
            }
        }
    }

    /// Model Exchange, after an accepted step (its time and states set last):
    /// `completedIntegratorStep` with noSetFMUStatePriorToCurrentPoint = true (cosync never
    /// goes back before an accepted step). Returns (enterEventMode, terminateSimulation).
    pub fn completed_integrator_step(&mut self) -> Result<(bool, bool), (Function, Status)> {
        let c = self.component;
        // SAFETY: the component is live and in continuous-time mode; the out-pointers point
        // at locals.
        unsafe {
            match &self.api {
                Api::V2 { me: Some(f), .. } => {
                    let (mut enter, mut terminate) = (0, 0);
                    check((f.completed_integrator_step)(
                        c,
                        1,
                        &mut enter,
                        &mut terminate,
                    ))
                    .map_err(|s| ("fmi2CompletedIntegratorStep", s))?;
                    Ok((enter != 0, terminate != 0))
                }
                Api::V3 { me: Some(f), .. } => {
                    let (mut enter, mut terminate) = (false, false);
                    check((f.completed_integrator_step)(
                        c,
                        true,
                        &mut enter,
                        &mut terminate,
                    ))
                    .map_err(|s| ("fmi3CompletedIntegratorStep", s))?;
                    Ok((enter, terminate))
                }
                _ => Err(("fmiCompletedIntegratorStep", Status(3))),
            }
        }
    }

    /// Model Exchange: the nominals of the continuous states into `x`.
    pub fn get_nominals(&mut self, x: &mut [f64]) -> Result<(), (Function, Status)> {
        let c = self.component;
        // SAFETY: the component is live; `x` holds `x.len()` values.
        unsafe {
            match &self.api {
                Api::V2 { me: Some(f), .. } => check((f.get_nominals)(c, x.as_mut_ptr(), x.len()))
                    .map_err(|s| ("fmi2GetNominalsOfContinuousStates", s)),
                Api::V3 { me: Some(f), .. } => check((f.get_nominals)(c, x.as_mut_ptr(), x.len()))
                    .map_err(|s| ("fmi3GetNominalsOfContinuousStates", s)),
                _ => Err(("fmiGetNominalsOfContinuousStates", Status(3))),
            }
        }
    }

    /// Model Exchange: the FMU's current continuous states into `x`.
    pub fn get_states(&mut self, x: &mut [f64]) -> Result<(), (Function, Status)> {
        let c = self.component;
        // SAFETY: the component is live; `x` holds `x.len()` values.
        unsafe {
            match &self.api {
                Api::V2 { me: Some(f), .. } => {
                    check((f.get_continuous_states)(c, x.as_mut_ptr(), x.len()))
                        .map_err(|s| ("fmi2GetContinuousStates", s))
                }
                Api::V3 { me: Some(f), .. } => {
                    check((f.get_continuous_states)(c, x.as_mut_ptr(), x.len()))
                        .map_err(|s| ("fmi3GetContinuousStates", s))
                }
                _ => Err(("fmiGetContinuousStates", Status(3))),
            }
        }
    }

    /// Co-Simulation: one communication step from `t` of size `h`.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), (Function, Status)> {
        let c = self.component;
        // SAFETY: the component is live; the out-pointers point at locals.
        unsafe {
            match &self.api {
                Api::V2 { cs: Some(f), .. } => {
                    check((f.do_step)(c, t, h, 1)).map_err(|s| ("fmi2DoStep", s))
                }
                Api::V3 { cs: Some(f), .. } => {
                    let (mut a, mut b, mut e, mut last) = (false, false, false, 0.0);
                    check((f.do_step)(
                        c, t, h, true, &mut a, &mut b, &mut e, &mut last,
                    ))
                    .map_err(|s| ("fmi3DoStep", s))
                }
                _ => Err(("fmiDoStep", Status(3))),
            }
        }
    }
}

impl Instance {
    fn state_fns(&self) -> Option<StateFns<'_>> {
        match &self.api {
            Api::V2 { state, .. } => state.as_ref().map(StateFns::V2),
            Api::V3 { state, .. } => state.as_ref().map(StateFns::V3),
        }
    }

    /// Whether the FMU state functions are loaded (the description declares them).
    pub fn can_serialize_state(&self) -> bool {
        self.state_fns().is_some()
    }

    /// The FMU's whole state, serialised by the FMU (`fmi2GetFMUstate`,
    /// `fmi2SerializedFMUstateSize`, `fmi2SerializeFMUstate`, `fmi2FreeFMUstate`; FMI 3.0's
    /// alike). An FMU without them: `("fmiGetFMUstate", Error)`.
    pub fn serialize_state(&mut self) -> Result<Vec<u8>, (Function, Status)> {
        let c = self.component;
        let names = match self.state_fns() {
            Some(StateFns::V2(_)) => [
                "fmi2GetFMUstate",
                "fmi2SerializedFMUstateSize",
                "fmi2SerializeFMUstate",
            ],
            Some(StateFns::V3(_)) => [
                "fmi3GetFMUState",
                "fmi3SerializedFMUStateSize",
                "fmi3SerializeFMUState",
            ],
            None => return Err(("fmiGetFMUstate", Status(3))),
        };
        let (get, size_of, serialize, free) = match self.state_fns() {
            Some(StateFns::V2(f)) => (f.get_state, f.serialized_size, f.serialize, f.free_state),
            Some(StateFns::V3(f)) => (f.get_state, f.serialized_size, f.serialize, f.free_state),
            None => return Err(("fmiGetFMUstate", Status(3))),
        };
        let mut state: *mut c_void = std::ptr::null_mut();
        // SAFETY: the component is live; a null `state` asks the FMU for a new state object,
        // freed below on every path once it exists.
        check(unsafe { get(c, &mut state) }).map_err(|s| (names[0], s))?;
        let mut size = 0usize;
        // SAFETY: `state` is the FMU's own state object; `size` is a local.
        let result = check(unsafe { size_of(c, state, &mut size) })
            .map_err(|s| (names[1], s))
            .and_then(|()| {
                if size > MAX_STATE_BYTES {
                    return Err((names[1], Status(3)));
                }
                let mut bytes = vec![0u8; size];
                // SAFETY: `bytes` holds exactly the `size` bytes the FMU asked for.
                check(unsafe { serialize(c, state, bytes.as_mut_ptr(), size) })
                    .map_err(|s| (names[2], s))?;
                Ok(bytes)
            });
        // SAFETY: frees the state object made above, once.
        unsafe { free(c, &mut state) };
        result
    }

    /// Sets the FMU's whole state from `bytes` that [`Self::serialize_state`] returned
    /// (`fmi2DeSerializeFMUstate`, `fmi2SetFMUstate`, `fmi2FreeFMUstate`; FMI 3.0's alike).
    pub fn deserialize_state(&mut self, bytes: &[u8]) -> Result<(), (Function, Status)> {
        let c = self.component;
        let (names, deserialize, set, free) = match self.state_fns() {
            Some(StateFns::V2(f)) => (
                ["fmi2DeSerializeFMUstate", "fmi2SetFMUstate"],
                f.deserialize,
                f.set_state,
                f.free_state,
            ),
            Some(StateFns::V3(f)) => (
                ["fmi3DeserializeFMUState", "fmi3SetFMUState"],
                f.deserialize,
                f.set_state,
                f.free_state,
            ),
            None => return Err(("fmiDeSerializeFMUstate", Status(3))),
        };
        let mut state: *mut c_void = std::ptr::null_mut();
        // SAFETY: the component is live; `bytes` holds `bytes.len()` bytes; a null `state`
        // asks the FMU for a new state object.
        check(unsafe { deserialize(c, bytes.as_ptr(), bytes.len(), &mut state) })
            .map_err(|s| (names[0], s))?;
        // SAFETY: `state` is the FMU's state object made just above.
        let result = check(unsafe { set(c, state) }).map_err(|s| (names[1], s));
        // SAFETY: frees that state object, once.
        unsafe { free(c, &mut state) };
        result
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: the component is live and freed exactly once, here.
        unsafe {
            match &self.api {
                Api::V2 { common, .. } => {
                    (common.terminate)(self.component);
                    (common.free_instance)(self.component);
                }
                Api::V3 { common, .. } => {
                    (common.terminate)(self.component);
                    (common.free_instance)(self.component);
                }
            }
        }
    }
}
