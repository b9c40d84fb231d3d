//! Reader, phase 1b: decoding one work item (a chunk, or loose records of an unchunked file)
//! into samples, on a worker thread.

use std::collections::{BTreeMap, HashMap};
use std::sync::Mutex;

use crate::TickTiming;
use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use qc_stages::{Command, Estimate, Measurement, PlantSample};

use crate::codec::{
    parse_summary, CommandCodec, EstimateCodec, MeasCodec, PlantCodec, TimingCodec, SUMMARY_NAME,
};
use crate::format::{CHUNK_LIMIT, TICK_NS};

#[derive(Clone, Debug)]
pub(super) enum Kind {
    Plant,
    Meas,
    Estimate,
    Command,
    Timing,
    Summary,
    Other(String),
    Bad(String),
    /// Counted, not decoded (`ReadOptions::skip_timing`).
    Skipped,
}

pub(super) fn classify_for(topic: &str, encoding: &str, skip_timing: bool) -> Kind {
    match classify(topic, encoding) {
        Kind::Timing if skip_timing => Kind::Skipped,
        k => k,
    }
}

fn classify(topic: &str, encoding: &str) -> Kind {
    let known = match topic {
        "/plant" => Kind::Plant,
        "/meas" => Kind::Meas,
        "/estimate" => Kind::Estimate,
        "/command" => Kind::Command,
        "/timing" => Kind::Timing,
        "/summary" => Kind::Summary,
        other => return Kind::Other(other.to_string()),
    };
    if encoding != "json" {
        return Kind::Bad(format!(
            "channel {topic} has message encoding `{encoding}`, expected `json`"
        ));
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

#[derive(Default)]
pub(super) struct ChunkOut {
    pub(super) channels: Vec<ChannelDef>,
    pub(super) schemas: Vec<(u16, String, String)>,
    pub(super) used: Vec<u16>,
    pub(super) plant: Vec<(u64, PlantSample)>,
    pub(super) meas: Vec<(u64, Measurement)>,
    pub(super) est: Vec<(u64, Estimate)>,
    pub(super) cmd: Vec<(u64, Command)>,
    pub(super) timing: Vec<TickTiming>,
    pub(super) summary: Vec<serde_json::Value>,
    pub(super) other: BTreeMap<String, u64>,
    pub(super) timing_skipped: u64,
    pub(super) deferred: Vec<(MsgHead, Vec<u8>)>,
}

pub(super) enum WorkError {
    Corrupt(String),
    Content(String),
}

fn check_time(topic: &str, tick: u64, h: MsgHead) -> Result<(), String> {
    if tick.checked_mul(TICK_NS) != Some(h.log_time) {
        return Err(format!(
            "{topic} message of tick {tick} has log_time {} (expected {})",
            h.log_time,
            tick.saturating_mul(TICK_NS)
        ));
    }
    Ok(())
}

pub(super) fn decode_message(
    kind: &Kind,
    h: MsgHead,
    payload: &[u8],
    out: &mut ChunkOut,
) -> Result<(), String> {
    let ctx = |topic: &str, e: String| format!("{topic} message at log_time {}: {e}", h.log_time);
    match kind {
        Kind::Plant => {
            let (t, v) = PlantCodec::decode(payload).map_err(|e| ctx("/plant", e))?;
            check_time("/plant", t, h)?;
            out.plant.push((t, v));
        }
        Kind::Meas => {
            let (t, v) = MeasCodec::decode(payload).map_err(|e| ctx("/meas", e))?;
            check_time("/meas", t, h)?;
            out.meas.push((t, v));
        }
        Kind::Estimate => {
            let (t, v) = EstimateCodec::decode(payload).map_err(|e| ctx("/estimate", e))?;
            check_time("/estimate", t, h)?;
            out.est.push((t, v));
        }
        Kind::Command => {
            let (t, v) = CommandCodec::decode(payload).map_err(|e| ctx("/command", e))?;
            check_time("/command", t, h)?;
            out.cmd.push((t, v));
        }
        Kind::Timing => {
            let (t, v) = TimingCodec::decode(payload).map_err(|e| ctx("/timing", e))?;
            check_time("/timing", t, h)?;
            out.timing.push(v);
        }
        Kind::Summary => {
            let v = parse_summary(payload).map_err(|e| ctx("/summary", e))?;
            out.summary.push(v);
        }
        Kind::Other(topic) => *out.other.entry(topic.clone()).or_default() += 1,
        Kind::Skipped => out.timing_skipped += 1,
        Kind::Bad(reason) => return Err(reason.clone()),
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
    skip_timing: bool,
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
                        Some(k) => {
                            decode_message(&k, h, payload, &mut out).map_err(WorkError::Content)?
                        }
                        None => out.deferred.push((h, payload.to_vec())),
                    }
                }
                op::CHANNEL | op::SCHEMA => match mcap::parse_record(opcode, data) {
                    Ok(mcap::records::Record::Channel(c)) => {
                        let kind = classify_for(&c.topic, &c.message_encoding, skip_timing);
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
