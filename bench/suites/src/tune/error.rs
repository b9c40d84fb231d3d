//! Why a tuning problem cannot be made, searched or written.

use qc_analysis::seeds::RunFailed;
use qc_scenario::ScenarioError;
use std::path::PathBuf;

/// Why a flag of `bench tune` does not parse (bad input).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpecError {
    /// `--param KEY=LO..HI` is not of that form.
    #[error("--param {text}: {why} (expected KEY=LO..HI, e.g. estimator.q1=1e-6..1e-2)")]
    Param { text: String, why: &'static str },
    /// `--param` names a key that is not a setting of the method.
    #[error("--param {text}: `{key}` cannot be tuned ({why})")]
    Fixed {
        text: String,
        key: String,
        why: &'static str,
    },
    /// A `--log` range that reaches 0 or below.
    #[error("--param {text}: a --log range must be positive (LO > 0)")]
    LogRange { text: String },
    /// `--constraint` is not of its form.
    #[error(
        "--constraint {text}: {why} (expected METRIC<=X or METRIC>=X, optionally @P% of the runs)"
    )]
    Constraint { text: String, why: String },
    /// `--constraint` names no metric.
    #[error("--constraint {text}: {source}")]
    ConstraintMetric { text: String, source: UnknownMetric },
    /// A seed list that is not a range, a seed or a list.
    #[error("{flag} {text}: expected a range A..B (inclusive), a seed, or a list A,B,C")]
    Seeds { flag: String, text: String },
    /// A seed range backwards or too long.
    #[error("{flag} {text}: A..B needs A <= B and at most 100000 seeds")]
    SeedRange { flag: String, text: String },
    /// A seed list that names a seed twice.
    #[error("{flag} {text}: a seed is named twice")]
    SeedTwice { flag: String, text: String },
}

impl From<SpecError> for String {
    fn from(e: SpecError) -> String {
        e.to_string()
    }
}

/// A name that is not one of [`super::spec::METRICS`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{name}` is not a metric (one of: {})", super::spec::METRICS.join(", "))]
pub struct UnknownMetric {
    pub name: String,
}

/// Why a point has no value of the objective (it is rejected).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NoValue {
    /// A run gave no metrics (it diverged, a signal went non-finite).
    #[error("{at}: {why}")]
    Run { at: String, why: RunFailed },
    /// The passive twin of a run gave no metrics.
    #[error("{at}, the passive twin: {why}")]
    Twin { at: String, why: RunFailed },
    /// The objective is not a finite number on a run.
    #[error("{objective} has no finite value on {at}")]
    NotFinite { objective: String, at: String },
}

/// Why a tuning problem cannot be made (bad input: the scenario or a `--param`), searched or
/// written (a failure).
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// The scenario file (or a point's `--set` overrides of it) does not load.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The resolved scenario is not TOML.
    #[error("{}: the resolved scenario does not parse: {source}", file.display())]
    Resolved {
        file: PathBuf,
        source: toml::de::Error,
    },
    #[error("--param {key}: named twice")]
    ParamTwice { key: String },
    /// `--param KEY[i]` where KEY is no array with an element i.
    #[error("--param {key}: `{base}` is not an array of the scenario with an element {index}")]
    NoElement {
        key: String,
        base: String,
        index: usize,
    },
    /// The scenario refuses a parameter's value at an end of its range (or inside).
    #[error("--param {key}={lo}..{hi}: {end} = {value} is rejected: {source}")]
    Rejected {
        key: String,
        lo: f64,
        hi: f64,
        end: &'static str,
        value: f64,
        source: Box<ScenarioError>,
    },
    /// The search found no point to report.
    #[error("the search evaluated no point")]
    NoPoint,
    /// The held-out runs of the starting settings have no objective.
    #[error("the starting settings on the test seeds: {0}")]
    StartOnTest(NoValue),
    /// The held-out runs of the tuned settings have no objective.
    #[error("the tuned settings on the test seeds: {0}")]
    TunedOnTest(NoValue),
    /// The optimiser refuses its settings (argmin's error, as it says it).
    #[error("{0}")]
    Solver(String),
    /// The optimiser stopped with an error.
    #[error("the search failed: {0}")]
    Search(String),
    #[error("the search's trace is poisoned")]
    Poisoned,
    /// The report's folder cannot be made.
    #[error("{}: cannot create: {source}", path.display())]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A report file cannot be written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The convergence figure cannot be drawn.
    #[cfg(feature = "figures")]
    #[error(transparent)]
    Figure(#[from] qc_report::ReportError),
}

impl From<TuneError> for String {
    fn from(e: TuneError) -> String {
        e.to_string()
    }
}
