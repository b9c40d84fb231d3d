//! The road of docs/model.md section 3. Two forms of the random road of a class: the thesis's
//! (`RoadForm::Thesis`): zr' = -alpha V zr + w, with w Gaussian white noise held for 5 ms (200 Hz),
//! sigma_w = sqrt(2 alpha V sigma^2 (wN - w1)), sigma^2 = 4.5966 Gd(Omega0), the plant integrating
//! zr with its other states; and the standard's (`RoadForm::Iso8608`): a spectral profile made once
//! per run from the seed (`road_profile`). A measured profile (`RoadModel::Profile`) is walked like
//! the ISO one. This module owns the noise stream, the constants and what the plant is driven by.

use crate::road_profile::{iso8608_profile, ProfileRoad, ProfileTable};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Ticks (1 ms) per held noise value (200 Hz).
pub const TICKS_PER_W: u64 = 5;

pub use crate::road_class::RoadClass;

/// How the road is generated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoadModel {
    /// The shaped filter of docs/model.md section 3.
    Shaped,
    /// A flat road (w = 0): for tests and for the plant at rest.
    Flat,
    /// A measured profile from a file (`road.file`).
    Profile,
}

/// Which generator makes the random road of a class (`RoadModel::Shaped`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoadForm {
    /// The standard's PSD over its band: random-phase harmonics, one inverse FFT per run.
    Iso8608,
    /// The thesis's shaped noise (eq 6.7-6.13), bit for bit as before this form existed.
    Thesis,
}

/// Road parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadParams {
    pub class: RoadClass,
    /// Vehicle speed V, m/s.
    pub speed: f64,
    /// alpha, rad/m.
    pub alpha: f64,
    pub model: RoadModel,
    pub form: RoadForm,
}

impl RoadParams {
    /// alpha V, 1/s: the filter's pole.
    pub fn alpha_v(&self) -> f64 {
        self.alpha * self.speed
    }
    /// sigma^2 = 4.5966 Gd(Omega0), m^2.
    pub fn sigma2(&self) -> f64 {
        4.5966 * self.class.gd0()
    }
    /// Standard deviation of the held white noise, m/s.
    pub fn sigma_w(&self) -> f64 {
        if self.model == RoadModel::Flat {
            return 0.0;
        }
        let pi = std::f64::consts::PI;
        let w1 = 0.022 * pi * self.speed;
        let wn = 5.66 * pi * self.speed;
        (2.0 * self.alpha_v() * self.sigma2() * (wn - w1)).sqrt()
    }
}

/// What drives the plant's road: the thesis's held noise (also the flat road: sigma_w = 0), or a
/// profile walked at the road's speed (the ISO 8608 road, a measured one).
///
/// The noise variant carries its generator's state inline (about 320 bytes): one `RoadSource`
/// lives in the plant for the whole run and is never moved on the hot path, so boxing it would
/// only add an indirection to every sample.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum RoadSource {
    Noise(RoadNoise),
    Profile(ProfileRoad),
}

impl RoadSource {
    /// The source a scenario's road asks for. `rng` is the road's own stream; `measured` is the
    /// table of a `RoadModel::Profile` road (required for that model, ignored otherwise).
    /// The ISO profile is generated here, once (start-up), never in a tick.
    pub fn new(
        params: &RoadParams,
        rng: ChaCha8Rng,
        measured: Option<Arc<ProfileTable>>,
    ) -> RoadSource {
        match (params.model, params.form) {
            (RoadModel::Profile, _) => {
                let table = measured.expect("a profile road comes with its table");
                RoadSource::Profile(ProfileRoad::new(table, params.speed))
            }
            (RoadModel::Shaped, RoadForm::Iso8608) => {
                let table = Arc::new(iso8608_profile(params.class, rng));
                RoadSource::Profile(ProfileRoad::new(table, params.speed))
            }
            _ => RoadSource::Noise(RoadNoise::new(params, rng)),
        }
    }
}

impl From<RoadNoise> for RoadSource {
    fn from(n: RoadNoise) -> Self {
        RoadSource::Noise(n)
    }
}

/// The road's noise source: a new held value every 5 ticks, from the road's own stream.
#[derive(Debug, Clone)]
pub struct RoadNoise {
    sigma_w: f64,
    rng: ChaCha8Rng,
}

impl RoadNoise {
    pub fn new(params: &RoadParams, rng: ChaCha8Rng) -> Self {
        RoadNoise {
            sigma_w: params.sigma_w(),
            rng,
        }
    }
    /// The next held value of w.
    pub fn next_w(&mut self) -> f64 {
        let n: f64 = StandardNormal.sample(&mut self.rng);
        self.sigma_w * n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_b_sigma_w_matches_spec() {
        let p = RoadParams {
            class: RoadClass::B,
            speed: 20.0,
            alpha: 0.1101,
            model: RoadModel::Shaped,
            form: RoadForm::Thesis,
        };
        assert!((p.sigma_w() - 0.1694).abs() < 1e-4, "{}", p.sigma_w());
        assert_eq!(RoadClass::A.gd0(), 1e-6);
        assert!((RoadClass::H.gd0() - 16384e-6).abs() < 1e-12);
    }
}
