//! The stages of a scenario: the plant, sensor, estimator and controller that qc-stages steps,
//! built from the scenario's sections and seed, and the in-process run of the four.

use crate::controller::ControllerKind;
use crate::estimator::StateSource;
use crate::scenario::Scenario;
use qc_stages::controller::{Controller, IosmcParams, Law, LinearParams, OsmcParams};
use qc_stages::divergence::Divergence;
use qc_stages::ekf::{Estimator, EstimatorConfig};
use qc_stages::exact_model::ExactModel;
use qc_stages::ml::FitModel;
use qc_stages::params::{ds0_for_ms, PLANT_SUBSTEPS};
use qc_stages::plant::Plant;
use qc_stages::rng::{stream, StreamId};
use qc_stages::road::{RoadModel, RoadParams, RoadSource};
use qc_stages::road_stats::RoadStats;
use qc_stages::runner::{self, Chain, RunEnd};
use qc_stages::score::{score, RunMetrics, ScoreError, ScoreSpec};
use qc_stages::sensor::Sensor;
use qc_stages::TickRecord;

impl Scenario {
    pub fn road_params(&self) -> RoadParams {
        RoadParams {
            class: self.road.class,
            speed: self.road.speed,
            alpha: self.road.alpha,
            model: self.road.model,
            form: self.road.form,
        }
    }

    /// The plant on the scenario's road. A "profile" road must have been read first
    /// ([`Scenario::load_road_file`]); an ISO 8608 road is generated here from the seed.
    pub fn plant_stage(&self) -> Plant {
        let r = self.road_params();
        let measured = self.road.profile.0.clone();
        assert!(
            r.model != RoadModel::Profile || measured.is_some(),
            "road.model = \"profile\": Scenario::load_road_file was not called"
        );
        Plant::new(
            self.plant.car(),
            self.plant.ds0(),
            &r,
            RoadSource::new(&r, stream(self.seed, StreamId::Road), measured),
        )
        .with_actuator_limit(self.plant.fa_max())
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
            kind: e.kind,
            car: self.plant.car(),
            road: self.road_params(),
            r1: e.r1.unwrap_or(self.sensor.r1),
            r2: e.r2.unwrap_or(self.sensor.r2),
            q1: e.q1,
            q5: e.q5,
            noise_form: e.noise_form,
            ds0_phase: e.ds0_phase,
            assumed_ds0: self.assumed_ds0(),
            max_ticks: self.phase_max_ticks(),
            start: e.start,
            x5_0: e.x5_0,
            p0: e.p0,
            p0_states: e.p0_states,
            stop_p55: e.stop_p55,
            stop_window: e.stop_window as usize,
            stop: e.stop_kind(),
            stop_std: e.stop_std,
            stop_rel_sd: e.stop_rel_sd,
            stop_hold: e.stop_hold,
            substeps: e.substeps,
            ms_min: e.ms_range[0],
            ms_max: e.ms_range[1],
            fallback_ds0: e.fallback_ds0,
        }
    }

    /// The maximum-likelihood fit of this scenario's d_s0 phase (docs/model.md section 5.2), with
    /// only what a real estimator may know: the car, the statistics of the road (never its
    /// realisation), the sensors' noise R, the car at rest at the start (`P0_STATES`), the
    /// plant's own 10 RK4 sub-steps per tick; and its bracket, the d_s0 of the plausible masses
    /// (`estimator.ms_range`). The same for every estimator of the scenario: `bench bound` and the
    /// study's Table 7.2 score each estimator against it.
    pub fn ds0_fit(&self) -> (FitModel, [f64; 2]) {
        let car = self.plant.car();
        let road = RoadStats::of(&self.road_params());
        let model = ExactModel::new(car, road, self.sensor.r1, self.sensor.r2, PLANT_SUBSTEPS);
        let [ms_lo, ms_hi] = self.estimator.ms_range;
        let fit = FitModel {
            model,
            p0: crate::estimator::P0_STATES,
        };
        (fit, [ds0_for_ms(&car, ms_hi), ds0_for_ms(&car, ms_lo)])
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
        Controller::new(self.plant.car(), self.law(), self.controller.fa_max())
    }

    /// The four stages of the scenario, chained (with `estimator.states = "plant"` the
    /// controller gets the plant's true states).
    pub fn chain(&self) -> Chain {
        Chain::new(
            self.plant_stage(),
            self.sensor_stage(),
            self.estimator_stage(),
            self.controller_stage(),
            self.estimator.states == StateSource::Plant,
        )
        .with_faults(&self.fault_plan())
    }

    /// What scoring a complete run of the scenario needs: the true d_s0, the actuator's limit
    /// and the active ticks its duration asks for.
    pub fn score_spec(&self) -> ScoreSpec {
        ScoreSpec {
            true_ds0: self.plant.ds0(),
            fa_max: self.plant.fa_max(),
            active_ticks: Some(self.active_ticks()),
        }
    }

    /// The metrics of a complete run's records (`qc_stages::score::score` with
    /// [`Self::score_spec`]): an active window of the scenario's duration or an error.
    pub fn score(&self, records: &[TickRecord]) -> Result<RunMetrics, ScoreError> {
        score(records, &self.score_spec())
    }

    /// The metrics of the ticks a log of an incomplete run holds (`--partial`): its window may
    /// be shorter than the scenario's, never shorter than the PSD resolves.
    pub fn score_partial(&self, records: &[TickRecord]) -> Result<RunMetrics, ScoreError> {
        let spec = ScoreSpec {
            active_ticks: None,
            ..self.score_spec()
        };
        score(records, &spec)
    }

    /// The end of a run of the scenario: its active ticks, bounded by its maximum of ticks.
    pub fn run_end(&self) -> RunEnd {
        RunEnd::new(self.active_ticks(), self.max_ticks())
    }
}

