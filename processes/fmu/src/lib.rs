//! The FMU stage: an FMI 2.0 co-simulation FMU in the controller's place
//! (`[stages] controller = { fmu = "ctrl.fmu", map = { ... }, params = { ... } }`).
//!
//! The bench starts it like its own controller (`bench stage controller ...`); the stage process
//! unzips the FMU into a folder of its own, reads `modelDescription.xml`, opens
//! `binaries/<platform>/<modelIdentifier>.so`, maps the FMU's inputs and outputs to the
//! controller's fields by name (or by the scenario's `map`), instantiates it, sets the
//! scenario's `params`, initialises it at t = 0, and then runs in the generic stage loop
//! ([`qc_runtime::stage::run_chain`]) like any stage: per tick k, the estimate's mapped fields go in
//! (`fmi2SetReal` / `fmi2SetInteger` / `fmi2SetBoolean`), one `fmi2DoStep(t_k, 1 ms)`, the
//! mapped outputs come out into the command. On the ticks before the active phase
//! (`estimate.active == 0`) the FMU is stepped as on every tick but the stage publishes the zero
//! command, as every controller of the bench does; on the active ticks it sets
//! `command.active = 1` (the bench counts them to end the run).
//!
//! Mapping (all errors are reported together, naming each variable): every FMU variable of
//! causality `input` must map to a field of the estimate, every `output` to a field of the
//! command (`fa`, `fa_raw`, `u`, `s`, `ex_abs`: Real; `saturated`: Integer or Boolean); estimate
//! fields: `x1`..`x4`, `ds0`, `p55`, `window_std` (Real), `active`, `stop` (Integer or Boolean).
//! Some output must give `fa`. A map entry names an FMU input or output; `params` name Real
//! parameters.
//!
//! The hot path (`try_step`) allocates nothing: value references and values live in arrays
//! built at load time. A status other than fmi2OK / fmi2Warning ends the run with an error
//! naming the function, the tick, the status and the FMU's last logged message.

mod error;
mod ffi;
mod mapping;
mod model;
mod unpack;

pub use error::{ArchiveError, LibraryError, LoadError, ModelError, Problem};
pub use unpack::{MAX_ENTRIES, MAX_UNPACKED_BYTES};

use ffi::{CallbackFunctions, Component, Fmi2, LogSink, Status};
use mapping::{cmd_set_real, est_int, est_real, map_params, map_variables, Channel};
use model::ModelDescription;
use qc_runtime::stage::{run_builtin, run_chain, set_up_stage, StageArgs};
use qc_runtime::try_stage::{StageError, TryStage};
use qc_scenario::FmuStage;
use qc_stages::{Command, Estimate, StageName, Tick};
use std::ffi::{c_int, CString};
use std::fmt::Write as _;
use std::path::Path;
use unpack::{binaries_listing, unpack, unpack_folder, LIMITS};

/// The communication step: one tick, 1 ms.
pub const STEP_S: f64 = 1e-3;

/// One fmi2Set* call with a channel's values (fmi2OK without a call when the channel is empty).
/// The one place the hot path hands the FMU its inputs: `comp` must be a live component.
fn set_values<T>(comp: Component, set: ffi::SetValues<T>, ch: &Channel<T>) -> Status {
    if ch.vr.is_empty() {
        return ffi::OK;
    }
    // SAFETY: `comp` is live (the caller's); vr and val are the channel's preallocated arrays,
    // of one length, and the FMU reads `len` values from each.
    unsafe { set(comp, ch.vr.as_ptr(), ch.vr.len(), ch.val.as_ptr()) }
}

/// One fmi2Get* call into a channel's values (fmi2OK without a call when it is empty).
fn get_values<T>(comp: Component, get: ffi::GetValues<T>, ch: &mut Channel<T>) -> Status {
    if ch.vr.is_empty() {
        return ffi::OK;
    }
    // SAFETY: as in `set_values`; the FMU writes `len` values into val, which holds `len`.
    unsafe { get(comp, ch.vr.as_ptr(), ch.vr.len(), ch.val.as_mut_ptr()) }
}

