//! The error a verb reports to the user: one line and the exit code.

/// An error for the user: one line, and the exit code (2: bad input; 1: a run that failed).
#[derive(Debug)]
pub struct CliError {
    pub code: u8,
    pub msg: String,
}

impl CliError {
    pub fn input(msg: impl Into<String>) -> Self {
        CliError {
            code: 2,
            msg: msg.into(),
        }
    }
    pub fn run(msg: impl Into<String>) -> Self {
        CliError {
            code: 1,
            msg: msg.into(),
        }
    }
}

impl From<qc_scenario::ScenarioError> for CliError {
    fn from(e: qc_scenario::ScenarioError) -> Self {
        CliError::input(e.to_string())
    }
}
