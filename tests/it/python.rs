//! The Python side of the wire contract (`python/`, `examples/python/`), end to end:
//! (a) the `ctypes` mirrors have the Rust wire types' sizes, alignments, field offsets and
//!     iceoryx2 type names (and the checker fails when one differs);
//! (b) a Python controller, installed with `pip install ./python` into a virtual environment,
//!     runs in the loop: `passive.py` and `linear.py` give runs bit-identical to the Rust
//!     controllers with the same law (`bench compare` of the two MCAP logs), `skyhook.py` runs
//!     at 1 kHz under `--pace realtime` with its compute time and hops in the timing;
//! (c) the errors a Python user meets name the stage: iceoryx2 missing or of another version, a
//!     step that raises (with the traceback's last line), a step that returns the wrong type,
//!     a stage that never connects (the start-up timeout);
//! (d) SIGTERM ends a Python stage with 128 + 15, and nothing of a run is left in /dev/shm.
//!
//! The virtual environment is made once per test run under the target dir (`python3 -m venv`,
//! then `pip install ./python`, which pulls `iceoryx2==0.10.0` from PyPI and builds the native
//! log reader; tests/it/common/python_env.rs) and reused while the package's sources do not
//! change. A scenario names its controller as a user does,
//! `["python3", "examples/python/skyhook.py"]`, with the venv first on the bench's PATH and the
//! repository as its working directory. The runs are serialised (four processes each on a
//! shared 2-core machine) and each has its own iceoryx2 base.

use iceoryx2::prelude::ZeroCopySend;
use qc_scenario::Scenario;
use qc_session::orchestrator::{run_multiprocess, MpError, MpOptions};
use qc_wire::{
    Command as CommandBody, CommandMsg, Estimate, EstimateMsg, Header, MeasMsg, Measurement,
    PlantMsg, PlantSample, TickMsg,
};
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{assert_clean, iox_base, serial, BenchRun};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

// ---- (a) layout --------------------------------------------------------------------------

/// Size, alignment, iceoryx2 type name and field offsets (in declaration order) of a wire type.
/// The destructuring without `..` stops the build when a Rust field is not listed here.
macro_rules! layout {
    ($t:ident { $($f:ident),* $(,)? }) => {{
        #[allow(unused_variables)]
        let $t { $($f),* } = $t::default();
        (
            stringify!($t),
            json!({
                // SAFETY: type_name only returns the type's fixed name.
                "type_name": unsafe { <$t as ZeroCopySend>::type_name() },
                "size": std::mem::size_of::<$t>(),
                "align": std::mem::align_of::<$t>(),
                "fields": [ $( [stringify!($f), std::mem::offset_of!($t, $f)] ),* ],
            }),
        )
    }};
}

fn rust_layout() -> serde_json::Map<String, Value> {
    type Command = CommandBody;
    let all = [
        layout!(Header {
            tick,
            publish_ns,
            input_recv_ns,
            cmd_recv_ns,
            flags,
            _pad
        }),
        layout!(PlantSample {
            x1,
            x2,
            x3,
            x4,
            zr,
            w,
            acc_u,
            acc_s,
            fa_applied
        }),
        layout!(Measurement {
            acc_u,
            acc_s,
            fa_applied
        }),
        layout!(Estimate {
            x1,
            x2,
            x3,
            x4,
            ds0,
            p55,
            window_std,
            active,
            stop
        }),
        layout!(Command {
            fa,
            fa_raw,
            u,
            s,
            ex_abs,
            active,
            saturated
        }),
        layout!(TickMsg { hdr, deadline_ns }),
        layout!(PlantMsg { hdr, body }),
        layout!(MeasMsg { hdr, body }),
        layout!(EstimateMsg { hdr, body }),
        layout!(CommandMsg { hdr, body }),
    ];
    all.into_iter().map(|(n, v)| (n.to_string(), v)).collect()
}

