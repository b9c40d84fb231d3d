//! Why a half of the bridge failed, by what it concerns.

/// A failure of the bridge. The messages are those the halves print.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BridgeError {
    /// The other half spoke the bridge's contract wrongly: a request or a reply that does not
    /// parse, another protocol or version, a message of the wrong length.
    #[error("{0}")]
    Contract(String),
    /// The scenario part of a request: not TOML, or keys the host does not take.
    #[error("{0}")]
    Scenario(String),
    /// The Zenoh link over TLS: configured, opened, declared, matched.
    #[error("{0}")]
    Link(String),
    /// The certificates: made or written (`qc-bridge certs`), or found for a link.
    #[error("{0}")]
    Certs(String),
}

/// For the callers that still return their errors as text.
impl From<BridgeError> for String {
    fn from(e: BridgeError) -> String {
        e.to_string()
    }
}
