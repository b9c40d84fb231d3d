//! What an estimator may know of the road (docs/model.md section 5.1): its generator's statistics,
//! never its realisation. The road enters the filter's model as two states, zr and the road input
//! w (zr' = -alpha V zr + w, and x1' = zr' - x3), with w held over blocks of ticks and renewed at
//! each block's start by an AR(1) step. For the thesis form this is the generator itself; for the
//! ISO 8608 form a Gauss-Markov approximation of its band-limited white slope.

use crate::params::TAU;
use crate::road::{RoadForm, RoadModel, RoadParams, TICKS_PER_W};
use crate::road_profile::{ISO_N_HI, ISO_N_LO};
use crate::types::Tick;
use std::f64::consts::PI;

/// The road's statistics in the filter's form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadStats {
    /// alpha V of zr' = -alpha V zr + w, 1/s (0 on a profile road: zr' is then w itself).
    pub alpha_v: f64,
    /// w is held over `block` ticks; a block starts with the interval [t_{k-1}, t_k] when
    /// (k - 1) mod block = 0.
    pub block: u64,
    /// At a block's start w <- phi w + sqrt(1 - phi^2) sigma_w xi, xi standard normal.
    pub phi: f64,
    /// The stationary standard deviation of w, m/s.
    pub sigma_w: f64,
    /// The variance of zr at the start, m^2 (its stationary value; 0 where zr drives nothing).
    pub zr_var: f64,
}

impl RoadStats {
    /// The statistics of the road a scenario's plant is driven by.
    pub fn of(road: &RoadParams) -> RoadStats {
        match (road.model, road.form) {
            (RoadModel::Shaped, RoadForm::Iso8608) | (RoadModel::Profile, _) => iso8608(road),
            // The thesis form, and the flat road (the thesis's filter with sigma_w = 0).
            _ => thesis(road),
        }
    }

    /// Whether w takes a new value over [t_{k-1}, t_k] (tick 0 has no interval).
    #[inline]
    pub fn renews_w(&self, k: Tick) -> bool {
        k >= 1 && (k - 1).is_multiple_of(self.block)
    }
}

/// The thesis form exactly (docs/model.md section 3.1): w white, drawn every 5 ticks (phi = 0);
/// zr starts with the variance of the filter's stationary output sampled at the blocks.
fn thesis(road: &RoadParams) -> RoadStats {
    let (av, sigma_w) = (road.alpha_v(), road.sigma_w());
    let dt = TAU * TICKS_PER_W as f64;
    let a = (-av * dt).exp();
    let b = (1.0 - a) / av;
    RoadStats {
        alpha_v: av,
        block: TICKS_PER_W,
        phi: 0.0,
        sigma_w,
        zr_var: b * b * sigma_w * sigma_w / (1.0 - a * a),
    }
}

/// The ISO 8608 form (docs/model.md section 3.3) approximated. Its slope zr' is white over the
/// band [w1, w2] = 2 pi V [0.011, 2.83] rad/s with the one-sided density Gd(Omega0) V per rad/s,
/// so its variance is Gd(Omega0) V (w2 - w1). The filter holds w per tick (block 1) as an AR(1)
/// sequence with that variance and the same density at low frequency:
/// tau sigma^2 (1 + phi) / ((1 - phi) pi) = Gd(Omega0) V, i.e. (1 + phi)/(1 - phi) = pi / (tau (w2 - w1)).
/// A measured profile gets the statistics of its class at its speed.
fn iso8608(road: &RoadParams) -> RoadStats {
    let v = road.speed;
    let band = 2.0 * PI * v * (ISO_N_HI - ISO_N_LO);
    let c = PI / (TAU * band);
    RoadStats {
        alpha_v: 0.0,
        block: 1,
        phi: ((c - 1.0) / (c + 1.0)).max(0.0),
        sigma_w: (road.class.gd0() * v * band).sqrt(),
        zr_var: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::RoadClass;

    fn road(form: RoadForm, model: RoadModel) -> RoadParams {
        RoadParams {
            class: RoadClass::B,
            speed: 20.0,
            alpha: 0.1101,
            model,
            form,
        }
    }

    #[test]
    fn the_thesis_road_is_its_generator() {
        let r = road(RoadForm::Thesis, RoadModel::Shaped);
        let s = RoadStats::of(&r);
        assert_eq!((s.block, s.phi, s.sigma_w), (5, 0.0, r.sigma_w()));
        assert_eq!(s.alpha_v, r.alpha_v());
        // The plant draws w at ticks 1, 6, 11, ...
        let renew: Vec<u64> = (0..12).filter(|&k| s.renews_w(k)).collect();
        assert_eq!(renew, [1, 6, 11]);
        // zr's stationary sd for class B at 20 m/s: a few mm.
        assert!(
            (2e-3..6e-3).contains(&s.zr_var.sqrt()),
            "{}",
            s.zr_var.sqrt()
        );
        let flat = RoadStats::of(&road(RoadForm::Iso8608, RoadModel::Flat));
        assert_eq!((flat.sigma_w, flat.zr_var), (0.0, 0.0));
    }

    #[test]
    fn the_iso_road_has_its_class_variance_and_low_frequency_density() {
        let s = RoadStats::of(&road(RoadForm::Iso8608, RoadModel::Shaped));
        // Variance: Gd V (w2 - w1) = 4e-6 * 20 * 2 pi 20 (2.83 - 0.011).
        let var = 4e-6 * 20.0 * 2.0 * PI * 20.0 * (2.83 - 0.011);
        assert!((s.sigma_w * s.sigma_w / var - 1.0).abs() < 1e-12);
        let density = TAU * s.sigma_w.powi(2) * (1.0 + s.phi) / ((1.0 - s.phi) * PI);
        assert!((density / (4e-6 * 20.0) - 1.0).abs() < 1e-12);
        assert!((0.79..0.80).contains(&s.phi), "{}", s.phi);
        assert_eq!((s.alpha_v, s.block), (0.0, 1));
    }
}
