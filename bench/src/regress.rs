//! `bench regress`: runs every scenario of the given folders (every case of its sweep, every
//! seed), checks the metric bands of each file and the committed baseline, prints one table,
//! writes `reports/regress.md` and `reports/regress.json`.
//!
//! A case whose scenario has `[fault]` is run across the four stage processes (whatever the
//! mode of the other cases: a fault is injected into a stage process), one at a time, with a
//! short watchdog. It passes when the run fails exactly as the fault says: the faulted stage
//! named by `MpError::StageDied` (exit status 3) for `exit`, by `MpError::Watchdog` for
//! `stall`, at the fault's tick. Fault cases have no metrics, so no bands and no baseline entry.

use crate::orchestrator::{run_multiprocess, MpError, MpOptions};
use crate::parallel::parallel_map;
use crate::scenario_file;
use qc_scenario::run_in_process;
use qc_scenario::{BandStat, FaultCfg, FaultKind, Scenario, ScenarioError};
use qc_stages::score::{score, RunMetrics};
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

/// Lists the `*.toml` files of the folders (or files) given, sorted, and those of their
/// subfolders (after the folder's own files; a subfolder without any is skipped).
pub fn discover(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_file() {
            out.push(p.clone());
            continue;
        }
        let rd = std::fs::read_dir(p)
            .map_err(|e| format!("{}: cannot read the folder: {e}", p.display()))?;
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
        return Err(format!(
            "no scenario files (*.toml) in {}",
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ));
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
pub type FaultOutcome = Result<Option<MpError>, String>;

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
}

