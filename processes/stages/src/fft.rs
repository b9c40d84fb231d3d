//! The FFTs of the stages (the ISO 8608 road's synthesis, the one-sided PSD of the metrics), in
//! rustfft's scalar code, so that their bits are the same on every x86_64 CPU.
//!
//! rustfft's `FftPlanner` chooses AVX, SSE or scalar code when it runs, from the CPU's features,
//! and its AVX code rounds differently: on a 2^18-point inverse FFT (the road's size) 220,402 of
//! the 262,144 outputs differed from the SSE and scalar ones (by at most 2.5e-16 of 0.44), while
//! SSE and scalar agreed bit for bit; the class B road of seed 1 had another digest
//! (road_profile's test). A road, and every run on it, was then the same bytes only between
//! machines of the same SIMD level, and a sweep split over a cluster of mixed CPUs would not merge
//! to the whole run's bytes. The scalar code is one path everywhere (Rust contracts no
//! multiply-add on its own). The bench makes one road per run and one PSD per scored signal:
//! planning and one 2^18-point inverse took 9.7 ms in scalar code against 8.8 ms with AVX (medians
//! of 21 alternations on the project's machine). And this crate compiles in less than half the
//! time without the AVX and SSE code (docs/ci.md).

use rustfft::num_complex::Complex64;
use rustfft::FftPlannerScalar;

/// `buf` replaced by its unnormalised forward DFT, X_k = sum_j x_j exp(-2 pi i j k / n).
pub fn forward(buf: &mut [Complex64]) {
    FftPlannerScalar::<f64>::new()
        .plan_fft_forward(buf.len())
        .process(buf);
}

/// `buf` replaced by its unnormalised inverse DFT, x_j = sum_k X_k exp(2 pi i j k / n).
pub fn inverse(buf: &mut [Complex64]) {
    FftPlannerScalar::<f64>::new()
        .plan_fft_inverse(buf.len())
        .process(buf);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_then_inverse_is_n_times_the_signal() {
        let x: Vec<Complex64> = (0..12)
            .map(|j| Complex64::new(j as f64 * 0.5 - 1.0, (j % 3) as f64))
            .collect();
        let mut y = x.clone();
        forward(&mut y);
        inverse(&mut y);
        for (a, b) in x.iter().zip(&y) {
            assert!((a * 12.0 - b).norm() < 1e-12, "{a} {b}");
        }
    }
}
