//! A minimal viewer: connects to a live server, subscribes to every advertised channel and reads
//! everything until the server closes, counting messages per topic. `bench latency --live`
//! connects one to the live ring (a viewer that keeps up, on the CPUs the ring does not use);
//! the unit tests use it too. (The end-to-end tests use an independent client, in Python.)

use std::collections::BTreeMap;
use std::net::{SocketAddr, TcpStream};
use std::thread::JoinHandle;
use std::time::Duration;

use serde_json::{json, Value};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::Message;

use super::{ViewerError, SUBPROTOCOL};

/// What a viewer received.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Received {
    /// The `serverInfo` op.
    pub server_info: Value,
    /// The advertised channels (the `advertise` ops' `channels`).
    pub channels: Vec<Value>,
    /// Messages per topic.
    pub counts: BTreeMap<String, u64>,
    /// The payloads of the first messages per topic (up to `keep` each), with their log time.
    pub first: BTreeMap<String, Vec<(u64, Vec<u8>)>>,
}

/// Connects to `addr`, subscribes to every channel, and reads on a thread of its own until the
/// server closes the connection (pinned to `cpus` when not empty). Keeps the first `keep`
/// payloads of each topic. Returns once subscribed.
pub fn spawn_viewer(
    addr: SocketAddr,
    cpus: &[usize],
    keep: usize,
) -> Result<JoinHandle<Result<Received, ViewerError>>, ViewerError> {
    let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(5))
        .map_err(|source| ViewerError::Connect { addr, source })?;
    let mut req = format!("ws://{addr}/").into_client_request()?;
    req.headers_mut().insert(
        "sec-websocket-protocol",
        HeaderValue::from_static(SUBPROTOCOL),
    );
    let (mut ws, _) =
        tungstenite::client(req, stream).map_err(|e| ViewerError::Handshake(e.to_string()))?;
    let mut got = Received::default();
    // serverInfo, then advertise.
    while got.channels.is_empty() {
        match ws.read()? {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(t.as_str())?;
                match v["op"].as_str() {
                    Some("serverInfo") => got.server_info = v,
                    Some("advertise") => {
                        got.channels = v["channels"].as_array().cloned().unwrap_or_default()
                    }
                    _ => {}
                }
            }
            Message::Close(_) => return Err(ViewerError::ClosedEarly),
            _ => {}
        }
    }
    let mut topic_of: BTreeMap<u64, String> = BTreeMap::new();
    let subs: Vec<Value> = got
        .channels
        .iter()
        .enumerate()
        .map(|(i, c)| {
            topic_of.insert(i as u64, c["topic"].as_str().unwrap_or("").to_string());
            json!({"id": i, "channelId": c["id"]})
        })
        .collect();
    ws.send(Message::text(
        json!({"op": "subscribe", "subscriptions": subs}).to_string(),
    ))
    .map_err(ViewerError::Subscribe)?;
    let cpus = cpus.to_vec();
    std::thread::Builder::new()
        .name("qc-viewer-client".into())
        .spawn(move || {
            if !cpus.is_empty() {
                let _ = qc_rt::pin_to_cpus(&cpus);
            }
            loop {
                match ws.read() {
                    Ok(Message::Binary(b)) if b.len() >= 13 && b[0] == 1 => {
                        let sub = u32::from_le_bytes([b[1], b[2], b[3], b[4]]) as u64;
                        let t = u64::from_le_bytes(b[5..13].try_into().unwrap_or([0; 8]));
                        let topic = topic_of.get(&sub).cloned().unwrap_or_default();
                        let first = got.first.entry(topic.clone()).or_default();
                        if first.len() < keep {
                            first.push((t, b[13..].to_vec()));
                        }
                        *got.counts.entry(topic).or_default() += 1;
                    }
                    Ok(Message::Close(_)) => {}
                    Ok(_) => {}
                    Err(tungstenite::Error::ConnectionClosed)
                    | Err(tungstenite::Error::AlreadyClosed) => return Ok(got),
                    Err(e) => return Err(ViewerError::Ws(e)),
                }
            }
        })
        .map_err(ViewerError::Thread)
}
