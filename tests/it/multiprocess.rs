//! End-to-end tests of the multi-process bench with the real stage binaries:
//! (a) bit-identical physics in-process, multi-process `--pace max`, `--pace realtime` and
//!     `--cpus 0,1`, for passive, OSMC (with the d_s0 phase) and IOSMC, >= 2 s simulated each;
//! (b) faults: SIGKILL of each stage ends the run within 500 ms naming the stage; SIGSTOP is
//!     caught by the watchdog; SIGINT ends the run cleanly; after each, no stage process is left,
//!     no file of the run is left, and a new run passes;
//! (c) two runs at once do not see each other's samples;
//! (d) no file a run creates is writable by group or others;
//! (e) the run streams every completed tick to its log during the run: a run that a killed
//!     stage or a SIGINT ends leaves those ticks in the log, bit for bit;
//! (f) the baseline ring of `bench latency` runs empty stages, and a tick-count override runs
//!     exactly that many ticks.
//!
//! Each test uses its own run id. The tests take a lock so that the timing bounds are not
//! measured while another ring competes for the two cores. No sleep is used to synchronise:
//! tests wait for conditions (with timeouts).

use qc_runtime::hygiene;
use qc_runtime::names::RunNames;
use qc_runtime::StageName;
use qc_scenario::run_in_process;
use qc_scenario::Scenario;
use qc_session::orchestrator::{run_multiprocess, MpError, MpOptions, MpOutcome, Pace};
use qc_stages::TickRecord;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::common::serial;

/// The bench executable: it runs the built-in stages (`bench stage ROLE ...`).
fn stage_program() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_bench"))
}

/// A run id unique to this test process and test (ids are at most 18 characters).
fn run_id(tag: &str) -> String {
    let id = format!("t{:x}-{tag}", std::process::id());
    assert!(
        id.len() <= qc_runtime::names::MAX_RUN_ID_LEN,
        "run id {id} too long"
    );
    id
}

const PASSIVE: &str = "seed = 11\nduration = 2.0\n[controller]\nkind = \"passive\"\n";
const OSMC_DS0: &str = "seed = 12\nduration = 2.0\n[estimator]\nds0_phase = true\nmax_time = 1.0\n[controller]\nkind = \"osmc\"\n";
const IOSMC: &str = "seed = 13\nduration = 2.0\n[controller]\nkind = \"iosmc\"\n";
const LONG: &str = "seed = 14\nduration = 30.0\n[controller]\nkind = \"osmc\"\n";

/// Writes the scenario and returns it parsed, with the path of its resolved TOML.
fn scenario(tag: &str, text: &str) -> (Scenario, PathBuf) {
    let dir = crate::common::shared_dir("mp");
    let scn = Scenario::from_toml_str(text, tag).unwrap();
    let p = dir.join(format!("{tag}.toml"));
    std::fs::write(&p, scn.to_toml_string()).unwrap();
    (scn, p)
}

fn opts(id: &str) -> MpOptions {
    MpOptions {
        run_id: Some(id.to_string()),
        stage_program: stage_program(),
        // The stages fail if their hot loop allocates.
        stage_env: vec![("QCB_ALLOC_CHECK".into(), "1".into())],
        ..MpOptions::default()
    }
}

/// Live processes whose parent is this test process and that run one of the stage binaries.
fn live_stage_children() -> Vec<(u32, String)> {
    live_stage_children_of(std::process::id())
}

/// Live stage processes whose parent is `me`.
fn live_stage_children_of(me: u32) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        let Some((head, rest)) = stat.rsplit_once(')') else {
            continue;
        };
        let comm = head.split_once('(').map(|x| x.1).unwrap_or("").to_string();
        let mut f = rest.split_whitespace();
        let state = f.next().unwrap_or("");
        let ppid: u32 = f.next().and_then(|x| x.parse().ok()).unwrap_or(0);
        if ppid == me && comm.starts_with("qc-") && state != "Z" {
            out.push((pid, comm));
        }
    }
    out
}

