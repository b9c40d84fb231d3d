//! Ride-comfort scoring (docs/model.md section 8): the ISO 2631-1 Wk frequency weighting, its RMS by the
//! PSD method and by the time-domain method, and the comfort classes of thesis table 6.7.
//!
//! Wk is the product of four analog filters (s = j 2 pi f, w_i = 2 pi f_i):
//!
//! * `Hh = 1 / (1 + sqrt(2) w1/s + (w1/s)^2)`, f1 = 0.4 Hz (band-limit high-pass),
//! * `Hl = 1 / (1 + sqrt(2) s/w2 + (s/w2)^2)`, f2 = 100 Hz (band-limit low-pass),
//! * `Ht = (1 + s/w3) / (1 + s/(Q4 w4) + (s/w4)^2)`, f3 = f4 = 12.5 Hz, Q4 = 0.63
//!   (acceleration-velocity transition),
//! * `Hs = (1 + s/(Q5 w5) + (s/w5)^2) / (1 + s/(Q6 w6) + (s/w6)^2) * (w5/w6)^2`,
//!   f5 = 2.37 Hz, f6 = 3.35 Hz, Q5 = Q6 = 0.91 (upward step; gain (f5/f6)^2 ~ 0.5 below f5,
//!   1 above f6).
//!
//! Written this way (with the factor `(w5/w6)^2`) the product reproduces the ISO 2631-1 table
//! (0.418 at 0.5 Hz ... 0.186 at 63 Hz) to within 0.1 %; see the tests.
//!
//! Everything here is pure and deterministic; no function panics, and every function returns a
//! finite value (0.0 or empty vectors) on empty input.

use rustfft::num_complex::Complex64;

/// Band-limit high-pass corner f1 (Hz).
pub const WK_F1_HZ: f64 = 0.4;
/// Band-limit low-pass corner f2 (Hz).
pub const WK_F2_HZ: f64 = 100.0;
/// Acceleration-velocity transition, numerator corner f3 (Hz).
pub const WK_F3_HZ: f64 = 12.5;
/// Acceleration-velocity transition, denominator corner f4 (Hz).
pub const WK_F4_HZ: f64 = 12.5;
/// Quality factor Q4 of the transition's denominator.
pub const WK_Q4: f64 = 0.63;
/// Upward step, numerator corner f5 (Hz).
pub const WK_F5_HZ: f64 = 2.37;
/// Upward step, denominator corner f6 (Hz).
pub const WK_F6_HZ: f64 = 3.35;
/// Quality factor Q5 of the upward step's numerator.
pub const WK_Q5: f64 = 0.91;
/// Quality factor Q6 of the upward step's denominator.
pub const WK_Q6: f64 = 0.91;

/// Lower bounds (m/s^2) of the comfort classes of thesis table 6.7, highest class last.
pub const COMFORT_THRESHOLDS: [f64; 5] = [0.315, 0.5, 0.8, 1.25, 2.0];

/// Labels of the comfort classes of thesis table 6.7, from the lowest to the highest; label
/// `i + 1` applies from `COMFORT_THRESHOLDS[i]` upwards.
pub const COMFORT_LABELS: [&str; 6] = [
    "Not uncomfortable",
    "A little uncomfortable",
    "Fairly uncomfortable",
    "Uncomfortable",
    "Very uncomfortable",
    "Extremely uncomfortable",
];

/// One analog second-order section `(n0 + n1 s + n2 s^2) / (d0 + d1 s + d2 s^2)` (coefficients
/// in ascending powers of s, so that no section divides by s and the response at DC is finite).
#[derive(Debug, Clone, Copy)]
struct AnalogSection {
    num: [f64; 3],
    den: [f64; 3],
}

impl AnalogSection {
    fn eval(&self, s: Complex64) -> Complex64 {
        let poly = |c: &[f64; 3]| Complex64::new(c[0], 0.0) + s * (c[1] + s * c[2]);
        poly(&self.num) / poly(&self.den)
    }
}

