//! `bench regress`: runs every scenario of the given folders (every case of its sweep, every
//! seed), checks the metric bands of each file and the committed baseline, prints one table,
//! writes `reports/regress.md` and `reports/regress.json`.
//!
//! A case whose scenario has `[fault]` is run across the four stage processes (whatever the
//! mode of the other cases: a fault is injected into a stage process), one at a time, with a
//! short watchdog. It passes when the run fails exactly as the fault says: the faulted stage
//! named by `MpError::StageDied` (exit status 3) for `exit`, by `MpError::Watchdog` for
//! `stall`, at the fault's tick. Fault cases have no metrics, so no bands and no baseline entry.

use qc_analysis::parallel::parallel_map;
use qc_analysis::scenario_file;
use qc_scenario::run_in_process;
use qc_scenario::{Band, BandStat, FaultCfg, FaultKind, Scenario, ScenarioError};
use qc_session::orchestrator::{run_multiprocess, MpError, MpOptions};
use qc_session::RunDirError;
use qc_stages::divergence::Divergence;
use qc_stages::score::{RunMetrics, ScoreError};
use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Metrics compared with the baseline (besides every metric that has a band).
pub const BASELINE_METRICS: [&str; 6] = [
    "accel_iso_rms_psd",
    "accel_iso_rms_time",
    "susp_defl_rms_mm",
    "tyre_defl_rms_mm",
    "force_rms_n",
    "saturation_fraction",
];

/// Relative tolerance of the baseline check. The physics is deterministic, so a change beyond
/// rounding differences of the platform's libm is a change of the model or the methods.
pub const BASELINE_RTOL: f64 = 1e-6;

/// One case of a scenario: the scenario with one combination of the swept values.
#[derive(Debug, Clone)]
pub struct Case {
    pub file: PathBuf,
    pub name: String,
    /// "" for a scenario without `vary`; else `key=value, key=value`.
    pub label: String,
    pub sets: Vec<String>,
    pub scenario: Scenario,
    pub seeds: Vec<u64>,
}

impl Case {
    pub fn id(&self) -> String {
        if self.label.is_empty() {
            self.name.clone()
        } else {
            format!("{} [{}]", self.name, self.label)
        }
    }
}

