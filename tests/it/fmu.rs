//! An FMI 2.0 co-simulation FMU as the controller stage (`qc_runtime::fmu`), end to end:
//! (a) the example FMU (`examples/fmu/linear`: C source and modelDescription.xml) is compiled
//!     with the system C compiler and zipped by `examples/fmu/build.sh`, as a user does, and a
//!     multi-process run with it in the controller's place is bit-identical to the Rust law
//!     `controller.kind = "linear"` on the same scenario and seed (`bench compare`), with the
//!     FMU stage's compute time in the timing and its hot loop allocation-free;
//! (b) FMPy, an independent FMI importer, validates and simulates the same FMU
//!     (`tests/check_fmu.py`; `fmpy` from tests/requirements.txt);
//! (c) the errors name the stage and what is wrong: not an FMU, a model-exchange-only FMU, no
//!     binary for this platform, variables that cannot be mapped, fmi2DoStep returning
//!     fmi2Error or fmi2Discard (with the tick, the status and the FMU's message), and an FMU too
//!     slow for the 1 ms deadline (its missed deadlines counted).

use serde_json::Value;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use crate::common::{assert_clean, iox_base, serial, BenchRun};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn work_dir() -> PathBuf {
    crate::common::shared_dir("fmu")
}

/// Builds the example FMU with `examples/fmu/build.sh OUT [CFLAGS...]`.
fn build_fmu(tag: &str, cflags: &[&str]) -> PathBuf {
    let out = work_dir().join(format!("{tag}.fmu"));
    let r = Command::new("sh")
        .arg(repo().join("examples/fmu/build.sh"))
        .arg(&out)
        .args(cflags)
        .output()
        .expect("sh must be on PATH");
    assert!(
        r.status.success(),
        "examples/fmu/build.sh {cflags:?} (needs cc and python3): {}{}",
        String::from_utf8_lossy(&r.stdout),
        String::from_utf8_lossy(&r.stderr)
    );
    out
}

/// The example FMU as the README builds it (once per test process).
fn linear_fmu() -> PathBuf {
    static FMU: OnceLock<PathBuf> = OnceLock::new();
    FMU.get_or_init(|| build_fmu("linear", &[])).clone()
}

/// A copy of the FMU `src` whose entries pass through `edit(name, bytes)` (None drops one),
/// plus `extra` entries.
fn repack(
    src: &Path,
    tag: &str,
    edit: impl Fn(&str, Vec<u8>) -> Option<Vec<u8>>,
    extra: &[(&str, &[u8])],
) -> PathBuf {
    let dst = work_dir().join(format!("{tag}.fmu"));
    let mut zin = zip::ZipArchive::new(std::fs::File::open(src).unwrap()).unwrap();
    let mut zout = zip::ZipWriter::new(std::fs::File::create(&dst).unwrap());
    let opts = zip::write::SimpleFileOptions::default();
    for i in 0..zin.len() {
        let mut f = zin.by_index(i).unwrap();
        if f.is_dir() {
            continue;
        }
        let name = f.name().unwrap().to_string();
        let mut bytes = Vec::new();
        f.read_to_end(&mut bytes).unwrap();
        if let Some(b) = edit(&name, bytes) {
            zout.start_file(name, opts).unwrap();
            zout.write_all(&b).unwrap();
        }
    }
    for (name, b) in extra {
        zout.start_file(*name, opts).unwrap();
        zout.write_all(b).unwrap();
    }
    zout.finish().unwrap();
    dst
}

/// A copy of the FMU with its modelDescription.xml edited.
fn with_model_description(tag: &str, edit: impl Fn(String) -> String) -> PathBuf {
    repack(
        &linear_fmu(),
        tag,
        |name, b| {
            Some(if name == "modelDescription.xml" {
                edit(String::from_utf8(b).unwrap()).into_bytes()
            } else {
                b
            })
        },
        &[],
    )
}

