//! The metrics of docs/model.md section 8, computed from the logged 1 kHz records alone (so that a run,
//! `bench score RUN.mcap` and a replay give the same bits).

use crate::divergence::{first_non_finite, Divergence};
use crate::metrics::{comfort_class, max_abs, rms, wk_rms_psd, wk_rms_time};
use crate::params::CarParams;
use crate::types::{Ds0Stop, TickRecord};
use serde::{Deserialize, Serialize};

/// Sampling rate of the records, Hz.
pub const FS_HZ: f64 = 1000.0;

/// A run's metrics. Field names are the JSON keys of `bench run --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// ISO 2631 Wk-weighted RMS of the true sprung acceleration, PSD method, m/s^2.
    pub accel_iso_rms_psd: f64,
    /// The same by the time-domain filter, m/s^2.
    pub accel_iso_rms_time: f64,
    /// Unweighted RMS of the true sprung acceleration, m/s^2.
    pub accel_rms: f64,
    /// Comfort class of table 6.7 (from the PSD value).
    pub comfort: String,
    pub susp_defl_rms_mm: f64,
    pub susp_defl_max_mm: f64,
    pub tyre_defl_rms_mm: f64,
    pub tyre_defl_max_mm: f64,
    /// RMS of the commanded force after saturation, N.
    pub force_rms_n: f64,
    /// Fraction of active ticks with the force saturated.
    pub saturation_fraction: f64,
    /// max |E x_hat| over the active phase (OSMC; 0 otherwise).
    pub ex_abs_max: f64,
    /// Ticks in the run and in its active phase, and the first active tick.
    pub ticks: u64,
    pub active_ticks: u64,
    pub active_start_tick: u64,
    /// The d_s0 the controller used.
    pub ds0_used: f64,
    /// d_s0 phase (only when it ran): estimate, its error against the true d_s0 in %,
    /// the phase's length N tau in s, and how it ended ("rule", "max_time", "rejected").
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub ds0_estimate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub ds0_error_pct: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub ds0_stop_time_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub ds0_stop: Option<String>,
}

/// Why records have no metrics: a value in them is not a number (a metric over it would be
/// one only by accident: an RMS that skips it, a maximum that ignores it).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("no metrics over a non-finite signal: {0}")]
pub struct NonFiniteSignal(pub Divergence);

/// Computes the metrics of a run's records. `true_ds0` is the plant's d_s0 (for the error).
/// Records holding a value that is not finite have no metrics: the error names the first one
/// (tick, the stage whose output it is, the field).
pub fn score(
    records: &[TickRecord],
    true_ds0: f64,
    car: &CarParams,
) -> Result<RunMetrics, NonFiniteSignal> {
    if let Some(d) = first_non_finite(records) {
        return Err(NonFiniteSignal(d));
    }
    Ok(score_finite(records, true_ds0, car))
}

/// [`score`] of records known to be finite.
fn score_finite(records: &[TickRecord], true_ds0: f64, _car: &CarParams) -> RunMetrics {
    let start = records
        .iter()
        .position(|r| r.cmd.active != 0)
        .unwrap_or(records.len());
    let active = &records[start..];
    let acc_all: Vec<f64> = records.iter().map(|r| r.plant.acc_s).collect();
    let acc = &acc_all[start..];
    let x2: Vec<f64> = active.iter().map(|r| r.plant.x2 * 1000.0).collect();
    let x1: Vec<f64> = active.iter().map(|r| r.plant.x1 * 1000.0).collect();
    let fa: Vec<f64> = active.iter().map(|r| r.cmd.fa).collect();
    let sat = active.iter().filter(|r| r.cmd.saturated != 0).count();
    let n = active.len().max(1) as f64;
    let psd = wk_rms_psd(acc, FS_HZ);
    let phase_end = records[..start]
        .iter()
        .rposition(|r| r.est.stop != Ds0Stop::Running as u32);
    let (mut ds0_estimate, mut ds0_error_pct, mut ds0_stop_time_s, mut ds0_stop) =
        (None, None, None, None);
    if let Some(i) = phase_end {
        let r = &records[i];
        ds0_estimate = Some(r.est.ds0);
        ds0_error_pct = Some((r.est.ds0 - true_ds0) / true_ds0.abs() * 100.0);
        ds0_stop_time_s = Some((r.k + 1) as f64 / FS_HZ);
        ds0_stop = Some(
            Ds0Stop::from_u32(r.est.stop)
                .map(Ds0Stop::as_str)
                .unwrap_or("unknown")
                .to_string(),
        );
    }
    RunMetrics {
        accel_iso_rms_psd: psd,
        accel_iso_rms_time: wk_rms_time(&acc_all, start, FS_HZ),
        accel_rms: rms(acc),
        comfort: comfort_class(psd).to_string(),
        susp_defl_rms_mm: rms(&x2),
        susp_defl_max_mm: max_abs(&x2),
        tyre_defl_rms_mm: rms(&x1),
        tyre_defl_max_mm: max_abs(&x1),
        force_rms_n: rms(&fa),
        saturation_fraction: sat as f64 / n,
        ex_abs_max: active.iter().map(|r| r.cmd.ex_abs).fold(0.0, f64::max),
        ticks: records.len() as u64,
        active_ticks: active.len() as u64,
        active_start_tick: start as u64,
        ds0_used: active.first().map(|r| r.est.ds0).unwrap_or(f64::NAN),
        ds0_estimate,
        ds0_error_pct,
        ds0_stop_time_s,
        ds0_stop,
    }
}
