//! Post-analysis outside the bench: `qcbench.log` (python/qcbench/log) reads every kind of log
//! the bench writes as the bench reads it, `bench export` writes CSV and Parquet that pandas
//! and polars read back bit for bit, and the notebook examples/analysis/post_analysis.ipynb
//! runs without a cell error.
//!
//! The logs: an in-process run, a multi-process run (with `/timing`), a run whose controller is
//! Python (examples/python/passive.py), a run a fault ends (its `/summary` gives the error), a
//! truncated copy (the prefix, with a warning) and a damaged one (an error from both readers).
//! For each, `bench score --json` and `bench export` (CSV and Parquet) give the bench's
//! reading, and tests/check_log_reader.py compares `qcbench.log.read` with it.
//!
//! Python: `python3` from PATH with tests/requirements.txt installed (as CI does; iceoryx2
//! for the Python controller, pandas, pyarrow, polars, nbclient...), and the package from the
//! source tree (PYTHONPATH=python). Folders come from `tempfile`; each multi-process run has
//! its own iceoryx2 base and is checked to leave nothing behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::{assert_clean, iox_base, run_in_base, serial, BenchRun};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

const HINT: &str =
    "(python3 needs tests/requirements.txt: python3 -m pip install -r tests/requirements.txt)";

/// `python3 ARGS` with the package from the source tree, in the repository.
fn python(args: &[&str]) -> Output {
    Command::new("python3")
        .args(args)
        .current_dir(repo())
        .env("PYTHONPATH", repo().join("python"))
        .output()
        .expect("python3 must be on PATH")
}

fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr)
}

fn bench_ok(args: &[&str]) -> Output {
    let o = crate::common::bench()
        .args(args)
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(o.status.success(), "bench {args:?}: {}", text(&o));
    o
}

/// A multi-process `bench run` in its own iceoryx2 base (checked clean afterwards).
fn bench_in_base(args: &[&str], tag: &str) -> BenchRun {
    let _g = serial();
    let base = iox_base(tag);
    let mut cmd = crate::common::bench();
    cmd.args(args)
        .current_dir(repo())
        .env("PYTHONPATH", repo().join("python"));
    let r = run_in_base(cmd, &base);
    assert_clean(&r, &base);
    r
}

const SHORT: [&str; 4] = ["--set", "duration=2.0", "--set", "estimator.max_time=1.0"];

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `bench run SCENARIO --out DIR ...`; the log's path.
fn run_log(dir: &Path, scenario: &str, extra: &[&str], tag: Option<&str>) -> PathBuf {
    let out = dir.join("run");
    let mut args = vec!["run", scenario, "--out", s(&out)];
    args.extend_from_slice(extra);
    match tag {
        None => {
            bench_ok(&args);
        }
        Some(tag) => {
            let r = bench_in_base(&args, tag);
            assert_eq!(r.code, 0, "bench {args:?}: {}", r.stderr);
        }
    }
    out.join("run.mcap")
}

/// The bench's reading of `log` (score, CSV and Parquet export), then the Python reader's check.
fn check_against_the_bench(log: &Path, expect: &str, timing: bool) -> String {
    let dir = log.parent().unwrap();
    // A failed or truncated log scores as incomplete, which `bench score` refuses without
    // --partial (exit 1): the reader is compared with its partial score.
    let mut score_args = vec!["score", s(log), "--json"];
    if expect != "complete" {
        score_args.push("--partial");
    }
    let score = bench_ok(&score_args);
    let score_path = dir.join("score.json");
    std::fs::write(&score_path, &score.stdout).unwrap();
    let (csv, pq) = (dir.join("bench-csv"), dir.join("bench-parquet"));
    bench_ok(&["export", s(log), "--format", "csv", "--out", s(&csv)]);
    bench_ok(&["export", s(log), "--format", "parquet", "--out", s(&pq)]);
    let mut args = vec![
        "tests/check_log_reader.py",
        s(log),
        "--score",
        s(&score_path),
        "--bench-csv",
        s(&csv),
        "--bench-parquet",
        s(&pq),
        "--expect",
        expect,
    ];
    if timing {
        args.push("--timing");
    }
    let o = python(&args);
    assert!(o.status.success(), "{} {HINT}", text(&o));
    text(&o)
}

#[test]
fn an_in_process_run_reads_as_the_bench_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    let log = run_log(
        dir.path(),
        "scenarios/osmc_road_b.toml",
        &[&["--in-process"][..], &SHORT].concat(),
        None,
    );
    let out = check_against_the_bench(&log, "complete", false);
    // The d_s0 phase ends by its stop rule (its length varies by seed), then 2000 active ticks.
    assert!(
        out.contains("complete, ") && out.contains("bit for bit"),
        "{out}"
    );
}

#[test]
fn a_multi_process_run_with_timing_reads_as_the_bench_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    let log = run_log(
        dir.path(),
        "scenarios/osmc_road_b.toml",
        &SHORT,
        Some("amp"),
    );
    let out = check_against_the_bench(&log, "complete", true);
    assert!(out.contains("/timing"), "{out}");
}

