//! `bench regress`: the committed scenario library passes against the committed baseline, every
//! scenario file loads and runs, and a broken band or a drifted baseline fails the run.

use std::path::{Path, PathBuf};
use std::process::Command;

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qcbench-regress-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn regress(paths: &[&Path], reports: &Path, baseline: &Path) -> (i32, String, serde_json::Value) {
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .arg("regress")
        .args(paths)
        .arg("--in-process")
        .arg("--reports")
        .arg(reports)
        .arg("--baseline")
        .arg(baseline)
        .output()
        .unwrap();
    let json = std::fs::read_to_string(reports.join("regress.json"))
        .map(|t| serde_json::from_str(&t).unwrap())
        .unwrap_or_default();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
        json,
    )
}

/// Walks scenarios/: every file loads and runs, every band holds, and the results equal the
/// committed baseline (reports/baseline.json).
#[test]
fn the_scenario_library_passes_its_bands_and_the_baseline() {
    let reports = tmpdir("lib");
    let (code, out, json) = regress(
        &[Path::new("scenarios")],
        &reports,
        Path::new("reports/baseline.json"),
    );
    assert_eq!(code, 0, "{out}");
    assert_eq!(json["passed"], true);
    let files: Vec<_> = std::fs::read_dir("scenarios")
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "toml"))
        .collect();
    let cases = json["cases"].as_array().unwrap();
    for f in files {
        let text = std::fs::read_to_string(f.path()).unwrap();
        let name = text
            .lines()
            .find_map(|l| l.strip_prefix("name = "))
            .map(|n| n.trim_matches('"').to_string())
            .unwrap();
        assert!(
            cases
                .iter()
                .any(|c| c["case"].as_str().unwrap().starts_with(&name) && c["errors"] == 0),
            "{name} did not run"
        );
    }
    // No baseline entry is missing: every case was compared.
    let rows = json["rows"].as_array().unwrap();
    assert!(
        !rows.iter().any(|r| r["verdict"] == "new"),
        "cases without a baseline: run bench regress --update-baseline"
    );
    assert!(reports.join("regress.md").exists());
}

#[test]
fn an_impossible_band_fails_the_run() {
    let dir = tmpdir("band");
    let f = dir.join("impossible.toml");
    std::fs::write(&f, "name = \"impossible\"\nduration = 1.0\n[controller]\nkind = \"passive\"\n[[bands]]\nmetric = \"accel_iso_rms_psd\"\nmax = 1e-9\n").unwrap();
    let (code, out, json) = regress(&[&f], &dir, &dir.join("no-baseline.json"));
    assert_eq!(code, 1, "{out}");
    assert_eq!(json["passed"], false);
    assert!(out.contains("FAIL"), "{out}");
}

#[test]
fn a_drifted_baseline_fails_the_run() {
    let dir = tmpdir("drift");
    let f = dir.join("drift.toml");
    std::fs::write(
        &f,
        "name = \"drift\"\nduration = 1.0\n[controller]\nkind = \"passive\"\n",
    )
    .unwrap();
    let base = dir.join("baseline.json");
    // Write a baseline on purpose, then check against it: passes.
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(["regress", "--in-process", "--update-baseline", "--reports"])
        .arg(&dir)
        .arg("--baseline")
        .arg(&base)
        .arg(&f)
        .output()
        .unwrap();
    assert!(out.status.success());
    let (code, out, _) = regress(&[&f], &dir, &base);
    assert_eq!(code, 0, "{out}");
    // Nudge one metric of the baseline by 1e-4 relative: the run must fail with DRIFT.
    let mut b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&base).unwrap()).unwrap();
    let v = b["cases"]["drift"]["metrics"]["accel_iso_rms_psd"]
        .as_f64()
        .unwrap();
    b["cases"]["drift"]["metrics"]["accel_iso_rms_psd"] = serde_json::json!(v * (1.0 + 1e-4));
    std::fs::write(&base, b.to_string()).unwrap();
    let (code, out, _) = regress(&[&f], &dir, &base);
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("DRIFT"), "{out}");
}

/// The README's results table is what `bench report` makes of the default scenario now
/// (regenerate with `bench report scenarios/osmc_road_b.toml --readme README.md`).
#[test]
fn the_readme_results_table_is_current() {
    let dir = tmpdir("readme");
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(["report", "scenarios/osmc_road_b.toml", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let readme = std::fs::read_to_string("README.md").unwrap();
    let block = &readme[readme.find("<!-- results:begin -->").unwrap()
        ..readme.find("<!-- results:end -->").unwrap()];
    let table = |t: &str| {
        t.lines()
            .filter(|l| l.starts_with('|'))
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    let generated = table(&report);
    assert!(generated.len() > 5);
    // The report's first table is the metrics table.
    let first: Vec<String> = generated
        .iter()
        .take_while(|l| !l.is_empty())
        .take(table(block).len())
        .cloned()
        .collect();
    assert_eq!(
        table(block),
        first,
        "README results are stale: run bench report scenarios/osmc_road_b.toml --readme README.md"
    );
    assert!(std::path::Path::new("reports/osmc_road_b/timeseries.svg").exists());
}
