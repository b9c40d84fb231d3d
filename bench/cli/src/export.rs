//! `bench export RUN.mcap --format csv|parquet [--out DIR]`: one file per topic (see
//! `crate::export`).

use std::path::PathBuf;

use clap::Args;

use crate::error::CliError;
use qc_suites::export::{export_log, ExportError, Format};

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// A run's log.
    pub log: PathBuf,
    /// csv (for MATLAB, Excel, gnuplot) or parquet (for pandas, polars, Arrow).
    #[arg(long, value_enum, default_value = "csv")]
    pub format: FormatArg,
    /// The folder to write into (created if needed; default: RUN-export-FORMAT beside the log).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `--format`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    Csv,
    Parquet,
}

impl From<FormatArg> for Format {
    fn from(f: FormatArg) -> Format {
        match f {
            FormatArg::Csv => Format::Csv,
            FormatArg::Parquet => Format::Parquet,
        }
    }
}

/// The default folder: `runs/x/run.mcap` -> `runs/x/run-export-csv`.
fn default_dir(a: &ExportArgs) -> PathBuf {
    let stem = a
        .log
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    a.log.with_file_name(format!(
        "{stem}-export-{}",
        Format::from(a.format).extension()
    ))
}

pub fn execute(a: &ExportArgs) -> Result<(), CliError> {
    if a.format == FormatArg::Parquet && !cfg!(feature = "parquet") {
        return Err(CliError::not_built(
            "bench export --format parquet",
            "parquet",
        ));
    }
    let run = qc_analysis::log_analysis::read_log(&a.log, true)?;
    if let Some(why) = qc_analysis::log_analysis::incomplete_reason(&run) {
        eprintln!(
            "bench: warning: {}: not a complete run ({why}): the export holds its {} ticks only",
            a.log.display(),
            run.records.len()
        );
    }
    let dir = a.out.clone().unwrap_or_else(|| default_dir(a));
    let source = std::path::absolute(&a.log).unwrap_or_else(|_| a.log.clone());
    let done = export_log(&run, Some(&source), &dir, a.format.into()).map_err(|e| match e {
        ExportError::Refused(m) => CliError::input(m),
        ExportError::Write(m) => CliError::run(m),
    })?;
    for (path, rows) in &done.files {
        println!("{} ({rows} rows)", path.display());
    }
    for path in &done.sidecars {
        println!("{}", path.display());
    }
    Ok(())
}
