//! The run summary: what a log's `/summary` message holds, written by the session and read
//! back by every reader of a log (`bench report`, `score`, the Python package) through this one
//! struct. Each part is there when the run had it: a failed run has only `error`; an in-process
//! run `metrics`, `ticks` and `mode`; a ring of `bench run` `metrics`, `timing`, `attribution`
//! and `load`; a soak `mode`, `timing`, `attribution` and `platform`; a ring of `bench latency`
//! `mode` and `ticks`; a replay's log (`bench replay --set`) `metrics`, `replay_of` and
//! `outputs`.

use crate::attribution::AttributionSummary;
use crate::platform::LoggedStalls;
use crate::replay::OutputComparison;
use crate::timing::TimingStats;
use qc_stages::score::RunMetrics;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A run's summary (see the module's documentation for which parts a run has).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Why the run failed; the log holds the ticks completed before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ticks: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<RunMetrics>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<TimingStats>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attribution: Option<AttributionSummary>,
    /// A ring of `bench run`: its `--load` (null without one).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        with = "present_or_null"
    )]
    pub load: Option<Option<LoadSummary>>,
    /// A soak: the platform thread's stalls and the attribution's thresholds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub platform: Option<LoggedStalls>,
    /// A replay's log (`bench replay --set`): the log it replayed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replay_of: Option<String>,
    /// A replay's log: its re-run outputs against the logged ones.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<BTreeMap<String, OutputComparison>>,
}

impl RunSummary {
    /// The summary of a run that failed with `reason`.
    pub fn failed(reason: &str) -> RunSummary {
        RunSummary {
            error: Some(reason.to_string()),
            ..RunSummary::default()
        }
    }

    /// As the log writes it (a JSON object; its keys in name order).
    pub fn to_value(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    /// A log's `/summary` read back. A summary that does not have this shape (written by
    /// another version of the bench) is an error naming what does not fit.
    pub fn from_value(v: &serde_json::Value) -> Result<RunSummary, SummaryShapeError> {
        RunSummary::deserialize(v).map_err(SummaryShapeError)
    }
}

/// A log's `/summary` that is not of the shape of this bench's [`RunSummary`].
#[derive(Debug, thiserror::Error)]
#[error("the log's /summary: {0}")]
pub struct SummaryShapeError(pub serde_json::Error);

/// A ring's background load (`--load`), as its summary and `bench run --json` state it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoadSummary {
    pub workers: Vec<LoadWorkers>,
    /// Where the workers and the ring ran.
    pub placement: String,
    /// One line per kind of worker.
    pub text: String,
}

/// The workers of one kind and the work they did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoadWorkers {
    pub kind: String,
    pub workers: u64,
    /// What one operation is.
    pub op: String,
    pub ops: u64,
    pub ops_per_s: f64,
    pub seconds: f64,
}

/// A field that is absent (`None`), present as null (`Some(None)`) or present with a value.
mod present_or_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<T: Serialize, S: Serializer>(
        v: &Option<Option<T>>,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        match v {
            Some(inner) => inner.serialize(s),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, T: Deserialize<'de>, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Option<Option<T>>, D::Error> {
        Option::<T>::deserialize(d).map(Some)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_runs_summary_is_its_error_alone() {
        let v = RunSummary::failed("stage plant exited").to_value();
        assert_eq!(v, serde_json::json!({"error": "stage plant exited"}));
        assert_eq!(
            RunSummary::from_value(&v).unwrap().error.as_deref(),
            Some("stage plant exited")
        );
    }

    #[test]
    fn a_rings_load_is_null_when_it_had_none_and_absent_in_process() {
        let ring = RunSummary {
            load: Some(None),
            ..RunSummary::default()
        };
        assert_eq!(ring.to_value(), serde_json::json!({"load": null}));
        assert_eq!(RunSummary::from_value(&ring.to_value()).unwrap(), ring);
        assert_eq!(RunSummary::default().to_value(), serde_json::json!({}));
    }

    #[test]
    fn a_summary_of_another_shape_is_an_error_naming_it() {
        let e = RunSummary::from_value(&serde_json::json!({"ticks": "many"}))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("the log's /summary: "), "{e}");
    }
}
