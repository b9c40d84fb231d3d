//! `bench regress --junit FILE`: the verdict table as JUnit XML. One `<testsuite>` per scenario
//! file (named by its path, in the run's order), one `<testcase>` per row of the table (a case
//! x a metric band, a fault expectation, the baseline), its class name the file's path dotted
//! (`scenarios.osmc_road_b`), its name `case id: metric`. A band that does not hold and a
//! baseline drift are `<failure>`s with the value, the band and the note; a run that failed, a
//! fault case that could not be started and a check whose value is not a finite number are
//! `<error>`s. Timings: a case's, the wall time of the runs it reads; a suite's, its file's
//! runs; the whole document's, every run's.

use super::*;
use qc_analysis::junit::{self, Suite, TestCase};

/// What a row is for JUnit.
fn outcome_of(r: &Row) -> junit::Outcome {
    let value = r.observed.clone().unwrap_or_else(|| fmt_value(r.value));
    let text = format!(
        "value: {value}\nband: {}\nverdict: {}\nnote: {}",
        r.band, r.verdict, r.note
    );
    let is_fault = r.observed.is_some();
    if r.verdict == "ERROR" {
        return junit::Outcome::Error {
            kind: "run failed".into(),
            message: r.note.clone(),
            text,
        };
    }
    if !r.failed() {
        return junit::Outcome::Passed;
    }
    if is_fault && value.starts_with("could not run") {
        return junit::Outcome::Error {
            kind: "could not run".into(),
            message: value.clone(),
            text,
        };
    }
    if !is_fault && !r.value.is_finite() {
        return junit::Outcome::Error {
            kind: "no finite value".into(),
            message: format!("{}: {}", r.metric, r.note),
            text,
        };
    }
    let message = if is_fault {
        format!("observed: {value}; expected: {}", r.band)
    } else if r.verdict == "DRIFT" {
        format!("{value} drifted from the baseline ({})", r.band)
    } else {
        format!("{value} outside the band {}", r.band)
    };
    junit::Outcome::Failure {
        kind: r.verdict.clone(),
        message,
        text,
    }
}

/// The testcase of one row of a case from `file`.
fn testcase_of(r: &Row, file: &Path) -> TestCase {
    let value = r.observed.clone().unwrap_or_else(|| fmt_value(r.value));
    TestCase {
        classname: junit::classname_of_path(file),
        name: format!("{}: {}", r.scenario, r.metric),
        time: Some(r.seconds),
        outcome: outcome_of(r),
        system_out: format!(
            "value: {value}\nband: {}\nverdict: {}\nnote: {}",
            r.band, r.verdict, r.note
        ),
    }
}

/// The suites of a run's outcome: one per scenario file, in the order of the run.
pub fn suites(o: &Outcome) -> Vec<Suite> {
    let mut files: Vec<PathBuf> = Vec::new();
    let mut file_of: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut time_of: BTreeMap<PathBuf, f64> = BTreeMap::new();
    for r in &o.results {
        if !files.contains(&r.case.file) {
            files.push(r.case.file.clone());
        }
        file_of
            .entry(r.case.id())
            .or_insert_with(|| r.case.file.clone());
        *time_of.entry(r.case.file.clone()).or_default() += case_seconds(r);
    }
    let mut cases: BTreeMap<PathBuf, Vec<TestCase>> = BTreeMap::new();
    for row in &o.rows {
        let file = file_of
            .get(&row.scenario)
            .cloned()
            .unwrap_or_else(|| PathBuf::from(&row.scenario));
        if !files.contains(&file) {
            files.push(file.clone());
        }
        cases
            .entry(file.clone())
            .or_default()
            .push(testcase_of(row, &file));
    }
    files
        .into_iter()
        .map(|f| Suite {
            name: f.display().to_string(),
            time: time_of.get(&f).copied(),
            cases: cases.remove(&f).unwrap_or_default(),
        })
        .collect()
}

/// The JUnit XML of a run.
pub fn document(o: &Outcome) -> String {
    let total: f64 = o.results.iter().map(case_seconds).sum();
    junit::document("bench regress", Some(total), &suites(o))
}
