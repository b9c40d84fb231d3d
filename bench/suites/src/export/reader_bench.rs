//! The Python reader's time on the log of `bench log-bench`, side by side with the bench's own
//! full read of the same file in the same invocation: `qcbench.log.read` (the bench's reader
//! through the package's native extension) reading the whole log, then one topic over 1 s of
//! it (the chunk index: only the chunks that hold it), its peak memory against the columns' own
//! bytes, and the fast path of before, the file's Parquet export read by pandas.
//!
//! Rounds: each round reads the file once with the bench's `read_run` and then runs the Python
//! script in a new interpreter (so that its peak memory is the read's); the figures are the
//! medians over the rounds, which the shared machine's noise moves least.

use std::fmt;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

use serde::Deserialize;

use super::{export, ExportError, Format};
use qc_log::{read_run, LogError};

/// The topic and ticks of the selective read: 1 s in the middle of the log.
const ONE_TOPIC: &str = "/plant";

/// One round in Python: `qcbench.log.read(argv[1])` (its peak memory: the process's peak RSS,
/// `VmHWM`, after it minus its RSS before it, against the columns' bytes), then `read(argv[1], topics=[argv[3]], ticks=(argv[4], argv[5]))`, and, when
/// argv[2] is not "-", pandas' read_parquet of every file in argv[2]; prints one JSON object.
const SCRIPT: &str = r#"
import json, os, sys, time, warnings
# /proc/self/status in bytes. VmHWM: this process image's own peak RSS (getrusage's ru_maxrss
# keeps that of the bench, which forked it, across exec: a read's growth over it reads as 0).
def status(key):
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) * 1024 for l in f if l.startswith(key + ":"))
t0 = time.perf_counter()
import numpy, qcbench.log
t1 = time.perf_counter()
rss0 = status("VmRSS")
c1, t1 = time.process_time(), time.perf_counter()
run = qcbench.log.read(sys.argv[1])
t2, c2 = time.perf_counter(), time.process_time()
rss1 = status("VmHWM")
cols = sum(run.topic(t).nbytes for t in run.topics)
out = {"import_s": t1 - t0, "read_s": t2 - t1, "read_cpu_s": c2 - c1, "ticks": run.ticks,
       "column_bytes": cols, "peak_growth_bytes": rss1 - rss0, "peak_rss_bytes": rss1,
       "chunks": run.chunks_read + run.chunks_skipped}
lo, hi = int(sys.argv[4]), int(sys.argv[5])
c3, t3 = time.process_time(), time.perf_counter()
part = qcbench.log.read(sys.argv[1], topics=[sys.argv[3]], ticks=(lo, hi))
t4, c4 = time.perf_counter(), time.process_time()
same = all(numpy.array_equal(part.topic(sys.argv[3])[c].view("u8"),
                             run.topic(sys.argv[3])[c][lo:hi].view("u8"))
           for c in run.topic(sys.argv[3]).columns)
out.update({"one_s": t4 - t3, "one_cpu_s": c4 - c3, "one_rows": len(part.topic(sys.argv[3])),
            "one_chunks": part.chunks_read, "one_same": same,
            "parquet_s": None, "parquet_error": None})
del run, part
if sys.argv[2] != "-":
    try:
        import pandas as pd
        t5 = time.perf_counter()
        rows = [len(pd.read_parquet(os.path.join(sys.argv[2], f)))
                for f in sorted(os.listdir(sys.argv[2])) if f.endswith(".parquet")]
        out["parquet_s"] = time.perf_counter() - t5
        if rows != [out["ticks"]] * len(rows):
            out["parquet_error"] = f"the Parquet files have {rows} rows, the log {out['ticks']} ticks"
    except ImportError as e:
        out["parquet_error"] = f"not measured: {e}"
print(json.dumps(out))
"#;

