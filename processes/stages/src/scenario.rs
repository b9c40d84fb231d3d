//! The scenario file (TOML): every option of docs/model.md, with the model's defaults. Parsing and
//! validation only (no file I/O here: the caller reads the file and names it in `origin`).
//!
//! Errors are one line that names the origin (file) and the dotted key, e.g.
//! `scenarios/x.toml: road.speed: must be a finite number > 0 (got -3)`.

use crate::controller::{Controller, IosmcParams, Law, LinearParams, OsmcParams};
use crate::design::DEFAULT_DELTA;
use crate::ekf::{EkfStart, Estimator, EstimatorConfig, NoiseForm};
use crate::params::{ds0_for_ms, CarParams, DS0_FULL, DS0_HALF, DS0_UNLOADED, TAU_NS};
use crate::plant::Plant;
use crate::rng::{stream, StreamId};
use crate::road::{RoadClass, RoadModel, RoadNoise, RoadParams};
use crate::sensor::Sensor;
pub use crate::stage_name::StageName;
use serde::{Deserialize, Serialize};
use std::fmt;

/// A scenario error: where (file, key) and what.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    pub origin: String,
    /// Dotted key path ("road.class"), or "" for a syntax error (then `msg` has the line).
    pub key: String,
    pub msg: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}: {}", self.origin, self.msg)
        } else {
            write!(f, "{}: {}: {}", self.origin, self.key, self.msg)
        }
    }
}

impl std::error::Error for ScenarioError {}

/// Named load cases of Table 6.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Load {
    Unloaded,
    Half,
    Full,
}

impl Load {
    /// The static deflection of Table 6.1, for the thesis's (reference) spring.
    pub fn ds0(self) -> f64 {
        match self {
            Load::Unloaded => DS0_UNLOADED,
            Load::Half => DS0_HALF,
            Load::Full => DS0_FULL,
        }
    }

    /// The load's sprung mass, kg: ms(ds0) with the reference spring (eq 4.1). A load case is
    /// a mass; its d_s0 depends on the spring in force (see [`Load::ds0_for`]).
    pub fn ms(self) -> f64 {
        CarParams::default().ms(self.ds0())
    }

    /// The static deflection of this load on `car`: Table 6.1's value when `car` has the
    /// reference spring (bit for bit), else the d_s0 that gives the same sprung mass with `car`'s
    /// spring (e.g. the linear-spring variant, k2s = 0, keeps ms and deflects more).
    pub fn ds0_for(self, car: &CarParams) -> f64 {
        let reference = CarParams::default();
        if car.k1s == reference.k1s && car.k2s == reference.k2s {
            self.ds0()
        } else {
            ds0_for_ms(car, self.ms())
        }
    }
}

/// The whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Short name (defaults to the file's stem where the caller sets it).
    pub name: String,
    /// What the scenario reproduces.
    pub description: String,
    /// Scenario seed: every random stream derives from it.
    pub seed: u64,
    /// Active-phase length, s (a whole number of milliseconds).
    pub duration: f64,
    pub plant: PlantCfg,
    pub road: RoadCfg,
    pub sensor: SensorCfg,
    pub estimator: EstimatorCfg,
    pub controller: ControllerCfg,
    pub stages: StageOverrides,
    /// Regression sweeps: seeds and parameters over lists (used by `bench regress`).
    pub sweep: SweepCfg,
    /// Expected bands of the metrics (checked by `bench regress`).
    pub bands: Vec<Band>,
    /// A deliberate stage fault (multi-process runs): the bench must catch it.
    pub fault: Option<FaultCfg>,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            name: String::new(),
            description: String::new(),
            seed: 1,
            duration: 10.0,
            plant: PlantCfg::default(),
            road: RoadCfg::default(),
            sensor: SensorCfg::default(),
            estimator: EstimatorCfg::default(),
            controller: ControllerCfg::default(),
            stages: StageOverrides::default(),
            sweep: SweepCfg::default(),
            bands: Vec::new(),
            fault: None,
        }
    }
}

