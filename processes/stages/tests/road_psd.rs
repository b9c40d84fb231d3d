//! Proof by measurement (issue #23, docs/model.md section 3): the road's spatial PSD measured from
//! the plant's zr at 1 kHz, over kilometres, 20 seeds, against the ISO 8608 class level in each
//! octave of the standard's band (0.011-2.83 cycles/m), at 20 and 10 m/s.
//! - `road.form = "iso8608"`: the mean ratio within +-5 % in every octave, measured on class B;
//!   classes A-E are class B scaled by a power of two, bit for bit (so their ratios are B's).
//! - `road.form = "thesis"`: the ratios the derivation of section 3 predicts (the same shortfall
//!   as before this form existed: the thesis road is unchanged).

use qc_stages::params::{CarParams, DS0_UNLOADED, PLANT_SUBSTEPS, TAU};
use qc_stages::plant::Plant;
use qc_stages::rng::{stream, StreamId};
use qc_stages::road::{RoadClass, RoadForm, RoadModel, RoadParams, RoadSource};
use qc_stages::road_psd::{band_ratios, iso_octave_bands};
use qc_stages::score::FS_HZ;
use qc_stages::Stage;
use std::f64::consts::PI;

const SEEDS: u64 = 20;
/// Record length per seed, m: 2 periods of the ISO profile and then some (not a whole number of
/// periods, so the periodogram's bins do not sit on the harmonics).
const RECORD_M: f64 = 6000.0;

fn params(class: RoadClass, speed: f64, form: RoadForm) -> RoadParams {
    RoadParams {
        class,
        speed,
        alpha: 0.1101,
        model: RoadModel::Shaped,
        form,
    }
}

/// zr of the plant (passive, Fa = 0) at every tick over `RECORD_M` metres.
fn plant_zr(r: &RoadParams, seed: u64) -> Vec<f64> {
    let ticks = (RECORD_M / r.speed * 1000.0).round() as u64;
    let source = RoadSource::new(r, stream(seed, StreamId::Road), None);
    let mut p = Plant::new(CarParams::default(), DS0_UNLOADED, r, source);
    (0..ticks).map(|k| p.step(k, &0.0).zr).collect()
}

/// The mean over seeds of each octave's ratio.
fn mean_ratios(r: &RoadParams) -> Vec<f64> {
    let bands = iso_octave_bands();
    let mut sum = vec![0.0; bands.len()];
    for seed in 1..=SEEDS {
        let zr = plant_zr(r, seed);
        for (s, v) in sum
            .iter_mut()
            .zip(band_ratios(&zr, FS_HZ, r.speed, r.class, &bands))
        {
            *s += v.expect("every octave has bins over kilometres") / SEEDS as f64;
        }
    }
    sum
}

#[test]
fn the_iso8608_road_has_the_class_level_in_every_octave() {
    // Class B, the thesis's class, measured; every other class is class B's profile scaled by a
    // power of two, bit for bit (the next test), so its measured / ISO ratios are these.
    for speed in [20.0, 10.0] {
        let m = mean_ratios(&params(RoadClass::B, speed, RoadForm::Iso8608));
        eprintln!("iso8608 B {speed} m/s: {m:.4?}");
        for (i, r) in m.iter().enumerate() {
            assert!(
                (r - 1.0).abs() <= 0.05,
                "class B, {speed} m/s, octave {i}: measured / ISO = {r:.4}"
            );
        }
    }
}

/// Gd(Omega0) grows by 4 a class, so the road's heights by 2: every operation of the generator
/// and of the plant's walk (products, sums, the FFT, sqrt of a power of 4 times x) scales
/// exactly by a power of two. So class X's zr is class B's times 2^(X - B) bit for bit, on
/// both forms, and its PSD over its class level is class B's: what the test above measures
/// holds for classes A-E.
#[test]
fn every_class_is_class_b_scaled_by_a_power_of_two_bit_for_bit() {
    let classes = [
        RoadClass::A,
        RoadClass::B,
        RoadClass::C,
        RoadClass::D,
        RoadClass::E,
    ];
    for form in [RoadForm::Iso8608, RoadForm::Thesis] {
        let zr_b = short_zr(&params(RoadClass::B, 20.0, form), 3);
        assert!(zr_b.iter().any(|z| *z != 0.0));
        for class in classes {
            let scale = (class.gd0() / RoadClass::B.gd0()).sqrt();
            assert_eq!(scale.log2().fract(), 0.0, "{class:?}: {scale}");
            let zr = short_zr(&params(class, 20.0, form), 3);
            for (k, (z, b)) in zr.iter().zip(&zr_b).enumerate() {
                assert_eq!(
                    z.to_bits(),
                    (b * scale).to_bits(),
                    "{form:?} {class:?}, tick {k}"
                );
            }
        }
    }
}

