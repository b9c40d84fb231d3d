//! `bench study [DIR]`: the thesis's chapter 7, reproduced or refuted. Runs the scenario files
//! of the study folder (default `scenarios/thesis/`) in process for the same seeds, answers each
//! claim of Tables 7.1-7.7 and the combined run with the bench's numbers (mean, sd and 95 %
//! interval over the seeds, paired by seed), judges it by the rule of [`verdict`], and writes
//! `reports/thesis/README.md` with its SVG figures. The output has no date and no machine name:
//! the same model gives the same bytes.

pub mod cases;
pub mod claims;
mod error;
pub mod junit;
pub mod markdown;
pub mod verdict;

pub use claims::ClaimsError;
pub use error::{PlanError, RunError, RunFailure};

/// The default study folder and report folder.
pub const DEFAULT_DIR: &str = "scenarios/thesis";
pub const DEFAULT_OUT: &str = "reports/thesis";
