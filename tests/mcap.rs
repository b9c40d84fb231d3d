//! The run log: `bench run --out` writes one MCAP file; `bench score` recomputes the printed
//! metrics bit for bit; `bench replay` reproduces every output; `bench compare` finds the first
//! difference; the independent PyPI reader decodes every channel with the expected counts;
//! bad files give clear errors and no panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .output()
        .unwrap()
}

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qcbench-mcap-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

const SCENARIO: &str = "scenarios/osmc_road_b.toml";

fn run_logged(dir: &Path, extra: &[&str]) -> (serde_json::Value, PathBuf) {
    let mut args = vec![
        "run",
        SCENARIO,
        "--in-process",
        "--json",
        "--set",
        "duration=2.0",
        "--set",
        "estimator.max_time=1.0",
        "--out",
    ];
    let d = dir.to_str().unwrap();
    args.push(d);
    args.extend_from_slice(extra);
    (json(&bench(&args)), dir.join("run.mcap"))
}

#[test]
fn score_equals_the_printed_metrics_bit_for_bit() {
    let dir = tmpdir("score");
    let (run, log) = run_logged(&dir, &[]);
    let scored = json(&bench(&["score", log.to_str().unwrap(), "--json"]));
    let mut n = 0;
    for (k, v) in run.as_object().unwrap() {
        if let Some(x) = v.as_f64() {
            let y = scored[k]
                .as_f64()
                .unwrap_or_else(|| panic!("score lacks {k}"));
            assert_eq!(x.to_bits(), y.to_bits(), "{k}: run {x} vs score {y}");
            n += 1;
        }
    }
    assert!(n >= 15);
    assert_eq!(run["ds0_stop"], scored["ds0_stop"]);
}

#[test]
fn replay_without_changes_reproduces_every_output_and_with_changes_writes_a_new_log() {
    let dir = tmpdir("replay");
    let (_, log) = run_logged(&dir, &[]);
    let l = log.to_str().unwrap();
    for stages in [
        "estimator,controller",
        "plant,sensor,estimator,controller",
        "controller",
    ] {
        let v = json(&bench(&["replay", l, "--stages", stages, "--json"]));
        assert_eq!(v["identical"], true, "{stages}: {v}");
        assert_eq!(v["ticks"], 3000);
    }
    let out = dir.join("iosmc");
    let v = json(&bench(&[
        "replay",
        l,
        "--stages",
        "estimator,controller",
        "--set",
        "controller.kind=iosmc",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]));
    assert_eq!(v["open_loop"], true);
    assert!(v["outputs"]["cmd.fa"]["max_abs_diff"].as_f64().unwrap() > 0.0);
    assert_eq!(
        v["outputs"]["est.x2"]["max_abs_diff"].as_f64().unwrap(),
        0.0,
        "the estimator did not change"
    );
    // The new log differs from the old one first in the controller's output.
    let c = json(&bench(&[
        "compare",
        l,
        out.join("run.mcap").to_str().unwrap(),
        "--json",
    ]));
    assert!(
        c["first_physics_difference"]["field"]
            .as_str()
            .unwrap()
            .starts_with("cmd."),
        "{c}"
    );
    let same = json(&bench(&["compare", l, l, "--json"]));
    assert!(same["first_physics_difference"].is_null());
    let bad = bench(&["replay", l, "--stages", "wheel"]);
    assert_eq!(bad.status.code(), Some(2));
}

/// The PyPI `mcap` package (tests/requirements.txt) reads the file, decodes every channel
/// against its embedded schema and finds exactly one message per topic per tick.
#[test]
fn the_independent_python_reader_decodes_every_channel() {
    let dir = tmpdir("python");
    let (run, log) = run_logged(&dir, &[]);
    let ticks = run["ticks"].as_u64().unwrap();
    assert_eq!(ticks, 3000);
    let out = Command::new("python3")
        .args([
            "tests/check_mcap.py",
            log.to_str().unwrap(),
            "--ticks",
            &ticks.to_string(),
            "--jsonschema",
        ])
        .output()
        .expect("python3");
    assert!(
        out.status.success(),
        "the independent reader failed (install it with: python3 -m pip install -r tests/requirements.txt):\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn bad_logs_give_clear_errors_and_a_truncated_log_its_readable_prefix() {
    let dir = tmpdir("bad");
    let (_, log) = run_logged(&dir, &[]);
    let not = dir.join("not.mcap");
    std::fs::write(&not, "this is not an MCAP file\n").unwrap();
    let o = bench(&["score", not.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("not.mcap") && !err.contains("panicked"),
        "{err}"
    );
    let bytes = std::fs::read(&log).unwrap();
    for frac in [0.3, 0.6, 0.95] {
        let cut = dir.join(format!("cut{frac}.mcap"));
        std::fs::write(&cut, &bytes[..(bytes.len() as f64 * frac) as usize]).unwrap();
        let o = bench(&["score", cut.to_str().unwrap(), "--json"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("panicked"), "{err}");
        if o.status.success() {
            let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
            assert_eq!(v["truncated"], true);
            assert!(
                err.contains("warning") && err.contains("truncated"),
                "{err}"
            );
            assert!(v["ticks"].as_u64().unwrap() <= 3000);
        } else {
            assert_eq!(o.status.code(), Some(2), "{err}");
            assert!(err.contains(&format!("cut{frac}.mcap")), "{err}");
        }
    }
    let o = bench(&["score", "no/such/run.mcap"]);
    assert_eq!(o.status.code(), Some(2));
}
