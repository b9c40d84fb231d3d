//! The identity of a stage: one enum for the scenario (`[fault] stage`, `[stages]`), the
//! runtime (which loop a process runs) and the bench (which process did what).

use serde::{Deserialize, Serialize};

/// The four stages, in ring order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StageName {
    Plant,
    Sensor,
    Estimator,
    Controller,
}

impl StageName {
    pub const ALL: [StageName; 4] = [
        StageName::Plant,
        StageName::Sensor,
        StageName::Estimator,
        StageName::Controller,
    ];

    /// "plant", "sensor", "estimator", "controller".
    pub fn name(self) -> &'static str {
        match self {
            StageName::Plant => "plant",
            StageName::Sensor => "sensor",
            StageName::Estimator => "estimator",
            StageName::Controller => "controller",
        }
    }

    /// The stage's process name: "qc-plant", ... (its alias executable, and the name a stage
    /// process gives itself in `ps` and in its messages).
    pub fn binary(self) -> &'static str {
        match self {
            StageName::Plant => "qc-plant",
            StageName::Sensor => "qc-sensor",
            StageName::Estimator => "qc-estimator",
            StageName::Controller => "qc-controller",
        }
    }
}

impl std::fmt::Display for StageName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not one of the four stages'.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown stage {name:?}: one of plant, sensor, estimator, controller")]
pub struct UnknownStage {
    pub name: String,
}

impl std::str::FromStr for StageName {
    type Err = UnknownStage;
    fn from_str(s: &str) -> Result<Self, UnknownStage> {
        StageName::ALL
            .into_iter()
            .find(|n| n.name() == s)
            .ok_or_else(|| UnknownStage { name: s.into() })
    }
}
