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

/// `[sensor]`: both variances > 0.
pub(crate) fn validate_sensor(s: &SensorCfg, chk: Check) -> Result<(), ScenarioError> {
    chk.positive(&[("sensor.r1", s.r1), ("sensor.r2", s.r2)])
}
