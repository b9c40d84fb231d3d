//! `qcbench.log._native`: the bench's own reader ([`qc_log::read_columns`]) for the Python
//! package. One function, `read`, returns a dict of plain values and numpy arrays that own the
//! reader's column vectors (no copy); a log that cannot be read raises the package's
//! `qcbench.log.LogError` with the reader's kind and message. Everything else (the checks, the
//! selection through the chunk indexes) is qc-log's, tested there.

use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;

use qc_log::columns::{Table, Values};
use qc_log::{read_columns, LogError, ReadOptions, Selection};

/// (kind, detail) of a reader error, as `qcbench.log.LogError` names them.
fn kind_and_detail(e: &LogError) -> (&'static str, String) {
    match e {
        LogError::Io { what, source, .. } => ("io", format!("{what}: {source}")),
        LogError::Mcap { what, source, .. } => ("io", format!("{what}: {source}")),
        LogError::NotMcap { detail, .. } => ("not-mcap", detail.clone()),
        LogError::Truncated { detail, .. } => ("truncated", detail.clone()),
        LogError::Corrupt { detail, .. } => ("damaged", detail.clone()),
        LogError::Content { detail, .. } => ("content", detail.clone()),
        LogError::Message { at, source, .. } => ("content", format!("{at}: {source}")),
        LogError::Ticks { source, .. } => ("content", source.to_string()),
        LogError::Internal { detail, .. } => ("internal", detail.clone()),
        other => ("io", other.to_string()),
    }
}

fn log_error(py: Python<'_>, path: &Bound<'_, PyAny>, e: &LogError) -> PyErr {
    let (kind, detail) = kind_and_detail(e);
    match py
        .import("qcbench.log._errors")
        .and_then(|m| m.getattr("LogError"))
        .and_then(|cls| cls.call1((path, kind, detail)))
    {
        Ok(err) => PyErr::from_value(err),
        Err(import_failed) => import_failed,
    }
}

/// One topic: (topic, [(name, type, unit, description, values)]), values a numpy array (a list
/// of str for text).
fn table_to_py<'py>(py: Python<'py>, t: Table) -> PyResult<Bound<'py, PyAny>> {
    let cols = PyList::empty(py);
    for c in t.columns {
        let ty = c.values.type_name();
        let values: Bound<'py, PyAny> = match c.values {
            Values::F64(v) => v.into_pyarray(py).into_any(),
            Values::U64(v) => v.into_pyarray(py).into_any(),
            Values::U32(v) => v.into_pyarray(py).into_any(),
            Values::Str(v) => PyList::new(py, v)?.into_any(),
        };
        cols.append((c.name, ty, c.unit, c.description, values))?;
    }
    Ok((t.topic, cols).into_pyobject(py)?.into_any())
}

/// read(path, topics=None, ticks=None, threads=None) -> dict
///
/// Reads a run log with the bench's reader; `topics` (a list of topic names) and `ticks` (a
/// pair `from, to`: the ticks `[from, to)`) select what is decoded, and on an intact file what
/// is read (the chunk indexes). Raises `qcbench.log.LogError` for a log that cannot be read.
#[pyfunction]
#[pyo3(signature = (path, topics=None, ticks=None, threads=None))]
fn read<'py>(
    py: Python<'py>,
    path: &Bound<'py, PyAny>,
    topics: Option<Vec<String>>,
    ticks: Option<(u64, u64)>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let fs_path: PathBuf = path.extract()?;
    if let Some((a, b)) = ticks {
        if a > b {
            return Err(PyValueError::new_err(format!(
                "ticks=({a}, {b}): the first tick is after the last"
            )));
        }
    }
    let sel = Selection { topics, ticks };
    let opts = ReadOptions {
        threads,
        skip_timing: false,
    };
    let run = py
        .detach(|| read_columns(&fs_path, &sel, &opts))
        .map_err(|e| log_error(py, path, &e))?;
    let out = PyDict::new(py);
    out.set_item("metadata", run.metadata)?;
    out.set_item("scenario_given", run.meta.scenario_given)?;
    out.set_item("scenario_resolved", run.meta.scenario_resolved)?;
    out.set_item("summary", run.summary_text)?;
    out.set_item("counts", run.counts)?;
    out.set_item("warnings", run.warnings)?;
    out.set_item("truncated", run.truncated)?;
    out.set_item("ticks", run.ticks)?;
    out.set_item("file_bytes", run.file_bytes)?;
    out.set_item("partial", run.partial)?;
    out.set_item("chunks_read", run.chunks_read)?;
    out.set_item("chunks_skipped", run.chunks_skipped)?;
    let tables = PyList::empty(py);
    for t in run.tables {
        tables.append(table_to_py(py, t)?)?;
    }
    out.set_item("tables", tables)?;
    Ok(out)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
