//! `bench regress`: the committed scenario library passes against the committed baseline, every
//! scenario file loads and runs, and a broken band or a drifted baseline fails the run.

use std::path::Path;

use crate::common::tmpdir;

fn regress(paths: &[&Path], reports: &Path, baseline: &Path) -> (i32, String, serde_json::Value) {
    let out = crate::common::bench()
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
    let out = crate::common::bench()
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

/// The rows of a regress JSON summary for a scenario.
fn rows_of<'a>(json: &'a serde_json::Value, scenario: &str) -> Vec<&'a serde_json::Value> {
    json["rows"]
        .as_array()
        .map(|r| r.iter().filter(|x| x["scenario"] == scenario).collect())
        .unwrap_or_default()
}

/// A fault case whose run fails otherwise than its `[fault]` says FAILS: the scenario expects
/// the plant to exit at tick 500, but its estimator (replaced by /bin/false) dies at start-up.
#[test]
fn a_fault_case_with_the_wrong_expectation_fails() {
    let dir = tmpdir("faultwrong");
    let base = crate::common::iox_base("faultwrong");
    let f = dir.join("fault_wrong.toml");
    std::fs::write(
        &f,
        "name = \"fault_wrong\"\nduration = 1.0\n[controller]\nkind = \"passive\"\n[stages]\nestimator = \"/bin/false\"\n[fault]\nstage = \"plant\"\ntick = 500\nkind = \"exit\"\n",
    )
    .unwrap();
    let child = crate::common::bench()
        .arg("regress")
        .arg(&f)
        .arg("--in-process")
        .arg("--reports")
        .arg(&dir)
        .arg("--baseline")
        .arg(dir.join("no-baseline.json"))
        .env("QCB_IOX_BASE", &base)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let out = child.wait_with_output().unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{text}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("regress.json")).unwrap()).unwrap();
    assert_eq!(json["passed"], false, "{text}");
    let rows = rows_of(&json, "fault_wrong");
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(rows[0]["metric"], "fault");
    assert_eq!(rows[0]["verdict"], "FAIL", "{text}");
    let observed = rows[0]["observed"].as_str().unwrap();
    assert!(observed.contains("stage estimator"), "{observed}");
    assert!(
        rows[0]["band"].as_str().unwrap().contains("stage plant"),
        "{rows:?}"
    );
    assert!(text.contains("FAIL"), "{text}");
    crate::common::assert_no_shm_of(pid);
    let mut left = Vec::new();
    if let Ok(rd) = std::fs::read_dir(&base) {
        left.extend(rd.flatten().map(|e| e.path()));
    }
    let _ = std::fs::remove_dir_all(&base);
    assert!(
        left.is_empty(),
        "files left under {}: {left:?}",
        base.display()
    );
}

/// Fault cases have no metrics: `--update-baseline` writes no entry for them, and the check
/// against that baseline passes (no "new" row, no DRIFT) with the fault case's own row ok.
#[test]
fn fault_cases_have_no_baseline_entry_and_pass_the_baseline_check() {
    let dir = tmpdir("faultbase");
    let plain = dir.join("plain.toml");
    std::fs::write(
        &plain,
        "name = \"plain\"\nduration = 1.0\n[controller]\nkind = \"passive\"\n",
    )
    .unwrap();
    let fault = Path::new("scenarios/fault_estimator_exit.toml");
    let base = dir.join("baseline.json");
    let out = crate::common::bench()
        .args(["regress", "--in-process", "--update-baseline", "--reports"])
        .arg(&dir)
        .arg("--baseline")
        .arg(&base)
        .arg(&plain)
        .arg(fault)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&base).unwrap()).unwrap();
    let cases = b["cases"].as_object().unwrap();
    assert!(cases.contains_key("plain"), "{b}");
    assert!(!cases.contains_key("fault_estimator_exit"), "{b}");
    let (code, out, json) = regress(&[&plain, fault], &dir, &base);
    assert_eq!(code, 0, "{out}");
    assert_eq!(json["passed"], true);
    let rows = rows_of(&json, "fault_estimator_exit");
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(rows[0]["verdict"], "ok", "{rows:?}");
    assert!(
        !json["rows"]
            .as_array()
            .unwrap()
            .iter()
            .any(|r| r["verdict"] == "new"),
        "{out}"
    );
}

/// The README's results block is what `bench report --seeds 20` makes of the default scenario
/// now (regenerate with `bench report scenarios/osmc_road_b.toml --seeds 20 --readme README.md`):
/// the same text, line for line, but for the figures' folder.
#[test]
fn the_readme_results_block_is_current() {
    let dir = tmpdir("readme");
    let copy = dir.join("README.md");
    std::fs::copy("README.md", &copy).unwrap();
    let out = crate::common::bench()
        .args([
            "report",
            "scenarios/osmc_road_b.toml",
            "--seeds",
            "20",
            "--out",
        ])
        .arg(dir.join("report"))
        .arg("--readme")
        .arg(&copy)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let block = |path: &Path| {
        let text = std::fs::read_to_string(path).unwrap();
        let b = text.find("<!-- results:begin -->").unwrap();
        let e = text.find("<!-- results:end -->").unwrap();
        text[b..e]
            .lines()
            .filter(|l| !l.starts_with("!["))
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    let (committed, generated) = (block(Path::new("README.md")), block(&copy));
    assert!(generated.iter().filter(|l| l.starts_with('|')).count() > 20);
    assert!(generated.iter().any(|l| l.contains("over seeds 1..=20")));
    assert_eq!(
        committed, generated,
        "README results are stale: run bench report scenarios/osmc_road_b.toml --seeds 20 --readme README.md"
    );
    assert!(Path::new("reports/osmc_road_b/timeseries.svg").exists());
}

/// The estimator's kind: every file of scenarios/thesis/ names it (`"thesis"`, the thesis's
/// filters, so that the study's columns and their baselines keep their bits; the exact filter's
/// Table 7.2 case names `"exact"`), and no other file of the library does: the main job and the
/// other default scenarios run the default, which the main job's log names: `"exact"` with its
/// sd rule.
#[test]
fn the_thesis_files_name_their_estimator_and_the_rest_run_the_default_exact_one() {
    let kind_of = |p: &Path| -> Option<String> {
        let v: toml::Value = toml::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        v.get("estimator")?
            .get("kind")?
            .as_str()
            .map(str::to_string)
    };
    let tomls = |dir: &str| -> Vec<std::path::PathBuf> {
        let mut v: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        v.sort();
        v
    };
    let thesis = tomls("scenarios/thesis");
    assert!(thesis.len() >= 10, "{thesis:?}");
    for p in &thesis {
        let want = if p.ends_with("t7_2_exact.toml") {
            "exact"
        } else {
            "thesis"
        };
        assert_eq!(kind_of(p).as_deref(), Some(want), "{}", p.display());
    }
    let mut library = tomls("scenarios");
    library.extend(tomls("scenarios/faults"));
    for p in &library {
        assert_eq!(kind_of(p), None, "{} names a kind", p.display());
    }
    // The main job's log names the estimator that made it: the exact one, with its sd rule.
    let dir = tmpdir("kind");
    let o = crate::common::bench()
        .args(["run", "scenarios/osmc_road_b.toml", "--in-process", "--set"])
        .args(["duration=0.5", "--set", "estimator.max_time=0.3", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = crate::common::bench()
        .args(["bound", "--json"])
        .arg(dir.join("run.mcap"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("\"exact, sd rule\""), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
