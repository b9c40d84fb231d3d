//! `bench bound`: each log's d_s0 estimate against the maximum-likelihood fit of its phase's
//! window and the information bound. The estimate it reads back is the one `bench score` scores;
//! a log without a phase is bad input (exit 2), a log of a run that did not complete has no
//! bound (exit 1); both name the log.

use crate::common::{bench, json_of, tmpdir};
use std::path::{Path, PathBuf};

/// An in-process log of Table 7.2's case (thesis road B, the passive car), 2 s of phase.
fn ds0_log(dir: &Path, seed: u64, form: &str) -> PathBuf {
    let out = dir.join(format!("{form}-{seed}"));
    let o = bench()
        .args([
            "run",
            "scenarios/thesis/t7_2_ds0.toml",
            "--in-process",
            "--seed",
        ])
        .arg(seed.to_string())
        .args(["--set", "estimator.max_time=2", "--set"])
        .arg(format!("estimator.noise_form=\"{form}\""))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out.join("run.mcap")
}

#[test]
fn bound_scores_the_logged_estimate_against_the_fit_of_its_window() {
    let dir = tmpdir("bound");
    let logs = [ds0_log(&dir, 1, "tau"), ds0_log(&dir, 2, "tau")];
    let mut cmd = bench();
    cmd.arg("bound").args(&logs).arg("--json");
    let v = json_of(cmd);
    let per = v["logs"].as_array().unwrap();
    assert_eq!(per.len(), 2);
    for (p, log) in per.iter().zip(&logs) {
        let mut score = bench();
        score.arg("score").arg(log).arg("--json");
        let s = json_of(score);
        assert_eq!(p["log"]["estimate"], s["ds0_estimate"], "{p}");
        let (e, want) = (
            p["scored"]["err_pct"].as_f64().unwrap(),
            s["ds0_error_pct"].as_f64().unwrap(),
        );
        assert!((e - want).abs() < 1e-9, "{e} vs {want}");
        assert_eq!(p["log"]["window_ticks"], 2000);
        assert_eq!(p["log"]["estimator"], "thesis tau, window rule");
        let sd = p["log"]["bound_sd"].as_f64().unwrap();
        assert!(sd > 1e-4 && sd < 5e-3, "{sd}");
    }
    let over = &v["over"];
    assert_eq!(over["windows"], 2);
    assert!(over["efficiency"].as_f64().unwrap() > 0.0);
    assert_eq!(over["z55"]["n"], 2);
    // Two windows are too few for the chi-square range (its approximation gave a negative
    // lower end): none is given.
    assert!(v["honest_mean_z55_range"].is_null(), "{v}");
    // The text form prints the same figures.
    let o = bench().arg("bound").args(&logs).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}");
    for want in [
        "bound sd %",
        "bias (mean error)",
        "efficiency",
        "err²/P55",
        "no 95 % range below 5 windows",
    ] {
        assert!(text.contains(want), "{want}: {text}");
    }
}

#[test]
fn a_log_without_a_phase_or_incomplete_is_an_error_naming_it() {
    let dir = tmpdir("bound-bad");
    let fixed = dir.join("fixed");
    let o = bench()
        .args([
            "run",
            "scenarios/osmc_road_b_fixed.toml",
            "--in-process",
            "--set",
            "duration=0.5",
            "--out",
        ])
        .arg(&fixed)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = fixed.join("run.mcap");
    let o = bench().arg("bound").arg(&log).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&log.display().to_string()) && err.contains("no d_s0 phase"),
        "{err}"
    );

    let good = ds0_log(&dir, 3, "tau2");
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let o = bench().arg("bound").arg(&good).arg(&cut).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("cut.mcap") && err.contains("not a complete run"),
        "{err}"
    );
    assert!(o.stdout.is_empty(), "no number for a log without a bound");
}
