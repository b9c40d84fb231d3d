//! The study's runs: the scenario files of the study folder expanded into their cases (as
//! `bench regress` does), every case run in process for the same seeds on all cores, and what
//! each run keeps beyond its metrics (the sprung acceleration for the PSD figure, the road for
//! its spatial PSD, the d_s0 phase for the estimate figure and the stop-rule search, and for
//! the exact filter's window with the rule off the maximum-likelihood fit of that window: the
//! information bound of Table 7.2).

use super::{ClaimsError, PlanError, RunError, RunFailure};
use crate::regress::{discover, expand, Case};
use qc_analysis::parallel::parallel_map;
use qc_scenario::run_in_process;
use qc_scenario::Scenario;
use qc_stages::ml::{ds0_bound, FitError};
use qc_stages::score::RunMetrics;
use qc_stages::types::{Ds0Stop, Measurement, TickRecord};
use std::path::Path;

/// The scenario names the study needs (one family of cases each), and the thesis table each
/// reproduces.
pub const SPRING: &str = "thesis_7_1_spring";
pub const DS0: &str = "thesis_7_2_ds0";
/// Table 7.2's case with the exact filter (`estimator.stop` "none" and "sd").
pub const DS0_EXACT: &str = "thesis_7_2_exact";
/// The ticks of the thesis's stop times in Table 7.2 (0.853, 1.333, 2.085 s): the bound's sd
/// after them.
pub const T72_STOP_TICKS: [usize; 3] = [853, 1333, 2085];
pub const SUSPENSIONS: &str = "thesis_7_3_suspensions";
pub const TRUE_STATES: &str = "thesis_7_3_true_states";
pub const LOAD_GRID: &str = "thesis_7_4_load_grid";
pub const COMBINED: &str = "thesis_combined";
pub const COMBINED_FALLBACK: &str = "thesis_combined_fallback";
/// Table 7.1's and 7.3's cases on the ISO 8608 road (their absolute values beside the thesis's).
pub const ISO_SPRING: &str = "iso_7_1_spring";
pub const ISO_SUSPENSIONS: &str = "iso_7_3_suspensions";
pub const REQUIRED: [&str; 10] = [
    SPRING,
    DS0,
    DS0_EXACT,
    SUSPENSIONS,
    TRUE_STATES,
    LOAD_GRID,
    COMBINED,
    COMBINED_FALLBACK,
    ISO_SPRING,
    ISO_SUSPENSIONS,
];

/// One seed's run: its metrics and the series the figures and diagnostics need (what a part
/// file of `bench study --partition` carries).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Run {
    pub seed: u64,
    pub m: RunMetrics,
    /// Sprung acceleration over the active window (kept for Table 7.1's and 7.3's cases).
    pub acc: Vec<f64>,
    /// Road height zr over the whole run (kept for the passive road cases).
    pub zr: Vec<f64>,
    /// The d_s0 phase: the estimate and P55 of each phase tick (kept for the d_s0 cases).
    pub ds0: Vec<f64>,
    pub p55: Vec<f64>,
    /// The run's wall time, s (the JUnit results' timing; the report does not show it).
    #[serde(default)]
    pub seconds: f64,
    /// A digest of the d_s0 phase's measurements (0 where the phase is not kept): runs of the
    /// same seed and load with the same window have the same one, so an estimator and the fit
    /// of another case's window are paired only when the windows are the same.
    #[serde(default)]
    pub window: u64,
    /// The maximum-likelihood fit of the phase's window (kept for the exact filter's window
    /// with the rule off).
    #[serde(default)]
    pub fit: Option<WindowFit>,
}

/// The maximum-likelihood fit of a d_s0 window (docs/model.md section 5.2), with the exact
/// model, and with the same model predicted by the thesis's Euler step.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WindowFit {
    /// The ML d_s0 and its sd (1/sqrt of the observed information), m.
    pub ds0: f64,
    pub sd: f64,
    /// The sd after each of [`T72_STOP_TICKS`] (None where that prefix is not concave), m.
    pub sd_at: Vec<Option<f64>>,
    /// The ML d_s0 and sd of the Euler model over the same window, m.
    pub euler_ds0: f64,
    pub euler_sd: f64,
}