/// The four sections (Hh, Hl, Ht, Hs) of Wk, with every corner angular frequency `w_i` passed
/// through `warp` (the identity for the analog filter, the pre-warping for the digital one).
/// The step's gain `(w5/w6)^2` uses the un-warped ratio, so that the digital filter keeps the
/// analog gain below f5 exactly.
fn wk_sections(warp: impl Fn(f64) -> f64) -> [AnalogSection; 4] {
    let tau = 2.0 * std::f64::consts::PI;
    let sqrt2 = std::f64::consts::SQRT_2;
    let w1 = warp(tau * WK_F1_HZ);
    let w2 = warp(tau * WK_F2_HZ);
    let w3 = warp(tau * WK_F3_HZ);
    let w4 = warp(tau * WK_F4_HZ);
    let w5 = warp(tau * WK_F5_HZ);
    let w6 = warp(tau * WK_F6_HZ);
    let g = (WK_F5_HZ / WK_F6_HZ).powi(2);
    [
        // Hh = s^2 / (w1^2 + sqrt(2) w1 s + s^2)
        AnalogSection {
            num: [0.0, 0.0, 1.0],
            den: [w1 * w1, sqrt2 * w1, 1.0],
        },
        // Hl = 1 / (1 + sqrt(2) s/w2 + (s/w2)^2)
        AnalogSection {
            num: [1.0, 0.0, 0.0],
            den: [1.0, sqrt2 / w2, 1.0 / (w2 * w2)],
        },
        // Ht = (1 + s/w3) / (1 + s/(Q4 w4) + (s/w4)^2)
        AnalogSection {
            num: [1.0, 1.0 / w3, 0.0],
            den: [1.0, 1.0 / (WK_Q4 * w4), 1.0 / (w4 * w4)],
        },
        // Hs = (1 + s/(Q5 w5) + (s/w5)^2) / (1 + s/(Q6 w6) + (s/w6)^2) * (w5/w6)^2
        AnalogSection {
            num: [g, g / (WK_Q5 * w5), g / (w5 * w5)],
            den: [1.0, 1.0 / (WK_Q6 * w6), 1.0 / (w6 * w6)],
        },
    ]
}

/// Complex response `Wk(j 2 pi f)` of the analog filter as `(re, im)`. Non-finite `f_hz` gives
/// `(0.0, 0.0)` (the limit of Wk at infinite frequency).
pub fn wk_response(f_hz: f64) -> (f64, f64) {
    if !f_hz.is_finite() {
        return (0.0, 0.0);
    }
    let s = Complex64::new(0.0, 2.0 * std::f64::consts::PI * f_hz);
    let h = wk_sections(|w| w)
        .iter()
        .fold(Complex64::new(1.0, 0.0), |acc, sec| acc * sec.eval(s));
    (h.re, h.im)
}

/// Magnitude `|Wk(j 2 pi f)|` of the analog Wk weighting (0 at DC and at infinite frequency,
/// about 1.05 at its 6 Hz peak).
pub fn wk_gain(f_hz: f64) -> f64 {
    let (re, im) = wk_response(f_hz);
    re.hypot(im)
}

/// Squared magnitude `|Wk(j 2 pi f)|^2` of the analog filter.
fn wk_gain_sq(f_hz: f64) -> f64 {
    let (re, im) = wk_response(f_hz);
    re * re + im * im
}

/// One digital biquad `(b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)` in transposed direct
/// form II.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    s1: f64,
    s2: f64,
}

impl Biquad {
    /// A section whose output is always 0 (used when the sample rate is invalid).
    const ZERO: Biquad = Biquad {
        b: [0.0; 3],
        a: [0.0; 2],
        s1: 0.0,
        s2: 0.0,
    };

