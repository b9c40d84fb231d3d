//! Helpers shared by the end-to-end suites (each suite includes this module with `mod common;`):
//! the bench binary, temporary folders, the suites' serial lock, and a bench run in its own
//! iceoryx2 base with the checks that it left nothing behind.
#![allow(dead_code)] // each suite uses its own subset

mod python_env;
pub use python_env::{pip_install, venv_bin, Venv};

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

/// The `bench` binary of this build.
pub fn bench() -> Command {
    at_first_use();
    Command::new(env!("CARGO_BIN_EXE_bench"))
}

/// What the suite starts once, at the first test that asks this module for anything (a bench
/// command, a folder, the serial lock): the Python environments' build, ahead of the tests that
/// use them ([`python_env::build_ahead`]).
fn at_first_use() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(python_env::build_ahead);
}

/// The cargo that runs this build (`$CARGO`), in the repository's folder.
pub fn cargo() -> Command {
    let mut cmd = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
    cmd
}

/// Runs `cmd`, asserts that it succeeded (else shows its stderr) and parses its stdout as JSON.
pub fn json_of(mut cmd: Command) -> serde_json::Value {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// This test process's private folder: made once by `tempfile` in `base` (new, 0700, an
/// unpredictable name), so nothing of a test lives at a path another user could guess or plant.
fn private_root(
    cell: &'static OnceLock<tempfile::TempDir>,
    base: &Path,
    prefix: &str,
) -> &'static Path {
    cell.get_or_init(|| {
        remove_private_roots_at_exit();
        tempfile::Builder::new()
            .prefix(prefix)
            .tempdir_in(base)
            .unwrap()
    })
    .path()
}

static TEST_ROOT: OnceLock<tempfile::TempDir> = OnceLock::new();
static IOX_ROOT: OnceLock<tempfile::TempDir> = OnceLock::new();

/// A static is never dropped, so the private folders would outlive the test process (a run of
/// the suite left about 280 MB in /tmp): they are removed when it exits, passed or failed.
/// `QCB_KEEP_TEST_FILES=1` keeps them, to look at a failed test's files.
fn remove_private_roots_at_exit() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    extern "C" fn remove() {
        if std::env::var_os("QCB_KEEP_TEST_FILES").is_some() {
            return;
        }
        for root in [&TEST_ROOT, &IOX_ROOT] {
            if let Some(d) = root.get() {
                let _ = std::fs::remove_dir_all(d.path());
            }
        }
    }
    // SAFETY: registers a plain function without arguments; libc runs it at exit().
    ONCE.call_once(|| assert_eq!(unsafe { libc::atexit(remove) }, 0));
}

fn test_root() -> &'static Path {
    static PARENTS: OnceLock<Option<PathBuf>> = OnceLock::new();
    let parents = PARENTS.get_or_init(|| std::env::var_os(PARENT_ROOT_ENV).map(PathBuf::from));
    match parents {
        Some(p) => p,
        None => private_root(&TEST_ROOT, &std::env::temp_dir(), "qcbench-test-"),
    }
}

/// A folder of the test process that started this one (a helper process of a test): this
/// process's files go there, and that process removes them.
pub const PARENT_ROOT_ENV: &str = "QCB_TEST_PARENT_ROOT";

/// A fresh, empty folder `tag` in this test process's private folder.
pub fn tmpdir(tag: &str) -> PathBuf {
    at_first_use();
    let d = test_root().join(format!("{tag}-{}", next_serial()));
    std::fs::create_dir(&d).unwrap();
    d
}

/// A number no other call in this test process gets: tests run in parallel, so a folder named
/// by its tag alone could be another test's (two tests used "bad"), and emptying it for a fresh
/// start pulled the files, or the iceoryx2 base, from under a running bench.
fn next_serial() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// The folder `tag` in this test process's private folder, created if needed and never emptied
/// (for files that several tests of the process share).
pub fn shared_dir(tag: &str) -> PathBuf {
    let d = test_root().join(tag);
    std::fs::create_dir_all(&d).unwrap();
    d
}

static SERIAL: Mutex<()> = Mutex::new(());

