//! A road given as heights along the distance (docs/model.md section 3): the ISO 8608 spectral
//! profile made once per run from the seed (`road.form = "iso8608"`), or a measured profile read
//! from a file (`road.model = "profile"`). The plant reads it at its 0.1 ms sub-steps by linear
//! interpolation in the distance; everything is allocated when the road is made, nothing in a tick.

use crate::params::{PLANT_SUBSTEPS, TAU};
use crate::road_class::RoadClass;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardUniform};
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;
use std::sync::Arc;

/// Points of the generated ISO 8608 profile (one period).
pub const ISO_POINTS: usize = 1 << 18;
/// Spacing of the generated profile, m: 1 cm (the band's shortest wavelength, 0.353 m, spans 35).
pub const ISO_DX: f64 = 0.01;
/// The standard's band of spatial frequency n, cycles/m (ISO 8608: 0.011-2.83).
pub const ISO_N_LO: f64 = 0.011;
pub const ISO_N_HI: f64 = 2.83;

/// Heights `z` (m) at strictly increasing distances from 0 (m), `z[0] = 0` (the car starts at
/// rest on the first point). With `period = Some(L)` the road repeats after L metres (the last
/// point is at L and equals the first).
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileTable {
    z: Vec<f64>,
    grid: Grid,
    period: Option<f64>,
}

/// Where the heights of a table are.
#[derive(Debug, Clone, PartialEq)]
enum Grid {
    /// Point i at i dx (the generated ISO profile: no distances stored).
    Uniform { dx: f64 },
    /// Point i at d[i] (a measured profile), d[0] = 0.
    Points(Vec<f64>),
}

/// Why a table cannot be made from points.
#[derive(Debug, Clone, PartialEq)]
pub enum TableError {
    /// Fewer than two points.
    TooFew,
    /// Point `i` (0-based) is not finite.
    NotFinite(usize),
    /// Point `i` (0-based) does not lie beyond the one before it.
    NotIncreasing(usize),
}

impl ProfileTable {
    /// A measured profile: its distances are shifted to start at 0 and its heights to start at 0.
    pub fn from_points(d: Vec<f64>, z: Vec<f64>) -> Result<ProfileTable, TableError> {
        assert_eq!(d.len(), z.len(), "one height per distance");
        if d.len() < 2 {
            return Err(TableError::TooFew);
        }
        for i in 0..d.len() {
            if !d[i].is_finite() || !z[i].is_finite() {
                return Err(TableError::NotFinite(i));
            }
            if i > 0 && d[i] <= d[i - 1] {
                return Err(TableError::NotIncreasing(i));
            }
        }
        let (d0, z0) = (d[0], z[0]);
        Ok(ProfileTable {
            z: z.iter().map(|x| x - z0).collect(),
            grid: Grid::Points(d.iter().map(|x| x - d0).collect()),
            period: None,
        })
    }

    /// The length the table covers, m.
    pub fn length(&self) -> f64 {
        match &self.grid {
            Grid::Uniform { dx } => dx * (self.z.len() - 1) as f64,
            Grid::Points(d) => d[d.len() - 1],
        }
    }

    /// The heights, m (point i at distance i dx on a uniform grid).
    pub fn heights(&self) -> &[f64] {
        &self.z
    }

    /// Whether the road repeats after [`Self::length`].
    pub fn is_periodic(&self) -> bool {
        self.period.is_some()
    }

    /// The height at distance `x` (m) by linear interpolation (for tests and figures; the plant
    /// walks the table with [`ProfileRoad`]).
    pub fn height_at(&self, x: f64) -> f64 {
        let mut cursor = 0;
        self.interpolate(x, &mut cursor)
    }

