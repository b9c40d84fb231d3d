//! `[plant]`: the car, and its load case (Table 6.1) or static deflection.

use crate::error::{Check, ScenarioError};
use qc_stages::params::{ds0_for_ms, CarParams, DS0_FULL, DS0_HALF, DS0_UNLOADED};
use serde::{Deserialize, Serialize};

/// Named load cases of Table 6.1.
/// The actuator's limit of Table 6.2, N (`plant.fa_max` and `controller.fa_max` by default).
pub const DEFAULT_FA_MAX: f64 = 2100.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Load {
    Unloaded,
    Half,
    Full,
}

impl Load {
    /// The static deflection of Table 6.1, for the thesis's (reference) spring.
    pub fn ds0(self) -> f64 {
        match self {
            Load::Unloaded => DS0_UNLOADED,
            Load::Half => DS0_HALF,
            Load::Full => DS0_FULL,
        }
    }

    /// The load's sprung mass, kg: ms(ds0) with the reference spring (eq 4.1). A load case is
    /// a mass; its d_s0 depends on the spring in force (see [`Load::ds0_for`]).
    pub fn ms(self) -> f64 {
        CarParams::default().ms(self.ds0())
    }

    /// The static deflection of this load on `car`: Table 6.1's value when `car` has the
    /// reference spring (bit for bit), else the d_s0 that gives the same sprung mass with `car`'s
    /// spring (e.g. the linear-spring variant, k2s = 0, keeps ms and deflects more).
    pub fn ds0_for(self, car: &CarParams) -> f64 {
        let reference = CarParams::default();
        if car.k1s == reference.k1s && car.k2s == reference.k2s {
            self.ds0()
        } else {
            ds0_for_ms(car, self.ms())
        }
    }
}

/// The car. The true static deflection is `ds0`, or `load`'s (not both).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantCfg {
    pub load: Option<Load>,
    pub ds0: Option<f64>,
    pub mu: f64,
    pub k1s: f64,
    pub k2s: f64,
    pub dcs: f64,
    pub cbar: f64,
    pub kt: f64,
    /// The actuator's limit, N: the plant applies at most this force either way, whatever the
    /// controller commands. Absent: `controller.fa_max` (the one key of earlier files), else
    /// 2100 N; resolved at parse ([`crate::Scenario::from_table`]), so a resolved scenario has it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fa_max: Option<f64>,
}

impl Default for PlantCfg {
    fn default() -> Self {
        let c = CarParams::default();
        PlantCfg {
            load: None,
            ds0: None,
            mu: c.mu,
            k1s: c.k1s,
            k2s: c.k2s,
            dcs: c.dcs,
            cbar: c.cbar,
            kt: c.kt,
            fa_max: None,
        }
    }
}

impl PlantCfg {
    pub fn car(&self) -> CarParams {
        CarParams {
            mu: self.mu,
            k1s: self.k1s,
            k2s: self.k2s,
            dcs: self.dcs,
            cbar: self.cbar,
            kt: self.kt,
        }
    }
    /// The true d_s0: `ds0` as given (for the spring in force), else the d_s0 of `load`'s
    /// sprung mass on this car's spring (default: unloaded).
    /// The actuator's limit, N (`plant.fa_max`, resolved).
    pub fn fa_max(&self) -> f64 {
        self.fa_max.unwrap_or(DEFAULT_FA_MAX)
    }

    pub fn ds0(&self) -> f64 {
        let car = self.car();
        self.ds0
            .unwrap_or_else(|| self.load.unwrap_or(Load::Unloaded).ds0_for(&car))
    }
}

/// `[plant]`: the car's parameters, one of `load` / `ds0`, and a d_s0 that gives a sprung mass.
/// The physical bounds of the plant's keys: (key, lowest, highest, why). Each spans the
/// quarter cars there are with a decade's margin either way (docs/scenarios.md, "Bounds").
pub const PLANT_BOUNDS: [(&str, f64, f64, &str); 6] = [
    (
        "plant.mu",
        1.0,
        1e3,
        "an unsprung mass, kg: a wheel of a car or a truck's half axle",
    ),
    ("plant.k1s", 1e3, 1e7, "a suspension spring's rate, N/m"),
    (
        "plant.k2s",
        0.0,
        1e8,
        "a progressive spring's cubic term, N/m^3",
    ),
    ("plant.dcs", 0.0, 1e6, "a damper's coefficient, N s/m"),
    ("plant.cbar", 1.0, 1e6, "a damper's coefficient, N s/m"),
    ("plant.kt", 1e4, 1e8, "a tyre's vertical stiffness, N/m"),
];

