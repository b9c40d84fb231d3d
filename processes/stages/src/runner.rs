//! The in-process runner: the four stages stepped in the tick order of docs/architecture.md, no IPC.
//! It takes the stages as built; `qc_scenario` builds them from a scenario
//! (`Scenario::chain`, `Scenario::run_end`, `qc_scenario::run_in_process`).

use crate::controller::Controller;
use crate::divergence::{check_command, check_command_received, Checked, Divergence};
use crate::ekf::Estimator;
use crate::fault::{FaultPlan, FaultTarget, Injector};
use crate::plant::Plant;
use crate::sensor::Sensor;
use crate::types::{Command, Stage, Tick, TickRecord};

/// The four stages of a scenario, chained.
#[derive(Debug, Clone)]
pub struct Chain {
    pub plant: Plant,
    pub sensor: Sensor,
    pub estimator: Estimator,
    pub controller: Controller,
    fa_prev: f64,
    /// Command k-1 as the controller published it (what the plant checks; its force differs
    /// from `fa_prev` under a fault on `cmd.fa`).
    published: Command,
    /// `estimator.states = "plant"`: the controller gets the plant's true x1..x4.
    true_states: bool,
    /// The signal faults (`[[faults]]`) on the wires into the estimator, the controller and
    /// the plant; empty without faults.
    faults: Injector,
}

impl Chain {
    /// The chain of the four stages; with `true_states` the controller gets the plant's true
    /// x1..x4 of the same tick in place of the estimate's (d_s0 stays the estimator's).
    pub fn new(
        plant: Plant,
        sensor: Sensor,
        estimator: Estimator,
        controller: Controller,
        true_states: bool,
    ) -> Self {
        Chain {
            plant,
            sensor,
            estimator,
            controller,
            fa_prev: 0.0,
            published: Command::default(),
            true_states,
            faults: Injector::default(),
        }
    }

    /// The chain with the signal faults of `plan` injected between the stages as the stage
    /// processes inject them (each consumer on the sample it receives; docs/faults.md). The
    /// records keep the samples the producers published.
    pub fn with_faults(mut self, plan: &FaultPlan) -> Self {
        self.faults = Injector::new(plan);
        self
    }

    /// One tick: plant (with Fa_{k-1}) -> sensor -> estimator -> controller.
    #[inline]
    pub fn tick(&mut self, k: Tick) -> TickRecord {
        let plant = self.plant.step(k, &self.fa_prev);
        let meas = self.sensor.step(k, &plant);
        let mut est = self
            .estimator
            .step(k, &meas.inject(k, &mut self.faults, &mut |_| {}));
        if self.true_states {
            est.x1 = plant.x1;
            est.x2 = plant.x2;
            est.x3 = plant.x3;
            est.x4 = plant.x4;
        }
        let cmd = self
            .controller
            .step(k, &est.inject(k, &mut self.faults, &mut |_| {}));
        self.published = cmd;
        self.fa_prev = cmd.inject(k, &mut self.faults, &mut |_| {}).fa;
        TickRecord {
            k,
            plant,
            meas,
            est,
            cmd,
        }
    }

    /// [`Self::tick`] with every stage's input checked before it steps, as the stage processes
    /// check theirs (`qc_stages::divergence`): the force of command k-1 at the plant, the plant's
    /// sample at the sensor, the measurement at the estimator, the estimate at the controller.
    /// The same operations in the same order as `tick`, so the same bits.
    #[inline]
    pub fn try_tick(&mut self, k: Tick) -> Result<TickRecord, Divergence> {
        if k > 0 {
            check_command_received(k, &self.published)?;
        }
        let plant = self.plant.step(k, &self.fa_prev);
        plant.check(k)?;
        let meas = self.sensor.step(k, &plant);
        meas.check(k)?;
        let mut est = self
            .estimator
            .step(k, &meas.inject(k, &mut self.faults, &mut |_| {}));
        est.check(k)?;
        if self.true_states {
            est.x1 = plant.x1;
            est.x2 = plant.x2;
            est.x3 = plant.x3;
            est.x4 = plant.x4;
        }
        let cmd = self
            .controller
            .step(k, &est.inject(k, &mut self.faults, &mut |_| {}));
        self.published = cmd;
        self.fa_prev = cmd.inject(k, &mut self.faults, &mut |_| {}).fa;
        Ok(TickRecord {
            k,
            plant,
            meas,
            est,
            cmd,
        })
    }
}

/// Tells, tick by tick, when a run is over: after the tick at which the number of active
/// commands reaches `active_target` (the scenario's active ticks), or at the bound `max_ticks`
/// (the scenario's upper bound of ticks). The in-process
/// runner and the multi-process scheduler both use it, so both end on the same tick.
#[derive(Debug, Clone)]
pub struct RunEnd {
    active_target: u64,
    max_ticks: u64,
    active: u64,
}

impl RunEnd {
    pub fn new(active_target: u64, max_ticks: u64) -> Self {
        RunEnd {
            active_target,
            max_ticks,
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

/// Runs the chain in one process until `end` says the run is over, handing every tick's record
/// to `sink` (no allocation per tick here). Returns the number of ticks, or the first value that
/// is not finite or has diverged (the records before its tick went to `sink`). The last tick's
/// force is checked as the plant of a multi-process run checks it, at tick n.
pub fn run_with(
    mut chain: Chain,
    mut end: RunEnd,
    mut sink: impl FnMut(&TickRecord),
) -> Result<u64, Divergence> {
    let mut k: Tick = 0;
    loop {
        let rec = chain.try_tick(k)?;
        sink(&rec);
        if end.is_last(k, rec.cmd.active) {
            check_command(k, &rec.cmd)?;
            return Ok(k + 1);
        }
        k += 1;
    }
}