impl CaseResult {
    /// Values of a metric over the seeds that ran.
    pub fn values(&self, metric: &str) -> Vec<f64> {
        self.runs
            .iter()
            .filter_map(|r| r.as_ref().ok())
            .filter_map(|m| m.get(metric).and_then(Value::as_f64))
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
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let scn = Scenario {
        seed,
        ..scn.clone()
    };
    let dir = std::env::temp_dir().join(format!(
        "qcbench-fault-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    let path = dir.join("scenario.resolved.toml");
    let res = std::fs::write(&path, scn.to_toml_string())
        .map_err(|e| format!("{}: cannot write: {e}", path.display()))
        .map(|_| {
            let opts = MpOptions {
                watchdog: FAULT_WATCHDOG,
                ..MpOptions::default()
            };
            run_multiprocess(&scn, &path, &opts).err()
        });
    let _ = std::fs::remove_dir_all(&dir);
    res
}

/// Runs one seed of a case in process.
pub fn run_case_in_process(scn: &Scenario, seed: u64) -> Result<Map<String, Value>, String> {
    let scn = Scenario {
        seed,
        ..scn.clone()
    };
    let recs = run_in_process(&scn);
    let m: RunMetrics = score(&recs, scn.plant.ds0(), &scn.plant.car());
    match serde_json::to_value(&m) {
        Ok(Value::Object(o)) => Ok(o),
        _ => Err("cannot encode metrics".into()),
    }
}

fn fmt_band(lo: Option<f64>, hi: Option<f64>, rel: Option<&str>) -> String {
    let r = |x: f64| format!("{x}");
    let b = match (lo, hi) {
        (Some(l), Some(h)) => format!("[{}, {}]", r(l), r(h)),
        (Some(l), None) => format!(">= {}", r(l)),
        (None, Some(h)) => format!("<= {}", r(h)),
        (None, None) => "-".into(),
    };
    match rel {
        Some(o) => format!("x/{o} {b}"),
        None => b,
    }
}

/// Checks the bands of every case and the baseline; returns the table rows.
pub fn evaluate(results: &[CaseResult], baseline: &Baseline) -> Vec<Row> {
    let mut rows = Vec::new();
    // Cases by (scenario name, label), for relative bands.
    let by_name: BTreeMap<(String, String), &CaseResult> = results
        .iter()
        .map(|r| ((r.case.name.clone(), r.case.label.clone()), r))
        .collect();
    for r in results {
        let id = r.case.id();
        if let Some(f) = &r.case.scenario.fault {
            // A fault case: its rows say what happened; no metrics, no bands, no baseline.
            for fr in &r.faults {
                let (observed, pass) = (fr.observed.clone(), fr.passed);
                rows.push(Row {
                    scenario: id.clone(),
                    metric: if r.case.seeds.len() == 1 {
                        "fault".into()
                    } else {
                        format!("fault (seed {})", fr.seed)
                    },
                    value: f64::NAN,
                    observed: Some(observed),
                    band: fault_expectation(f),
                    verdict: if pass { "ok".into() } else { "FAIL".into() },
                    note: format!(
                        "{f}, injected into the stage process (multi-process run, watchdog {} ms)",
                        FAULT_WATCHDOG.as_millis()
                    ),
                });
            }
            continue;
        }
        for (i, run) in r.runs.iter().enumerate() {
            if let Err(e) = run {
                rows.push(Row {
                    observed: None,
                    scenario: id.clone(),
                    metric: format!("run (seed {})", r.case.seeds[i]),
                    value: f64::NAN,
                    band: "-".into(),
                    verdict: "ERROR".into(),
                    note: e.clone(),
                });
            }
        }
        for b in &r.case.scenario.bands {
            if b.case
                .as_ref()
                .is_some_and(|c| !r.case.label.contains(c.as_str()))
            {
                continue;
            }
            let band = fmt_band(b.min, b.max, b.relative_to.as_deref());
            let inside = |v: f64| {
                v.is_finite() && b.min.is_none_or(|l| v >= l) && b.max.is_none_or(|h| v <= h)
            };
            let mut push = |value: f64, label: String, note: String| {
                rows.push(Row {
                    observed: None,
                    scenario: id.clone(),
                    metric: label,
                    value,
                    band: band.clone(),
                    verdict: if inside(value) {
                        "ok".into()
                    } else {
                        "FAIL".into()
                    },
                    note,
                });
            };
            let own = r.values(&b.metric);
            if own.is_empty() {
                push(
                    f64::NAN,
                    b.metric.clone(),
                    format!(
                        "no value of `{}` (unknown metric or every run failed)",
                        b.metric
                    ),
                );
                continue;
            }
            let reference: Option<Vec<f64>> = match &b.relative_to {
                None => None,
                Some(other) => {
                    // `name` (the same case of another scenario, or its only case) or a
                    // whole case id `name [key=value, ...]`.
                    let o = by_name
                        .get(&(other.clone(), r.case.label.clone()))
                        .or_else(|| by_name.get(&(other.clone(), String::new())))
                        .or_else(|| by_name.values().find(|c| c.case.id() == *other));
                    match o {
                        Some(o) if o.case.seeds == r.case.seeds => Some(o.values(&b.metric)),
                        Some(_) => {
                            push(
                                f64::NAN,
                                b.metric.clone(),
                                format!("`{other}` ran on other seeds"),
                            );
                            continue;
                        }
                        None => {
                            push(
                                f64::NAN,
                                b.metric.clone(),
                                format!("relative_to `{other}`: no such scenario in this run"),
                            );
                            continue;
                        }
                    }
                }
            };
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
            let median = |v: &[f64]| {
                let mut w = v.to_vec();
                w.sort_by(|a, b| a.total_cmp(b));
                let n = w.len();
                if n % 2 == 1 {
                    w[n / 2]
                } else {
                    0.5 * (w[n / 2 - 1] + w[n / 2])
                }
            };
            match (b.stat, reference) {
                (BandStat::Median, None) => push(
                    median(&own),
                    format!("{} (median)", b.metric),
                    b.note.clone(),
                ),
                (BandStat::Median, Some(refv)) => push(
                    median(&own) / median(&refv),
                    format!("{} (median ratio)", b.metric),
                    b.note.clone(),
                ),
                (BandStat::Mean, None) => {
                    push(mean(&own), format!("{} (mean)", b.metric), b.note.clone())
                }
                (BandStat::Mean, Some(refv)) => push(
                    mean(&own) / mean(&refv),
                    format!("{} (mean ratio)", b.metric),
                    b.note.clone(),
                ),
                (BandStat::Each, refv) => {
                    for (i, v) in own.iter().enumerate() {
                        let (val, lab) = match &refv {
                            Some(rv) => (
                                v / rv[i],
                                format!("{} (ratio, seed {})", b.metric, r.case.seeds[i]),
                            ),
                            None => (*v, format!("{} (seed {})", b.metric, r.case.seeds[i])),
                        };
                        push(val, lab, b.note.clone());
                    }
                }
            }
        }
        // Baseline.
        let mut metrics: Vec<String> = BASELINE_METRICS.iter().map(|s| s.to_string()).collect();
        for b in &r.case.scenario.bands {
            if !metrics.contains(&b.metric) {
                metrics.push(b.metric.clone());
            }
        }
        match baseline.cases.get(&id) {
            None => rows.push(Row {
                observed: None,
                scenario: id.clone(),
                metric: "baseline".into(),
                value: f64::NAN,
                band: "-".into(),
                verdict: "new".into(),
                note: "no baseline entry (bench regress --update-baseline writes one)".into(),
            }),
            Some(bc) if bc.seeds != r.case.seeds => rows.push(Row {
                observed: None,
                scenario: id.clone(),
                metric: "baseline".into(),
                value: f64::NAN,
                band: "-".into(),
                verdict: "new".into(),
                note: format!(
                    "the baseline ran seeds {:?}, this run {:?}",
                    bc.seeds, r.case.seeds
                ),
            }),
            Some(bc) => {
                for m in &metrics {
                    let (Some(v), Some(&base)) = (r.mean(m), bc.metrics.get(m)) else {
                        continue;
                    };
                    let tol = BASELINE_RTOL * base.abs().max(1e-9);
                    let same = (v - base).abs() <= tol || (v.is_nan() && base.is_nan());
                    if !same {
                        rows.push(Row {
                            observed: None,
                            scenario: id.clone(),
                            metric: format!("{m} (baseline)"),
                            value: v,
                            band: format!("{base} ± {:.1e} rel", BASELINE_RTOL),
                            verdict: "DRIFT".into(),
                            note: format!(
                                "baseline {base}, now {v} ({:+.3e} rel)",
                                (v - base) / base.abs().max(1e-300)
                            ),
                        });
                    }
                }
                rows.push(Row {
                    observed: None,
                    scenario: id.clone(),
                    metric: "baseline".into(),
                    value: f64::NAN,
                    band: format!("{} metrics, rtol {:.0e}", metrics.len(), BASELINE_RTOL),
                    verdict: "ok".into(),
                    note: String::new(),
                });
                // A DRIFT row above makes the case fail; the "ok" row says that it was checked.
                if rows
                    .iter()
                    .any(|x| x.scenario == id && x.verdict == "DRIFT")
                {
                    if let Some(last) = rows.last_mut() {
                        last.verdict = "DRIFT".into();
                    }
                }
            }
        }
    }
    rows
}

/// A new baseline from the results.
pub fn baseline_of(results: &[CaseResult]) -> Baseline {
    let mut b = Baseline::default();
    for r in results {
        if r.case.scenario.fault.is_some() {
            // No metrics: a fault case is checked by how its run fails, not against a baseline.
            continue;
        }
        let mut metrics = BTreeMap::new();
        let mut names: Vec<String> = BASELINE_METRICS.iter().map(|s| s.to_string()).collect();
        names.extend(r.case.scenario.bands.iter().map(|b| b.metric.clone()));
        for m in names {
            if let Some(v) = r.mean(&m) {
                metrics.insert(m, v);
            }
        }
        b.cases.insert(
            r.case.id(),
            BaselineCase {
                seeds: r.case.seeds.clone(),
                metrics,
            },
        );
    }
    b
}

fn fmt_value(v: f64) -> String {
    if v.is_nan() {
        "-".into()
    } else if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
        format!("{v:.4e}")
    } else {
        format!("{v:.4}")
    }
}

/// The verdict table for people.
pub fn table(rows: &[Row]) -> String {
    let hdr = ["scenario", "metric", "value", "band", "verdict"];
    let cells: Vec<[String; 5]> = rows
        .iter()
        .map(|r| {
            [
                r.scenario.clone(),
                r.metric.clone(),
                r.observed.clone().unwrap_or_else(|| fmt_value(r.value)),
                r.band.clone(),
                r.verdict.clone(),
            ]
        })
        .collect();
    let mut w = hdr.map(str::len);
    for c in &cells {
        for i in 0..5 {
            w[i] = w[i].max(c[i].chars().count());
        }
    }
    let mut s = String::new();
    let line = |s: &mut String, c: [&str; 5]| {
        s.push_str(&format!(
            "{:<a$}  {:<b$}  {:>c$}  {:<d$}  {}\n",
            c[0],
            c[1],
            c[2],
            c[3],
            c[4],
            a = w[0],
            b = w[1],
            c = w[2],
            d = w[3]
        ));
    };
    line(&mut s, hdr);
    for c in &cells {
        line(&mut s, [&c[0], &c[1], &c[2], &c[3], &c[4]]);
    }
    s
}

/// The Markdown report of a regression run.
pub fn markdown(rows: &[Row], results: &[CaseResult], mode: &str) -> String {
    let failed = rows.iter().filter(|r| r.failed()).count();
    let mut s = format!(
        "# Regression run\n\nWritten by `bench regress` ({mode}). {} scenario cases, {} runs, {} checks, **{}**.\n\n",
        results.len(),
        results
            .iter()
            .map(|r| r.runs.len() + r.faults.len())
            .sum::<usize>(),
        rows.len(),
        if failed == 0 { "all passed".to_string() } else { format!("{failed} FAILED") }
    );
    s.push_str(
        "| scenario | metric | value | band | verdict | note |\n|---|---|---:|---|---|---|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.scenario,
            r.metric,
            r.observed
                .as_ref()
                .map(|o| o.replace('|', "\\|"))
                .unwrap_or_else(|| fmt_value(r.value)),
            r.band.replace('|', "\\|"),
            r.verdict,
            r.note.replace('|', "\\|")
        ));
    }
    s.push_str("\n## Mean metrics per case\n\n| case | seeds | Wk RMS psd (m/s^2) | Wk RMS time | susp. defl. RMS (mm) | tyre defl. RMS (mm) | force RMS (N) | saturation |\n|---|---|---:|---:|---:|---:|---:|---:|\n");
    for r in results.iter().filter(|r| r.case.scenario.fault.is_none()) {
        let m = |k: &str| r.mean(k).map(fmt_value).unwrap_or_else(|| "-".into());
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.case.id(),
            r.case.seeds.len(),
            m("accel_iso_rms_psd"),
            m("accel_iso_rms_time"),
            m("susp_defl_rms_mm"),
            m("tyre_defl_rms_mm"),
            m("force_rms_n"),
            m("saturation_fraction")
        ));
    }
    s
}

