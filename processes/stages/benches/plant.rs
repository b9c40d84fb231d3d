//! Benchmark: the plant's cost per tick on the thesis's road and on the ISO 8608 profile road
//! (issue #23: within 10 % of the thesis road's), measured side by side in one invocation, and
//! the one-off cost of generating the ISO profile (start-up, not in the tick).
//!
//! `cargo bench -p qc-stages --bench plant` prints the medians over repeated runs and their ratio.

use qc_stages::params::{CarParams, DS0_UNLOADED};
use qc_stages::plant::Plant;
use qc_stages::rng::{stream, StreamId};
use qc_stages::road::{RoadClass, RoadForm, RoadModel, RoadParams, RoadSource};
use qc_stages::Stage;
use std::hint::black_box;
use std::time::Instant;

const TICKS: u64 = 20_000;
const REPS: usize = 31;

fn params(form: RoadForm) -> RoadParams {
    RoadParams {
        class: RoadClass::B,
        speed: 20.0,
        alpha: 0.1101,
        model: RoadModel::Shaped,
        form,
    }
}

/// Nanoseconds per tick of one run of `TICKS` ticks (the plant built beforehand), and the
/// seconds its construction took.
fn run(form: RoadForm, seed: u64) -> (f64, f64) {
    let r = params(form);
    let t0 = Instant::now();
    let source = RoadSource::new(&r, stream(seed, StreamId::Road), None);
    let mut p = Plant::new(CarParams::default(), DS0_UNLOADED, &r, source);
    let build = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let mut acc = 0.0;
    for k in 0..TICKS {
        // A force that changes every tick, as a controller's would.
        let fa = 100.0 * ((k % 7) as f64 - 3.0);
        acc += p.step(k, &fa).acc_s;
    }
    black_box(acc);
    (t0.elapsed().as_secs_f64() * 1e9 / TICKS as f64, build)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let (mut thesis, mut iso, mut build) = (Vec::new(), Vec::new(), Vec::new());
    // Interleaved so that both forms see the same machine load.
    for rep in 0..REPS {
        thesis.push(run(RoadForm::Thesis, rep as u64 + 1).0);
        let (t, b) = run(RoadForm::Iso8608, rep as u64 + 1);
        iso.push(t);
        build.push(b);
    }
    let (lo_t, hi_t) = (min(&thesis), max(&thesis));
    let (lo_i, hi_i) = (min(&iso), max(&iso));
    let (mt, mi) = (median(&mut thesis), median(&mut iso));
    println!("plant step, {TICKS} ticks x {REPS} runs, class B, 20 m/s:");
    println!("  thesis road:  median {mt:7.1} ns/tick  (min {lo_t:.1}, max {hi_t:.1})");
    println!("  iso8608 road: median {mi:7.1} ns/tick  (min {lo_i:.1}, max {hi_i:.1})");
    println!("  ratio iso8608 / thesis: {:.3}", mi / mt);
    println!(
        "  iso8608 profile generation (start-up, 2^18 points, one inverse FFT): median {:.2} ms",
        median(&mut build) * 1e3
    );
}

fn min(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}
