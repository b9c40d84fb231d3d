//! Fault injection end to end, through the `bench` binary and the real stage binaries: the
//! scenario's `[fault]` makes a stage exit or stall, and the bench names it (stage, tick, what
//! happened) with a non-zero exit code; an in-process run of a fault scenario is refused.
//!
//! Each run gets its own iceoryx2 root base (`QCB_IOX_BASE`, a folder of this test) and its run
//! id starts with the bench's pid, so the tests can check that a run leaves no file in /dev/shm
//! or under the iceoryx2 root, and no stage process. The runs are serialised: they spawn four
//! processes each on a shared 2-core machine, and the stall case has a 200 ms watchdog.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// A short iceoryx2 base for this test (the unix socket paths under it must stay short).
fn iox_base(tag: &str) -> PathBuf {
    let b = PathBuf::from(format!("/tmp/qcbf-{:x}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&b);
    b
}

struct BenchRun {
    code: i32,
    stderr: String,
    pid: u32,
    took: Duration,
}

fn bench(args: &[&str], base: &Path) -> BenchRun {
    let t = Instant::now();
    let child = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .env("QCB_IOX_BASE", base)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let out = child.wait_with_output().unwrap();
    BenchRun {
        code: out.status.code().unwrap_or(-1),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        pid,
        took: t.elapsed(),
    }
}

fn files_under(dir: &Path, out: &mut Vec<PathBuf>) {
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                files_under(&p, out);
            }
            out.push(p);
        }
    }
}

/// Live stage processes of the bench `pid`'s runs (their run id starts with the bench's pid;
/// after the bench exited they would have been re-parented, so look at the command lines).
fn stage_processes_of(pid: u32) -> Vec<String> {
    let mut out = Vec::new();
    let tag = format!("--run-id\0{pid}-");
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(p) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let stat = std::fs::read_to_string(format!("/proc/{p}/stat")).unwrap_or_default();
        if stat.contains(") Z") || !stat.contains("(qc-") {
            continue;
        }
        let cmdline = std::fs::read(format!("/proc/{p}/cmdline")).unwrap_or_default();
        if String::from_utf8_lossy(&cmdline).contains(&tag) {
            out.push(format!("{p}: {stat}"));
        }
    }
    out
}

/// No file of the bench's runs in /dev/shm (prefix `qcb_<pid>-`) or under the base, and no
/// stage process left (PR_SET_PDEATHSIG would end them with the bench: allow it a moment).
fn assert_clean(r: &BenchRun, base: &Path) {
    let prefix = format!("qcb_{}-", r.pid);
    let shm: Vec<String> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter(|n| n.starts_with(&prefix))
        .collect();
    let mut left = Vec::new();
    files_under(base, &mut left);
    let _ = std::fs::remove_dir_all(base);
    assert!(shm.is_empty(), "files left in /dev/shm: {shm:?}");
    assert!(
        left.is_empty(),
        "files left under {}: {left:?}",
        base.display()
    );
    let until = Instant::now() + Duration::from_secs(2);
    loop {
        let procs = stage_processes_of(r.pid);
        if procs.is_empty() {
            break;
        }
        assert!(Instant::now() < until, "stage processes left: {procs:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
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
    let out = std::env::temp_dir().join(format!("qcbench-fault-log-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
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
    let logged = qc_bench::mcap_log::read_run(&log).unwrap();
    assert!(logged.warnings.is_empty(), "{:?}", logged.warnings);
    assert_eq!(logged.records.len(), 1000);
    assert_eq!(logged.timing.len(), 1000);
    let scn = qc_bench::scenario_file::load(Path::new("scenarios/fault_estimator_exit.toml"), &[])
        .unwrap()
        .scenario;
    let reference = qc_scenario::run_in_process(&scn);
    for (a, b) in reference.iter().zip(&logged.records) {
        assert!(a.bits_eq(b), "tick {} differs from the in-process run", a.k);
    }
    // 1000 ticks on each of the five channels, and the summary message (with the error).
    let summary = qc_bench::mcap_log::summary_counts(&log).unwrap();
    assert_eq!(summary.messages, 5 * 1000 + 1, "{summary}");
    assert_clean(&r, &base);
    let _ = std::fs::remove_dir_all(&out);
}
