//! `bench score RUN.mcap`: the metrics of a run recomputed from its log alone.

use crate::common::*;
use crate::error::CliError;
use clap::Args;
use serde_json::json;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ScoreArgs {
    /// A run's log.
    pub log: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Accept the score of an incomplete run (a run that ended in an error, a truncated log):
    /// exit 0 with the metrics of the ticks the log holds, marked `"complete": false`.
    #[arg(long)]
    pub partial: bool,
}

pub fn execute(a: &ScoreArgs) -> Result<(), CliError> {
    let s = qc_analysis::log_analysis::score_log(&a.log)?;
    let (run, scn) = (&s.run, &s.scn);
    let mut extra = vec![
        ("scenario", json!(scn.name)),
        ("seed", json!(scn.seed)),
        ("mode", json!(run.meta.mode)),
        ("log", json!(a.log.display().to_string())),
        ("truncated", json!(run.truncated)),
        ("complete", json!(s.incomplete.is_none())),
    ];
    if let Some(why) = &s.incomplete {
        extra.push(("error", json!(why)));
    }
    let title = match &s.incomplete {
        None => format!("{} (scored from {})", scn.name, a.log.display()),
        Some(_) => format!(
            "{} (scored from {}: INCOMPLETE, {} ticks)",
            scn.name,
            a.log.display(),
            run.records.len()
        ),
    };
    print_metrics(&title, &s.metrics, a.json, &extra);
    incomplete_verdict(
        &a.log,
        s.incomplete.as_deref(),
        run.records.len(),
        a.partial,
    )
}

/// A score of an incomplete run is an error (exit 1) unless `--partial` accepts it.
pub fn incomplete_verdict(
    log: &std::path::Path,
    incomplete: Option<&str>,
    ticks: usize,
    partial: bool,
) -> Result<(), CliError> {
    match incomplete {
        Some(why) if !partial => Err(CliError::run(format!(
            "{}: not a complete run ({why}): the metrics above are of its {ticks} ticks only (--partial accepts them)",
            log.display()
        ))),
        _ => Ok(()),
    }
}
