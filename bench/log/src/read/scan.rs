//! Reader, phase 1a: one pass over the file. The top-level records (metadata, attachments,
//! statistics) are kept; each chunk (and each run of loose records of an unchunked file) is
//! handed to a pool of workers that decompress and decode it ([`super::decode`]); their
//! results come back indexed in file order.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::File;
use std::io::{Seek, SeekFrom};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::Mutex;

use crossbeam::channel::{self, Receiver, Sender};
use mcap::records::{op, ChunkHeader, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;

use super::decode::{decode_work, ChunkOut, Kind, WorkError};
use super::ReadOptions;
use crate::error::{corrupt, io_err, panic_text, LogError};
use crate::format::{READ_BLOCK, SCENARIO_GIVEN, SCENARIO_RESOLVED, TICK_NS, TIMING_TOPIC};
use crate::open::{open_mcap, read_retry, read_summary_section};

/// The top-level records of the file.
#[derive(Default)]
pub(super) struct TopLevel {
    pub(super) qcbench: Option<BTreeMap<String, String>>,
    pub(super) summary_md: Option<BTreeMap<String, String>>,
    pub(super) given: Option<String>,
    pub(super) resolved: Option<String>,
    pub(super) stats: Option<mcap::records::Statistics>,
    pub(super) data_end: bool,
    pub(super) records: u64,
}

/// What the pass over the file found.
pub(super) struct Scanned {
    pub(super) len: u64,
    /// The file ends with the MCAP magic.
    pub(super) intact: bool,
    pub(super) top: TopLevel,
    /// One per work item, in file order (e.g. "chunk #3 (log times ...)").
    pub(super) labels: Vec<String>,
    /// The decoded work items, by index into `labels` (None: never decoded).
    pub(super) results: Vec<Option<Result<ChunkOut, WorkError>>>,
    /// How the record stream ended, if not cleanly (a cut or a damaged file).
    pub(super) stream_error: Option<McapError>,
    /// `/timing`-only chunks not decompressed (`ReadOptions::skip_timing`).
    pub(super) skipped_chunks: usize,
    /// `/timing` messages in the file by its statistics (for the count of skipped chunks).
    pub(super) timing_total: u64,
}

struct Work {
    idx: usize,
    bytes: Vec<u8>,
}

/// Reads the whole file once and decodes its chunks on `opts.threads` workers.
pub(super) fn scan(path: &Path, opts: &ReadOptions) -> Result<Scanned, LogError> {
    let (mut file, len, intact) = open_mcap(path)?;
    let threads = opts
        .threads
        .unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        })
        .clamp(1, 64);
    // Physics only: chunks of /timing alone (known from the chunk index) are not decoded.
    let (skip_sigs, timing_total) = if opts.skip_timing && intact {
        let r = timing_only_chunks(&mut file, len, path);
        file.seek(SeekFrom::Start(0))
            .map_err(io_err(path, "seeking in the log"))?;
        r
    } else {
        (Vec::new(), 0)
    };
    let defs: Mutex<HashMap<u16, Kind>> = Mutex::new(HashMap::new());
    let mut st = ScanState {
        path,
        top: TopLevel::default(),
        labels: Vec::new(),
        loose: Vec::new(),
        chunk_no: 0,
        skipped_chunks: 0,
        skip_sigs,
        stream_error: None,
    };
    let mut results: Vec<Option<Result<ChunkOut, WorkError>>> = Vec::new();
    let mut top_error = None;
    std::thread::scope(|s| {
        let (work_tx, work_rx) = channel::bounded::<Work>(threads * 2);
        let (res_tx, res_rx) = channel::unbounded::<(usize, Result<ChunkOut, WorkError>)>();
        for _ in 0..threads {
            let (work_rx, res_tx, defs) = (work_rx.clone(), res_tx.clone(), &defs);
            let skip_timing = opts.skip_timing;
            s.spawn(move || worker(work_rx, res_tx, defs, skip_timing));
        }
        drop(work_rx);
        drop(res_tx);
        top_error = st.read_stream(&mut file, len, &work_tx).err();
        if top_error.is_none() {
            st.flush_loose("after", &work_tx);
        }
        drop(work_tx);
        results.resize_with(st.labels.len(), || None);
        for (idx, r) in res_rx {
            if let Some(slot) = results.get_mut(idx) {
                *slot = Some(r);
            }
        }
    });
    if let Some(e) = top_error {
        return Err(e);
    }
    Ok(Scanned {
        len,
        intact,
        top: st.top,
        labels: st.labels,
        results,
        stream_error: st.stream_error,
        skipped_chunks: st.skipped_chunks,
        timing_total,
    })
}

