//! Working on a recorded run: reading its log for analysis and scoring it (re-running stages on
//! its inputs and comparing runs is [`crate::replay`]'s; recording is qc-session's).

use crate::summary::RunSummary;
use qc_log::{read_run_with, LoggedRun, ReadOptions};
use qc_scenario::Scenario;
use qc_stages::score::{RunMetrics, ScoreError};
use std::path::{Path, PathBuf};

/// Why a log could not be analysed.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The log cannot be read, holds no complete tick, or its scenario does not load: the
    /// input is at fault.
    #[error("{0}")]
    Unreadable(String),
    /// The log's records do not score (a non-finite value a stage let through): the run failed.
    #[error("{}: {source}", path.display())]
    NotScorable {
        path: PathBuf,
        #[source]
        source: ScoreError,
    },
}

/// Reads a log for analysis (physics only), with its warnings printed to stderr.
pub fn read_physics(path: &Path) -> Result<LoggedRun, AnalysisError> {
    read_log(path, false)
}

/// Reads a log for analysis, with its `/timing` channel when `with_timing`, and its warnings
/// printed to stderr. A log without a complete tick is an error.
pub fn read_log(path: &Path, with_timing: bool) -> Result<LoggedRun, AnalysisError> {
    let run = read_run_with(
        path,
        &ReadOptions {
            threads: None,
            skip_timing: !with_timing,
        },
    )
    .map_err(|e| AnalysisError::Unreadable(e.to_string()))?;
    for w in &run.warnings {
        eprintln!("bench: warning: {}: {w}", path.display());
    }
    if run.records.is_empty() {
        return Err(AnalysisError::Unreadable(format!(
            "{}: the log holds no complete tick",
            path.display()
        )));
    }
    Ok(run)
}

/// The scenario a log was made with (its resolved TOML), with optional overrides.
pub fn logged_scenario(
    run: &LoggedRun,
    path: &Path,
    sets: &[String],
) -> Result<Scenario, AnalysisError> {
    let origin = format!("{} (scenario.resolved.toml)", path.display());
    let unreadable = |e: qc_scenario::ScenarioError| AnalysisError::Unreadable(e.to_string());
    let mut scn = Scenario::from_toml_with_sets(&run.meta.scenario_resolved, sets, &origin)
        .map_err(unreadable)?;
    // A measured road: the resolved scenario holds the road file's absolute path.
    scn.load_road_file(path.parent().unwrap_or(Path::new("")))
        .map_err(unreadable)?;
    Ok(scn)
}

/// The log's `/summary`, typed (None: the log has none, the run did not finish).
pub fn logged_summary(run: &LoggedRun, path: &Path) -> Result<Option<RunSummary>, AnalysisError> {
    run.summary
        .as_ref()
        .map(|v| {
            RunSummary::from_value(v)
                .map_err(|e| AnalysisError::Unreadable(format!("{}: {e}", path.display())))
        })
        .transpose()
}

/// Why a log is not the record of a complete run, if it is not: its `/summary` holds the
/// run's error (the run failed at a tick: the log has the ticks before it), it has no
/// `/summary` (the run never finished), or the file is truncated.
pub fn incomplete_reason(run: &LoggedRun) -> Option<String> {
    let error = run
        .summary
        .as_ref()
        .and_then(|s| s.get("error"))
        .map(|e| e.as_str().map_or_else(|| e.to_string(), str::to_string));
    match (error, &run.summary, run.truncated) {
        (Some(e), _, _) => Some(format!("the run ended in an error: {e}")),
        (None, None, _) => Some("the log has no /summary: the run did not finish".into()),
        (None, Some(_), true) => Some("the log is truncated".into()),
        (None, Some(_), false) => None,
    }
}

/// Whether a log is scored over the ticks it holds rather than over its scenario's window: a run
/// that did not complete (`incomplete`), and a ring asked for a fixed tick count
/// ([`RunMeta::fixed_ticks`](qc_log::RunMeta::fixed_ticks): `bench soak`, `bench latency`). Either
/// window must still be long enough for the PSD ([`Scenario::score_partial`]).
pub fn scored_as_held(meta: &qc_log::RunMeta, incomplete: bool) -> bool {
    incomplete || meta.fixed_ticks.is_some()
}

/// A log scored: the run as read, its scenario, the metrics of the ticks it holds, and why it
/// is not a complete run, if it is not.
pub struct LogScore {
    pub run: LoggedRun,
    pub scn: Scenario,
    pub metrics: RunMetrics,
    pub incomplete: Option<String>,
}

/// The metrics recomputed from a log alone (of the ticks it holds; `incomplete` says when the
/// run did not complete). Records that hold a non-finite value have no metrics: an error.
/// Errors: a log that cannot be read ([`AnalysisError::Unreadable`]), records with a
/// non-finite value ([`AnalysisError::NotScorable`]).
pub fn score_log(path: &Path) -> Result<LogScore, AnalysisError> {
    let run = read_physics(path)?;
    let scn = logged_scenario(&run, path, &[])?;
    let incomplete = incomplete_reason(&run);
    // A complete run's window is the scenario's duration; an incomplete one's, or a fixed tick
    // count's, the ticks it has.
    let scored = if scored_as_held(&run.meta, incomplete.is_some()) {
        scn.score_partial(&run.records)
    } else {
        scn.score(&run.records)
    };
    let metrics = scored.map_err(|source| AnalysisError::NotScorable {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(LogScore {
        run,
        scn,
        metrics,
        incomplete,
    })
}