/// What the script printed (one round).
#[derive(Debug, Clone, Deserialize)]
pub struct PythonFigures {
    pub import_s: f64,
    pub read_s: f64,
    pub read_cpu_s: f64,
    pub ticks: u64,
    pub column_bytes: u64,
    /// The process's peak RSS (`VmHWM`) after the read minus its RSS before it (after the
    /// imports).
    pub peak_growth_bytes: u64,
    pub peak_rss_bytes: u64,
    pub chunks: u64,
    pub one_s: f64,
    pub one_cpu_s: f64,
    pub one_rows: u64,
    pub one_chunks: u64,
    /// The selective read's rows equal the full read's, bit for bit.
    pub one_same: bool,
    pub parquet_s: Option<f64>,
    pub parquet_error: Option<String>,
}

/// One round: the bench's full read, then the Python figures.
#[derive(Debug, Clone)]
pub struct Round {
    pub bench_read_s: f64,
    pub bench_read_cpu_s: f64,
    pub python: PythonFigures,
}

/// The rounds, and the selective read's topic and ticks.
#[derive(Debug, Clone)]
pub struct ReaderBench {
    pub rounds: Vec<Round>,
    pub topic: &'static str,
    pub ticks: (u64, u64),
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

impl ReaderBench {
    fn med(&self, f: impl Fn(&Round) -> f64) -> f64 {
        median(self.rounds.iter().map(f).collect())
    }

    /// Medians: the bench's full read (wall, CPU), Python's full read (wall, CPU), the
    /// selective read (wall, CPU), the peak growth over the columns' bytes.
    pub fn medians(&self) -> [f64; 7] {
        [
            self.med(|r| r.bench_read_s),
            self.med(|r| r.bench_read_cpu_s),
            self.med(|r| r.python.read_s),
            self.med(|r| r.python.read_cpu_s),
            self.med(|r| r.python.one_s),
            self.med(|r| r.python.one_cpu_s),
            self.med(|r| r.python.peak_growth_bytes as f64 / r.python.column_bytes.max(1) as f64),
        ]
    }
}

const MIB: f64 = 1048576.0;

impl fmt::Display for ReaderBench {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [b_s, b_cpu, p_s, p_cpu, o_s, o_cpu, mem] = self.medians();
        let Some(last) = self.rounds.last().map(|r| &r.python) else {
            return write!(f, "  python reader: no round");
        };
        let n = self.rounds.len();
        writeln!(
            f,
            "  python qcbench.log.read (the bench's reader, native), medians of {n} rounds side by side with the bench's read:"
        )?;
        writeln!(
            f,
            "    bench read_run:  {b_s:.3} s wall, {b_cpu:.3} s CPU (rounds: {})",
            self.rounds
                .iter()
                .map(|r| format!("{:.2}", r.bench_read_cpu_s))
                .collect::<Vec<_>>()
                .join(" ")
        )?;
        writeln!(
            f,
            "    python, whole log: {p_s:.3} s wall, {p_cpu:.3} s CPU (rounds: {}; {} ticks, every topic, checked; import {:.2} s)",
            self.rounds
                .iter()
                .map(|r| format!("{:.2}", r.python.read_cpu_s))
                .collect::<Vec<_>>()
                .join(" "),
            last.ticks,
            last.import_s
        )?;
        writeln!(
            f,
            "      = {:.2}x the bench's full read's CPU time, {:.2}x its wall time (target: CPU within 1.3x)",
            p_cpu / b_cpu,
            p_s / b_s
        )?;
        writeln!(
            f,
            "    python, one topic of 1 s ({}, ticks {}..{}): {:.4} s wall, {:.4} s CPU, {} rows, {} of {} chunks read, the same values",
            self.topic, self.ticks.0, self.ticks.1, o_s, o_cpu, last.one_rows, last.one_chunks, last.chunks
        )?;
        writeln!(
            f,
            "      = {:.2} % of the whole read's wall time, {:.2} % of its CPU time (target: within 5 %)",
            100.0 * o_s / p_s,
            100.0 * o_cpu / p_cpu
        )?;
        writeln!(
            f,
            "    peak memory: the read grew the process's peak RSS by {:.1} MiB for {:.1} MiB of columns = {mem:.2}x (peak RSS {:.1} MiB; target: within 2x)",
            last.peak_growth_bytes as f64 / MIB,
            last.column_bytes as f64 / MIB,
            last.peak_rss_bytes as f64 / MIB
        )?;
        let parquet = self.rounds.iter().find_map(|r| r.python.parquet_s);
        match (parquet, &last.parquet_error) {
            (_, Some(e)) => write!(f, "  python pandas.read_parquet: {e}"),
            (Some(s), None) => write!(
                f,
                "  python pandas.read_parquet of the `bench export --format parquet` files: {s:.3} s wall ({:.2}x the bench's full read)",
                s / b_s
            ),
            (None, None) => write!(f, "  python pandas.read_parquet: not measured"),
        }
    }
}

