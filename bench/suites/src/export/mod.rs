//! `bench export`: a run's log as one file per topic, for analysis tools outside the bench
//! (pandas, polars, MATLAB, Excel, gnuplot). See docs/analysis.md.
//!
//! The log is read by [`read_run`](qc_log::read_run) (every check, every value bit
//! for bit). Each sample topic becomes a table ([`tables`]): `log_time_ns` (t_k = k x 1 ms),
//! `tick`, then the topic's fields in message order, with the types, units and descriptions of
//! its schema. Written beside them: `columns.csv` (file, column, type, unit, description) and
//! `summary.json` (the `/summary` object). `/timing` is written only if the run recorded it.
//!
//! - [`csv`]: a header of the column names, integers in decimal, floats in the shortest text
//!   that parses back to the same bits (as in the log), `NaN`, `inf`, `-inf`.
//! - [`parquet`]: Apache Arrow's `parquet` crate: DOUBLE, UINT64 and UINT32 columns, no nulls,
//!   zstd pages, the units in the key-value metadata `qcbench.units`.
//!
//! The Python reader (`qcbench.log`, `Run.export`) writes the same files.

mod csv;
#[cfg(feature = "parquet")]
mod parquet;
mod reader_bench;

use std::path::{Path, PathBuf};

use qc_log::LoggedRun;

pub use qc_log::columns::{tables, unit_of, Column, Table, Values};
pub use reader_bench::{python_reader_bench, PythonFigures, ReaderBench, Round};

/// What an export to Parquet says in a bench built without the `parquet` feature (the verb
/// refuses `--format parquet` before, naming the feature).
pub const PARQUET_NOT_BUILT: &str =
    "this bench was built without Parquet export: rebuild it with the `parquet` feature";

/// The export formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Csv,
    Parquet,
}

impl Format {
    pub fn extension(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Parquet => "parquet",
        }
    }
}

/// What [`export`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Exported {
    /// One per topic: the file and its rows.
    pub files: Vec<(PathBuf, usize)>,
    /// `columns.csv`, and `summary.json` if the log has a summary.
    pub sidecars: Vec<PathBuf>,
}

/// Writes the run's topics into `dir` (created if needed) in `format`.
pub fn export(run: &LoggedRun, dir: &Path, format: Format) -> Result<Exported, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    let mut out = Exported {
        files: Vec::new(),
        sidecars: Vec::new(),
    };
    let tables = tables(run);
    for t in &tables {
        let path = dir.join(format!("{}.{}", t.stem(), format.extension()));
        let written = match format {
            Format::Csv => csv::write_table(t, &path).map_err(|e| e.to_string()),
            #[cfg(feature = "parquet")]
            Format::Parquet => parquet::write_table(t, &path),
            #[cfg(not(feature = "parquet"))]
            Format::Parquet => Err(PARQUET_NOT_BUILT.to_string()),
        };
        written.map_err(|e| format!("{}: {e}", path.display()))?;
        out.files.push((path, t.rows()));
    }
    let cols = dir.join("columns.csv");
    csv::write_columns(&tables, format.extension(), &cols)
        .map_err(|e| format!("{}: {e}", cols.display()))?;
    out.sidecars.push(cols);
    if let Some(s) = &run.summary {
        let path = dir.join("summary.json");
        let text = serde_json::to_string_pretty(s).unwrap_or_default() + "\n";
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        out.sidecars.push(path);
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
