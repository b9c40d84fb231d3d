//! `[sweep]` and `[[bands]]` (used by `bench regress`): the seeds and parameter lists a scenario
//! runs over, and the expected bands of its metrics.

use crate::error::{Check, ScenarioError};
use serde::{Deserialize, Serialize};

/// Seeds of a sweep: a count (1..=N) or a list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Seeds {
    Count(u64),
    List(Vec<u64>),
}

impl Seeds {
    pub fn list(&self) -> Vec<u64> {
        match self {
            Seeds::Count(n) => (1..=*n).collect(),
            Seeds::List(v) => v.clone(),
        }
    }
}

/// A sweep: the scenario runs for every seed and every combination of the `vary` lists.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SweepCfg {
    /// Seeds (default: the scenario's `seed` alone).
    pub seeds: Option<Seeds>,
    pub vary: Vec<Vary>,
}

/// One swept parameter: a dotted key and its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vary {
    pub key: String,
    pub values: Vec<toml::Value>,
}

/// Which statistic over the seeds a band checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BandStat {
    /// The mean over the seeds (default).
    #[default]
    Mean,
    /// The median over the seeds (robust to the odd rejected estimate).
    Median,
    /// Every seed's value.
    Each,
}

/// An expected band of a metric: absolute (`min`/`max`) or, with `relative_to`, of the ratio
/// of this scenario's value to another scenario's on the same seeds (and the same case).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Band {
    pub metric: String,
    #[serde(default)]
    pub min: Option<f64>,
    #[serde(default)]
    pub max: Option<f64>,
    #[serde(default)]
    pub stat: BandStat,
    /// Name of another scenario (in the same run of `bench regress`).
    #[serde(default)]
    pub relative_to: Option<String>,
    /// Only for the cases whose label contains this text (e.g. "road.class=\"C\"").
    #[serde(default)]
    pub case: Option<String>,
    /// Why the band is what it is.
    #[serde(default)]
    pub note: String,
}

/// `[sweep]`: at least one seed, and every `vary` names a key and has values.
pub(crate) fn validate_sweep(s: &SweepCfg, chk: Check) -> Result<(), ScenarioError> {
    if let Some(Seeds::List(v)) = &s.seeds {
        if v.is_empty() {
            return chk.bad("sweep.seeds", "must not be an empty list".into());
        }
    }
    if let Some(Seeds::Count(0)) = &s.seeds {
        return chk.bad("sweep.seeds", "must be at least 1".into());
    }
    for (i, v) in s.vary.iter().enumerate() {
        if v.values.is_empty() {
            return chk.bad(
                &format!("sweep.vary[{i}].values"),
                "must not be empty".into(),
            );
        }
        if v.key.trim().is_empty() {
            return chk.bad(
                &format!("sweep.vary[{i}].key"),
                "must name a scenario key".into(),
            );
        }
    }
    Ok(())
}

/// `[[bands]]`: each has a finite `min`, `max` or both, and `min <= max`.
pub(crate) fn validate_bands(bands: &[Band], chk: Check) -> Result<(), ScenarioError> {
    for (i, b) in bands.iter().enumerate() {
        if b.min.is_none() && b.max.is_none() {
            return chk.bad(&format!("bands[{i}]"), "needs min, max or both".into());
        }
        for (k, v) in [("min", b.min), ("max", b.max)] {
            if v.is_some_and(|x| !x.is_finite()) {
                return chk.bad(&format!("bands[{i}].{k}"), "must be a finite number".into());
            }
        }
        if let (Some(lo), Some(hi)) = (b.min, b.max) {
            if lo > hi {
                return chk.bad(&format!("bands[{i}]"), format!("min {lo} > max {hi}"));
            }
        }
    }
    Ok(())
}
