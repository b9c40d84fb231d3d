//! Fault injection end to end, through the `bench` binary and the real stage binaries: the
//! scenario's `[fault]` makes a stage exit or stall, and the bench names it (stage, tick, what
//! happened) with a non-zero exit code; an in-process run of a fault scenario is refused.
//!
//! Each run gets its own iceoryx2 root base (`QCB_IOX_BASE`, a folder of this test) and its run
//! id starts with the bench's pid, so the tests can check that a run leaves no file in /dev/shm
//! or under the iceoryx2 root, and no stage process. The runs are serialised: they spawn four
//! processes each on a shared 2-core machine, and the stall case has a 200 ms watchdog.

use std::path::Path;
use std::time::Duration;

use crate::common::{assert_clean, iox_base, serial, BenchRun};

fn bench(args: &[&str], base: &Path) -> BenchRun {
    let mut cmd = crate::common::bench();
    cmd.args(args);
    crate::common::run_in_base(cmd, base)
}

#[test]
fn an_estimator_that_exits_is_named_with_its_tick_and_exit_code_1() {
    let _g = serial();
    let base = iox_base("exit");
    let r = bench(
        &["run", "scenarios/fault_estimator_exit.toml", "--no-record"],
        &base,
    );
    eprintln!("{}", r.stderr);
    assert_eq!(r.code, 1, "{}", r.stderr);
    // The stage says what it did ...
    assert!(
        r.stderr
            .lines()
            .any(|l| l == "qc-estimator: injected fault: exit at tick 1000"),
        "{}",
        r.stderr
    );
    // ... and the bench names the stage, its exit status and the tick.
    assert!(
        r.stderr.lines().any(|l| l
            == "bench: error: stage estimator (qc-estimator) exited with status 3 at tick 1000"),
        "{}",
        r.stderr
    );
    // No other stage is blamed.
    for other in ["qc-plant", "qc-sensor", "qc-controller"] {
        assert!(!r.stderr.contains(other), "{}", r.stderr);
    }
    assert_clean(&r, &base);
}

#[test]
fn a_controller_that_stalls_is_named_by_the_watchdog() {
    let _g = serial();
    let base = iox_base("stall");
    let r = bench(
        &[
            "run",
            "scenarios/fault_controller_stall.toml",
            "--no-record",
            "--watchdog-ms",
            "200",
        ],
        &base,
    );
    eprintln!("{}", r.stderr);
    assert_ne!(r.code, 0, "{}", r.stderr);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr
            .contains("qc-controller: injected fault: stall at tick 1500"),
        "{}",
        r.stderr
    );
    let err = r
        .stderr
        .lines()
        .find(|l| l.starts_with("bench: error: "))
        .unwrap_or_else(|| panic!("no error line: {}", r.stderr));
    assert!(
        err.starts_with("bench: error: watchdog: no command for tick 1500 within "),
        "{err}"
    );
    assert!(
        err.ends_with("; stage controller (qc-controller) did not deliver"),
        "{err}"
    );
    // The stalled stage keeps looking at its flags: the bench's SIGTERM ends it at once (no
    // SIGKILL after the grace time, no 30 s input timeout).
    assert!(r.took < Duration::from_secs(10), "took {:?}", r.took);
    assert_clean(&r, &base);
}

#[test]
fn an_in_process_run_of_a_fault_scenario_is_refused() {
    let _g = serial();
    let base = iox_base("inproc");
    for extra in [&[][..], &["--seeds", "2"][..]] {
        let mut args = vec![
            "run",
            "scenarios/fault_estimator_exit.toml",
            "--in-process",
            "--no-record",
        ];
        args.extend_from_slice(extra);
        let r = bench(&args, &base);
        assert_eq!(r.code, 2, "{}", r.stderr);
        let lines: Vec<&str> = r.stderr.lines().collect();
        assert_eq!(lines.len(), 1, "{}", r.stderr);
        assert!(
            lines[0].starts_with("bench: error: scenarios/fault_estimator_exit.toml: fault: "),
            "{}",
            lines[0]
        );
        assert!(
            lines[0].contains("injected into the stage processes")
                && lines[0].contains("run without --in-process"),
            "{}",
            lines[0]
        );
    }
    let r = bench(&["report", "scenarios/fault_estimator_exit.toml"], &base);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains("injected into the stage processes"),
        "{}",
        r.stderr
    );
    let _ = std::fs::remove_dir_all(&base);
}

