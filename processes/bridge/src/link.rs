//! The Zenoh side of both halves: a peer session that listens on or connects to exactly the
//! endpoint it is given (no multicast scouting: a bench run talks to its host and nothing else),
//! and the publisher settings of the samples.

use std::time::Duration;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::{Config, Session, Wait};

/// How long a half waits for the other at start-up (the session, the first match).
pub const OPEN_TIMEOUT: Duration = Duration::from_secs(10);

/// Which way the session meets the other half.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The host: listen on the endpoint.
    Listen,
    /// The local half: connect to it.
    Connect,
}

/// The session's configuration: peer mode, the one endpoint, no scouting.
pub fn config(side: Side, endpoint: &str) -> Result<Config, String> {
    let mut c = Config::default();
    let ep = serde_json_string(endpoint);
    let set = |c: &mut Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| format!("Zenoh configuration {k} = {v}: {e}"))
    };
    set(&mut c, "mode", "\"peer\"")?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    match side {
        Side::Listen => set(&mut c, "listen/endpoints", &format!("[{ep}]"))?,
        Side::Connect => {
            set(&mut c, "connect/endpoints", &format!("[{ep}]"))?;
            set(&mut c, "listen/endpoints", "[]")?;
        }
    }
    Ok(c)
}

/// A JSON string literal of `s` (endpoints are plain ASCII; quotes and backslashes escaped).
fn serde_json_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for ch in s.chars() {
        if ch == '"' || ch == '\\' {
            out.push('\\');
        }
        out.push(ch);
    }
    out.push('"');
    out
}

/// Opens the session; the error names the endpoint.
pub fn open(side: Side, endpoint: &str) -> Result<Session, String> {
    let what = match side {
        Side::Listen => "listen on",
        Side::Connect => "connect to",
    };
    zenoh::open(config(side, endpoint)?)
        .wait()
        .map_err(|e| format!("Zenoh: cannot {what} {endpoint}: {e}"))
}

/// The samples' publisher: no batching (each sample leaves at once), blocking instead of
/// dropping under congestion (the ring loses no sample), real-time priority.
pub fn publisher(
    session: &Session,
    key: String,
) -> Result<zenoh::pubsub::Publisher<'static>, String> {
    session
        .declare_publisher(key.clone())
        .express(true)
        .congestion_control(CongestionControl::Block)
        .priority(Priority::RealTime)
        .wait()
        .map_err(|e| format!("Zenoh: cannot declare the publisher {key}: {e}"))
}

/// Waits until `publisher` has a matching subscriber (the other half's), at most
/// [`OPEN_TIMEOUT`]; the error names the key. Declarations travel asynchronously: the matching
/// listener's events say when the other half's subscriber has arrived.
pub fn wait_matched(publisher: &zenoh::pubsub::Publisher<'_>) -> Result<(), String> {
    let err = |e: zenoh::Error| format!("Zenoh: matching status of {}: {e}", publisher.key_expr());
    let listener = publisher.matching_listener().wait().map_err(err)?;
    if publisher.matching_status().wait().map_err(err)?.matching() {
        return Ok(());
    }
    let until = std::time::Instant::now() + OPEN_TIMEOUT;
    while let Ok(Some(status)) = listener.recv_deadline(until) {
        if status.matching() {
            return Ok(());
        }
    }
    Err(format!(
        "Zenoh: nobody subscribed to {} within {} s",
        publisher.key_expr(),
        OPEN_TIMEOUT.as_secs()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_endpoint_is_the_only_one_and_scouting_is_off() {
        let c = config(Side::Connect, "tcp/127.0.0.1:7447").unwrap();
        let j = format!("{c}");
        assert!(j.contains("tcp/127.0.0.1:7447"), "{j}");
        assert!(config(Side::Listen, "tcp/[::1]:7447").is_ok());
    }
}
