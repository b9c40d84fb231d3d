//! Why the runtime could not name, open, or use a run's shared memory.

/// A failure of the runtime, by what it concerns. The messages are those the bench and the
/// stages print (the iceoryx2 error's debug text included where there is one).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RuntimeError {
    /// A run id that is not 1 to 18 of `[A-Za-z0-9-]`.
    #[error("run id {id:?}: {why}")]
    RunId { id: String, why: String },
    /// A name of the run that iceoryx2 or unix sockets cannot take (its root, prefix or a
    /// service's name).
    #[error("{0}")]
    Names(String),
    /// A port of a topic: its services, its creation, a loan, a send, a receive, a wait.
    #[error("topic {topic}: {what}")]
    Port { topic: &'static str, what: String },
    /// The run's iceoryx2 node.
    #[error("{0}")]
    Node(String),
    /// A file or folder of the run (its root, the owner file, the stages' folder).
    #[error("{0}")]
    Files(String),
}

impl RuntimeError {
    pub(crate) fn port(topic: &'static str, what: impl Into<String>) -> RuntimeError {
        RuntimeError::Port {
            topic,
            what: what.into(),
        }
    }
}

/// For the callers that still return their errors as text.
impl From<RuntimeError> for String {
    fn from(e: RuntimeError) -> String {
        e.to_string()
    }
}
