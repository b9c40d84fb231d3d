//! Why a study does not plan, run or answer its claims.

use crate::regress::DiscoverError;
use qc_scenario::ScenarioError;
use qc_stages::divergence::Divergence;
use qc_stages::ml::FitError;
use qc_stages::score::ScoreError;
use std::path::PathBuf;

/// Why the study folder does not make a study (bad input: the folder or `--seeds`).
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("{}: not a folder of scenario files", dir.display())]
    NotAFolder { dir: PathBuf },
    #[error(transparent)]
    Discover(#[from] DiscoverError),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A family of cases the study needs has no scenario file.
    #[error("{}: no scenario named `{name}` (the study needs {})", dir.display(), super::cases::REQUIRED.join(", "))]
    MissingFamily { dir: PathBuf, name: &'static str },
    #[error("--seeds: must be at least 1")]
    NoSeeds,
    /// Two files of other `[sweep] seeds`: cases would not pair by seed.
    #[error("{}: runs seeds {seeds:?} but {} runs {first:?}: the study pairs cases by seed, so every file needs the same [sweep] seeds", file.display(), first_file.display())]
    OtherSeeds {
        file: PathBuf,
        seeds: Vec<u64>,
        first_file: PathBuf,
        first: Vec<u64>,
    },
    #[error("{}: a [fault] scenario has no metrics; it does not belong in the study", file.display())]
    FaultScenario { file: PathBuf },
}

/// Why one seed of a study case gave no run (a failed run).
#[derive(Debug, thiserror::Error)]
#[error("{scenario} seed {seed}: {why}")]
pub struct RunError {
    pub scenario: String,
    pub seed: u64,
    pub why: RunFailure,
}

/// What went wrong in a study run.
#[derive(Debug, thiserror::Error)]
pub enum RunFailure {
    #[error("{0}")]
    Diverged(#[from] Divergence),
    #[error("{0}")]
    Score(#[from] ScoreError),
    /// The exact filter's window has no maximum-likelihood fit (the information bound).
    #[error("no maximum-likelihood fit of its {ticks}-tick d_s0 window: {source}")]
    NoFit { ticks: usize, source: FitError },
}