/// Runs the Python layout checker (system python3, the package from the source tree: it needs
/// only ctypes) on a Rust description.
fn check_layout(desc: &Value) -> (i32, String) {
    let mut child = Command::new("python3")
        .arg(repo().join("python/tests/check_layout.py"))
        .env("PYTHONPATH", repo().join("python"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 must be on PATH");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(desc.to_string().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code().unwrap_or(-1), text)
}

#[test]
fn layout_python_mirrors_equal_the_rust_wire_types() {
    let rust = Value::Object(rust_layout());
    let (code, text) = check_layout(&rust);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("10 wire types identical"), "{text}");

    // The checker fails on each kind of drift, naming it.
    let mut bad = rust.clone();
    bad["CommandMsg"]["size"] = json!(96);
    bad["Estimate"]["fields"][7] = json!(["active", 60]);
    bad["EstimateMsg"]["type_name"] = json!("qcbench::EstimateMsgV2");
    let (code, text) = check_layout(&bad);
    assert_eq!(code, 1, "{text}");
    assert!(
        text.contains("CommandMsg: size is 96 in Rust, 88 in Python"),
        "{text}"
    );
    assert!(
        text.contains("Estimate.active: offset 60 in Rust, 56 in Python"),
        "{text}"
    );
    assert!(text.contains("EstimateMsg: type_name"), "{text}");
    let mut bad = rust.clone();
    bad["Command"]["fields"]
        .as_array_mut()
        .unwrap()
        .push(json!(["extra", 48]));
    bad.as_object_mut()
        .unwrap()
        .insert("NewMsg".into(), rust["TickMsg"].clone());
    let (code, text) = check_layout(&bad);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("Command: fields are"), "{text}");
    assert!(
        text.contains("NewMsg: a Rust wire type without a Python mirror"),
        "{text}"
    );
}

// ---- the virtual environment -------------------------------------------------------------

/// The clean venv's bin folder (`pip install ./python`; tests/it/common/python_env.rs).
fn venv_bin() -> PathBuf {
    crate::common::venv_bin(crate::common::Venv::Clean)
}

fn path_with_venv() -> String {
    format!(
        "{}:{}",
        venv_bin().display(),
        std::env::var("PATH").unwrap_or_default()
    )
}

/// Without a Rust toolchain `pip install ./python` stops, saying what to install: the package's
/// backend is maturin's with its download of a temporary toolchain turned off, so maturin
/// names cargo and rustup (python/build_backend/qcbench_build.py). Only the venv is on PATH.
#[test]
fn pip_install_without_a_rust_toolchain_says_to_install_rust_with_rustup() {
    let bin = venv_bin();
    let out = crate::common::pip_install(&bin, &[repo().join("python").to_str().unwrap()])
        .env("PATH", &bin)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{text}");
    assert!(
        text.contains("Cargo, the Rust package manager, is not installed or is not on PATH"),
        "{text}"
    );
    assert!(text.contains("https://rustup.rs"), "{text}");
    assert!(!text.contains("Downloading rustup"), "{text}");
    // The installed package is still the one built before.
    let ok = Command::new(bin.join("python3"))
        .args([
            "-c",
            "import qcbench.log._native as n; print(n.__version__)",
        ])
        .current_dir(std::env::temp_dir())
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
}

// ---- runs through the bench binary ---------------------------------------------------------

fn work_dir() -> PathBuf {
    crate::common::shared_dir("py")
}

/// The `[stages] controller` value that runs `args` (a program and its arguments, relative
/// paths relative to the repository).
fn stage_value(args: &[&str]) -> String {
    let items: Vec<String> = args.iter().map(|a| format!("{a:?}")).collect();
    format!("[{}]", items.join(", "))
}

