//! The whole scenario: its top-level keys, its sections and the tick counts that follow from it.
//! Its validation ([`Scenario::validate`]) is in `validate.rs`.

use crate::controller::ControllerCfg;
use crate::error::ScenarioError;
use crate::estimator::EstimatorCfg;
use crate::faults::SignalFaultCfg;
use crate::plant::PlantCfg;
use crate::road::RoadCfg;
use crate::sensor::SensorCfg;
use crate::stages::{FaultCfg, StageOverrides};
use crate::sweep::{Band, SweepCfg};
use qc_stages::params::TAU_NS;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Short name (defaults to the file's stem where the caller sets it).
    pub name: String,
    /// What the scenario reproduces.
    pub description: String,
    /// Scenario seed: every random stream derives from it.
    pub seed: u64,
    /// Active-phase length, s (a whole number of milliseconds).
    pub duration: f64,
    pub plant: PlantCfg,
    pub road: RoadCfg,
    pub sensor: SensorCfg,
    pub estimator: EstimatorCfg,
    pub controller: ControllerCfg,
    pub stages: StageOverrides,
    /// Regression sweeps: seeds and parameters over lists (used by `bench regress`).
    pub sweep: SweepCfg,
    /// Expected bands of the metrics (checked by `bench regress`).
    pub bands: Vec<Band>,
    /// A deliberate stage fault (multi-process runs): the bench must catch it.
    pub fault: Option<FaultCfg>,
    /// Signal faults on the wire between stages (`[[faults]]`, docs/faults.md).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<SignalFaultCfg>,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            name: String::new(),
            description: String::new(),
            seed: 1,
            duration: 10.0,
            plant: PlantCfg::default(),
            road: RoadCfg::default(),
            sensor: SensorCfg::default(),
            estimator: EstimatorCfg::default(),
            controller: ControllerCfg::default(),
            stages: StageOverrides::default(),
            sweep: SweepCfg::default(),
            bands: Vec::new(),
            fault: None,
            faults: Vec::new(),
        }
    }
}

impl Scenario {
    /// The signal faults of `[[faults]]`, with the seed of their noise streams.
    pub fn fault_plan(&self) -> qc_stages::fault::FaultPlan {
        crate::faults::fault_plan(&self.faults, self.seed)
    }

    /// Reads `road.file` when the model is "profile" ([`RoadCfg::load_file`], for this
    /// scenario's longest run).
    pub fn load_road_file(&mut self, dir: &Path) -> Result<(), ScenarioError> {
        let max_ticks = self.max_ticks();
        self.road.load_file(dir, max_ticks)
    }

    /// The d_s0 the controller assumes when there is no d_s0 phase, if the scenario gives one.
    pub(crate) fn assumed_ds0_opt(&self) -> Option<f64> {
        self.estimator.assumed_ds0_for(&self.plant.car())
    }

    /// The d_s0 the controller uses when there is no d_s0 phase.
    pub fn assumed_ds0(&self) -> f64 {
        self.assumed_ds0_opt().unwrap_or(self.plant.ds0())
    }

    /// Active-phase ticks.
    pub fn active_ticks(&self) -> u64 {
        (self.duration * 1000.0).round() as u64
    }

    /// Ticks of the d_s0 phase if its rule does not fire (0 without a phase).
    pub fn phase_max_ticks(&self) -> u64 {
        if self.estimator.ds0_phase {
            (self.estimator.max_time * 1000.0).round() as u64
        } else {
            0
        }
    }

    /// Upper bound of a run's ticks.
    pub fn max_ticks(&self) -> u64 {
        self.phase_max_ticks() + self.active_ticks()
    }

    /// Exchange period in ns.
    pub fn tau_ns(&self) -> u64 {
        TAU_NS
    }
}
