//! qc-scenario: the scenario file (TOML), every option of docs/model.md with its default, and
//! the stages of qc-stages built from it. Parsing and validation only: no file I/O (the caller
//! reads the file and names it in `origin`).
//!
//! Errors are one line that names the origin (file) and the dotted key, e.g.
//! `scenarios/x.toml: road.speed: must be a finite number > 0 (got -3)`.
//!
//! One module per section of the file, each with its types and its validation function
//! (`validate_plant`, `validate_road`, ...; [`Scenario::validate`] calls them in file order):
//! - [`scenario`]: the whole [`Scenario`], its top-level keys and tick counts;
//! - [`plant`], [`road`], [`sensor`], [`estimator`], [`controller`]: the model's sections;
//! - [`stages`]: `[stages]` (external executables) and `[fault]`;
//! - [`faults`]: `[[faults]]`, the signal faults on the wire (`qc_stages::fault`);
//! - [`sweep`]: `[sweep]` and `[[bands]]` (`bench regress`);
//! - [`parse`]: TOML text, `--set` overrides, the resolved TOML;
//! - `validate`: [`Scenario::validate`], each section's check, then the checks across sections;
//! - [`build`]: the four stages of a scenario, and the in-process run (`run_in_process`);
//! - [`error`]: the `ScenarioError`.

pub mod build;
pub mod controller;
pub mod error;
pub mod estimator;
pub mod faults;
mod integrable;
pub mod parse;
pub mod plant;
pub mod road;
pub mod scenario;
pub mod sensor;
pub mod stages;
pub mod sweep;
mod validate;
pub use validate::check_name;

pub use build::{run_in_process, run_with};
pub use controller::{ControllerCfg, ControllerKind, IosmcCfg, LinearCfg, OsmcCfg};
pub use error::ScenarioError;
pub use estimator::{EstimatorCfg, StateSource};
pub use faults::{SignalFaultCfg, SignalFaultKind};
pub use parse::{apply_sets, parse_set_value, parse_table};
pub use plant::{Load, PlantCfg};
pub use qc_stages::StageName;
pub use road::RoadCfg;
pub use scenario::Scenario;
pub use sensor::SensorCfg;
pub use stages::{FaultCfg, FaultKind, FmuStage, StageCommand, StageOverrides};
pub use sweep::{Band, BandStat, Seeds, SweepCfg, Vary};

/// What the unit tests of the sections share.
#[cfg(test)]
pub(crate) mod test_util {
    use crate::{Scenario, ScenarioError};

    /// The error of `text` with the overrides `sets`.
    pub fn err(text: &str, sets: &[&str]) -> ScenarioError {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::from_toml_with_sets(text, &sets, "x.toml").unwrap_err()
    }
}
