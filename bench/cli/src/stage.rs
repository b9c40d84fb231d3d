//! `bench stage ROLE ...` (hidden): one stage process of a run, started by the bench from its own
//! executable (see `qc_session::orchestrator`).

use clap::Args;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct StageCmd {
    /// plant, sensor, estimator or controller.
    #[arg(value_parser = clap::value_parser!(StageNameArg))]
    pub role: StageNameArg,
    #[command(flatten)]
    pub args: qc_runtime::StageArgs,
}

/// A stage name on the command line (parsed by `StageName`'s `FromStr`).
#[derive(Debug, Clone, Copy)]
pub struct StageNameArg(pub qc_stages::StageName);

impl std::str::FromStr for StageNameArg {
    type Err = qc_stages::UnknownStage;
    fn from_str(s: &str) -> Result<Self, qc_stages::UnknownStage> {
        s.parse().map(StageNameArg)
    }
}

/// Runs the stage (with the `fmu` feature, an FMU where the scenario puts one in its place);
/// its exit code is the process's.
pub fn execute(s: &StageCmd) -> ExitCode {
    #[cfg(feature = "fmu")]
    let code = qc_fmu::run_stage(s.role.0, &s.args);
    #[cfg(not(feature = "fmu"))]
    let code = qc_runtime::run_stage(s.role.0, &s.args);
    ExitCode::from(u8::try_from(code).unwrap_or(1))
}
