//! The `bench` command line: bad input gives one clear line naming the file and the key, exit
//! code 2 and no panic; good input gives the documented JSON.

use std::path::PathBuf;

use crate::common::bench;

fn tmp_scenario(name: &str, text: &str) -> PathBuf {
    let p = crate::common::shared_dir("cli").join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Runs `bench run FILE --in-process [extra]` and returns (exit code, stderr).
fn run_bad(file: &std::path::Path, extra: &[&str]) -> (i32, String) {
    let out = bench()
        .arg("run")
        .arg(file)
        .arg("--in-process")
        .args(extra)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_one_clear_line(code: i32, err: &str, file: &str, key: &str) {
    assert_eq!(code, 2, "exit code for {key}: stderr {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.contains(file), "names the file {file}: {err}");
    assert!(err.contains(key), "names the key {key}: {err}");
}

#[test]
fn bad_scenarios_give_one_line_naming_file_and_key_and_exit_2() {
    let cases = [
        ("unknown.toml", "[road]\nclas = \"B\"\n", "road.clas"),
        ("type.toml", "[road]\nspeed = \"fast\"\n", "road.speed"),
        ("mass.toml", "[plant]\nmu = -100.0\n", "plant.mu"),
        ("speed.toml", "[road]\nspeed = -20.0\n", "road.speed"),
        ("class.toml", "[road]\nclass = \"Z\"\n", "road.class"),
        ("nan.toml", "[sensor]\nr2 = nan\n", "sensor.r2"),
        ("ds0.toml", "[plant]\nds0 = 0.2\n", "plant.ds0"),
        ("syntax.toml", "[road\nclass = \"B\"\n", "line 1"),
    ];
    for (name, text, key) in cases {
        let f = tmp_scenario(name, text);
        let (code, err) = run_bad(&f, &[]);
        assert_one_clear_line(code, &err, name, key);
    }
}

/// Issue #25's probes: each of these ran to the end with exit 0 and a NaN ride scored as a
/// perfect one; RK4 at 0.1 ms cannot integrate them, which the validation now says up front.
/// A seed beyond TOML's integers blamed the scenario file; the error names the flag now. A
/// file larger than the cap (`/dev/zero`) is refused, naming it.
#[test]
fn scenarios_rk4_cannot_integrate_the_seed_flag_and_huge_files_are_named_with_exit_2() {
    let f = "scenarios/osmc_road_b.toml";
    for (set, key) in [
        ("plant.mu=1e-3", "plant.mu"),
        ("road.speed=1e6", "road.speed"),
        ("road.alpha=1e10", "road.alpha"),
        ("plant.k1s=1e300", "plant.k1s"),
    ] {
        let (code, err) = run_bad(std::path::Path::new(f), &["--set", set, "--no-record"]);
        assert_one_clear_line(code, &err, f, key);
        // Refused by the key's physical bounds (issue 35) before RK4's bound needs to.
        assert!(err.contains("must be within"), "{set}: {err}");
    }
    // Each key within its bounds, the car not integrable: RK4's bound refuses it.
    let (code, err) = run_bad(
        std::path::Path::new(f),
        &[
            "--set",
            "plant.mu=1",
            "--set",
            "plant.cbar=1e6",
            "--no-record",
        ],
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("cannot be integrated"), "{err}");
    let (code, err) = run_bad(
        std::path::Path::new(f),
        &["--seed", "9223372036854775808", "--no-record"],
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--seed") && !err.contains(f), "{err}");
    let (code, err) = run_bad(std::path::Path::new("/dev/zero"), &["--no-record"]);
    assert_one_clear_line(code, &err, "/dev/zero", "not a regular file");
}

#[test]
fn missing_file_and_bad_set_paths_exit_2() {
    let (code, err) = run_bad(std::path::Path::new("no/such/scenario.toml"), &[]);
    assert_one_clear_line(code, &err, "no/such/scenario.toml", "cannot read");
    let f = tmp_scenario("good.toml", "duration = 0.1\n");
    let (code, err) = run_bad(&f, &["--set", "road.colour=red"]);
    assert_one_clear_line(code, &err, "good.toml", "road.colour");
    let (code, err) = run_bad(&f, &["--set", "road.class=Q"]);
    assert_one_clear_line(code, &err, "good.toml", "road.class");
    let (code, err) = run_bad(&f, &["--set", "novalue"]);
    assert_one_clear_line(code, &err, "good.toml", "novalue");
}

#[test]
fn run_json_has_the_documented_keys_and_set_changes_the_run() {
    let f = tmp_scenario("json.toml", "duration = 0.5\n[estimator]\nds0_phase = true\nmax_time = 0.5\n[controller]\nkind = \"osmc\"\n");
    let run = |extra: &[&str]| {
        let mut cmd = bench();
        cmd.arg("run")
            .arg(&f)
            .arg("--in-process")
            .arg("--json")
            .arg("--no-record")
            .args(extra);
        crate::common::json_of(cmd)
    };
    let v = run(&[]);
    for key in [
        "accel_iso_rms_psd",
        "accel_iso_rms_time",
        "susp_defl_rms_mm",
        "susp_defl_max_mm",
        "tyre_defl_rms_mm",
        "tyre_defl_max_mm",
        "force_rms_n",
        "saturation_fraction",
        "ds0_estimate",
        "ds0_stop_time_s",
        "ds0_stop",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    let stop = v["ds0_stop"].as_str().unwrap();
    assert!(["rule", "max_time", "rejected"].contains(&stop), "{stop}");
    let c = run(&["--set", "road.class=C"]);
    assert!(c["accel_iso_rms_psd"].as_f64().unwrap() > v["accel_iso_rms_psd"].as_f64().unwrap());
    let seeds = bench()
        .arg("run")
        .arg(&f)
        .args(["--in-process", "--json", "--seeds", "3"])
        .output()
        .unwrap();
    let s: serde_json::Value = serde_json::from_slice(&seeds.stdout).unwrap();
    assert_eq!(s["runs"].as_array().unwrap().len(), 3);
    assert!(s["mean"]["accel_iso_rms_psd"].as_f64().unwrap() > 0.0);
    assert!(s["std"]["accel_iso_rms_psd"].as_f64().unwrap() > 0.0);
}

#[test]
fn design_json_reports_the_surface() {
    let out = bench()
        .args(["design", "--ds0", "-0.1519", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["C"].as_array().unwrap().len(), 4);
    assert_eq!(v["sliding_eigenvalues"].as_array().unwrap().len(), 3);
    assert!(v["care_residual"].as_f64().unwrap() < 1e-9);
    assert!((v["ms"].as_f64().unwrap() - 1250.17).abs() < 0.01);
    let out = bench().args(["design", "--ds0", "0.3"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// `bench latency` end to end (short rings): the JSON of issue 6 for every ring, the report and
/// its histogram, paced and unpaced. The figures themselves are not asserted (a benchmark
/// prints them); what is asserted is that every ring ran exactly its ticks and every quantity
/// was measured.
#[test]
fn bench_latency_prints_both_rings_and_writes_the_report() {
    let dir = crate::common::tmpdir("lat");
    let report = dir.join("lat.md");
    let root = env!("CARGO_MANIFEST_DIR");
    let out = bench()
        .current_dir(root)
        .env("QCB_IOX_BASE", crate::common::iox_base("lat"))
        .args([
            "latency",
            "--duration",
            "0.6",
            "--rounds",
            "2",
            "--pace",
            "max",
        ])
        .args(["--recorder", "both", "--json", "--report"])
        .arg(&report)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "bench latency failed: {err}");
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for ring in ["bench", "baseline", "bench_no_recorder"] {
        assert_eq!(j[ring]["ticks"], 600, "{ring}: {j}");
        // The same shape as `bench run --json`'s `timing`.
        let mut qs = vec![&j[ring]["loop_latency"]];
        for hop in [
            "release_to_plant",
            "plant_to_sensor",
            "sensor_to_estimator",
            "estimator_to_controller",
            "controller_to_plant",
        ] {
            qs.push(&j[ring]["hops"][hop]);
        }
        for q in qs {
            for p in ["p50", "p90", "p99", "p999", "max"] {
                assert!(q[p].as_f64().unwrap() > 0.0, "{ring}.{p}: {j}");
            }
        }
        // Not paced: no deadlines, so no jitter and no missed deadline.
        assert!(j[ring]["release_jitter"]["p50"].is_null(), "{j}");
        assert_eq!(j[ring]["missed_deadlines"], 0);
        assert!(j[ring]["ticks_per_s"].as_f64().unwrap() > 0.0);
    }
    assert!(j["bench"]["log_bytes"].as_u64().unwrap() > 0, "{j}");
    assert!(j["ratio"]["ticks_per_s"].as_f64().unwrap() > 0.0, "{j}");
    assert!(
        j["ratio_recorder_on_off"]["loop_latency"]["p50"].is_number(),
        "{j}"
    );
    let md = std::fs::read_to_string(&report).unwrap();
    assert!(md.contains("baseline (empty stages)"), "{md}");
    assert!(md.contains("lat_loop.svg"), "{md}");
    let svg = std::fs::read_to_string(dir.join("lat_loop.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") || svg.starts_with("<?xml"),
        "not an SVG"
    );
    assert!(svg.contains("loop latency"), "no axis label");

    // Paced, one round, no recorder: the jitter is measured and deadlines are counted.
    let out = bench()
        .current_dir(root)
        .env("QCB_IOX_BASE", crate::common::iox_base("lat"))
        .args([
            "latency",
            "--duration",
            "0.3",
            "--rounds",
            "1",
            "--pace",
            "realtime",
        ])
        .args(["--recorder", "off", "--json", "--no-report"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "bench latency (paced) failed: {err}");
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for ring in ["bench", "baseline"] {
        assert_eq!(j[ring]["ticks"], 300, "{j}");
        assert!(j[ring]["release_jitter"]["p50"].is_number(), "{j}");
        assert!(j[ring]["missed_deadlines"].is_u64(), "{j}");
    }
    assert!(j.get("bench_no_recorder").is_none());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_latency_rejects_bad_settings_with_exit_2() {
    for args in [
        &["--duration", "0"][..],
        &["--duration", "nan"],
        &["--rounds", "0"],
        &["--cpus", "x"],
        &["--cpus", "4096"],
        &["--recorder", "maybe"],
    ] {
        let out = bench()
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .arg("latency")
            .args(args)
            .arg("--no-report")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

/// Bad signal faults (`[[faults]]`): an unknown channel, a window outside the run, overlapping
/// faults on one channel, a delay longer than the run: one line naming the file and the key,
/// exit 2, in process and across processes alike.
#[test]
fn bad_signal_faults_give_one_line_naming_file_and_key_and_exit_2() {
    let base = "duration = 1.0\n";
    let cases = [
        (
            "sf_channel.toml",
            "[[faults]]\nchannel = \"meas.y9\"\nkind = \"stuck\"\nfrom = 0.1\nto = 0.2\n",
            "faults[0].channel",
        ),
        (
            "sf_window.toml",
            "[[faults]]\nchannel = \"meas.y2\"\nkind = \"stuck\"\nfrom = 0.5\nto = 1.5\n",
            "faults[0].to",
        ),
        (
            "sf_overlap.toml",
            "[[faults]]\nchannel = \"cmd.fa\"\nkind = \"scale\"\ngain = 0.5\nfrom = 0.1\nto = 0.5\n\
             [[faults]]\nchannel = \"cmd.fa\"\nkind = \"delay\"\nticks = 5\nfrom = 0.3\nto = 0.6\n",
            "faults[1]",
        ),
        (
            "sf_delay.toml",
            "[[faults]]\nchannel = \"cmd.fa\"\nkind = \"delay\"\nticks = 1000\nfrom = 0.1\nto = 0.6\n",
            "faults[0].ticks",
        ),
    ];
    for (name, body, key) in cases {
        let p = tmp_scenario(name, &format!("{base}{body}"));
        let (code, err) = run_bad(&p, &[]);
        assert_one_clear_line(code, &err, name, key);
        let out = bench().arg("run").arg(&p).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_one_clear_line(out.status.code().unwrap_or(-1), &err, name, key);
    }
}

/// A flag that does nothing in a mode is refused by the parser (exit 2, naming both flags),
/// not silently ignored; `--cpus` reads the same in every verb (`none` too).
#[test]
fn flags_that_do_nothing_in_a_mode_are_refused() {
    for (args, names) in [
        (
            &["--in-process", "--pace", "realtime"][..],
            ["--pace", "--in-process"],
        ),
        (&["--in-process", "--fifo"], ["--fifo", "--in-process"]),
        (
            &["--in-process", "--seeds", "2", "--out", "x"],
            ["--out", "--seeds"],
        ),
    ] {
        let out = bench()
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["run", "scenarios/passive_road_b.toml"])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        for n in names {
            assert!(err.contains(n), "{args:?}: {err}");
        }
    }
    for verb in [
        &["run", "scenarios/passive_road_b.toml"][..],
        &["latency"],
        &["soak"],
    ] {
        let out = bench()
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(verb)
            .args(["--cpus", "zero"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{verb:?}: {err}");
        assert!(
            err.contains("expected CPU numbers like 0 or 0,1, or none"),
            "{verb:?}: {err}"
        );
    }
}
