//! The reader, in its phases: [`scan`] reads the file once and hands each chunk to a pool of
//! workers that [`decode`] it; [`checks`] merges their outputs in file order and checks them
//! (schemas, the end of the stream, counts, metadata, one message per topic per tick);
//! [`assemble`] builds one record per tick.

use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use crate::TickTiming;
use qc_stages::TickRecord;

use super::error::{panic_text, LogError};
use super::format::RunMeta;

mod assemble;
mod checks;
mod decode;
mod scan;

/// A run read back from its log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LoggedRun {
    pub meta: RunMeta,
    /// One per tick, k = 0..N, assembled from the four physics topics.
    pub records: Vec<TickRecord>,
    /// One per tick when the run recorded timing (else empty).
    pub timing: Vec<TickTiming>,
    /// The `/summary` message.
    pub summary: Option<serde_json::Value>,
    /// Messages read per topic (every topic in the file, before any cut to whole ticks).
    pub counts: BTreeMap<String, u64>,
    /// Anything odd that did not prevent reading, e.g. a truncated file.
    pub warnings: Vec<String>,
    /// The file was not a complete MCAP file; `records` is its readable prefix.
    pub truncated: bool,
    /// Chunks not decompressed (`/timing`-only chunks with `ReadOptions::skip_timing`).
    pub skipped_chunks: usize,
    pub file_bytes: u64,
}

/// Options of [`read_run_with`].
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    /// Decoding threads (chunks are decompressed and parsed in parallel); None = one per core.
    pub threads: Option<usize>,
    /// Do not decode `/timing` (e.g. to score a run from its physics alone): its messages are
    /// only counted, `LoggedRun::timing` stays empty and only the count is checked.
    pub skip_timing: bool,
}

/// Reads a run log: metadata, attachments, every sample (bit-exact), timing and summary, and
/// checks that it holds exactly one message per topic per tick. See the module docs.
pub fn read_run(path: &Path) -> Result<LoggedRun, LogError> {
    read_run_with(path, &ReadOptions::default())
}

/// [`read_run`] with options.
pub fn read_run_with(path: &Path, opts: &ReadOptions) -> Result<LoggedRun, LogError> {
    match catch_unwind(AssertUnwindSafe(|| read_run_inner(path, opts))) {
        Ok(r) => r,
        Err(p) => Err(LogError::Internal {
            path: path.to_path_buf(),
            detail: format!("the reader panicked: {}", panic_text(&*p)),
        }),
    }
}

fn read_run_inner(path: &Path, opts: &ReadOptions) -> Result<LoggedRun, LogError> {
    let mut sc = scan::scan(path, opts)?;
    let mut merged = checks::merge(path, &mut sc, opts.skip_timing)?;
    let truncated = checks::truncated(path, &mut sc)?;
    let mut warnings = Vec::new();
    let tally = checks::tally(path, &sc, &merged, &mut warnings)?;
    let meta = checks::run_meta(path, &mut sc.top, truncated, sc.len, &mut warnings)?;
    let n = checks::ticks(path, &merged.outs, &tally, truncated)?;
    checks::end_warnings(&sc, &tally, n, truncated, &mut warnings);
    let (records, timing, summary) = assemble::assemble(&mut merged.outs, n);
    Ok(LoggedRun {
        meta,
        records,
        timing,
        summary,
        counts: tally.counts,
        warnings,
        truncated,
        skipped_chunks: sc.skipped_chunks,
        file_bytes: sc.len,
    })
}
