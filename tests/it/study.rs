//! `bench study`: on a small seed count it writes the report with every claim row, every
//! figure and the command that made it, and the same command gives the same bytes; a folder
//! without the study's scenarios is a clear error.

use std::path::Path;

use crate::common::tmpdir;

fn study(dir: &Path, out: &Path, seeds: u64) -> std::process::Output {
    crate::common::bench()
        .args(["study"])
        .arg(dir)
        .args(["--seeds", &seeds.to_string(), "--out"])
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn study_writes_every_claim_and_figure_reproducibly() {
    let out = tmpdir("a");
    let o = study(Path::new("scenarios/thesis"), &out, 3);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(md.contains("--seeds 3"), "the report names its command");
    assert!(md.contains("seeds 1..=3, 3 seeds"));
    for needle in [
        "## Table 7.1",
        "## Table 7.2",
        "## Table 7.3",
        "## Table 7.4",
        "## Tables 7.5-7.7",
        "## The combined run",
        "## The verdict rule",
        "7.1 B: change, linear spring",
        "7.1 E: change, linear spring",
        "7.1: change grows with roughness",
        "7.2 full: time to the stop",
        "7.2 half: rejected",
        "verdict, tau2",
        "verdict, tau",
        "The verdicts that change from `tau2` to `tau`",
        "## The absolute level",
        "√2 Wk RMS",
        "Across windows (confounded)",
        "OSMC improves ride comfort by 20.38 %",
        "the maximum suspension deflection of OSMC is lower than IOSMC's",
        "7.4 real full, assumed unloaded",
        "increases 2.67 times",
        "7.5/7.6 δ2 / 2, d̂s0 = -0.2001",
        "7.7 real full, design unloaded",
        "combined (reset): OSMC/passive",
        "combined / true d_s0",
        "Φ/ISO",
        "OSMC (true states) / OSMC (EKF)",
        "Which stop rule would reproduce",
        "| tolerance |",
        "Every estimator against the information bound",
        "ML fit, Euler model",
        "The `tau` error is a bias",
        "The exact filter with its stop rule",
        "7.2 bound, full: < 0.7 % at the stop",
        "What this measures: the cost of the 4-state EKF's estimates",
    ] {
        assert!(md.contains(needle), "missing `{needle}`");
    }
    // Every claim row has a verdict.
    let rows = md
        .lines()
        .filter(|l| l.starts_with("| 7.") || l.starts_with("| combined"))
        .count();
    let verdicts = md
        .lines()
        .filter(|l| l.starts_with("| 7.") || l.starts_with("| combined"))
        .filter(|l| {
            l.contains("**holds**")
                || l.contains("**holds in direction, not in size**")
                || l.contains("**does not hold**")
        })
        .count();
    // The report's other tables (the readings of the absolute level, the diagnostics) have rows
    // that start alike but carry no verdict: the claim rows are those with one.
    assert!(rows >= verdicts, "{rows} rows, {verdicts} verdicts");
    assert!(verdicts > 60, "{verdicts} claim rows with a verdict");
    for f in [
        "psd.svg",
        "ds0.svg",
        "load_grid.svg",
        "table_7_3_ratios.svg",
    ] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{f}"
        );
        assert!(md.contains(&format!("]({f})")), "{f} is not linked");
    }
    // Bit for bit: the same command again gives the same bytes.
    let again = tmpdir("b");
    let o = study(Path::new("scenarios/thesis"), &again, 3);
    assert!(o.status.success());
    for f in [
        "README.md",
        "psd.svg",
        "ds0.svg",
        "load_grid.svg",
        "table_7_3_ratios.svg",
    ] {
        // The report names its command, and so its --out folder: that alone may differ.
        let a = std::fs::read_to_string(out.join(f))
            .unwrap()
            .replace(&out.display().to_string(), "OUT");
        let b = std::fs::read_to_string(again.join(f))
            .unwrap()
            .replace(&again.display().to_string(), "OUT");
        assert!(a == b, "{f} differs between two runs");
    }
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&again);
}

#[test]
fn a_folder_without_the_study_is_a_clear_error() {
    let out = tmpdir("bad");
    let o = study(Path::new("scenarios"), &out, 2);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("thesis_7_1_spring"), "{err}");
    let o = study(&out.join("nothing"), &out, 2);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a folder"));
    let _ = std::fs::remove_dir_all(&out);
}