    /// Bilinear transform `s = k (1 - z^-1) / (1 + z^-1)` (k = 2 fs) of an analog section.
    fn bilinear(sec: &AnalogSection, k: f64) -> Self {
        let k2 = k * k;
        let map = |c: &[f64; 3]| {
            [
                c[0] + c[1] * k + c[2] * k2,
                2.0 * (c[0] - c[2] * k2),
                c[0] - c[1] * k + c[2] * k2,
            ]
        };
        let n = map(&sec.num);
        let d = map(&sec.den);
        let a0 = d[0];
        Biquad {
            b: [n[0] / a0, n[1] / a0, n[2] / a0],
            a: [d[1] / a0, d[2] / a0],
            s1: 0.0,
            s2: 0.0,
        }
    }

    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.s1;
        self.s1 = self.b[1] * x - self.a[0] * y + self.s2;
        self.s2 = self.b[2] * x - self.a[1] * y;
        y
    }

    fn reset(&mut self) {
        self.s1 = 0.0;
        self.s2 = 0.0;
    }

    /// `H(z)` at `z^-1 = zi`.
    fn eval(&self, zi: Complex64) -> Complex64 {
        let num = self.b[0] + zi * (self.b[1] + zi * self.b[2]);
        let den = 1.0 + zi * (self.a[0] + zi * self.a[1]);
        num / den
    }
}

/// The discretised Wk weighting: a cascade of four biquads (Hh, Hl, Ht, Hs), each obtained by
/// the bilinear transform with its corner frequencies pre-warped (`w_d = 2 fs tan(w / (2 fs))`),
/// run in transposed direct form II. Fixed-size state, no allocation in [`WkFilter::step`],
/// deterministic.
///
/// `fs_hz` should be well above 2 f2 = 200 Hz (the bench logs at 1 kHz). A corner at or above
/// the Nyquist frequency cannot be pre-warped and is used un-warped (the filter stays stable,
/// the bilinear transform of a stable section being stable). A non-finite or non-positive
/// `fs_hz` gives a filter whose output is always 0.
#[derive(Debug, Clone, PartialEq)]
pub struct WkFilter {
    fs_hz: f64,
    sections: [Biquad; 4],
}

impl WkFilter {
    /// The Wk filter for the sample rate `fs_hz` (Hz), with zero initial state.
    pub fn new(fs_hz: f64) -> Self {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return WkFilter {
                fs_hz,
                sections: [Biquad::ZERO; 4],
            };
        }
        let k = 2.0 * fs_hz;
        let nyquist_w = std::f64::consts::PI * fs_hz;
        let warp = |w: f64| {
            if w < nyquist_w {
                k * (w / k).tan()
            } else {
                w
            }
        };
        let sections = wk_sections(warp).map(|sec| Biquad::bilinear(&sec, k));
        WkFilter { fs_hz, sections }
    }

    /// Sample rate (Hz) the filter was designed for.
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// Feeds one sample, returns one Wk-weighted sample.
    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        self.sections.iter_mut().fold(x, |v, sec| sec.step(v))
    }

    /// Clears the state (as if no sample had been fed).
    pub fn reset(&mut self) {
        self.sections.iter_mut().for_each(Biquad::reset);
    }

    /// Complex response `H(e^{j 2 pi f / fs})` of the digital cascade as `(re, im)`.
    pub fn response(&self, f_hz: f64) -> (f64, f64) {
        if !(f_hz.is_finite() && self.fs_hz.is_finite() && self.fs_hz > 0.0) {
            return (0.0, 0.0);
        }
        let zi = Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * f_hz / self.fs_hz);
        let h = self
            .sections
            .iter()
            .fold(Complex64::new(1.0, 0.0), |acc, sec| acc * sec.eval(zi));
        (h.re, h.im)
    }

    /// Magnitude `|H(e^{j 2 pi f / fs})|` of the digital cascade.
    pub fn gain(&self, f_hz: f64) -> f64 {
        let (re, im) = self.response(f_hz);
        re.hypot(im)
    }
}

/// The whole record `x` (sampled at `fs_hz`) filtered by a fresh [`WkFilter`] from its first
/// sample.
pub fn wk_filtered(x: &[f64], fs_hz: f64) -> Vec<f64> {
    let mut filt = WkFilter::new(fs_hz);
    x.iter().map(|&v| filt.step(v)).collect()
}

