//! `[stages]` and `[fault]` (multi-process runs): external executables that replace a stage,
//! and a deliberate stage fault that the bench must catch.

use crate::error::{Check, ScenarioError};
use qc_stages::StageName;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

/// External executables that replace a stage (they must speak the wire contract).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StageOverrides {
    pub plant: Option<StageCommand>,
    pub sensor: Option<StageCommand>,
    pub estimator: Option<StageCommand>,
    pub controller: Option<StageCommand>,
}

impl StageOverrides {
    /// The replacement of the stage `name`, if any.
    pub fn get(&self, name: StageName) -> Option<&StageCommand> {
        match name {
            StageName::Plant => self.plant.as_ref(),
            StageName::Sensor => self.sensor.as_ref(),
            StageName::Estimator => self.estimator.as_ref(),
            StageName::Controller => self.controller.as_ref(),
        }
    }
}

/// How to start an external stage: an executable (`"/path/to/exe"`), or a program and its
/// first arguments (`["python3", "examples/python/skyhook.py"]`). The bench appends the stage
/// options (`--run-id ID --scenario FILE ...`). A program without a `/` is looked up in PATH;
/// relative paths are relative to the bench's working directory. Or an FMU
/// (`{ fmu = "ctrl.fmu", map = { ... }, params = { ... } }`), which the bench's own stage process
/// loads and steps (`qc_runtime::fmu`).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum StageCommand {
    Program(String),
    Argv(Vec<String>),
    Fmu(FmuStage),
}

/// An FMI 2.0 co-simulation FMU in a stage's place (docs/architecture.md, "The FMU stage").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmuStage {
    /// The `.fmu` file (relative paths are relative to the bench's working directory).
    pub fmu: String,
    /// FMU variable name -> the stage's field, for the FMU's inputs and outputs whose names are
    /// not the fields' own (the variable's causality says which side: an input is fed from the
    /// stage's input sample, an output fills the stage's output sample).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub map: BTreeMap<String, String>,
    /// Start values of the FMU's Real parameters (causality `parameter`), set before its
    /// initialisation.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub params: BTreeMap<String, f64>,
}

impl<'de> Deserialize<'de> for StageCommand {
    /// A string, an array of strings, or an FMU table; a bad FMU table names its bad key.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Program(String),
            Argv(Vec<String>),
            Table(toml::Table),
        }
        match Raw::deserialize(d).map_err(|_| {
            serde::de::Error::custom(
                "expected an executable (a string), a program and its arguments (an array of \
                 strings), or an FMU ({ fmu = \"path.fmu\", map = { ... }, params = { ... } })",
            )
        })? {
            Raw::Program(p) => Ok(StageCommand::Program(p)),
            Raw::Argv(v) => Ok(StageCommand::Argv(v)),
            Raw::Table(t) => FmuStage::deserialize(toml::Value::Table(t))
                .map(StageCommand::Fmu)
                .map_err(|e| serde::de::Error::custom(format!("an FMU stage: {}", e.message()))),
        }
    }
}

impl StageCommand {
    /// The program and its first arguments (empty for an FMU: the bench's own stage runs it).
    pub fn argv(&self) -> &[String] {
        match self {
            StageCommand::Program(p) => std::slice::from_ref(p),
            StageCommand::Argv(v) => v,
            StageCommand::Fmu(_) => &[],
        }
    }

    /// The FMU, when the stage is one.
    pub fn fmu(&self) -> Option<&FmuStage> {
        match self {
            StageCommand::Fmu(f) => Some(f),
            _ => None,
        }
    }
}

/// How a stage misbehaves on purpose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The stage process exits with an error at `tick`.
    Exit,
    /// The stage process stops responding at `tick` (the watchdog must catch it).
    Stall,
}

impl FaultKind {
    pub fn as_str(self) -> &'static str {
        match self {
            FaultKind::Exit => "exit",
            FaultKind::Stall => "stall",
        }
    }
}

