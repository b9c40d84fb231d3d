//! Any d_s0 estimator against the information bound, from its logs (`bench bound`,
//! docs/model.md section 5.2). A log's d_s0 phase is its estimation window: the passive ticks
//! before the controller's first active command. Over that window's measurements the
//! maximum-likelihood d_s0 and its Fisher-information sd ([`qc_stages::ml::ds0_bound`]) are
//! computed with the exact model of the logged scenario and the plant's own 10 sub-steps, from
//! only what a real estimator may know (the measurements, the model, the road's statistics:
//! [`qc_scenario::Scenario::ds0_fit`]); beside it stands the logged estimator's own estimate at
//! the window's end (and its P55 when it logs one). The bound reads nothing of the estimator but
//! its output, so it scores any estimator alike: the bench's kinds, a Python or an FMU one.
//!
//! [`Scored`] and [`ScoreOver`] are the per-window and over-the-seeds figures, shared with the
//! study's Table 7.2 so that the verb and the report compute them one way.

use crate::log_analysis::{incomplete_reason, logged_scenario, read_physics, AnalysisError};
use crate::parallel::parallel_map;
use crate::stats::Summary;
use qc_scenario::{Scenario, StageCommand};
use qc_stages::ekf::{EstimatorKind, StopKind};
use qc_stages::ml::{ds0_bound, Ds0Fit};
use qc_stages::types::{Ds0Stop, Measurement};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Why a log has no bound.
#[derive(Debug, thiserror::Error)]
pub enum BoundError {
    /// The log cannot be read, or its scenario does not load.
    #[error(transparent)]
    Unreadable(#[from] AnalysisError),
    /// The log is readable but is not the record of a d_s0 phase: bad input.
    #[error("{}: {why}", path.display())]
    NoPhase { path: PathBuf, why: String },
    /// The run did not complete, its window is not finite, or the fit failed: the log has no
    /// bound (never a number).
    #[error("{}: {why}", path.display())]
    Failed { path: PathBuf, why: String },
}

impl BoundError {
    /// Whether the input is at fault (the log or its scenario), not the run or the fit.
    pub fn is_input(&self) -> bool {
        matches!(self, BoundError::Unreadable(_) | BoundError::NoPhase { .. })
    }
}

/// The d_s0 phase of one log, read and checked, ready to fit.
struct Window {
    path: PathBuf,
    scn: Scenario,
    meas: Vec<Measurement>,
    estimate: f64,
    p55: f64,
    stop: u32,
}

/// One log's window against its bound.
#[derive(Debug, Clone, Serialize)]
pub struct LogBound {
    pub log: String,
    pub scenario: String,
    pub seed: u64,
    /// The estimator that made the log: the bench's kind, or the program or FMU in its place.
    pub estimator: String,
    /// The window's length, ticks (= ms).
    pub window_ticks: usize,
    /// The true d_s0, the estimator's estimate at the window's end, and the ML fit, m.
    pub true_ds0: f64,
    pub estimate: f64,
    /// The estimator's P55 at the window's end, when it logs one (finite and > 0).
    pub p55: Option<f64>,
    /// How the logged phase ended: "rule", "max_time", "rejected" (the estimate then replaced by
    /// the fallback), or "unknown".
    pub stop: String,
    pub ml_ds0: f64,
    /// The bound: the ML fit's sd, 1/sqrt(observed information), m.
    pub bound_sd: f64,
    /// The likelihood evaluations the fit took.
    pub evaluations: usize,
}

impl LogBound {
    /// The estimate was accepted by the logged phase (not replaced by the fallback).
    pub fn accepted(&self) -> bool {
        self.stop != Ds0Stop::Rejected.as_str()
    }

    fn pct(&self, d: f64) -> f64 {
        (d - self.true_ds0) / self.true_ds0.abs() * 100.0
    }