/// One-sided PSD of the whole record `x` sampled at `fs_hz`: `(frequencies, S)` with
/// `n / 2 + 1` bins at `k fs / n`. One rectangular-window periodogram by FFT (any length), mean
/// not removed, scaled so that `sum(S) * df == mean(x^2)` with `df = fs / n` (Parseval): the DC
/// bin and, for even n, the Nyquist bin are counted once, the others twice.
///
/// Empty `x` or a non-finite / non-positive `fs_hz` gives two empty vectors.
pub fn one_sided_psd(x: &[f64], fs_hz: f64) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    if n == 0 || !(fs_hz.is_finite() && fs_hz > 0.0) {
        return (Vec::new(), Vec::new());
    }
    let mut buf: Vec<Complex64> = x.iter().map(|&v| Complex64::new(v, 0.0)).collect();
    crate::fft::forward(&mut buf);
    let nbins = n / 2 + 1;
    let df = fs_hz / n as f64;
    let scale = 1.0 / (n as f64 * fs_hz);
    let freqs = (0..nbins).map(|k| k as f64 * df).collect();
    let psd = buf[..nbins]
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let once = k == 0 || 2 * k == n; // DC, and Nyquist for even n
            let weight = if once { 1.0 } else { 2.0 };
            weight * c.norm_sqr() * scale
        })
        .collect();
    (freqs, psd)
}

/// Wk-weighted RMS by the PSD method (a): `a_w^2 = sum over f >= 0 of |Wk(f)|^2 S(f) df`, with
/// `S` the [`one_sided_psd`] of the whole record and `Wk` the analog weighting. The mean does
/// not matter (Wk(0) = 0). Returns 0.0 for empty input or an invalid `fs_hz`.
pub fn wk_rms_psd(x: &[f64], fs_hz: f64) -> f64 {
    let (freqs, psd) = one_sided_psd(x, fs_hz);
    if freqs.is_empty() {
        return 0.0;
    }
    let df = fs_hz / x.len() as f64;
    let ms: f64 = freqs
        .iter()
        .zip(&psd)
        .map(|(&f, &s)| wk_gain_sq(f) * s)
        .sum::<f64>()
        * df;
    ms.max(0.0).sqrt()
}

/// Wk-weighted RMS by the time-domain method (b): `full_record` (sampled at `fs_hz`) is filtered
/// by a fresh [`WkFilter`] from its first sample, and the RMS is taken over
/// `full_record[active_start..]`. Returns 0.0 when that window is empty.
pub fn wk_rms_time(full_record: &[f64], active_start: usize, fs_hz: f64) -> f64 {
    if active_start >= full_record.len() {
        return 0.0;
    }
    let mut filt = WkFilter::new(fs_hz);
    let mut sum_sq = 0.0;
    for (i, &v) in full_record.iter().enumerate() {
        let y = filt.step(v);
        if i >= active_start {
            sum_sq += y * y;
        }
    }
    (sum_sq / (full_record.len() - active_start) as f64).sqrt()
}

/// The shortest window the PSD method scores, in 1 kHz ticks: the periodogram of a window of
/// T seconds has its bins at k / T, and its first non-zero bin must lie below Wk's upward step
/// (f5 = 2.37 Hz), so that both of Wk's levels (about 0.5 below f5, 1 above f6) are sampled:
/// T >= 1 / f5 = 0.422 s. A shorter window puts every bin but DC (where Wk is 0) into the
/// step or beyond it, and the PSD's a_w is then no measure of the ride (two ticks gave
/// 6.7e-6 m/s^2 for a ride of 0.27).
pub const MIN_SCORED_TICKS: u64 = 422;

/// The largest relative gain error of the digital Wk (bilinear, pre-warped, at 1 kHz) against
/// the analog Wk over ISO 2631-1's band for comfort, 0.5 to 80 Hz (`WkFilter::gain` against
/// [`wk_gain`]; pinned by a test). It bounds the part of the two methods' difference that is
/// the filters' own.
pub const WK_DIGITAL_GAIN_ERR: f64 = 0.0139;

