//! `bench info RUN.mcap`: the MCAP summary of a log (channels, message counts, size).

use crate::error::CliError;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// A run's log.
    pub log: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `bench info RUN.mcap`: the MCAP summary of a log.
pub fn execute(a: &InfoArgs) -> Result<(), CliError> {
    let s = qc_log::summary_counts(&a.log).map_err(|e| CliError::input(e.to_string()))?;
    if a.json {
        let v = serde_json::to_value(&s).map_err(|e| CliError::run(e.to_string()))?;
        println!("{v}");
    } else {
        print!("{s}");
    }
    Ok(())
}