/// Everything a regression run produced.
pub struct Outcome {
    pub rows: Vec<Row>,
    pub results: Vec<CaseResult>,
}

/// How one seed of a case is run: its metrics as a JSON object, or an error.
pub type RunFn = dyn Fn(&Case, u64) -> Result<Map<String, Value>, String> + Sync;

/// How one seed of a fault case is run (across the stage processes): how the run ended.
pub type FaultFn = dyn Fn(&Case, u64) -> FaultOutcome + Sync;

/// The jobs of a run: every (case index, seed), the cases in order, each case's seeds in order.
/// `--partition K/N` shares this list out ([`crate::partition`]).
pub fn jobs_of(cases: &[Case]) -> Vec<(usize, u64)> {
    cases
        .iter()
        .enumerate()
        .flat_map(|(i, c)| c.seeds.iter().map(move |&s| (i, s)))
        .collect()
}

/// What one job produced: a seed's metrics (or the error of its run), or how a fault case's
/// seed ended. This is what a part file carries.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobResult {
    Run(Result<Map<String, Value>, String>),
    Fault { observed: String, passed: bool },
}

/// The description of a run that its part files must share (their fingerprint): every case's
/// id, file and seeds and the scenario as resolved (so `--set`, `--seeds` and the files' text
/// all count).
pub fn describe(cases: &[Case]) -> String {
    let mut s = String::new();
    for c in cases {
        s.push_str(&format!(
            "case {}\nfile {}\nseeds {:?}\n{}\n",
            c.id(),
            c.file.display(),
            c.seeds,
            c.scenario.to_toml_string()
        ));
    }
    s
}

