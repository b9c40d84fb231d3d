//! Reader, phase 1b: decoding one work item (a chunk, or loose records of an unchunked file)
//! into samples, on a worker thread.

use std::collections::{BTreeMap, HashMap};
use std::sync::Mutex;

use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::cols::{FaultCols, SampleCols, TickRange};
use crate::fault_log::{self, FAULT_SCHEMA_NAME, FAULT_TOPIC};

use crate::codec::{
    parse_summary, CommandCodec, EstimateCodec, MeasCodec, PlantCodec, TimingCodec, SUMMARY_NAME,
};
use crate::error::{DecodeError, MessageError};
use crate::format::{CHUNK_LIMIT, TICK_NS};

/// The sample topics the reader decodes, by index: the four physics topics, `/timing`, `/fault`.
pub(crate) const SAMPLE_TOPICS: [&str; 6] = [
    "/plant",
    "/meas",
    "/estimate",
    "/command",
    "/timing",
    FAULT_TOPIC,
];
pub(crate) const TIMING: usize = 4;
pub(crate) const FAULT: usize = 5;

/// What a read decodes: which of [`SAMPLE_TOPICS`] (the others are only counted) and which
/// ticks (messages of other ticks are counted, not decoded).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Filter {
    pub(crate) topics: [bool; 6],
    pub(crate) ticks: TickRange,
}

impl Filter {
    /// Everything (`skip_timing`: all but `/timing`).
    pub(crate) fn all(skip_timing: bool) -> Filter {
        let mut topics = [true; 6];
        topics[TIMING] = !skip_timing;
        Filter {
            topics,
            ticks: TickRange::ALL,
        }
    }

    pub(crate) fn is_all(&self) -> bool {
        self.topics.iter().all(|&t| t) && self.ticks == TickRange::ALL
    }
}

#[derive(Clone, Debug)]
pub(super) enum Kind {
    /// One of [`SAMPLE_TOPICS`], decoded.
    Sample(usize),
    Summary,
    Other(String),
    /// A known topic on a channel whose message encoding is not JSON.
    Bad {
        topic: String,
        encoding: String,
    },
    /// One of [`SAMPLE_TOPICS`], counted, not decoded (not selected, `skip_timing`).
    Counted(usize),
}

pub(super) fn classify_for(topic: &str, encoding: &str, filter: &Filter) -> Kind {
    match classify(topic, encoding) {
        Kind::Sample(i) if !filter.topics[i] => Kind::Counted(i),
        k => k,
    }
}

fn classify(topic: &str, encoding: &str) -> Kind {
    let known = match topic {
        "/summary" => Kind::Summary,
        t => match SAMPLE_TOPICS.iter().position(|s| *s == t) {
            Some(i) => Kind::Sample(i),
            None => return Kind::Other(t.to_string()),
        },
    };
    if encoding != "json" {
        return Kind::Bad {
            topic: topic.to_string(),
            encoding: encoding.to_string(),
        };
    }
    known
}

pub(super) fn expected_schema(topic: &str) -> Option<&'static str> {
    Some(match topic {
        "/plant" => PlantCodec::NAME,
        "/meas" => MeasCodec::NAME,
        "/estimate" => EstimateCodec::NAME,
        "/command" => CommandCodec::NAME,
        "/timing" => TimingCodec::NAME,
        "/summary" => SUMMARY_NAME,
        FAULT_TOPIC => FAULT_SCHEMA_NAME,
        _ => return None,
    })
}

pub(super) struct ChannelDef {
    pub(super) id: u16,
    pub(super) schema_id: u16,
    pub(super) topic: String,
    pub(super) encoding: String,
}

#[derive(Clone, Copy)]
pub(super) struct MsgHead {
    pub(super) channel_id: u16,
    pub(super) log_time: u64,
}

/// The `/summary` message: parsed, and its text as written.
pub(crate) struct SummaryMsg {
    pub(crate) value: serde_json::Value,
    pub(crate) text: String,
}

