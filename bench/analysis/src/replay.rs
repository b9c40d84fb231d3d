//! Re-running stages on a log's recorded inputs (replay) and comparing runs record by record.

use qc_scenario::Scenario;
use qc_stages::{Stage, StageName, TickRecord};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Which stages a replay re-runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StageSet {
    pub plant: bool,
    pub sensor: bool,
    pub estimator: bool,
    pub controller: bool,
}

impl StageSet {
    pub fn parse(list: &str) -> Result<StageSet, String> {
        let mut s = StageSet::default();
        for name in list.split(',').map(str::trim).filter(|x| !x.is_empty()) {
            let stage: StageName = name.parse().map_err(|_| {
                format!("--stages: unknown stage `{name}` (plant, sensor, estimator, controller)")
            })?;
            match stage {
                StageName::Plant => s.plant = true,
                StageName::Sensor => s.sensor = true,
                StageName::Estimator => s.estimator = true,
                StageName::Controller => s.controller = true,
            }
        }
        if s == StageSet::default() {
            return Err("--stages: name at least one stage".into());
        }
        Ok(s)
    }
}

/// Re-runs the chosen stages on the logged inputs (open loop: a stage that is not re-run gives
/// its logged output; a re-run stage feeds the re-run stages after it). Returns the new records.
pub fn replay(records: &[TickRecord], scn: &Scenario, stages: StageSet) -> Vec<TickRecord> {
    let mut plant = scn.plant_stage();
    let mut sensor = scn.sensor_stage();
    let mut est = scn.estimator_stage();
    let mut ctrl = scn.controller_stage();
    let mut out = Vec::with_capacity(records.len());
    for (i, logged) in records.iter().enumerate() {
        let k = logged.k;
        let mut r = *logged;
        if stages.plant {
            // The plant's input is the force held over the last interval: the logged command.
            let fa = if i == 0 { 0.0 } else { records[i - 1].cmd.fa };
            r.plant = plant.step(k, &fa);
        }
        if stages.sensor {
            r.meas = sensor.step(k, &r.plant);
        }
        if stages.estimator {
            r.est = est.step(k, &r.meas);
        }
        if stages.controller {
            r.cmd = ctrl.step(k, &r.est);
        }
        out.push(r);
    }
    out
}

/// The first tick and field where two record sequences differ.
pub fn first_difference(a: &[TickRecord], b: &[TickRecord]) -> Option<(u64, String)> {
    for (x, y) in a.iter().zip(b) {
        if let Some(f) = x.first_difference(y) {
            return Some((x.k, f.to_string()));
        }
    }
    if a.len() != b.len() {
        let k = a.len().min(b.len()) as u64;
        return Some((k, format!("length ({} vs {} ticks)", a.len(), b.len())));
    }
    None
}

/// A field of a record, by accessor.
type Field = fn(&TickRecord) -> f64;

/// One output of a replay against the logged one: the RMS of each and their largest difference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputComparison {
    pub logged_rms: f64,
    pub replayed_rms: f64,
    pub max_abs_diff: f64,
}

/// Per-field comparison of the replayed outputs with the logged ones (max |difference|, RMS of
/// each), for the topics that were re-run, by the field's name (`est.x1`, `cmd.fa`, ...).
pub fn output_comparison(
    logged: &[TickRecord],
    new: &[TickRecord],
    stages: StageSet,
) -> BTreeMap<String, OutputComparison> {
    let mut fields: Vec<(&str, Field)> = Vec::new();
    if stages.plant {
        fields.push(("plant.acc_s", |r| r.plant.acc_s));
        fields.push(("plant.x2", |r| r.plant.x2));
    }
    if stages.sensor {
        fields.push(("meas.acc_s", |r| r.meas.acc_s));
    }
    if stages.estimator {
        fields.push(("est.x1", |r| r.est.x1));
        fields.push(("est.x2", |r| r.est.x2));
        fields.push(("est.x3", |r| r.est.x3));
        fields.push(("est.x4", |r| r.est.x4));
        fields.push(("est.ds0", |r| r.est.ds0));
    }
    if stages.controller {
        fields.push(("cmd.fa", |r| r.cmd.fa));
        fields.push(("cmd.u", |r| r.cmd.u));
    }
    let rms = |v: &mut dyn Iterator<Item = f64>| {
        let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
        if n == 0 {
            0.0
        } else {
            (s / n as f64).sqrt()
        }
    };
    fields
        .into_iter()
        .map(|(name, f)| {
            let max_abs_diff = logged
                .iter()
                .zip(new)
                .map(|(a, b)| (f(a) - f(b)).abs())
                .fold(0.0, f64::max);
            let c = OutputComparison {
                logged_rms: rms(&mut logged.iter().map(f)),
                replayed_rms: rms(&mut new.iter().map(f)),
                max_abs_diff,
            };
            (name.to_string(), c)
        })
        .collect()
}
