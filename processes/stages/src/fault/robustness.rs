//! How a controller copes with a run's signal faults: metrics over the faults' window and after
//! it, each beside the same metric of the paired run (the same scenario and seed without the
//! faults), and the time the suspension takes to come back to the paired run's band.

use super::FaultPlan;
use crate::metrics::{max_abs, rms, wk_filtered};
use crate::types::TickRecord;
use serde::{Deserialize, Serialize};

/// The band around the paired run's suspension deflection that counts as recovered, mm: the
/// faulted run's deflection within 1 mm of the paired run's from some tick to the end.
pub const RECOVERY_BAND_MM: f64 = 1.0;

/// The robustness metrics (all keys start with `fault_`, `nofault_` or `after_`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Robustness {
    /// The faults' window: from the first fault's start to the last one's end, s.
    pub fault_window_s: f64,
    /// Peak |suspension deflection| over the window, mm; and in the paired run.
    pub fault_susp_defl_max_mm: f64,
    pub nofault_susp_defl_max_mm: f64,
    /// Fraction of the window's ticks with the force saturated; and in the paired run.
    pub fault_saturation_fraction: f64,
    pub nofault_saturation_fraction: f64,
    /// Wk-weighted RMS of the sprung acceleration over the window (the whole run filtered),
    /// m/s^2; and in the paired run.
    pub fault_accel_w_rms: f64,
    pub nofault_accel_w_rms: f64,
    /// RMS of the estimate's error of the suspension deflection (x2) over the window, mm.
    pub fault_est_err_x2_rms_mm: f64,
    pub nofault_est_err_x2_rms_mm: f64,
    /// After the window to the end: peak |suspension deflection|, mm, and the weighted RMS.
    pub after_susp_defl_max_mm: f64,
    pub after_accel_w_rms: f64,
    pub nofault_after_accel_w_rms: f64,
    /// Time from the window's end until the deflection stays within [`RECOVERY_BAND_MM`] of
    /// the paired run's to the end, s; 1 when it does by the end of the run, 0 when not (then
    /// the time is the rest of the run: the recovery did not happen within it).
    pub fault_recovery_s: f64,
    pub fault_recovered: f64,
}

/// The robustness of `faulted` (a run with the faults of `plan`) against `clean` (the same
/// scenario and seed without them). None when the plan has no faults or the runs do not share
/// the window (a run that ended before it).
pub fn robustness(
    faulted: &[TickRecord],
    clean: &[TickRecord],
    plan: &FaultPlan,
) -> Option<Robustness> {
    let from = plan.faults.iter().map(|f| f.from).min()? as usize;
    let to = plan.faults.iter().map(|f| f.to).max()? as usize;
    let n = faulted.len().min(clean.len());
    if to > n || from >= to {
        return None;
    }
    let fs = 1000.0;
    let defl = |r: &[TickRecord], a: usize, b: usize| {
        max_abs(&r[a..b].iter().map(|r| r.plant.x2).collect::<Vec<_>>()) * 1e3
    };
    let sat = |r: &[TickRecord]| {
        r[from..to].iter().filter(|r| r.cmd.saturated != 0).count() as f64 / (to - from) as f64
    };
    let aw = |r: &[TickRecord], a: usize, b: usize| {
        let w = wk_filtered(
            &r[..n].iter().map(|r| r.plant.acc_s).collect::<Vec<_>>(),
            fs,
        );
        rms(&w[a..b])
    };
    let est = |r: &[TickRecord]| {
        rms(&r[from..to]
            .iter()
            .map(|r| r.est.x2 - r.plant.x2)
            .collect::<Vec<_>>())
            * 1e3
    };
    let recovered_at = (to..n)
        .rev()
        .take_while(|&k| (faulted[k].plant.x2 - clean[k].plant.x2).abs() * 1e3 <= RECOVERY_BAND_MM)
        .last();
    let (recovery, recovered) = match recovered_at {
        Some(k) => ((k - to) as f64 * 1e-3, 1.0),
        None => ((n - to) as f64 * 1e-3, 0.0),
    };
    let after = |r: &[TickRecord]| if to < n { aw(r, to, n) } else { 0.0 };
    Some(Robustness {
        fault_window_s: (to - from) as f64 * 1e-3,
        fault_susp_defl_max_mm: defl(faulted, from, to),
        nofault_susp_defl_max_mm: defl(clean, from, to),
        fault_saturation_fraction: sat(faulted),
        nofault_saturation_fraction: sat(clean),
        fault_accel_w_rms: aw(faulted, from, to),
        nofault_accel_w_rms: aw(clean, from, to),
        fault_est_err_x2_rms_mm: est(faulted),
        nofault_est_err_x2_rms_mm: est(clean),
        after_susp_defl_max_mm: if to < n { defl(faulted, to, n) } else { 0.0 },
        after_accel_w_rms: after(faulted),
        nofault_after_accel_w_rms: after(clean),
        fault_recovery_s: recovery,
        fault_recovered: recovered,
    })
}