/// A decoding thread: work items in, results out (a panic is reported as a damaged item).
fn worker(
    work_rx: Receiver<Work>,
    res_tx: Sender<(usize, Result<ChunkOut, WorkError>)>,
    defs: &Mutex<HashMap<u16, Kind>>,
    skip_timing: bool,
) {
    for w in work_rx {
        let r = catch_unwind(AssertUnwindSafe(|| {
            decode_work(&w.bytes, defs, skip_timing)
        }))
        .unwrap_or_else(|p| {
            Err(WorkError::Corrupt(format!(
                "internal error (panic) decoding it: {}",
                panic_text(&*p)
            )))
        });
        if res_tx.send((w.idx, r)).is_err() {
            break;
        }
    }
}

/// The pass over the top-level records.
struct ScanState<'a> {
    path: &'a Path,
    top: TopLevel,
    labels: Vec<String>,
    /// Loose (unchunked) records not yet handed to a worker.
    loose: Vec<u8>,
    chunk_no: usize,
    skipped_chunks: usize,
    /// Per chunk in file order: the signature of a `/timing`-only chunk to skip.
    skip_sigs: Vec<Option<ChunkSig>>,
    stream_error: Option<McapError>,
}

impl ScanState<'_> {
    /// Reads records to the end of the stream (or its first error, kept in `stream_error`).
    /// An error here (I/O, a bad top-level record) ends the read; a worker pool that is gone
    /// ends the pass early (its missing result is reported afterwards).
    fn read_stream(
        &mut self,
        file: &mut File,
        len: u64,
        tx: &Sender<Work>,
    ) -> Result<(), LogError> {
        let limit = usize::try_from(len).unwrap_or(usize::MAX).max(64);
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_emit_chunks(true)
                .with_validate_data_section_crc(true)
                .with_validate_summary_section_crc(true)
                .with_record_length_limit(limit),
        );
        while let Some(ev) = reader.next_event() {
            match ev {
                Err(e) => {
                    self.stream_error = Some(e);
                    return Ok(());
                }
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let buf = reader.insert(need.max(READ_BLOCK));
                    let n = read_retry(file, buf).map_err(io_err(self.path, "reading the log"))?;
                    reader.notify_read(n);
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    self.top.records += 1;
                    if !self.on_record(opcode, data, tx)? {
                        return Ok(());
                    }
                }
            }
        }
        Ok(())
    }

    /// One top-level record; false when the workers are gone.
    fn on_record(&mut self, opcode: u8, data: &[u8], tx: &Sender<Work>) -> Result<bool, LogError> {
        match opcode {
            op::CHUNK => self.on_chunk(data, tx),
            op::MESSAGE | op::SCHEMA | op::CHANNEL if !self.top.data_end => {
                record_bytes(opcode, data, &mut self.loose);
                Ok(self.loose.len() <= READ_BLOCK || self.flush_loose("before", tx))
            }
            op::METADATA | op::ATTACHMENT | op::STATISTICS => {
                self.on_top_record(opcode, data)?;
                Ok(true)
            }
            op::DATA_END => {
                self.top.data_end = true;
                Ok(true)
            }
            _ => Ok(true),
        }
    }

    /// A chunk: skipped (`/timing` only, with `skip_timing`) or handed to a worker.
    fn on_chunk(&mut self, data: &[u8], tx: &Sender<Work>) -> Result<bool, LogError> {
        if !self.flush_loose("before", tx) {
            return Ok(false);
        }
        let chunk_no = self.chunk_no;
        let label = match mcap::parse_record(op::CHUNK, data) {
            Ok(Record::Chunk { header, .. })
                if self.skip_sigs.get(chunk_no).and_then(|s| s.as_ref())
                    == Some(&ChunkSig::of_header(&header)) =>
            {
                self.chunk_no += 1;
                self.skipped_chunks += 1;
                return Ok(true);
            }
            Ok(Record::Chunk { header, .. }) => format!(
                "chunk #{chunk_no} (log times {}..={} ns, ticks {}..={})",
                header.message_start_time,
                header.message_end_time,
                header.message_start_time / TICK_NS,
                header.message_end_time / TICK_NS
            ),
            Ok(_) => format!("chunk #{chunk_no}"),
            Err(e) => {
                return Err(corrupt(
                    self.path,
                    format!("chunk #{chunk_no}: bad chunk header: {e}"),
                ))
            }
        };
        self.chunk_no += 1;
        let mut bytes = Vec::with_capacity(data.len() + 9);
        record_bytes(op::CHUNK, data, &mut bytes);
        Ok(self.send(bytes, label, tx))
    }

    /// Metadata, attachments and statistics, kept for the checks.
    fn on_top_record(&mut self, opcode: u8, data: &[u8]) -> Result<(), LogError> {
        match mcap::parse_record(opcode, data) {
            Ok(Record::Metadata(m)) => match m.name.as_str() {
                "qcbench" => self.top.qcbench = Some(m.metadata),
                "summary" => self.top.summary_md = Some(m.metadata),
                _ => {}
            },
            Ok(Record::Attachment { header, data, .. }) => {
                let text = String::from_utf8_lossy(&data).into_owned();
                match header.name.as_str() {
                    SCENARIO_GIVEN => self.top.given = Some(text),
                    SCENARIO_RESOLVED => self.top.resolved = Some(text),
                    _ => {}
                }
            }
            Ok(Record::Statistics(st)) => self.top.stats = Some(st),
            Ok(_) => {}
            Err(e) => {
                return Err(corrupt(
                    self.path,
                    format!(
                        "bad record (opcode {opcode:#04x}) after chunk #{}: {e}",
                        self.chunk_no
                    ),
                ))
            }
        }
        Ok(())
    }

    /// Hands the loose records gathered so far to a worker; false when the workers are gone.
    fn flush_loose(&mut self, when: &str, tx: &Sender<Work>) -> bool {
        if self.loose.is_empty() {
            return true;
        }
        let label = format!("unchunked records {when} chunk #{}", self.chunk_no);
        let bytes = std::mem::take(&mut self.loose);
        self.send(bytes, label, tx)
    }

    fn send(&mut self, bytes: Vec<u8>, label: String, tx: &Sender<Work>) -> bool {
        let idx = self.labels.len();
        self.labels.push(label);
        tx.send(Work { idx, bytes }).is_ok()
    }
}

