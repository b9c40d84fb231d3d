//! Reading scenario files from disk: the only place where a scenario touches the file system.

use qc_scenario::{Scenario, ScenarioError};
use std::path::Path;

/// A scenario as loaded: the parsed value, the text as given, and the resolved TOML.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub scenario: Scenario,
    pub given: String,
    pub resolved: String,
    pub origin: String,
}

/// Reads, parses, applies `--set` overrides and validates. Every error is one line that names
/// the file (and the key).
pub fn load(path: &Path, sets: &[String]) -> Result<Loaded, ScenarioError> {
    let origin = path.display().to_string();
    let given = std::fs::read_to_string(path).map_err(|e| ScenarioError {
        origin: origin.clone(),
        key: String::new(),
        msg: format!("cannot read the scenario file: {e}"),
    })?;
    let mut scenario = Scenario::from_toml_with_sets(&given, sets, &origin)?;
    // A measured road's file resolves against the scenario's folder.
    scenario.load_road_file(path.parent().unwrap_or(Path::new("")))?;
    if scenario.name.is_empty() {
        scenario.name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
    }
    let resolved = scenario.to_toml_string();
    Ok(Loaded {
        scenario,
        given,
        resolved,
        origin,
    })
}
