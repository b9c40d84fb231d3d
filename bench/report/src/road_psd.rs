//! The road's spatial PSD Phi(Omega) measured from the plant's zr, for both forms of the
//! scenario's road class (`iso8608` and `thesis`) over the same seeds, as the mean over seeds with
//! its 10-90 % band (docs/model.md section 3): [`RoadPsd::of`] makes the data (plant-only runs,
//! kilometres per seed) of the figure `road_psd.svg` (drawn by `figures::road_psd`).

use qc_scenario::Scenario;
use qc_stages::road::{RoadClass, RoadForm, RoadModel};
use qc_stages::road_profile::{ISO_N_HI, ISO_N_LO};
use qc_stages::road_psd::spatial_psd;
use qc_stages::score::FS_HZ;
use qc_stages::Stage;

/// The file of the figure inside a report's folder.
#[cfg(feature = "figures")]
pub const FIG_ROAD_PSD: &str = "road_psd.svg";
/// Bands of n per octave in the figure.
pub(crate) const BANDS_PER_OCTAVE: f64 = 4.0;
/// The figure's range of n, cycles/m: the standard's band with an octave on each side.
pub(crate) const N_LO: f64 = ISO_N_LO / 2.0;
pub(crate) const N_HI: f64 = ISO_N_HI * 2.0;

/// One form's measured PSD: per band of n, (centre, 10 %, mean, 90 %) over the seeds.
pub struct FormPsd {
    pub label: String,
    pub bands: Vec<(f64, f64, f64, f64)>,
}

/// The figure's data: the class, the speed, the seeds and the record length, both forms.
pub struct RoadPsd {
    pub class: RoadClass,
    pub speed: f64,
    pub seeds: u64,
    pub length_m: f64,
    pub forms: Vec<FormPsd>,
}

impl RoadPsd {
    /// Both forms of `scn`'s road class at its speed, seeds 1..=`seeds`, each `length_m` long:
    /// the plant alone (Fa = 0) logs zr at 1 kHz. `None` for a road that is not a random road
    /// of a class (flat, a measured profile).
    pub fn of(scn: &Scenario, seeds: u64, length_m: f64) -> Option<RoadPsd> {
        if scn.road.model != RoadModel::Shaped || seeds == 0 {
            return None;
        }
        let ticks = (length_m / scn.road.speed * 1000.0).round() as u64;
        let forms = [(RoadForm::Iso8608, "iso8608"), (RoadForm::Thesis, "thesis")]
            .into_iter()
            .map(|(form, name)| {
                let per_seed: Vec<Vec<f64>> = (1..=seeds)
                    .map(|seed| {
                        let mut s = scn.clone();
                        s.seed = seed;
                        s.road.form = form;
                        let zr = plant_zr(&s, ticks);
                        band_means(&zr, s.road.speed)
                    })
                    .collect();
                FormPsd {
                    label: format!("road.form = \"{name}\""),
                    bands: quantile_bands(&per_seed),
                }
            })
            .collect();
        Some(RoadPsd {
            class: scn.road.class,
            speed: scn.road.speed,
            seeds,
            length_m,
            forms,
        })
    }
}

fn plant_zr(scn: &Scenario, ticks: u64) -> Vec<f64> {
    let mut plant = scn.plant_stage();
    (0..ticks).map(|k| plant.step(k, &0.0).zr).collect()
}

fn band_count() -> usize {
    ((N_HI / N_LO).log2() * BANDS_PER_OCTAVE).round() as usize
}

fn band_centre(b: usize) -> f64 {
    N_LO * 2f64.powf((b as f64 + 0.5) / BANDS_PER_OCTAVE)
}

/// The mean Phi of the periodogram's bins in each band of n (NaN for a band without a bin).
fn band_means(zr: &[f64], speed: f64) -> Vec<f64> {
    let (n, phi) = spatial_psd(zr, FS_HZ, speed);
    let nb = band_count();
    let mut acc = vec![(0.0, 0usize); nb];
    for (&n, &p) in n.iter().zip(&phi) {
        if !(N_LO..N_HI).contains(&n) || !p.is_finite() {
            continue;
        }
        let b = (((n / N_LO).log2() * BANDS_PER_OCTAVE).floor() as usize).min(nb - 1);
        acc[b].0 += p;
        acc[b].1 += 1;
    }
    acc.into_iter()
        .map(|(s, c)| if c == 0 { f64::NAN } else { s / c as f64 })
        .collect()
}

/// Per band, (centre, 10 %, mean, 90 %) over the seeds; bands without a value are left out.
fn quantile_bands(per_seed: &[Vec<f64>]) -> Vec<(f64, f64, f64, f64)> {
    (0..band_count())
        .filter_map(|b| {
            let mut v: Vec<f64> = per_seed
                .iter()
                .map(|s| s[b])
                .filter(|x| x.is_finite())
                .collect();
            if v.is_empty() {
                return None;
            }
            v.sort_by(|a, b| a.total_cmp(b));
            let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            Some((band_centre(b), q(0.1), mean, q(0.9)))
        })
        .collect()
}