pub(super) struct ChunkOut {
    pub(super) channels: Vec<ChannelDef>,
    pub(super) schemas: Vec<(u16, String, String)>,
    pub(super) used: Vec<u16>,
    /// The decoded messages of the four physics topics and `/timing`, by topic index.
    pub(super) samples: [SampleCols; 5],
    pub(super) fault: FaultCols,
    pub(super) summary: Vec<SummaryMsg>,
    pub(super) other: BTreeMap<String, u64>,
    /// Messages of each of [`SAMPLE_TOPICS`] counted, not decoded (not selected, or of ticks
    /// outside the range).
    pub(super) counted: [u64; 6],
    pub(super) deferred: Vec<(MsgHead, Vec<u8>)>,
}

impl Default for ChunkOut {
    fn default() -> Self {
        ChunkOut {
            channels: Vec::new(),
            schemas: Vec::new(),
            used: Vec::new(),
            samples: empty_samples(),
            fault: FaultCols::default(),
            summary: Vec::new(),
            other: BTreeMap::new(),
            counted: [0; 6],
            deferred: Vec::new(),
        }
    }
}

/// Empty columns of the four physics topics and `/timing`.
pub(crate) fn empty_samples() -> [SampleCols; 5] {
    [
        PlantCodec::cols(),
        MeasCodec::cols(),
        EstimateCodec::cols(),
        CommandCodec::cols(),
        TimingCodec::cols(),
    ]
}

pub(super) enum WorkError {
    Corrupt(String),
    Content(MessageError),
}

fn check_time(topic: &'static str, tick: u64, h: MsgHead) -> Result<(), MessageError> {
    if tick.checked_mul(TICK_NS) != Some(h.log_time) {
        return Err(MessageError::Time {
            topic,
            tick,
            log_time: h.log_time,
        });
    }
    Ok(())
}

pub(super) fn decode_message(
    kind: &Kind,
    h: MsgHead,
    payload: &[u8],
    filter: &Filter,
    out: &mut ChunkOut,
) -> Result<(), MessageError> {
    let ctx = |topic: &'static str, e: DecodeError| MessageError::Decode {
        topic,
        log_time: h.log_time,
        source: e,
    };
    macro_rules! sample {
        ($i:expr, $codec:ident) => {{
            let topic = SAMPLE_TOPICS[$i];
            let (t, v) = $codec::decode(payload).map_err(|e| ctx(topic, e))?;
            check_time(topic, t, h)?;
            $codec::push(&mut out.samples[$i], t, &v);
        }};
    }
    match kind {
        Kind::Sample(i) if !filter.ticks.holds_time(h.log_time) => out.counted[*i] += 1,
        Kind::Sample(0) => sample!(0, PlantCodec),
        Kind::Sample(1) => sample!(1, MeasCodec),
        Kind::Sample(2) => sample!(2, EstimateCodec),
        Kind::Sample(3) => sample!(3, CommandCodec),
        Kind::Sample(TIMING) => {
            let (t, v) = TimingCodec::decode(payload).map_err(|e| ctx("/timing", e))?;
            check_time("/timing", t, h)?;
            TimingCodec::push(&mut out.samples[TIMING], &v);
        }
        Kind::Sample(_) => {
            let e = fault_log::decode(payload).map_err(|e| ctx(FAULT_TOPIC, e))?;
            check_time(FAULT_TOPIC, e.tick, h)?;
            let f = &mut out.fault;
            f.ticks.push(e.tick);
            f.fault.push(e.fault);
            f.channel.push(e.channel);
            f.kind.push(e.kind);
            f.before.push(e.before);
            f.after.push(e.after);
        }
        Kind::Summary => {
            let value = parse_summary(payload).map_err(|e| ctx("/summary", e.into()))?;
            // parse_summary read it as JSON, which is UTF-8
            let text = String::from_utf8_lossy(payload).into_owned();
            out.summary.push(SummaryMsg { value, text });
        }
        Kind::Other(topic) => *out.other.entry(topic.clone()).or_default() += 1,
        Kind::Counted(i) => out.counted[*i] += 1,
        Kind::Bad { topic, encoding } => {
            return Err(MessageError::Encoding {
                topic: topic.clone(),
                encoding: encoding.clone(),
            })
        }
    }
    Ok(())
}