/// How fast the in-process runs went: `runs` seeds in `cpu` seconds of the process's CPU time
/// (`wall` seconds of wall time on `workers` threads). Per core is per CPU second, so the figure
/// holds on a machine shared with other work too.
#[derive(Debug, Clone, Copy)]
pub struct Throughput {
    pub runs: usize,
    pub cpu: f64,
    pub wall: f64,
    pub workers: usize,
    /// Simulated seconds over those runs (ticks x 1 ms).
    pub simulated: f64,
}

/// The CPU time of this process (every thread), s.
pub fn process_cpu_seconds() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given; the clock id is a constant.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    if rc != 0 {
        return f64::NAN;
    }
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

impl Throughput {
    /// Runs per CPU second.
    pub fn per_core(&self) -> f64 {
        self.runs as f64 / self.cpu
    }
    /// One line for people.
    pub fn line(&self) -> String {
        format!(
            "throughput: {} in-process runs in {:.2} s of CPU ({:.2} s wall on {} thread(s)): {:.1} runs/s per core, {:.0}x real time per core",
            self.runs,
            self.cpu,
            self.wall,
            self.workers,
            self.per_core(),
            self.simulated / self.cpu
        )
    }
}

/// Runs the jobs `selected` (indices into `jobs`): the in-process ones on all cores with `run`,
/// then the fault cases one at a time with `run_fault` (each spawns four processes). Returns
/// their results in the order of `selected`, and the throughput of the in-process runs.
pub fn run_jobs(
    cases: &[Case],
    jobs: &[(usize, u64)],
    selected: &[usize],
    run: &RunFn,
    run_fault: &FaultFn,
    progress: &indicatif::ProgressBar,
) -> (Vec<JobResult>, Throughput) {
    let is_fault = |j: usize| cases[jobs[j].0].scenario.fault.is_some();
    let plain: Vec<usize> = selected.iter().copied().filter(|&j| !is_fault(j)).collect();
    let faults: Vec<usize> = selected.iter().copied().filter(|&j| is_fault(j)).collect();
    progress.set_length(selected.len() as u64);
    let (t0, c0) = (std::time::Instant::now(), process_cpu_seconds());
    let out = parallel_map(&plain, |&j| {
        let (i, seed) = jobs[j];
        let r = run(&cases[i], seed);
        progress.inc(1);
        r
    });
    let throughput = Throughput {
        runs: plain.len(),
        cpu: process_cpu_seconds() - c0,
        wall: t0.elapsed().as_secs_f64(),
        workers: crate::parallel::workers(plain.len()),
        simulated: out
            .iter()
            .filter_map(|r| r.as_ref().ok())
            .filter_map(|m| m.get("ticks").and_then(Value::as_f64))
            .sum::<f64>()
            * qc_stages::params::TAU,
    };
    let mut by_job: BTreeMap<usize, JobResult> = plain
        .iter()
        .zip(out)
        .map(|(&j, r)| (j, JobResult::Run(r)))
        .collect();
    for &j in &faults {
        let (i, seed) = jobs[j];
        let outcome = run_fault(&cases[i], seed);
        let (observed, passed) = match &cases[i].scenario.fault {
            Some(f) => fault_verdict(f, &outcome),
            None => unreachable!("a fault job's case has [fault]"),
        };
        by_job.insert(j, JobResult::Fault { observed, passed });
        progress.inc(1);
    }
    progress.finish_and_clear();
    let results = selected.iter().filter_map(|j| by_job.remove(j)).collect();
    (results, throughput)
}

