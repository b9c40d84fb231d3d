//! Why the latency benchmark did not run or was not written.

use qc_session::{AttachError, RunDirError, SessionError};
use std::path::PathBuf;

/// `--recorder` is not one of its values (bad input).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("recorder {text:?}: expected on, off or both")]
pub struct UnknownRecorder {
    pub text: String,
}

/// Why the benchmark stopped, or its report was not written (a failed run).
#[derive(Debug, thiserror::Error)]
pub enum LatencyError {
    /// The run folder (`--out` or a temporary one) cannot be had.
    #[error(transparent)]
    Folder(#[from] RunDirError),
    /// The load or the platform thread that run through every round.
    #[error(transparent)]
    Watchers(#[from] AttachError),
    /// A ring's session failed.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// A ring of a round failed: which, and why.
    #[error("{ring} ring, round {round}: {source}")]
    Ring {
        ring: &'static str,
        round: u32,
        source: Box<LatencyError>,
    },
    /// `qc-bridge ping` cannot be started.
    #[error("{program} ping: cannot start: {source}")]
    PingStart {
        program: String,
        source: std::io::Error,
    },
    /// `qc-bridge ping` failed: its status and the last line it wrote.
    #[error("{program} ping ({status}): {message}")]
    Ping {
        program: String,
        status: std::process::ExitStatus,
        message: String,
    },
    /// The round trips or the bridged segments a round wrote cannot be read.
    #[error("{}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The round trips a round wrote are not `ticks` of 8 bytes.
    #[error("{}: {bytes} bytes, expected {ticks} round trips of 8", path.display())]
    RoundTrips {
        path: PathBuf,
        bytes: usize,
        ticks: u64,
    },
    /// The bridged segments are not whole rows.
    #[error("{}: {bytes} bytes, not rows of {row_bytes}", path.display())]
    Segments {
        path: PathBuf,
        bytes: usize,
        row_bytes: usize,
    },
    /// A figure of the report.
    #[error(transparent)]
    Figure(#[from] qc_report::ReportError),
    /// The report cannot be written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A state the benchmark never makes (a bug, named).
    #[error("internal: {0}")]
    Internal(&'static str),
}
