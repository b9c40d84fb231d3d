//! The metrics of docs/model.md section 8, computed from the logged 1 kHz records alone (so that a run,
//! `bench score RUN.mcap` and a replay give the same bits).

use crate::divergence::{first_non_finite, Divergence};
use crate::metrics::{
    aw_methods_tolerance, comfort_class, max_abs, rms, wk_rms_psd, wk_rms_time, MIN_SCORED_TICKS,
    WK_F5_HZ,
};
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
    /// RMS of the force the actuator applies (the requested force within `fa_max`), N.
    pub force_rms_n: f64,
    /// Fraction of active ticks with the force saturated (computed by the bench: the
    /// requested force, or the controller's force before saturation, beyond `fa_max`).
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

/// Below this absolute difference (m/s^2) the two a_w agree whatever their ratio: rounding on
/// a car at rest (a flat road), eight orders of magnitude below the threshold of perception
/// (about 0.01 m/s^2).
pub const AW_ATOL: f64 = 1e-10;

/// What the scoring needs to know of the run besides its records.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreSpec {
    /// The plant's d_s0 (for the d_s0 error), m.
    pub true_ds0: f64,
    /// The actuator's limit (the plant's `fa_max`), N: a tick is saturated when the force the
    /// controller requested, or its own force before saturation, is beyond it.
    pub fa_max: f64,
    /// The active ticks the scenario asks for (its `duration`): a complete run's active window
    /// has exactly these. `None` scores the ticks a log holds (an incomplete run's, `--partial`).
    pub active_ticks: Option<u64>,
}

/// Why records have no metrics. Each is a run whose metrics would be numbers only by
/// accident: a value that is not a number (an RMS that skips it), a ride that never happened
/// (no active window, or a shorter one than the scenario's), a window the PSD cannot resolve,
/// or the two a_w methods disagreeing beyond what their difference explains.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ScoreError {
    #[error("no metrics over a non-finite signal: {0}")]
    NonFinite(Divergence),
    #[error(
        "no metrics: the scored window (the active phase) has {active} ticks, the scenario's \
         duration asks for {expected} (the controller never reported `active`, or only for \
         part of the run): not a ride of the scenario's length"
    )]
    WindowShort { active: u64, expected: u64 },
    #[error(
        "no metrics: the scored window (the active phase) has {active} ticks ({:.3} s), too short \
         for the PSD's resolution (at least {min} ticks: the periodogram's first bin 1/T must \
         lie below Wk's upward step at {f5} Hz)",
        *.active as f64 / FS_HZ,
        f5 = WK_F5_HZ
    )]
    WindowTooShort { active: u64, min: u64 },
    #[error(
        "no metrics: the two a_w methods disagree, PSD {psd:.6e} against time filter \
         {time:.6e} m/s^2 (ratio {ratio:.6}), beyond the {tol:.4} (relative) that the methods' \
         difference explains over {active} ticks (docs/model.md section 8)",
        ratio = .psd / .time
    )]
    MethodsDisagree {
        psd: f64,
        time: f64,
        tol: f64,
        active: u64,
    },
}

/// Computes the metrics of a run's records. Records holding a value that is not finite have no
/// metrics: the error names the first one (tick, the stage whose output it is, the field).
/// Neither has a window shorter than the scenario asks for ([`ScoreSpec::active_ticks`]) or than
/// the PSD resolves ([`MIN_SCORED_TICKS`]), nor one whose two a_w differ beyond
/// [`aw_methods_tolerance`].
pub fn score(records: &[TickRecord], spec: &ScoreSpec) -> Result<RunMetrics, ScoreError> {
    if let Some(d) = first_non_finite(records) {
        return Err(ScoreError::NonFinite(d));
    }
    let m = score_finite(records, spec);
    if let Some(expected) = spec.active_ticks {
        if m.active_ticks != expected {
            return Err(ScoreError::WindowShort {
                active: m.active_ticks,
                expected,
            });
        }
    }
    if m.active_ticks < MIN_SCORED_TICKS {
        return Err(ScoreError::WindowTooShort {
            active: m.active_ticks,
            min: MIN_SCORED_TICKS,
        });
    }
    let tol = aw_methods_tolerance(m.active_ticks as usize);
    let (psd, time) = (m.accel_iso_rms_psd, m.accel_iso_rms_time);
    if (psd - time).abs() > tol * psd.max(time) + AW_ATOL {
        return Err(ScoreError::MethodsDisagree {
            psd,
            time,
            tol,
            active: m.active_ticks,
        });
    }
    Ok(m)
}