/// The pid of the stage `role` of run `id` (a child of this process), waiting until it exists.
fn stage_pid(role: StageName, id: &str) -> u32 {
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        for (pid, comm) in live_stage_children() {
            if comm == role.binary() {
                let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
                if String::from_utf8_lossy(&cmdline).contains(id) {
                    return pid;
                }
            }
        }
        assert!(
            Instant::now() < until,
            "stage {role} of run {id} never appeared"
        );
        std::thread::yield_now();
    }
}

fn wait_progress(p: &AtomicU64, ticks: u64) {
    let until = Instant::now() + Duration::from_secs(60);
    while p.load(Ordering::Relaxed) < ticks {
        assert!(Instant::now() < until, "the run did not reach tick {ticks}");
        std::thread::yield_now();
    }
}

/// No stage process of ours alive, no file of the run left.
fn assert_clean(id: &str) {
    let kids = live_stage_children();
    assert!(kids.is_empty(), "stage processes left: {kids:?}");
    let names = RunNames::new(id).unwrap();
    let left = hygiene::leftover_files(&names);
    assert!(left.is_empty(), "files of run {id} left: {left:?}");
}

fn assert_same(what: &str, expected: &[TickRecord], got: &[TickRecord]) {
    assert_eq!(expected.len(), got.len(), "{what}: tick counts differ");
    for (a, b) in expected.iter().zip(got) {
        assert!(
            a.bits_eq(b),
            "{what}: tick {} differs first in {:?}",
            a.k,
            a.first_difference(b).unwrap_or("k")
        );
    }
}

fn run_ok(scn: &Scenario, path: &Path, o: &MpOptions) -> MpOutcome {
    let id = o.run_id.clone().unwrap();
    let out = run_multiprocess(scn, path, o).unwrap_or_else(|e| panic!("run {id}: {e}"));
    assert_clean(&id);
    out
}

/// A short run that must pass (after a fault).
fn fresh_run_passes(tag: &str) {
    let (scn, path) = scenario(tag, PASSIVE);
    let id = run_id(tag);
    let out = run_ok(&scn, &path, &opts(&id));
    assert_same(tag, &run_in_process(&scn).unwrap(), &out.records);
}

#[test]
fn physics_is_bit_identical_in_every_configuration() {
    let _g = serial();
    for (tag, text) in [("pas", PASSIVE), ("osmc", OSMC_DS0), ("iosmc", IOSMC)] {
        let (scn, path) = scenario(tag, text);
        let reference = run_in_process(&scn).unwrap();
        assert!(
            reference.len() >= 2000,
            "{tag}: {} ticks < 2 s",
            reference.len()
        );
        if tag == "osmc" {
            assert!(
                reference.iter().any(|r| r.est.active == 0),
                "osmc: no d_s0 phase"
            );
            assert!(
                reference.iter().any(|r| r.cmd.active == 1),
                "osmc: no active phase"
            );
        }
        let max = run_ok(&scn, &path, &opts(&run_id(&format!("{tag}-max"))));
        assert_same(&format!("{tag} pace max"), &reference, &max.records);
        assert_eq!(max.missed_deadlines, 0);
        assert_eq!(max.timing.len(), reference.len());
        assert!(
            max.timing.iter().all(|t| t.cmd_recv_ns > t.plant_pub_ns),
            "{tag}: incomplete timing"
        );

        let rt = run_ok(
            &scn,
            &path,
            &MpOptions {
                pace: Pace::Realtime,
                ..opts(&run_id(&format!("{tag}-rt")))
            },
        );
        assert_same(&format!("{tag} pace realtime"), &reference, &rt.records);
        // Paced: no tick is released before its deadline, and the deadlines are one period
        // apart from the first, so the run cannot be faster than real time. (Its wall time,
        // counted from the first release, can be: a late first release is caught up.)
        let d0 = rt.timing[0].deadline_ns;
        for (k, t) in rt.timing.iter().enumerate() {
            assert_eq!(
                t.deadline_ns,
                d0 + k as u64 * 1_000_000,
                "{tag}: tick {k}'s deadline"
            );
            assert!(
                t.release_ns >= t.deadline_ns,
                "{tag}: tick {k} released early"
            );
        }

        let split = run_ok(
            &scn,
            &path,
            &MpOptions {
                cpus: vec![0, 1],
                ..opts(&run_id(&format!("{tag}-cpus")))
            },
        );
        assert_same(&format!("{tag} cpus 0,1"), &reference, &split.records);
    }
}

