//! `[controller]`: the law (passive, OSMC, IOSMC, linear), its gains and the actuator's limit.

use crate::error::{Check, ScenarioError};
use qc_stages::design::DEFAULT_DELTA;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    Passive,
    Osmc,
    Iosmc,
    Linear,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerCfg {
    pub kind: ControllerKind,
    /// The law's saturation, N: what the controller believes its actuator gives. Absent:
    /// `plant.fa_max` (the actuator's limit), else 2100 N; resolved at parse.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fa_max: Option<f64>,
    pub osmc: OsmcCfg,
    pub iosmc: IosmcCfg,
    pub linear: LinearCfg,
}

impl Default for ControllerCfg {
    fn default() -> Self {
        ControllerCfg {
            kind: ControllerKind::Passive,
            fa_max: None,
            osmc: OsmcCfg::default(),
            iosmc: IosmcCfg::default(),
            linear: LinearCfg::default(),
        }
    }
}

/// `controller.kind = "linear"`: Fa = sat(-(k1 x1 + k2 x2 + k3 x3 + k4 x4)) on the estimated
/// states. The default is a skyhook damper on the sprung velocity, c = 2500 N s/m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinearCfg {
    pub k: [f64; 4],
}

impl ControllerCfg {
    /// The law's saturation, N (`controller.fa_max`, resolved).
    pub fn fa_max(&self) -> f64 {
        self.fa_max.unwrap_or(crate::plant::DEFAULT_FA_MAX)
    }
}

impl Default for LinearCfg {
    fn default() -> Self {
        LinearCfg {
            k: [0.0, 0.0, 0.0, 2500.0],
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OsmcCfg {
    #[serde(rename = "U")]
    pub u: f64,
    pub eps: f64,
    pub delta: [f64; 3],
}

impl Default for OsmcCfg {
    fn default() -> Self {
        OsmcCfg {
            u: 50.0,
            eps: 1.0 / 3.0,
            delta: DEFAULT_DELTA,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IosmcCfg {
    pub lambda_a: f64,
    pub a: f64,
    pub b: f64,
    #[serde(rename = "G")]
    pub g: [f64; 5],
}

impl Default for IosmcCfg {
    fn default() -> Self {
        IosmcCfg {
            lambda_a: 1.0,
            a: 1.0,
            b: 0.001,
            g: [-11_371_139.0, -52_782.0, 82_786.0, -63_479.0, -47_881.0],
        }
    }
}

/// `[controller]`: the limit and every gain (of every law, used or not) finite, the limit and
/// the OSMC ones positive. (That OSMC has a sliding surface needs the plant and the estimator:
/// a check across sections, in `validate.rs`.)
pub(crate) fn validate_controller(c: &ControllerCfg, chk: Check) -> Result<(), ScenarioError> {
    let (lo, hi) = crate::plant::FA_MAX_BOUNDS;
    chk.within(&[(
        "controller.fa_max",
        c.fa_max(),
        lo,
        hi,
        "an actuator's force, N",
    )])?;
    chk.positive(&[
        ("controller.osmc.U", c.osmc.u),
        ("controller.osmc.eps", c.osmc.eps),
        ("controller.osmc.delta[0]", c.osmc.delta[0]),
        ("controller.osmc.delta[1]", c.osmc.delta[1]),
        ("controller.osmc.delta[2]", c.osmc.delta[2]),
    ])?;
    chk.finite(&[
        ("controller.iosmc.lambda_a", c.iosmc.lambda_a),
        ("controller.iosmc.a", c.iosmc.a),
        ("controller.iosmc.b", c.iosmc.b),
    ])?;
    chk.finite_elements("controller.linear.k", &c.linear.k)?;
    chk.finite_elements("controller.iosmc.G", &c.iosmc.g)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::test_util::err;
    use qc_stages::controller::{Law, LinearParams};

    #[test]
    fn linear_controller_is_parsed_and_its_gains_validated() {
        let s = Scenario::from_toml_str(
            "[controller]\nkind = \"linear\"\n[controller.linear]\nk = [1.0, -2.0, 3.5, 4000.0]\n",
            "x.toml",
        )
        .unwrap();
        assert_eq!(s.controller.kind, ControllerKind::Linear);
        assert_eq!(
            s.law(),
            Law::Linear(LinearParams {
                k: [1.0, -2.0, 3.5, 4000.0]
            })
        );
        // The resolved TOML (what a stage process reads) keeps the gains.
        let back = Scenario::from_toml_str(&s.to_toml_string(), "r").unwrap();
        assert_eq!(back.controller.linear.k, [1.0, -2.0, 3.5, 4000.0]);
        let e = err("[controller.linear]\nk = [0.0, nan, 0.0, 1.0]\n", &[]);
        assert_eq!(e.key, "controller.linear.k[1]", "{e}");
        let e = err("[controller.linear]\nk = [0.0, 1.0]\n", &[]);
        assert!(e.key.starts_with("controller.linear.k"), "{e}");
        let e = err("[controller.linear]\ngain = 1.0\n", &[]);
        assert_eq!(e.key, "controller.linear.gain", "{e}");
    }
}
