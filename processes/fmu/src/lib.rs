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

mod ffi;
mod model;

use qc_stages::StageName;

use ffi::{CallbackFunctions, Component, Fmi2, LogSink, Status};
use model::{ModelDescription, VarType};
use qc_runtime::stage::{run_builtin, run_chain, set_up_stage, StageArgs, ENV_STAGE_TMP};
use qc_runtime::try_stage::{StageError, TryStage};
use qc_scenario::FmuStage;
use qc_stages::{Command, Estimate, Tick};
use std::ffi::{c_int, CString};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The communication step: one tick, 1 ms.
pub const STEP_S: f64 = 1e-3;

/// Estimate fields the FMU's inputs can read: (name, integer-valued).
const INPUT_FIELDS: [(&str, bool); 9] = [
    ("x1", false),
    ("x2", false),
    ("x3", false),
    ("x4", false),
    ("ds0", false),
    ("p55", false),
    ("window_std", false),
    ("active", true),
    ("stop", true),
];
/// Command fields the FMU's outputs can give: (name, integer-valued).
const OUTPUT_FIELDS: [(&str, bool); 6] = [
    ("fa", false),
    ("fa_raw", false),
    ("u", false),
    ("s", false),
    ("ex_abs", false),
    ("saturated", true),
];

#[inline]
fn est_real(e: &Estimate, i: usize) -> f64 {
    match i {
        0 => e.x1,
        1 => e.x2,
        2 => e.x3,
        3 => e.x4,
        4 => e.ds0,
        5 => e.p55,
        _ => e.window_std,
    }
}

#[inline]
fn est_int(e: &Estimate, i: usize) -> c_int {
    (if i == 7 { e.active } else { e.stop }) as c_int
}

#[inline]
fn cmd_set_real(c: &mut Command, i: usize, v: f64) {
    match i {
        0 => c.fa = v,
        1 => c.fa_raw = v,
        2 => c.u = v,
        3 => c.s = v,
        _ => c.ex_abs = v,
    }
}

/// One side of the exchange for one FMI type: value references, the field each maps to, and the
/// value buffer (preallocated).
#[derive(Default)]
struct Channel<T> {
    vr: Vec<u32>,
    field: Vec<usize>,
    val: Vec<T>,
}

impl<T: Default + Copy> Channel<T> {
    fn push(&mut self, vr: u32, field: usize) {
        self.vr.push(vr);
        self.field.push(field);
        self.val.push(T::default());
    }
}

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

/// The most bytes an FMU may unpack to: an FMU that claims more (or writes more than it
/// claims) is refused before it fills the disk.
pub const MAX_UNPACKED_BYTES: u64 = 256 << 20;
/// The most entries (files and folders) an FMU's archive may hold.
pub const MAX_ENTRIES: usize = 10_000;

/// A new private folder (mode 0700, a name nobody can predict, never one that exists) for the
/// FMU, in `$QCB_STAGE_TMP` when the bench gives one, else in the system's temporary folder;
/// removed when the stage ends.
fn unpack_folder() -> Result<tempfile::TempDir, String> {
    let base = std::env::var_os(ENV_STAGE_TMP).map_or_else(std::env::temp_dir, PathBuf::from);
    unpack_folder_in(&base)
}

fn unpack_folder_in(base: &Path) -> Result<tempfile::TempDir, String> {
    tempfile::Builder::new()
        .prefix("qcb-fmu-")
        // Owner only, whatever the umask (tempfile's own default follows the umask).
        .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o700))
        .tempdir_in(base)
        .map_err(|e| format!("cannot create a private folder in {}: {e}", base.display()))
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

/// How much an FMU may unpack to.
#[derive(Debug, Clone, Copy)]
struct Limits {
    bytes: u64,
    entries: usize,
}

const LIMITS: Limits = Limits {
    bytes: MAX_UNPACKED_BYTES,
    entries: MAX_ENTRIES,
};

