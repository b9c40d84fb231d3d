//! `bench regress --junit FILE`, read by an independent consumer (PyPI `junitparser`, through
//! tests/read_junit.py): every check of the run's regress.json is one testcase, in a suite named
//! by its scenario file, a band that does not hold a failure with the value, the band and the
//! note, a check without a finite value an error, the rest passed, with timings; and with
//! GITHUB_STEP_SUMMARY set, the Markdown report is appended there.

use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// A scenario folder of the smoke sweep's files and one whose bands fail: a passive car has no
/// force (a band that asks for some fails) and no metric `no_such_metric` (no value: an error).
fn scenario_folder(dir: &Path) {
    for f in std::fs::read_dir("deploy/slurm/smoke").unwrap() {
        let f = f.unwrap().path();
        std::fs::copy(&f, dir.join(f.file_name().unwrap())).unwrap();
    }
    std::fs::write(
        dir.join("bad_bands.toml"),
        r#"name = "bad_bands"
description = "a passive car against bands it cannot meet"
seed = 1
duration = 1.0

[road]
class = "B"

[controller]
kind = "passive"

[[bands]]
metric = "force_rms_n"
min = 1.0
note = "asks a passive car for a force"

[[bands]]
metric = "no_such_metric"
max = 1.0
note = "a metric the bench does not compute"
"#,
    )
    .unwrap();
}

/// What junitparser read from a JUnit file.
fn read_junit(path: &Path) -> Value {
    let o = Command::new("python3")
        .arg("tests/read_junit.py")
        .arg(path)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "junitparser could not read {} (python3 -m pip install -r tests/requirements.txt): {}",
        path.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn every_check_is_a_testcase_that_junitparser_reads_and_the_step_summary_gets_the_table() {
    let tmp = tempfile::tempdir().unwrap();
    let scenarios = tmp.path().join("sweep");
    std::fs::create_dir_all(&scenarios).unwrap();
    scenario_folder(&scenarios);
    let reports = tmp.path().join("reports");
    let junit = reports.join("ci").join("regress.junit.xml");
    let summary = tmp.path().join("step-summary.md");
    std::fs::write(&summary, "an earlier step's summary\n").unwrap();
    let o = crate::common::bench()
        .arg("regress")
        .arg(&scenarios)
        .args(["--seeds", "2", "--reports"])
        .arg(&reports)
        .arg("--baseline")
        .arg(tmp.path().join("no-baseline.json"))
        .arg("--junit")
        .arg(&junit)
        .env("GITHUB_STEP_SUMMARY", &summary)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(1),
        "the bad bands fail the run: {text}"
    );

    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(reports.join("regress.json")).unwrap())
            .unwrap();
    let rows = json["rows"].as_array().unwrap();
    let doc = read_junit(&junit);
    let suites = doc["suites"].as_array().unwrap();

    // One suite per scenario file, named by its path, in the run's order.
    let mut files: Vec<String> = Vec::new();
    for c in json["cases"].as_array().unwrap() {
        let f = c["file"].as_str().unwrap().to_string();
        if !files.contains(&f) {
            files.push(f);
        }
    }
    let names: Vec<&str> = suites.iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert_eq!(names, files, "a suite per scenario file");
    assert_eq!(files.len(), 4);

    // Every row of regress.json is one testcase of its file's suite, and nothing else is.
    let file_of = |case: &str| -> String {
        json["cases"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["case"] == case)
            .map(|c| c["file"].as_str().unwrap().to_string())
            .unwrap_or_else(|| panic!("no case {case}"))
    };
    let all_cases: Vec<(&str, &Value)> = suites
        .iter()
        .flat_map(|s| {
            let n = s["name"].as_str().unwrap();
            s["cases"].as_array().unwrap().iter().map(move |c| (n, c))
        })
        .collect();
    assert_eq!(all_cases.len(), rows.len(), "one testcase per check");
    assert_eq!(doc["tests"].as_u64(), Some(rows.len() as u64));
    let (mut failures, mut errors) = (0, 0);
    for (row, (suite, case)) in rows.iter().zip(&all_cases) {
        let scenario = row["scenario"].as_str().unwrap();
        let metric = row["metric"].as_str().unwrap();
        assert_eq!(*suite, file_of(scenario), "{scenario}: {metric}");
        assert_eq!(
            case["name"].as_str(),
            Some(format!("{scenario}: {metric}").as_str())
        );
        let classname = case["classname"].as_str().unwrap();
        assert!(
            classname.ends_with(Path::new(suite).file_stem().unwrap().to_str().unwrap())
                && classname.contains(".sweep."),
            "{classname} names the folder and the file"
        );
        let t = case["time"].as_f64().unwrap();
        assert!(t.is_finite() && t >= 0.0);
        let results = case["results"].as_array().unwrap();
        let verdict = row["verdict"].as_str().unwrap();
        let band = row["band"].as_str().unwrap();
        let no_value = row["value"].is_null() && row.get("observed").is_none();
        match verdict {
            "ok" | "new" => assert!(results.is_empty(), "{scenario}: {metric}: {results:?}"),
            _ if no_value => {
                errors += 1;
                assert_eq!(results.len(), 1);
                assert_eq!(results[0]["tag"], "error", "{scenario}: {metric}");
                let note = row["note"].as_str().unwrap();
                assert!(results[0]["message"].as_str().unwrap().contains(note));
            }
            _ => {
                failures += 1;
                assert_eq!(results.len(), 1);
                let r = &results[0];
                assert_eq!(r["tag"], "failure", "{scenario}: {metric}");
                assert_eq!(r["type"].as_str(), Some(verdict));
                let msg = r["message"].as_str().unwrap();
                let body = r["text"].as_str().unwrap();
                assert!(msg.contains(band), "{msg}");
                assert!(body.contains(&format!("band: {band}")), "{body}");
                assert!(
                    body.contains(&format!("note: {}", row["note"].as_str().unwrap())),
                    "{body}"
                );
                let value = row["value"].as_f64().unwrap();
                assert!(body.contains("value: ") && value.is_finite(), "{body}");
            }
        }
    }
    // The bad bands: one failure per seed pair (the mean) and one error; the rest passes.
    assert_eq!((failures, errors), (1, 1), "{doc}");
    assert_eq!(doc["failures"].as_u64(), Some(1));
    assert_eq!(doc["errors"].as_u64(), Some(1));
    let bad = suites
        .iter()
        .find(|s| s["name"].as_str().unwrap().ends_with("bad_bands.toml"))
        .unwrap();
    assert_eq!(
        (bad["failures"].as_u64(), bad["errors"].as_u64()),
        (Some(1), Some(1))
    );
    // The fault case passed, and the runs took time.
    assert!(rows
        .iter()
        .any(|r| r["metric"].as_str().unwrap().starts_with("fault (seed") && r["verdict"] == "ok"));
    assert!(doc["time"].as_f64().unwrap() > 0.0);

    // The step summary: what was there, then the Markdown report.
    let md = std::fs::read_to_string(reports.join("regress.md")).unwrap();
    assert_eq!(
        std::fs::read_to_string(&summary).unwrap(),
        format!("an earlier step's summary\n{md}")
    );
}

#[test]
fn junit_cannot_be_asked_of_a_part() {
    let tmp = tempfile::tempdir().unwrap();
    let o = crate::common::bench()
        .args([
            "regress",
            "deploy/slurm/smoke",
            "--partition",
            "1/2",
            "--junit",
        ])
        .arg(tmp.path().join("x.xml"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--junit"));
}