#[test]
fn a_python_controller_run_reads_as_the_bench_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    let log = run_log(
        dir.path(),
        "examples/python/passive.toml",
        &SHORT,
        Some("apy"),
    );
    let out = check_against_the_bench(&log, "complete", true);
    // The d_s0 phase ends by its stop rule (its length varies by seed), then 2000 active ticks.
    assert!(
        out.contains("complete, ") && out.contains("bit for bit"),
        "{out}"
    );
}

#[test]
fn a_failed_run_says_so_and_keeps_its_ticks() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("run");
    let args = [
        "run",
        "scenarios/fault_estimator_exit.toml",
        "--out",
        s(&out_dir),
    ];
    let r = bench_in_base(&args, "afl");
    assert_eq!(r.code, 1, "{}", r.stderr);
    let out = check_against_the_bench(&out_dir.join("run.mcap"), "failed", true);
    assert!(out.contains("failed, 1000 ticks"), "{out}");
}

/// A log cut at `frac` of its length, and one with a byte flipped in the middle.
fn damaged_copies(log: &Path) -> (PathBuf, PathBuf) {
    let bytes = std::fs::read(log).unwrap();
    let dir = log.parent().unwrap().parent().unwrap();
    let cut_dir = dir.join("cut");
    std::fs::create_dir_all(&cut_dir).unwrap();
    let cut = cut_dir.join("run.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let bad = dir.join("flipped.mcap");
    let mut flipped = bytes.clone();
    let i = flipped.len() / 2;
    flipped[i] ^= 0x40;
    std::fs::write(&bad, &flipped).unwrap();
    (cut, bad)
}

#[test]
fn a_truncated_log_gives_its_prefix_and_a_damaged_one_an_error_in_both_readers() {
    let dir = tempfile::tempdir().unwrap();
    let log = run_log(
        dir.path(),
        "scenarios/osmc_road_b.toml",
        &[
            "--in-process",
            "--set",
            "duration=8.0",
            "--set",
            "estimator.max_time=1.0",
        ],
        None,
    );
    let (cut, bad) = damaged_copies(&log);
    let out = check_against_the_bench(&cut, "truncated", false);
    assert!(out.contains("truncated, "), "{out}");

    let b = crate::common::bench()
        .args(["score", s(&bad)])
        .output()
        .unwrap();
    assert_eq!(b.status.code(), Some(2), "{}", text(&b));
    let bench_err = String::from_utf8_lossy(&b.stderr).into_owned();
    assert!(bench_err.contains("damaged MCAP file"), "{bench_err}");
    let code = "import sys, qcbench.log\ntry:\n    qcbench.log.read(sys.argv[1])\nexcept qcbench.log.LogError as e:\n    print(e.kind, e)\n    sys.exit(3)\n";
    let p = python(&["-c", code, s(&bad)]);
    assert_eq!(p.status.code(), Some(3), "{} {HINT}", text(&p));
    let py = text(&p);
    assert!(py.starts_with("damaged "), "{py}");
    assert!(
        py.contains(&format!("{}: damaged MCAP file: ", bad.display())),
        "{py}"
    );

    // Not a log at all: a clear error naming the file, from both.
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"name = \"not a log\"\n").unwrap();
    let p = python(&["-c", code, s(&junk)]);
    assert_eq!(p.status.code(), Some(3), "{}", text(&p));
    assert!(
        text(&p).contains(&format!("{}: not an MCAP file", junk.display())),
        "{}",
        text(&p)
    );
    let e = crate::common::bench()
        .args(["export", s(&junk), "--out", s(&dir.path().join("x"))])
        .output()
        .unwrap();
    assert_eq!(e.status.code(), Some(2), "{}", text(&e));
}

#[test]
fn the_post_analysis_notebook_runs_without_a_cell_error() {
    let nb = repo().join("examples/analysis/post_analysis.ipynb");
    let raw: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&nb).unwrap()).unwrap();
    for c in raw["cells"].as_array().unwrap() {
        if c["cell_type"] == "code" {
            assert_eq!(
                c["outputs"],
                serde_json::json!([]),
                "committed with outputs"
            );
            assert!(c["execution_count"].is_null(), "committed executed");
        }
    }
    let code = "import sys, nbformat\nfrom nbclient import NotebookClient\n\
        nb = nbformat.read(sys.argv[1], as_version=4)\n\
        NotebookClient(nb, timeout=600, kernel_name='python3', resources={'metadata': {'path': sys.argv[2]}}).execute()\n\
        out = [o.get('text', '') for c in nb.cells if c.cell_type == 'code' for o in c.get('outputs', [])]\n\
        print(''.join(out))\n";
    let o = Command::new("python3")
        .args(["-c", code, s(&nb), s(&repo().join("examples/analysis"))])
        .current_dir(repo())
        .env("PYTHONPATH", repo().join("python"))
        .env("QCBENCH_BENCH", env!("CARGO_BIN_EXE_bench"))
        .output()
        .expect("python3");
    let out = text(&o);
    assert!(o.status.success(), "the notebook failed: {out} {HINT}");
    assert!(
        out.contains("all equal to bench score within 1e-12 relative"),
        "{out}"
    );
}