/// Unzips the FMU into `dir` (at most `lim`: entries, and bytes counted as written; every
/// entry's path inside `dir`, no symbolic link); returns its model description text.
fn unpack(path: &Path, dir: &Path, lim: Limits) -> Result<String, String> {
    let f = std::fs::File::open(path).map_err(|e| format!("cannot open it: {e}"))?;
    let mut zip = zip::ZipArchive::new(f).map_err(|e| {
        format!("not an FMU: it is not a zip archive ({e}); an FMU is a zip file with modelDescription.xml and binaries/")
    })?;
    if zip.index_for_name("modelDescription.xml").is_none() {
        return Err("not an FMU: the archive has no modelDescription.xml".into());
    }
    if zip.len() > lim.entries {
        return Err(format!(
            "its archive has {} entries, more than the {} the bench unpacks",
            zip.len(),
            lim.entries
        ));
    }
    let mut left = lim.bytes;
    for i in 0..zip.len() {
        let mut entry = zip
            .by_index(i)
            .map_err(|e| format!("entry {i} of its archive: {e}"))?;
        let name = entry
            .name()
            .map_err(|e| format!("entry {i} of its archive: {e}"))?
            .into_owned();
        let Some(rel) = entry.enclosed_name() else {
            return Err(format!("its entry {name:?} points outside the archive"));
        };
        let to = dir.join(rel);
        if entry.is_symlink() {
            return Err(format!("its entry {name:?} is a symbolic link"));
        }
        let mkdir = |d: &Path| {
            std::fs::create_dir_all(d).map_err(|e| format!("cannot create {}: {e}", d.display()))
        };
        if entry.is_dir() {
            mkdir(&to)?;
            continue;
        }
        if entry.size() > left {
            return Err(too_big(lim));
        }
        if let Some(parent) = to.parent() {
            mkdir(parent)?;
        }
        let mut out = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&to)
            .map_err(|e| format!("cannot create {}: {e}", to.display()))?;
        // The declared size can lie: count what is written, one byte past the budget at most.
        let wrote = std::io::copy(&mut std::io::Read::take(&mut entry, left + 1), &mut out)
            .map_err(|e| format!("cannot unpack {name:?}: {e}"))?;
        if wrote > left {
            return Err(too_big(lim));
        }
        left -= wrote;
    }
    std::fs::read_to_string(dir.join("modelDescription.xml"))
        .map_err(|e| format!("cannot read its modelDescription.xml: {e}"))
}

fn too_big(lim: Limits) -> String {
    format!(
        "it unpacks to more than {} bytes ({} MiB), the most the bench unpacks",
        lim.bytes,
        lim.bytes >> 20
    )
}

/// The binaries the archive holds, for an error message ("linux32/m.so, win64/m.dll", or "none").
fn binaries_listing(dir: &Path) -> String {
    let mut found = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir.join("binaries")) {
        for p in rd.flatten() {
            if let Ok(files) = std::fs::read_dir(p.path()) {
                for f in files.flatten() {
                    found.push(format!(
                        "{}/{}",
                        p.file_name().to_string_lossy(),
                        f.file_name().to_string_lossy()
                    ));
                }
            }
        }
    }
    found.sort();
    if found.is_empty() {
        "none".into()
    } else {
        found.join(", ")
    }
}

