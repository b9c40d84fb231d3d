//! Re-running stages on a log's recorded inputs (replay) and comparing runs record by record.

use qc_scenario::estimator::StateSource;
use qc_scenario::Scenario;
use qc_stages::fault::{FaultTarget, Injector};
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

/// Why `--stages` names no set of stages (bad input).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum StagesError {
    #[error("--stages: unknown stage `{0}` (plant, sensor, estimator, controller)")]
    Unknown(String),
    #[error("--stages: name at least one stage")]
    Empty,
}

impl StageSet {
    pub fn parse(list: &str) -> Result<StageSet, StagesError> {
        let mut s = StageSet::default();
        for name in list.split(',').map(str::trim).filter(|x| !x.is_empty()) {
            let stage: StageName = name
                .parse()
                .map_err(|_| StagesError::Unknown(name.into()))?;
            match stage {
                StageName::Plant => s.plant = true,
                StageName::Sensor => s.sensor = true,
                StageName::Estimator => s.estimator = true,
                StageName::Controller => s.controller = true,
            }
        }
        if s == StageSet::default() {
            return Err(StagesError::Empty);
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
    // The scenario's signal faults, re-applied as the run applied them: the one injector of
    // the stage loops and the in-process chain, fed every channel in the chain's order on every
    // tick (so its held values, delay lines and noise streams follow the run's), each consumer
    // stepping on the sample it saw.
    let mut faults = Injector::new(&scn.fault_plan());
    let true_states = scn.estimator.states == StateSource::Plant;
    let mut fa_prev = 0.0;
    let mut out = Vec::with_capacity(records.len());
    for logged in records {
        let k = logged.k;
        let mut r = *logged;
        if stages.plant {
            // The plant's input is the force held over the last interval: the logged command,
            // as the actuator received it.
            r.plant = plant.step(k, &fa_prev);
        }
        if stages.sensor {
            r.meas = sensor.step(k, &r.plant);
        }
        let meas_seen = r.meas.inject(k, &mut faults, &mut |_| {});
        if stages.estimator {
            r.est = est.step(k, &meas_seen);
            if true_states {
                (r.est.x1, r.est.x2, r.est.x3, r.est.x4) =
                    (r.plant.x1, r.plant.x2, r.plant.x3, r.plant.x4);
            }
        }
        let est_seen = r.est.inject(k, &mut faults, &mut |_| {});
        if stages.controller {
            r.cmd = ctrl.step(k, &est_seen);
        }
        fa_prev = logged.cmd.inject(k, &mut faults, &mut |_| {}).fa;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 35: a replay of a faulted run re-applies its `[[faults]]` as the run did, so every
    /// stage set reproduces the run bit for bit (it failed at the fault window's first tick).
    #[test]
    fn a_faulted_runs_replay_reproduces_it_for_every_stage_set() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/faults");
        let mut files: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        assert!(files.len() >= 8, "{files:?}");
        let sets = [
            "plant,sensor,estimator,controller",
            "plant",
            "estimator",
            "controller",
            "estimator,controller",
        ];
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            let scn = Scenario::from_toml_with_sets(&text, &[], &f.display().to_string()).unwrap();
            assert!(!scn.faults.is_empty(), "{}", f.display());
            let recs = qc_scenario::run_in_process(&scn).unwrap();
            for s in sets {
                let new = replay(&recs, &scn, StageSet::parse(s).unwrap());
                assert_eq!(
                    first_difference(&recs, &new),
                    None,
                    "{}: replay of {s}",
                    f.display()
                );
            }
        }
    }
}