/// zr of the plant over the first 20 s (400 m at 20 m/s).
fn short_zr(r: &RoadParams, seed: u64) -> Vec<f64> {
    let source = RoadSource::new(r, stream(seed, StreamId::Road), None);
    let mut p = Plant::new(CarParams::default(), DS0_UNLOADED, r, source);
    (0..20_000).map(|k| p.step(k, &0.0).zr).collect()
}

/// The thesis form's ratio to the ISO level that docs/model.md section 3 derives, at spatial
/// frequency n: c Omega^2 / (Omega^2 + alpha^2) sinc^2(pi f dt), c = 2 alpha 4.5966 (5.66 - 0.022)
/// V dt, f = n V, dt = 5 ms (the sampling at 1 kHz aliases nothing of weight).
fn thesis_predicted(n: f64, speed: f64) -> f64 {
    let (alpha, dt) = (0.1101, 0.005);
    let c = 2.0 * alpha * 4.5966 * (5.66 - 0.022) * speed * dt;
    let omega = 2.0 * PI * n;
    let x = PI * n * speed * dt;
    c * omega.powi(2) / (omega.powi(2) + alpha * alpha) * (x.sin() / x).powi(2)
}

#[test]
fn the_thesis_road_falls_short_as_derived() {
    let bands = iso_octave_bands();
    for speed in [20.0, 10.0] {
        let m = mean_ratios(&params(RoadClass::B, speed, RoadForm::Thesis));
        eprintln!("thesis B {speed} m/s: {m:.4?}");
        for (i, (&(lo, hi), r)) in bands.iter().zip(&m).enumerate() {
            // The prediction averaged like the measurement: over bins uniform in n.
            let k = 200;
            let want = (0..k)
                .map(|j| thesis_predicted(lo + (hi - lo) * (j as f64 + 0.5) / k as f64, speed))
                .sum::<f64>()
                / k as f64;
            // A Gaussian road's periodogram scatters by 1 per bin: 4 standard errors of the mean
            // over the octave's bins and the seeds (ISO's variant has fixed amplitudes instead).
            let bins = (hi - lo) * RECORD_M * SEEDS as f64;
            let tol = 4.0 / bins.sqrt();
            assert!(
                (r / want - 1.0).abs() <= tol.max(0.02),
                "{speed} m/s, octave {i}: measured {r:.4}, derived {want:.4} (tolerance {tol:.3})"
            );
        }
    }
}

#[test]
fn the_plants_zr_is_the_profile_at_every_substep_end() {
    use qc_stages::road_profile::{iso8608_profile, ProfileRoad};
    use std::sync::Arc;
    let r = params(RoadClass::C, 20.0, RoadForm::Iso8608);
    let table = Arc::new(iso8608_profile(r.class, stream(5, StreamId::Road)));
    let mut walk = ProfileRoad::new(table.clone(), r.speed);
    let mut p = Plant::new(
        CarParams::default(),
        DS0_UNLOADED,
        &r,
        RoadSource::Profile(ProfileRoad::new(table, r.speed)),
    );
    let h = TAU / PLANT_SUBSTEPS as f64;
    assert_eq!(p.step(0, &0.0).zr, 0.0);
    for k in 1..3000 {
        let mut z = 0.0;
        for _ in 0..PLANT_SUBSTEPS {
            z = walk.next_substep(h).0;
        }
        let s = p.step(k, &100.0);
        assert_eq!(s.zr.to_bits(), z.to_bits(), "tick {k}");
        assert!(s.x1.is_finite() && s.acc_s.is_finite());
    }
}
