//! Benchmark: the estimator's cost per tick, the thesis's EKFs (`estimator.kind = "thesis"`) and
//! the exact filter (`"exact"`), measured side by side in one invocation on the same
//! measurements (thesis road B, the passive car, unloaded): a 5 s d_s0 phase (the rule off), then
//! 5 s of the active phase's state filter.
//!
//! `cargo bench -p qc-stages --bench estimator` prints the medians per tick of each phase over
//! repeated runs and their ratio.

use qc_stages::ekf::{EkfStart, Estimator, EstimatorConfig, EstimatorKind, NoiseForm, StopKind};
use qc_stages::params::{CarParams, DS0_UNLOADED};
use qc_stages::plant::Plant;
use qc_stages::rng::{stream, StreamId};
use qc_stages::road::{RoadClass, RoadForm, RoadModel, RoadParams, RoadSource};
use qc_stages::sensor::Sensor;
use qc_stages::{Measurement, Stage};
use std::hint::black_box;
use std::time::Instant;

const PHASE: u64 = 5_000;
const ACTIVE: u64 = 5_000;
const REPS: usize = 31;

fn road() -> RoadParams {
    RoadParams {
        class: RoadClass::B,
        speed: 20.0,
        alpha: 0.1101,
        model: RoadModel::Shaped,
        form: RoadForm::Thesis,
    }
}

/// The measurements of the passive car over both phases (seed 1).
fn measurements() -> Vec<Measurement> {
    let r = road();
    let source = RoadSource::new(&r, stream(1, StreamId::Road), None);
    let mut plant = Plant::new(CarParams::default(), DS0_UNLOADED, &r, source);
    let mut sensor = Sensor::new(0.1, 0.01, stream(1, StreamId::Sensor));
    (0..PHASE + ACTIVE)
        .map(|k| sensor.step(k, &plant.step(k, &0.0)))
        .collect()
}

fn config(kind: EstimatorKind) -> EstimatorConfig {
    EstimatorConfig {
        kind,
        car: CarParams::default(),
        road: road(),
        r1: 0.1,
        r2: 0.01,
        q1: 9e-4,
        q5: 1e-8,
        noise_form: NoiseForm::Tau2,
        ds0_phase: true,
        assumed_ds0: DS0_UNLOADED,
        max_ticks: PHASE,
        start: EkfStart::Handover,
        x5_0: -0.2,
        p0: 0.01,
        p0_states: 1e-8,
        stop: StopKind::None,
        stop_p55: 1e-5,
        stop_window: 100,
        stop_std: 1e-6,
        stop_rel_sd: 0.01,
        stop_hold: 50,
        substeps: 1,
        ms_min: 600.0,
        ms_max: 3000.0,
        fallback_ds0: DS0_UNLOADED,
    }
}

/// Nanoseconds per tick of the d_s0 phase and of the active phase, one run.
fn run(kind: EstimatorKind, meas: &[Measurement]) -> (f64, f64) {
    let mut est = Estimator::new(config(kind));
    let mut acc = 0.0;
    let t0 = Instant::now();
    for (k, m) in meas[..PHASE as usize].iter().enumerate() {
        acc += est.step(k as u64, m).ds0;
    }
    let t1 = Instant::now();
    for (k, m) in meas.iter().enumerate().skip(PHASE as usize) {
        acc += est.step(k as u64, m).x4;
    }
    let t2 = Instant::now();
    black_box(acc);
    let ns = |a: Instant, b: Instant, n: u64| (b - a).as_secs_f64() * 1e9 / n as f64;
    (ns(t0, t1, PHASE), ns(t1, t2, ACTIVE))
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let meas = measurements();
    let kinds = [EstimatorKind::Thesis, EstimatorKind::Exact];
    let mut t: [[Vec<f64>; 2]; 2] = Default::default();
    // Interleaved so that both kinds see the same machine load.
    for _ in 0..REPS {
        for (i, &kind) in kinds.iter().enumerate() {
            let (phase, active) = run(kind, &meas);
            t[i][0].push(phase);
            t[i][1].push(active);
        }
    }
    println!("estimator step, {PHASE} d_s0-phase ticks + {ACTIVE} active ticks x {REPS} runs, thesis road B:");
    let mut med = [[0.0; 2]; 2];
    for (i, name) in ["thesis", "exact"].iter().enumerate() {
        for p in 0..2 {
            let (lo, hi) = (min(&t[i][p]), max(&t[i][p]));
            med[i][p] = median(&mut t[i][p]);
            let phase = ["d_s0 phase", "active"][p];
            println!(
                "  {name:6} {phase:10}: median {:7.1} ns/tick  (min {lo:.1}, max {hi:.1})",
                med[i][p]
            );
        }
    }
    println!(
        "  ratio exact / thesis: d_s0 phase {:.2}, active {:.2}",
        med[1][0] / med[0][0],
        med[1][1] / med[0][1]
    );
}

fn min(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}