/// The FMU as a controller stage. Field order matters for drop: the instance is freed first
/// (in `Drop`), then the library closes, then the folder goes.
pub struct FmuController {
    fmi: Fmi2,
    comp: Component,
    sink: Box<LogSink>,
    _callbacks: Box<CallbackFunctions>,
    in_real: Channel<f64>,
    in_int: Channel<c_int>,
    in_bool: Channel<c_int>,
    out_real: Channel<f64>,
    out_int: Channel<c_int>,
    out_bool: Channel<c_int>,
    /// The FMU file, as the scenario names it (in errors).
    path: String,
    _dir: tempfile::TempDir,
}

/// The platform folder of FMI 2.0 for this machine (section 2.1.6... of the standard).
fn platform_folder() -> Option<&'static str> {
    match (std::env::consts::OS, std::env::consts::ARCH) {
        ("linux", "x86_64") => Some("linux64"),
        ("linux", "x86") => Some("linux32"),
        ("macos", "x86_64") => Some("darwin64"),
        ("windows", "x86_64") => Some("win64"),
        ("windows", "x86") => Some("win32"),
        _ => None,
    }
}

/// `file:///abs/path` with the bytes a URI cannot hold percent-encoded.
fn file_uri(p: &Path) -> String {
    let mut s = String::from("file://");
    for b in p.as_os_str().as_encoded_bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~".contains(b) {
            s.push(*b as char);
        } else {
            let _ = write!(s, "%{b:02X}");
        }
    }
    s
}

impl FmuController {
    /// Loads, maps, instantiates and initialises the FMU of `cfg`; an error names the FMU's path.
    pub fn load(cfg: &FmuStage, prefix: &str) -> Result<FmuController, LoadError> {
        Self::load_unnamed(cfg, prefix).map_err(|problem| LoadError {
            path: cfg.fmu.clone(),
            problem,
        })
    }

    fn load_unnamed(cfg: &FmuStage, prefix: &str) -> Result<FmuController, Problem> {
        let dir = unpack_folder()?;
        let xml = unpack(Path::new(&cfg.fmu), dir.path(), LIMITS)?;
        let md = ModelDescription::parse(&xml)?;
        if md.fmi_version != "2.0" {
            return Err(Problem::FmiVersion(md.fmi_version));
        }
        let Some(ident) = md.co_simulation.clone() else {
            return Err(Problem::NotCoSimulation {
                model_exchange: md.model_exchange,
            });
        };
        let Some(plat) = platform_folder() else {
            return Err(Problem::NoPlatformFolder {
                os: std::env::consts::OS,
                arch: std::env::consts::ARCH,
            });
        };
        let rel = format!("binaries/{plat}/{ident}{}", std::env::consts::DLL_SUFFIX);
        let lib = dir.path().join(&rel);
        if !lib.is_file() {
            return Err(Problem::NoBinary {
                wanted: rel,
                found: binaries_listing(dir.path()),
            });
        }
        let (ins, outs) = map_variables(&md, cfg)?;
        let params = map_params(&md, cfg)?;
        let fmi = Fmi2::open(&lib)?;
        let version = Fmi2::string(fmi.get_version);
        if version != "2.0" {
            return Err(Problem::Version(version));
        }
        // The stage passes fmi2Real, fmi2Integer and fmi2Boolean as f64 and C int: the
        // standard's "default" types platform, which the FMU must say it was built for.
        let platform = Fmi2::string(fmi.get_types_platform);
        if platform != "default" {
            return Err(Problem::TypesPlatform(platform));
        }
        let mut sink = LogSink::new(prefix);
        let callbacks = Box::new(CallbackFunctions {
            logger: ffi::logger(),
            allocate_memory: libc::calloc,
            free_memory: libc::free,
            step_finished: None,
            component_environment: (&mut *sink as *mut LogSink).cast(),
        });
        let cstr = |s: &str| CString::new(s).map_err(|_| Problem::Nul(s.to_string()));
        let name = cstr(&md.model_name)?;
        let guid = cstr(&md.guid)?;
        let res = cstr(&file_uri(&dir.path().join("resources")))?;
        // SAFETY: the arguments are valid NUL-terminated strings and the callbacks outlive the
        // instance (both are owned by the returned value, the instance is freed first).
        let comp = unsafe {
            (fmi.instantiate)(
                name.as_ptr(),
                ffi::CO_SIMULATION,
                guid.as_ptr(),
                res.as_ptr(),
                &*callbacks,
                ffi::FALSE,
                ffi::FALSE,
            )
        };
        if comp.is_null() {
            return Err(Problem::Instantiate {
                logged: last_message(&sink, 0),
            });
        }
        let mut c = FmuController {
            fmi,
            comp,
            sink,
            _callbacks: callbacks,
            in_real: ins.0,
            in_int: ins.1,
            in_bool: ins.2,
            out_real: outs.0,
            out_int: outs.1,
            out_bool: outs.2,
            path: cfg.fmu.clone(),
            _dir: dir,
        };
        c.initialise(&params)?;
        Ok(c)
    }