/// Runs a scenario in one process, handing every tick's record to `sink` (no allocation per
/// tick here). Returns the number of ticks, or the first value that is not finite or has
/// diverged (`qc_stages::divergence`; the records before its tick went to `sink`).
pub fn run_with(scn: &Scenario, sink: impl FnMut(&TickRecord)) -> Result<u64, Divergence> {
    runner::run_with(scn.chain(), scn.run_end(), sink)
}

/// Runs a scenario in one process and returns every tick's record, or the run's first value
/// that is not finite or has diverged.
pub fn run_in_process(scn: &Scenario) -> Result<Vec<TickRecord>, Divergence> {
    let mut out = Vec::with_capacity(scn.max_ticks() as usize);
    run_with(scn, |r| out.push(*r))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    fn scenario(sets: &[&str]) -> Scenario {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::from_toml_with_sets("duration = 1.0", &sets, "x").unwrap()
    }

    /// `estimator.states = "plant"` hands the plant's states of the same tick to the controller
    /// (and only the states: d_s0 stays the estimator's), and so changes the force.
    #[test]
    fn true_states_feed_the_plant_states_to_the_controller() {
        let ekf = run_in_process(&scenario(&["controller.kind=osmc"])).unwrap();
        let truth = run_in_process(&scenario(&[
            "controller.kind=osmc",
            "estimator.states=plant",
        ]))
        .unwrap();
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

    /// A force that is not a number ends the in-process run at the tick it reaches the plant,
    /// naming the controller, with the ticks before it handed out (the multi-process plant
    /// rejects it with the same error at the same tick: tests/it/python.rs). Before issue #25 the
    /// run went on to its end and scored NaN as a perfect ride.
    #[test]
    fn a_non_finite_force_ends_the_run_naming_the_controller() {
        use qc_stages::StageName;
        let mut scn = scenario(&["controller.kind=linear"]);
        // Past the validation, as a controller of one's own could give it.
        scn.controller.linear.k = [f64::NAN, 0.0, 0.0, 0.0];
        let mut seen = 0u64;
        let d = run_with(&scn, |_| seen += 1).unwrap_err();
        assert_eq!(
            (d.stage, d.field, d.tick),
            (StageName::Controller, "fa", seen)
        );
        assert!(seen > 0);
        assert_eq!(
            d.to_string(),
            format!(
                "tick {seen}: the plant rejects the force of command {} from the controller: command.fa = NaN is not a finite number",
                seen - 1
            )
        );
        assert_eq!(run_in_process(&scn).unwrap_err(), d);
    }
}
