//! Reader, phase 1a: one pass over the file. The top-level records (metadata, attachments,
//! statistics) are kept; each chunk (and each run of loose records of an unchunked file) is
//! handed to a pool of workers that decompress and decode it ([`super::decode`]); their
//! results come back indexed in file order.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::Mutex;

use crossbeam::channel::{self, Receiver, Sender};
use mcap::records::{op, ChunkHeader, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;

use super::checks::Merger;
use super::decode::{decode_work, ChannelDef, ChunkOut, Filter, Kind, WorkError, SAMPLE_TOPICS};
use super::ReadOptions;
use crate::error::{corrupt, io_err, panic_text, LogError};
use crate::format::{
    CHUNK_LIMIT, READ_BLOCK, SCENARIO_GIVEN, SCENARIO_RESOLVED, SUMMARY_TOPIC, TICK_NS,
    TIMING_TOPIC,
};
use crate::info::check_summary_crc;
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

impl TopLevel {
    /// A metadata, attachment or statistics record (`where_`: for the error of a bad one).
    fn on_record(
        &mut self,
        path: &Path,
        opcode: u8,
        data: &[u8],
        where_: &str,
    ) -> Result<(), LogError> {
        match mcap::parse_record(opcode, data) {
            Ok(Record::Metadata(m)) => match m.name.as_str() {
                "qcbench" => self.qcbench = Some(m.metadata),
                "summary" => self.summary_md = Some(m.metadata),
                _ => {}
            },
            Ok(Record::Attachment { header, data, .. }) => {
                let text = String::from_utf8_lossy(&data).into_owned();
                match header.name.as_str() {
                    SCENARIO_GIVEN => self.given = Some(text),
                    SCENARIO_RESOLVED => self.resolved = Some(text),
                    _ => {}
                }
            }
            Ok(Record::Statistics(st)) => self.stats = Some(st),
            Ok(_) => {}
            Err(e) => {
                return Err(corrupt(
                    path,
                    format!("bad record (opcode {opcode:#04x}) {where_}: {e}"),
                ))
            }
        }
        Ok(())
    }
}

/// What the pass over the file found.
pub(super) struct Scanned {
    pub(super) len: u64,
    /// The file ends with the MCAP magic.
    pub(super) intact: bool,
    /// Only the chunks that hold the selected topics and ticks were read, through the summary
    /// section's chunk indexes (the data section's CRC and counts are then not checked).
    pub(super) partial: bool,
    pub(super) top: TopLevel,
    /// Work items (chunks, runs of loose records) handed to the workers.
    pub(super) items: usize,
    /// How the record stream ended, if not cleanly (a cut or a damaged file).
    pub(super) stream_error: Option<McapError>,
    /// Chunks not decompressed (`/timing`-only chunks with `ReadOptions::skip_timing`; those
    /// that hold none of the selection).
    pub(super) skipped_chunks: usize,
    /// `/timing` messages in the file by its statistics (for the count of skipped chunks).
    pub(super) timing_total: u64,
}

struct Work {
    idx: usize,
    label: String,
    bytes: Vec<u8>,
}

type WorkResult = (usize, String, Result<ChunkOut, WorkError>);

/// Reads the file once, decodes its chunks on `opts.threads` workers and merges them into
/// `merger` in file order as they come back. With a selection (`filter` not everything), an
/// intact file with chunk indexes is read through them: only the chunks that hold the selected
/// topics in the selected ticks (and `/summary`'s) are read.
pub(super) fn scan(
    path: &Path,
    opts: &ReadOptions,
    filter: &Filter,
    merger: &mut Merger,
) -> Result<Scanned, LogError> {
    let (mut file, len, intact) = open_mcap(path)?;
    let threads = opts
        .threads
        .unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        })
        .clamp(1, 64);
    let plan = if !filter.is_all() && intact {
        index_plan(&mut file, len, path, filter, merger)?
    } else {
        None
    };
    // Physics only: chunks of /timing alone (known from the chunk index) are not decoded.
    let (skip_sigs, timing_total) = if plan.is_none() && opts.skip_timing && intact {
        let r = timing_only_chunks(&mut file, len, path);
        file.seek(SeekFrom::Start(0))
            .map_err(io_err(path, "seeking in the log"))?;
        r
    } else {
        (Vec::new(), 0)
    };
    let defs: Mutex<HashMap<u16, Kind>> = Mutex::new(merger.kinds());
    let mut st = ScanState {
        path,
        top: TopLevel::default(),
        items: 0,
        loose: Vec::new(),
        chunk_no: 0,
        skipped_chunks: 0,
        skip_sigs,
        stream_error: None,
    };
    let mut top_error = None;
    let partial = plan.is_some();
    std::thread::scope(|s| {
        let (work_tx, work_rx) = channel::bounded::<Work>(threads * 2);
        let (res_tx, res_rx) = channel::unbounded::<WorkResult>();
        for _ in 0..threads {
            let (work_rx, res_tx, defs) = (work_rx.clone(), res_tx.clone(), &defs);
            s.spawn(move || worker(work_rx, res_tx, defs, filter));
        }
        drop(work_rx);
        drop(res_tx);
        // The merge, in file order, as the results come back (a chunk's columns are given
        // back once merged, so the run's columns are most of what the read holds).
        let collector = s.spawn(move || {
            let mut waiting: BTreeMap<usize, (String, Result<ChunkOut, WorkError>)> =
                BTreeMap::new();
            let mut next = 0;
            for (idx, label, r) in res_rx {
                waiting.insert(idx, (label, r));
                while let Some((label, r)) = waiting.remove(&next) {
                    merger.push(&label, Some(r));
                    next += 1;
                }
            }
            (merger, next)
        });
        top_error = match plan {
            Some(plan) => {
                st.top = plan.top;
                st.skipped_chunks = plan.skipped;
                st.read_indexed(&mut file, &plan.chunks, &work_tx).err()
            }
            None => {
                let r = st.read_stream(&mut file, len, &work_tx).err();
                if r.is_none() {
                    st.flush_loose("after", &work_tx);
                }
                r
            }
        };
        drop(work_tx);
        match collector.join() {
            Ok((merger, next)) => {
                // A work item whose result never came (its worker is gone).
                if next < st.items {
                    merger.push(&format!("work item #{next}"), None);
                }
            }
            Err(p) => {
                top_error.get_or_insert(LogError::Internal {
                    path: path.to_path_buf(),
                    detail: format!("the reader's merge panicked: {}", panic_text(&*p)),
                });
            }
        }
    });
    if let Some(e) = top_error {
        return Err(e);
    }
    Ok(Scanned {
        len,
        intact,
        partial,
        top: st.top,
        items: st.items,
        stream_error: st.stream_error,
        skipped_chunks: st.skipped_chunks,
        timing_total,
    })
}

