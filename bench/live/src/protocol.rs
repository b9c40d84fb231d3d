//! The server's side of the Foxglove WebSocket protocol (`foxglove.websocket.v1`, the published
//! spec of foxglove/ws-protocol): the JSON ops it sends and reads, and the binary `messageData`
//! frame.

use super::error::OpError;
use serde_json::{json, Value};

use qc_log::fault_log::{FAULT_SCHEMA, FAULT_SCHEMA_NAME, FAULT_TOPIC};
use qc_log::{
    summary_schema, CommandCodec, EstimateCodec, MeasCodec, PlantCodec, RunMeta, TimingCodec,
    LOG_FORMAT, SUMMARY_NAME, TICK_NS, TOPICS,
};

/// Binary opcode of a `messageData` frame.
pub(super) const OP_MESSAGE_DATA: u8 = 1;

/// The two messages every viewer gets on connect: `serverInfo` and `advertise`.
pub(crate) struct Hello {
    pub server_info: String,
    pub advertise: String,
    /// How many channels it advertises (ids 1..=channels): the six of [`schemas`], and
    /// `/fault` as the seventh when the run has signal faults.
    pub channels: usize,
}

/// The most channels a server advertises: the six, and `/fault`.
pub(crate) const MAX_CHANNELS: usize = 7;
/// The index of `/fault` (channel id 7), when advertised.
pub(crate) const FAULT_CHANNEL: usize = 6;

/// The schema name and schema text of each of the six channels, in channel-id order.
pub(crate) fn schemas() -> [(&'static str, String); 6] {
    [
        (PlantCodec::NAME, PlantCodec::schema()),
        (MeasCodec::NAME, MeasCodec::schema()),
        (EstimateCodec::NAME, EstimateCodec::schema()),
        (CommandCodec::NAME, CommandCodec::schema()),
        (TimingCodec::NAME, TimingCodec::schema()),
        (SUMMARY_NAME, summary_schema()),
    ]
}

impl Hello {
    /// The hello of a run; `faults`: whether it has signal faults (then `/fault` is advertised).
    pub(crate) fn new(meta: &RunMeta, faults: bool) -> Hello {
        // The metadata of the log's `qcbench` record, plus the resolved scenario.
        let metadata = json!({
            "bench_version": meta.bench_version,
            "scenario_name": meta.scenario_name,
            "seed": meta.seed.to_string(),
            "mode": meta.mode,
            "log_format": LOG_FORMAT.to_string(),
            "tick_ns": TICK_NS.to_string(),
            "scenario_resolved": meta.scenario_resolved,
        });
        let session = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_millis())
            .unwrap_or(0);
        let server_info = json!({
            "op": "serverInfo",
            "name": format!("qcbench {}", meta.scenario_name),
            "capabilities": [],
            "supportedEncodings": [],
            "metadata": metadata,
            "sessionId": format!("{session}-{}", std::process::id()),
        })
        .to_string();
        let mut list: Vec<(&str, &str, String)> = schemas()
            .into_iter()
            .enumerate()
            .map(|(i, (name, schema))| (TOPICS[i], name, schema))
            .collect();
        if faults {
            list.push((FAULT_TOPIC, FAULT_SCHEMA_NAME, FAULT_SCHEMA.to_string()));
        }
        let channels: Vec<Value> = list
            .iter()
            .enumerate()
            .map(|(i, (topic, name, schema))| {
                json!({
                    "id": i + 1,
                    "topic": topic,
                    "encoding": "json",
                    "schemaName": name,
                    "schema": schema,
                    "schemaEncoding": "jsonschema",
                })
            })
            .collect();
        let advertise = json!({"op": "advertise", "channels": channels}).to_string();
        Hello {
            server_info,
            advertise,
            channels: list.len(),
        }
    }
}

/// A status message (level 0 info, 1 warning, 2 error).
pub(super) fn status(level: u8, message: &str) -> String {
    json!({"op": "status", "level": level, "message": message}).to_string()
}

/// What a client asked for.
#[derive(Debug, PartialEq, Eq)]
pub(super) enum ClientOp {
    /// (subscription id, channel id) pairs.
    Subscribe(Vec<(u32, u64)>),
    Unsubscribe(Vec<u32>),
    /// An op this server does not implement (ignored, with a status warning).
    Other(String),
}

/// Parses a client's text message; an error says what is wrong with it.
pub(super) fn parse_client(text: &str) -> Result<ClientOp, OpError> {
    let v: Value = serde_json::from_str(text).map_err(OpError::NotJson)?;
    let op = v.get("op").and_then(Value::as_str).ok_or(OpError::NoOp)?;
    let u32_of = |x: &Value, what: &'static str| -> Result<u32, OpError> {
        x.as_u64()
            .and_then(|n| u32::try_from(n).ok())
            .ok_or_else(|| OpError::NotU32 {
                op: op.into(),
                what,
            })
    };
    match op {
        "subscribe" => {
            let subs = v
                .get("subscriptions")
                .and_then(Value::as_array)
                .ok_or(OpError::NoSubscriptions)?;
            let mut out = Vec::with_capacity(subs.len());
            for s in subs {
                let id = u32_of(s.get("id").unwrap_or(&Value::Null), "id")?;
                let ch = s
                    .get("channelId")
                    .and_then(Value::as_u64)
                    .ok_or(OpError::ChannelId)?;
                out.push((id, ch));
            }
            Ok(ClientOp::Subscribe(out))
        }
        "unsubscribe" => {
            let ids = v
                .get("subscriptionIds")
                .and_then(Value::as_array)
                .ok_or(OpError::NoSubscriptionIds)?;
            let ids = ids
                .iter()
                .map(|x| u32_of(x, "subscriptionIds[]"))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(ClientOp::Unsubscribe(ids))
        }
        other => Ok(ClientOp::Other(other.to_string())),
    }
}

/// The binary `messageData` frame: opcode, subscription id (u32 LE), log time (u64 LE, ns),
/// payload.
pub(super) fn message_data(sub: u32, log_time: u64, payload: &[u8]) -> Vec<u8> {
    let mut f = Vec::with_capacity(13 + payload.len());
    f.push(OP_MESSAGE_DATA);
    f.extend_from_slice(&sub.to_le_bytes());
    f.extend_from_slice(&log_time.to_le_bytes());
    f.extend_from_slice(payload);
    f
}