    /// The window in % of |true d_s0| (one [`Scored`]).
    pub fn scored(&self) -> Scored {
        Scored {
            err_pct: self.pct(self.estimate),
            ml_err_pct: self.pct(self.ml_ds0),
            sd_pct: self.bound_sd / self.true_ds0.abs() * 100.0,
            z55: self
                .p55
                .map(|p| (self.estimate - self.true_ds0).powi(2) / p),
            accepted: self.accepted(),
        }
    }
}

/// The estimator of a scenario, as a label: its `[stages] estimator` program or FMU, else the
/// bench's kind (with the thesis's noise form) and the phase's stop rule.
pub fn estimator_label(scn: &Scenario) -> String {
    if let Some(cmd) = &scn.stages.estimator {
        return match cmd {
            StageCommand::Program(p) => format!("program {p}"),
            StageCommand::Argv(v) => format!("program {}", v.join(" ")),
            StageCommand::Fmu(f) => format!("FMU {}", f.fmu),
        };
    }
    let e = &scn.estimator;
    let kind = match e.kind {
        EstimatorKind::Exact => "exact".to_string(),
        EstimatorKind::Thesis => format!(
            "thesis {}",
            serde_json::to_value(e.noise_form)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default()
        ),
    };
    let stop = match e.stop_kind() {
        StopKind::Window => "window rule",
        StopKind::Sd => "sd rule",
        StopKind::None => "no rule",
    };
    format!("{kind}, {stop}")
}

/// Reads one log's d_s0 phase: a complete run whose controller started acting after a passive
/// window of finite measurements.
fn window(path: &Path) -> Result<Window, BoundError> {
    let run = read_physics(path)?;
    let failed = |why: String| BoundError::Failed {
        path: path.to_path_buf(),
        why,
    };
    if let Some(why) = incomplete_reason(&run) {
        return Err(failed(format!("not a complete run ({why}): no bound")));
    }
    let scn = logged_scenario(&run, path, &[])?;
    let no_phase = |why: String| BoundError::NoPhase {
        path: path.to_path_buf(),
        why,
    };
    let Some(n) = run.records.iter().position(|r| r.cmd.active != 0) else {
        return Err(no_phase(format!(
            "the controller never acts in its {} ticks: the log has no end of a d_s0 phase",
            run.records.len()
        )));
    };
    if n == 0 {
        return Err(no_phase(format!(
            "the log has no d_s0 phase: the controller acts from tick 0 (scenario `{}`, estimator.ds0_phase = {})",
            scn.name, scn.estimator.ds0_phase
        )));
    }
    let meas: Vec<Measurement> = run.records[..n].iter().map(|r| r.meas).collect();
    let last = run.records[n - 1].est;
    if !last.ds0.is_finite() {
        return Err(failed(format!(
            "the estimator's d_s0 at the window's end (tick {}) is not finite: no error to score",
            n - 1
        )));
    }
    Ok(Window {
        path: path.to_path_buf(),
        scn,
        meas,
        estimate: last.ds0,
        p55: last.p55,
        stop: last.stop,
    })
}

/// The fit of one window.
fn fit(w: &Window) -> Result<LogBound, BoundError> {
    let (model, bracket) = w.scn.ds0_fit();
    let f: Ds0Fit = ds0_bound(&w.meas, &model, bracket, &[]).map_err(|e| BoundError::Failed {
        path: w.path.clone(),
        why: format!(
            "no maximum-likelihood fit of its {}-tick window: {e}",
            w.meas.len()
        ),
    })?;
    Ok(LogBound {
        log: w.path.display().to_string(),
        scenario: w.scn.name.clone(),
        seed: w.scn.seed,
        estimator: estimator_label(&w.scn),
        window_ticks: w.meas.len(),
        true_ds0: w.scn.plant.ds0(),
        estimate: w.estimate,
        p55: (w.p55.is_finite() && w.p55 > 0.0).then_some(w.p55),
        stop: Ds0Stop::from_u32(w.stop)
            .map_or("unknown", |s| s.as_str())
            .to_string(),
        ml_ds0: f.ds0,
        bound_sd: f.sd,
        evaluations: f.evaluations,
    })
}

/// Every log's window against its bound (the fits in parallel over the logs, in the logs'
/// order). The first log without a bound is the error, naming it.
pub fn bound_logs(paths: &[PathBuf]) -> Result<Vec<LogBound>, BoundError> {
    let windows = paths
        .iter()
        .map(|p| window(p))
        .collect::<Result<Vec<_>, _>>()?;
    parallel_map(&windows, fit).into_iter().collect()
}

/// One window's estimate against its bound, in % of |true d_s0|.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scored {
    /// The estimator's error and the ML fit's, %.
    pub err_pct: f64,
    pub ml_err_pct: f64,
    /// The bound's sd, %.
    pub sd_pct: f64,
    /// err^2 / P55, when the estimator gives a P55.
    pub z55: Option<f64>,
    /// Not replaced by the fallback.
    pub accepted: bool,
}

/// An estimator over windows (seeds), against the bound of the same windows. Every figure is
/// over the accepted estimates, the ML fit's over the same windows (paired by seed); a rejected
/// estimate is counted apart.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScoreOver {
    pub windows: usize,
    pub rejected: usize,
    /// The estimator's error, % (its mean is the bias, with its 95 % interval).
    pub err: Summary,
    /// The ML fit's error over the same windows, %.
    pub ml_err: Summary,
    pub mean_abs: f64,
    pub ml_mean_abs: f64,
    /// Estimates within 1 % of the truth.
    pub within_1: usize,
    /// err^2 / P55 over the estimates that give a P55 (None without).
    pub z55: Option<Summary>,
    /// The bound's variance (the mean of sd^2), the estimator's mean squared error (%^2), and
    /// the efficiency: their ratio (1 for an unbiased estimator at the bound).
    pub bound_var: f64,
    pub mse: f64,
    pub efficiency: f64,
}