/// A decoding thread: work items in, results out (a panic is reported as a damaged item).
fn worker(
    work_rx: Receiver<Work>,
    res_tx: Sender<WorkResult>,
    defs: &Mutex<HashMap<u16, Kind>>,
    filter: &Filter,
) {
    for w in work_rx {
        let r = catch_unwind(AssertUnwindSafe(|| decode_work(&w.bytes, defs, filter)))
            .unwrap_or_else(|p| {
                Err(WorkError::Corrupt(format!(
                    "internal error (panic) decoding it: {}",
                    panic_text(&*p)
                )))
            });
        if res_tx.send((w.idx, w.label, r)).is_err() {
            break;
        }
    }
}

/// The chunks of a selective read, from the summary section of an intact file.
struct IndexPlan {
    top: TopLevel,
    /// (offset, length, label) of each chunk record to read, in file order.
    chunks: Vec<(u64, u64, String)>,
    skipped: usize,
}

/// For a selective read of an intact file: the summary section (its CRC checked first), the
/// channels and schemas it repeats (defined in `merger`), the metadata and attachments through
/// their indexes, and the chunks that hold a selected topic in the selected ticks or the
/// `/summary`. None when the file has no summary section or no chunk index (it is then read
/// whole).
fn index_plan(
    file: &mut File,
    len: u64,
    path: &Path,
    filter: &Filter,
    merger: &mut Merger,
) -> Result<Option<IndexPlan>, LogError> {
    check_summary_crc(file, len, path)?;
    let Some(s) = read_summary_section(file, len, path)? else {
        return Ok(None);
    };
    if s.chunk_indexes.is_empty() || s.stats.is_none() {
        return Ok(None);
    }
    let mut schemas: Vec<(u16, String, String)> = s
        .schemas
        .values()
        .map(|x| (x.id, x.name.clone(), x.encoding.clone()))
        .collect();
    schemas.sort();
    let mut channels: Vec<ChannelDef> = s
        .channels
        .values()
        .map(|c| ChannelDef {
            id: c.id,
            schema_id: c.schema.as_ref().map_or(0, |x| x.id),
            topic: c.topic.clone(),
            encoding: c.message_encoding.clone(),
        })
        .collect();
    channels.sort_by_key(|c| c.id);
    // Channels whose chunks are read: the selected sample topics' and /summary's.
    let wanted: BTreeSet<u16> = channels
        .iter()
        .filter(|c| {
            c.topic == SUMMARY_TOPIC
                || SAMPLE_TOPICS
                    .iter()
                    .position(|t| *t == c.topic)
                    .is_some_and(|i| filter.topics[i])
        })
        .map(|c| c.id)
        .collect();
    let summary_ids: BTreeSet<u16> = channels
        .iter()
        .filter(|c| c.topic == SUMMARY_TOPIC)
        .map(|c| c.id)
        .collect();
    merger.define(schemas, channels)?;
    let mut top = TopLevel {
        stats: s.stats.clone(),
        data_end: true,
        ..TopLevel::default()
    };
    for m in &s.metadata_indexes {
        if m.name == "qcbench" || m.name == "summary" {
            let data = read_record(file, path, m.offset, m.length, op::METADATA, "metadata")?;
            top.on_record(path, op::METADATA, &data, "the metadata index")?;
        }
    }
    for a in &s.attachment_indexes {
        if a.name == SCENARIO_GIVEN || a.name == SCENARIO_RESOLVED {
            let data = read_record(file, path, a.offset, a.length, op::ATTACHMENT, "attachment")?;
            top.on_record(path, op::ATTACHMENT, &data, "the attachment index")?;
        }
    }
    let mut idx: Vec<&mcap::records::ChunkIndex> = s.chunk_indexes.iter().collect();
    idx.sort_by_key(|c| c.chunk_start_offset);
    let mut chunks = Vec::new();
    let mut skipped = 0;
    for (no, c) in idx.iter().enumerate() {
        let ids = &c.message_index_offsets;
        // A chunk without message indexes may hold anything: read it.
        let holds = ids.is_empty() || ids.keys().any(|id| wanted.contains(id));
        let in_range = filter
            .ticks
            .overlaps_times(c.message_start_time, c.message_end_time)
            || ids.keys().any(|id| summary_ids.contains(id));
        if holds && in_range {
            chunks.push((
                c.chunk_start_offset,
                c.chunk_length,
                chunk_label(no, c.message_start_time, c.message_end_time),
            ));
        } else {
            skipped += 1;
        }
    }
    Ok(Some(IndexPlan {
        top,
        chunks,
        skipped,
    }))
}

