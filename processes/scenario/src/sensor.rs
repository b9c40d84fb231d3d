//! `[sensor]`: the accelerometers' noise.

use crate::error::{Check, ScenarioError};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorCfg {
    /// Unsprung / sprung accelerometer noise variance, (m/s^2)^2.
    pub r1: f64,
    pub r2: f64,
}

impl Default for SensorCfg {
    fn default() -> Self {
        SensorCfg { r1: 0.1, r2: 0.01 }
    }
}

/// The bounds of an accelerometer's noise variance, (m/s^2)^2: from (1e-6 m/s^2)^2, below any
/// accelerometer's noise floor, to (100 m/s^2)^2, a noise of ten g that buries every signal of
/// a car on a road.
pub const NOISE_VAR_BOUNDS: (f64, f64) = (1e-12, 1e4);

/// `[sensor]`: both variances within [`NOISE_VAR_BOUNDS`].
pub(crate) fn validate_sensor(s: &SensorCfg, chk: Check) -> Result<(), ScenarioError> {
    let (lo, hi) = NOISE_VAR_BOUNDS;
    let why = "an accelerometer's noise variance, (m/s^2)^2";
    chk.within(&[
        ("sensor.r1", s.r1, lo, hi, why),
        ("sensor.r2", s.r2, lo, hi, why),
    ])
}
