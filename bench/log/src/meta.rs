//! A run's metadata, as its log states it.

use crate::RunMeta;
use qc_scenario::Scenario;

/// The metadata of a run's log: the bench's version, the scenario (as given and resolved), its
/// seed and the run's mode.
pub fn run_meta(scn: &Scenario, given: &str, resolved: &str, mode: &str) -> RunMeta {
    RunMeta {
        bench_version: env!("CARGO_PKG_VERSION").to_string(),
        scenario_name: scn.name.clone(),
        scenario_given: given.to_string(),
        scenario_resolved: resolved.to_string(),
        seed: scn.seed,
        mode: mode.to_string(),
        fixed_ticks: None,
    }
}
