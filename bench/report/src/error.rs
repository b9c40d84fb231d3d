//! Why a report or a figure could not be written: each names the file or folder.

use qc_analysis::log_analysis::AnalysisError;
use qc_stages::divergence::Divergence;
use qc_stages::score::ScoreError;
use std::path::PathBuf;

/// A report or a figure that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("report {}: no runs to report (at least one run is needed)", dir.display())]
    NoRuns { dir: PathBuf },
    #[error("report {}: every run has no records (nothing to plot)", dir.display())]
    NoRecords { dir: PathBuf },
    #[error("{}: cannot create: {error}", path.display())]
    Create {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{}: cannot write: {error}", path.display())]
    Write {
        path: PathBuf,
        error: std::io::Error,
    },
    /// plotters' own error, as text (its error type is generic over the backend).
    #[error("{}: cannot draw the figure: {message}", path.display())]
    Draw { path: PathBuf, message: String },
    /// A log to report cannot be read, or its scenario not rebuilt (bad input).
    #[error(transparent)]
    Log(#[from] AnalysisError),
    /// What a report shows cannot be computed: the run has no metrics (a ride that never
    /// happened), or its passive twin failed.
    #[error(transparent)]
    Run(#[from] RunError),
}

/// Why what a report shows cannot be computed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario's run stopped at a value a stage rejected.
    #[error("{scenario}: {source}")]
    Diverged {
        scenario: String,
        source: Divergence,
    },
    /// The passive twin's run stopped at a value a stage rejected.
    #[error("the passive twin: {0}")]
    TwinDiverged(Divergence),
    /// A run's records do not score.
    #[error("{scenario}: {source}")]
    Score {
        scenario: String,
        source: ScoreError,
    },
    /// The log's `/summary` is not of this bench's shape.
    #[error(transparent)]
    Summary(AnalysisError),
}

impl ReportError {
    /// The folder `path` could not be made.
    pub(crate) fn create(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |error| ReportError::Create {
            path: path.to_path_buf(),
            error,
        }
    }

    /// The file `path` could not be written.
    pub(crate) fn write(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |error| ReportError::Write {
            path: path.to_path_buf(),
            error,
        }
    }

    /// The figure `path` could not be drawn.
    #[cfg(feature = "figures")]
    pub(crate) fn draw<'a>(
        path: &'a std::path::Path,
    ) -> impl Fn(&dyn std::fmt::Display) -> Self + 'a {
        move |e| ReportError::Draw {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
}
