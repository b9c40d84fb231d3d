//! `[estimator]`: which filters (the thesis's EKFs or the exact filter), the d_s0 phase and its
//! stop rule, the thesis EKF's noise, the start, the plausibility gate, and where the
//! controller's states come from.

use crate::error::{Check, ScenarioError};
use crate::plant::{check_ds0, Load, PlantCfg};
use qc_stages::ekf::{EkfStart, EstimatorKind, NoiseForm, StopKind, MAX_STOP_WINDOW};
use qc_stages::params::{CarParams, DS0_UNLOADED};
use serde::{Deserialize, Serialize};

/// The sd rule's defaults (docs/model.md section 5.3): a relative sd of 1 %, held 50 ms.
pub const STOP_REL_SD: f64 = 0.01;
pub const STOP_HOLD: u32 = 50;
/// The exact filter's default RK4 sub-steps per tick (docs/model.md section 5.1).
pub const SUBSTEPS: u32 = 1;
/// The exact filter's default prior variance of x1..x4 at rest: sd 0.1 mm, 0.1 mm/s.
pub const P0_STATES: f64 = 1e-8;
/// The most sub-steps allowed (10 is the plant's own 0.1 ms step).
pub const MAX_SUBSTEPS: u32 = 100;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorCfg {
    /// The filters: "exact" (RK4 prediction of the plant's equations with the road's states,
    /// docs/model.md 5.1; the default: it measures best, 5.4) or "thesis" (the thesis's two
    /// EKFs, Euler prediction, bit for bit; scenarios/thesis/ names it).
    pub kind: EstimatorKind,
    /// Run the d_s0 estimation phase (passive) before the active phase.
    pub ds0_phase: bool,
    /// The d_s0 the controller assumes when there is no d_s0 phase (default: the true one).
    pub assumed_ds0: Option<f64>,
    /// Or the load it assumes (not both).
    pub assumed_load: Option<Load>,
    /// End of the d_s0 phase if the stop rule has not fired, s.
    pub max_time: f64,
    /// The thesis filter's process noise (the exact filter has none but the road's).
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
    /// The exact filter's prior variance of x1..x4 at the start, the car at rest at equilibrium
    /// (m^2, (m/s)^2; the thesis's filter starts them with p0).
    pub p0_states: f64,
    /// The rule that ends the d_s0 phase: "window" (the thesis's), "sd" or "none"; by default
    /// the kind's own ("window" for "thesis", "sd" for "exact").
    pub stop: Option<StopKind>,
    /// The window rule: collect while P55 < stop_p55, fire when stop_window consecutive
    /// estimates have a sample sd < stop_std (m).
    pub stop_p55: f64,
    pub stop_window: u32,
    pub stop_std: f64,
    /// The sd rule: fire when sqrt(P55) < stop_rel_sd |x5| on stop_hold consecutive ticks.
    pub stop_rel_sd: f64,
    pub stop_hold: u32,
    /// The exact filter's RK4 sub-steps per 1 ms tick.
    pub substeps: u32,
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
            kind: EstimatorKind::Exact,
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
            p0_states: P0_STATES,
            stop_p55: 1e-5,
            stop_window: 100,
            stop: None,
            stop_std: 1e-6,
            stop_rel_sd: STOP_REL_SD,
            stop_hold: STOP_HOLD,
            substeps: SUBSTEPS,
            ms_range: [600.0, 3000.0],
            fallback_ds0: DS0_UNLOADED,
            states: StateSource::Ekf,
        }
    }
}

impl EstimatorCfg {
    /// The phase's stop rule: `stop`, or the kind's own.
    pub fn stop_kind(&self) -> StopKind {
        self.stop.unwrap_or(match self.kind {
            EstimatorKind::Thesis => StopKind::Window,
            EstimatorKind::Exact => StopKind::Sd,
        })
    }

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
        ("estimator.p0_states", e.p0_states),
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
    chk.positive(&[("estimator.stop_rel_sd", e.stop_rel_sd)])?;
    if e.stop_hold == 0 {
        return chk.bad(
            "estimator.stop_hold",
            "must be at least 1 tick (got 0)".into(),
        );
    }
    if !(1..=MAX_SUBSTEPS).contains(&e.substeps) {
        return chk.bad(
            "estimator.substeps",
            format!("must be between 1 and {MAX_SUBSTEPS} (got {})", e.substeps),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::test_util::err;

    /// No `kind` is the exact filter with its sd rule (in the scenario and in the stage's
    /// config); `kind = "thesis"` brings the window rule unless `stop` says otherwise; every key
    /// survives the resolved TOML.
    #[test]
    fn the_kind_and_its_stop_rule_are_parsed_with_their_defaults() {
        let s = Scenario::from_toml_str("", "x.toml").unwrap();
        assert_eq!(s.estimator.kind, EstimatorKind::Exact);
        assert_eq!(s.estimator.stop_kind(), StopKind::Sd);
        let c = s.estimator_config();
        assert_eq!((c.kind, c.stop), (EstimatorKind::Exact, StopKind::Sd));
        let s = Scenario::from_toml_str("[estimator]\nkind = \"thesis\"\n", "x.toml").unwrap();
        assert_eq!(s.estimator.stop_kind(), StopKind::Window);
        let c = s.estimator_config();
        assert_eq!((c.kind, c.stop), (EstimatorKind::Thesis, StopKind::Window));
        let text = "[estimator]\nkind = \"exact\"\nstop = \"none\"\nstop_rel_sd = 0.02\nstop_hold = 7\nsubsteps = 4\np0_states = 1e-6\n";
        let s = Scenario::from_toml_str(text, "x.toml").unwrap();
        let back = Scenario::from_toml_str(&s.to_toml_string(), "r").unwrap();
        assert_eq!(back.estimator, s.estimator);
        let c = back.estimator_config();
        assert_eq!(
            (
                c.kind,
                c.stop,
                c.stop_rel_sd,
                c.stop_hold,
                c.substeps,
                c.p0_states
            ),
            (EstimatorKind::Exact, StopKind::None, 0.02, 7, 4, 1e-6)
        );
        let text = "[estimator]\nkind = \"thesis\"\nstop = \"sd\"\n";
        let s = Scenario::from_toml_str(text, "x.toml").unwrap();
        assert_eq!(s.estimator.stop_kind(), StopKind::Sd);
    }

    #[test]
    fn the_new_keys_are_validated() {
        for (set, key) in [
            ("estimator.kind=\"euler\"", "estimator.kind"),
            ("estimator.stop=\"never\"", "estimator.stop"),
            ("estimator.stop_rel_sd=0", "estimator.stop_rel_sd"),
            ("estimator.stop_rel_sd=nan", "estimator.stop_rel_sd"),
            ("estimator.stop_hold=0", "estimator.stop_hold"),
            ("estimator.substeps=0", "estimator.substeps"),
            ("estimator.substeps=101", "estimator.substeps"),
            ("estimator.p0_states=-1e-8", "estimator.p0_states"),
        ] {
            let e = err("", &[set]);
            assert_eq!(e.key, key, "{set}: {e}");
        }
    }
}