/// A scenario's `[stages]` replacement keeps working, in both forms: an executable (the
/// `qc-controller` alias) and a program with its first arguments (`bench stage estimator`),
/// each bit-identical to the in-process run.
#[test]
fn replacement_stage_executables_run_bit_identical() {
    let _g = serial();
    let alias = env!("CARGO_BIN_EXE_qc-controller");
    let bench = env!("CARGO_BIN_EXE_bench");
    let text = format!(
        "{OSMC_DS0}[stages]\ncontroller = \"{alias}\"\nestimator = [\"{bench}\", \"stage\", \"estimator\"]\n"
    );
    let (scn, path) = scenario("repl", &text);
    assert!(scn.stages.controller.is_some() && scn.stages.estimator.is_some());
    let out = run_ok(&scn, &path, &opts(&run_id("repl")));
    assert_same(
        "replaced stages",
        &run_in_process(&scn).unwrap(),
        &out.records,
    );
}

/// A recorder for a test run's log.
fn recorder(tag: &str, scn: &Scenario) -> qc_log::Recorder {
    let dir = crate::common::shared_dir("mp");
    let meta = qc_log::run_meta(scn, "", &scn.to_toml_string(), "multi-process test");
    qc_log::Recorder::start(&dir.join(format!("{tag}.mcap")), &meta, 4096).unwrap()
}

type Recorded = (
    Scenario,
    qc_log::Recorder,
    PathBuf,
    std::thread::JoinHandle<Result<MpOutcome, MpError>>,
    Arc<AtomicU64>,
);

/// Starts a long paced run in a thread that streams to a recorder; returns the scenario, the
/// recorder, its log's path, the join handle and the progress counter.
fn start_recorded_long_run(id: &str, tag: &str) -> Recorded {
    let (scn, path) = scenario(tag, LONG);
    let rec = recorder(tag, &scn);
    let log = rec.path().to_path_buf();
    let progress = Arc::new(AtomicU64::new(0));
    let o = MpOptions {
        pace: Pace::Realtime,
        progress: Some(progress.clone()),
        sink: Some(rec.sender()),
        ..opts(id)
    };
    let s2 = scn.clone();
    let h = std::thread::spawn(move || run_multiprocess(&s2, &path, &o));
    (scn, rec, log, h, progress)
}

/// Starts a long paced run in a thread; returns the join handle and its progress counter.
fn start_long_run(
    id: &str,
    tag: &str,
) -> (
    std::thread::JoinHandle<Result<MpOutcome, MpError>>,
    Arc<AtomicU64>,
) {
    let (scn, path) = scenario(tag, LONG);
    let progress = Arc::new(AtomicU64::new(0));
    let o = MpOptions {
        pace: Pace::Realtime,
        progress: Some(progress.clone()),
        ..opts(id)
    };
    (
        std::thread::spawn(move || run_multiprocess(&scn, &path, &o)),
        progress,
    )
}