/// The log of a run that a fault ends holds every tick completed before it (streamed during the
/// run), bit for bit the in-process run's first ticks, and the bench says so.
#[test]
fn a_faulted_run_keeps_every_completed_tick_in_its_log() {
    let _g = serial();
    let base = iox_base("log");
    let out = crate::common::tmpdir("fault-log");
    std::fs::remove_dir(&out).unwrap();
    let r = bench(
        &[
            "run",
            "scenarios/fault_estimator_exit.toml",
            "--out",
            out.to_str().unwrap(),
        ],
        &base,
    );
    assert_eq!(r.code, 1, "{}", r.stderr);
    let log = out.join("run.mcap");
    assert!(
        r.stderr.contains(&format!(
            "the log {} holds the 1000 ticks completed before the failure",
            log.display()
        )),
        "{}",
        r.stderr
    );
    let logged = qc_log::read_run(&log).unwrap();
    assert!(logged.warnings.is_empty(), "{:?}", logged.warnings);
    assert_eq!(logged.records.len(), 1000);
    assert_eq!(logged.timing.len(), 1000);
    let scn =
        qc_analysis::scenario_file::load(Path::new("scenarios/fault_estimator_exit.toml"), &[])
            .unwrap()
            .scenario;
    let reference = qc_scenario::run_in_process(&scn).unwrap();
    for (a, b) in reference.iter().zip(&logged.records) {
        assert!(a.bits_eq(b), "tick {} differs from the in-process run", a.k);
    }
    // 1000 ticks on each of the five channels, and the summary message (with the error).
    let summary = qc_log::summary_counts(&log).unwrap();
    assert_eq!(summary.messages, 5 * 1000 + 1, "{summary}");
    assert_clean(&r, &base);
    a_failed_run_s_log_is_scored_as_incomplete(&log, &base);
    let _ = std::fs::remove_dir_all(&out);
}

/// Issue #25: the log of a run that ended in an error scored like a complete run (exit 0,
/// `"truncated": false`). `bench score` and `bench report` give the metrics of its ticks
/// marked incomplete with the error, and exit 1 unless `--partial` accepts them.
fn a_failed_run_s_log_is_scored_as_incomplete(log: &Path, base: &Path) {
    let l = log.to_str().unwrap();
    let r = bench(&["score", l, "--json"], base);
    assert_eq!(r.code, 1, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(v["complete"], false, "{v}");
    assert_eq!(v["ticks"], 1000, "{v}");
    let why = v["error"].as_str().unwrap();
    assert!(
        why.starts_with("the run ended in an error: ") && why.contains("stage estimator"),
        "{why}"
    );
    assert!(
        r.stderr.contains("not a complete run") && r.stderr.contains("--partial"),
        "{}",
        r.stderr
    );
    let p = bench(&["score", l, "--json", "--partial"], base);
    assert_eq!(p.code, 0, "{}", p.stderr);
    assert_eq!(p.stdout, r.stdout, "the same metrics, accepted");
    let dir = log.parent().unwrap().join("report");
    let d = dir.to_str().unwrap();
    let rep = bench(&["report", l, "--out", d], base);
    assert_eq!(rep.code, 1, "{}", rep.stderr);
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        md.contains("Incomplete run (the run ended in an error: "),
        "{md}"
    );
    let rep = bench(&["report", l, "--out", d, "--partial"], base);
    assert_eq!(rep.code, 0, "{}", rep.stderr);
}
