//! Working on a recorded run: reading its log for analysis, scoring it, re-running stages on
//! its inputs (replay) and comparing runs. (Recording is the session's: `crate::session`.)

use crate::error::CliError;
use crate::mcap_log::{read_run_with, LoggedRun, ReadOptions};
use qc_scenario::Scenario;
use qc_stages::score::{score, RunMetrics};
use qc_stages::{Stage, StageName, TickRecord};
use serde_json::{json, Value};
use std::path::Path;

/// Reads a log for analysis (physics only), with its warnings printed to stderr.
pub fn read_physics(path: &Path) -> Result<LoggedRun, String> {
    read_log(path, false)
}

/// Reads a log for analysis, with its `/timing` channel when `with_timing`, and its warnings
/// printed to stderr. A log without a complete tick is an error.
pub fn read_log(path: &Path, with_timing: bool) -> Result<LoggedRun, String> {
    let run = read_run_with(
        path,
        &ReadOptions {
            threads: None,
            skip_timing: !with_timing,
        },
    )
    .map_err(|e| e.to_string())?;
    for w in &run.warnings {
        eprintln!("bench: warning: {}: {w}", path.display());
    }
    if run.records.is_empty() {
        return Err(format!(
            "{}: the log holds no complete tick",
            path.display()
        ));
    }
    Ok(run)
}

/// The scenario a log was made with (its resolved TOML), with optional overrides.
pub fn logged_scenario(run: &LoggedRun, path: &Path, sets: &[String]) -> Result<Scenario, String> {
    let origin = format!("{} (scenario.resolved.toml)", path.display());
    let mut scn = Scenario::from_toml_with_sets(&run.meta.scenario_resolved, sets, &origin)
        .map_err(|e| e.to_string())?;
    // A measured road: the resolved scenario holds the road file's absolute path.
    scn.load_road_file(path.parent().unwrap_or(Path::new("")))
        .map_err(|e| e.to_string())?;
    Ok(scn)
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
/// Errors: a log that cannot be read is bad input (exit 2); records with a non-finite value
/// are a run that failed (exit 1).
pub fn score_log(path: &Path) -> Result<LogScore, CliError> {
    let run = read_physics(path).map_err(CliError::input)?;
    let scn = logged_scenario(&run, path, &[]).map_err(CliError::input)?;
    let metrics = score(&run.records, scn.plant.ds0(), &scn.plant.car())
        .map_err(|e| CliError::run(format!("{}: {e}", path.display())))?;
    let incomplete = incomplete_reason(&run);
    Ok(LogScore {
        run,
        scn,
        metrics,
        incomplete,
    })
}

/// Which stages a replay re-runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StageSet {
    pub plant: bool,
    pub sensor: bool,
    pub estimator: bool,
    pub controller: bool,
}

impl StageSet {
    pub fn parse(list: &str) -> Result<StageSet, String> {
        let mut s = StageSet::default();
        for name in list.split(',').map(str::trim).filter(|x| !x.is_empty()) {
            let stage: StageName = name.parse().map_err(|_| {
                format!("--stages: unknown stage `{name}` (plant, sensor, estimator, controller)")
            })?;
            match stage {
                StageName::Plant => s.plant = true,
                StageName::Sensor => s.sensor = true,
                StageName::Estimator => s.estimator = true,
                StageName::Controller => s.controller = true,
            }
        }
        if s == StageSet::default() {
            return Err("--stages: name at least one stage".into());
        }
        Ok(s)
    }
}

/// Re-runs the chosen stages on the logged inputs (open loop: a stage that is not re-run gives
/// its logged output; a re-run stage feeds the re-run stages after it). Returns the new records.
pub fn replay(records: &[TickRecord], scn: &Scenario, stages: StageSet) -> Vec<TickRecord> {
    let mut plant = scn.plant_stage();
    let mut sensor = scn.sensor_stage();
    let mut est = scn.estimator_stage();
    let mut ctrl = scn.controller_stage();
    let mut out = Vec::with_capacity(records.len());
    for (i, logged) in records.iter().enumerate() {
        let k = logged.k;
        let mut r = *logged;
        if stages.plant {
            // The plant's input is the force held over the last interval: the logged command.
            let fa = if i == 0 { 0.0 } else { records[i - 1].cmd.fa };
            r.plant = plant.step(k, &fa);
        }
        if stages.sensor {
            r.meas = sensor.step(k, &r.plant);
        }
        if stages.estimator {
            r.est = est.step(k, &r.meas);
        }
        if stages.controller {
            r.cmd = ctrl.step(k, &r.est);
        }
        out.push(r);
    }
    out
}

/// The first tick and field where two record sequences differ.
pub fn first_difference(a: &[TickRecord], b: &[TickRecord]) -> Option<(u64, String)> {
    for (x, y) in a.iter().zip(b) {
        if let Some(f) = x.first_difference(y) {
            return Some((x.k, f.to_string()));
        }
    }
    if a.len() != b.len() {
        let k = a.len().min(b.len()) as u64;
        return Some((k, format!("length ({} vs {} ticks)", a.len(), b.len())));
    }
    None
}

/// A field of a record, by accessor.
type Field = fn(&TickRecord) -> f64;

/// Per-field comparison of the replayed outputs with the logged ones (max |difference|, RMS of
/// each), for the topics that were re-run.
pub fn output_comparison(logged: &[TickRecord], new: &[TickRecord], stages: StageSet) -> Value {
    let mut fields: Vec<(&str, Field)> = Vec::new();
    if stages.plant {
        fields.push(("plant.acc_s", |r| r.plant.acc_s));
        fields.push(("plant.x2", |r| r.plant.x2));
    }
    if stages.sensor {
        fields.push(("meas.acc_s", |r| r.meas.acc_s));
    }
    if stages.estimator {
        fields.push(("est.x1", |r| r.est.x1));
        fields.push(("est.x2", |r| r.est.x2));
        fields.push(("est.x3", |r| r.est.x3));
        fields.push(("est.x4", |r| r.est.x4));
        fields.push(("est.ds0", |r| r.est.ds0));
    }
    if stages.controller {
        fields.push(("cmd.fa", |r| r.cmd.fa));
        fields.push(("cmd.u", |r| r.cmd.u));
    }
    let rms = |v: &mut dyn Iterator<Item = f64>| {
        let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
        if n == 0 {
            0.0
        } else {
            (s / n as f64).sqrt()
        }
    };
    let mut obj = serde_json::Map::new();
    for (name, f) in fields {
        let max_diff = logged
            .iter()
            .zip(new)
            .map(|(a, b)| (f(a) - f(b)).abs())
            .fold(0.0, f64::max);
        obj.insert(
            name.to_string(),
            json!({
                "logged_rms": rms(&mut logged.iter().map(f)),
                "replayed_rms": rms(&mut new.iter().map(f)),
                "max_abs_diff": max_diff,
            }),
        );
    }
    Value::Object(obj)
}