/// One multi-process run at a time within a suite: each spawns four processes on a shared
/// 2-core machine, and some have short watchdogs.
pub fn serial() -> MutexGuard<'static, ()> {
    at_first_use();
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// This test process's private folder of iceoryx2 bases, short (in /tmp: the unix socket paths
/// under a base must stay short).
fn iox_root() -> &'static Path {
    private_root(&IOX_ROOT, Path::new("/tmp"), "qcbt-")
}

/// A short iceoryx2 base for one run, not yet created, that no other call gets (see
/// [`next_serial`]). At most 10 characters: the first 6 of `tag` and the number, so that the
/// unix socket paths under it stay within `sun_path`.
pub fn iox_base(tag: &str) -> PathBuf {
    at_first_use();
    let head: String = tag.chars().take(6).collect();
    iox_root().join(format!("{head}{}", next_serial()))
}

/// The iceoryx2 base `tag`, created if needed and never emptied (shared by a suite's runs).
pub fn shared_iox_base(tag: &str) -> PathBuf {
    let b = iox_root().join(tag);
    std::fs::create_dir_all(&b).unwrap();
    b
}

/// A finished `bench` process.
pub struct BenchRun {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
    pub pid: u32,
    pub took: Duration,
}

/// Runs `cmd` (a `bench` command) with the iceoryx2 base `base` and waits for it.
pub fn run_in_base(mut cmd: Command, base: &Path) -> BenchRun {
    let t = Instant::now();
    let child = cmd
        .env("QCB_IOX_BASE", base)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let out = child.wait_with_output().unwrap();
    BenchRun {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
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
pub fn stage_processes_of(pid: u32) -> Vec<String> {
    let mut out = Vec::new();
    let tag = format!("--run-id\0{pid}-");
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(p) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let stat = std::fs::read_to_string(format!("/proc/{p}/stat")).unwrap_or_default();
        if stat.contains(") Z") {
            continue;
        }
        let cmdline = std::fs::read(format!("/proc/{p}/cmdline")).unwrap_or_default();
        if String::from_utf8_lossy(&cmdline).contains(&tag) {
            out.push(format!("{p}: {stat}"));
        }
    }
    out
}

/// No file of the bench's runs in /dev/shm (prefix `qcb_<pid>-`) or under the base, no stage
/// process left (PR_SET_PDEATHSIG would end them with the bench: allow it a moment), and the
/// bench did not have to sweep files that a stage left.
pub fn assert_clean(r: &BenchRun, base: &Path) {
    let shm = shm_files_of(r.pid);
    let mut left = Vec::new();
    files_under(base, &mut left);
    let _ = std::fs::remove_dir_all(base);
    assert!(shm.is_empty(), "files left in /dev/shm: {shm:?}");
    assert!(
        left.is_empty(),
        "files left under {}: {left:?}",
        base.display()
    );
    assert!(
        !r.stderr.contains("iceoryx2 left"),
        "a stage left files: {}",
        r.stderr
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

/// The files in /dev/shm of the runs of bench process `pid` (run ids start with its pid).
pub fn shm_files_of(pid: u32) -> Vec<String> {
    let prefix = format!("qcb_{pid}-");
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter(|n| n.starts_with(&prefix))
        .collect()
}

/// No file of the runs of bench process `pid` left in /dev/shm.
pub fn assert_no_shm_of(pid: u32) {
    let left = shm_files_of(pid);
    assert!(left.is_empty(), "files left in /dev/shm: {left:?}");
}

/// The metrics of `bench run --json`: the object without the run-level keys (the log's path, the
/// mode, the scenario, the timing, its attribution, a load, a live server), i.e. the physics'
/// numbers that two runs of the same scenario and seed must share bit for bit.
pub fn physics_metrics(v: &serde_json::Value) -> serde_json::Value {
    let mut m = v.as_object().expect("a JSON object").clone();
    for k in [
        "log",
        "mode",
        "timing",
        "scenario",
        "attribution",
        "load",
        "live",
    ] {
        m.remove(k);
    }
    assert!(m.contains_key("accel_iso_rms_psd"), "{v}");
    serde_json::Value::Object(m)
}
