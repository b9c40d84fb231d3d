//! Why a soak did not run, or its figure was not drawn.

use qc_analysis::log_analysis::AnalysisError;
use qc_session::{RunDirError, SessionError};

/// Why a soak failed (a failed run).
#[derive(Debug, thiserror::Error)]
pub enum SoakError {
    /// The soak keeps every tick in memory, and they would not fit.
    #[error(
        "a soak of {ticks} ticks keeps every tick in memory ({per_tick} bytes per tick: the \
         physics record, the timing and the platform sample): {:.1} GiB, more than 80 % of the \
         {:.1} GiB available (MemAvailable in /proc/meminfo); choose a shorter --duration",
        gib(*need),
        gib(*available)
    )]
    Memory {
        ticks: u64,
        per_tick: u64,
        need: u64,
        available: u64,
    },
    /// `--out` cannot be had.
    #[error(transparent)]
    Folder(#[from] RunDirError),
    /// The soak's session failed.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// The soak's log, read back, does not read.
    #[error(transparent)]
    Log(#[from] AnalysisError),
    /// The figure cannot be drawn.
    #[cfg(feature = "figures")]
    #[error(transparent)]
    Figure(#[from] qc_report::ReportError),
    /// A state the soak never makes (a bug, named).
    #[error("internal: {0}")]
    Internal(&'static str),
}

fn gib(b: u64) -> f64 {
    b as f64 / (1u64 << 30) as f64
}