/// [`score`] of records known to be finite, without the window's checks.
fn score_finite(records: &[TickRecord], spec: &ScoreSpec) -> RunMetrics {
    let true_ds0 = spec.true_ds0;
    let start = records
        .iter()
        .position(|r| r.cmd.active != 0)
        .unwrap_or(records.len());
    let active = &records[start..];
    let acc_all: Vec<f64> = records.iter().map(|r| r.plant.acc_s).collect();
    let acc = &acc_all[start..];
    let x2: Vec<f64> = active.iter().map(|r| r.plant.x2 * 1000.0).collect();
    let x1: Vec<f64> = active.iter().map(|r| r.plant.x1 * 1000.0).collect();
    // The force the actuator applies for command k: the requested force within its limit (the
    // plant's clamp, so the built-in laws' already saturated forces keep their bits).
    let fa_max = spec.fa_max;
    let fa: Vec<f64> = active
        .iter()
        .map(|r| r.cmd.fa.clamp(-fa_max, fa_max))
        .collect();
    // Saturated: the requested force beyond the limit, or the controller's own force before
    // its saturation beyond it (the built-in laws' flag); the controller's word is not taken.
    let sat = active
        .iter()
        .filter(|r| r.cmd.fa.abs() > fa_max || r.cmd.fa_raw.abs() > fa_max)
        .count();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::{Command, PlantSample};

    /// `n` ticks of a 1.3 Hz and a 9 Hz sine (a body and a wheel), the last `active` of them
    /// active, with the force `fa` (flagged `saturated = 0`, as an external controller may say).
    fn records(n: usize, active: usize, fa: f64) -> Vec<TickRecord> {
        (0..n)
            .map(|k| {
                let t = k as f64 / FS_HZ;
                let acc = (2.0 * std::f64::consts::PI * 1.3 * t).sin()
                    + 0.3 * (2.0 * std::f64::consts::PI * 9.0 * t).sin();
                let on = k >= n - active;
                TickRecord {
                    k: k as u64,
                    plant: PlantSample {
                        acc_s: acc,
                        ..PlantSample::default()
                    },
                    cmd: Command {
                        fa: if on { fa } else { 0.0 },
                        fa_raw: if on { fa } else { 0.0 },
                        active: u32::from(on),
                        ..Command::default()
                    },
                    ..TickRecord::default()
                }
            })
            .collect()
    }

    fn spec(active_ticks: Option<u64>) -> ScoreSpec {
        ScoreSpec {
            true_ds0: -0.15092,
            fa_max: 2100.0,
            active_ticks,
        }
    }

    #[test]
    fn a_ride_that_never_happened_has_no_metrics() {
        // Never active: no window (it scored 0 everywhere and "Not uncomfortable").
        let e = score(&records(10_000, 0, 0.0), &spec(Some(10_000))).unwrap_err();
        assert_eq!(
            e,
            ScoreError::WindowShort {
                active: 0,
                expected: 10_000
            }
        );
        // Active for the last 2 ticks only.
        let e = score(&records(10_000, 2, 0.0), &spec(Some(10_000))).unwrap_err();
        assert!(e.to_string().contains("has 2 ticks"), "{e}");
        // Scored as the ticks a log holds (--partial), 2 ticks are still too few for the PSD.
        let e = score(&records(10_000, 2, 0.0), &spec(None)).unwrap_err();
        assert_eq!(
            e,
            ScoreError::WindowTooShort {
                active: 2,
                min: MIN_SCORED_TICKS
            }
        );
        let e = score(&records(10_000, 421, 0.0), &spec(None)).unwrap_err();
        assert!(
            matches!(e, ScoreError::WindowTooShort { active: 421, .. }),
            "{e}"
        );
        // The whole window, long enough: metrics.
        let m = score(&records(10_000, 10_000, 0.0), &spec(Some(10_000))).unwrap();
        assert_eq!(m.active_ticks, 10_000);
        score(&records(10_000, 422, 0.0), &spec(None)).unwrap();
    }

    #[test]
    fn the_two_a_w_methods_must_agree_within_what_their_difference_explains() {
        // A ride whose sprung acceleration stops at the switch-on: the time filter's output in
        // the window is the free response of what came before, the PSD of the window is 0.
        let mut r = records(3000, 1000, 0.0);
        for x in &mut r[2000..] {
            x.plant.acc_s = 0.0;
        }
        for x in &mut r[..2000] {
            x.plant.acc_s *= 100.0;
        }
        let e = score(&r, &spec(Some(1000))).unwrap_err();
        let ScoreError::MethodsDisagree { psd, time, tol, .. } = e else {
            panic!("{e}")
        };
        assert!(psd < 1e-12 && time > 0.1 && tol < 1.0, "{e}");
        // A car at rest on a flat road: both 0, they agree.
        let mut z = records(1000, 1000, 0.0);
        z.iter_mut().for_each(|x| x.plant.acc_s = 0.0);
        let m = score(&z, &spec(Some(1000))).unwrap();
        assert_eq!((m.accel_iso_rms_psd, m.accel_iso_rms_time), (0.0, 0.0));
    }

    #[test]
    fn the_bench_computes_the_saturation_and_the_applied_force() {
        // A controller that requests 60 kN and says it is not saturated.
        let m = score(&records(1000, 1000, 60_000.0), &spec(Some(1000))).unwrap();
        assert_eq!(m.force_rms_n, 2100.0);
        assert_eq!(m.saturation_fraction, 1.0);
        // Within the limit: the force as requested, not saturated.
        let m = score(&records(1000, 1000, -1500.0), &spec(Some(1000))).unwrap();
        assert_eq!((m.force_rms_n, m.saturation_fraction), (1500.0, 0.0));
        // A built-in law: fa clamped, fa_raw beyond the limit: saturated, as its flag says.
        let mut r = records(1000, 1000, 2100.0);
        r.iter_mut().for_each(|x| x.cmd.fa_raw = 2500.0);
        let m = score(&r, &spec(Some(1000))).unwrap();
        assert_eq!((m.force_rms_n, m.saturation_fraction), (2100.0, 1.0));
    }
}