/// A deliberate fault (multi-process runs only).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultCfg {
    pub stage: StageName,
    pub tick: u64,
    pub kind: FaultKind,
}

impl fmt::Display for FaultCfg {
    /// "estimator exit at tick 1000".
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} {} at tick {}",
            self.stage.name(),
            self.kind.as_str(),
            self.tick
        )
    }
}

/// `[stages]`: every replacement names a program, or an FMU file (the controller only: the FMU
/// stage maps the controller's fields; its parameters finite).
pub(crate) fn validate_stages(s: &StageOverrides, chk: Check) -> Result<(), ScenarioError> {
    for name in StageName::ALL {
        let Some(cmd) = s.get(name) else {
            continue;
        };
        let key = format!("stages.{}", name.name());
        if let Some(f) = cmd.fmu() {
            if name != StageName::Controller {
                return chk.bad(
                    &key,
                    format!(
                        "an FMU can replace the controller only (the FMU stage maps the \
                         controller's estimate and command fields), not the {}",
                        name.name()
                    ),
                );
            }
            if f.fmu.trim().is_empty() {
                return chk.bad(&format!("{key}.fmu"), "must name an .fmu file".into());
            }
            for (p, v) in &f.params {
                if !v.is_finite() {
                    return chk.bad(
                        &format!("{key}.params.{p}"),
                        format!("must be a finite number (got {v})"),
                    );
                }
            }
            continue;
        }
        if cmd.argv().first().is_none_or(|p| p.trim().is_empty()) {
            return chk.bad(
                &key,
                "must name an executable, or a program and its arguments".into(),
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::test_util::err;

    #[test]
    fn fault_section_is_validated_and_errors_name_the_key() {
        let ok = Scenario::from_toml_str(
            "duration = 2.0\n[fault]\nstage = \"estimator\"\ntick = 1000\nkind = \"exit\"\n",
            "x.toml",
        )
        .unwrap();
        assert_eq!(
            ok.fault,
            Some(FaultCfg {
                stage: StageName::Estimator,
                tick: 1000,
                kind: FaultKind::Exit
            })
        );
        // The resolved TOML keeps the fault.
        assert_eq!(
            Scenario::from_toml_str(&ok.to_toml_string(), "r").unwrap(),
            ok
        );
        let f = |body: &str| format!("duration = 2.0\n[fault]\n{body}\n");
        // The last tick of the run is 1999: 2000 can never happen.
        let e = err(&f("stage = \"plant\"\ntick = 2000\nkind = \"exit\""), &[]);
        assert_eq!(e.key, "fault.tick", "{e}");
        assert!(e.msg.contains("2000 ticks"), "{e}");
        assert!(Scenario::from_toml_str(
            &f("stage = \"plant\"\ntick = 1999\nkind = \"stall\""),
            "x"
        )
        .is_ok());
        // With the d_s0 phase, its maximum length counts.
        let phase = [
            "estimator.ds0_phase=true".to_string(),
            "estimator.max_time=1.0".to_string(),
        ];
        assert!(Scenario::from_toml_with_sets(
            &f("stage = \"plant\"\ntick = 2999\nkind = \"exit\""),
            &phase,
            "x"
        )
        .is_ok());
        let e = Scenario::from_toml_with_sets(
            &f("stage = \"plant\"\ntick = 3000\nkind = \"exit\""),
            &phase,
            "x",
        )
        .unwrap_err();
        assert_eq!(e.key, "fault.tick", "{e}");
        let e = err(&f("stage = \"motor\"\ntick = 1\nkind = \"exit\""), &[]);
        assert_eq!(e.key, "fault.stage", "{e}");
        assert!(e.msg.contains("motor"), "{e}");
        let e = err(&f("stage = \"plant\"\ntick = 1\nkind = \"hang\""), &[]);
        assert_eq!(e.key, "fault.kind", "{e}");
        assert!(e.msg.contains("hang"), "{e}");
        let e = err(&f("stage = \"plant\"\ntick = -1\nkind = \"exit\""), &[]);
        assert_eq!(e.key, "fault.tick", "{e}");
        let e = err(
            &f("stage = \"plant\"\ntick = 1\nkind = \"exit\"\nafter = 3"),
            &[],
        );
        assert_eq!(e.key, "fault.after", "{e}");
        let e = err(&f("stage = \"plant\"\ntick = 1"), &[]);
        assert!(e.key.starts_with("fault"), "{e}");
        assert!(e.msg.contains("kind"), "{e}");
        let e = err(
            &f("stage = \"sensor\"\ntick = 1\nkind = \"exit\"\n[stages]\nsensor = \"/x/qc-sensor\""),
            &[],
        );
        assert_eq!(e.key, "fault.stage", "{e}");
        let e = err(
            &f("stage = \"sensor\"\ntick = 1\nkind = \"exit\"\n[[bands]]\nmetric = \"accel_rms\"\nmax = 1.0"),
            &[],
        );
        assert_eq!(e.key, "bands", "{e}");
    }
}

#[cfg(test)]
mod fmu_tests {
    use crate::scenario::Scenario;
    use crate::test_util::err;

    #[test]
    fn an_fmu_controller_is_parsed_round_trips_and_bad_tables_name_the_key() {
        let s = Scenario::from_toml_str(
            "[stages]\ncontroller = { fmu = \"ctrl.fmu\", map = { v_body = \"x4\", F = \"fa\" }, params = { k4 = 3000 } }\n",
            "x.toml",
        )
        .unwrap();
        let f = s.stages.controller.as_ref().and_then(|c| c.fmu()).unwrap();
        assert_eq!(f.fmu, "ctrl.fmu");
        assert_eq!(f.map["v_body"], "x4");
        assert_eq!(f.map["F"], "fa");
        assert_eq!(f.params["k4"], 3000.0);
        assert!(s.stages.controller.as_ref().unwrap().argv().is_empty());
        // The resolved TOML (what the stage process reads) keeps the FMU.
        assert_eq!(
            Scenario::from_toml_str(&s.to_toml_string(), "r").unwrap(),
            s
        );
        // A program is still a program.
        let p = Scenario::from_toml_str("[stages]\ncontroller = \"/x/ctrl\"\n", "x").unwrap();
        assert_eq!(p.stages.controller.unwrap().argv(), ["/x/ctrl"]);
        let e = err(
            "[stages]\ncontroller = { fmu = \"c.fmu\", mapp = {} }\n",
            &[],
        );
        assert_eq!(e.key, "stages.controller", "{e}");
        assert!(
            e.msg.contains("an FMU stage") && e.msg.contains("mapp"),
            "{e}"
        );
        let e = err("[stages]\ncontroller = 3\n", &[]);
        assert_eq!(e.key, "stages.controller", "{e}");
        assert!(e.msg.contains("or an FMU"), "{e}");
        let e = err("[stages]\nestimator = { fmu = \"e.fmu\" }\n", &[]);
        assert_eq!(e.key, "stages.estimator", "{e}");
        assert!(e.msg.contains("controller only"), "{e}");
        let e = err("[stages]\ncontroller = { fmu = \" \" }\n", &[]);
        assert_eq!(e.key, "stages.controller.fmu", "{e}");
        let e = err(
            "[stages]\ncontroller = { fmu = \"c.fmu\", params = { k = nan } }\n",
            &[],
        );
        assert_eq!(e.key, "stages.controller.params.k", "{e}");
        // The FMU runs in the bench's own stage loop: a fault can be injected into it.
        assert!(Scenario::from_toml_str(
            "duration = 1.0\n[fault]\nstage = \"controller\"\ntick = 10\nkind = \"exit\"\n[stages]\ncontroller = { fmu = \"c.fmu\" }\n",
            "x"
        )
        .is_ok());
    }
}
