//! A run's standard summary (`bench run`'s): its metrics and, across the stage processes, the
//! timing statistics of the ring, the attribution of its misses and of the ticks over the
//! threshold, and its background load. What the log's `/summary` holds and what the verb prints
//! are the same values.

use crate::load;
use crate::Ran;
use qc_analysis::attribution::{attribute, Attribution};
use qc_analysis::summary::{LoadSummary, RunSummary};
use qc_analysis::timing::TimingStats;
use qc_scenario::Scenario;
use qc_stages::score::{RunMetrics, ScoreError};

/// What a run gives beside its log: its metrics, and across the stage processes its timing, the
/// attribution of its misses and its load (`--load`).
#[derive(Debug)]
pub struct Scored {
    pub metrics: RunMetrics,
    pub timing: Option<TimingStats>,
    pub attribution: Option<Attribution>,
    pub load: Option<LoadSummary>,
    /// The ring's warnings (refused FIFO, files iceoryx2's cleanup left), already printed.
    pub warnings: Vec<String>,
}

/// The summary of `ran` and what it gives. Records that cannot be scored (a non-finite value
/// that a stage of one's own in `[stages]` let through) are the run's error.
pub fn summarise(
    ran: &Ran,
    scn: &Scenario,
    mode: &str,
    threshold_us: u64,
    ring_cpus: &[usize],
) -> Result<(RunSummary, Scored), ScoreError> {
    let metrics = scn.score(ran.outcome.records())?;
    let Some(out) = ran.outcome.ring() else {
        let summary = RunSummary {
            metrics: Some(metrics.clone()),
            ticks: Some(ran.outcome.records().len() as u64),
            mode: Some(mode.to_string()),
            ..RunSummary::default()
        };
        let scored = Scored {
            metrics,
            timing: None,
            attribution: None,
            load: None,
            warnings: Vec::new(),
        };
        return Ok((summary, scored));
    };
    for w in &out.warnings {
        eprintln!("bench: warning: {w}");
    }
    let timing =
        TimingStats::from_ticks(&out.timing, out.missed_deadlines, out.wall_ns, scn.tau_ns());
    let load = ran
        .watched
        .load
        .as_ref()
        .map(|intensity| load::summary(intensity, ring_cpus));
    let missed: Vec<usize> = out.missed_ticks.iter().map(|&k| k as usize).collect();
    let attribution = attribute(&out.timing, &missed, None, threshold_us * 1000, 0);
    let summary = RunSummary {
        metrics: Some(metrics.clone()),
        timing: Some(timing.clone()),
        attribution: Some(attribution.to_summary()),
        load: Some(load.clone()),
        ..RunSummary::default()
    };
    let scored = Scored {
        metrics,
        timing: Some(timing),
        attribution: Some(attribution),
        load,
        warnings: out.warnings.clone(),
    };
    Ok((summary, scored))
}