fn parse_msg_head(data: &[u8]) -> Option<(MsgHead, &[u8])> {
    // channel_id u16, sequence u32, log_time u64, publish_time u64 (little-endian), then data.
    let head = data.get(..22)?;
    let channel_id = u16::from_le_bytes([head[0], head[1]]);
    let log_time = u64::from_le_bytes(head[6..14].try_into().ok()?);
    Some((
        MsgHead {
            channel_id,
            log_time,
        },
        &data[22..],
    ))
}

/// Decodes one work item: raw MCAP records (one chunk record, or loose records of an unchunked
/// file) without magic. Runs on a worker thread.
pub(super) fn decode_work(
    bytes: &[u8],
    defs: &Mutex<HashMap<u16, Kind>>,
    filter: &Filter,
) -> Result<ChunkOut, WorkError> {
    let mut r = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(CHUNK_LIMIT),
    );
    let mut out = ChunkOut::default();
    let mut local: Vec<(u16, Kind)> = Vec::new();
    let mut fed = false;
    while let Some(ev) = r.next_event() {
        match ev.map_err(|e| WorkError::Corrupt(e.to_string()))? {
            LinearReadEvent::ReadRequest(_) => {
                if fed {
                    r.notify_read(0);
                } else {
                    r.insert(bytes.len()).copy_from_slice(bytes);
                    r.notify_read(bytes.len());
                    fed = true;
                }
            }
            LinearReadEvent::Record { opcode, data } => match opcode {
                op::MESSAGE => {
                    let Some((h, payload)) = parse_msg_head(data) else {
                        return Err(WorkError::Corrupt("short message record".into()));
                    };
                    if !out.used.contains(&h.channel_id) {
                        out.used.push(h.channel_id);
                    }
                    if !out.deferred.is_empty() {
                        // keep file order: once one message waits, all later ones wait too
                        out.deferred.push((h, payload.to_vec()));
                        continue;
                    }
                    let kind = match local.iter().find(|(id, _)| *id == h.channel_id) {
                        Some((_, k)) => Some(k.clone()),
                        None => {
                            let k = defs.lock().ok().and_then(|d| d.get(&h.channel_id).cloned());
                            if let Some(k) = &k {
                                local.push((h.channel_id, k.clone()));
                            }
                            k
                        }
                    };
                    match kind {
                        Some(k) => decode_message(&k, h, payload, filter, &mut out)
                            .map_err(WorkError::Content)?,
                        None => out.deferred.push((h, payload.to_vec())),
                    }
                }
                op::CHANNEL | op::SCHEMA => match mcap::parse_record(opcode, data) {
                    Ok(mcap::records::Record::Channel(c)) => {
                        let kind = classify_for(&c.topic, &c.message_encoding, filter);
                        if let Ok(mut d) = defs.lock() {
                            d.insert(c.id, kind.clone());
                        }
                        local.retain(|(id, _)| *id != c.id);
                        local.push((c.id, kind));
                        out.channels.push(ChannelDef {
                            id: c.id,
                            schema_id: c.schema_id,
                            topic: c.topic,
                            encoding: c.message_encoding,
                        });
                    }
                    Ok(mcap::records::Record::Schema { header, .. }) => {
                        out.schemas.push((header.id, header.name, header.encoding));
                    }
                    Ok(_) => {}
                    Err(e) => {
                        return Err(WorkError::Corrupt(format!(
                            "bad channel or schema record: {e}"
                        )))
                    }
                },
                _ => {}
            },
        }
    }
    Ok(out)
}