    /// Linear interpolation at `x` >= 0. On a measured table `cursor` moves forward to the
    /// segment holding `x` (from the segment it was on: O(1) per call when `x` grows slowly; set
    /// it to 0 to go back). Past the end the last height holds.
    #[inline]
    fn interpolate(&self, x: f64, cursor: &mut usize) -> f64 {
        let last = self.z.len() - 1;
        let (i, s) = match &self.grid {
            Grid::Uniform { dx } => {
                let u = x / dx;
                let i = (u.max(0.0) as usize).min(last - 1);
                (i, (u - i as f64).clamp(0.0, 1.0))
            }
            Grid::Points(d) => {
                let mut i = *cursor;
                while i + 1 < last && d[i + 1] <= x {
                    i += 1;
                }
                *cursor = i;
                (i, ((x - d[i]) / (d[i + 1] - d[i])).clamp(0.0, 1.0))
            }
        };
        let (z0, z1) = (self.z[i], self.z[i + 1]);
        z0 + (z1 - z0) * s
    }
}

/// The ISO 8608 profile of `class` for one seed: random-phase harmonics at n_k = k / L
/// (L = [`ISO_POINTS`] x [`ISO_DX`]) for every n_k in the standard's band, each of amplitude
/// sqrt(2 Phi(Omega_k) dOmega) with Phi(Omega) = Gd(Omega0) Omega^-2 (Omega0 = 1 rad/m) and
/// dOmega = 2 pi / L, summed on the grid by one inverse FFT. The phases are uniform draws from
/// `rng`, in increasing k. The heights are shifted so the road starts at 0.
pub fn iso8608_profile(class: RoadClass, mut rng: ChaCha8Rng) -> ProfileTable {
    let n = ISO_POINTS;
    let length = n as f64 * ISO_DX;
    let d_omega = 2.0 * PI / length;
    let mut spec = vec![Complex64::new(0.0, 0.0); n];
    let k_lo = (ISO_N_LO * length).ceil() as usize;
    let k_hi = (ISO_N_HI * length).floor() as usize;
    for (k, c) in spec.iter_mut().enumerate().take(k_hi + 1).skip(k_lo) {
        let omega = k as f64 * d_omega;
        let amp = (2.0 * class.gd0() * omega.powi(-2) * d_omega).sqrt();
        let u: f64 = StandardUniform.sample(&mut rng);
        *c = Complex64::from_polar(amp, 2.0 * PI * u);
    }
    // z_j = Re sum_k A_k exp(i (2 pi k j / n + phi_k)): rustfft's inverse is unnormalised.
    crate::fft::inverse(&mut spec);
    let z0 = spec[0].re;
    let mut z: Vec<f64> = spec.iter().map(|c| c.re - z0).collect();
    z.push(0.0);
    ProfileTable {
        z,
        grid: Grid::Uniform { dx: ISO_DX },
        period: Some(length),
    }
}

/// The plant's walk along a profile at speed V: the height at the end of each 0.1 ms sub-step
/// and the road's vertical velocity over it.
#[derive(Debug, Clone)]
pub struct ProfileRoad {
    table: Arc<ProfileTable>,
    /// V x the sub-step length, m.
    step_m: f64,
    /// Sub-steps done since t = 0.
    substeps: u64,
    cursor: usize,
    /// The distance and the height at the end of the last sub-step.
    x: f64,
    z: f64,
}

impl ProfileRoad {
    pub fn new(table: Arc<ProfileTable>, speed: f64) -> ProfileRoad {
        ProfileRoad {
            table,
            step_m: speed * TAU / PLANT_SUBSTEPS as f64,
            substeps: 0,
            cursor: 0,
            x: 0.0,
            z: 0.0,
        }
    }

    /// The distance at the end of sub-step `s` (wrapped into the period if the road repeats).
    #[inline]
    fn distance(&self, s: u64) -> f64 {
        let x = s as f64 * self.step_m;
        match self.table.period {
            Some(l) => x - l * (x / l).floor(),
            None => x,
        }
    }

