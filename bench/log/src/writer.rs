//! The writer: the MCAP file of one run, written on the recorder thread (tests also drive it
//! directly to craft files). It owns the chunking: physics and timing go to separate chunks.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::TickTiming;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Compression, WriteOptions, Writer};
use qc_stages::TickRecord;
use serde::{Deserialize, Serialize};

use crate::codec::{
    summary_schema, CommandCodec, EstimateCodec, MeasCodec, PlantCodec, TimingCodec, SUMMARY_NAME,
};
use crate::error::{io_err, mcap_err, IncompleteLog, LogError};
use crate::fault_log::{self, FaultLog, FAULT_SCHEMA, FAULT_SCHEMA_NAME, FAULT_TOPIC};
use crate::format::{
    RunMeta, CHUNK_SIZE, COMPRESSION_LEVEL, COMPRESSION_THREADS, FIXED_TICKS, LOG_FORMAT,
    PHYSICS_TOPICS, SCENARIO_GIVEN, SCENARIO_RESOLVED, SUMMARY_TOPIC, TICK_NS, TIMING_TOPIC,
    TOPICS,
};

/// What the writer writes to: a file, or in tests a file that fails on purpose.
pub(super) trait Sink: Write + Seek + Send {
    fn sync(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Sink for File {
    fn sync(&mut self) -> io::Result<()> {
        self.sync_data()
    }
}

pub(super) type OpenSink = Box<dyn FnOnce(&Path) -> io::Result<Box<dyn Sink>> + Send>;

/// Knobs for tests; production uses the defaults.
pub(super) struct Hooks {
    pub(super) open: OpenSink,
    /// Sleep after each message (a deliberately slow consumer).
    pub(super) per_message_delay: Duration,
    pub(super) chunk_size: u64,
    /// CPUs the writer thread is pinned to (empty: inherited).
    pub(super) cpus: Vec<usize>,
}

impl Default for Hooks {
    fn default() -> Self {
        Hooks {
            open: Box::new(|p: &Path| Ok(Box::new(File::create(p)?) as Box<dyn Sink>)),
            per_message_delay: Duration::ZERO,
            chunk_size: CHUNK_SIZE,
            cpus: Vec::new(),
        }
    }
}

/// Per-run counters of the recorder.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RecordStats {
    pub path: PathBuf,
    /// Tick records written (one message on each physics topic per tick record).
    pub ticks: u64,
    /// Timing records written.
    pub timing_ticks: u64,
    /// Messages written per topic (all six topics listed).
    pub messages: BTreeMap<String, u64>,
    /// Uncompressed JSON payload bytes per topic.
    pub payload_bytes: BTreeMap<String, u64>,
    /// Size of the finished file.
    pub file_bytes: u64,
    /// MCAP chunks written.
    pub chunks: u32,
    /// How often a sender found the channel full and had to wait (back-pressure events).
    pub sender_blocked: u64,
    /// Ticks handed over out of order (not 0, 1, 2, ...): the first few, then a count. The file
    /// holds what was sent; [`read_run`](crate::read_run) rejects such a log.
    pub problems: Vec<String>,
}

impl RecordStats {
    /// The end-of-run check: one message per topic per tick on the physics topics, the same
    /// number on `/timing` (or none), one `/summary`, and no tick handed over out of order.
    pub fn check_complete(&self) -> Result<(), IncompleteLog> {
        if !self.problems.is_empty() {
            return Err(IncompleteLog::OutOfOrder {
                problems: self.problems.clone(),
            });
        }
        for t in PHYSICS_TOPICS {
            let n = self.messages.get(t).copied().unwrap_or(0);
            if n != self.ticks {
                return Err(IncompleteLog::Count {
                    topic: t,
                    messages: n,
                    ticks: self.ticks,
                });
            }
        }
        if self.timing_ticks != 0 && self.timing_ticks != self.ticks {
            return Err(IncompleteLog::Count {
                topic: TIMING_TOPIC,
                messages: self.timing_ticks,
                ticks: self.ticks,
            });
        }
        if self.messages.get(SUMMARY_TOPIC).copied().unwrap_or(0) != 1 {
            return Err(IncompleteLog::Summary);
        }
        Ok(())
    }
}

const MAX_PROBLEMS: usize = 16;

pub(super) struct WriterState {
    path: PathBuf,
    w: Option<Writer<BufWriter<Box<dyn Sink>>>>,
    ch: [u16; 6],
    pub(super) buf: Vec<u8>,
    counts: [u64; 6],
    bytes: [u64; 6],
    pub(super) next_tick: u64,
    next_timing: u64,
    problems: Vec<String>,
    problem_count: u64,
    /// Chunks are closed by us, not by mcap, so that physics and timing go to separate chunks
    /// (a reader that needs only the physics skips the timing chunks without decompressing
    /// them): physics payload bytes in the open chunk, and the timing held back meanwhile.
    chunk_size: u64,
    group_bytes: u64,
    pending_timing: Vec<TickTiming>,
    /// The `/fault` channel (a run with signal faults only): its id, the mirrored injector,
    /// its message count and payload bytes.
    faults: Option<(u16, FaultLog, u64, u64)>,
}

/// Timing records held back at most before a chunk group is closed anyway.
const MAX_PENDING_TIMING: usize = 8192;

impl WriterState {
    pub(super) fn open(
        path: &Path,
        meta: &RunMeta,
        hooks_open: OpenSink,
        chunk_size: u64,
    ) -> Result<Self, LogError> {
        let sink = hooks_open(path).map_err(io_err(path, "creating the log file"))?;
        let opts = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(COMPRESSION_LEVEL)
            .compression_threads(COMPRESSION_THREADS)
            .chunk_size(None)
            .library(format!(
                "qcbench/{} {}",
                meta.bench_version,
                mcap::LIBRARY_IDENTIFIER
            ));
        let mut w = opts
            .create(BufWriter::with_capacity(256 << 10, sink))
            .map_err(mcap_err(path, "writing the MCAP header"))?;
        let schemas = [
            (PlantCodec::NAME, PlantCodec::schema()),
            (MeasCodec::NAME, MeasCodec::schema()),
            (EstimateCodec::NAME, EstimateCodec::schema()),
            (CommandCodec::NAME, CommandCodec::schema()),
            (TimingCodec::NAME, TimingCodec::schema()),
            (SUMMARY_NAME, summary_schema()),
        ];
        let mut ch = [0u16; 6];
        for (i, (name, text)) in schemas.iter().enumerate() {
            let sid = w
                .add_schema(name, "jsonschema", text.as_bytes())
                .map_err(mcap_err(path, format!("writing schema {name}")))?;
            ch[i] = w
                .add_channel(sid, TOPICS[i], "json", &BTreeMap::new())
                .map_err(mcap_err(path, format!("writing channel {}", TOPICS[i])))?;
        }
        let plan = fault_log::plan_of(meta);
        let faults = if plan.is_empty() {
            None
        } else {
            let sid = w
                .add_schema(FAULT_SCHEMA_NAME, "jsonschema", FAULT_SCHEMA.as_bytes())
                .map_err(mcap_err(
                    path,
                    format!("writing schema {FAULT_SCHEMA_NAME}"),
                ))?;
            let id = w
                .add_channel(sid, FAULT_TOPIC, "json", &BTreeMap::new())
                .map_err(mcap_err(path, format!("writing channel {FAULT_TOPIC}")))?;
            Some((id, FaultLog::new(&plan), 0, 0))
        };
        for (name, text) in [
            (SCENARIO_GIVEN, &meta.scenario_given),
            (SCENARIO_RESOLVED, &meta.scenario_resolved),
        ] {
            w.attach(&Attachment {
                log_time: 0,
                create_time: 0,
                name: name.to_string(),
                media_type: "application/toml".to_string(),
                data: Cow::Borrowed(text.as_bytes()),
            })
            .map_err(mcap_err(path, format!("writing attachment {name}")))?;
        }
        let mut md = BTreeMap::new();
        md.insert("bench_version".to_string(), meta.bench_version.clone());
        md.insert("scenario_name".to_string(), meta.scenario_name.clone());
        md.insert("seed".to_string(), meta.seed.to_string());
        md.insert("mode".to_string(), meta.mode.clone());
        if let Some(n) = meta.fixed_ticks {
            md.insert(FIXED_TICKS.to_string(), n.to_string());
        }
        md.insert("log_format".to_string(), LOG_FORMAT.to_string());
        md.insert("tick_ns".to_string(), TICK_NS.to_string());
        md.insert(
            "nonfinite".to_string(),
            "NaN/inf f64 fields are left out of the message; their IEEE-754 bits are in the object `nonfinite` as 16 hex digits".to_string(),
        );
        w.write_metadata(&Metadata {
            name: "qcbench".to_string(),
            metadata: md,
        })
        .map_err(mcap_err(path, "writing the qcbench metadata"))?;
        // Put the start of the file on disk now: a run that dies early still leaves its metadata.
        w.flush()
            .map_err(mcap_err(path, "flushing the log header"))?;
        Ok(WriterState {
            path: path.to_path_buf(),
            w: Some(w),
            ch,
            buf: Vec::with_capacity(1024),
            counts: [0; 6],
            bytes: [0; 6],
            next_tick: 0,
            next_timing: 0,
            problems: Vec::new(),
            problem_count: 0,
            chunk_size,
            group_bytes: 0,
            pending_timing: Vec::with_capacity(MAX_PENDING_TIMING),
            faults,
        })
    }

