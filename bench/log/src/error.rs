//! Errors of the run log. Every variant names the file.

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

use mcap::McapError;

/// Everything that can go wrong writing or reading a run log. Every variant names the file.
#[derive(Debug)]
pub enum LogError {
    /// Creating, writing, reading or seeking the file failed.
    Io {
        path: PathBuf,
        what: String,
        source: io::Error,
    },
    /// The MCAP layer failed while writing (usually an I/O error underneath).
    Mcap {
        path: PathBuf,
        what: String,
        source: McapError,
    },
    /// The file is not an MCAP file.
    NotMcap { path: PathBuf, detail: String },
    /// The file is a cut MCAP file with nothing usable in it (it ends before the run's metadata).
    Truncated { path: PathBuf, detail: String },
    /// The file is damaged: a CRC mismatch, a chunk that does not decompress, a bad record.
    Corrupt { path: PathBuf, detail: String },
    /// The file is a readable MCAP file but breaks the qcbench log contract (a missing or
    /// repeated message, a field that does not decode, a wrong schema, no qcbench metadata).
    Content { path: PathBuf, detail: String },
    /// The recorder's writer thread stopped (failed earlier, or the recorder is closed); the
    /// first error is repeated here and returned in full by [`Recorder::finish`](crate::Recorder::finish).
    Writer { path: PathBuf, detail: String },
    /// Samples were handed to a [`RecorderTx`](crate::RecorderTx) after [`Recorder::finish`](crate::Recorder::finish) had closed the log.
    LateSamples { path: PathBuf, count: u64 },
    /// A bug: the reader or writer panicked. Reported instead of unwinding into the caller.
    Internal { path: PathBuf, detail: String },
    /// A message breaks the qcbench log contract (as [`LogError::Content`]): it does not
    /// decode, its time is not its tick's, its channel's encoding is not JSON. `at`: where in
    /// the file (a chunk, the loose records).
    Message {
        path: PathBuf,
        at: String,
        source: MessageError,
    },
    /// A topic's ticks are not `from`, `from + 1`, ... (as [`LogError::Content`]).
    Ticks { path: PathBuf, source: TickError },
}

/// Why one message's payload does not decode (its codec's account).
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// Not the topic's JSON: a syntax error, a field of the wrong type, an unknown field.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A value in `nonfinite` that is finite (it belongs in the field itself).
    #[error("nonfinite.{field} = {bits:016x} is a finite value")]
    FiniteInNonfinite { field: &'static str, bits: u64 },
    #[error("field `{field}` is missing")]
    Missing { field: &'static str },
    #[error("field `{field}` is given both as a number and in `nonfinite`")]
    Both { field: &'static str },
}

/// Why one message breaks the log contract.
#[derive(Debug, thiserror::Error)]
pub enum MessageError {
    /// Its payload does not decode.
    #[error("{topic} message at log_time {log_time}: {source}")]
    Decode {
        topic: &'static str,
        log_time: u64,
        source: DecodeError,
    },
    /// Its log_time is not its tick's.
    #[error(
        "{topic} message of tick {tick} has log_time {log_time} (expected {})",
        tick.saturating_mul(crate::format::TICK_NS)
    )]
    Time {
        topic: &'static str,
        tick: u64,
        log_time: u64,
    },
    /// Its channel's message encoding is not JSON.
    #[error("channel {topic} has message encoding `{encoding}`, expected `json`")]
    Encoding { topic: String, encoding: String },
}

/// A topic whose ticks are not `from`, `from + 1`, ...
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TickError {
    #[error("missing message on {topic} at tick {tick} (the next one is tick {next})")]
    Missing {
        topic: &'static str,
        tick: u64,
        next: u64,
    },
    #[error("repeated or out-of-order message on {topic}: tick {tick} after tick {after}")]
    OutOfOrder {
        topic: &'static str,
        tick: u64,
        after: u64,
    },
}

/// Why a closed log is not complete ([`RecordStats::check_complete`](crate::RecordStats::check_complete)).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IncompleteLog {
    /// Ticks were handed over out of order (the recorder's account of them).
    #[error("ticks out of order: {}", problems.join("; "))]
    OutOfOrder { problems: Vec<String> },
    /// A topic has another number of messages than the run has ticks.
    #[error("{topic} has {messages} messages for {ticks} ticks")]
    Count {
        topic: &'static str,
        messages: u64,
        ticks: u64,
    },
    #[error("{} does not have exactly one message", crate::format::SUMMARY_TOPIC)]
    Summary,
}

impl LogError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            LogError::Io { path, .. }
            | LogError::Mcap { path, .. }
            | LogError::NotMcap { path, .. }
            | LogError::Truncated { path, .. }
            | LogError::Corrupt { path, .. }
            | LogError::Content { path, .. }
            | LogError::Writer { path, .. }
            | LogError::LateSamples { path, .. }
            | LogError::Internal { path, .. }
            | LogError::Message { path, .. }
            | LogError::Ticks { path, .. } => path,
        }
    }
}

impl fmt::Display for LogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path().display();
        match self {
            LogError::Io { what, source, .. } => write!(f, "{p}: {what}: {source}"),
            LogError::Mcap { what, source, .. } => match source {
                McapError::Io(e) => write!(f, "{p}: {what}: {e}"),
                e => write!(f, "{p}: {what}: {e}"),
            },
            LogError::NotMcap { detail, .. } => write!(f, "{p}: not an MCAP file: {detail}"),
            LogError::Truncated { detail, .. } => write!(f, "{p}: truncated: {detail}"),
            LogError::Corrupt { detail, .. } => write!(f, "{p}: damaged MCAP file: {detail}"),
            LogError::Content { detail, .. } => write!(f, "{p}: not a valid qcbench log: {detail}"),
            LogError::Writer { detail, .. } => write!(f, "{p}: recorder stopped: {detail}"),
            LogError::LateSamples { count, .. } => write!(
                f,
                "{p}: {count} sample(s) were sent after finish() closed the log and are not in it"
            ),
            LogError::Internal { detail, .. } => write!(f, "{p}: internal error: {detail}"),
            LogError::Message { at, source, .. } => {
                write!(f, "{p}: not a valid qcbench log: {at}: {source}")
            }
            LogError::Ticks { source, .. } => write!(f, "{p}: not a valid qcbench log: {source}"),
        }
    }
}

impl std::error::Error for LogError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            LogError::Io { source, .. } => Some(source),
            LogError::Mcap { source, .. } => Some(source),
            LogError::Message { source, .. } => Some(source),
            LogError::Ticks { source, .. } => Some(source),
            _ => None,
        }
    }
}

pub(super) fn io_err(
    path: &Path,
    what: impl Into<String>,
) -> impl FnOnce(io::Error) -> LogError + '_ {
    let what = what.into();
    move |source| LogError::Io {
        path: path.to_path_buf(),
        what,
        source,
    }
}

pub(super) fn mcap_err(
    path: &Path,
    what: impl Into<String>,
) -> impl FnOnce(McapError) -> LogError + '_ {
    let what = what.into();
    move |source| LogError::Mcap {
        path: path.to_path_buf(),
        what,
        source,
    }
}

pub(super) fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic".to_string()
    }
}

/// A damaged file.
pub(super) fn corrupt(path: &Path, detail: String) -> LogError {
    LogError::Corrupt {
        path: path.to_path_buf(),
        detail,
    }
}

/// A readable file that breaks the log contract.
pub(super) fn content(path: &Path, detail: String) -> LogError {
    LogError::Content {
        path: path.to_path_buf(),
        detail,
    }
}
