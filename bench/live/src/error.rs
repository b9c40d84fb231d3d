//! Why the live server, a viewer of it, or a client's op failed.

use std::net::SocketAddr;

/// Why the live server did not start (`--live ADDR`).
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The address cannot be bound.
    #[error("--live {addr}: cannot listen: {source}")]
    Listen {
        addr: String,
        source: std::io::Error,
    },
    /// The bound socket cannot be set up (its address, non-blocking).
    #[error("--live {addr}: {source}")]
    Socket {
        addr: String,
        source: std::io::Error,
    },
    /// The live thread cannot be started.
    #[error("--live {addr}: cannot start the live thread: {source}")]
    Thread {
        addr: String,
        source: std::io::Error,
    },
}

/// Why the minimal viewer ([`crate::client`]) did not connect, subscribe or read to the end.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    #[error("viewer: cannot connect to {addr}: {source}")]
    Connect {
        addr: SocketAddr,
        source: std::io::Error,
    },
    /// The WebSocket handshake failed (tungstenite's account of it).
    #[error("viewer: handshake: {0}")]
    Handshake(String),
    /// The WebSocket failed (reading, or making the request).
    #[error("viewer: {0}")]
    Ws(#[from] tungstenite::Error),
    /// The server's op is not JSON.
    #[error("viewer: {0}")]
    Json(#[from] serde_json::Error),
    #[error("viewer: closed before advertising")]
    ClosedEarly,
    #[error("viewer: subscribe: {0}")]
    Subscribe(tungstenite::Error),
    /// The viewer's thread cannot be started.
    #[error("viewer: {0}")]
    Thread(std::io::Error),
}

/// What is wrong with a client's text op (the status reply says it).
#[derive(Debug, thiserror::Error)]
pub(crate) enum OpError {
    #[error("not JSON: {0}")]
    NotJson(serde_json::Error),
    #[error("no \"op\" string")]
    NoOp,
    #[error("{op}: {what} must be a 32-bit unsigned integer")]
    NotU32 { op: String, what: &'static str },
    #[error("subscribe: no \"subscriptions\" array")]
    NoSubscriptions,
    #[error("subscribe: channelId must be an unsigned integer")]
    ChannelId,
    #[error("unsubscribe: no \"subscriptionIds\" array")]
    NoSubscriptionIds,
}

/// Why a viewer's connection ended in error (what its account says, after `ended: `).
#[derive(Debug, thiserror::Error)]
pub(crate) enum ServeError {
    #[error("{0}")]
    Setup(std::io::Error),
    #[error("handshake failed: {0}")]
    Handshake(String),
    #[error("sending serverInfo: {0}")]
    ServerInfo(tungstenite::Error),
    #[error("sending advertise: {0}")]
    Advertise(tungstenite::Error),
    #[error("read: {0}")]
    Read(tungstenite::Error),
    #[error("write: {0}")]
    Write(tungstenite::Error),
}
