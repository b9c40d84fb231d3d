//! The sensor-noise stage of docs/model.md section 4: the true accelerations plus independent Gaussian
//! noise of variances R1 (unsprung) and R2 (sprung), from the stage's own stream.

use crate::types::{Measurement, PlantSample, Stage, Tick};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

#[derive(Debug, Clone)]
pub struct Sensor {
    sd1: f64,
    sd2: f64,
    rng: ChaCha8Rng,
}

impl Sensor {
    pub fn new(r1: f64, r2: f64, rng: ChaCha8Rng) -> Self {
        Sensor {
            sd1: r1.sqrt(),
            sd2: r2.sqrt(),
            rng,
        }
    }
}

impl Stage for Sensor {
    type Input = PlantSample;
    type Output = Measurement;
    fn step(&mut self, _k: Tick, p: &PlantSample) -> Measurement {
        let n1: f64 = StandardNormal.sample(&mut self.rng);
        let n2: f64 = StandardNormal.sample(&mut self.rng);
        Measurement {
            acc_u: p.acc_u + self.sd1 * n1,
            acc_s: p.acc_s + self.sd2 * n2,
            fa_applied: p.fa_applied,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{stream, StreamId};

    #[test]
    fn noise_has_the_configured_variances() {
        let mut s = Sensor::new(0.1, 0.01, stream(7, StreamId::Sensor));
        let n = 200_000;
        let (mut s1, mut s2, mut c) = (0.0, 0.0, 0.0);
        for k in 0..n {
            let m = s.step(k, &PlantSample::default());
            s1 += m.acc_u * m.acc_u;
            s2 += m.acc_s * m.acc_s;
            c += m.acc_u * m.acc_s;
        }
        let nf = n as f64;
        // Sample variance of a Gaussian has relative sd sqrt(2/n) = 0.3 %: allow 5 sd.
        assert!((s1 / nf / 0.1 - 1.0).abs() < 0.016, "{}", s1 / nf);
        assert!((s2 / nf / 0.01 - 1.0).abs() < 0.016, "{}", s2 / nf);
        assert!((c / nf).abs() / (0.1f64 * 0.01).sqrt() < 0.012);
    }
}