/// Why `bench regress` found no scenario files to run.
#[derive(Debug, thiserror::Error)]
pub enum DiscoverError {
    /// A folder given cannot be listed.
    #[error("{}: cannot read the folder: {source}", path.display())]
    Folder {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The folders and files given hold no `*.toml`.
    #[error("no scenario files (*.toml) in {}", paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
    NoScenarios { paths: Vec<PathBuf> },
}

/// Why one seed of a case gave no metrics (the text a report and a part file carry).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The run stopped at a value a stage rejected.
    #[error("{0}")]
    Diverged(#[from] Divergence),
    /// The run's records do not score.
    #[error("{0}")]
    Score(#[from] ScoreError),
    /// The metrics are not a JSON object.
    #[error("cannot encode metrics")]
    Encode,
    /// The paired run of a signal-fault case (its faults off) diverged.
    #[error("the paired run without faults: {0}")]
    PairedDiverged(Divergence),
    /// The paired run of a signal-fault case (its faults off) does not score.
    #[error("the paired run without faults: {0}")]
    PairedScore(ScoreError),
    /// The run stopped before the window its signal faults are measured in.
    #[error("the run ended before its faults' window")]
    BeforeFaultWindow,
    /// The robustness metrics are not a JSON object.
    #[error("cannot encode the robustness metrics")]
    EncodeRobustness,
}

/// Why a fault case's run could not be started.
#[derive(Debug, thiserror::Error)]
pub enum FaultStartError {
    /// The private folder for its resolved scenario cannot be made.
    #[error(transparent)]
    Folder(#[from] RunDirError),
    /// The resolved scenario cannot be written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Lists the `*.toml` files of the folders (or files) given, sorted, and those of their
/// subfolders (after the folder's own files; a subfolder without any is skipped).
pub fn discover(paths: &[PathBuf]) -> Result<Vec<PathBuf>, DiscoverError> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_file() {
            out.push(p.clone());
            continue;
        }
        let rd = std::fs::read_dir(p).map_err(|source| DiscoverError::Folder {
            path: p.clone(),
            source,
        })?;
        let entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
        let mut files: Vec<PathBuf> = entries
            .iter()
            .filter(|f| f.is_file() && f.extension().is_some_and(|x| x == "toml"))
            .cloned()
            .collect();
        files.sort();
        out.extend(files);
        // Subfolders too (e.g. scenarios/thesis/, the study's cases and their bands), after the
        // folder's own files.
        let mut dirs: Vec<PathBuf> = entries.into_iter().filter(|d| d.is_dir()).collect();
        dirs.sort();
        for d in dirs {
            if let Ok(sub) = discover(&[d]) {
                out.extend(sub);
            }
        }
    }
    if out.is_empty() {
        return Err(DiscoverError::NoScenarios {
            paths: paths.to_vec(),
        });
    }
    Ok(out)
}

/// Expands a scenario file into its cases (the cartesian product of its `vary` lists).
pub fn expand(file: &Path, extra_sets: &[String]) -> Result<Vec<Case>, ScenarioError> {
    let base = scenario_file::load(file, extra_sets)?;
    let seeds = base
        .scenario
        .sweep
        .seeds
        .as_ref()
        .map(|s| s.list())
        .unwrap_or_else(|| vec![base.scenario.seed]);
    let mut combos: Vec<Vec<String>> = vec![Vec::new()];
    for v in &base.scenario.sweep.vary {
        let mut next = Vec::new();
        for c in &combos {
            for val in &v.values {
                let mut c2 = c.clone();
                c2.push(format!("{}={}", v.key, val));
                next.push(c2);
            }
        }
        combos = next;
    }
    let mut cases = Vec::new();
    for combo in combos {
        let mut sets = extra_sets.to_vec();
        sets.extend(combo.iter().cloned());
        let loaded = scenario_file::load(file, &sets)?;
        cases.push(Case {
            file: file.to_path_buf(),
            name: base.scenario.name.clone(),
            label: combo.join(", "),
            sets,
            scenario: loaded.scenario,
            seeds: seeds.clone(),
        });
    }
    Ok(cases)
}

/// The watchdog of the multi-process runs of fault cases (a stall is caught quickly).
pub const FAULT_WATCHDOG: Duration = Duration::from_millis(200);

/// Exit status of a stage that exits by an injected fault (qc-runtime's).
pub const FAULT_EXIT_STATUS: i32 = qc_runtime::stage::INJECTED_EXIT_STATUS;

/// How a fault case's run ended: `Ok(None)` it completed, `Ok(Some(e))` it failed with `e`,
/// `Err` it could not be started.
pub type FaultOutcome = Result<Option<MpError>, FaultStartError>;

/// One seed of a fault case: what happened (one line) and whether it is what the fault expects
/// ([`fault_verdict`]).
#[derive(Debug, Clone)]
pub struct FaultRun {
    pub seed: u64,
    pub observed: String,
    pub passed: bool,
}

/// The outcome of one case: the metrics of each seed (or, for a fault case, how each seed's
/// run ended, in `faults`).
#[derive(Debug, Clone)]
pub struct CaseResult {
    pub case: Case,
    pub runs: Vec<Result<Map<String, Value>, String>>,
    pub faults: Vec<FaultRun>,
    /// The wall time of each seed's run, s, in seed order.
    pub seconds: Vec<f64>,
}

impl CaseResult {
    /// Values of a metric over the seeds that ran.
    pub fn values(&self, metric: &str) -> Vec<f64> {
        self.per_seed(metric).into_iter().flatten().collect()
    }

    /// The metric of each seed's run, in seed order (`case.seeds`): None where the run failed
    /// or gave no number. Pairs two cases of the same seeds by seed, whatever failed.
    pub fn per_seed(&self, metric: &str) -> Vec<Option<f64>> {
        self.runs
            .iter()
            .map(|r| r.as_ref().ok()?.get(metric)?.as_f64())
            .collect()
    }
    pub fn mean(&self, metric: &str) -> Option<f64> {
        let v = self.values(metric);
        if v.is_empty() {
            None
        } else {
            Some(v.iter().sum::<f64>() / v.len() as f64)
        }
    }
}

/// One row of the verdict table.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Row {
    pub scenario: String,
    pub metric: String,
    pub value: f64,
    /// What happened, for rows whose value is not a number (fault cases).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observed: Option<String>,
    pub band: String,
    pub verdict: String,
    pub note: String,
    /// The wall time of the runs this check reads, s (one seed's, or the case's every seed's):
    /// the JUnit results' timing. Not in the reports, which stay the same bytes.
    #[serde(skip)]
    pub seconds: f64,
}

impl Row {
    pub fn failed(&self) -> bool {
        self.verdict != "ok" && self.verdict != "new"
    }
}

/// The committed baseline: per case id, the seeds and the mean of each metric.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Baseline {
    pub cases: BTreeMap<String, BaselineCase>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BaselineCase {
    pub seeds: Vec<u64>,
    pub metrics: BTreeMap<String, f64>,
}

/// What a fault case expects, for the band column.
pub fn fault_expectation(f: &FaultCfg) -> String {
    match f.kind {
        FaultKind::Exit => format!(
            "stage {} dies (exit status {FAULT_EXIT_STATUS}) at tick {}",
            f.stage.name(),
            f.tick
        ),
        FaultKind::Stall => format!("watchdog names stage {} at tick {}", f.stage.name(), f.tick),
    }
}

/// The verdict of one fault run: what happened (one line) and whether it is what `f` expects.
pub fn fault_verdict(f: &FaultCfg, outcome: &FaultOutcome) -> (String, bool) {
    let e = match outcome {
        Err(s) => return (format!("could not run: {s}"), false),
        Ok(None) => return ("the run completed without error".into(), false),
        Ok(Some(e)) => e,
    };
    let pass = match (f.kind, e) {
        (
            FaultKind::Exit,
            MpError::StageDied {
                stage,
                status,
                tick,
            },
        ) => {
            *stage == f.stage
                && *tick == f.tick
                && *status == format!("exited with status {FAULT_EXIT_STATUS}")
        }
        (
            FaultKind::Stall,
            MpError::Watchdog {
                stage,
                tick,
                stopped,
                ..
            },
        ) => *stage == f.stage && *tick == f.tick && !*stopped,
        _ => false,
    };
    let observed = match e {
        // Without the time waited, which varies from run to run (the reports stay stable).
        MpError::Watchdog {
            stage,
            tick,
            stopped,
            ..
        } => format!(
            "watchdog: no command for tick {tick}; stage {stage} ({}) {}",
            stage.binary(),
            if *stopped {
                "is stopped"
            } else {
                "did not deliver"
            }
        ),
        e => e.to_string(),
    };
    (observed, pass)
}

/// Runs one seed of a fault case across the four stage processes (the resolved scenario in a
/// temporary file that the stages read), with the short [`FAULT_WATCHDOG`].
pub fn run_fault_case(scn: &Scenario, seed: u64) -> FaultOutcome {
    let scn = Scenario {
        seed,
        ..scn.clone()
    };
    // Private (0700, an unpredictable name), removed when it drops.
    let dir = qc_session::private_tmp::dir("qcbench-fault-")?;
    let path = dir.path().join("scenario.resolved.toml");
    std::fs::write(&path, scn.to_toml_string())
        .map_err(|source| FaultStartError::Write {
            path: path.clone(),
            source,
        })
        .map(|_| {
            let opts = MpOptions {
                watchdog: FAULT_WATCHDOG,
                ..MpOptions::default()
            };
            run_multiprocess(&scn, &path, &opts).err()
        })
}

/// Runs one seed of a case in process.
pub fn run_case_in_process(scn: &Scenario, seed: u64) -> Result<Map<String, Value>, RunError> {
    let scn = Scenario {
        seed,
        ..scn.clone()
    };
    let recs = run_in_process(&scn)?;
    let m: RunMetrics = scn.score(&recs)?;
    let mut o = match serde_json::to_value(&m) {
        Ok(Value::Object(o)) => o,
        _ => return Err(RunError::Encode),
    };
    if !scn.faults.is_empty() {
        o.extend(robustness_metrics(&scn, &recs)?);
    }
    Ok(o)
}

/// The robustness metrics of a run with signal faults (`qc_stages::fault::robustness`): its
/// records against the paired run, the same scenario and seed without the faults.
fn robustness_metrics(
    scn: &Scenario,
    faulted: &[qc_stages::TickRecord],
) -> Result<Map<String, Value>, RunError> {
    let clean_scn = Scenario {
        faults: Vec::new(),
        ..scn.clone()
    };
    let clean = run_in_process(&clean_scn).map_err(RunError::PairedDiverged)?;
    clean_scn.score(&clean).map_err(RunError::PairedScore)?;
    let r = qc_stages::fault::robustness(faulted, &clean, &scn.fault_plan())
        .ok_or(RunError::BeforeFaultWindow)?;
    match serde_json::to_value(r) {
        Ok(Value::Object(o)) => Ok(o),
        _ => Err(RunError::EncodeRobustness),
    }
}

mod evaluate;
mod jobs;
pub mod junit;
mod output;
pub mod robustness;
#[cfg(test)]
mod tests;

pub use evaluate::*;
pub use jobs::*;
pub use output::*;
