//! The Python package as a user installs it: `pip install ./python` into a virtual environment,
//! which builds the native reader (qcbench.log._native, the bench's log crate) through maturin.
//!
//! Two environments, each made once per test process under the target dir and reused by later
//! runs while the sources that go into the package do not change (a stamp of their hash):
//! - [`Venv::Clean`]: a plain venv, as in docs/python.md (tests/it/python.rs: the Python stage);
//! - [`Venv::Analysis`]: a venv that sees the interpreter's own packages (tests/requirements.txt:
//!   pandas, pyarrow, polars, nbclient, the independent `mcap` reader...) with the package
//!   installed over them (tests/it/analysis.rs).
//!
//! The build is cheap when repeated: maturin builds in the tests' own profile (`--profile ci`)
//! into this workspace's target dir. The first build compiles the native crate's own
//! dependencies (pyo3, numpy) and again the crates whose features differ when it is built alone
//! (docs/ci.md has the measured cost); it starts at the suite's first test ([`build_ahead`]).

use std::hash::{Hash, Hasher};
use std::io::Write;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Instant;

/// The two environments (see the module docs).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Venv {
    Clean,
    Analysis,
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The workspace's target folder (the one this test binary was built in).
pub fn target_dir() -> PathBuf {
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    tmp.parent().map(Path::to_path_buf).unwrap_or(tmp)
}

/// Every file under `dir` (recursively, without `__pycache__`), sorted.
fn files_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n != "__pycache__") {
                files_under(&p, out);
            }
        } else {
            out.push(p);
        }
    }
}

/// A hash of what goes into the installed package: the Python sources, pyproject.toml, the
/// native crate, the log crate and the crates it builds on, and Cargo.lock.
fn source_hash() -> String {
    let root = repo();
    let mut files = vec![root.join("python/pyproject.toml"), root.join("Cargo.lock")];
    for d in [
        "python/qcbench",
        "python/native",
        "bench/log",
        "processes/stages",
        "processes/scenario",
        "processes/rt",
    ] {
        files_under(&root.join(d), &mut files);
    }
    files.sort();
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for f in files {
        f.strip_prefix(&root).unwrap_or(&f).hash(&mut h);
        std::fs::read(&f).unwrap_or_default().hash(&mut h);
    }
    format!("{:016x}", h.finish())
}