#[test]
fn sigkill_of_each_stage_ends_the_run_within_500_ms_naming_it() {
    let _g = serial();
    for role in StageName::ALL {
        let id = run_id(&format!("k-{}", &role.name()[..4]));
        let (h, progress) = start_long_run(&id, &format!("kill-{}", role.name()));
        wait_progress(&progress, 300);
        let pid = stage_pid(role, &id);
        let t = Instant::now();
        // SAFETY: kills a child process of ours by pid.
        assert_eq!(unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) }, 0);
        let res = h.join().unwrap();
        let took = t.elapsed();
        eprintln!(
            "SIGKILL {role}: the run ended {took:?} later: {res:?}",
            res = res.as_ref().err()
        );
        match &res {
            Err(e @ MpError::StageDied { stage, status, .. }) => {
                assert_eq!(*stage, role, "{e}");
                assert!(status.contains("SIGKILL"), "{e}");
                assert!(e.to_string().contains(role.name()), "{e}");
            }
            other => panic!("kill {role}: expected StageDied, got {other:?}"),
        }
        assert!(
            took < Duration::from_millis(500),
            "kill {role}: the run took {took:?} to end"
        );
        assert_clean(&id);
    }
    fresh_run_passes("a-kill");
}

#[test]
fn sigstop_is_caught_by_the_watchdog() {
    let _g = serial();
    for role in [StageName::Sensor, StageName::Controller] {
        let id = run_id(&format!("s-{}", &role.name()[..4]));
        let (h, progress) = start_long_run(&id, &format!("stop-{}", role.name()));
        wait_progress(&progress, 300);
        let pid = stage_pid(role, &id);
        let t = Instant::now();
        // SAFETY: stops a child process of ours by pid.
        assert_eq!(unsafe { libc::kill(pid as libc::pid_t, libc::SIGSTOP) }, 0);
        let res = h.join().unwrap();
        let took = t.elapsed();
        eprintln!(
            "SIGSTOP {role}: the run ended {took:?} later: {res:?}",
            res = res.as_ref().err()
        );
        match &res {
            Err(e @ MpError::Watchdog { stage, stopped, .. }) => {
                assert_eq!(*stage, role, "{e}");
                assert!(*stopped, "{e}");
                assert!(e.to_string().contains(role.name()), "{e}");
            }
            other => panic!("stop {role}: expected Watchdog, got {other:?}"),
        }
        assert!(
            took >= Duration::from_millis(900),
            "watchdog fired early: {took:?}"
        );
        assert!(
            took < Duration::from_millis(2000),
            "watchdog too late: {took:?}"
        );
        assert_clean(&id);
    }
    fresh_run_passes("a-stop");
}

#[test]
fn sigint_to_the_bench_ends_the_stages_cleanly() {
    let _g = serial();
    let id = run_id("sigint");
    let (scn, rec, log, h, progress) = start_recorded_long_run(&id, "sigint");
    wait_progress(&progress, 300);
    let t = Instant::now();
    // The run's SIGINT handler is installed while it runs (it only sets a flag).
    // SAFETY: signals this process.
    assert_eq!(
        unsafe { libc::kill(std::process::id() as libc::pid_t, libc::SIGINT) },
        0
    );
    let res = h.join().unwrap();
    let ticks = match &res {
        Err(MpError::Interrupted { signal, ticks }) => {
            assert_eq!(*signal, libc::SIGINT);
            assert!(*ticks >= 300);
            *ticks
        }
        other => panic!("expected Interrupted, got {other:?}"),
    };
    // Every tick of the interrupted run is in its log, with its timing.
    let stats = rec
        .finish(&serde_json::json!({"error": "interrupted"}))
        .unwrap();
    assert_eq!(stats.ticks, ticks);
    assert_eq!(stats.timing_ticks, ticks);
    let logged = qc_log::read_run(&log).unwrap();
    assert_same(
        "interrupted run's log",
        &run_in_process(&scn).unwrap()[..ticks as usize],
        &logged.records,
    );
    assert!(
        t.elapsed() < Duration::from_millis(500),
        "took {:?}",
        t.elapsed()
    );
    assert_clean(&id);
    fresh_run_passes("a-int");
}

