//! The estimator stage (docs/model.md sections 5-6): in the passive phase a filter that estimates
//! d_s0, ended by a stop rule (`stop.rs`), then a filter of x1..x4 for the controller. Two kinds
//! (`estimator.kind`): the thesis's two EKFs with their Euler prediction (`thesis.rs`), and the
//! exact filter (`exact.rs`): the plant's own equations integrated by RK4, the road's states in
//! the filter, d_s0 a constant.

pub mod exact;
pub mod stop;
mod thesis;

pub use stop::{SdRule, StopKind, StopRule, Stopper, MAX_STOP_WINDOW};

use crate::params::{CarParams, TAU};
use crate::road::RoadParams;
use crate::types::{Ds0Stop, Estimate, Measurement, Stage, Tick};
use exact::ExactEstimator;
use thesis::ThesisEstimator;

/// Which filters the estimator runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// The thesis's EKFs: Euler prediction, the road velocity as process noise.
    Thesis,
    /// The exact filter: RK4 prediction of the plant's equations with the road's states (the
    /// scenario's default).
    Exact,
}

/// How the road-velocity (and d_s0) process noise enters the discrete model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseForm {
    /// W Q W^T = diag(tau^2 Q1, .., tau^2 Q5): the thesis's choice (default).
    Tau2,
    /// tau Q.
    Tau,
    /// Q as it is.
    Unit,
}

impl NoiseForm {
    pub fn scale(self) -> f64 {
        match self {
            NoiseForm::Tau2 => TAU * TAU,
            NoiseForm::Tau => TAU,
            NoiseForm::Unit => 1.0,
        }
    }
}

/// How the state filter starts after a d_s0 phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EkfStart {
    /// From the phase filter's last x1..x4 and the matching block of P.
    Handover,
    /// x0 = 0, P0 = p0 I (the thesis).
    Reset,
}

/// The estimator's settings (all from the scenario).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    pub kind: EstimatorKind,
    pub car: CarParams,
    /// The road whose statistics the exact filter knows (never its realisation).
    pub road: RoadParams,
    pub r1: f64,
    pub r2: f64,
    /// The thesis filter's process noise.
    pub q1: f64,
    pub q5: f64,
    pub noise_form: NoiseForm,
    /// Run the d_s0 phase first; otherwise `assumed_ds0` is used from tick 0.
    pub ds0_phase: bool,
    pub assumed_ds0: f64,
    /// Ticks after which the d_s0 phase ends if the rule has not fired.
    pub max_ticks: u64,
    pub start: EkfStart,
    pub x5_0: f64,
    pub p0: f64,
    /// The exact filter's prior variance of x1..x4 at the run's start (the car at rest at
    /// equilibrium); the thesis's filter starts every state with p0.
    pub p0_states: f64,
    /// The rule that ends the phase.
    pub stop: StopKind,
    /// Window rule: collect while P55 < stop_p55; fire when `stop_window` consecutive collected
    /// estimates have a sample standard deviation < stop_std.
    pub stop_p55: f64,
    pub stop_window: usize,
    pub stop_std: f64,
    /// Sd rule: fire when sqrt(P55) < stop_rel_sd |x5| on `stop_hold` consecutive ticks.
    pub stop_rel_sd: f64,
    pub stop_hold: u32,
    /// The exact filter's RK4 sub-steps per tick.
    pub substeps: u32,
    /// Plausibility of the estimate: ms(d_s0) within [ms_min, ms_max], else fallback.
    pub ms_min: f64,
    pub ms_max: f64,
    pub fallback_ds0: f64,
}

impl EstimatorConfig {
    /// The phase's stop rule, fresh.
    pub fn stopper(&self) -> Stopper {
        match self.stop {
            StopKind::Window => Stopper::Window(StopRule::new(
                self.stop_p55,
                self.stop_window,
                self.stop_std,
            )),
            StopKind::Sd => Stopper::Sd(SdRule::new(self.stop_rel_sd, self.stop_hold)),
            StopKind::None => Stopper::None,
        }
    }
}

/// How the d_s0 phase ends, given its last estimate: (how, the d_s0 the controller gets). The
/// estimate is used if it is finite and its ms lies in [ms_min, ms_max]; otherwise it is
/// rejected for the fallback.
fn end_phase(cfg: &EstimatorConfig, ds0: f64, fired: bool) -> (Ds0Stop, f64) {
    let ms = cfg.car.ms(ds0);
    if !(ds0.is_finite() && ms >= cfg.ms_min && ms <= cfg.ms_max) {
        return (Ds0Stop::Rejected, cfg.fallback_ds0);
    }
    let stop = if fired {
        Ds0Stop::Rule
    } else {
        Ds0Stop::MaxTime
    };
    (stop, ds0)
}

/// The estimator stage. Input of tick k: measurement k (with Fa_{k-1}); output: estimate k.
#[derive(Debug, Clone)]
pub struct Estimator(Filters);

// Each kind carries its stop rule's ring inline; the estimator lives in its stage for the whole
// run and is never moved on the hot path, so boxing a kind would only add an indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
enum Filters {
    Thesis(ThesisEstimator),
    Exact(ExactEstimator),
}

impl Estimator {
    pub fn new(cfg: EstimatorConfig) -> Self {
        Estimator(match cfg.kind {
            EstimatorKind::Thesis => Filters::Thesis(ThesisEstimator::new(cfg)),
            EstimatorKind::Exact => Filters::Exact(ExactEstimator::new(cfg)),
        })
    }
}

impl Stage for Estimator {
    type Input = Measurement;
    type Output = Estimate;
    fn step(&mut self, k: Tick, m: &Measurement) -> Estimate {
        match &mut self.0 {
            Filters::Thesis(f) => f.step(k, m),
            Filters::Exact(f) => f.step(k, m),
        }
    }
}