    /// Closes the open physics chunk, then writes the held-back timing as its own chunk.
    fn close_group(&mut self) -> Result<(), LogError> {
        let Some(w) = self.w.as_mut() else {
            return Ok(());
        };
        if self.group_bytes > 0 {
            w.flush().map_err(mcap_err(&self.path, "closing a chunk"))?;
            self.group_bytes = 0;
        }
        if !self.pending_timing.is_empty() {
            let pending = std::mem::take(&mut self.pending_timing);
            for tt in &pending {
                let k = tt.tick;
                let t = k.saturating_mul(TICK_NS);
                self.buf.clear();
                TimingCodec::encode(k, tt, &mut self.buf);
                self.write_buf(4, k, t, t)?;
            }
            self.pending_timing = pending;
            self.pending_timing.clear();
            if let Some(w) = self.w.as_mut() {
                w.flush().map_err(mcap_err(&self.path, "closing a chunk"))?;
            }
        }
        Ok(())
    }

    fn problem(&mut self, p: String) {
        self.problem_count += 1;
        if self.problems.len() < MAX_PROBLEMS {
            self.problems.push(p);
        }
    }

    /// Writes `self.buf` as one message of topic `t`.
    pub(super) fn write_buf(
        &mut self,
        t: usize,
        tick: u64,
        log_time: u64,
        publish_time: u64,
    ) -> Result<(), LogError> {
        let header = MessageHeader {
            channel_id: self.ch[t],
            sequence: tick as u32,
            log_time,
            publish_time,
        };
        let Some(w) = self.w.as_mut() else {
            return Err(LogError::Writer {
                path: self.path.clone(),
                detail: "log already closed".into(),
            });
        };
        w.write_to_known_channel(&header, &self.buf)
            .map_err(mcap_err(
                &self.path,
                format!("writing {} tick {tick}", TOPICS[t]),
            ))?;
        self.counts[t] += 1;
        self.bytes[t] += self.buf.len() as u64;
        if t < 4 {
            self.group_bytes += self.buf.len() as u64;
        }
        Ok(())
    }

