//! The run log: `bench run --out` writes one MCAP file; `bench score` recomputes the printed
//! metrics bit for bit; `bench replay` reproduces every output; `bench compare` finds the first
//! difference; the independent PyPI reader decodes every channel with the expected counts;
//! bad files give clear errors and no panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::tmpdir;

fn bench(args: &[&str]) -> Output {
    crate::common::bench().args(args).output().unwrap()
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
        // The d_s0 phase runs to its 1 s limit (the stop rule out of reach): 3000 ticks.
        "--set",
        "estimator.stop=\"none\"",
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
    // The new log differs from the old one first in the controller's output; physics that
    // differ are a finding, exit 1, as `bench replay` (the JSON is printed all the same).
    let differ = bench(&[
        "compare",
        l,
        out.join("run.mcap").to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(differ.status.code(), Some(1), "{differ:?}");
    assert!(
        String::from_utf8_lossy(&differ.stderr).contains("differ (first at tick"),
        "{differ:?}"
    );
    let c: serde_json::Value = serde_json::from_slice(&differ.stdout).unwrap();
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

/// Issue #25: `bench info` read the summary section without its CRC, so a damaged summary
/// printed wrong counts with exit 0. It checks the CRC as `read_run` does.
#[test]
fn info_checks_the_summary_section_s_crc() {
    let dir = tmpdir("info-crc");
    let (_, log) = run_logged(&dir, &[]);
    let info = bench(&["info", log.to_str().unwrap()]);
    assert!(info.status.success(), "{info:?}");
    let mut bytes = std::fs::read(&log).unwrap();
    let n = bytes.len();
    // Footer body: summary_start, summary_offset_start, summary_crc; then the 8-byte magic.
    let footer = n - 8 - 20;
    let summary_start = u64::from_le_bytes(bytes[footer..footer + 8].try_into().unwrap()) as usize;
    // The Statistics record (opcode 0x0b) of the summary: change its message count.
    let mut at = summary_start;
    while bytes[at] != 0x0b {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        at += 9 + len;
        assert!(at < footer, "no Statistics record in the summary");
    }
    bytes[at + 9] ^= 0x01;
    let bad = dir.join("bad-summary.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let o = bench(&["info", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("bad-summary.mcap") && err.contains("CRC"),
        "{err}"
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
        // --partial: a readable prefix is scored as what it is (incomplete) and exits 0.
        let o = bench(&["score", cut.to_str().unwrap(), "--json", "--partial"]);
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

// ---------------------------------------------------------------------------------------------
// `bench report RUN.mcap`

/// `bench` with the iceoryx2 files of its runs under a base of this test process (isolation
/// from other benches on the machine; the path stays short for the unix socket names).
fn bench_isolated(args: &[&str]) -> Output {
    let base = crate::common::shared_iox_base("qcbr");
    crate::common::bench()
        .args(args)
        .env("QCB_IOX_BASE", &base)
        .output()
        .unwrap()
}

/// The report's figures: the targets of its `![..](FILE.svg)` images, each checked to be a
/// non-empty, closed SVG document.
fn report_figures(dir: &Path, md: &str) -> Vec<String> {
    let mut figs = Vec::new();
    for part in md.split("](").skip(1) {
        let Some(end) = part.find(')') else { continue };
        let target = &part[..end];
        if !target.ends_with(".svg") || figs.iter().any(|f| f == target) {
            continue;
        }
        let path = dir.join(target);
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("report names {target}: {}: {e}", path.display()));
        let head = text.trim_start();
        assert!(
            head.starts_with("<svg") || head.starts_with("<?xml"),
            "{target} is not SVG: {}",
            &head[..head.len().min(80)]
        );
        assert!(
            text.trim_end().ends_with("</svg>"),
            "{target} is not closed"
        );
        assert!(text.len() > 1000, "{target} is nearly empty");
        figs.push(target.to_string());
    }
    figs
}

/// `v` with 4 significant digits, as the report's tables print it.
fn sig4(v: f64) -> String {
    let mag = v.abs().log10().floor() as i32;
    let dec = (3 - mag).max(0) as usize;
    format!("{v:.dec$}")
}

/// The cells of the metrics-table row that starts with `name`.
fn table_row(md: &str, name: &str) -> Vec<String> {
    let line = md
        .lines()
        .find(|l| l.starts_with(&format!("| {name} |")))
        .unwrap_or_else(|| panic!("no row {name} in the report:\n{md}"));
    line.trim_matches('|')
        .split(" | ")
        .map(|c| c.trim().to_string())
        .collect()
}

/// `bench report LOG --partial` (a truncated log's report is of its readable prefix; without
/// --partial it exits 1, which tests/it/fault.rs checks).
fn report(log: &Path, out: &Path) -> (Output, String) {
    let o = bench(&[
        "report",
        log.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--partial",
    ]);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap_or_default();
    (o, md)
}

#[test]
fn report_of_a_multiprocess_log_shows_the_latency_the_timing_and_the_passive_twin() {
    let dir = tmpdir("report-mp");
    let d = dir.to_str().unwrap();
    let o = bench_isolated(&["run", SCENARIO, "--set", "duration=1", "--out", d]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = dir.join("run.mcap");

    let out = dir.join("r");
    let (o, md) = report(&log, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        !err.contains("warning"),
        "a complete log gives no warning: {err}"
    );
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("report.md"),
        "prints the report's path"
    );
    // The title names the log, the scenario, the seed and the mode.
    let title = md.lines().next().unwrap();
    assert!(
        title.starts_with("# ")
            && title.contains("run.mcap")
            && title.contains("osmc_road_b")
            && title.contains("seed 1")
            && title.contains("multi-process"),
        "{title}"
    );
    assert!(md.contains("passive twin"), "{md}");
    assert!(md.contains("## Loop latency"), "{md}");
    assert!(
        md.contains("## Timing") && md.contains("hop plant → sensor"),
        "{md}"
    );
    assert!(!md.contains("No timing"), "{md}");
    let figs = report_figures(&out, &md);
    for f in ["timeseries.svg", "psd.svg", "ds0.svg", "latency.svg"] {
        assert!(figs.iter().any(|x| x == f), "report lacks {f}: {figs:?}");
    }
    // The latency histogram has its axis labels and the percentiles marked.
    let lat = std::fs::read_to_string(out.join("latency.svg")).unwrap();
    for s in [
        "loop latency (µs)",
        "ticks per bin",
        "p50 = ",
        "p99 = ",
        "p99.9 = ",
    ] {
        assert!(lat.contains(s), "latency.svg lacks {s:?}");
    }
    // The metrics table: the passive twin first, then the logged run, whose values are the ones
    // `bench score` recomputes from the log.
    let header = md
        .lines()
        .find(|l| l.starts_with("| metric | unit |"))
        .unwrap();
    assert!(
        header.contains("| passive | osmc | osmc / passive |"),
        "{header}"
    );
    let scored = json(&bench(&["score", log.to_str().unwrap(), "--json"]));
    for (row, key) in [
        ("a_w, Wk-weighted RMS (PSD)", "accel_iso_rms_psd"),
        ("a_w, Wk-weighted RMS (time filter)", "accel_iso_rms_time"),
    ] {
        let cells = table_row(&md, row);
        let want = sig4(scored[key].as_f64().unwrap());
        assert_eq!(
            cells[3], want,
            "{row}: report {cells:?}, bench score {want}"
        );
        assert_ne!(cells[2], cells[3], "passive and osmc have the same {row}");
    }

    // The default folder is beside the log.
    let o = bench(&["report", log.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.join("report").join("report.md").is_file());
    assert!(dir.join("report").join("latency.svg").is_file());

    // Cut in the middle: the readable prefix, with the warning, and still a report.
    let bytes = std::fs::read(&log).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = dir.join("r-cut");
    let (o, md) = report(&cut, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning") && err.contains("truncated"),
        "{err}"
    );
    assert!(md.contains("truncated"), "{md}");
    report_figures(&out, &md);
    let _ = std::fs::remove_dir_all(&dir);
    // The run's iceoryx2 base (empty: the bench removes its files).
    let _ = std::fs::remove_dir(crate::common::shared_iox_base("qcbr"));
}

#[test]
fn report_of_an_in_process_log_has_no_latency_section_and_says_why() {
    let dir = tmpdir("report-ip");
    let (_, log) = run_logged(&dir, &[]);
    let out = dir.join("r");
    let (o, md) = report(&log, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(md.lines().next().unwrap().contains("in-process"), "{md}");
    assert!(md.contains("passive twin"), "{md}");
    assert!(
        !md.contains("## Loop latency") && !md.contains("latency.svg"),
        "{md}"
    );
    assert!(
        md.contains("No timing") && md.contains("no /timing channel"),
        "{md}"
    );
    assert!(!out.join("latency.svg").exists());
    let figs = report_figures(&out, &md);
    assert!(figs.len() >= 3, "{figs:?}");
    let scored = json(&bench(&["score", log.to_str().unwrap(), "--json"]));
    let cells = table_row(&md, "a_w, Wk-weighted RMS (PSD)");
    assert_eq!(
        cells[3],
        sig4(scored["accel_iso_rms_psd"].as_f64().unwrap())
    );

    // Truncated in the middle: a report of the readable prefix, with the warning.
    let bytes = std::fs::read(&log).unwrap();
    let cut = dir.join("half.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let (o, md) = report(&cut, &dir.join("r-cut"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning") && err.contains("truncated"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(md.contains("## Metrics"), "{md}");
    // The twin is cut to the logged prefix: both runs cover the same ticks.
    let ticks = table_row(&md, "active ticks");
    let n: u64 = ticks[3].parse().unwrap();
    assert!(n > 0 && n < 2000, "{ticks:?}");
    assert_eq!(ticks[2], ticks[3], "{ticks:?}");
    assert!(md.contains("cut to the same"), "{md}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn report_of_a_bad_log_is_a_clear_error() {
    let dir = tmpdir("report-bad");
    let garbage = dir.join("garbage.mcap");
    std::fs::write(
        &garbage,
        b"\x89MCAP0\r\n but then garbage, garbage, garbage\n",
    )
    .unwrap();
    let out = dir.join("r");
    for path in [garbage.clone(), dir.join("missing.mcap")] {
        let (o, _) = report(&path, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
        assert!(
            err.contains(path.file_name().unwrap().to_str().unwrap()),
            "names the file: {err}"
        );
        assert!(!out.join("report.md").exists());
    }
    // A log is reported as recorded: --set is refused.
    let o = bench(&["report", garbage.to_str().unwrap(), "--set", "road.class=C"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--set"));
    let _ = std::fs::remove_dir_all(&dir);
}