/// FNV-1a over the bits of the measurements.
fn digest(meas: &[Measurement]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for m in meas {
        for v in [m.acc_u, m.acc_s, m.fa_applied] {
            for b in v.to_bits().to_le_bytes() {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

/// The ML fits of a window.
fn fit_window(scn: &Scenario, meas: &[Measurement]) -> Result<WindowFit, FitError> {
    let (fit, bracket) = scn.ds0_fit();
    let exact = ds0_bound(meas, &fit, bracket, &T72_STOP_TICKS)?;
    let euler = ds0_bound(meas, &fit.with_euler(), bracket, &[])?;
    Ok(WindowFit {
        ds0: exact.ds0,
        sd: exact.sd,
        sd_at: exact.sd_at,
        euler_ds0: euler.ds0,
        euler_sd: euler.sd,
    })
}

impl Run {
    /// Whether the phase's estimate was rejected for the fallback.
    pub fn rejected(&self) -> bool {
        self.m.ds0_stop.as_deref() == Some(Ds0Stop::Rejected.as_str())
    }
    pub fn rule_fired(&self) -> bool {
        self.m.ds0_stop.as_deref() == Some(Ds0Stop::Rule.as_str())
    }
    /// The phase's last estimate (the raw one, also when it was rejected) and its P55.
    pub fn end_estimate(&self) -> Option<(f64, f64)> {
        Some((*self.ds0.last()?, *self.p55.last()?))
    }
}

/// A case and its runs, one per seed in the study's seed order.
#[derive(Debug, Clone)]
pub struct CaseRuns {
    pub case: Case,
    pub runs: Vec<Run>,
}

impl CaseRuns {
    /// One value per seed.
    pub fn values(&self, f: impl Fn(&Run) -> f64) -> Vec<f64> {
        self.runs.iter().map(f).collect()
    }
    pub fn metric(&self, f: impl Fn(&RunMetrics) -> f64) -> Vec<f64> {
        self.runs.iter().map(|r| f(&r.m)).collect()
    }
}

/// Every case of the study, run.
pub struct StudyRuns {
    pub seeds: Vec<u64>,
    pub cases: Vec<CaseRuns>,
}

impl StudyRuns {
    /// The wall time of every run, s.
    pub fn seconds(&self) -> f64 {
        self.cases
            .iter()
            .flat_map(|c| c.runs.iter().map(|r| r.seconds))
            .sum()
    }
    /// The case of scenario `name` whose swept values are exactly `vals` (`key`, value as in
    /// the TOML file, strings quoted), e.g. `("controller.kind", "\"osmc\"")`.
    pub fn get(&self, name: &str, vals: &[(&str, &str)]) -> Result<&CaseRuns, ClaimsError> {
        let label = vals
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(", ");
        self.cases
            .iter()
            .find(|c| c.case.name == name && c.case.label == label)
            .ok_or_else(|| ClaimsError::NoCase {
                name: name.into(),
                label,
            })
    }
}

/// What a run keeps besides its metrics.
#[derive(Debug, Clone, Copy, Default)]
struct Keep {
    acc: bool,
    zr: bool,
    ds0: bool,
    fit: bool,
}

fn keep_for(case: &Case) -> Keep {
    let scn = &case.scenario;
    Keep {
        acc: case.name == SUSPENSIONS || case.name == TRUE_STATES || case.name == SPRING,
        zr: case.name == SPRING,
        ds0: scn.estimator.ds0_phase && (case.name == DS0 || case.name == DS0_EXACT),
        fit: scn.estimator.ds0_phase
            && case.name == DS0_EXACT
            && scn.estimator.stop_kind() == qc_stages::ekf::StopKind::None,
    }
}

fn run_one(scn: &Scenario, seed: u64, keep: Keep) -> Result<Run, RunError> {
    let t0 = std::time::Instant::now();
    let scn = Scenario {
        seed,
        ..scn.clone()
    };
    let failed = |why: RunFailure| RunError {
        scenario: scn.name.clone(),
        seed,
        why,
    };
    let recs: Vec<TickRecord> = run_in_process(&scn).map_err(|d| failed(d.into()))?;
    let m = scn.score(&recs).map_err(|e| failed(e.into()))?;
    let start = m.active_start_tick as usize;
    let mut run = Run {
        seed,
        acc: Vec::new(),
        zr: Vec::new(),
        ds0: Vec::new(),
        p55: Vec::new(),
        m,
        seconds: 0.0,
        window: 0,
        fit: None,
    };
    if keep.acc {
        run.acc = recs[start..].iter().map(|r| r.plant.acc_s).collect();
    }
    if keep.zr {
        run.zr = recs.iter().map(|r| r.plant.zr).collect();
    }
    if keep.ds0 {
        for r in recs[..start].iter() {
            if Ds0Stop::from_u32(r.est.stop).is_some_and(|h| h != Ds0Stop::Fixed) {
                run.ds0.push(r.est.ds0);
                run.p55.push(r.est.p55);
            }
        }
        let meas: Vec<Measurement> = recs[..start].iter().map(|r| r.meas).collect();
        run.window = digest(&meas);
        if keep.fit {
            run.fit = Some(fit_window(&scn, &meas).map_err(|source| {
                failed(RunFailure::NoFit {
                    ticks: meas.len(),
                    source,
                })
            })?);
        }
    }
    run.seconds = t0.elapsed().as_secs_f64();
    Ok(run)
}

/// The study's cases and seeds, loaded and checked, and its jobs (every (case index, seed), as
/// `bench regress` orders them), before anything runs.
pub struct StudyPlan {
    pub cases: Vec<Case>,
    pub seeds: Vec<u64>,
    pub jobs: Vec<(usize, u64)>,
}

impl StudyPlan {
    /// The description that the parts of a partitioned study must share.
    pub fn describe(&self) -> String {
        format!(
            "study seeds {:?}\n{}",
            self.seeds,
            crate::regress::describe(&self.cases)
        )
    }
}

/// Loads the study folder (its `*.toml` files, not its subfolders), checks that every family
/// the study needs is there, and settles the seeds: `seeds` (1..=N) or the files' own seeds,
/// which must be the same in every file so that cases pair by seed.
pub fn plan(dir: &Path, seeds: Option<u64>) -> Result<StudyPlan, PlanError> {
    if !dir.is_dir() {
        return Err(PlanError::NotAFolder {
            dir: dir.to_path_buf(),
        });
    }
    let files: Vec<_> = discover(&[dir.to_path_buf()])?
        .into_iter()
        .filter(|f| f.parent() == Some(dir))
        .collect();
    let mut cases = Vec::new();
    for f in &files {
        cases.extend(expand(f, &[])?);
    }
    for name in REQUIRED {
        if !cases.iter().any(|c| c.name == name) {
            return Err(PlanError::MissingFamily {
                dir: dir.to_path_buf(),
                name,
            });
        }
    }
    let seed_list: Vec<u64> = match seeds {
        Some(0) => return Err(PlanError::NoSeeds),
        Some(n) => (1..=n).collect(),
        None => {
            let first = cases[0].seeds.clone();
            if let Some(c) = cases.iter().find(|c| c.seeds != first) {
                return Err(PlanError::OtherSeeds {
                    file: c.file.clone(),
                    seeds: c.seeds.clone(),
                    first_file: cases[0].file.clone(),
                    first,
                });
            }
            first
        }
    };
    if let Some(c) = cases.iter().find(|c| c.scenario.fault.is_some()) {
        return Err(PlanError::FaultScenario {
            file: c.file.clone(),
        });
    }
    for c in &mut cases {
        c.seeds = seed_list.clone();
    }
    let jobs = crate::regress::jobs_of(&cases);
    Ok(StudyPlan {
        cases,
        seeds: seed_list,
        jobs,
    })
}

/// Runs the jobs `selected` (indices into the plan's jobs) on all cores. A run that went
/// non-finite or diverged has no metrics: the study fails naming it.
pub fn run_jobs(plan: &StudyPlan, selected: &[usize]) -> Result<Vec<Run>, RunError> {
    let keeps: Vec<Keep> = plan.cases.iter().map(keep_for).collect();
    parallel_map(selected, |&j| {
        let (i, seed) = plan.jobs[j];
        run_one(&plan.cases[i].scenario, seed, keeps[i])
    })
    .into_iter()
    .collect()
}

/// The study's runs from every job's result (`results[j]` is job j's).
pub fn assemble(plan: StudyPlan, results: Vec<Run>) -> StudyRuns {
    let mut by_case: Vec<CaseRuns> = plan
        .cases
        .into_iter()
        .map(|case| CaseRuns {
            case,
            runs: Vec::new(),
        })
        .collect();
    for ((i, _), r) in plan.jobs.iter().zip(results) {
        by_case[*i].runs.push(r);
    }
    StudyRuns {
        seeds: plan.seeds,
        cases: by_case,
    }
}