/// The bounds of the sprung mass that `plant.load` or `plant.ds0` gives, kg: a quarter of a
/// light car to a quarter of a heavy truck, with a decade's margin.
pub const MS_BOUNDS: (f64, f64) = (10.0, 1e5);

/// The bounds of the actuator's limit, N: an active suspension's actuator gives hundreds to
/// thousands of newtons; 1 MN is beyond any, and a limit of 0 is no actuator.
pub const FA_MAX_BOUNDS: (f64, f64) = (1e-3, 1e6);

pub(crate) fn validate_plant(p: &PlantCfg, chk: Check) -> Result<(), ScenarioError> {
    let v = [p.mu, p.k1s, p.k2s, p.dcs, p.cbar, p.kt];
    let bounds: Vec<_> = PLANT_BOUNDS
        .iter()
        .zip(v)
        .map(|(&(k, lo, hi, why), v)| (k, v, lo, hi, why))
        .collect();
    chk.within(&bounds)?;
    chk.within(&[(
        "plant.fa_max",
        p.fa_max(),
        FA_MAX_BOUNDS.0,
        FA_MAX_BOUNDS.1,
        "an actuator's force, N",
    )])?;
    if p.load.is_some() && p.ds0.is_some() {
        return chk.bad(
            "plant.ds0",
            "give either plant.load or plant.ds0, not both".into(),
        );
    }
    check_ds0(chk, "plant.ds0", &p.car(), p.ds0())?;
    let ms = p.car().ms(p.ds0());
    if !(MS_BOUNDS.0..=MS_BOUNDS.1).contains(&ms) {
        let key = if p.ds0.is_some() {
            "plant.ds0"
        } else {
            "plant.load"
        };
        return chk.bad(
            key,
            format!(
                "gives a sprung mass of {ms:e} kg on this spring, outside [{:e}, {:e}] kg (a quarter of a light car to a quarter of a heavy truck)",
                MS_BOUNDS.0, MS_BOUNDS.1
            ),
        );
    }
    Ok(())
}

/// `ds0` is a static deflection < 0 that gives a sprung mass > 0 on `car`'s spring.
pub(crate) fn check_ds0(
    chk: Check,
    key: &str,
    car: &CarParams,
    ds0: f64,
) -> Result<(), ScenarioError> {
    let ms = car.ms(ds0);
    if !(ds0.is_finite() && ds0 < 0.0 && ms.is_finite() && ms > 0.0) {
        return chk.bad(key, format!("must be a static deflection < 0 that gives a sprung mass > 0 (got ds0 = {ds0}, ms = {ms} kg)"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    /// A load case is a sprung mass: the linear-spring variant (k2s = 0) keeps ms and its d_s0
    /// follows from the linear spring; the reference spring keeps Table 6.1's d_s0 bit for bit.
    #[test]
    fn the_linear_spring_variant_keeps_the_sprung_mass() {
        for load in ["unloaded", "half", "full"] {
            let toml =
                format!("[plant]\nload = \"{load}\"\n[estimator]\nassumed_load = \"{load}\"");
            let nonlinear = Scenario::from_toml_with_sets(&toml, &[], "x").unwrap();
            let linear =
                Scenario::from_toml_with_sets(&toml, &["plant.k2s=0".into()], "x").unwrap();
            let ms_ref = nonlinear.plant.car().ms(nonlinear.plant.ds0());
            let ms_lin = linear.plant.car().ms(linear.plant.ds0());
            assert!(
                (ms_lin - ms_ref).abs() < 1e-9,
                "{load}: {ms_lin} vs {ms_ref}"
            );
            assert!(linear.plant.ds0() < nonlinear.plant.ds0(), "{load}");
            assert_eq!(linear.assumed_ds0(), linear.plant.ds0(), "{load}");
            assert_eq!(
                linear.plant_stage().ms().to_bits(),
                ms_lin.to_bits(),
                "{load}"
            );
        }
        let s = Scenario::from_toml_with_sets("", &[], "x").unwrap();
        assert_eq!(s.plant.ds0().to_bits(), DS0_UNLOADED.to_bits());
        let s = Scenario::from_toml_with_sets("[plant]\nload = \"full\"", &[], "x").unwrap();
        assert_eq!(s.plant.ds0().to_bits(), DS0_FULL.to_bits());
        // ms(unloaded) with the linear spring is 1241.96 kg, not the 1230.7 kg of
        // -k1s * (-0.15092) / g.
        let lin = Scenario::from_toml_with_sets("", &["plant.k2s=0".into()], "x").unwrap();
        assert!((lin.plant.car().ms(lin.plant.ds0()) - 1241.96).abs() < 0.01);
    }
}