/// The car. The true static deflection is `ds0`, or `load`'s (not both).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantCfg {
    pub load: Option<Load>,
    pub ds0: Option<f64>,
    pub mu: f64,
    pub k1s: f64,
    pub k2s: f64,
    pub dcs: f64,
    pub cbar: f64,
    pub kt: f64,
}

impl Default for PlantCfg {
    fn default() -> Self {
        let c = CarParams::default();
        PlantCfg {
            load: None,
            ds0: None,
            mu: c.mu,
            k1s: c.k1s,
            k2s: c.k2s,
            dcs: c.dcs,
            cbar: c.cbar,
            kt: c.kt,
        }
    }
}

impl PlantCfg {
    pub fn car(&self) -> CarParams {
        CarParams {
            mu: self.mu,
            k1s: self.k1s,
            k2s: self.k2s,
            dcs: self.dcs,
            cbar: self.cbar,
            kt: self.kt,
        }
    }
    /// The true d_s0: `ds0` as given (for the spring in force), else the d_s0 of `load`'s
    /// sprung mass on this car's spring (default: unloaded).
    pub fn ds0(&self) -> f64 {
        let car = self.car();
        self.ds0
            .unwrap_or_else(|| self.load.unwrap_or(Load::Unloaded).ds0_for(&car))
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadCfg {
    pub class: RoadClass,
    /// Vehicle speed V, m/s.
    pub speed: f64,
    /// alpha, rad/m.
    pub alpha: f64,
    pub model: RoadModel,
}

impl Default for RoadCfg {
    fn default() -> Self {
        RoadCfg {
            class: RoadClass::B,
            speed: 20.0,
            alpha: 0.1101,
            model: RoadModel::Shaped,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorCfg {
    /// Unsprung / sprung accelerometer noise variance, (m/s^2)^2.
    pub r1: f64,
    pub r2: f64,
}

impl Default for SensorCfg {
    fn default() -> Self {
        SensorCfg { r1: 0.1, r2: 0.01 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorCfg {
    /// Run the d_s0 estimation phase (passive) before the active phase.
    pub ds0_phase: bool,
    /// The d_s0 the controller assumes when there is no d_s0 phase (default: the true one).
    pub assumed_ds0: Option<f64>,
    /// Or the load it assumes (not both).
    pub assumed_load: Option<Load>,
    /// End of the d_s0 phase if the stop rule has not fired, s.
    pub max_time: f64,
    pub q1: f64,
    pub q5: f64,
    pub noise_form: NoiseForm,
    pub start: EkfStart,
    /// Initial d_s0 guess and initial covariance P0 = p0 I.
    pub x5_0: f64,
    pub p0: f64,
    pub stop_p55: f64,
    pub stop_window: u32,
    pub stop_std: f64,
    /// Plausible sprung masses, kg.
    pub ms_range: [f64; 2],
    pub fallback_ds0: f64,
    /// Which x1..x4 the controller gets: the EKF's estimates (default) or the plant's true
    /// states (a diagnostic, in-process only: it separates the estimator's share of a result
    /// from the controller's).
    pub states: StateSource,
}

/// Where the controller's states come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StateSource {
    /// The estimator's x1..x4 (the bench's model).
    #[default]
    Ekf,
    /// The plant's true x1..x4 of the same tick replace the estimate's (in-process runs only;
    /// d_s0 and the phase's outputs stay the estimator's).
    Plant,
}

impl Default for EstimatorCfg {
    fn default() -> Self {
        EstimatorCfg {
            ds0_phase: false,
            assumed_ds0: None,
            assumed_load: None,
            max_time: 5.0,
            q1: 9e-4,
            q5: 1e-8,
            noise_form: NoiseForm::Tau2,
            start: EkfStart::Handover,
            x5_0: -0.2,
            p0: 0.01,
            stop_p55: 1e-5,
            stop_window: 100,
            stop_std: 1e-6,
            ms_range: [600.0, 3000.0],
            fallback_ds0: DS0_UNLOADED,
            states: StateSource::Ekf,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    Passive,
    Osmc,
    Iosmc,
    Linear,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerCfg {
    pub kind: ControllerKind,
    /// Actuator saturation, N.
    pub fa_max: f64,
    pub osmc: OsmcCfg,
    pub iosmc: IosmcCfg,
    pub linear: LinearCfg,
}

impl Default for ControllerCfg {
    fn default() -> Self {
        ControllerCfg {
            kind: ControllerKind::Passive,
            fa_max: 2100.0,
            osmc: OsmcCfg::default(),
            iosmc: IosmcCfg::default(),
            linear: LinearCfg::default(),
        }
    }
}

/// `controller.kind = "linear"`: Fa = sat(-(k1 x1 + k2 x2 + k3 x3 + k4 x4)) on the estimated
/// states. The default is a skyhook damper on the sprung velocity, c = 2500 N s/m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinearCfg {
    pub k: [f64; 4],
}

impl Default for LinearCfg {
    fn default() -> Self {
        LinearCfg {
            k: [0.0, 0.0, 0.0, 2500.0],
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OsmcCfg {
    #[serde(rename = "U")]
    pub u: f64,
    pub eps: f64,
    pub delta: [f64; 3],
}

impl Default for OsmcCfg {
    fn default() -> Self {
        OsmcCfg {
            u: 50.0,
            eps: 1.0 / 3.0,
            delta: DEFAULT_DELTA,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IosmcCfg {
    pub lambda_a: f64,
    pub a: f64,
    pub b: f64,
    #[serde(rename = "G")]
    pub g: [f64; 5],
}

impl Default for IosmcCfg {
    fn default() -> Self {
        IosmcCfg {
            lambda_a: 1.0,
            a: 1.0,
            b: 0.001,
            g: [-11_371_139.0, -52_782.0, 82_786.0, -63_479.0, -47_881.0],
        }
    }
}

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
/// relative paths are relative to the bench's working directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum StageCommand {
    Program(String),
    Argv(Vec<String>),
}

impl StageCommand {
    /// The program and its first arguments.
    pub fn argv(&self) -> &[String] {
        match self {
            StageCommand::Program(p) => std::slice::from_ref(p),
            StageCommand::Argv(v) => v,
        }
    }
}

/// Seeds of a sweep: a count (1..=N) or a list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Seeds {
    Count(u64),
    List(Vec<u64>),
}

impl Seeds {
    pub fn list(&self) -> Vec<u64> {
        match self {
            Seeds::Count(n) => (1..=*n).collect(),
            Seeds::List(v) => v.clone(),
        }
    }
}

/// A sweep: the scenario runs for every seed and every combination of the `vary` lists.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SweepCfg {
    /// Seeds (default: the scenario's `seed` alone).
    pub seeds: Option<Seeds>,
    pub vary: Vec<Vary>,
}

/// One swept parameter: a dotted key and its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vary {
    pub key: String,
    pub values: Vec<toml::Value>,
}

/// Which statistic over the seeds a band checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BandStat {
    /// The mean over the seeds (default).
    #[default]
    Mean,
    /// The median over the seeds (robust to the odd rejected estimate).
    Median,
    /// Every seed's value.
    Each,
}

/// An expected band of a metric: absolute (`min`/`max`) or, with `relative_to`, of the ratio
/// of this scenario's value to another scenario's on the same seeds (and the same case).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Band {
    pub metric: String,
    #[serde(default)]
    pub min: Option<f64>,
    #[serde(default)]
    pub max: Option<f64>,
    #[serde(default)]
    pub stat: BandStat,
    /// Name of another scenario (in the same run of `bench regress`).
    #[serde(default)]
    pub relative_to: Option<String>,
    /// Only for the cases whose label contains this text (e.g. "road.class=\"C\"").
    #[serde(default)]
    pub case: Option<String>,
    /// Why the band is what it is.
    #[serde(default)]
    pub note: String,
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

/// Parses a `--set` value as a TOML value (number, bool, array, quoted string); anything that
/// is not valid TOML is taken as a bare string (`road.class=C`).
pub fn parse_set_value(text: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {text}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(text.to_string())),
        Err(_) => toml::Value::String(text.to_string()),
    }
}

/// Applies `key.path=value` overrides to a parsed table. The path's tables are created as needed;
/// whether the key exists is decided by the schema when the table is deserialised.
pub fn apply_sets(
    table: &mut toml::Table,
    sets: &[String],
    origin: &str,
) -> Result<(), ScenarioError> {
    for s in sets {
        let err = |msg: String| ScenarioError {
            origin: origin.to_string(),
            key: String::new(),
            msg,
        };
        let Some((path, value)) = s.split_once('=') else {
            return Err(err(format!("--set {s}: expected key.path=value")));
        };
        let parts: Vec<&str> = path.trim().split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(err(format!("--set {s}: empty key in path `{path}`")));
        }
        let mut t = &mut *table;
        for (i, p) in parts.iter().enumerate() {
            if i + 1 == parts.len() {
                t.insert((*p).to_string(), parse_set_value(value.trim()));
            } else {
                let entry = t
                    .entry((*p).to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                match entry {
                    toml::Value::Table(next) => t = next,
                    _ => {
                        return Err(ScenarioError {
                            origin: origin.to_string(),
                            key: parts[..=i].join("."),
                            msg: format!("--set {s}: `{}` is not a table", parts[..=i].join(".")),
                        })
                    }
                }
            }
        }
    }
    Ok(())
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before
        .rfind('\n')
        .map(|i| before.len() - i)
        .unwrap_or(before.len() + 1);
    (line, col)
}

/// Parses TOML text into a table; a syntax error is one line with its position.
pub fn parse_table(text: &str, origin: &str) -> Result<toml::Table, ScenarioError> {
    toml::from_str::<toml::Table>(text).map_err(|e| {
        let pos = e.span().map(|s| {
            let (l, c) = line_col(text, s.start);
            format!("line {l}, column {c}: ")
        });
        ScenarioError {
            origin: origin.to_string(),
            key: String::new(),
            msg: format!(
                "{}{}",
                pos.unwrap_or_default(),
                e.message().trim().replace('\n', " ")
            ),
        }
    })
}

impl Scenario {
    /// Parses and validates a scenario.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        Self::from_toml_with_sets(text, &[], origin)
    }

    /// Parses, applies `--set` overrides, deserialises (unknown keys are errors) and validates.
    pub fn from_toml_with_sets(
        text: &str,
        sets: &[String],
        origin: &str,
    ) -> Result<Scenario, ScenarioError> {
        let mut table = parse_table(text, origin)?;
        apply_sets(&mut table, sets, origin)?;
        Self::from_table(table, origin)
    }

    pub fn from_table(table: toml::Table, origin: &str) -> Result<Scenario, ScenarioError> {
        let scn: Scenario =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let mut key = e.path().to_string();
                if key == "." {
                    key.clear();
                }
                let msg = e.inner().message().trim().replace('\n', " ");
                ScenarioError {
                    origin: origin.to_string(),
                    key,
                    msg,
                }
            })?;
        scn.validate(origin)?;
        Ok(scn)
    }

    /// The resolved scenario as TOML (every key, defaults filled in).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot serialise scenario: {e}\n"))
    }

    /// Checks every value that the types do not: finite, positive, in range.
    pub fn validate(&self, origin: &str) -> Result<(), ScenarioError> {
        let bad = |key: &str, msg: String| {
            Err(ScenarioError {
                origin: origin.to_string(),
                key: key.to_string(),
                msg,
            })
        };
        let positive = [
            ("duration", self.duration),
            ("plant.mu", self.plant.mu),
            ("plant.k1s", self.plant.k1s),
            ("plant.kt", self.plant.kt),
            ("plant.cbar", self.plant.cbar),
            ("road.speed", self.road.speed),
            ("road.alpha", self.road.alpha),
            ("sensor.r1", self.sensor.r1),
            ("sensor.r2", self.sensor.r2),
            ("estimator.max_time", self.estimator.max_time),
            ("estimator.p0", self.estimator.p0),
            ("estimator.stop_p55", self.estimator.stop_p55),
            ("estimator.stop_std", self.estimator.stop_std),
            ("controller.fa_max", self.controller.fa_max),
            ("controller.osmc.U", self.controller.osmc.u),
            ("controller.osmc.eps", self.controller.osmc.eps),
            ("controller.osmc.delta[0]", self.controller.osmc.delta[0]),
            ("controller.osmc.delta[1]", self.controller.osmc.delta[1]),
            ("controller.osmc.delta[2]", self.controller.osmc.delta[2]),
        ];
        for (k, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(k, format!("must be a finite number > 0 (got {v})"));
            }
        }
        let non_negative = [
            ("plant.k2s", self.plant.k2s),
            ("plant.dcs", self.plant.dcs),
            ("estimator.q1", self.estimator.q1),
            ("estimator.q5", self.estimator.q5),
        ];
        for (k, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(k, format!("must be a finite number >= 0 (got {v})"));
            }
        }
        let finite = [
            ("estimator.x5_0", self.estimator.x5_0),
            ("estimator.fallback_ds0", self.estimator.fallback_ds0),
            ("controller.iosmc.lambda_a", self.controller.iosmc.lambda_a),
            ("controller.iosmc.a", self.controller.iosmc.a),
            ("controller.iosmc.b", self.controller.iosmc.b),
        ];
        for (k, v) in finite {
            if !v.is_finite() {
                return bad(k, format!("must be a finite number (got {v})"));
            }
        }
        for (i, k) in self.controller.linear.k.iter().enumerate() {
            if !k.is_finite() {
                return bad(
                    &format!("controller.linear.k[{i}]"),
                    format!("must be a finite number (got {k})"),
                );
            }
        }
        for (i, g) in self.controller.iosmc.g.iter().enumerate() {
            if !g.is_finite() {
                return bad(
                    &format!("controller.iosmc.G[{i}]"),
                    format!("must be a finite number (got {g})"),
                );
            }
        }
        for (key, v) in [
            ("duration", self.duration),
            ("estimator.max_time", self.estimator.max_time),
        ] {
            let ticks = v * 1000.0;
            if (ticks - ticks.round()).abs() > 1e-6 {
                return bad(
                    key,
                    format!("must be a whole number of milliseconds (got {v} s)"),
                );
            }
            if ticks > 1e9 {
                return bad(key, format!("is too long (got {v} s; at most 1e6 s)"));
            }
        }
        if self.plant.load.is_some() && self.plant.ds0.is_some() {
            return bad(
                "plant.ds0",
                "give either plant.load or plant.ds0, not both".into(),
            );
        }
        if self.estimator.assumed_load.is_some() && self.estimator.assumed_ds0.is_some() {
            return bad(
                "estimator.assumed_ds0",
                "give either estimator.assumed_load or estimator.assumed_ds0, not both".into(),
            );
        }
        let car = self.plant.car();
        for (key, ds0) in [
            ("plant.ds0", Some(self.plant.ds0())),
            ("estimator.assumed_ds0", self.assumed_ds0_opt()),
            ("estimator.fallback_ds0", Some(self.estimator.fallback_ds0)),
        ] {
            let Some(ds0) = ds0 else { continue };
            let ms = car.ms(ds0);
            if !(ds0.is_finite() && ds0 < 0.0 && ms.is_finite() && ms > 0.0) {
                return bad(key, format!("must be a static deflection < 0 that gives a sprung mass > 0 (got ds0 = {ds0}, ms = {ms} kg)"));
            }
        }
        let [lo, hi] = self.estimator.ms_range;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi) {
            return bad(
                "estimator.ms_range",
                format!("must be [min, max] with 0 < min < max (got [{lo}, {hi}])"),
            );
        }
        let w = self.estimator.stop_window as usize;
        if !(2..=crate::ekf::MAX_STOP_WINDOW).contains(&w) {
            return bad(
                "estimator.stop_window",
                format!(
                    "must be between 2 and {} (got {w})",
                    crate::ekf::MAX_STOP_WINDOW
                ),
            );
        }
        for name in StageName::ALL {
            let Some(cmd) = self.stages.get(name) else {
                continue;
            };
            if cmd.argv().first().is_none_or(|p| p.trim().is_empty()) {
                return bad(
                    &format!("stages.{}", name.name()),
                    "must name an executable, or a program and its arguments".into(),
                );
            }
        }
        if let Some(Seeds::List(v)) = &self.sweep.seeds {
            if v.is_empty() {
                return bad("sweep.seeds", "must not be an empty list".into());
            }
        }
        if let Some(Seeds::Count(0)) = &self.sweep.seeds {
            return bad("sweep.seeds", "must be at least 1".into());
        }
        for (i, v) in self.sweep.vary.iter().enumerate() {
            if v.values.is_empty() {
                return bad(
                    &format!("sweep.vary[{i}].values"),
                    "must not be empty".into(),
                );
            }
            if v.key.trim().is_empty() {
                return bad(
                    &format!("sweep.vary[{i}].key"),
                    "must name a scenario key".into(),
                );
            }
        }
        for (i, b) in self.bands.iter().enumerate() {
            if b.min.is_none() && b.max.is_none() {
                return bad(&format!("bands[{i}]"), "needs min, max or both".into());
            }
            for (k, v) in [("min", b.min), ("max", b.max)] {
                if v.is_some_and(|x| !x.is_finite()) {
                    return bad(&format!("bands[{i}].{k}"), "must be a finite number".into());
                }
            }
            if let (Some(lo), Some(hi)) = (b.min, b.max) {
                if lo > hi {
                    return bad(&format!("bands[{i}]"), format!("min {lo} > max {hi}"));
                }
            }
        }
        if let Some(f) = &self.fault {
            let max = self.max_ticks();
            if f.tick >= max {
                return bad(
                    "fault.tick",
                    format!(
                        "must be a tick of the run, below the scenario's {max} ticks (got {}); the fault would never happen",
                        f.tick
                    ),
                );
            }
            if self.stages.get(f.stage).is_some() {
                return bad(
                    "fault.stage",
                    format!(
                        "the {} is replaced by stages.{}, an external executable that cannot inject the fault",
                        f.stage.name(),
                        f.stage.name()
                    ),
                );
            }
            if !self.bands.is_empty() {
                return bad(
                    "bands",
                    "a scenario with [fault] fails by design and has no metrics: it cannot have bands".into(),
                );
            }
        }
        if self.controller.kind == ControllerKind::Osmc {
            let ctrl = self.controller_stage();
            for ds0 in [
                self.assumed_ds0_opt().unwrap_or(self.plant.ds0()),
                self.estimator.fallback_ds0,
            ] {
                if let Err(e) = ctrl.check_design(ds0) {
                    return bad(
                        "controller.osmc",
                        format!("no sliding surface for ds0 = {ds0}: {e}"),
                    );
                }
            }
        }
        Ok(())
    }

    fn assumed_ds0_opt(&self) -> Option<f64> {
        let car = self.plant.car();
        self.estimator
            .assumed_ds0
            .or(self.estimator.assumed_load.map(|l| l.ds0_for(&car)))
    }

    /// The d_s0 the controller uses when there is no d_s0 phase.
    pub fn assumed_ds0(&self) -> f64 {
        self.assumed_ds0_opt().unwrap_or(self.plant.ds0())
    }

    /// Active-phase ticks.
    pub fn active_ticks(&self) -> u64 {
        (self.duration * 1000.0).round() as u64
    }

    /// Ticks of the d_s0 phase if its rule does not fire (0 without a phase).
    pub fn phase_max_ticks(&self) -> u64 {
        if self.estimator.ds0_phase {
            (self.estimator.max_time * 1000.0).round() as u64
        } else {
            0
        }
    }

    /// Upper bound of a run's ticks.
    pub fn max_ticks(&self) -> u64 {
        self.phase_max_ticks() + self.active_ticks()
    }

    /// Exchange period in ns.
    pub fn tau_ns(&self) -> u64 {
        TAU_NS
    }

    pub fn road_params(&self) -> RoadParams {
        RoadParams {
            class: self.road.class,
            speed: self.road.speed,
            alpha: self.road.alpha,
            model: self.road.model,
        }
    }

    pub fn plant_stage(&self) -> Plant {
        let r = self.road_params();
        Plant::new(
            self.plant.car(),
            self.plant.ds0(),
            &r,
            RoadNoise::new(&r, stream(self.seed, StreamId::Road)),
        )
    }

    pub fn sensor_stage(&self) -> Sensor {
        Sensor::new(
            self.sensor.r1,
            self.sensor.r2,
            stream(self.seed, StreamId::Sensor),
        )
    }

    pub fn estimator_config(&self) -> EstimatorConfig {
        let e = &self.estimator;
        EstimatorConfig {
            car: self.plant.car(),
            r1: self.sensor.r1,
            r2: self.sensor.r2,
            q1: e.q1,
            q5: e.q5,
            noise_form: e.noise_form,
            ds0_phase: e.ds0_phase,
            assumed_ds0: self.assumed_ds0(),
            max_ticks: self.phase_max_ticks(),
            start: e.start,
            x5_0: e.x5_0,
            p0: e.p0,
            stop_p55: e.stop_p55,
            stop_window: e.stop_window as usize,
            stop_std: e.stop_std,
            ms_min: e.ms_range[0],
            ms_max: e.ms_range[1],
            fallback_ds0: e.fallback_ds0,
        }
    }

    pub fn estimator_stage(&self) -> Estimator {
        Estimator::new(self.estimator_config())
    }

    pub fn law(&self) -> Law {
        let c = &self.controller;
        match c.kind {
            ControllerKind::Passive => Law::Passive,
            ControllerKind::Osmc => Law::Osmc(OsmcParams {
                u: c.osmc.u,
                eps: c.osmc.eps,
                delta: c.osmc.delta,
            }),
            ControllerKind::Iosmc => Law::Iosmc(IosmcParams {
                lambda_a: c.iosmc.lambda_a,
                a: c.iosmc.a,
                b: c.iosmc.b,
                g: c.iosmc.g,
            }),
            ControllerKind::Linear => Law::Linear(LinearParams { k: c.linear.k }),
        }
    }

    pub fn controller_stage(&self) -> Controller {
        Controller::new(self.plant.car(), self.law(), self.controller.fa_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str, sets: &[&str]) -> ScenarioError {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::from_toml_with_sets(text, &sets, "x.toml").unwrap_err()
    }

    #[test]
    fn an_empty_file_is_the_default_scenario() {
        let s = Scenario::from_toml_str("", "x.toml").unwrap();
        assert_eq!(s, Scenario::default());
        // The resolved TOML reads back to the same scenario.
        assert_eq!(
            Scenario::from_toml_str(&s.to_toml_string(), "r").unwrap(),
            s
        );
    }

    #[test]
    fn errors_name_the_key() {
        let e = err("[road]\nclas = \"B\"\n", &[]);
        assert_eq!(e.key, "road.clas");
        assert!(e.msg.contains("clas"), "{e}");
        let e = err("[road]\nclass = \"Z\"\n", &[]);
        assert_eq!(e.key, "road.class", "{e}");
        let e = err("[road]\nspeed = \"fast\"\n", &[]);
        assert_eq!(e.key, "road.speed", "{e}");
        let e = err("[road]\nspeed = -20.0\n", &[]);
        assert_eq!(e.key, "road.speed", "{e}");
        let e = err("[plant]\nmu = -100\n", &[]);
        assert_eq!(e.key, "plant.mu", "{e}");
        let e = err("[sensor]\nr1 = nan\n", &[]);
        assert_eq!(e.key, "sensor.r1", "{e}");
        let e = err("[plant]\nds0 = 0.1\n", &[]);
        assert_eq!(e.key, "plant.ds0", "{e}");
        let e = err("duration = 1.0005\n", &[]);
        assert_eq!(e.key, "duration", "{e}");
        let e = err("seed = \n", &[]);
        assert!(e.msg.contains("line 1"), "{e}");
        assert!(!e.to_string().contains('\n'));
    }

    #[test]
    fn linear_controller_is_parsed_and_its_gains_validated() {
        let s = Scenario::from_toml_str(
            "[controller]\nkind = \"linear\"\n[controller.linear]\nk = [1.0, -2.0, 3.5, 4000.0]\n",
            "x.toml",
        )
        .unwrap();
        assert_eq!(s.controller.kind, ControllerKind::Linear);
        assert_eq!(
            s.law(),
            Law::Linear(LinearParams {
                k: [1.0, -2.0, 3.5, 4000.0]
            })
        );
        // The resolved TOML (what a stage process reads) keeps the gains.
        let back = Scenario::from_toml_str(&s.to_toml_string(), "r").unwrap();
        assert_eq!(back.controller.linear.k, [1.0, -2.0, 3.5, 4000.0]);
        let e = err("[controller.linear]\nk = [0.0, nan, 0.0, 1.0]\n", &[]);
        assert_eq!(e.key, "controller.linear.k[1]", "{e}");
        let e = err("[controller.linear]\nk = [0.0, 1.0]\n", &[]);
        assert!(e.key.starts_with("controller.linear.k"), "{e}");
        let e = err("[controller.linear]\ngain = 1.0\n", &[]);
        assert_eq!(e.key, "controller.linear.gain", "{e}");
    }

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

    #[test]
    fn set_overrides_by_dotted_path() {
        let s = Scenario::from_toml_with_sets(
            "",
            &["road.class=C".into(), "plant.k2s=0".into(), "seed=7".into()],
            "x",
        )
        .unwrap();
        assert_eq!(s.road.class, RoadClass::C);
        assert_eq!(s.plant.k2s, 0.0);
        assert_eq!(s.seed, 7);
        let s = Scenario::from_toml_with_sets(
            "",
            &["controller.osmc.delta=[1.0, 2.0, 3.0]".into()],
            "x",
        )
        .unwrap();
        assert_eq!(s.controller.osmc.delta, [1.0, 2.0, 3.0]);
        let e = err("", &["road.colour=red"]);
        assert_eq!(e.key, "road.colour");
        assert!(e.msg.contains("colour"));
        let e = err("", &["nokey"]);
        assert!(e.msg.contains("key.path=value"));
    }

    /// A load case is a sprung mass: the linear-spring variant (k2s = 0) keeps ms and its d_s0
    /// follows from the linear spring; the reference spring keeps Table 6.1's d_s0 bit for bit.
    #[test]
    fn the_linear_spring_variant_keeps_the_sprung_mass() {
        for load in ["unloaded", "half", "full"] {
            let toml =
                format!("[plant]\nload = \"{load}\"\n[estimator]\nassumed_load = \"{load}\"");
            let nonlinear = Scenario::from_toml_with_sets(&toml, &[], "x").unwrap();
            let linear =
                Scenario::from_toml_with_sets(&toml, &["plant.k2s=0".into()], "x").unwrap();
            let ms_ref = nonlinear.plant.car().ms(nonlinear.plant.ds0());
            let ms_lin = linear.plant.car().ms(linear.plant.ds0());
            assert!(
                (ms_lin - ms_ref).abs() < 1e-9,
                "{load}: {ms_lin} vs {ms_ref}"
            );
            assert!(linear.plant.ds0() < nonlinear.plant.ds0(), "{load}");
            assert_eq!(linear.assumed_ds0(), linear.plant.ds0(), "{load}");
            assert_eq!(
                linear.plant_stage().ms().to_bits(),
                ms_lin.to_bits(),
                "{load}"
            );
        }
        let s = Scenario::from_toml_with_sets("", &[], "x").unwrap();
        assert_eq!(s.plant.ds0().to_bits(), DS0_UNLOADED.to_bits());
        let s = Scenario::from_toml_with_sets("[plant]\nload = \"full\"", &[], "x").unwrap();
        assert_eq!(s.plant.ds0().to_bits(), DS0_FULL.to_bits());
        // ms(unloaded) with the linear spring is 1241.96 kg, not the 1230.7 kg of
        // -k1s * (-0.15092) / g.
        let lin = Scenario::from_toml_with_sets("", &["plant.k2s=0".into()], "x").unwrap();
        assert!((lin.plant.car().ms(lin.plant.ds0()) - 1241.96).abs() < 0.01);
    }
}