impl ScoreOver {
    /// The figures over `windows`; an empty set, or one without an accepted estimate, has none.
    pub fn of(windows: &[Scored]) -> Option<ScoreOver> {
        let acc: Vec<&Scored> = windows.iter().filter(|w| w.accepted).collect();
        if acc.is_empty() {
            return None;
        }
        let n = acc.len() as f64;
        let err: Vec<f64> = acc.iter().map(|w| w.err_pct).collect();
        let ml: Vec<f64> = acc.iter().map(|w| w.ml_err_pct).collect();
        let mean_abs = err.iter().map(|e| e.abs()).sum::<f64>() / n;
        let ml_mean_abs = ml.iter().map(|e| e.abs()).sum::<f64>() / n;
        let z: Vec<f64> = acc.iter().filter_map(|w| w.z55).collect();
        let bound_var = acc.iter().map(|w| w.sd_pct * w.sd_pct).sum::<f64>() / n;
        let mse = err.iter().map(|e| e * e).sum::<f64>() / n;
        Some(ScoreOver {
            windows: windows.len(),
            rejected: windows.len() - acc.len(),
            err: Summary::of(&err),
            ml_err: Summary::of(&ml),
            mean_abs,
            ml_mean_abs,
            within_1: err.iter().filter(|e| e.abs() < 1.0).count(),
            z55: (!z.is_empty()).then(|| Summary::of(&z)),
            bound_var,
            mse,
            efficiency: bound_var / mse,
        })
    }
}

/// The 95 % range of the mean of n values of err^2/P55 from an honest filter (chi-square with n
/// degrees of freedom over n, by the Wilson-Hilferty approximation; within 1 % of the exact
/// quantiles for n >= 5): the mean err^2/P55 of an honest P55 falls in it 19 times in 20.
/// None below [`HONEST_RANGE_MIN_N`] windows, where the approximation fails (at n = 1 its lower
/// end is negative).
pub fn honest_mean_range(n: usize) -> Option<(f64, f64)> {
    if n < HONEST_RANGE_MIN_N {
        return None;
    }
    let q = |z: f64| {
        let a = 2.0 / (9.0 * n as f64);
        (1.0 - a + z * a.sqrt()).powi(3)
    };
    Some((q(-1.959_964), q(1.959_964)))
}

/// The fewest windows [`honest_mean_range`] gives a range for.
pub const HONEST_RANGE_MIN_N: usize = 5;

#[cfg(test)]
mod tests {
    use super::*;
    use qc_log::{run_meta, Recorder};
    use qc_stages::types::TickRecord;

    /// A short run with a d_s0 phase on the thesis's road (or none), as a scenario.
    fn scenario(phase: bool) -> Scenario {
        let text = format!(
            "name = \"b\"\nseed = 4\nduration = 0.1\n[road]\nform = \"thesis\"\n[estimator]\nkind = \"exact\"\nds0_phase = {phase}\nmax_time = 1.5\nstop = \"none\"\n[controller]\nkind = \"osmc\"\n"
        );
        Scenario::from_toml_str(&text, "b.toml").unwrap()
    }

    /// `recs` logged as the run of `scn`, closed by `summary`.
    fn log(dir: &Path, scn: &Scenario, recs: &[TickRecord], summary: serde_json::Value) -> PathBuf {
        let path = dir.join(format!("{}.mcap", recs.len()));
        let text = scn.to_toml_string();
        let rec = Recorder::start(&path, &run_meta(scn, &text, &text, "in-process"), 64).unwrap();
        for r in recs {
            rec.sender().send_tick(r, [0; 4]).unwrap();
        }
        rec.finish(&summary).unwrap();
        path
    }

    /// The bound of a log is `ds0_bound` of its phase's measurements with the scenario's fit,
    /// beside the estimate the log holds at the phase's last tick.
    #[test]
    fn a_logs_bound_is_the_fit_of_its_phase_window() {
        let dir = tempfile::tempdir().unwrap();
        let scn = scenario(true);
        let recs = qc_scenario::run_in_process(&scn).unwrap();
        let path = log(dir.path(), &scn, &recs, serde_json::json!({}));
        let b = bound_logs(std::slice::from_ref(&path)).unwrap().remove(0);
        assert_eq!(b.window_ticks, 1500);
        let meas: Vec<Measurement> = recs[..1500].iter().map(|r| r.meas).collect();
        let (fit, bracket) = scn.ds0_fit();
        let want = ds0_bound(&meas, &fit, bracket, &[]).unwrap();
        assert_eq!((b.ml_ds0, b.bound_sd), (want.ds0, want.sd));
        assert_eq!(b.estimate, recs[1499].est.ds0);
        assert_eq!(b.p55, Some(recs[1499].est.p55));
        assert_eq!(
            (b.stop.as_str(), b.estimator.as_str()),
            ("max_time", "exact, no rule")
        );
        assert!(recs[1500].cmd.active == 1 && recs[1499].cmd.active == 0);
    }