    pub(super) fn write_tick(
        &mut self,
        rec: &TickRecord,
        pub_ns: [u64; 4],
    ) -> Result<(), LogError> {
        let k = rec.k;
        if k != self.next_tick {
            self.problem(format!(
                "tick {k} recorded where tick {} was expected",
                self.next_tick
            ));
        }
        self.next_tick = k.wrapping_add(1);
        let t = k.saturating_mul(TICK_NS);
        let pt = |i: usize| if pub_ns[i] != 0 { pub_ns[i] } else { t };
        self.buf.clear();
        PlantCodec::encode(k, &rec.plant, &mut self.buf);
        self.write_buf(0, k, t, pt(0))?;
        self.buf.clear();
        MeasCodec::encode(k, &rec.meas, &mut self.buf);
        self.write_buf(1, k, t, pt(1))?;
        self.buf.clear();
        EstimateCodec::encode(k, &rec.est, &mut self.buf);
        self.write_buf(2, k, t, pt(2))?;
        self.buf.clear();
        CommandCodec::encode(k, &rec.cmd, &mut self.buf);
        self.write_buf(3, k, t, pt(3))?;
        self.write_fault_events(rec)?;
        if self.group_bytes >= self.chunk_size {
            self.close_group()?;
        }
        Ok(())
    }

    /// The `/fault` messages of tick `rec.k` (none without signal faults), in the physics chunk.
    fn write_fault_events(&mut self, rec: &TickRecord) -> Result<(), LogError> {
        let Some((id, log, count, bytes)) = self.faults.as_mut() else {
            return Ok(());
        };
        let Some(w) = self.w.as_mut() else {
            return Ok(());
        };
        let t = rec.k.saturating_mul(TICK_NS);
        for e in log.events_of(rec) {
            self.buf.clear();
            fault_log::encode(e, &mut self.buf);
            let header = MessageHeader {
                channel_id: *id,
                sequence: rec.k as u32,
                log_time: t,
                publish_time: t,
            };
            w.write_to_known_channel(&header, &self.buf)
                .map_err(mcap_err(
                    &self.path,
                    format!("writing {FAULT_TOPIC} tick {}", rec.k),
                ))?;
            *count += 1;
            *bytes += self.buf.len() as u64;
            self.group_bytes += self.buf.len() as u64;
        }
        Ok(())
    }