/// The outcome of a run from every job's result (`results[j]` is job `jobs[j]`'s): the cases'
/// results and the evaluated rows.
pub fn assemble(
    cases: Vec<Case>,
    jobs: &[(usize, u64)],
    results: Vec<JobResult>,
    baseline: &Baseline,
) -> Outcome {
    let mut results_by_case: Vec<CaseResult> = cases
        .into_iter()
        .map(|c| CaseResult {
            case: c,
            runs: Vec::new(),
            faults: Vec::new(),
        })
        .collect();
    for (&(i, seed), r) in jobs.iter().zip(results) {
        match r {
            JobResult::Run(r) => results_by_case[i].runs.push(r),
            JobResult::Fault { observed, passed } => results_by_case[i].faults.push(FaultRun {
                seed,
                observed,
                passed,
            }),
        }
    }
    let rows = evaluate(&results_by_case, baseline);
    Outcome {
        rows,
        results: results_by_case,
    }
}

/// Runs every job of the cases and evaluates them (the unpartitioned run).
pub fn run_all(
    cases: Vec<Case>,
    baseline: &Baseline,
    run: &RunFn,
    run_fault: &FaultFn,
    progress: &indicatif::ProgressBar,
) -> (Outcome, Throughput) {
    let jobs = jobs_of(&cases);
    let all: Vec<usize> = (0..jobs.len()).collect();
    let (results, t) = run_jobs(&cases, &jobs, &all, run, run_fault, progress);
    (assemble(cases, &jobs, results, baseline), t)
}