/// A record as the linear reader reads it: opcode, length, data.
fn record_bytes(opcode: u8, data: &[u8], into: &mut Vec<u8>) {
    into.push(opcode);
    into.extend_from_slice(&(data.len() as u64).to_le_bytes());
    into.extend_from_slice(data);
}

/// What identifies a chunk in both its index and its header.
#[derive(PartialEq)]
struct ChunkSig {
    start: u64,
    end: u64,
    compressed: u64,
    uncompressed: u64,
    compression: String,
}

impl ChunkSig {
    fn of_header(h: &ChunkHeader) -> ChunkSig {
        ChunkSig {
            start: h.message_start_time,
            end: h.message_end_time,
            compressed: h.compressed_size,
            uncompressed: h.uncompressed_size,
            compression: h.compression.clone(),
        }
    }
}

/// For `skip_timing` on an intact file: per chunk (in file order), the signature of the chunks
/// that hold only `/timing` messages, and the number of `/timing` messages in the file.
fn timing_only_chunks(file: &mut File, len: u64, path: &Path) -> (Vec<Option<ChunkSig>>, u64) {
    let Ok(Some(s)) = read_summary_section(file, len, path) else {
        return (Vec::new(), 0);
    };
    let timing: BTreeSet<u16> = s
        .channels
        .values()
        .filter(|c| c.topic == TIMING_TOPIC)
        .map(|c| c.id)
        .collect();
    let total = s
        .stats
        .as_ref()
        .map(|st| {
            st.channel_message_counts
                .iter()
                .filter(|(id, _)| timing.contains(id))
                .map(|(_, n)| *n)
                .sum()
        })
        .unwrap_or(0);
    let mut idx: Vec<&mcap::records::ChunkIndex> = s.chunk_indexes.iter().collect();
    idx.sort_by_key(|c| c.chunk_start_offset);
    let sigs = idx
        .iter()
        .map(|c| {
            let only_timing = !c.message_index_offsets.is_empty()
                && c.message_index_offsets.keys().all(|id| timing.contains(id));
            only_timing.then(|| ChunkSig {
                start: c.message_start_time,
                end: c.message_end_time,
                compressed: c.compressed_size,
                uncompressed: c.uncompressed_size,
                compression: c.compression.clone(),
            })
        })
        .collect();
    (sigs, total)
}