    pub(super) fn write_timing(&mut self, tt: &TickTiming) -> Result<(), LogError> {
        let k = tt.tick;
        if k != self.next_timing {
            self.problem(format!(
                "timing of tick {k} recorded where tick {} was expected",
                self.next_timing
            ));
        }
        self.next_timing = k.wrapping_add(1);
        self.pending_timing.push(*tt);
        if self.pending_timing.len() >= MAX_PENDING_TIMING {
            self.close_group()?;
        }
        Ok(())
    }

    fn counts_map(&self, v: &[u64; 6]) -> BTreeMap<String, u64> {
        TOPICS
            .iter()
            .zip(v.iter())
            .map(|(t, n)| (t.to_string(), *n))
            .collect()
    }

    /// Writes the summary message and metadata, finishes the MCAP file and syncs it.
    pub(super) fn finish(
        &mut self,
        summary: &serde_json::Value,
        sender_blocked: u64,
    ) -> Result<RecordStats, LogError> {
        self.close_group()?;
        let path = self.path.clone();
        let ticks = self.counts[0];
        let t_end = self.next_tick.saturating_mul(TICK_NS);
        self.buf.clear();
        let body = if summary.is_object() {
            Cow::Borrowed(summary)
        } else {
            Cow::Owned(serde_json::json!({ "value": summary }))
        };
        serde_json::to_writer(&mut self.buf, &*body).map_err(|e| LogError::Writer {
            path: path.clone(),
            detail: format!("encoding the summary: {e}"),
        })?;
        let summary_len = self.buf.len();
        self.write_buf(5, self.next_tick, t_end, t_end)?;
        if self.problem_count > self.problems.len() as u64 {
            let more = self.problem_count - self.problems.len() as u64;
            self.problems.push(format!("... and {more} more"));
        }
        let mut md = BTreeMap::new();
        md.insert(
            "json".to_string(),
            String::from_utf8_lossy(&self.buf[..summary_len]).into_owned(),
        );
        md.insert("ticks".to_string(), ticks.to_string());
        md.insert("timing_ticks".to_string(), self.counts[4].to_string());
        md.insert("sender_blocked".to_string(), sender_blocked.to_string());
        for (i, t) in TOPICS.iter().enumerate() {
            md.insert(format!("messages{t}"), self.counts[i].to_string());
        }
        if let Some((_, _, n, _)) = &self.faults {
            md.insert(format!("messages{FAULT_TOPIC}"), n.to_string());
        }
        md.insert("problems".to_string(), self.problems.join("; "));
        let mut w = self.w.take().ok_or_else(|| LogError::Writer {
            path: path.clone(),
            detail: "log already closed".into(),
        })?;
        w.write_metadata(&Metadata {
            name: "summary".to_string(),
            metadata: md,
        })
        .map_err(mcap_err(&path, "writing the summary metadata"))?;
        let summary = w
            .finish()
            .map_err(mcap_err(&path, "writing the MCAP summary section"))?;
        let bw = w.into_inner();
        let mut sink = bw.into_inner().map_err(|e| LogError::Io {
            path: path.clone(),
            what: "flushing the log file".into(),
            source: e.into_error(),
        })?;
        sink.sync().map_err(io_err(&path, "syncing the log file"))?;
        let file_bytes = sink
            .seek(SeekFrom::End(0))
            .map_err(io_err(&path, "sizing the log file"))?;
        let mut messages = self.counts_map(&self.counts);
        let mut payload_bytes = self.counts_map(&self.bytes);
        if let Some((_, _, n, b)) = &self.faults {
            messages.insert(FAULT_TOPIC.to_string(), *n);
            payload_bytes.insert(FAULT_TOPIC.to_string(), *b);
        }
        Ok(RecordStats {
            path,
            ticks,
            timing_ticks: self.counts[4],
            messages,
            payload_bytes,
            file_bytes,
            chunks: summary.stats.map(|s| s.chunk_count).unwrap_or(0),
            sender_blocked,
            problems: self.problems.clone(),
        })
    }

    /// Closes the current chunk and leaves the file without its summary section (it then reads
    /// as truncated, with all it holds). Used when the recorder is dropped without finish() and
    /// after a write error (where it is best effort).
    pub(super) fn abandon(&mut self) {
        let _ = self.close_group();
        if let Some(mut w) = self.w.take() {
            let _ = w.flush();
            let mut bw = w.into_inner();
            let _ = bw.flush();
        }
    }
}