/// The JSON summary.
pub fn summary_json(o: &Outcome, mode: &str) -> Value {
    let failed = o.rows.iter().filter(|r| r.failed()).count();
    let cases: Vec<Value> = o
        .results
        .iter()
        .map(|r| {
            let mut mean = Map::new();
            for k in BASELINE_METRICS {
                if let Some(v) = r.mean(k) {
                    mean.insert(k.into(), json!(v));
                }
            }
            let mut c = json!({"case": r.case.id(), "file": r.case.file.display().to_string(), "seeds": r.case.seeds, "mean": mean,
                   "errors": r.runs.iter().filter(|x| x.is_err()).count()});
            if let Some(f) = &r.case.scenario.fault {
                let runs: Vec<Value> = r
                    .faults
                    .iter()
                    .map(|fr| json!({"seed": fr.seed, "observed": fr.observed, "passed": fr.passed}))
                    .collect();
                c["fault"] = json!({"stage": f.stage.name(), "kind": f.kind.as_str(), "tick": f.tick,
                                    "expected": fault_expectation(f), "runs": runs});
            }
            c
        })
        .collect();
    json!({"mode": mode, "passed": failed == 0, "failed": failed, "checks": o.rows.len(), "rows": o.rows, "cases": cases})
}

#[cfg(test)]
mod tests {
    use super::*;
    use qc_scenario::StageName;

    fn died(stage: StageName, status: &str, tick: u64) -> FaultOutcome {
        Ok(Some(MpError::StageDied {
            stage,
            status: status.into(),
            tick,
        }))
    }

    fn watchdog(stage: StageName, tick: u64, stopped: bool) -> FaultOutcome {
        Ok(Some(MpError::Watchdog {
            stage,
            tick,
            waited: Duration::from_millis(201),
            stopped,
        }))
    }

    #[test]
    fn a_fault_case_passes_only_when_the_run_fails_as_the_fault_says() {
        let exit = FaultCfg {
            stage: StageName::Estimator,
            tick: 1000,
            kind: FaultKind::Exit,
        };
        let ok = |f: &FaultCfg, o: FaultOutcome| fault_verdict(f, &o).1;
        assert!(ok(
            &exit,
            died(StageName::Estimator, "exited with status 3", 1000)
        ));
        let (observed, _) = fault_verdict(
            &exit,
            &died(StageName::Estimator, "exited with status 3", 1000),
        );
        assert!(
            observed.contains("estimator") && observed.contains("1000"),
            "{observed}"
        );
        // Another stage, another tick, another status, a watchdog, a success: FAIL.
        assert!(!ok(
            &exit,
            died(StageName::Plant, "exited with status 3", 1000)
        ));
        assert!(!ok(
            &exit,
            died(StageName::Estimator, "exited with status 3", 999)
        ));
        assert!(!ok(
            &exit,
            died(StageName::Estimator, "exited with status 1", 1000)
        ));
        assert!(!ok(
            &exit,
            died(StageName::Estimator, "was killed by SIGKILL", 1000)
        ));
        assert!(!ok(&exit, watchdog(StageName::Estimator, 1000, false)));
        assert!(!ok(&exit, Ok(None)));
        assert!(!ok(&exit, Err("cannot write".into())));
        assert_eq!(
            fault_verdict(&exit, &Ok(None)).0,
            "the run completed without error"
        );

        let stall = FaultCfg {
            stage: StageName::Controller,
            tick: 1500,
            kind: FaultKind::Stall,
        };
        assert!(ok(&stall, watchdog(StageName::Controller, 1500, false)));
        assert!(!ok(&stall, watchdog(StageName::Estimator, 1500, false)));
        assert!(!ok(&stall, watchdog(StageName::Controller, 1501, false)));
        // A SIGSTOPped process is not the injected stall.
        assert!(!ok(&stall, watchdog(StageName::Controller, 1500, true)));
        assert!(!ok(
            &stall,
            died(StageName::Controller, "exited with status 3", 1500)
        ));
        assert!(!ok(&stall, Ok(None)));
    }
}
