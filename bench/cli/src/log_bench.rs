//! `bench log-bench`: the log's benchmark (write and read a synthetic run; the Python reader
//! on the same file, side by side with the bench's read, in rounds).

use crate::error::CliError;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct LogBenchArgs {
    /// Ticks of the synthetic run (600,000 = 600 s at 1 kHz).
    #[arg(long, default_value_t = 600_000)]
    pub ticks: u64,
    /// Folder for the file (the file is removed afterwards); default: a private temporary
    /// folder, removed afterwards.
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// The Python that times `qcbench.log.read` on the same file (and pandas on its Parquet
    /// export); "none" to skip. A Python without qcbench.log is reported, not an error,
    /// unless given here.
    #[arg(long, value_name = "PYTHON")]
    pub python: Option<String>,
    /// Rounds of the bench's full read and the Python reader's, side by side (the figures are
    /// their medians).
    #[arg(long, default_value_t = 5, value_name = "N")]
    pub rounds: usize,
}

/// `bench log-bench`: write and read a synthetic log, print the size and the times.
pub fn execute(a: &LogBenchArgs) -> Result<(), CliError> {
    let temporary;
    let dir = match &a.dir {
        Some(d) => d.as_path(),
        None => {
            temporary = qc_session::private_tmp::dir("qcbench-log-bench-")
                .map_err(|e| CliError::run(e.to_string()))?;
            temporary.path()
        }
    };
    let f = qc_log::bench_log(a.ticks, dir).map_err(|e| CliError::run(e.to_string()))?;
    println!("{f}");
    if a.python.as_deref() == Some("none") {
        return Ok(());
    }
    let python = a.python.as_deref().unwrap_or("python3");
    let scratch = dir.join("mcap-bench-parquet");
    let r = qc_suites::export::python_reader_bench(&f.path, &scratch, python, a.rounds);
    let _ = std::fs::remove_dir_all(&scratch);
    match r {
        Ok(r) => println!("{r}"),
        Err(e) if a.python.is_none() => println!("  python reader: not measured: {e}"),
        Err(e) => return Err(CliError::run(e.to_string())),
    }
    Ok(())
}