/// A record's data, read at `offset` (`length`: opcode and length prefix included), which
/// must be of `opcode`.
fn read_record(
    file: &mut File,
    path: &Path,
    offset: u64,
    length: u64,
    opcode: u8,
    what: &str,
) -> Result<Vec<u8>, LogError> {
    let bad = |detail: String| {
        corrupt(
            path,
            format!("the {what} record at byte {offset}: {detail}"),
        )
    };
    if length < 9 || length > CHUNK_LIMIT as u64 {
        return Err(bad(format!("its index gives a length of {length} bytes")));
    }
    let mut bytes = vec![0u8; length as usize];
    file.seek(SeekFrom::Start(offset))
        .and_then(|_| file.read_exact(&mut bytes))
        .map_err(|e| bad(format!("cannot be read ({e})")))?;
    let n = u64::from_le_bytes(bytes[1..9].try_into().unwrap_or([0; 8]));
    if bytes[0] != opcode || n != length - 9 {
        return Err(bad(format!(
            "it is not where the summary section's index says (opcode {:#04x}, length {n})",
            bytes[0]
        )));
    }
    bytes.drain(..9);
    Ok(bytes)
}

fn chunk_label(no: usize, start: u64, end: u64) -> String {
    format!(
        "chunk #{no} (log times {start}..={end} ns, ticks {}..={})",
        start / TICK_NS,
        end / TICK_NS
    )
}

/// The pass over the top-level records.
struct ScanState<'a> {
    path: &'a Path,
    top: TopLevel,
    /// Work items handed to the workers so far.
    items: usize,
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
            Ok(Record::Chunk { header, .. }) => {
                chunk_label(chunk_no, header.message_start_time, header.message_end_time)
            }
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
        let after = format!("after chunk #{}", self.chunk_no);
        self.top.on_record(self.path, opcode, data, &after)
    }

    /// The chunks of an index plan, read in file order and handed to the workers.
    fn read_indexed(
        &mut self,
        file: &mut File,
        chunks: &[(u64, u64, String)],
        tx: &Sender<Work>,
    ) -> Result<(), LogError> {
        for (offset, length, label) in chunks {
            let data = read_record(file, self.path, *offset, *length, op::CHUNK, "chunk")?;
            let mut bytes = Vec::with_capacity(data.len() + 9);
            record_bytes(op::CHUNK, &data, &mut bytes);
            if !self.send(bytes, label.clone(), tx) {
                break;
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
        let idx = self.items;
        self.items += 1;
        tx.send(Work { idx, label, bytes }).is_ok()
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