    /// Parameters, then the experiment from t = 0, then initialisation mode in and out.
    fn initialise(&mut self, params: &[(u32, f64)]) -> Result<(), Problem> {
        let n = self.sink.count;
        for &(vr, v) in params {
            // SAFETY: one value reference and one value, valid pointers.
            let st = unsafe { (self.fmi.set_real)(self.comp, &vr, 1, &v) };
            self.check_setup("fmi2SetReal (params)", st, n)?;
        }
        // SAFETY: the component is live; no tolerance, start 0, no stop time.
        let st = unsafe {
            (self.fmi.setup_experiment)(self.comp, ffi::FALSE, 0.0, 0.0, ffi::FALSE, 0.0)
        };
        self.check_setup("fmi2SetupExperiment", st, n)?;
        // SAFETY: the component is live.
        let st = unsafe { (self.fmi.enter_initialization_mode)(self.comp) };
        self.check_setup("fmi2EnterInitializationMode", st, n)?;
        // SAFETY: the component is live.
        let st = unsafe { (self.fmi.exit_initialization_mode)(self.comp) };
        self.check_setup("fmi2ExitInitializationMode", st, n)
    }

    fn check_setup(&self, call: &'static str, st: Status, n: u64) -> Result<(), Problem> {
        if st == ffi::OK || st == ffi::WARNING {
            return Ok(());
        }
        Err(Problem::StartUp {
            call,
            status: ffi::status_name(st),
            logged: last_message(&self.sink, n),
        })
    }

    /// The error of a failed call at tick `k` (off the hot path).
    #[cold]
    #[inline(never)]
    fn call_failed(&self, what: &str, st: Status, k: Tick, n: u64) -> StageError {
        let hint = if st == ffi::PENDING {
            " (an asynchronous fmi2DoStep: the bench needs the step done when fmi2DoStep returns)"
        } else {
            ""
        };
        StageError::Other(format!(
            "FMU {}: {what} at tick {k} (t = {} s) returned {}{hint}{}",
            self.path,
            k as f64 * STEP_S,
            ffi::status_name(st),
            last_message(&self.sink, n)
        ))
    }

    #[inline]
    fn check(&self, what: &str, st: Status, k: Tick, n: u64) -> Result<(), StageError> {
        if st == ffi::OK || st == ffi::WARNING {
            Ok(())
        } else {
            Err(self.call_failed(what, st, k, n))
        }
    }
}

/// ": the FMU logged: MSG" when the FMU logged since `n`, else a note that it did not.
fn last_message(sink: &LogSink, n: u64) -> String {
    if sink.count > n {
        format!(
            "; the FMU logged ({}): {}",
            ffi::status_name(sink.status),
            sink.last()
        )
    } else {
        "; the FMU logged no message".into()
    }
}