/// A scenario with the linear law's gains, and the FMU `fmu` with the same gains as the
/// controller (`stage_extra`: more keys of the FMU table).
fn scenario(
    tag: &str,
    head: &str,
    k: [f64; 4],
    fa_max: f64,
    fmu: &Path,
    stage_extra: &str,
) -> PathBuf {
    let text = format!(
        "{head}\n[controller]\nkind = \"linear\"\nfa_max = {fa_max:?}\n\n[controller.linear]\nk = [{:?}, {:?}, {:?}, {:?}]\n\n[stages]\n\
         controller = {{ fmu = {:?}, params = {{ k1 = {:?}, k2 = {:?}, k3 = {:?}, k4 = {:?}, fa_max = {fa_max:?} }}{stage_extra} }}\n",
        k[0], k[1], k[2], k[3], fmu.to_str().unwrap(), k[0], k[1], k[2], k[3]
    );
    let p = work_dir().join(format!("{tag}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// Runs the bench with a temporary folder (`TMPDIR`) of its own, and checks that the run left
/// nothing there (the stages' folder, the unpacked FMU, the resolved scenario), on every path:
/// a good run, an FMU refused at start-up, a stage killed by the watchdog.
fn bench(args: &[&str], base: &Path, env: &[(&str, &str)]) -> BenchRun {
    let tmp = tempfile::tempdir().unwrap();
    let mut cmd = crate::common::bench();
    cmd.args(args).current_dir(repo()).env("TMPDIR", tmp.path());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let r = crate::common::run_in_base(cmd, base);
    let left: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    assert!(left.is_empty(), "the run left {left:?}: {}", r.stderr);
    r
}

fn json(r: &BenchRun) -> Value {
    serde_json::from_str(&r.stdout).unwrap_or_else(|e| panic!("--json: {e}: {}", r.stdout))
}

use crate::common::physics_metrics as metrics;

// ---- (a) bit-identity ------------------------------------------------------------------------

#[test]
fn fmu_controller_is_bit_identical_to_the_rust_linear_law() {
    let _g = serial();
    // A full state feedback with a small fa_max (the clamp works both ways), after a d_s0 phase
    // (inactive ticks: the FMU is stepped, the command is zero).
    let k = [20000.0, -40000.0, -800.0, 3000.0];
    let scn = scenario(
        "twin",
        "seed = 22\nduration = 2.0\n[estimator]\nds0_phase = true\nmax_time = 0.5\n",
        k,
        300.0,
        &linear_fmu(),
        "",
    );
    let (a, b) = (work_dir().join("twin-fmu"), work_dir().join("twin-rust"));
    let base = iox_base("fmutwin");
    let s = scn.to_str().unwrap();
    // The FMU, four processes; QCB_ALLOC_CHECK makes a stage fail if its loop allocated.
    let r1 = bench(
        &["run", s, "--out", a.to_str().unwrap(), "--json"],
        &base,
        &[("QCB_ALLOC_CHECK", "1")],
    );
    assert_eq!(r1.code, 0, "{}", r1.stderr);
    assert_clean(&r1, &base);
    assert!(
        !r1.stderr.contains("FMU linear ["),
        "the FMU logged: {}",
        r1.stderr
    );
    // The Rust law: --in-process runs the built-in stages (the [stages] table is for runs of
    // separate processes).
    let r2 = bench(
        &[
            "run",
            s,
            "--in-process",
            "--out",
            b.to_str().unwrap(),
            "--json",
        ],
        &base,
        &[],
    );
    assert_eq!(r2.code, 0, "{}", r2.stderr);
    let (fmu, rust) = (json(&r1), json(&r2));
    assert_eq!(metrics(&fmu), metrics(&rust));
    let sat = fmu["saturation_fraction"].as_f64().unwrap();
    assert!(sat > 0.0 && sat < 1.0, "saturation fraction {sat}: {fmu}");
    assert_eq!(fmu["active_start_tick"], serde_json::json!(500), "{fmu}");
    let out = crate::common::bench()
        .args([
            "compare",
            b.join("run.mcap").to_str().unwrap(),
            a.join("run.mcap").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("physics: identical, bit for bit"), "{text}");
    // The FMU stage is timed like any stage.
    let t = &fmu["timing"]["stage"]["controller"];
    assert!(t["count"].as_u64().unwrap() >= 1999, "{t}");
    assert!(t["p50"].as_f64().unwrap() > 0.0, "{t}");
}

// ---- (b) FMPy ------------------------------------------------------------------------------

#[test]
fn fmpy_validates_and_simulates_the_example_fmu() {
    let out = Command::new("python3")
        .arg(repo().join("tests/check_fmu.py"))
        .arg(linear_fmu())
        .output()
        .expect("python3 must be on PATH");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "FMPy (pip install -r tests/requirements.txt): {text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["problems"], serde_json::json!([]), "{v}");
    assert_eq!(v["fmi_version"], "2.0", "{v}");
    assert_eq!(v["steps"], 2000, "{v}");
    assert_eq!(v["mismatch_count"], 0, "{v}");
    let sat = &v["saturated_pos_neg"];
    assert!(
        sat[0].as_u64().unwrap() > 0 && sat[1].as_u64().unwrap() > 0,
        "{v}"
    );
    assert!(v["negative_zero"].as_u64().unwrap() >= 1, "{v}");
    assert_eq!(v["simulate_rows"], 101, "{v}");
    assert_eq!(
        v["simulate_outputs"],
        serde_json::json!(["fa", "fa_raw", "saturated"]),
        "{v}"
    );
}

// ---- (c) errors ----------------------------------------------------------------------------

/// Runs `scn` (multi-process, no log); it must fail with exit 1, naming the controller stage.
fn failing_run(tag: &str, scn: &Path, extra: &[&str]) -> String {
    let _g = serial();
    let base = iox_base(tag);
    let mut args = vec!["run", scn.to_str().unwrap(), "--no-record"];
    args.extend_from_slice(extra);
    let r = bench(&args, &base, &[]);
    assert_eq!(r.code, 1, "{tag}: {}", r.stderr);
    assert!(r.stderr.contains("stage controller"), "{tag}: {}", r.stderr);
    assert_clean(&r, &base);
    r.stderr
}

const K: [f64; 4] = [0.0, 0.0, 0.0, 2500.0];
const HEAD: &str = "seed = 24\nduration = 1.0\n";

#[test]
fn a_file_that_is_not_an_fmu_is_named() {
    let fake = work_dir().join("notes.fmu");
    std::fs::write(&fake, "these are my notes, not an FMU\n").unwrap();
    let err = failing_run(
        "notfmu",
        &scenario("notfmu", HEAD, K, 2100.0, &fake, ""),
        &[],
    );
    assert!(
        err.contains(&format!(
            "FMU {}: not an FMU: it is not a zip archive",
            fake.display()
        )),
        "{err}"
    );
    assert!(err.contains("during start-up"), "{err}");
    // A zip without modelDescription.xml.
    let zip = repack(
        &linear_fmu(),
        "nomd",
        |n, b| (n != "modelDescription.xml").then_some(b),
        &[],
    );
    let err = failing_run("nomd", &scenario("nomd", HEAD, K, 2100.0, &zip, ""), &[]);
    assert!(
        err.contains("not an FMU: the archive has no modelDescription.xml"),
        "{err}"
    );
}

#[test]
fn a_model_identifier_that_climbs_out_of_the_archive_is_refused() {
    // Before: binaries/linux64/../../../x.so, a library outside the archive.
    let out = with_model_description("climb", |md| {
        assert!(md.contains("modelIdentifier=\"linear\""), "{md}");
        md.replace(
            "modelIdentifier=\"linear\"",
            "modelIdentifier=\"../../../x\"",
        )
    });
    let err = failing_run("climb", &scenario("climb", HEAD, K, 2100.0, &out, ""), &[]);
    assert!(
        err.contains("modelIdentifier \"../../../x\" is not a plain file name"),
        "{err}"
    );
}

#[test]
fn an_fmu_stage_killed_by_the_watchdog_leaves_no_unpacked_folder() {
    // The stalled controller is killed (SIGKILL after SIGTERM): its own clean-up never runs;
    // the bench removes the stages' folder once it has reaped them (checked by `bench`).
    let head = format!("{HEAD}[fault]\nstage = \"controller\"\ntick = 300\nkind = \"stall\"\n");
    let err = failing_run(
        "fmustall",
        &scenario("fmustall", &head, K, 2100.0, &linear_fmu(), ""),
        &["--watchdog-ms", "300"],
    );
    assert!(err.contains("watchdog"), "{err}");
}

#[test]
fn a_model_exchange_only_fmu_is_refused() {
    let me = with_model_description("meonly", |md| {
        let a = md.find("<CoSimulation").unwrap();
        let b = a + md[a..].find("/>").unwrap() + 2;
        format!(
            "{}<ModelExchange modelIdentifier=\"linear\"/>{}",
            &md[..a],
            &md[b..]
        )
    });
    let err = failing_run("meonly", &scenario("meonly", HEAD, K, 2100.0, &me, ""), &[]);
    assert!(
        err.contains("a model-exchange-only FMU (no <CoSimulation> in modelDescription.xml): the bench steps an FMU with fmi2DoStep and needs FMI 2.0 co-simulation"),
        "{err}"
    );
}

#[test]
fn an_fmu_without_a_binary_for_this_platform_is_named() {
    let win = repack(
        &linear_fmu(),
        "win",
        |n, b| (!n.starts_with("binaries/")).then_some(b),
        &[("binaries/win64/linear.dll", b"MZ")],
    );
    let err = failing_run("win", &scenario("win", HEAD, K, 2100.0, &win, ""), &[]);
    assert!(
        err.contains("no binary for this platform: binaries/linux64/linear.so is not in the archive (its binaries: win64/linear.dll)"),
        "{err}"
    );
}

#[test]
fn every_variable_that_cannot_be_mapped_is_named() {
    // The FMU's input x4 renamed (no such field), an Integer output mapped to a Real field, and a
    // map entry for a variable the FMU does not have: one error names all three.
    let renamed =
        with_model_description("renamed", |md| md.replace("name=\"x4\"", "name=\"v_body\""));
    let err = failing_run(
        "map",
        &scenario(
            "map",
            HEAD,
            K,
            2100.0,
            &renamed,
            ", map = { saturated = \"fa_raw\", nope = \"x1\" }",
        ),
        &[],
    );
    assert!(
        err.contains("cannot map its variables to the controller's fields"),
        "{err}"
    );
    assert!(
        err.contains("map: `nope` (-> x1) is not a variable of the FMU"),
        "{err}"
    );
    assert!(
        err.contains("`v_body` (input, Real): no field of the estimate has that name (x1, x2, x3, x4, ds0, p55, window_std, active, stop); map it with map = { v_body = \"FIELD\" }"),
        "{err}"
    );
    assert!(
        err.contains(
            "`saturated` (output): the FMU's type is Integer, the command's fa_raw needs Real"
        ),
        "{err}"
    );
    // Mapped by the scenario, the same FMU runs.
    let _g = serial();
    let base = iox_base("mapok");
    let scn = scenario(
        "mapok",
        "seed = 24\nduration = 0.5\n",
        K,
        2100.0,
        &renamed,
        ", map = { v_body = \"x4\" }",
    );
    let r = bench(&["run", scn.to_str().unwrap(), "--no-record"], &base, &[]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_clean(&r, &base);
}

#[test]
fn do_step_errors_name_the_tick_the_status_and_the_message() {
    for (tag, status, at) in [
        ("doerr", "fmi2Error", 300),
        ("dodiscard", "fmi2Discard", 200),
    ] {
        let fmu = build_fmu(
            tag,
            &[
                &format!("-DQCB_FAIL_AT={at}"),
                &format!("-DQCB_FAIL_STATUS={status}"),
            ],
        );
        let err = failing_run(tag, &scenario(tag, HEAD, K, 2100.0, &fmu, ""), &[]);
        let t = format!("{}", at as f64 / 1000.0);
        assert!(
            err.contains(&format!(
                "FMU {}: fmi2DoStep at tick {at} (t = {t} s) returned {status}; the FMU logged ({status}): linear: injected failure at step {at} (t = {t} s, h = 0.001 s)",
                fmu.display()
            )),
            "{err}"
        );
        // The FMU's log line, as it came, and the bench's account of the stage.
        assert!(
            err.contains(&format!(
                "qc-controller: FMU linear [logStatusError] {status}: linear: injected failure"
            )),
            "{err}"
        );
        assert!(
            err.contains(&format!("exited with status 1 at tick {at}")),
            "{err}"
        );
    }
}

/// Issue #25: an FMU output of NaN ran to the end and scored as a perfect ride. The plant
/// rejects the force at the tick it arrives, naming the controller; the run exits 1.
#[test]
fn an_fmu_output_of_nan_is_rejected_by_the_plant_naming_the_controller() {
    let _g = serial();
    let fmu = build_fmu("nan", &["-DQCB_NAN_AT=200"]);
    let scn = scenario("nan", HEAD, K, 2100.0, &fmu, "");
    let base = iox_base("nan");
    let r = bench(&["run", scn.to_str().unwrap(), "--no-record"], &base, &[]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr.contains("bench: error: tick 201: the plant rejects the force of command 200 from the controller: command.fa = NaN is not a finite number"),
        "{}",
        r.stderr
    );
    assert_clean(&r, &base);
}

#[test]
fn an_fmu_too_slow_for_the_deadline_is_counted_in_missed_deadlines() {
    let _g = serial();
    // 1.5 ms of work per 1 ms step: every tick misses its deadline; the run goes on and counts.
    let fmu = build_fmu("slow", &["-DQCB_SLOW_US=1500"]);
    // 0.5 s: the shortest run the PSD scores is 0.422 s.
    let scn = scenario("slow", "seed = 25\nduration = 0.5\n", K, 2100.0, &fmu, "");
    let base = iox_base("slow");
    let r = bench(
        &[
            "run",
            scn.to_str().unwrap(),
            "--pace",
            "realtime",
            "--no-record",
            "--json",
        ],
        &base,
        &[],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_clean(&r, &base);
    let t = &json(&r)["timing"];
    assert_eq!(t["ticks"], 500, "{t}");
    let missed = t["missed_deadlines"].as_u64().unwrap();
    assert!(missed >= 420, "missed deadlines {missed}: {t}");
    assert!(
        t["stage"]["controller"]["p50"].as_f64().unwrap() >= 1500.0,
        "{t}"
    );
    assert!(t["realtime_factor"].as_f64().unwrap() < 0.8, "{t}");
    // Issue #25: over the budget on every tick, the FMU is named for the misses (not the
    // release jitter that its lateness piles up, nor a hop).
    let causes = &json(&r)["attribution"]["misses"]["causes"];
    assert!(
        causes["controller compute"].as_u64().unwrap_or(0) >= missed * 9 / 10,
        "{causes}"
    );
}