fn run_ok(cmd: &mut Command, what: &str) -> Result<(), String> {
    let out = cmd
        .output()
        .map_err(|e| format!("{what}: cannot start: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{what} failed ({}):\n{}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(())
}

/// `pip install ARGS` with the venv's pip, building the native reader in the tests' profile
/// into this workspace's target dir.
pub fn pip_install(bin: &Path, args: &[&str]) -> Command {
    let mut cmd = Command::new(bin.join("python3"));
    cmd.args(["-m", "pip", "install", "-q", "--disable-pip-version-check"])
        .args(args)
        .env("CARGO_TARGET_DIR", target_dir())
        .env("MATURIN_PEP517_ARGS", "--profile ci")
        .current_dir(repo());
    cmd
}

fn make_venv(kind: Venv, ahead: bool) -> Result<PathBuf, String> {
    let name = match kind {
        Venv::Clean => "pyvenv",
        Venv::Analysis => "pyvenv-analysis",
    };
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let bin = dir.join("bin");
    let stamp = dir.join("qcbench-source.hash");
    let hash = source_hash();
    if bin.join("python3").exists()
        && std::fs::read_to_string(&stamp).ok().as_deref() == Some(hash.as_str())
    {
        return Ok(bin);
    }
    let _ = std::fs::remove_file(&stamp);
    if !bin.join("python3").exists() {
        let mut venv = Command::new("python3");
        venv.args(["-m", "venv"]);
        if kind == Venv::Analysis {
            venv.arg("--system-site-packages");
        }
        run_ok(
            venv.arg(&dir),
            "python3 -m venv (needs Python 3 with the venv module)",
        )?;
    }
    // What a user runs: one command (the registries give iceoryx2==0.10.0, numpy and maturin;
    // cargo builds the native reader).
    let t = Instant::now();
    let mut install = pip_install(&bin, &[repo().join("python").to_str().unwrap_or("python")]);
    if ahead {
        // Built ahead, the install and the cargo build under it yield to the running tests.
        // SAFETY: setpriority is a plain system call, safe between fork and exec.
        unsafe {
            install.pre_exec(|| {
                libc::setpriority(libc::PRIO_PROCESS, 0, 10);
                Ok(())
            });
        }
    }
    run_ok(
        &mut install,
        "pip install ./python (needs a Rust toolchain for the native reader)",
    )?;
    // Straight to the process's stderr, past the test harness's capture: CI's log shows what
    // the build of the native reader costs (docs/ci.md).
    let _ = writeln!(
        std::io::stderr(),
        "ci-time: pip install ./python ({name}) {:.1} s",
        t.elapsed().as_secs_f64()
    );
    std::fs::write(&stamp, hash).map_err(|e| e.to_string())?;
    Ok(bin)
}

/// The environment, made once per test process: the first caller makes it, the others (a test,
/// or [`build_ahead`]'s thread) wait for the same result.
fn venv(kind: Venv, ahead: bool) -> &'static Result<PathBuf, String> {
    static CLEAN: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    static ANALYSIS: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let cell = match kind {
        Venv::Clean => &CLEAN,
        Venv::Analysis => &ANALYSIS,
    };
    cell.get_or_init(|| make_venv(kind, ahead))
}

/// The bin folder of the environment (made on first use; a failure fails every test that
/// needs it).
pub fn venv_bin(kind: Venv) -> PathBuf {
    match venv(kind, false) {
        Ok(p) => p.clone(),
        Err(e) => panic!("cannot set up the Python environment: {e}"),
    }
}

/// The tests that use each environment: `slow::analysis` the analysis one, `slow::python` the
/// clean one.
const USERS: [(Venv, &str); 2] = [
    (Venv::Analysis, "slow::analysis::"),
    (Venv::Clean, "slow::python::"),
];

/// Starts making the environments that this run of the test binary will use on a thread of
/// their own, at the suite's first test. Made on demand instead, the first environment (about a
/// minute: maturin builds the native reader's crates) held both test threads at once, the
/// second Python test waiting for the first's build, with the CPU half idle; started at the
/// beginning (at nice 10), the build overlaps the real-time tests, which leave the CPU mostly
/// idle. A helper process of a test (it has [`super::PARENT_ROOT_ENV`]) builds nothing ahead.
pub fn build_ahead() {
    if std::env::var_os(super::PARENT_ROOT_ENV).is_some() {
        return;
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    let wanted: Vec<Venv> = USERS
        .iter()
        .filter(|(_, module)| run_includes(&args, module))
        .map(|(kind, _)| *kind)
        .collect();
    if wanted.is_empty() {
        return;
    }
    std::thread::spawn(move || {
        for kind in wanted {
            let _ = venv(kind, true);
        }
    });
}

/// Whether a test run with the harness arguments `args` (filters, `--skip`, `--exact`, ...)
/// includes tests of `module` (a path prefix such as `slow::python::`). It errs towards "no"
/// when unsure (a filter that only matches inside a test's own name): an environment not built
/// ahead is built by the first test that needs it.
fn run_includes(args: &[String], module: &str) -> bool {
    const WITH_VALUE: [&str; 6] = [
        "--test-threads",
        "--format",
        "--color",
        "--logfile",
        "--shuffle-seed",
        "-Z",
    ];
    let (mut filters, mut skips, mut exact) = (Vec::new(), Vec::new(), false);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--list" => return false,
            "--exact" => exact = true,
            "--skip" => skips.extend(it.next()),
            a if WITH_VALUE.contains(&a) => {
                it.next();
            }
            a if a.starts_with('-') => {}
            _ => filters.push(a.as_str()),
        }
    }
    let matches = |f: &str| f.starts_with(module) || (!exact && module.contains(f));
    let skipped = skips.iter().any(|s| !exact && module.contains(s.as_str()));
    (filters.is_empty() || filters.iter().any(|f| matches(f))) && !skipped
}

#[cfg(test)]
mod tests {
    use super::run_includes;

    fn includes(args: &str) -> bool {
        let args: Vec<String> = args.split_whitespace().map(String::from).collect();
        run_includes(&args, "slow::python::")
    }

    #[test]
    fn the_python_envs_are_built_ahead_only_for_runs_that_include_their_tests() {
        for yes in [
            "",
            "--test-threads 2",
            "slow::",
            "python",
            "trust slow::python::",
            "slow::python::a_step_that_raises --exact",
            "--skip slow::analysis",
        ] {
            assert!(includes(yes), "{yes:?} includes slow::python");
        }
        for no in [
            "trust::",
            "--skip slow::",
            "--skip python",
            "--list",
            "--exact slow",
            "--skip x --skip slow::python::",
            "--format json slow::analysis::",
        ] {
            assert!(!includes(no), "{no:?} does not include slow::python");
        }
    }
}
