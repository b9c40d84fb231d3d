//! The Python reader's time on the log of `bench log-bench`, beside the bench's own full read
//! of the same file in the same invocation: `qcbench.log.read` (the official `mcap` reader and
//! orjson) and the fast path, the file's Parquet export read by pandas.

use std::fmt;
use std::path::Path;
use std::process::Command;

use serde::Deserialize;

use super::{export, Format};
use qc_log::read_run;

/// Times `qcbench.log.read(argv[1])` and, if pandas and pyarrow are there, `read_parquet` of
/// every file in argv[2]; prints one JSON object.
const SCRIPT: &str = r#"
import json, os, sys, time
t0 = time.perf_counter()
import qcbench.log
t1, c1 = time.perf_counter(), time.process_time()
run = qcbench.log.read(sys.argv[1])
t2, c2 = time.perf_counter(), time.process_time()
out = {"import_s": t1 - t0, "read_s": t2 - t1, "read_cpu_s": c2 - c1, "ticks": run.ticks,
       "parquet_s": None, "parquet_error": None}
try:
    import pandas as pd
    t3 = time.perf_counter()
    rows = [len(pd.read_parquet(os.path.join(sys.argv[2], f)))
            for f in sorted(os.listdir(sys.argv[2])) if f.endswith(".parquet")]
    out["parquet_s"] = time.perf_counter() - t3
    if rows != [run.ticks] * len(rows):
        out["parquet_error"] = f"the Parquet files have {rows} rows, the log {run.ticks} ticks"
except ImportError as e:
    out["parquet_error"] = f"not measured: {e}"
print(json.dumps(out))
"#;

/// What the script printed.
#[derive(Debug, Clone, Deserialize)]
pub struct PythonFigures {
    pub import_s: f64,
    pub read_s: f64,
    pub read_cpu_s: f64,
    pub ticks: u64,
    pub parquet_s: Option<f64>,
    pub parquet_error: Option<String>,
}

/// The Python figures beside the bench's full read of the same file.
#[derive(Debug, Clone)]
pub struct ReaderBench {
    pub python: PythonFigures,
    pub bench_read_s: f64,
    pub bench_read_cpu_s: f64,
}

impl fmt::Display for ReaderBench {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = &self.python;
        writeln!(
            f,
            "  python qcbench.log.read: {:.3} s wall, {:.3} s CPU ({} ticks, every topic, checked; import {:.2} s)",
            p.read_s, p.read_cpu_s, p.ticks, p.import_s
        )?;
        writeln!(
            f,
            "    = {:.1}x the bench's full read's wall time, {:.1}x its CPU time",
            p.read_s / self.bench_read_s,
            p.read_cpu_s / self.bench_read_cpu_s
        )?;
        match (p.parquet_s, &p.parquet_error) {
            (Some(s), None) => write!(
                f,
                "  python pandas.read_parquet of the `bench export --format parquet` files: {s:.3} s wall ({:.2}x the bench's full read)",
                s / self.bench_read_s
            ),
            (_, Some(e)) => write!(f, "  python pandas.read_parquet: {e}"),
            (None, None) => write!(f, "  python pandas.read_parquet: not measured"),
        }
    }
}

/// Exports `log` as Parquet into `dir` (a scratch folder), runs the script with `python` and
/// returns its figures beside the bench's (`bench_read_s`, `bench_read_cpu_s`).
pub fn python_reader_bench(
    log: &Path,
    dir: &Path,
    python: &str,
    bench_read_s: f64,
    bench_read_cpu_s: f64,
) -> Result<ReaderBench, String> {
    let run = read_run(log).map_err(|e| e.to_string())?;
    export(&run, dir, Format::Parquet).map_err(|e| e.to_string())?;
    drop(run);
    let out = Command::new(python)
        .args(["-c", SCRIPT])
        .arg(log)
        .arg(dir)
        .output()
        .map_err(|e| format!("cannot start `{python}`: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or("").to_string();
        return Err(format!(
            "`{python}` could not read the log with qcbench.log: {last} (pip install './python[pandas,parquet]', or PYTHONPATH=python)"
        ));
    }
    let python: PythonFigures = serde_json::from_slice(&out.stdout)
        .map_err(|e| format!("the Python benchmark printed no figures ({e})"))?;
    Ok(ReaderBench {
        python,
        bench_read_s,
        bench_read_cpu_s,
    })
}