/// The README quotes the committed study (its counts and summary table, the block that
/// `bench study --readme README.md` writes): a study regenerated without its README fails here.
#[test]
fn readme_quotes_the_committed_study() {
    let readme = std::fs::read_to_string("README.md").unwrap();
    let report = std::fs::read_to_string("reports/thesis/README.md").unwrap();
    let block = {
        let b = readme
            .find("<!-- study:begin -->")
            .expect("README: no study block");
        let e = readme
            .find("<!-- study:end -->")
            .expect("README: no study block end");
        &readme[b..e]
    };
    let counts = report
        .lines()
        .find(|l| l.starts_with("Of ") && l.contains(" claims"))
        .expect("report: no counts line");
    assert!(
        block.contains(counts),
        "README's study block does not say `{counts}`: run `bench study --readme README.md`"
    );
    let flips = report
        .lines()
        .find(|l| l.contains("from `tau2` to `tau`"))
        .expect("report: no line of the verdicts that flip");
    assert!(
        block.contains(flips),
        "README's study block does not say which verdicts flip: run `bench study --readme README.md`"
    );
    let summary = {
        let s = report.find("## Summary\n\n").expect("report: no summary") + 12;
        let e = report[s..].find("\n\n").map(|e| s + e).unwrap();
        &report[s..e]
    };
    assert!(
        block.contains(summary),
        "README's study block is not the report's summary table: run `bench study --readme README.md`"
    );
}

/// The study's JUnit file, read by junitparser (tests/read_junit.py): one testcase per claim row
/// of the report, a suite per section, a claim that holds passed and any other a failure of its
/// verdict.
fn every_claim_is_a_testcase(readme: &Path, junit: &Path) {
    let md = std::fs::read_to_string(readme).unwrap();
    let o = std::process::Command::new("python3")
        .arg("tests/read_junit.py")
        .arg(junit)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "junitparser (python3 -m pip install -r tests/requirements.txt): {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let suites = doc["suites"].as_array().unwrap();
    let titles: Vec<&str> = suites.iter().map(|s| s["name"].as_str().unwrap()).collect();
    for t in &titles {
        assert!(md.contains(&format!("## {t}")), "suite `{t}` is no section");
    }
    // The sections' claim rows (after the summary, which repeats the headline claims).
    let sections = &md[md.find("## The verdict rule").unwrap()..];
    let rows: Vec<&str> = sections
        .lines()
        .filter(|l| l.starts_with("| 7.") || l.starts_with("| combined"))
        .filter(|l| l.contains("**holds") || l.contains("**does not hold**"))
        .collect();
    let cases: Vec<&serde_json::Value> = suites
        .iter()
        .flat_map(|s| s["cases"].as_array().unwrap())
        .collect();
    assert_eq!(cases.len(), rows.len(), "one testcase per claim row");
    for (c, row) in cases.iter().zip(&rows) {
        let name = c["name"].as_str().unwrap();
        // The Markdown cell escapes a `|` of the claim's name.
        let unescaped = row.replace("\\|", "|");
        assert!(
            unescaped.starts_with(&format!("| {name} |")),
            "{name} / {row}"
        );
        let results = c["results"].as_array().unwrap();
        // The first verdict of the row (the tau2 reading where a claim has two) is the case's.
        let first = row.split("**").nth(1).unwrap_or("");
        if first == "holds" {
            assert!(results.is_empty(), "{name}: {results:?}");
        } else {
            assert_eq!(results.len(), 1, "{name}");
            let kind = results[0]["type"].as_str().unwrap();
            assert_eq!(kind, first, "{name}: {kind} / {row}");
        }
    }
    assert!(doc["time"].as_f64().unwrap() > 0.0);
}