    /// No phase, a run that did not complete, a non-finite window: errors naming the log.
    #[test]
    fn a_log_without_a_bound_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let scn = scenario(false);
        let recs = qc_scenario::run_in_process(&scn).unwrap();
        let path = log(dir.path(), &scn, &recs, serde_json::json!({}));
        let e = bound_logs(std::slice::from_ref(&path)).unwrap_err();
        assert!(e.is_input(), "{e}");
        assert!(
            e.to_string().contains(&path.display().to_string())
                && e.to_string().contains("no d_s0 phase"),
            "{e}"
        );

        let scn = scenario(true);
        let mut recs = qc_scenario::run_in_process(&scn).unwrap();
        let failed = log(
            dir.path(),
            &scn,
            &recs[..1200],
            serde_json::json!({"error": "stage died"}),
        );
        let e = bound_logs(std::slice::from_ref(&failed)).unwrap_err();
        assert!(!e.is_input(), "{e}");
        assert!(
            e.to_string().contains(&failed.display().to_string())
                && e.to_string().contains("stage died"),
            "{e}"
        );

        recs[700].meas.acc_s = f64::NAN;
        let nan = log(dir.path(), &scn, &recs[..1600], serde_json::json!({}));
        let e = bound_logs(std::slice::from_ref(&nan)).unwrap_err();
        assert!(!e.is_input(), "{e}");
        assert!(
            e.to_string().contains(&nan.display().to_string())
                && e.to_string().contains("measurement 700 is not finite"),
            "{e}"
        );
    }

    fn w(err: f64, ml: f64, sd: f64, z: Option<f64>, accepted: bool) -> Scored {
        Scored {
            err_pct: err,
            ml_err_pct: ml,
            sd_pct: sd,
            z55: z,
            accepted,
        }
    }

    #[test]
    fn the_figures_are_over_the_accepted_estimates_paired_with_the_fit() {
        let v = [
            w(1.0, 0.5, 1.0, Some(1.0), true),
            w(-0.5, -0.5, 1.0, Some(0.25), true),
            w(50.0, 0.2, 1.0, Some(9.0), false),
        ];
        let s = ScoreOver::of(&v).unwrap();
        assert_eq!((s.windows, s.rejected, s.within_1), (3, 1, 1));
        assert!((s.err.mean - 0.25).abs() < 1e-15);
        assert!((s.mean_abs - 0.75).abs() < 1e-15);
        assert!((s.ml_mean_abs - 0.5).abs() < 1e-15);
        assert!((s.mse - 0.625).abs() < 1e-15);
        assert!((s.efficiency - 1.6).abs() < 1e-12);
        let z = s.z55.unwrap();
        assert_eq!((z.n, z.mean, z.median), (2, 0.625, 0.625));
        assert!(ScoreOver::of(&[]).is_none());
        assert!(ScoreOver::of(&[w(1.0, 1.0, 1.0, None, false)]).is_none());
        assert!(ScoreOver::of(&[w(1.0, 1.0, 1.0, None, true)])
            .unwrap()
            .z55
            .is_none());
    }

    /// The chi-square range against the exact quantiles (chi^2_20: 9.591 and 34.170).
    #[test]
    fn the_honest_range_is_the_chi_square_of_n_over_n() {
        let (lo, hi) = honest_mean_range(20).unwrap();
        assert!((lo - 9.591 / 20.0).abs() < 0.005, "{lo}");
        assert!((hi - 34.170 / 20.0).abs() < 0.005, "{hi}");
        let (lo, hi) = honest_mean_range(60).unwrap();
        assert!((lo - 40.482 / 60.0).abs() < 0.003 && (hi - 83.298 / 60.0).abs() < 0.003);
        // chi^2_5: 0.831 and 12.833; below 5 windows the approximation fails (n = 1 gave a
        // negative lower end): no range.
        let (lo, hi) = honest_mean_range(5).unwrap();
        assert!(
            (lo - 0.831 / 5.0).abs() < 0.01 && (hi - 12.833 / 5.0).abs() < 0.01,
            "{lo} {hi}"
        );
        assert_eq!(honest_mean_range(4), None);
        assert_eq!(honest_mean_range(1), None);
    }
}
