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
//! tests/check_columns.py compares its columns with the independent PyPI `mcap` package's
//! decoding of the same logs, bit for bit, and each topic read alone over a window of ticks
//! with the whole read.
//!
//! Python: the package installed as a user installs it (`pip install ./python`, which builds
//! the native reader) into a venv that also sees tests/requirements.txt's packages (pandas,
//! pyarrow, polars, nbclient, mcap...; tests/it/common/python_env.rs). The Python controller's
//! run uses `python3` from PATH with the stage from the source tree (PYTHONPATH=python).
//! Folders come from `tempfile`; each multi-process run has its own iceoryx2 base and is
//! checked to leave nothing behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::{assert_clean, iox_base, run_in_base, serial, venv_bin, BenchRun, Venv};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

const HINT: &str =
    "(python3 needs tests/requirements.txt: python3 -m pip install -r tests/requirements.txt)";

/// `python3 ARGS` of the analysis venv (the package installed, tests/requirements.txt seen),
/// in the repository.
fn python(args: &[&str]) -> Output {
    Command::new(venv_bin(Venv::Analysis).join("python3"))
        .args(args)
        .current_dir(repo())
        .env_remove("PYTHONPATH")
        .output()
        .expect("the analysis venv's python3")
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

/// tests/check_columns.py on logs of every kind (in-process, multi-process with `/timing`, a
/// run with signal faults and its `/fault`, and a copy with NaN payloads, infinities, -0.0 and
/// subnormals written by mcap's own writer): every column equals the independent `mcap`
/// package's decoding bit for bit, and each topic read alone over a window equals its rows.
#[test]
fn the_columns_equal_the_mcap_package_s_decoding_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let inproc = run_log(
        &dir.path().join("a"),
        "scenarios/osmc_road_b.toml",
        &[&["--in-process"][..], &SHORT].concat(),
        None,
    );
    let mp = run_log(
        &dir.path().join("b"),
        "scenarios/osmc_road_b.toml",
        &SHORT,
        Some("acol"),
    );
    let faulted = run_log(
        &dir.path().join("c"),
        "scenarios/faults/y2_stuck_control.toml",
        &["--in-process", "--set", "duration=3.0"],
        None,
    );
    let o = python(&[
        "tests/check_columns.py",
        s(&inproc),
        s(&mp),
        s(&faulted),
        "--nonfinite-copy",
        s(dir.path()),
    ]);
    let out = text(&o);
    assert!(o.status.success(), "{out} {HINT}");
    assert_eq!(out.matches("bit for bit").count(), 4, "{out}");
    assert!(out.contains("/timing") && out.contains("/fault"), "{out}");
}

/// Issue 35: a faulted run's `/fault` is a topic like any other (no "unknown topic" warning),
/// read as `bench export` writes it (`fault.csv`, `fault.parquet`).
#[test]
fn a_faulted_run_s_fault_events_are_a_topic() {
    let dir = tempfile::tempdir().unwrap();
    let log = run_log(
        dir.path(),
        "scenarios/faults/y2_stuck_control.toml",
        &["--in-process", "--set", "duration=3.0"],
        None,
    );
    let out = check_against_the_bench(&log, "complete", false);
    assert!(out.contains("/fault"), "{out}");
    let code = "import sys, warnings, qcbench.log\n\
        with warnings.catch_warnings(record=True) as w:\n    warnings.simplefilter('always')\n    run = qcbench.log.read(sys.argv[1])\n\
        f = run.topic('/fault')\n\
        print(run.topics, len(f), run.counts['/fault'], sorted(set(f['channel'])), [str(x.message) for x in w])\n";
    let o = python(&["-c", code, s(&log)]);
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    assert!(
        out.starts_with("['/plant', '/meas', '/estimate', '/command', '/fault']"),
        "{out}"
    );
    assert!(out.contains("['meas.y2'] []"), "{out}");
    assert!(!out.contains("unknown topic"), "{out}");
}

/// Issue 35: the summary section's CRC is checked. A byte flipped in the footer's CRC, or a
/// byte of a channel's topic in the summary section made invalid UTF-8, is a damaged log for
/// `qcbench.log.read` (a `LogError` naming the file and the CRC, never a codec message) as for
/// `bench info` and `bench score` (exit 2); for a selective read too.
#[test]
fn a_damaged_summary_section_is_a_damaged_log_for_both_readers() {
    let dir = tempfile::tempdir().unwrap();
    let log = run_log(
        dir.path(),
        "scenarios/osmc_road_b.toml",
        &[&["--in-process"][..], &SHORT].concat(),
        None,
    );
    let bytes = std::fs::read(&log).unwrap();
    // The footer: opcode, length, summary_start, summary_offset_start, summary_crc, then magic.
    let footer = bytes.len() - 8 - 29;
    let start = u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().unwrap()) as usize;
    let topic_at = start
        + bytes[start..]
            .windows(9)
            .position(|w| w == b"/estimate")
            .unwrap()
        + 1;
    let mut crc = bytes.clone();
    crc[footer + 25] ^= 0x01;
    let mut utf8 = bytes;
    utf8[topic_at] = 0xff;
    let code = "import sys, qcbench.log\n\
        kw = {'topics': ['/plant'], 'ticks': (0, 10)} if sys.argv[2] == 'part' else {}\n\
        try:\n    qcbench.log.read(sys.argv[1], **kw)\nexcept qcbench.log.LogError as e:\n    print(e.kind, e)\n    sys.exit(3)\n";
    for (name, damaged) in [("crc.mcap", crc), ("utf8.mcap", utf8)] {
        let bad = dir.path().join(name);
        std::fs::write(&bad, damaged).unwrap();
        for how in ["whole", "part"] {
            let p = python(&["-c", code, s(&bad), how]);
            let py = text(&p);
            assert_eq!(p.status.code(), Some(3), "{name} {how}: {py}");
            assert!(
                py.starts_with(&format!("damaged {}: damaged MCAP file: ", bad.display())),
                "{name} {how}: {py}"
            );
            assert!(py.to_lowercase().contains("summary"), "{name} {how}: {py}");
            assert!(
                !py.contains("codec") && !py.to_lowercase().contains("utf-8"),
                "{name} {how}: {py}"
            );
        }
        for verb in ["info", "score"] {
            let b = crate::common::bench()
                .args([verb, s(&bad)])
                .output()
                .unwrap();
            assert_eq!(
                b.status.code(),
                Some(2),
                "bench {verb} {name}: {}",
                text(&b)
            );
        }
    }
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
    let o = Command::new(venv_bin(Venv::Analysis).join("python3"))
        .args(["-c", code, s(&nb), s(&repo().join("examples/analysis"))])
        .current_dir(repo())
        .env_remove("PYTHONPATH")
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
