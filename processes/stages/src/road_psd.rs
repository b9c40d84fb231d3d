//! The road's spatial PSD measured from its logged height, against the ISO 8608 class level
//! (docs/model.md section 3): Phi(Omega) = Gd(Omega0) (Omega / Omega0)^-2, Omega0 = 1 rad/m, one-sided
//! per rad/m; in cycles/m, Gd(n) = 2 pi Phi(2 pi n) = Gd(n0) (n / n0)^-2.

use crate::metrics::one_sided_psd;
use crate::road::RoadClass;
use crate::road_profile::{ISO_N_HI, ISO_N_LO};
use std::f64::consts::PI;

/// Octave bands of the standard's band of n (cycles/m): its 8 octaves from 0.011 up, the last
/// ending at 2.83 (2.83 / 0.011 is 2^8.007).
pub fn iso_octave_bands() -> [(f64, f64); 8] {
    let step = (ISO_N_HI / ISO_N_LO).powf(1.0 / 8.0);
    std::array::from_fn(|i| {
        let lo = ISO_N_LO * step.powi(i as i32);
        (lo, if i == 7 { ISO_N_HI } else { lo * step })
    })
}

/// The ISO level Phi(Omega), m^3 per rad/m, at spatial frequency n (cycles/m).
pub fn iso_phi(class: RoadClass, n: f64) -> f64 {
    class.gd0() * (2.0 * PI * n).powi(-2)
}

/// The measured spatial PSD of a height record `zr` sampled at `fs_hz` while driving at
/// `speed`: `(n, Phi)` per periodogram bin (n = f / V cycles/m, Phi = S V / (2 pi) per rad/m).
pub fn spatial_psd(zr: &[f64], fs_hz: f64, speed: f64) -> (Vec<f64>, Vec<f64>) {
    let (f, s) = one_sided_psd(zr, fs_hz);
    let n = f.iter().map(|f| f / speed).collect();
    let phi = s.iter().map(|s| s * speed / (2.0 * PI)).collect();
    (n, phi)
}

/// Measured / ISO level, the mean over the periodogram bins in each band `[lo, hi)` of n.
/// A band without a bin (the record is too short for it), or a record with a non-finite
/// height, has no ratio (`None`).
pub fn band_ratios(
    zr: &[f64],
    fs_hz: f64,
    speed: f64,
    class: RoadClass,
    bands: &[(f64, f64)],
) -> Vec<Option<f64>> {
    if zr.iter().any(|z| !z.is_finite()) {
        return vec![None; bands.len()];
    }
    let (n, phi) = spatial_psd(zr, fs_hz, speed);
    bands
        .iter()
        .map(|&(lo, hi)| {
            let (sum, count) = n
                .iter()
                .zip(&phi)
                .filter(|(n, _)| (lo..hi).contains(*n))
                .fold((0.0, 0usize), |(s, c), (&n, &p)| {
                    (s + p / iso_phi(class, n), c + 1)
                });
            (count > 0).then(|| sum / count as f64)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_octaves_tile_the_standards_band() {
        let b = iso_octave_bands();
        assert_eq!(b[0].0, ISO_N_LO);
        assert_eq!(b[7].1, ISO_N_HI);
        for w in b.windows(2) {
            assert!((w[0].1 - w[1].0).abs() < 1e-12);
            assert!((w[0].1 / w[0].0 - 2.0).abs() < 0.01);
        }
        // ISO 8608's class B in cycles/m: Gd(n0 = 0.1) = 2 pi Phi = 64e-6 m^3 within rounding.
        let gd_n0 = 2.0 * PI * iso_phi(RoadClass::B, 0.1);
        assert!((gd_n0 / 64e-6 - 1.0).abs() < 0.01, "{gd_n0}");
    }
}