#[test]
fn a_stage_killed_mid_run_leaves_every_completed_tick_in_the_log() {
    let _g = serial();
    let id = run_id("log-kill");
    let (scn, rec, log, h, progress) = start_recorded_long_run(&id, "log-kill");
    wait_progress(&progress, 400);
    let pid = stage_pid(StageName::Estimator, &id);
    // SAFETY: kills a child process of ours by pid.
    assert_eq!(unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) }, 0);
    let res = h.join().unwrap();
    assert!(
        matches!(
            res,
            Err(MpError::StageDied {
                stage: StageName::Estimator,
                ..
            })
        ),
        "{res:?}"
    );
    let done = progress.load(Ordering::Relaxed);
    let stats = rec.finish(&serde_json::json!({"error": "killed"})).unwrap();
    assert!(
        stats.ticks >= done && stats.ticks >= 400,
        "the log holds {} ticks, the run completed {done}",
        stats.ticks
    );
    let logged = qc_log::read_run(&log).unwrap();
    assert_eq!(logged.records.len() as u64, stats.ticks);
    assert_eq!(logged.timing.len() as u64, stats.ticks);
    let reference = run_in_process(&scn).unwrap();
    assert_same(
        "killed run's log",
        &reference[..logged.records.len()],
        &logged.records,
    );
    assert!(logged
        .timing
        .iter()
        .all(|t| t.release_ns != 0 && t.plant_pub_ns != 0));
    assert_clean(&id);
}

#[test]
fn the_baseline_ring_runs_empty_stages_for_exactly_the_ticks_asked() {
    let _g = serial();
    let (scn, path) = scenario("empty", OSMC_DS0);
    let id = run_id("empty");
    let out = run_ok(
        &scn,
        &path,
        &MpOptions {
            empty_stages: true,
            ticks: Some(700),
            ..opts(&id)
        },
    );
    assert_eq!(out.records.len(), 700);
    assert_eq!(out.timing.len(), 700);
    for (k, r) in out.records.iter().enumerate() {
        let zero = TickRecord {
            k: k as u64,
            ..TickRecord::default()
        };
        assert!(
            r.bits_eq(&zero),
            "tick {k}: an empty stage computed something: {r:?}"
        );
    }
    assert!(out.timing.iter().all(|t| t.cmd_recv_ns > t.plant_pub_ns));
    // The same override with the real stages: exactly 700 ticks, the in-process prefix.
    let id = run_id("ticks");
    let real = run_ok(
        &scn,
        &path,
        &MpOptions {
            ticks: Some(700),
            ..opts(&id)
        },
    );
    assert_same(
        "700 ticks",
        &run_in_process(&scn).unwrap()[..700],
        &real.records,
    );
}

#[test]
fn two_runs_at_once_do_not_see_each_others_samples() {
    let _g = serial();
    let (a, pa) = scenario("pair-a", PASSIVE);
    let (b, pb) = scenario("pair-b", IOSMC);
    let (ida, idb) = (run_id("pair-a"), run_id("pair-b"));
    let (oa, ob) = (opts(&ida), opts(&idb));
    let (a2, b2) = (a.clone(), b.clone());
    let ha = std::thread::spawn(move || run_multiprocess(&a2, &pa, &oa));
    let hb = std::thread::spawn(move || run_multiprocess(&b2, &pb, &ob));
    let ra = ha.join().unwrap().unwrap_or_else(|e| panic!("run a: {e}"));
    let rb = hb.join().unwrap().unwrap_or_else(|e| panic!("run b: {e}"));
    assert_same("run a", &run_in_process(&a).unwrap(), &ra.records);
    assert_same("run b", &run_in_process(&b).unwrap(), &rb.records);
    assert_clean(&ida);
    assert_clean(&idb);
}