impl TryStage for FmuController {
    type Input = Estimate;
    type Output = Command;

    #[inline]
    fn try_step(&mut self, k: Tick, e: &Estimate) -> Result<Command, StageError> {
        let n = self.sink.count;
        for (v, &f) in self.in_real.val.iter_mut().zip(&self.in_real.field) {
            *v = est_real(e, f);
        }
        for (v, &f) in self.in_int.val.iter_mut().zip(&self.in_int.field) {
            *v = est_int(e, f);
        }
        for (v, &f) in self.in_bool.val.iter_mut().zip(&self.in_bool.field) {
            *v = c_int::from(est_int(e, f) != 0);
        }
        let comp = self.comp;
        self.check(
            "fmi2SetReal",
            set_values(comp, self.fmi.set_real, &self.in_real),
            k,
            n,
        )?;
        self.check(
            "fmi2SetInteger",
            set_values(comp, self.fmi.set_integer, &self.in_int),
            k,
            n,
        )?;
        self.check(
            "fmi2SetBoolean",
            set_values(comp, self.fmi.set_boolean, &self.in_bool),
            k,
            n,
        )?;
        // SAFETY: the component is live (it is freed only on drop).
        let st = unsafe { (self.fmi.do_step)(comp, k as f64 * STEP_S, STEP_S, ffi::TRUE) };
        self.check("fmi2DoStep", st, k, n)?;
        let st = get_values(comp, self.fmi.get_real, &mut self.out_real);
        self.check("fmi2GetReal", st, k, n)?;
        let st = get_values(comp, self.fmi.get_integer, &mut self.out_int);
        self.check("fmi2GetInteger", st, k, n)?;
        let st = get_values(comp, self.fmi.get_boolean, &mut self.out_bool);
        self.check("fmi2GetBoolean", st, k, n)?;
        if e.active == 0 {
            return Ok(Command::default());
        }
        let mut c = Command {
            active: 1,
            ..Command::default()
        };
        for (&v, &f) in self.out_real.val.iter().zip(&self.out_real.field) {
            cmd_set_real(&mut c, f, v);
        }
        // The one integer output field is `saturated`.
        for &v in self.out_int.val.iter().chain(&self.out_bool.val) {
            c.saturated = u32::from(v != 0);
        }
        Ok(c)
    }
}

impl Drop for FmuController {
    fn drop(&mut self) {
        // SAFETY: the component is live (it is freed only here); terminate then free, as the
        // standard's state machine allows from any state but "instantiated" for terminate, whose
        // error status is then ignored.
        unsafe {
            (self.fmi.terminate)(self.comp);
            (self.fmi.free_instance)(self.comp);
        }
    }
}

/// Runs one stage process that may be an FMU: the built-in stages as `qc_runtime::run_stage`
/// runs them, and an FMU where the scenario's `[stages]` puts one in the stage's place (loaded
/// before anything connects, so a bad FMU fails at start-up, naming itself). The exit codes
/// are `qc_runtime::run_stage`'s.
pub fn run_stage(role: StageName, args: &StageArgs) -> i32 {
    qc_runtime::run_stage_with(role, args, run_role)
}

fn run_role(role: StageName, args: &StageArgs) -> Result<u64, StageError> {
    let (env, fmu) = set_up_stage(role, args, |scn| {
        match scn.stages.get(role).and_then(|c| c.fmu()) {
            Some(f) if !args.empty => FmuController::load(f, role.binary())
                .map(Some)
                .map_err(|e| StageError::Other(e.to_string())),
            _ => Ok(None),
        }
    })?;
    match fmu {
        // Only the controller can be an FMU (the scenario's validation).
        Some(mut fmu) => run_chain::<_, qc_wire::EstimateMsg, qc_wire::CommandMsg>(
            &mut fmu, &env.node, &env.names, &env.ctx,
        ),
        None => run_builtin(role, args.empty, env),
    }
}
