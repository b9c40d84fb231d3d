//! `[estimator]`: the d_s0 phase and its stop rule, the EKF's noise and start, the plausibility
//! gate, and where the controller's states come from.

use crate::error::{Check, ScenarioError};
use crate::plant::{check_ds0, Load, PlantCfg};
use qc_stages::ekf::{EkfStart, NoiseForm, MAX_STOP_WINDOW};
use qc_stages::params::{CarParams, DS0_UNLOADED};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorCfg {
    /// Run the d_s0 estimation phase (passive) before the active phase.
    pub ds0_phase: bool,
    /// The d_s0 the controller assumes when there is no d_s0 phase (default: the true one).
    pub assumed_ds0: Option<f64>,
    /// Or the load it assumes (not both).
    pub assumed_load: Option<Load>,
    /// End of the d_s0 phase if the stop rule has not fired, s.
    pub max_time: f64,
    pub q1: f64,
    pub q5: f64,
    /// The measurement noise variances the EKF assumes for y1 and y2, (m/s^2)^2 (default: the
    /// sensor's own `sensor.r1`/`sensor.r2`; a calibration knob for `bench tune`).
    pub r1: Option<f64>,
    pub r2: Option<f64>,
    pub noise_form: NoiseForm,
    pub start: EkfStart,
    /// Initial d_s0 guess and initial covariance P0 = p0 I.
    pub x5_0: f64,
    pub p0: f64,
    pub stop_p55: f64,
    pub stop_window: u32,
    pub stop_std: f64,
    /// Plausible sprung masses, kg.
    pub ms_range: [f64; 2],
    pub fallback_ds0: f64,
    /// Which x1..x4 the controller gets: the EKF's estimates (default) or the plant's true
    /// states (a diagnostic, in-process only: it separates the estimator's share of a result
    /// from the controller's).
    pub states: StateSource,
}

/// Where the controller's states come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StateSource {
    /// The estimator's x1..x4 (the bench's model).
    #[default]
    Ekf,
    /// The plant's true x1..x4 of the same tick replace the estimate's (in-process runs only;
    /// d_s0 and the phase's outputs stay the estimator's).
    Plant,
}

impl Default for EstimatorCfg {
    fn default() -> Self {
        EstimatorCfg {
            ds0_phase: false,
            assumed_ds0: None,
            assumed_load: None,
            max_time: 5.0,
            q1: 9e-4,
            q5: 1e-8,
            r1: None,
            r2: None,
            noise_form: NoiseForm::Tau2,
            start: EkfStart::Handover,
            x5_0: -0.2,
            p0: 0.01,
            stop_p55: 1e-5,
            stop_window: 100,
            stop_std: 1e-6,
            ms_range: [600.0, 3000.0],
            fallback_ds0: DS0_UNLOADED,
            states: StateSource::Ekf,
        }
    }
}

impl EstimatorCfg {
    /// The d_s0 assumed without a d_s0 phase, if given: `assumed_ds0`, or `assumed_load`'s on
    /// `car`.
    pub(crate) fn assumed_ds0_for(&self, car: &CarParams) -> Option<f64> {
        self.assumed_ds0
            .or(self.assumed_load.map(|l| l.ds0_for(car)))
    }
}

/// `[estimator]`: the noise, covariance and stop-rule values, the phase's length (whole ms),
/// one of `assumed_load` / `assumed_ds0`, d_s0 values that give a sprung mass on `plant`'s
/// spring, the mass range and the stop window.
pub(crate) fn validate_estimator(
    e: &EstimatorCfg,
    plant: &PlantCfg,
    chk: Check,
) -> Result<(), ScenarioError> {
    chk.positive(&[
        ("estimator.max_time", e.max_time),
        ("estimator.p0", e.p0),
        ("estimator.stop_p55", e.stop_p55),
        ("estimator.stop_std", e.stop_std),
    ])?;
    chk.non_negative(&[("estimator.q1", e.q1), ("estimator.q5", e.q5)])?;
    for (key, r) in [("estimator.r1", e.r1), ("estimator.r2", e.r2)] {
        if let Some(r) = r {
            chk.positive(&[(key, r)])?;
        }
    }
    chk.finite(&[
        ("estimator.x5_0", e.x5_0),
        ("estimator.fallback_ds0", e.fallback_ds0),
    ])?;
    chk.whole_ms("estimator.max_time", e.max_time)?;
    if e.assumed_load.is_some() && e.assumed_ds0.is_some() {
        return chk.bad(
            "estimator.assumed_ds0",
            "give either estimator.assumed_load or estimator.assumed_ds0, not both".into(),
        );
    }
    let car = plant.car();
    if let Some(ds0) = e.assumed_ds0_for(&car) {
        check_ds0(chk, "estimator.assumed_ds0", &car, ds0)?;
    }
    check_ds0(chk, "estimator.fallback_ds0", &car, e.fallback_ds0)?;
    let [lo, hi] = e.ms_range;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi) {
        return chk.bad(
            "estimator.ms_range",
            format!("must be [min, max] with 0 < min < max (got [{lo}, {hi}])"),
        );
    }
    let w = e.stop_window as usize;
    if !(2..=MAX_STOP_WINDOW).contains(&w) {
        return chk.bad(
            "estimator.stop_window",
            format!("must be between 2 and {MAX_STOP_WINDOW} (got {w})"),
        );
    }
    Ok(())
}
