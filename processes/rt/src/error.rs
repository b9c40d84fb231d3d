//! Why a real-time or process call failed.

/// A refused or impossible request to the system. The messages name the call and its
/// arguments, e.g. `sched_setscheduler(SCHED_FIFO, 40): Operation not permitted (os error 1)`.
#[derive(Debug, thiserror::Error)]
pub enum RtError {
    /// A CPU index beyond what a `cpu_set_t` holds.
    #[error("cpu {0}: out of range")]
    CpuOutOfRange(usize),
    /// An empty CPU set.
    #[error("no CPU given")]
    NoCpu,
    /// The system refused the call.
    #[error("{call}: {source}")]
    Os {
        /// The call and its arguments, as the message shows them.
        call: String,
        #[source]
        source: std::io::Error,
    },
    /// The parent process that a stage was started by is gone.
    #[error("the bench (pid {0}) is gone")]
    ParentGone(u32),
}

impl RtError {
    /// `errno` (read first: formatting `call` may allocate, and an allocation may set it) for
    /// `call`.
    pub(crate) fn os(errno: std::io::Error, call: impl Into<String>) -> RtError {
        RtError::Os {
            call: call.into(),
            source: errno,
        }
    }

    /// Whether the system refused for want of a privilege (EPERM), as SCHED_FIFO without
    /// CAP_SYS_NICE is.
    pub fn is_not_permitted(&self) -> bool {
        matches!(self, RtError::Os { source, .. } if source.kind() == std::io::ErrorKind::PermissionDenied)
    }
}

/// For the callers that still return their errors as text.
impl From<RtError> for String {
    fn from(e: RtError) -> String {
        e.to_string()
    }
}
