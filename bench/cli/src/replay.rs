//! `bench replay RUN.mcap`: stages re-run on a log's recorded inputs (open loop), checked bit
//! for bit against the log, or with `--set` recorded into a new log and compared.

use crate::common::*;
use crate::error::CliError;
use clap::Args;
use qc_analysis::summary::RunSummary;
use qc_session::{RunDir, Session};
use serde_json::json;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// A run's log.
    pub log: PathBuf,
    /// The stages to re-run, comma-separated: plant, sensor, estimator, controller.
    #[arg(long, default_value = "estimator,controller")]
    pub stages: String,
    /// Change the re-run stages (another controller, other gains, other estimator noise), by
    /// the dotted scenario path, repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Where to write the new log (with --set; default: a folder beside the log).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub fn execute(a: &ReplayArgs) -> Result<(), CliError> {
    use qc_analysis::log_analysis::{logged_scenario, read_physics};
    use qc_analysis::replay::{first_difference, output_comparison, replay, StageSet};
    let stages = StageSet::parse(&a.stages).map_err(|e| CliError::input(e.to_string()))?;
    let run = read_physics(&a.log)?;
    let scn = logged_scenario(&run, &a.log, &a.sets)?;
    let new = replay(&run.records, &scn, stages);
    if a.sets.is_empty() {
        let first = first_difference(&run.records, &new);
        let ok = first.is_none();
        if a.json {
            println!(
                "{}",
                json!({"log": a.log.display().to_string(), "stages": a.stages, "ticks": new.len(), "identical": ok,
                       "first_difference": first.as_ref().map(|(k, f)| json!({"tick": k, "field": f}))})
            );
        } else if ok {
            println!(
                "replay of {} on {}: every output equals the logged one, bit for bit ({} ticks)",
                a.stages,
                a.log.display(),
                new.len()
            );
        } else if let Some((k, f)) = &first {
            println!(
                "replay of {} on {}: first difference at tick {k}, {f}",
                a.stages,
                a.log.display()
            );
        }
        return if ok {
            Ok(())
        } else {
            Err(CliError::run("the replay differs from the log"))
        };
    }
    // With changes: a new log and a side-by-side comparison of the outputs.
    let dir = a.out.clone().unwrap_or_else(|| {
        a.log.with_extension("").with_file_name(format!(
            "{}-replay",
            a.log
                .parent()
                .and_then(|p| p.file_name())
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "run".into())
        ))
    });
    let dir = RunDir::kept(&dir)?;
    let resolved = scn.to_toml_string();
    let mode = format!("replay of {} ({}), open loop", a.log.display(), a.stages);
    // A log of an incomplete run, or of a fixed tick count, scores as the ticks it holds (its
    // replay has the same ticks, and its log says so).
    let incomplete = qc_analysis::log_analysis::incomplete_reason(&run).is_some();
    let partial = qc_analysis::log_analysis::scored_as_held(&run.meta, incomplete);
    let score_of = |records: &[qc_stages::TickRecord]| {
        if partial {
            scn.score_partial(records)
        } else {
            scn.score(records)
        }
    };
    let m_old = score_of(&run.records).map_err(|e| CliError::run(e.to_string()))?;
    let cmp = output_comparison(&run.records, &new, stages);
    let held = run.records.len() as u64;
    let session = Session::replayed(&scn, &resolved, new);
    let session = if partial {
        session.fixed_ticks(held)
    } else {
        session
    };
    let report = session
        .given(&run.meta.scenario_given)
        .mode(mode)
        .in_dir(&dir)
        .record("run.mcap")
        .run(|ran| {
            let metrics = score_of(ran.outcome.records())?;
            let summary = RunSummary {
                metrics: Some(metrics.clone()),
                replay_of: Some(a.log.display().to_string()),
                outputs: Some(cmp.clone()),
                ..RunSummary::default()
            };
            Ok::<_, qc_stages::score::ScoreError>((summary, metrics))
        })
        .map_err(|e| CliError::run(e.to_string()))?;
    let m_new = report.value;
    let path = dir.path().join("run.mcap");
    if a.json {
        println!(
            "{}",
            json!({"log": path.display().to_string(), "stages": a.stages, "sets": a.sets, "outputs": cmp,
                   "metrics_logged": metrics_json(&m_old), "metrics_replayed": metrics_json(&m_new), "open_loop": true})
        );
    } else {
        println!("open-loop replay of {} with {:?} on {} (the plant sees the logged forces, not the new ones)", a.stages, a.sets, a.log.display());
        println!(
            "{:<12}  {:>14}  {:>14}  {:>14}",
            "output", "logged RMS", "replayed RMS", "max |diff|"
        );
        for (k, v) in &cmp {
            println!(
                "{k:<12}  {:>14.6}  {:>14.6}  {:>14.6}",
                v.logged_rms, v.replayed_rms, v.max_abs_diff
            );
        }
        println!("new log: {}", path.display());
    }
    Ok(())
}