fn write_scenario(tag: &str, text: &str) -> PathBuf {
    let p = work_dir().join(format!("{tag}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn bench_env(args: &[&str], base: &Path, env: &[(&str, &str)]) -> BenchRun {
    let mut cmd = crate::common::bench();
    cmd.args(args)
        .current_dir(repo())
        .env("PATH", path_with_venv());
    for (k, v) in env {
        cmd.env(k, v);
    }
    crate::common::run_in_base(cmd, base)
}

fn bench(args: &[&str], base: &Path) -> BenchRun {
    bench_env(args, base, &[])
}

fn run_json(scn: &Path, out_dir: &Path, extra: &[&str], base: &Path) -> (BenchRun, Value) {
    let mut args = vec![
        "run",
        scn.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--json",
    ];
    args.extend_from_slice(extra);
    let r = bench(&args, base);
    assert_eq!(r.code, 0, "bench run {}: {}", scn.display(), r.stderr);
    let v: Value = serde_json::from_str(&r.stdout)
        .unwrap_or_else(|e| panic!("bench run --json: {e}: {}", r.stdout));
    (r, v)
}

use crate::common::physics_metrics as metrics;

/// `bench compare A B` finds no physics difference (text and JSON).
fn assert_bit_identical(a: &Path, b: &Path) {
    let out = crate::common::bench()
        .args(["compare", a.to_str().unwrap(), b.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("physics: identical, bit for bit"),
        "{}: {text}",
        a.display()
    );
    let out = crate::common::bench()
        .args([
            "compare",
            a.to_str().unwrap(),
            b.to_str().unwrap(),
            "--json",
        ])
        .output()
        .unwrap();
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["first_physics_difference"].is_null(), "{v}");
}

/// The Python run of an example scenario and the Rust run of the same scenario without its
/// `[stages]` (the Rust law of `controller.kind`), same seed and `--set`s: bit-identical logs.
fn python_twin_is_bit_identical(tag: &str, example: &str, sets: &[&str]) -> (Value, Value) {
    let _g = serial();
    let py_scn = repo().join(example);
    let text = std::fs::read_to_string(&py_scn).unwrap();
    let at = text
        .find("\n[stages]")
        .expect("the example ends with its [stages]");
    let rust_scn = write_scenario(&format!("{tag}-rust"), &text[..at]);
    let mut extra = Vec::new();
    for s in sets {
        extra.extend(["--set", s]);
    }
    let (a, b) = (
        work_dir().join(format!("{tag}-rust")),
        work_dir().join(format!("{tag}-py")),
    );
    let base = iox_base(tag);
    let (r1, rust) = run_json(&rust_scn, &a, &extra, &base);
    assert_clean(&r1, &base);
    let (r2, py) = run_json(&py_scn, &b, &extra, &base);
    assert_clean(&r2, &base);
    assert_bit_identical(&a.join("run.mcap"), &b.join("run.mcap"));
    (rust, py)
}

#[test]
fn passive_py_is_bit_identical_to_the_rust_passive_controller() {
    // With the d_s0 phase: the loop publishes Command() before the active phase.
    let (rust, py) = python_twin_is_bit_identical(
        "passive",
        "examples/python/passive.toml",
        &["duration=2", "estimator.max_time=0.5", "seed=21"],
    );
    assert_eq!(py["active_ticks"], json!(2000), "{py}");
    assert_eq!(py["active_start_tick"], json!(500), "{py}");
    assert_eq!(metrics(&rust), metrics(&py));
    // Issue #25: the scenario says `kind = "passive"` (for its Rust twin), yet the logged run
    // had the Python controller: the report names it and compares it with the passive twin,
    // rather than "no controller".
    let log = work_dir().join("passive-py").join("run.mcap");
    let dir = work_dir().join("passive-py-report");
    let o = crate::common::bench()
        .args([
            "report",
            log.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("passive.py"), "{md}");
    assert!(!md.contains("has no controller"), "{md}");
}

#[test]
fn linear_py_is_bit_identical_to_the_rust_linear_controller() {
    // A full state feedback with a small fa_max: the actuator saturates on some ticks (the
    // clamp is exercised both ways), after a d_s0 phase (inactive ticks).
    let (rust, py) = python_twin_is_bit_identical(
        "linear",
        "examples/python/linear.toml",
        &[
            "duration=2",
            "seed=22",
            "estimator.ds0_phase=true",
            "estimator.max_time=0.5",
            "controller.fa_max=300",
            "controller.linear.k=[20000.0, -40000.0, -800.0, 3000.0]",
        ],
    );
    let sat = py["saturation_fraction"].as_f64().unwrap();
    assert!(sat > 0.0 && sat < 1.0, "saturation fraction {sat}: {py}");
    assert!(py["force_rms_n"].as_f64().unwrap() > 0.0, "{py}");
    assert_eq!(metrics(&rust), metrics(&py));
}

#[test]
fn skyhook_py_runs_at_1_khz_with_its_timing() {
    let _g = serial();
    let base = iox_base("sky");
    let (r, v) = run_json(
        &repo().join("examples/python/skyhook.toml"),
        &work_dir().join("skyhook"),
        &["--pace", "realtime", "--set", "duration=2"],
        &base,
    );
    assert_clean(&r, &base);
    assert!(v["force_rms_n"].as_f64().unwrap() > 0.0, "{v}");
    let t = &v["timing"];
    assert_eq!(t["ticks"], json!(2000), "{t}");
    assert_eq!(t["paced"], json!(true), "{t}");
    // The Python stage's compute time and its hops are measured like any stage's.
    for q in [
        &t["stage"]["controller"],
        &t["hops"]["estimator_to_controller"],
        &t["hops"]["controller_to_plant"],
    ] {
        assert!(q["count"].as_u64().unwrap() >= 1999, "{t}");
        assert!(q["p50"].as_f64().unwrap() > 0.0, "{t}");
    }
}

// ---- (c) errors ----------------------------------------------------------------------------

fn script(tag: &str, text: &str) -> PathBuf {
    let p = work_dir().join(format!("{tag}.py"));
    std::fs::write(&p, text).unwrap();
    p
}

/// Runs a scenario whose controller is `args`; the run must fail (exit 1).
fn failing_run(tag: &str, args: &[&str], env: &[(&str, &str)]) -> String {
    let _g = serial();
    let scn = write_scenario(
        tag,
        &format!(
            "seed = 24\nduration = 1.0\n[stages]\ncontroller = {}\n",
            stage_value(args)
        ),
    );
    let base = iox_base(tag);
    let r = bench_env(&["run", scn.to_str().unwrap(), "--no-record"], &base, env);
    assert_eq!(r.code, 1, "{tag}: {}", r.stderr);
    assert!(
        r.stderr.contains("stage controller"),
        "{tag}: the bench names the stage: {}",
        r.stderr
    );
    assert_clean(&r, &base);
    r.stderr
}

#[test]
fn a_step_that_raises_is_named_with_the_traceback_s_last_line() {
    let s = script(
        "raises",
        "from qcbench import Command, run_stage\n\
         def step(tick, e):\n    if tick == 300:\n        raise ZeroDivisionError(f'gain blew up at {tick}')\n    \
         return Command(fa=0.0)\n\
         run_stage('controller', step)\n",
    );
    let err = failing_run("raises", &["python3", s.to_str().unwrap()], &[]);
    assert!(err.contains("Traceback (most recent call last)"), "{err}");
    assert!(
        err.contains("ZeroDivisionError: gain blew up at 300"),
        "{err}"
    );
    assert!(
        err.contains("controller stage (raises.py): run ")
            && err.contains("step raised at tick 300: ZeroDivisionError: gain blew up at 300"),
        "{err}"
    );
    assert!(err.contains("exited with status 1 at tick 300"), "{err}");
}

/// Issue #25: a controller that returns `Command(fa=nan)` ran to the end with exit 0 and a
/// NaN ride scored as a perfect one (`accel_iso_rms_psd 0`, "Not uncomfortable"). The plant
/// rejects the force at the tick it arrives, naming the controller; the run exits 1; its log
/// holds the ticks before, and `bench score` of it says the run is incomplete.
#[test]
fn a_nan_force_is_rejected_by_the_plant_at_the_tick_it_arrives_naming_the_controller() {
    let _g = serial();
    let s = script(
        "nanforce",
        "from qcbench import Command, run_stage\n\
         def step(tick, e):\n    return Command(fa=float('nan') if tick == 300 else 0.0)\n\
         run_stage('controller', step)\n",
    );
    let scn = write_scenario(
        "nanforce",
        &format!(
            "seed = 25\nduration = 1.0\n[stages]\ncontroller = {}\n",
            stage_value(&["python3", s.to_str().unwrap()])
        ),
    );
    let base = iox_base("nanforce");
    let out = work_dir().join("nanforce-out");
    let _ = std::fs::remove_dir_all(&out);
    let r = bench(
        &[
            "run",
            scn.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ],
        &base,
    );
    assert_eq!(r.code, 1, "{}", r.stderr);
    let want = "tick 301: the plant rejects the force of command 300 from the controller: command.fa = NaN is not a finite number";
    assert!(
        r.stderr.contains(&format!("bench: error: {want}")),
        "{}",
        r.stderr
    );
    assert!(r.stdout.is_empty(), "no metrics: {}", r.stdout);
    assert!(
        r.stderr
            .contains("holds the 301 ticks completed before the failure"),
        "{}",
        r.stderr
    );
    assert_clean(&r, &base);
    let log = out.join("run.mcap");
    let scored = crate::common::bench()
        .args(["score", log.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&scored.stderr);
    // The log's last tick holds the NaN command: no metrics over it.
    assert_eq!(scored.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no metrics over a non-finite signal") && err.contains(want),
        "{err}"
    );
}

#[test]
fn a_step_that_returns_the_wrong_type_is_named_with_the_tick_and_the_type() {
    let s = script(
        "wrongtype",
        "from qcbench import run_stage\n\
         def step(tick, e):\n    return -1500.0 * e.x4\n\
         run_stage('controller', step)\n",
    );
    let err = failing_run("wrongtype", &["python3", s.to_str().unwrap()], &[]);
    assert!(
        err.contains("controller stage (wrongtype.py)")
            && err.contains("step returned builtins.float at tick 0; expected qcbench.Command"),
        "{err}"
    );
}

#[test]
fn iceoryx2_missing_or_of_another_version_is_a_clear_error() {
    // Missing: the venv's python without site-packages, qcbench from the source tree.
    let pythonpath = repo().join("python");
    let err = failing_run(
        "noiox",
        &["python3", "-S", "examples/python/passive.py"],
        &[("PYTHONPATH", pythonpath.to_str().unwrap())],
    );
    assert!(
        err.contains(
            "controller stage (passive.py): the Python package iceoryx2==0.10.0 is required"
        ) && err.contains("it is not installed"),
        "{err}"
    );
    assert!(err.contains("during start-up"), "{err}");
    // Another version: a distribution of iceoryx2 0.9.3 found first on the path.
    let fake = work_dir().join("fake-site");
    let info = fake.join("iceoryx2-0.9.3.dist-info");
    std::fs::create_dir_all(&info).unwrap();
    std::fs::write(
        info.join("METADATA"),
        "Metadata-Version: 2.1\nName: iceoryx2\nVersion: 0.9.3\n",
    )
    .unwrap();
    let err = failing_run(
        "oldiox",
        &["python3", "examples/python/passive.py"],
        &[("PYTHONPATH", fake.to_str().unwrap())],
    );
    assert!(
        err.contains("iceoryx2==0.10.0 is required") && err.contains("it is version 0.9.3"),
        "{err}"
    );
}

#[test]
fn a_stage_that_never_connects_is_named_by_the_start_up_timeout() {
    let _g = serial();
    // A script that imports the package but never calls run_stage.
    let s = script(
        "noconnect",
        "import time, qcbench\nwhile True:\n    time.sleep(1)\n",
    );
    let id = format!("p{:x}-nc", std::process::id());
    let text = format!(
        "seed = 25\nduration = 1.0\n[stages]\ncontroller = {}\n",
        stage_value(&[
            venv_bin().join("python3").to_str().unwrap(),
            s.to_str().unwrap()
        ])
    );
    let scn = Scenario::from_toml_str(&text, "noconnect").unwrap();
    let path = write_scenario("noconnect", &scn.to_toml_string());
    let opts = MpOptions {
        run_id: Some(id.clone()),
        stage_program: PathBuf::from(env!("CARGO_BIN_EXE_bench")),
        connect_timeout: Duration::from_secs(3),
        ..MpOptions::default()
    };
    let t = Instant::now();
    let err = match run_multiprocess(&scn, &path, &opts) {
        Err(e) => e,
        Ok(_) => panic!("a run without a controller succeeded"),
    };
    assert!(t.elapsed() < Duration::from_secs(15), "{:?}", t.elapsed());
    assert!(matches!(err, MpError::Connect { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("did not connect in time: stage controller did not connect;")
            && msg.contains("command: 0/1 publishers"),
        "{msg}"
    );
    assert!(!msg.contains("stage estimator"), "{msg}");
}

// ---- (d) signals ---------------------------------------------------------------------------

/// The pid of a live process that is a child of `parent` and whose command line contains `s`.
fn child_with(parent: u32, s: &str, until: Instant) -> u32 {
    loop {
        for e in std::fs::read_dir("/proc").unwrap().flatten() {
            let Some(pid) = e.file_name().to_str().and_then(|x| x.parse::<u32>().ok()) else {
                continue;
            };
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
            let ppid = stat
                .rsplit_once(')')
                .and_then(|(_, r)| r.split_whitespace().nth(1))
                .and_then(|x| x.parse::<u32>().ok());
            if ppid != Some(parent) {
                continue;
            }
            let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            if String::from_utf8_lossy(&cmdline).contains(s) {
                return pid;
            }
        }
        assert!(Instant::now() < until, "no child of {parent} runs {s}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn sigterm_ends_a_python_stage_with_128_plus_15_and_the_bench_names_it() {
    let _g = serial();
    let scn = write_scenario(
        "sigterm",
        &format!(
            "seed = 26\nduration = 60.0\n[stages]\ncontroller = {}\n",
            stage_value(&["python3", "examples/python/skyhook.py"])
        ),
    );
    let base = iox_base("term");
    let child = crate::common::bench()
        .args([
            "run",
            scn.to_str().unwrap(),
            "--pace",
            "realtime",
            "--no-record",
        ])
        .current_dir(repo())
        .env("QCB_IOX_BASE", &base)
        .env("PATH", path_with_venv())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let py = child_with(pid, "skyhook.py", Instant::now() + Duration::from_secs(30));
    // Wait until the Python stage has opened the run's services (it maps their shared memory;
    // its signal handlers are installed before that).
    let until = Instant::now() + Duration::from_secs(30);
    while !std::fs::read_to_string(format!("/proc/{py}/maps"))
        .unwrap_or_default()
        .contains(&format!("/dev/shm/qcb_{pid}-"))
    {
        assert!(
            Instant::now() < until,
            "the Python stage never opened its services"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: plain kill(2) of our grandchild.
    unsafe { libc::kill(py as i32, libc::SIGTERM) };
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("stage controller") && stderr.contains("exited with status 143"),
        "{stderr}"
    );
    let r = BenchRun {
        code: 1,
        stdout: String::new(),
        stderr,
        pid,
        took: Duration::ZERO,
    };
    assert_clean(&r, &base);
}

// ---- (e) what a controller cannot make the bench believe (issue 35) -------------------------

/// A Python controller that sees every tick and never sets `active` (or sets it on the last 2
/// ticks only): the ride never happened. The run, `bench score` and `bench report` of its log
/// exit 1, naming the scored window (they exited 0 with every metric 0, "Not uncomfortable").
#[test]
fn a_controller_that_never_acts_scores_as_no_ride() {
    let _g = serial();
    for (tag, body) in [
        ("nvr", "return Command(fa=0.0)"),
        (
            "lst2",
            "return Command(fa=0.0, active=1 if tick >= 998 else 0)",
        ),
    ] {
        let py = script(
            tag,
            &format!(
                "from qcbench import Command, run_stage\n\ndef step(tick, estimate):\n    {body}\n\nrun_stage(\"controller\", step, every_tick=True)\n"
            ),
        );
        let scn = write_scenario(
            tag,
            &format!(
                "seed = 3\nduration = 1.0\n[stages]\ncontroller = {}\n",
                stage_value(&["python3", py.to_str().unwrap()])
            ),
        );
        let out = work_dir().join(format!("{tag}-run"));
        let _ = std::fs::remove_dir_all(&out);
        let base = iox_base(tag);
        let r = bench(
            &["run", scn.to_str().unwrap(), "--out", out.to_str().unwrap()],
            &base,
        );
        assert_eq!(r.code, 1, "{tag}: {}", r.stderr);
        assert!(
            r.stderr.contains("the scored window"),
            "{tag}: {}",
            r.stderr
        );
        assert!(r.stdout.is_empty(), "{tag}: {}", r.stdout);
        assert_clean(&r, &base);
        let log = out.join("run.mcap");
        for verb in [vec!["score"], vec!["score", "--partial"], vec!["report"]] {
            let mut args = verb.clone();
            args.push(log.to_str().unwrap());
            let rout = work_dir().join(format!("{tag}-report"));
            if verb[0] == "report" {
                args.extend(["--out", rout.to_str().unwrap()]);
            }
            let s = bench(&args, &base);
            assert_eq!(s.code, 1, "{tag}: bench {verb:?}: {}{}", s.stdout, s.stderr);
            assert!(
                s.stderr.contains("the scored window") && s.stderr.contains("too short"),
                "{tag}: bench {verb:?}: {}",
                s.stderr
            );
        }
    }
}

/// The actuator is the plant's: a Python controller that commands 60 kN either way, tick by
/// tick, and says `saturated = 0` gets at most `fa_max` from the plant, and the bench counts
/// the saturation itself (a Python skyhook scored force_rms_n 3312 against fa_max 2100 and
/// saturation_fraction 0). The command does not depend on the estimate, so the figures are
/// exact whatever the estimator.
#[test]
fn the_plant_applies_at_most_fa_max_whatever_an_external_controller_commands() {
    let _g = serial();
    let py = script(
        "hard_skyhook",
        "from qcbench import Command, run_stage\n\ndef step(tick, estimate):\n    fa = 60000.0 if tick % 2 == 0 else -60000.0\n    return Command(fa=fa, fa_raw=fa, saturated=0)\n\nrun_stage(\"controller\", step)\n",
    );
    let scn = write_scenario(
        "hard_skyhook",
        &format!(
            "seed = 3\nduration = 2.0\n[stages]\ncontroller = {}\n",
            stage_value(&["python3", py.to_str().unwrap()])
        ),
    );
    let base = iox_base("hsky");
    let out = work_dir().join("hard_skyhook-run");
    let _ = std::fs::remove_dir_all(&out);
    let (r, v) = run_json(&scn, &out, &[], &base);
    assert_clean(&r, &base);
    let force = v["force_rms_n"].as_f64().unwrap();
    let sat = v["saturation_fraction"].as_f64().unwrap();
    assert!((force - 2100.0).abs() < 1e-6, "{v}");
    assert_eq!(sat, 1.0, "the bench counts the saturation itself: {v}");
    // The log holds the force requested (/command) and the force applied (/plant).
    let log = qc_analysis::log_analysis::read_physics(&out.join("run.mcap")).unwrap();
    let requested = log
        .records
        .iter()
        .map(|r| r.cmd.fa.abs())
        .fold(0.0, f64::max);
    let applied = log
        .records
        .iter()
        .map(|r| r.plant.fa_applied.abs())
        .fold(0.0, f64::max);
    assert!(requested > 2100.0, "{requested}");
    assert_eq!(applied, 2100.0);
}