/// Why the reader benchmark has no figures (a failed run).
#[derive(Debug, thiserror::Error)]
pub enum ReaderBenchError {
    /// The log does not read.
    #[error(transparent)]
    Log(#[from] LogError),
    /// Its Parquet export was not written.
    #[error(transparent)]
    Export(#[from] ExportError),
    /// The Python interpreter cannot be started.
    #[error("cannot start `{python}`: {source}")]
    Start {
        python: String,
        source: std::io::Error,
    },
    /// The Python script failed: the last line of its stderr, as Python wrote it.
    #[error("`{python}` could not read the log with qcbench.log: {last} (pip install './python[pandas,parquet]')")]
    Python { python: String, last: String },
    /// The script's output is not its figures.
    #[error("the Python benchmark printed no figures ({0})")]
    Figures(serde_json::Error),
    /// The Python reader's selective read differs from its whole read.
    #[error("the selective read of {ONE_TOPIC} ticks {from}..{to} gave {rows} rows that differ from the whole read's")]
    Selective { from: u64, to: u64, rows: u64 },
}

/// Exports `log` as Parquet into `dir` (a scratch folder), then `rounds` rounds of the bench's
/// full read and the script with `python`; returns their figures.
pub fn python_reader_bench(
    log: &Path,
    dir: &Path,
    python: &str,
    rounds: usize,
) -> Result<ReaderBench, ReaderBenchError> {
    let run = read_run(log)?;
    let n = run.records.len() as u64;
    export(&run, dir, Format::Parquet)?;
    drop(run);
    let from = n / 2;
    let ticks = (from, (from + 1000).min(n));
    let mut out = ReaderBench {
        rounds: Vec::new(),
        topic: ONE_TOPIC,
        ticks,
    };
    for i in 0..rounds.max(1) {
        let (c0, t0) = (qc_rt::process_cpu_seconds(), Instant::now());
        let run = read_run(log)?;
        let (bench_read_s, bench_read_cpu_s) = (
            t0.elapsed().as_secs_f64(),
            qc_rt::process_cpu_seconds() - c0,
        );
        drop(run);
        // pandas' Parquet read once, in the first round
        let parquet = if i == 0 {
            dir.as_os_str()
        } else {
            "-".as_ref()
        };
        let o = Command::new(python)
            .args(["-c", SCRIPT])
            .arg(log)
            .arg(parquet)
            .arg(ONE_TOPIC)
            .arg(ticks.0.to_string())
            .arg(ticks.1.to_string())
            .output()
            .map_err(|source| ReaderBenchError::Start {
                python: python.into(),
                source,
            })?;
        if !o.status.success() {
            let err = String::from_utf8_lossy(&o.stderr);
            let last = err.lines().last().unwrap_or("").to_string();
            return Err(ReaderBenchError::Python {
                python: python.into(),
                last,
            });
        }
        let python: PythonFigures =
            serde_json::from_slice(&o.stdout).map_err(ReaderBenchError::Figures)?;
        if !python.one_same || python.one_rows != ticks.1 - ticks.0 {
            return Err(ReaderBenchError::Selective {
                from: ticks.0,
                to: ticks.1,
                rows: python.one_rows,
            });
        }
        out.rounds.push(Round {
            bench_read_s,
            bench_read_cpu_s,
            python,
        });
    }
    Ok(out)
}