/// The memory of the digital Wk: the energy centroid sum(m h_m^2) / sum(h_m^2) of its impulse
/// response, in seconds (pinned by a test). For an input of stationary power the energy of
/// the filter's free response at a window's start (what it carries from before the window, or
/// what the periodogram's circular extension wraps in from the window's end) is this many
/// seconds' worth of the output's power.
pub const WK_MEMORY_S: f64 = 0.0163;

/// The margin on the window's part of the bound: the edge energy is a random quantity whose
/// expectation [`WK_MEMORY_S`] gives; this many times its root bounds what a run shows.
pub const AW_EDGE_MARGIN: f64 = 3.0;

/// The relative difference |a_psd - a_time| / max(a_psd, a_time) that the two a_w methods'
/// differences explain over a window of `n` ticks (docs/model.md section 8):
///
/// * the weighting: the PSD method weighs by the analog Wk, the time method filters by the
///   digital one; their gains differ by at most [`WK_DIGITAL_GAIN_ERR`] in the band;
/// * the window: the periodogram sees the window as periodic (a circular filtering), the time
///   filter sees the run from tick 0 (a linear one). The two outputs differ only by the
///   filter's free responses at the window's start, whose energy is about 2 M (M =
///   [`WK_MEMORY_S`]) seconds of the output's power; by the triangle inequality the RMS
///   differ by at most its root over the window's T: sqrt(2 M / T), taken [`AW_EDGE_MARGIN`]
///   times.
///
/// So tol(T) = WK_DIGITAL_GAIN_ERR + AW_EDGE_MARGIN sqrt(2 M / T): 0.30 at 10 s, 0.88 at 0.5 s
/// (a window near the shortest is a coarse check; a factor of 40,000 is caught at any length).
pub fn aw_methods_tolerance(n: usize) -> f64 {
    let t = n.max(1) as f64 / 1000.0;
    WK_DIGITAL_GAIN_ERR + AW_EDGE_MARGIN * (2.0 * WK_MEMORY_S / t).sqrt()
}

/// Root mean square of `x` (0.0 for empty input).
pub fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// Largest absolute value of `x` (0.0 for empty input; NaN samples are ignored).
pub fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m: f64, v| m.max(v.abs()))
}

/// The comfort "class" of a value that is not a number.
pub const NO_COMFORT_CLASS: &str = "none (not a number)";

