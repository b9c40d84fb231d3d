//! The FMI 2.0 C interface that the FMU stage calls, typed after the vendored
//! `fmi2/headers/fmi2FunctionTypes.h` (only the functions a co-simulation stage needs), and the
//! FMU's shared library opened with libloading.

use crate::error::LibraryError;
use std::ffi::{c_char, c_int, c_void, CStr};
use std::path::Path;

pub type Component = *mut c_void;
pub type ValueReference = u32;
/// fmi2Status.
pub type Status = c_int;
pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;
pub const PENDING: Status = 5;
/// fmi2Type: fmi2CoSimulation.
pub const CO_SIMULATION: c_int = 1;
pub const TRUE: c_int = 1;
pub const FALSE: c_int = 0;

/// The name of an fmi2Status ("fmi2Error").
pub fn status_name(s: Status) -> &'static str {
    match s {
        OK => "fmi2OK",
        WARNING => "fmi2Warning",
        DISCARD => "fmi2Discard",
        ERROR => "fmi2Error",
        FATAL => "fmi2Fatal",
        PENDING => "fmi2Pending",
        _ => "an unknown fmi2Status",
    }
}

/// fmi2CallbackLogger (variadic: the shim in logger.c formats the arguments).
pub type Logger =
    unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...);

/// fmi2CallbackFunctions.
#[repr(C)]
pub struct CallbackFunctions {
    pub logger: Logger,
    pub allocate_memory: unsafe extern "C" fn(usize, usize) -> *mut c_void,
    pub free_memory: unsafe extern "C" fn(*mut c_void),
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    pub component_environment: *mut c_void,
}

/// The sink the logger shim writes to (the layout of `qcb_log_sink` in logger.c).
#[repr(C)]
pub struct LogSink {
    pub prefix: [c_char; 64],
    pub message: [c_char; 1024],
    pub status: c_int,
    pub count: u64,
}

impl LogSink {
    pub fn new(prefix: &str) -> Box<LogSink> {
        let mut s = Box::new(LogSink {
            prefix: [0; 64],
            message: [0; 1024],
            status: OK,
            count: 0,
        });
        for (d, b) in s.prefix.iter_mut().zip(prefix.bytes().take(63)) {
            *d = b as c_char;
        }
        s
    }

    /// The last message (lossy UTF-8).
    pub fn last(&self) -> String {
        // SAFETY: the shim always NUL-terminates `message` (vsnprintf), and it starts zeroed.
        let c = unsafe { CStr::from_ptr(self.message.as_ptr()) };
        c.to_string_lossy().into_owned()
    }
}

extern "C" {
    /// The logger shim of logger.c, as typed there by `fmi2CallbackLogger`.
    static qcb_fmi2_logger_fn: Logger;
}

/// The logger shim.
pub fn logger() -> Logger {
    // SAFETY: a constant initialised at load time in logger.c.
    unsafe { qcb_fmi2_logger_fn }
}

type GetStr = unsafe extern "C" fn() -> *const c_char;
type Instantiate = unsafe extern "C" fn(
    *const c_char,
    c_int,
    *const c_char,
    *const c_char,
    *const CallbackFunctions,
    c_int,
    c_int,
) -> Component;
type FreeInstance = unsafe extern "C" fn(Component);
type SetupExperiment = unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> Status;
type ComponentFn = unsafe extern "C" fn(Component) -> Status;
/// fmi2SetReal / fmi2SetInteger / fmi2SetBoolean: values of type `T` for `n` value references.
pub type SetValues<T> =
    unsafe extern "C" fn(Component, *const ValueReference, usize, *const T) -> Status;
/// fmi2GetReal / fmi2GetInteger / fmi2GetBoolean.
pub type GetValues<T> =
    unsafe extern "C" fn(Component, *const ValueReference, usize, *mut T) -> Status;
type SetReal = SetValues<f64>;
type GetReal = GetValues<f64>;
type SetInt = SetValues<c_int>;
type GetInt = GetValues<c_int>;
type DoStep = unsafe extern "C" fn(Component, f64, f64, c_int) -> Status;

/// The FMU's functions (the library stays open as long as this lives).
pub struct Fmi2 {
    pub get_version: GetStr,
    pub get_types_platform: GetStr,
    pub instantiate: Instantiate,
    pub free_instance: FreeInstance,
    pub setup_experiment: SetupExperiment,
    pub enter_initialization_mode: ComponentFn,
    pub exit_initialization_mode: ComponentFn,
    pub terminate: ComponentFn,
    pub set_real: SetReal,
    pub get_real: GetReal,
    pub set_integer: SetInt,
    pub get_integer: GetInt,
    pub set_boolean: SetInt,
    pub get_boolean: GetInt,
    pub do_step: DoStep,
    _lib: libloading::Library,
}

impl Fmi2 {
    /// Opens the shared library and looks up every function; a missing one is named.
    pub fn open(path: &Path) -> Result<Fmi2, LibraryError> {
        // SAFETY: loading the FMU's library runs its initialisers: that is what importing an FMU
        // means; the bench trusts the FMU the scenario names as it trusts an executable.
        let lib =
            unsafe { libloading::Library::new(path) }.map_err(|error| LibraryError::Load {
                path: path.to_path_buf(),
                error,
            })?;
        macro_rules! sym {
            ($name:literal) => {{
                // SAFETY: the symbol has the type fmi2FunctionTypes.h gives it.
                let s = unsafe { lib.get(concat!($name, "\0").as_bytes()) }.map_err(|error| {
                    LibraryError::Missing {
                        path: path.to_path_buf(),
                        function: $name,
                        error,
                    }
                })?;
                *s
            }};
        }
        Ok(Fmi2 {
            get_version: sym!("fmi2GetVersion"),
            get_types_platform: sym!("fmi2GetTypesPlatform"),
            instantiate: sym!("fmi2Instantiate"),
            free_instance: sym!("fmi2FreeInstance"),
            setup_experiment: sym!("fmi2SetupExperiment"),
            enter_initialization_mode: sym!("fmi2EnterInitializationMode"),
            exit_initialization_mode: sym!("fmi2ExitInitializationMode"),
            terminate: sym!("fmi2Terminate"),
            set_real: sym!("fmi2SetReal"),
            get_real: sym!("fmi2GetReal"),
            set_integer: sym!("fmi2SetInteger"),
            get_integer: sym!("fmi2GetInteger"),
            set_boolean: sym!("fmi2SetBoolean"),
            get_boolean: sym!("fmi2GetBoolean"),
            do_step: sym!("fmi2DoStep"),
            _lib: lib,
        })
    }

    /// A string an FMU function returns ("2.0", "default").
    pub fn string(f: GetStr) -> String {
        // SAFETY: fmi2GetVersion / fmi2GetTypesPlatform return a static NUL-terminated string.
        let p = unsafe { f() };
        if p.is_null() {
            return String::new();
        }
        // SAFETY: non-null, NUL-terminated (above).
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}