/// `bench study --partition K/2` in two processes, merged by `--merge`: the report and its
/// figures are the bytes of the unpartitioned study (which names the unpartitioned command).
#[test]
fn a_partitioned_study_merges_to_the_same_report() {
    let whole = tmpdir("study-whole");
    let junit = whole.join("ci").join("study.junit.xml");
    let o = crate::common::bench()
        .args(["study", "scenarios/thesis", "--seeds", "2", "--out"])
        .arg(&whole)
        .arg("--junit")
        .arg(&junit)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    every_claim_is_a_testcase(&whole.join("README.md"), &junit);
    let parts = tmpdir("study-parts");
    for k in 1..=2 {
        let o = crate::common::bench()
            .args(["study", "scenarios/thesis", "--seeds", "2", "--out"])
            .arg(&parts)
            .args(["--partition", &format!("{k}/2")])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    assert!(!parts.join("README.md").exists(), "a part writes no report");
    let o = crate::common::bench()
        .args(["study", "scenarios/thesis", "--seeds", "2", "--out"])
        .arg(whole.join("merged"))
        .arg("--merge")
        .arg(parts.join("study.part-2-of-2.json"))
        .arg(parts.join("study.part-1-of-2.json"))
        .arg("--junit")
        .arg(whole.join("merged.junit.xml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let merged = whole.join("merged");
    // The merge's JUnit file is the whole study's but for the time the runs took.
    let strip = |p: &Path| {
        let x = std::fs::read_to_string(p).unwrap();
        let i = x.find(" time=\"").expect("the document's time");
        let j = i + 7 + x[i + 7..].find('"').unwrap() + 1;
        format!("{}{}", &x[..i], &x[j..])
    };
    assert!(
        strip(&junit) == strip(&whole.join("merged.junit.xml")),
        "the merged study's JUnit file differs"
    );
    for f in [
        "README.md",
        "psd.svg",
        "ds0.svg",
        "load_grid.svg",
        "table_7_3_ratios.svg",
    ] {
        let a = std::fs::read_to_string(whole.join(f))
            .unwrap()
            .replace(&whole.display().to_string(), "OUT");
        let b = std::fs::read_to_string(merged.join(f))
            .unwrap()
            .replace(&merged.display().to_string(), "OUT");
        assert!(a == b, "{f}: the merged study differs from the whole one");
    }
    // Parts of a study on other seeds do not merge into this one.
    let o = crate::common::bench()
        .args(["study", "scenarios/thesis", "--seeds", "3", "--out"])
        .arg(&merged)
        .arg("--merge")
        .arg(parts.join("study.part-1-of-2.json"))
        .arg(parts.join("study.part-2-of-2.json"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("a part of another run"));
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&parts);
}

/// A thesis value outside the bench's 95 % interval never holds: in the committed report, every
/// row whose tolerance asks for the thesis's value in the interval and says **holds** has it
/// there (in every reading), and every claim row prints its tolerance. (Table 7.2 full under
/// `tau` once held, -0.05 % against [0.49, 1.27], by a 1-point tolerance the report did not
/// print.)
#[test]
fn no_committed_verdict_holds_outside_its_interval() {
    let report = std::fs::read_to_string("reports/thesis/README.md").unwrap();
    let interval = |cell: &str| -> Option<(f64, f64)> {
        let (_, rest) = cell.rsplit_once('[')?;
        let (lo, hi) = rest.split_once(']')?.0.split_once(", ")?;
        Some((lo.trim().parse().ok()?, hi.trim().parse().ok()?))
    };
    let (mut checked, mut rows) = (0, 0);
    for line in report.lines() {
        let cells: Vec<&str> = line.trim_matches('|').split(" | ").map(str::trim).collect();
        let is_claim = (line.starts_with("| 7.") || line.starts_with("| combined"))
            && cells
                .iter()
                .any(|c| c.starts_with("**") && c.contains("hold"));
        if !is_claim {
            continue;
        }
        rows += 1;
        let tolerance = cells[3];
        assert!(
            ["CI", "within ±"].iter().any(|w| tolerance.contains(w)),
            "a claim row without its tolerance: {line}"
        );
        // "a - (b) = c pp" states its value last.
        let Some(thesis) = cells[2]
            .rsplit("= ")
            .next()
            .and_then(|t| t.split_whitespace().next())
            .and_then(|t| t.parse::<f64>().ok())
        else {
            continue;
        };
        if !tolerance.starts_with("thesis in the 95 % CI") {
            continue;
        }
        // A share of seeds prints the thesis's "100 %" / "0 %" against the bench's fraction.
        let share = cells[1].contains("every time")
            || cells[0].ends_with("within 1 %")
            || cells[0].ends_with("rejected");
        let thesis = if share { thesis / 100.0 } else { thesis };
        for w in cells.windows(2) {
            if let (Some((lo, hi)), "**holds**") = (interval(w[0]), w[1]) {
                assert!(
                    lo <= thesis && thesis <= hi,
                    "holds with the thesis's {thesis} outside [{lo}, {hi}]: {line}"
                );
                checked += 1;
            }
        }
    }
    assert!(rows > 60, "{rows} claim rows");
    assert!(checked > 10, "{checked} held verdicts checked");
}