/// Comfort class of thesis table 6.7 for the Wk-weighted RMS `aw` (m/s^2). The table's bands
/// overlap; this returns the label of the highest band whose lower bound `aw` reaches
/// (thresholds 0.315, 0.5, 0.8, 1.25, 2.0, see [`COMFORT_THRESHOLDS`]). Values below 0.315
/// and negative values give "Not uncomfortable"; a value that is not a number has no class
/// ([`NO_COMFORT_CLASS`]: a NaN ride is not a comfortable one).
pub fn comfort_class(aw: f64) -> &'static str {
    if aw.is_nan() {
        return NO_COMFORT_CLASS;
    }
    let class = COMFORT_THRESHOLDS.iter().filter(|&&t| aw >= t).count();
    COMFORT_LABELS[class]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    const FS: f64 = 1000.0;

    fn normal_record(seed: u64, n: usize) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| Distribution::<f64>::sample(&StandardNormal, &mut rng))
            .collect()
    }

    /// Seeded white noise through a second-order resonance (f0, damping zeta, unit DC gain),
    /// discretised by the bilinear transform: a body-acceleration-like record.
    fn resonant_record(seed: u64, n: usize, f0: f64, zeta: f64, fs: f64) -> Vec<f64> {
        let w0 = 2.0 * std::f64::consts::PI * f0;
        let sec = AnalogSection {
            num: [1.0, 0.0, 0.0],
            den: [1.0, 2.0 * zeta / w0, 1.0 / (w0 * w0)],
        };
        let mut bq = Biquad::bilinear(&sec, 2.0 * fs);
        normal_record(seed, n)
            .into_iter()
            .map(|u| bq.step(u))
            .collect()
    }

    fn rel_err(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// Test 1. The ISO 2631-1 table values have three significant digits, so their rounding
    /// error is at most 0.0005 / 0.186 = 0.27 % (at 63 Hz); the tolerance is 0.5 % relative.
    /// (Measured: the worst deviation is 0.1 %, at 1 Hz.)
    #[test]
    fn wk_gain_matches_iso_table() {
        let table = [
            (0.5, 0.418),
            (1.0, 0.482),
            (2.0, 0.531),
            (4.0, 0.967),
            (6.3, 1.054),
            (10.0, 0.988),
            (31.5, 0.405),
            (63.0, 0.186),
        ];
        for (f, want) in table {
            let got = wk_gain(f);
            assert!(
                rel_err(got, want) < 0.005,
                "|Wk({f} Hz)| = {got}, table {want}"
            );
        }
        // wk_response and wk_gain agree; DC and infinity are 0.
        let (re, im) = wk_response(4.0);
        assert!((re.hypot(im) - wk_gain(4.0)).abs() < 1e-15);
        assert_eq!(wk_gain(0.0), 0.0);
        assert_eq!(wk_gain(f64::INFINITY), 0.0);
        assert_eq!(wk_gain(f64::NAN), 0.0);
    }

    /// Test 2. The digital cascade at fs = 1 kHz follows the analog Wk within 1 % from 0.5 Hz
    /// to 50 Hz (200 log-spaced frequencies).
    #[test]
    fn digital_response_matches_analog() {
        let filt = WkFilter::new(FS);
        let n = 200;
        for i in 0..n {
            let f = 0.5 * 100f64.powf(i as f64 / (n - 1) as f64);
            let e = rel_err(filt.gain(f), wk_gain(f));
            assert!(
                e < 0.01,
                "digital {} vs analog {} at {f} Hz",
                filt.gain(f),
                wk_gain(f)
            );
        }
        // Below 10 Hz (where the comfort band lies) the match is much better than 1 %
        // (measured: < 1e-4; the worst, 0.5 %, is at 50 Hz).
        for f in [0.5, 1.0, 2.0, 4.0, 8.0, 10.0] {
            assert!(rel_err(filt.gain(f), wk_gain(f)) < 1e-3, "{f} Hz");
        }
    }

    /// Test 3. Parseval: sum(S) df equals the mean square to 1e-12 relative, for odd, even,
    /// prime and tiny lengths, with a non-zero mean (the mean is not removed).
    #[test]
    fn psd_parseval() {
        for (seed, n) in [
            (1u64, 1000usize),
            (2, 1001),
            (3, 997),
            (4, 1),
            (5, 2),
            (6, 3),
        ] {
            let x: Vec<f64> = normal_record(seed, n).iter().map(|v| v + 0.7).collect();
            let (f, s) = one_sided_psd(&x, FS);
            assert_eq!(f.len(), n / 2 + 1);
            assert_eq!(s.len(), n / 2 + 1);
            let df = FS / n as f64;
            assert!((f[f.len() - 1] - (n / 2) as f64 * df).abs() < 1e-9);
            let ms = x.iter().map(|v| v * v).sum::<f64>() / n as f64;
            let total: f64 = s.iter().sum::<f64>() * df;
            assert!(rel_err(total, ms) < 1e-12, "n = {n}: {total} vs {ms}");
        }
    }

    /// The DC bin and the Nyquist bin (even n) hold their power once.
    #[test]
    fn psd_dc_and_nyquist_bins() {
        let n = 64;
        let df = FS / n as f64;
        let dc = vec![3.0; n];
        let (_, s) = one_sided_psd(&dc, FS);
        assert!(rel_err(s[0] * df, 9.0) < 1e-12);
        assert!(s[1..].iter().all(|&v| v * df < 1e-20));

        let alt: Vec<f64> = (0..n)
            .map(|i| if i % 2 == 0 { 2.0 } else { -2.0 })
            .collect();
        let (f, s) = one_sided_psd(&alt, FS);
        assert!((f[n / 2] - FS / 2.0).abs() < 1e-9);
        assert!(rel_err(s[n / 2] * df, 4.0) < 1e-12);
        assert!(s[..n / 2].iter().all(|&v| v * df < 1e-20));

        // A bin-centred sine puts A^2/2 in its bin.
        let a = 1.5;
        let x: Vec<f64> = (0..n)
            .map(|i| a * (2.0 * std::f64::consts::PI * 5.0 * i as f64 / n as f64).sin())
            .collect();
        let (_, s) = one_sided_psd(&x, FS);
        assert!(rel_err(s[5] * df, a * a / 2.0) < 1e-12);
    }

    /// Test 4. 100 s at 1 kHz of seeded white noise through a 2 Hz resonance (damping 0.3): the
    /// PSD and the time-domain Wk RMS agree within 1 %.
    #[test]
    fn psd_and_time_methods_agree_on_long_run() {
        let n = 100_000;
        let x = resonant_record(42, n, 2.0, 0.3, FS);
        let a = wk_rms_psd(&x, FS);
        let b = wk_rms_time(&x, 0, FS);
        assert!(a > 0.01, "{a}");
        assert!(rel_err(b, a) < 0.01, "psd {a} vs time {b}");
        // A small active_start (0.5 s) does not change that.
        let c = wk_rms_time(&x, 500, FS);
        assert!(rel_err(c, a) < 0.01, "psd {a} vs time {c}");
        // And a resonance nearer the Wk peak.
        let y = resonant_record(7, n, 5.0, 0.2, FS);
        let a = wk_rms_psd(&y, FS);
        let b = wk_rms_time(&y, 0, FS);
        assert!(rel_err(b, a) < 0.01, "psd {a} vs time {b}");
    }

    /// Test 5. A 4 Hz sine of amplitude A gives 0.967 A / sqrt(2) by both methods (1 %). The
    /// record is 10 s (40 whole periods, so the PSD has no leakage); the time-domain RMS skips
    /// the first 5 s (the 0.4 Hz high-pass transient) and covers 20 whole periods.
    #[test]
    fn sine_at_4hz() {
        let amp = 2.5;
        let n = 10_000;
        let x: Vec<f64> = (0..n)
            .map(|i| amp * (2.0 * std::f64::consts::PI * 4.0 * i as f64 / FS).sin())
            .collect();
        let want = 0.967 * amp / std::f64::consts::SQRT_2;
        let a = wk_rms_psd(&x, FS);
        let b = wk_rms_time(&x, 5_000, FS);
        assert!(rel_err(a, want) < 0.01, "psd {a} vs {want}");
        assert!(rel_err(b, want) < 0.01, "time {b} vs {want}");
        assert!(rel_err(rms(&x), amp / std::f64::consts::SQRT_2) < 1e-9);
        // The crest falls between samples (i = 62.5): cos(2 pi 0.002) = 1 - 8e-5.
        assert!(rel_err(max_abs(&x), amp) < 1e-4);
    }

    /// The constants of `aw_methods_tolerance`, recomputed from the filters.
    #[test]
    fn the_tolerance_constants_are_the_filters() {
        let f = WkFilter::new(FS);
        let mut worst = 0.0f64;
        let mut fr = 0.5;
        while fr <= 80.0 {
            worst = worst.max((f.gain(fr) / wk_gain(fr) - 1.0).abs());
            fr *= 1.001;
        }
        let mut f2 = WkFilter::new(FS);
        let (mut e, mut me) = (0.0, 0.0);
        for m in 0..60_000 {
            let y = f2.step(if m == 0 { 1.0 } else { 0.0 });
            e += y * y;
            me += m as f64 * y * y;
        }
        let memory = me / e / FS;
        eprintln!("digital gain error {worst:.6}, memory {memory:.6} s");
        assert!(
            worst <= WK_DIGITAL_GAIN_ERR && worst > WK_DIGITAL_GAIN_ERR - 0.001,
            "{worst}"
        );
        assert!((memory - WK_MEMORY_S).abs() < 0.001, "{memory}");
        assert_eq!(MIN_SCORED_TICKS, (FS / WK_F5_HZ).ceil() as u64);
    }

    /// Test 6. Comfort class boundaries (each threshold belongs to the class it opens).
    #[test]
    fn comfort_class_boundaries() {
        let cases = [
            (0.0, "Not uncomfortable"),
            (0.314_999, "Not uncomfortable"),
            (0.315, "A little uncomfortable"),
            (0.499_999, "A little uncomfortable"),
            (0.5, "Fairly uncomfortable"),
            (0.799_999, "Fairly uncomfortable"),
            (0.8, "Uncomfortable"),
            (1.249_999, "Uncomfortable"),
            (1.25, "Very uncomfortable"),
            (1.999_999, "Very uncomfortable"),
            (2.0, "Extremely uncomfortable"),
            (100.0, "Extremely uncomfortable"),
            (f64::INFINITY, "Extremely uncomfortable"),
            (-1.0, "Not uncomfortable"),
            (f64::NAN, NO_COMFORT_CLASS),
        ];
        for (aw, want) in cases {
            assert_eq!(comfort_class(aw), want, "a_w = {aw}");
        }
    }

    /// Empty input: finite results, no panic.
    #[test]
    fn empty_input() {
        let (f, s) = one_sided_psd(&[], FS);
        assert!(f.is_empty() && s.is_empty());
        assert_eq!(wk_rms_psd(&[], FS), 0.0);
        assert_eq!(wk_rms_time(&[], 0, FS), 0.0);
        assert_eq!(wk_rms_time(&[1.0, 2.0], 2, FS), 0.0);
        assert_eq!(wk_rms_time(&[1.0, 2.0], usize::MAX, FS), 0.0);
        assert_eq!(rms(&[]), 0.0);
        assert_eq!(max_abs(&[]), 0.0);
        assert!(wk_filtered(&[], FS).is_empty());
        // Invalid sample rates do not panic either.
        for fs in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(one_sided_psd(&[1.0, 2.0], fs).0.is_empty());
            assert_eq!(wk_rms_psd(&[1.0, 2.0], fs), 0.0);
            assert_eq!(wk_rms_time(&[1.0, 2.0], 0, fs), 0.0);
            assert_eq!(WkFilter::new(fs).gain(4.0), 0.0);
        }
        // A low sample rate (corners above Nyquist are left un-warped) stays finite and stable.
        let y = wk_filtered(&normal_record(9, 10_000), 150.0);
        assert!(y.iter().all(|v| v.is_finite() && v.abs() < 100.0));
    }

    /// The filter is deterministic, and reset restores the initial state.
    #[test]
    fn filter_deterministic_and_reset() {
        let x = normal_record(11, 5_000);
        let mut f1 = WkFilter::new(FS);
        let first: Vec<f64> = x.iter().map(|&v| f1.step(v)).collect();
        assert_ne!(f1, WkFilter::new(FS));
        f1.reset();
        assert_eq!(f1, WkFilter::new(FS));
        let again: Vec<f64> = x.iter().map(|&v| f1.step(v)).collect();
        assert_eq!(first, again);
        assert_eq!(first, wk_filtered(&x, FS));
        assert_eq!(f1.fs_hz(), FS);
        // The impulse response decays (stable cascade).
        let mut f2 = WkFilter::new(FS);
        let mut tail = 0.0f64;
        for i in 0..60_000 {
            let y = f2.step(if i == 0 { 1.0 } else { 0.0 });
            if i >= 50_000 {
                tail = tail.max(y.abs());
            }
        }
        assert!(tail < 1e-9, "{tail}");
    }
}
