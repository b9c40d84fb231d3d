//! The in-process runner: the four stages stepped in the tick order of docs/architecture.md, no IPC.

use crate::controller::Controller;
use crate::ekf::Estimator;
use crate::plant::Plant;
use crate::scenario::{Scenario, StateSource};
use crate::sensor::Sensor;
use crate::types::{Stage, Tick, TickRecord};

/// The four stages of a scenario, chained.
#[derive(Debug, Clone)]
pub struct Chain {
    pub plant: Plant,
    pub sensor: Sensor,
    pub estimator: Estimator,
    pub controller: Controller,
    fa_prev: f64,
    /// `estimator.states = "plant"`: the controller gets the plant's true x1..x4.
    true_states: bool,
}

impl Chain {
    pub fn new(scn: &Scenario) -> Self {
        Chain {
            plant: scn.plant_stage(),
            sensor: scn.sensor_stage(),
            estimator: scn.estimator_stage(),
            controller: scn.controller_stage(),
            fa_prev: 0.0,
            true_states: scn.estimator.states == StateSource::Plant,
        }
    }

    /// One tick: plant (with Fa_{k-1}) -> sensor -> estimator -> controller.
    #[inline]
    pub fn tick(&mut self, k: Tick) -> TickRecord {
        let plant = self.plant.step(k, &self.fa_prev);
        let meas = self.sensor.step(k, &plant);
        let mut est = self.estimator.step(k, &meas);
        if self.true_states {
            est.x1 = plant.x1;
            est.x2 = plant.x2;
            est.x3 = plant.x3;
            est.x4 = plant.x4;
        }
        let cmd = self.controller.step(k, &est);
        self.fa_prev = cmd.fa;
        TickRecord {
            k,
            plant,
            meas,
            est,
            cmd,
        }
    }
}

/// Tells, tick by tick, when a run is over: after the tick at which the number of active
/// commands reaches the scenario's active ticks (or at the bound `max_ticks`). The in-process
/// runner and the multi-process scheduler both use it, so both end on the same tick.
#[derive(Debug, Clone)]
pub struct RunEnd {
    active_target: u64,
    max_ticks: u64,
    active: u64,
}

impl RunEnd {
    pub fn new(scn: &Scenario) -> Self {
        RunEnd {
            active_target: scn.active_ticks(),
            max_ticks: scn.max_ticks(),
            active: 0,
        }
    }
    /// Feeds command k's `active` flag; true when tick k is the run's last.
    #[inline]
    pub fn is_last(&mut self, k: Tick, cmd_active: u32) -> bool {
        self.active += u64::from(cmd_active != 0);
        self.active >= self.active_target || k + 1 >= self.max_ticks
    }
}

/// Runs a scenario in one process, handing every tick's record to `sink` (no allocation per
/// tick here). Returns the number of ticks.
pub fn run_with(scn: &Scenario, mut sink: impl FnMut(&TickRecord)) -> u64 {
    let mut chain = Chain::new(scn);
    let mut end = RunEnd::new(scn);
    let mut k: Tick = 0;
    loop {
        let rec = chain.tick(k);
        sink(&rec);
        if end.is_last(k, rec.cmd.active) {
            return k + 1;
        }
        k += 1;
    }
}

/// Runs a scenario in one process and returns every tick's record.
pub fn run_in_process(scn: &Scenario) -> Vec<TickRecord> {
    let mut out = Vec::with_capacity(scn.max_ticks() as usize);
    run_with(scn, |r| out.push(*r));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(sets: &[&str]) -> Scenario {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::from_toml_with_sets("duration = 1.0", &sets, "x").unwrap()
    }

    /// `estimator.states = "plant"` hands the plant's states of the same tick to the controller
    /// (and only the states: d_s0 stays the estimator's), and so changes the force.
    #[test]
    fn true_states_feed_the_plant_states_to_the_controller() {
        let ekf = run_in_process(&scenario(&["controller.kind=osmc"]));
        let truth = run_in_process(&scenario(&[
            "controller.kind=osmc",
            "estimator.states=plant",
        ]));
        assert_eq!(ekf.len(), truth.len());
        for r in &truth {
            assert_eq!(
                [r.est.x1, r.est.x2, r.est.x3, r.est.x4],
                [r.plant.x1, r.plant.x2, r.plant.x3, r.plant.x4],
                "tick {}",
                r.k
            );
        }
        // Tick 0 is the same in both (the car at rest); the estimates differ afterwards.
        assert_eq!(ekf[0].plant, truth[0].plant);
        assert!(ekf.iter().zip(&truth).any(|(a, b)| a.cmd.fa != b.cmd.fa));
        assert!(ekf.iter().any(|r| r.est.x4 != r.plant.x4));
        assert_eq!(ekf[500].est.ds0, truth[500].est.ds0);
    }
}