#[test]
fn files_of_a_run_are_not_writable_by_group_or_others() {
    let _g = serial();
    let id = run_id("perms");
    let (h, progress) = start_long_run(&id, "perms");
    wait_progress(&progress, 100);
    let files = hygiene::leftover_files(&RunNames::new(&id).unwrap());
    let shm = files.iter().filter(|p| p.starts_with("/dev/shm")).count();
    assert!(
        shm >= 5 && files.len() >= 20,
        "too few files seen: {files:?}"
    );
    let bad = hygiene::writable_by_others(&files);
    // Stop the run before asserting, so that a failure leaves nothing behind.
    // SAFETY: signals this process (the run's handler only sets a flag).
    unsafe { libc::kill(std::process::id() as libc::pid_t, libc::SIGINT) };
    let _ = h.join().unwrap();
    assert!(bad.is_empty(), "writable by group/other: {bad:?}");
    assert_clean(&id);
}

#[test]
fn a_missing_stage_binary_is_named_and_nothing_is_left() {
    let _g = serial();
    let text = format!("{PASSIVE}[stages]\nestimator = \"/nonexistent/qc-estimator-x\"\n");
    let (scn, path) = scenario("missing", &text);
    let id = run_id("missing");
    let err = run_multiprocess(&scn, &path, &opts(&id)).unwrap_err();
    match &err {
        MpError::Spawn { stage, .. } => assert_eq!(*stage, StageName::Estimator, "{err}"),
        other => panic!("expected Spawn, got {other:?}"),
    }
    assert!(err.to_string().contains("estimator"), "{err}");
    assert_clean(&id);
}

// ---- the bench as a process of its own: SIGINT and SIGKILL to it --------------------------

const HELPER_ENV: &str = "QCB_TEST_HELPER_RUN_ID";

/// Not a test by itself: the body of the "bench process" that the two tests below start (this
/// test executable, run again with `--exact --ignored helper_bench_process`). It runs a long
/// paced run, prints QCB-HELPER-RUNNING once 300 ticks are done, and exits 0 on success, 3 when
/// interrupted, 4 on any other error.
#[test]
#[ignore = "helper process of the bench-process tests"]
fn helper_bench_process() {
    let Ok(id) = std::env::var(HELPER_ENV) else {
        return;
    };
    let (scn, path) = scenario(&id, LONG);
    let progress = Arc::new(AtomicU64::new(0));
    let p2 = progress.clone();
    std::thread::spawn(move || {
        wait_progress(&p2, 300);
        println!("QCB-HELPER-RUNNING");
    });
    let o = MpOptions {
        pace: Pace::Realtime,
        progress: Some(progress),
        ..opts(&id)
    };
    let code = match run_multiprocess(&scn, &path, &o) {
        Ok(_) => 0,
        Err(MpError::Interrupted { .. }) => 3,
        Err(e) => {
            eprintln!("helper: {e}");
            4
        }
    };
    std::process::exit(code);
}

/// Starts the helper bench process for run `id` and waits until its run is under way.
fn start_bench_process(id: &str) -> std::process::Child {
    use std::io::BufRead;
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "multiprocess::helper_bench_process",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(HELPER_ENV, id)
        // Its files go under this process's private folder, removed when this one exits (the
        // helper itself may be killed before it can clean up).
        .env(
            crate::common::PARENT_ROOT_ENV,
            crate::common::tmpdir("helper"),
        )
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    loop {
        match lines.next() {
            Some(Ok(l)) if l.contains("QCB-HELPER-RUNNING") => break,
            Some(Ok(_)) => continue,
            _ => panic!("the bench process ended before its run was under way"),
        }
    }
    // Keep reading its stdout so that it never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    child
}

fn wait_no_stage_children_of(pid: u32, within: Duration) {
    let until = Instant::now() + within;
    loop {
        let left = live_stage_children_of(pid);
        if left.is_empty() {
            return;
        }
        assert!(
            Instant::now() < until,
            "stage processes of {pid} left: {left:?}"
        );
        std::thread::yield_now();
    }
}