    /// Advances one sub-step: returns the height at its end and the slope (z_end - z_start) / h,
    /// the constant road velocity over the sub-step (m/s) that the plant's RK4 integrates.
    #[inline]
    pub fn next_substep(&mut self, h: f64) -> (f64, f64) {
        self.substeps += 1;
        let x = self.distance(self.substeps);
        if x < self.x {
            self.cursor = 0; // wrapped into the next period
        }
        self.x = x;
        let z1 = self.table.interpolate(x, &mut self.cursor);
        let slope = (z1 - self.z) / h;
        self.z = z1;
        (z1, slope)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{stream, StreamId};

    /// FNV-1a over the heights' bits.
    fn digest(z: &[f64]) -> u64 {
        z.iter().fold(0xcbf2_9ce4_8422_2325, |h, v| {
            v.to_bits()
                .to_le_bytes()
                .iter()
                .fold(h, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
        })
    }

    /// The heights of class B, seed 1, recorded once. rustfft's own choice of code from the CPU
    /// (crate::fft) gave another digest on an AVX2+FMA CPU, the recorded one on SSE or scalar.
    const DIGEST_CLASS_B_SEED_1: u64 = 0xa453_9626_e24a_94b3;

    #[test]
    fn the_iso_road_has_the_same_bits_on_every_cpu() {
        let road = iso8608_profile(RoadClass::B, stream(1, StreamId::Road));
        assert_eq!(road.z.len(), ISO_POINTS + 1);
        let d = digest(&road.z);
        assert_eq!(d, DIGEST_CLASS_B_SEED_1, "digest {d:#018x}");
    }

    #[test]
    fn a_table_rejects_too_few_unsorted_and_non_finite_points() {
        let t = |d: &[f64], z: &[f64]| ProfileTable::from_points(d.to_vec(), z.to_vec());
        assert_eq!(t(&[0.0], &[0.0]), Err(TableError::TooFew));
        assert_eq!(
            t(&[0.0, 1.0, 1.0], &[0.0; 3]),
            Err(TableError::NotIncreasing(2))
        );
        assert_eq!(
            t(&[0.0, f64::NAN], &[0.0; 2]),
            Err(TableError::NotFinite(1))
        );
        assert_eq!(
            t(&[0.0, 1.0], &[0.0, f64::INFINITY]),
            Err(TableError::NotFinite(1))
        );
        let ok = t(&[5.0, 6.0, 8.0], &[0.1, 0.3, -0.1]).unwrap();
        assert_eq!(ok.length(), 3.0);
        assert!((ok.height_at(2.0) - 0.0).abs() < 1e-15);
        assert!((ok.height_at(0.5) - 0.1).abs() < 1e-15);
        assert!((ok.height_at(99.0) + 0.2).abs() < 1e-15, "holds the last");
    }

    #[test]
    fn the_walk_interpolates_linearly_and_its_slope_integrates_to_the_height() {
        let table = Arc::new(ProfileTable::from_points(vec![0.0, 1.0], vec![0.0, 0.5]).unwrap());
        // 10 m/s: 1 mm per 0.1 ms sub-step, height 0.5 mm per sub-step, slope 5 m/s.
        let mut road = ProfileRoad::new(table, 10.0);
        let h = 1e-4;
        for s in 1..=100 {
            let (z, slope) = road.next_substep(h);
            assert!((z - 0.0005 * s as f64).abs() < 1e-12);
            assert!((slope - 5.0).abs() < 1e-6);
        }
    }

    #[test]
    fn the_iso_profile_is_periodic_starts_at_zero_and_follows_the_seed() {
        let a = iso8608_profile(RoadClass::B, stream(1, StreamId::Road));
        let b = iso8608_profile(RoadClass::B, stream(1, StreamId::Road));
        let c = iso8608_profile(RoadClass::B, stream(2, StreamId::Road));
        assert_eq!(a, b);
        assert_ne!(a.z, c.z);
        assert_eq!(a.z[0], 0.0);
        assert_eq!(*a.z.last().unwrap(), 0.0);
        assert!(a.is_periodic());
        assert!((a.length() - 2621.44).abs() < 1e-9);
        // The variance is the band's: integral of Gd Omega^-2 over 2 pi (0.011..2.83), up to
        // the harmonics' spacing (the mean of the heights is ~0 after the shift: use the spread).
        let n = a.z.len() - 1;
        let mean = a.z[..n].iter().sum::<f64>() / n as f64;
        let var = a.z[..n].iter().map(|z| (z - mean).powi(2)).sum::<f64>() / n as f64;
        let want = 4e-6 * (1.0 / (2.0 * PI * ISO_N_LO) - 1.0 / (2.0 * PI * ISO_N_HI));
        assert!((var / want - 1.0).abs() < 0.03, "var {var} vs {want}");
    }
}
