//! The error a verb reports to the user: one line and the exit code. The library crates return
//! typed errors; how each becomes an exit code is decided here, and only here.

use qc_analysis::log_analysis::AnalysisError;
use qc_analysis::output::OutputError;
use qc_suites::partition::PartitionError;
use qc_suites::{latency, regress, soak, study};

/// An error for the user: one line, and the exit code (2: bad input; 1: a run that failed).
#[derive(Debug)]
pub struct CliError {
    pub code: u8,
    pub msg: String,
}

impl CliError {
    /// Bad input: a file, a key or a flag the user gave (exit 2).
    pub fn input(msg: impl Into<String>) -> Self {
        CliError {
            code: 2,
            msg: msg.into(),
        }
    }

    /// A run (or its writing) that failed (exit 1).
    pub fn run(msg: impl Into<String>) -> Self {
        CliError {
            code: 1,
            msg: msg.into(),
        }
    }

    /// `what` needs a feature this bench was built without (exit 2, naming the feature).
    pub fn not_built(what: &str, feature: &str) -> Self {
        CliError::input(format!(
            "{what} needs the `{feature}` feature, and this bench was built without it: \
             rebuild it with `cargo build --release --features {feature}` (or \
             `cargo install --path . --features {feature}`)"
        ))
    }
}

impl From<qc_scenario::ScenarioError> for CliError {
    fn from(e: qc_scenario::ScenarioError) -> Self {
        CliError::input(e.to_string())
    }
}

/// A run folder another run holds is bad input (another --out); one that cannot be made, a
/// failure.
impl From<qc_session::RunDirError> for CliError {
    fn from(e: qc_session::RunDirError) -> Self {
        match e {
            qc_session::RunDirError::InUse { .. } => CliError::input(e.to_string()),
            qc_session::RunDirError::Io(_) => CliError::run(e.to_string()),
        }
    }
}

/// A log that cannot be read is bad input; records that do not score are a failed run.
impl From<AnalysisError> for CliError {
    fn from(e: AnalysisError) -> Self {
        match e {
            AnalysisError::Unreadable(_) => CliError::input(e.to_string()),
            AnalysisError::NotScorable { .. } => CliError::run(e.to_string()),
        }
    }
}

/// A file the user named that cannot be read or has no block is bad input; a file that cannot
/// be written is a failure.
impl From<OutputError> for CliError {
    fn from(e: OutputError) -> Self {
        if e.is_input() {
            CliError::input(e.to_string())
        } else {
            CliError::run(e.to_string())
        }
    }
}

/// Part files that do not merge are bad input (the files given); a part that cannot be encoded,
/// a failure.
impl From<PartitionError> for CliError {
    fn from(e: PartitionError) -> Self {
        if e.is_input() {
            CliError::input(e.to_string())
        } else {
            CliError::run(e.to_string())
        }
    }
}

/// Scenario paths without scenario files are bad input.
impl From<regress::DiscoverError> for CliError {
    fn from(e: regress::DiscoverError) -> Self {
        CliError::input(e.to_string())
    }
}

/// A study folder that does not make a study, or `--seeds 0`, is bad input.
impl From<study::PlanError> for CliError {
    fn from(e: study::PlanError) -> Self {
        CliError::input(e.to_string())
    }
}

/// A study run that diverged or does not score is a failed run.
impl From<study::RunError> for CliError {
    fn from(e: study::RunError) -> Self {
        CliError::run(e.to_string())
    }
}

/// Runs that do not answer the claims (the folder's cases are not the ones they read) are bad
/// input.
impl From<study::ClaimsError> for CliError {
    fn from(e: study::ClaimsError) -> Self {
        CliError::input(e.to_string())
    }
}

/// An unknown `--recorder` is bad input.
impl From<latency::UnknownRecorder> for CliError {
    fn from(e: latency::UnknownRecorder) -> Self {
        CliError::input(e.to_string())
    }
}

/// A latency benchmark that stopped, or whose report was not written, is a failed run.
impl From<latency::LatencyError> for CliError {
    fn from(e: latency::LatencyError) -> Self {
        CliError::run(e.to_string())
    }
}

/// A soak that does not fit in memory, failed, or whose figure was not drawn is a failed run.
impl From<soak::SoakError> for CliError {
    fn from(e: soak::SoakError) -> Self {
        CliError::run(e.to_string())
    }
}

/// A search that failed, or whose report was not written, is a failed run (the problem's own
/// errors, the flags and the scenario, are bad input: `tune.rs` says so where it makes it).
#[cfg(feature = "tune")]
impl From<qc_suites::tune::TuneError> for CliError {
    fn from(e: qc_suites::tune::TuneError) -> Self {
        CliError::run(e.to_string())
    }
}