/// The stages' private folders (`$TMPDIR/qcb-stages-*`) whose owner file names `pid`.
fn stages_dirs_of(pid: u32) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(std::env::temp_dir()).unwrap().flatten() {
        let p = e.path();
        let named = p
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with(hygiene::STAGES_DIR_PREFIX));
        let owner = std::fs::read_to_string(p.join(hygiene::STAGES_DIR_OWNER)).unwrap_or_default();
        if named && owner.split_whitespace().next() == Some(&pid.to_string()) {
            out.push(p);
        }
    }
    out
}

/// SIGINT, SIGTERM, and (issue 35) SIGHUP of a closed terminal or SSH session and SIGQUIT
/// (Ctrl-\), which killed the bench like SIGKILL: each ends the run cleanly, its stages, its
/// shared memory and its stages' folder gone.
#[test]
fn sigint_to_a_bench_process_ends_its_stages_cleanly() {
    let _g = serial();
    for (tag, sig) in [
        ("p-int", libc::SIGINT),
        ("p-term", libc::SIGTERM),
        ("p-hup", libc::SIGHUP),
        ("p-quit", libc::SIGQUIT),
    ] {
        let id = run_id(tag);
        let mut bench = start_bench_process(&id);
        let pid = bench.id();
        assert_eq!(live_stage_children_of(pid).len(), 4);
        assert_eq!(stages_dirs_of(pid).len(), 1, "{tag}");
        let t = Instant::now();
        // SAFETY: signals a child process of ours.
        assert_eq!(unsafe { libc::kill(pid as libc::pid_t, sig) }, 0);
        let status = bench.wait().unwrap();
        assert_eq!(
            status.code(),
            Some(3),
            "{tag}: the bench process did not report the interruption: {status:?}"
        );
        assert!(
            t.elapsed() < Duration::from_millis(1000),
            "{tag}: took {:?}",
            t.elapsed()
        );
        wait_no_stage_children_of(pid, Duration::from_secs(1));
        let left = hygiene::leftover_files(&RunNames::new(&id).unwrap());
        assert!(left.is_empty(), "{tag}: files of run {id} left: {left:?}");
        assert!(
            stages_dirs_of(pid).is_empty(),
            "{tag}: the stages' folder is left"
        );
    }
}

#[test]
fn sigkill_of_the_bench_takes_the_stages_along_and_the_next_run_cleans_up() {
    let _g = serial();
    let id = run_id("p-kill");
    let mut bench = start_bench_process(&id);
    let pid = bench.id();
    let stages = live_stage_children_of(pid);
    assert_eq!(stages.len(), 4);
    // SAFETY: kills a child process of ours.
    assert_eq!(unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) }, 0);
    bench.wait().unwrap();
    // PR_SET_PDEATHSIG: the stages die with the bench (they are re-parented, so look by pid).
    let until = Instant::now() + Duration::from_secs(2);
    while stages.iter().any(|(p, _)| {
        std::path::Path::new(&format!("/proc/{p}/stat")).exists()
            && std::fs::read_to_string(format!("/proc/{p}/stat"))
                .map(|s| !s.contains(") Z"))
                .unwrap_or(false)
    }) {
        assert!(
            Instant::now() < until,
            "stages survived the bench: {stages:?}"
        );
        std::thread::yield_now();
    }
    // Nobody cleaned up: the dead run's files are there ...
    let names = RunNames::new(&id).unwrap();
    assert!(
        !hygiene::leftover_files(&names).is_empty(),
        "expected stale files of the killed run"
    );
    let dirs = stages_dirs_of(pid);
    assert_eq!(dirs.len(), 1, "the killed bench's stages' folder");
    // ... until the next run starts, which removes the stale resources of dead runs and
    // (issue 35) the stages' folder of the dead bench.
    fresh_run_passes("a-pkill");
    let left = hygiene::leftover_files(&names);
    assert!(
        left.is_empty(),
        "stale files of run {id} left after the next run: {left:?}"
    );
    assert!(
        !dirs[0].exists(),
        "{} left after the next run",
        dirs[0].display()
    );
}