impl FmuController {
    /// Loads, maps, instantiates and initialises the FMU of `cfg`. Every error starts with
    /// "FMU PATH: ".
    pub fn load(cfg: &FmuStage, prefix: &str) -> Result<FmuController, String> {
        let path = cfg.fmu.clone();
        let fail = |m: String| format!("FMU {path}: {m}");
        let dir = unpack_folder().map_err(&fail)?;
        let xml = unpack(Path::new(&path), dir.path(), LIMITS).map_err(&fail)?;
        let md = ModelDescription::parse(&xml)
            .map_err(|e| fail(format!("modelDescription.xml: {e}")))?;
        if md.fmi_version != "2.0" {
            return Err(fail(format!(
                "fmiVersion is {:?}: the bench imports FMI 2.0 co-simulation FMUs",
                md.fmi_version
            )));
        }
        let Some(ident) = md.co_simulation.clone() else {
            let what = if md.model_exchange {
                "a model-exchange-only FMU (no <CoSimulation> in modelDescription.xml)"
            } else {
                "neither model exchange nor co-simulation (no <CoSimulation>)"
            };
            return Err(fail(format!(
                "{what}: the bench steps an FMU with fmi2DoStep and needs FMI 2.0 co-simulation"
            )));
        };
        let Some(plat) = platform_folder() else {
            return Err(fail(format!(
                "FMI 2.0 has no platform folder for {}-{}",
                std::env::consts::OS,
                std::env::consts::ARCH
            )));
        };
        let rel = format!("binaries/{plat}/{ident}{}", std::env::consts::DLL_SUFFIX);
        let lib = dir.path().join(&rel);
        if !lib.is_file() {
            return Err(fail(format!(
                "no binary for this platform: {rel} is not in the archive (its binaries: {})",
                binaries_listing(dir.path())
            )));
        }
        let (ins, outs) = map_variables(&md, cfg).map_err(&fail)?;
        let params = map_params(&md, cfg).map_err(&fail)?;
        let fmi = Fmi2::open(&lib).map_err(&fail)?;
        let version = Fmi2::string(fmi.get_version);
        if version != "2.0" {
            return Err(fail(format!(
                "its fmi2GetVersion() is {version:?}, not \"2.0\""
            )));
        }
        // The stage passes fmi2Real, fmi2Integer and fmi2Boolean as f64 and C int: the
        // standard's "default" types platform, which the FMU must say it was built for.
        let platform = Fmi2::string(fmi.get_types_platform);
        if platform != "default" {
            return Err(fail(format!(
                "its fmi2GetTypesPlatform() is {platform:?}, not \"default\" (the bench \
                 passes fmi2Real as a double and fmi2Integer and fmi2Boolean as int)"
            )));
        }
        let mut sink = LogSink::new(prefix);
        let callbacks = Box::new(CallbackFunctions {
            logger: ffi::logger(),
            allocate_memory: libc::calloc,
            free_memory: libc::free,
            step_finished: None,
            component_environment: (&mut *sink as *mut LogSink).cast(),
        });
        let cstr = |s: &str| CString::new(s).map_err(|_| fail(format!("{s:?} holds a NUL")));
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
            return Err(fail(format!(
                "fmi2Instantiate returned NULL{}",
                last_message(&sink, 0)
            )));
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
            path: path.clone(),
            _dir: dir,
        };
        c.initialise(&params).map_err(&fail)?;
        Ok(c)
    }

    /// Parameters, then the experiment from t = 0, then initialisation mode in and out.
    fn initialise(&mut self, params: &[(u32, f64)]) -> Result<(), String> {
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

    fn check_setup(&self, what: &str, st: Status, n: u64) -> Result<(), String> {
        if st == ffi::OK || st == ffi::WARNING {
            return Ok(());
        }
        Err(format!(
            "{what} returned {} during start-up{}",
            ffi::status_name(st),
            last_message(&self.sink, n)
        ))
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

type Inputs = (Channel<f64>, Channel<c_int>, Channel<c_int>);

/// The FMU's inputs and outputs mapped to the estimate's and the command's fields; every
/// variable that cannot be mapped is named.
fn map_variables(md: &ModelDescription, cfg: &FmuStage) -> Result<(Inputs, Inputs), String> {
    let mut errs: Vec<String> = Vec::new();
    for (var, field) in &cfg.map {
        match md.variable(var) {
            None => errs.push(format!(
                "map: `{var}` (-> {field}) is not a variable of the FMU"
            )),
            Some(v) if v.causality != "input" && v.causality != "output" => errs.push(format!(
                "map: `{var}` has causality {}, the map names inputs and outputs only",
                v.causality
            )),
            _ => {}
        }
    }
    let names = |fields: &[(&str, bool)]| fields.iter().map(|f| f.0).collect::<Vec<_>>().join(", ");
    let mut ins: Inputs = Default::default();
    let mut outs: Inputs = Default::default();
    let mut fa = false;
    for v in &md.variables {
        let (side, fields, chans) = match v.causality.as_str() {
            "input" => ("estimate", &INPUT_FIELDS[..], &mut ins),
            "output" => ("command", &OUTPUT_FIELDS[..], &mut outs),
            _ => continue,
        };
        let field = cfg.map.get(&v.name).map_or(v.name.as_str(), String::as_str);
        let Some(i) = fields.iter().position(|f| f.0 == field) else {
            errs.push(if cfg.map.contains_key(&v.name) {
                format!(
                    "`{}` ({}, {}): map names `{field}`, not a field of the {side} ({})",
                    v.name, v.causality, v.ty.as_str(), names(fields)
                )
            } else {
                format!(
                    "`{}` ({}, {}): no field of the {side} has that name ({}); map it with map = {{ {} = \"FIELD\" }}",
                    v.name, v.causality, v.ty.as_str(), names(fields), v.name
                )
            });
            continue;
        };
        let integer = fields[i].1;
        match (integer, v.ty) {
            (false, VarType::Real) => chans.0.push(v.value_reference, i),
            (true, VarType::Integer) => chans.1.push(v.value_reference, i),
            (true, VarType::Boolean) => chans.2.push(v.value_reference, i),
            _ => {
                errs.push(format!(
                    "`{}` ({}): the FMU's type is {}, the {side}'s {field} needs {}",
                    v.name,
                    v.causality,
                    v.ty.as_str(),
                    if integer {
                        "Integer or Boolean"
                    } else {
                        "Real"
                    }
                ));
                continue;
            }
        }
        fa |= side == "command" && field == "fa";
    }
    if !fa && errs.is_empty() {
        errs.push(
            "no FMU output gives the command's fa (an output named fa, or map = { VAR = \"fa\" })"
                .into(),
        );
    }
    if errs.is_empty() {
        Ok((ins, outs))
    } else {
        Err(format!(
            "cannot map its variables to the controller's fields: {}",
            errs.join("; ")
        ))
    }
}

/// The scenario's `params`: each a Real parameter of the FMU.
fn map_params(md: &ModelDescription, cfg: &FmuStage) -> Result<Vec<(u32, f64)>, String> {
    let mut errs = Vec::new();
    let mut out = Vec::new();
    for (name, &value) in &cfg.params {
        match md.variable(name) {
            Some(v) if v.causality == "parameter" && v.ty == VarType::Real => {
                out.push((v.value_reference, value))
            }
            Some(v) => errs.push(format!(
                "params: `{name}` is a {} {}, not a Real parameter",
                v.ty.as_str(),
                v.causality
            )),
            None => errs.push(format!("params: `{name}` is not a variable of the FMU")),
        }
    }
    if errs.is_empty() {
        Ok(out)
    } else {
        Err(errs.join("; "))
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
            Some(f) if !args.empty => Ok(Some(FmuController::load(f, role.binary())?)),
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write as _;
    use std::os::unix::fs::PermissionsExt;

    /// A zip at `dir/name` with modelDescription.xml and `files` (name, bytes).
    fn zip_of(dir: &Path, name: &str, files: &[(String, Vec<u8>)]) -> PathBuf {
        let p = dir.join(name);
        let mut z = zip::ZipWriter::new(std::fs::File::create(&p).unwrap());
        let opts = zip::write::SimpleFileOptions::default();
        z.start_file("modelDescription.xml", opts).unwrap();
        z.write_all(b"<fmiModelDescription/>").unwrap();
        for (n, b) in files {
            z.start_file(n.as_str(), opts).unwrap();
            z.write_all(b).unwrap();
        }
        z.finish().unwrap();
        p
    }

    const SMALL: Limits = Limits {
        bytes: 1000,
        entries: 5,
    };

    #[test]
    fn an_fmu_that_unpacks_past_the_size_cap_is_refused() {
        let t = tempfile::tempdir().unwrap();
        let ok = zip_of(t.path(), "ok.fmu", &[("a.bin".into(), vec![0; 900])]);
        let out = unpack_folder_in(t.path()).unwrap();
        assert_eq!(
            unpack(&ok, out.path(), SMALL).unwrap(),
            "<fmiModelDescription/>"
        );
        // 1001 bytes in two files (zeros: a few bytes compressed).
        let big = zip_of(
            t.path(),
            "big.fmu",
            &[
                ("a.bin".into(), vec![0; 600]),
                ("b.bin".into(), vec![0; 379]),
            ],
        );
        let out = unpack_folder_in(t.path()).unwrap();
        let e = unpack(&big, out.path(), SMALL).unwrap_err();
        assert!(e.contains("more than 1000 bytes"), "{e}");
        assert_eq!(MAX_UNPACKED_BYTES, 256 << 20);
    }

    #[test]
    fn an_fmu_of_too_many_entries_is_refused() {
        let t = tempfile::tempdir().unwrap();
        let files: Vec<_> = (0..5).map(|i| (format!("f{i}"), vec![1u8])).collect();
        let many = zip_of(t.path(), "many.fmu", &files);
        let out = unpack_folder_in(t.path()).unwrap();
        let e = unpack(&many, out.path(), SMALL).unwrap_err();
        assert!(e.contains("6 entries, more than the 5"), "{e}");
        assert_eq!(MAX_ENTRIES, 10_000);
    }

    #[test]
    fn the_unpack_folder_is_private_new_and_removed() {
        let t = tempfile::tempdir().unwrap();
        // What another user could have planted at the old, predictable name.
        let planted = t.path().join(format!("qcb-fmu-run-{}", std::process::id()));
        std::fs::create_dir(&planted).unwrap();
        let a = unpack_folder_in(t.path()).unwrap();
        let b = unpack_folder_in(t.path()).unwrap();
        assert_ne!(a.path(), b.path());
        assert_ne!(a.path(), planted.as_path());
        let mode = std::fs::metadata(a.path()).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o700, "{mode:o}");
        let gone = a.path().to_path_buf();
        drop(a);
        assert!(!gone.exists());
    }
}
