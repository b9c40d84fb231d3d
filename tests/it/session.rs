//! Every failure path of a session closes the run's log with its reason (issue #24): a live
//! server that does not start, a load worker that fails, a ring that fails in `bench latency`
//! and in `bench soak`. Before the session layer, the last three dropped the recorder: the log
//! had no `/summary` and no reason.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use crate::common::{assert_clean, iox_base, serial, tmpdir, BenchRun};

fn bench_in(args: &[&str], base: &Path, env: &[(&str, &str)]) -> BenchRun {
    let mut cmd = crate::common::bench();
    cmd.args(args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    crate::common::run_in_base(cmd, base)
}

/// The `/summary` error of the log at `path`, and the number of complete ticks it holds.
fn logged_error(path: &Path) -> (String, usize) {
    let run = qc_log::read_run(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let summary = run
        .summary
        .unwrap_or_else(|| panic!("{}: the log has no /summary", path.display()));
    let error = summary["error"]
        .as_str()
        .unwrap_or_else(|| panic!("{}: no error in the summary {summary}", path.display()))
        .to_string();
    (error, run.records.len())
}

#[test]
fn a_live_server_that_cannot_start_closes_the_log_with_its_reason() {
    let _g = serial();
    let base = iox_base("live");
    let out = tmpdir("session-live");
    // The port is taken: the live server cannot bind it.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let r = bench_in(
        &[
            "run",
            "scenarios/osmc_road_b.toml",
            "--set",
            "duration=0.5",
            "--live",
            &addr,
            "--out",
            out.to_str().unwrap(),
        ],
        &base,
        &[],
    );
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains(&addr), "{}", r.stderr);
    let (error, ticks) = logged_error(&out.join("run.mcap"));
    assert!(error.contains(&addr), "{error}");
    assert_eq!(ticks, 0, "no tick ran");
    assert_clean(&r, &base);
}

/// The pid of the child of `parent` whose command line is `... load-worker KIND`, once it
/// exists (None after 20 s).
fn load_worker_of(parent: u32, kind: &str) -> Option<u32> {
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline {
        for e in std::fs::read_dir("/proc").unwrap().flatten() {
            let Some(p) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
                continue;
            };
            let stat = std::fs::read_to_string(format!("/proc/{p}/stat")).unwrap_or_default();
            let ppid = stat
                .rfind(')')
                .and_then(|i| stat[i + 1..].split_whitespace().nth(1))
                .and_then(|x| x.parse::<u32>().ok());
            let cmdline = std::fs::read(format!("/proc/{p}/cmdline")).unwrap_or_default();
            let args: Vec<&[u8]> = cmdline.split(|b| *b == 0).collect();
            if ppid == Some(parent) && args.get(1..3) == Some(&[b"load-worker", kind.as_bytes()]) {
                return Some(p);
            }
        }
        std::thread::yield_now();
    }
    None
}

#[test]
fn a_load_worker_that_fails_closes_the_log_with_its_reason() {
    let _g = serial();
    let base = iox_base("load");
    let out = tmpdir("session-load");
    let child = crate::common::bench()
        .args([
            "run",
            "scenarios/osmc_road_b.toml",
            "--set",
            "duration=2",
            "--pace",
            "realtime",
            "--load",
            "cpu:1",
            "--out",
            out.to_str().unwrap(),
        ])
        .env("QCB_IOX_BASE", &base)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    // The worker dies during the run: the run goes on, and the load's stop finds it failed.
    let worker = load_worker_of(pid, "cpu").expect("the load worker did not start");
    // SAFETY: a plain signal to a process this test found as the bench's own child.
    assert_eq!(unsafe { libc::kill(worker as i32, libc::SIGKILL) }, 0);
    let o = child.wait_with_output().unwrap();
    let r = BenchRun {
        code: o.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        pid,
        took: Duration::ZERO,
    };
    assert_eq!(r.code, 1, "{}", r.stderr);
    let why = format!("--load cpu:1: worker (pid {worker})");
    assert!(r.stderr.contains(&why), "{}", r.stderr);
    let (error, ticks) = logged_error(&out.join("run.mcap"));
    assert!(error.starts_with(&why), "{error}");
    assert!(
        ticks >= 2000,
        "every tick of the run is in the log: {ticks}"
    );
    assert_clean(&r, &base);
}

#[test]
fn a_ring_that_fails_in_latency_closes_its_log_with_its_reason() {
    let _g = serial();
    let base = iox_base("latency");
    let out = tmpdir("session-latency");
    // The --vs ring (recorded) runs the estimator that exits at tick 1000.
    let r = bench_in(
        &[
            "latency",
            "scenarios/latency.toml",
            "--vs",
            "scenarios/fault_estimator_exit.toml",
            "--duration",
            "1.5",
            "--rounds",
            "1",
            "--pace",
            "max",
            "--out",
            out.to_str().unwrap(),
            "--report",
            out.join("latency.md").to_str().unwrap(),
        ],
        &base,
        &[],
    );
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("vs ring, round 1"), "{}", r.stderr);
    let (error, ticks) = logged_error(&out.join("round1-vs.mcap"));
    assert!(
        error.contains("stage estimator") && error.contains("tick 1000"),
        "{error}"
    );
    assert_eq!(ticks, 1000, "the ticks before the failure are in the log");
    assert_clean(&r, &base);
}

#[test]
fn a_ring_that_fails_in_soak_closes_its_log_with_its_reason() {
    let _g = serial();
    let base = iox_base("soak");
    let out = tmpdir("session-soak");
    let r = bench_in(
        &[
            "soak",
            "scenarios/fault_estimator_exit.toml",
            "--duration",
            "2s",
            "--sample-s",
            "0.5",
            "--out",
            out.to_str().unwrap(),
        ],
        &base,
        &[],
    );
    assert_eq!(r.code, 1, "{}", r.stderr);
    let (error, ticks) = logged_error(&out.join("soak.mcap"));
    assert!(
        error.contains("stage estimator") && error.contains("tick 1000"),
        "{error}"
    );
    assert_eq!(ticks, 1000, "the ticks before the failure are in the log");
    assert_clean(&r, &base);
}
