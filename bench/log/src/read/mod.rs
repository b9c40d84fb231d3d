//! The reader, in its phases: [`scan`] reads the file once and hands each chunk to a pool of
//! workers that [`decode`] it; [`checks`] merges their outputs in file order and checks them
//! (schemas, the end of the stream, counts, metadata, one message per topic per tick);
//! [`assemble`] builds one record per tick.

use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use crate::fault_log::LoggedFault;
use crate::TickTiming;
use qc_stages::TickRecord;

use super::error::{panic_text, LogError};
use super::format::RunMeta;

mod assemble;
mod checks;
mod cols;
mod decode;
mod scan;

pub(crate) use cols::{FaultCols, SampleCols, TickRange};
use decode::FAULT;
pub(crate) use decode::{Filter, SAMPLE_TOPICS};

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
    /// The `/fault` messages of the complete ticks, in file order, when the log has a `/fault`
    /// channel (a run with signal faults); None otherwise.
    pub faults: Option<Vec<LoggedFault>>,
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
    let filter = Filter::all(opts.skip_timing);
    let mut r = read_checked(path, opts, &filter)?;
    let (records, timing, summary) = assemble::records(&mut r.merged, r.n);
    let faults = r.merged.has_channel(FAULT).then(|| {
        let f = &r.merged.fault;
        (0..f.len())
            .map(|i| LoggedFault {
                tick: f.ticks[i],
                fault: f.fault[i] as usize,
                channel: f.channel[i].clone(),
                kind: f.kind[i].clone(),
                before: f.before[i],
                after: f.after[i],
            })
            .collect()
    });
    Ok(LoggedRun {
        meta: r.meta,
        records,
        timing,
        summary,
        faults,
        counts: r.tally.counts,
        warnings: r.warnings,
        truncated: r.truncated,
        skipped_chunks: r.sc.skipped_chunks,
        file_bytes: r.sc.len,
    })
}

/// A read through every check, before assembly.
struct Checked {
    sc: scan::Scanned,
    merged: checks::Merged,
    tally: checks::Tally,
    meta: RunMeta,
    /// The `qcbench` metadata record as written.
    metadata: BTreeMap<String, String>,
    warnings: Vec<String>,
    truncated: bool,
    /// The complete ticks of the log.
    n: usize,
}

/// Scans, merges and checks the file; the decoded samples are those of `filter`, cut to the
/// complete ticks.
fn read_checked(path: &Path, opts: &ReadOptions, filter: &Filter) -> Result<Checked, LogError> {
    let mut merger = checks::Merger::new(path, *filter);
    let mut sc = scan::scan(path, opts, filter, &mut merger)?;
    let mut merged = merger.finish()?;
    let truncated = checks::truncated(path, &mut sc)?;
    let mut warnings = Vec::new();
    let tally = checks::tally(path, &sc, &merged, &mut warnings)?;
    let metadata = sc.top.qcbench.clone().unwrap_or_default();
    let meta = checks::run_meta(path, &mut sc.top, truncated, sc.len, &mut warnings)?;
    let n = checks::ticks(path, &merged, &tally, truncated, filter)?;
    checks::end_warnings(&sc, &tally, n, truncated, &mut warnings);
    for s in merged.samples.iter_mut() {
        let keep = s.ticks.iter().take_while(|&&k| k < n as u64).count();
        s.truncate(keep);
    }
    merged.fault.keep_ticks_before(n as u64);
    Ok(Checked {
        sc,
        merged,
        tally,
        meta,
        metadata,
        warnings,
        truncated,
        n,
    })
}

/// The decoded samples of a selective read, as columns, and what the checks found.
pub(crate) struct Decoded {
    /// The four physics topics and `/timing` (empty where not selected).
    pub(crate) samples: [SampleCols; 5],
    /// `/fault`, when the log has the channel (selected or not: then empty).
    pub(crate) fault: Option<FaultCols>,
    /// Which of [`SAMPLE_TOPICS`] the log has a channel of.
    pub(crate) has_channel: [bool; 6],
    pub(crate) summary: Option<serde_json::Value>,
    pub(crate) summary_text: Option<String>,
    pub(crate) meta: RunMeta,
    pub(crate) metadata: BTreeMap<String, String>,
    pub(crate) counts: BTreeMap<String, u64>,
    pub(crate) warnings: Vec<String>,
    pub(crate) truncated: bool,
    pub(crate) ticks: usize,
    pub(crate) file_bytes: u64,
    pub(crate) partial: bool,
    pub(crate) chunks_read: usize,
    pub(crate) chunks_skipped: usize,
}

/// Reads what `filter` selects, with every check that applies (see [`crate::columns`]).
pub(crate) fn read_decoded(
    path: &Path,
    opts: &ReadOptions,
    filter: &Filter,
) -> Result<Decoded, LogError> {
    let r = match catch_unwind(AssertUnwindSafe(|| read_checked(path, opts, filter))) {
        Ok(r) => r?,
        Err(p) => {
            return Err(LogError::Internal {
                path: path.to_path_buf(),
                detail: format!("the reader panicked: {}", panic_text(&*p)),
            })
        }
    };
    let mut merged = r.merged;
    let has_channel = std::array::from_fn(|i| merged.has_channel(i));
    let summary = merged.summary.pop();
    Ok(Decoded {
        fault: has_channel[FAULT].then(|| std::mem::take(&mut merged.fault)),
        samples: merged.samples,
        has_channel,
        summary_text: summary.as_ref().map(|s| s.text.clone()),
        summary: summary.map(|s| s.value),
        meta: r.meta,
        metadata: r.metadata,
        counts: r.tally.counts,
        warnings: r.warnings,
        truncated: r.truncated,
        ticks: r.n,
        file_bytes: r.sc.len,
        partial: r.sc.partial,
        chunks_read: merged.items,
        chunks_skipped: r.sc.skipped_chunks,
    })
}
