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
pub use reader_bench::{python_reader_bench, PythonFigures, ReaderBench, ReaderBenchError, Round};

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
    /// One per topic: the file and its rows (`fault.*` last, for a run with signal faults).
    pub files: Vec<(PathBuf, usize)>,
    /// `columns.csv`, `export.json`, and `summary.json` if the log has a summary.
    pub sidecars: Vec<PathBuf>,
}

/// Why an export was not written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    /// The folder the user named cannot take this export: it is a file (or a link), or it holds
    /// another run's export, which this one would mix with.
    #[error("{0}")]
    Refused(String),
    /// A file could not be written.
    #[error("{0}")]
    Write(String),
}

/// The file in an export's folder that names the log it was made from: a later export into
/// the folder must be of the same log.
pub const EXPORT_MARKER: &str = "export.json";

/// Writes the run's topics into `dir` in `format` (see [`export_log`]; no source named).
pub fn export(run: &LoggedRun, dir: &Path, format: Format) -> Result<Exported, ExportError> {
    export_log(run, None, dir, format)
}

/// The names an export of `run` writes (beside `export.json`).
fn names_of(tables: &[Table], summary: bool, format: Format) -> Vec<String> {
    let ext = format.extension();
    let mut names: Vec<String> = tables
        .iter()
        .map(|t| format!("{}.{ext}", t.stem()))
        .collect();
    names.push("columns.csv".into());
    if summary {
        names.push("summary.json".into());
    }
    names
}

/// Whether `dir` may take an export of `source`: a folder that does not exist, or a real folder
/// (not a link) that holds no export, or one of the same log (`export.json`). A folder with files
/// of an export's names but no marker holds an export of an unknown run: refused too.
fn check_dir(dir: &Path, source: Option<&Path>, names: &[String]) -> Result<bool, ExportError> {
    let refused = |why: String| Err(ExportError::Refused(format!("{}: {why}", dir.display())));
    let m = match std::fs::symlink_metadata(dir) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return refused(format!("cannot read: {e}")),
    };
    if m.file_type().is_symlink() {
        return refused("is a symbolic link: an export writes into a folder of its own".into());
    }
    if !m.is_dir() {
        return refused(
            "exists and is not a folder (--out names the folder to export into)".into(),
        );
    }
    let marker = dir.join(EXPORT_MARKER);
    if let Ok(text) = std::fs::read_to_string(&marker) {
        let of: Option<String> = serde_json::from_str::<serde_json::Value>(&text)
            .ok()
            .and_then(|v| v.get("log").and_then(|l| l.as_str()).map(str::to_string));
        let ours = source.map(|s| s.display().to_string());
        if of == ours {
            return Ok(true);
        }
        return refused(format!(
            "holds the export of another run ({}): an export into it would mix the two runs' files; give another --out",
            of.unwrap_or_else(|| "a log it does not name".into())
        ));
    }
    if let Some(n) = names
        .iter()
        .find(|n| std::fs::symlink_metadata(dir.join(n)).is_ok())
    {
        return refused(format!(
            "holds `{n}`, a file of an export of an unknown run: an export into it would mix the two; give another --out"
        ));
    }
    Ok(true)
}

/// Writes the run's topics into `dir` in `format`: one file per topic (the `/fault` messages as
/// `fault.*` when the run has signal faults: [`tables`]), `columns.csv`, `summary.json`, and
/// `export.json` naming `source` (the log). The files are written into a new private folder
/// beside `dir` and renamed into place (the folder itself when `dir` does not exist, else each
/// file): nothing is written through a link planted in `dir`, and a folder that holds another
/// run's export, or that is a file, is refused ([`ExportError::Refused`]).
pub fn export_log(
    run: &LoggedRun,
    source: Option<&Path>,
    dir: &Path,
    format: Format,
) -> Result<Exported, ExportError> {
    let write_err = |p: &Path, e: String| ExportError::Write(format!("{}: {e}", p.display()));
    let tables = tables(run);
    let names = names_of(&tables, run.summary.is_some(), format);
    let exists = check_dir(dir, source, &names)?;
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent)
        .map_err(|e| write_err(&parent, format!("cannot create: {e}")))?;
    let stage = tempfile::Builder::new()
        .prefix(".qcbench-export-")
        .tempdir_in(&parent)
        .map_err(|e| write_err(&parent, format!("cannot create a folder in it: {e}")))?;
    let mut staged = Vec::new();
    for t in &tables {
        let name = format!("{}.{}", t.stem(), format.extension());
        let path = stage.path().join(&name);
        let written = match format {
            Format::Csv => csv::write_table(t, &path).map_err(|e| e.to_string()),
            #[cfg(feature = "parquet")]
            Format::Parquet => parquet::write_table(t, &path).map_err(|e| e.to_string()),
            #[cfg(not(feature = "parquet"))]
            Format::Parquet => Err(PARQUET_NOT_BUILT.to_string()),
        };
        written.map_err(|e| write_err(&dir.join(&name), e))?;
        staged.push((name, Some(t.rows())));
    }
    csv::write_columns(
        &tables,
        format.extension(),
        &stage.path().join("columns.csv"),
    )
    .map_err(|e| write_err(&dir.join("columns.csv"), e.to_string()))?;
    staged.push(("columns.csv".into(), None));
    if let Some(s) = &run.summary {
        let text = serde_json::to_string_pretty(s).unwrap_or_default() + "\n";
        std::fs::write(stage.path().join("summary.json"), text)
            .map_err(|e| write_err(&dir.join("summary.json"), e.to_string()))?;
        staged.push(("summary.json".into(), None));
    }
    let marker = serde_json::json!({
        "log": source.map(|s| s.display().to_string()),
        "format": format.extension(),
        "files": staged.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(),
    });
    std::fs::write(stage.path().join(EXPORT_MARKER), marker.to_string() + "\n")
        .map_err(|e| write_err(&dir.join(EXPORT_MARKER), e.to_string()))?;
    staged.push((EXPORT_MARKER.into(), None));
    if exists {
        // rename(2) replaces the entry of the name (a link planted there), never its target.
        for (name, _) in &staged {
            std::fs::rename(stage.path().join(name), dir.join(name))
                .map_err(|e| write_err(&dir.join(name), format!("cannot move into place: {e}")))?;
        }
    } else {
        use std::os::unix::fs::PermissionsExt;
        let kept = stage.keep();
        let _ = std::fs::set_permissions(&kept, std::fs::Permissions::from_mode(0o755));
        if let Err(e) = std::fs::rename(&kept, dir) {
            let _ = std::fs::remove_dir_all(&kept);
            return Err(write_err(dir, format!("cannot move into place: {e}")));
        }
    }
    let mut out = Exported {
        files: Vec::new(),
        sidecars: Vec::new(),
    };
    for (name, rows) in staged {
        match rows {
            Some(r) => out.files.push((dir.join(name), r)),
            None => out.sidecars.push(dir.join(name)),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
