//! `[road]`: the road class, the vehicle speed and the road model.

use crate::error::{Check, ScenarioError};
use qc_stages::road::{RoadClass, RoadModel};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadCfg {
    pub class: RoadClass,
    /// Vehicle speed V, m/s.
    pub speed: f64,
    /// alpha, rad/m.
    pub alpha: f64,
    pub model: RoadModel,
}

impl Default for RoadCfg {
    fn default() -> Self {
        RoadCfg {
            class: RoadClass::B,
            speed: 20.0,
            alpha: 0.1101,
            model: RoadModel::Shaped,
        }
    }
}

/// `[road]`: speed and alpha > 0 (the class and model are checked by their types).
pub(crate) fn validate_road(r: &RoadCfg, chk: Check) -> Result<(), ScenarioError> {
    chk.positive(&[("road.speed", r.speed), ("road.alpha", r.alpha)])
}