/// Signal faults (`[[faults]]`) on every channel, every kind: the stage processes inject them
/// on the inputs they receive exactly as the in-process chain does, so the physics stays bit
/// for bit the in-process run's; and the faults do change it (against the same seed without).
#[test]
fn signal_faults_are_bit_identical_in_and_across_processes() {
    let _g = serial();
    let faults = "\
[[faults]]\nchannel = \"meas.y1\"\nkind = \"noise\"\nsd = 0.5\nfrom = 0.2\nto = 0.6\n\
[[faults]]\nchannel = \"meas.y2\"\nkind = \"stuck\"\nfrom = 0.3\nto = 0.5\n\
[[faults]]\nchannel = \"meas.y2\"\nkind = \"dropout\"\nfrom = 1.0\nto = 1.1\n\
[[faults]]\nchannel = \"estimate.x1\"\nkind = \"spike\"\nvalue = 0.01\nfrom = 1.2\n\
[[faults]]\nchannel = \"estimate.x2\"\nkind = \"delay\"\nticks = 5\nfrom = 0.4\nto = 1.4\n\
[[faults]]\nchannel = \"estimate.x3\"\nkind = \"drift\"\nrate = 0.2\nfrom = 0.5\nto = 0.9\n\
[[faults]]\nchannel = \"estimate.x4\"\nkind = \"dropout\"\nfrom = 0.7\nto = 0.8\n\
[[faults]]\nchannel = \"estimate.x5\"\nkind = \"bias\"\nbias = 0.01\nfrom = 1.5\nto = 1.9\n\
[[faults]]\nchannel = \"cmd.fa\"\nkind = \"scale\"\ngain = 0.5\nfrom = 0.2\nto = 1.0\n\
[[faults]]\nchannel = \"cmd.fa\"\nkind = \"delay\"\nticks = 3\nfrom_tick = 1000\nto_tick = 1800\n";
    let (scn, path) = scenario("sigf", &format!("{OSMC_DS0}{faults}"));
    let (clean, _) = scenario("sigf0", OSMC_DS0);
    assert_eq!(scn.fault_plan().faults.len(), 10);
    let reference = run_in_process(&scn).unwrap();
    let without = run_in_process(&clean).unwrap();
    assert!(
        reference
            .iter()
            .zip(&without)
            .any(|(a, b)| a.plant.x2 != b.plant.x2),
        "the faults did not change the physics"
    );
    let max = run_ok(&scn, &path, &opts(&run_id("sigf-max")));
    assert_same("signal faults, pace max", &reference, &max.records);
}

/// The `/fault` channel of a faulted run's log is the same, message for message, whether the
/// run was in process or across processes (`bench run --out`).
#[test]
fn the_fault_channel_is_the_same_in_and_across_processes() {
    let _g = serial();
    let text = format!(
        "{IOSMC}[[faults]]\nchannel = \"meas.y1\"\nkind = \"noise\"\nsd = 0.3\nfrom = 0.5\nto = 0.6\n\
         [[faults]]\nchannel = \"cmd.fa\"\nkind = \"delay\"\nticks = 5\nfrom = 1.0\nto = 1.2\n"
    );
    let (_, path) = scenario("sigflog", &text);
    let dir = tempfile::tempdir().unwrap();
    let mut logs = Vec::new();
    for (tag, extra) in [("inp", vec!["--in-process"]), ("mp", vec![])] {
        let out = dir.path().join(tag);
        let st = std::process::Command::new(stage_program())
            .arg("run")
            .arg(&path)
            .args(&extra)
            .arg("--out")
            .arg(&out)
            .env("QCB_IOX_BASE", crate::common::iox_base("sigflog"))
            .output()
            .unwrap();
        assert!(
            st.status.success(),
            "{tag}: {}",
            String::from_utf8_lossy(&st.stderr)
        );
        logs.push(qc_log::read_fault_events(&out.join("run.mcap")).unwrap());
    }
    assert_eq!(logs[0].len(), 300);
    assert_eq!(logs[0], logs[1]);
}
