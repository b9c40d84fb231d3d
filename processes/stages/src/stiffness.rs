//! Whether the plant's 0.1 ms RK4 step can integrate a car and a road at all: the stiffest
//! eigenvalue of the plant linearised at its static equilibrium against RK4's stability bound.
//! Classical RK4 is stable for |lambda h| up to about 2.78 on the negative real axis (2.83 on
//! the imaginary one); a scenario beyond that (a unsprung mass of a gram, a stiffness of 1e300,
//! a road filter of 1e10 /m at 20 m/s) diverges within a few ticks, so it is refused up front.

use crate::params::{CarParams, PLANT_SUBSTEPS, TAU};
use nalgebra::linalg::Schur;
use nalgebra::Matrix4;

/// Iterations of the Schur decomposition before it is taken as not converged (a 4x4 takes a
/// few tens).
const SCHUR_MAX_ITERATIONS: usize = 10_000;

/// RK4's stability bound on |lambda h| (the negative real axis, the tighter one).
pub const RK4_STABILITY_LIMIT: f64 = 2.78;

/// The plant's sub-step, s.
pub fn rk4_step() -> f64 {
    TAU / PLANT_SUBSTEPS as f64
}

/// The steepest slope of the damper force, N s/m: cbar + dcs (atan(1000 v) + 1000 v / (1 +
/// (1000 v)^2)) is below cbar + dcs (pi/2 + 1/2) for every v.
fn damper_slope_max(car: &CarParams) -> f64 {
    car.cbar + car.dcs * (std::f64::consts::FRAC_PI_2 + 0.5)
}

/// The largest |lambda| (1/s) of the plant's states linearised at the static equilibrium (the
/// spring's slope at `ds0`, the damper's steepest slope) and of the road filter (`alpha_v`, 1/s).
/// NaN when the parameters give no finite linearisation.
pub fn stiffest_eigenvalue(car: &CarParams, ds0: f64, alpha_v: f64) -> f64 {
    let ms = car.ms(ds0);
    let ks = car.fs_prime(ds0);
    let c = damper_slope_max(car);
    let mu = car.mu;
    // d/dt [x1, x2, x3, x4] (docs/model.md section 2); the road state zr adds -alpha_v.
    #[rustfmt::skip]
    let j = Matrix4::new(
        0.0,      0.0,      -1.0,    0.0,
        0.0,      0.0,      1.0,     -1.0,
        car.kt / mu, -ks / mu, -c / mu, c / mu,
        0.0,      ks / ms,  c / ms,  -c / ms,
    );
    if !j.iter().all(|v| v.is_finite()) || !alpha_v.is_finite() {
        return f64::NAN;
    }
    // A bounded Schur iteration (the unbounded one of `complex_eigenvalues` may not end on
    // absurd entries): no convergence gives NaN, which no check passes.
    let Some(schur) = Schur::try_new(j, f64::EPSILON, SCHUR_MAX_ITERATIONS) else {
        return f64::NAN;
    };
    let car_max = schur
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, nan_max);
    nan_max(car_max, alpha_v.abs())
}

/// The larger of two, NaN when either is (`f64::max` drops a NaN).
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// |lambda h| of the stiffest eigenvalue with the plant's step.
pub fn stiffness_ratio(car: &CarParams, ds0: f64, alpha_v: f64) -> f64 {
    stiffest_eigenvalue(car, ds0, alpha_v) * rk4_step()
}

/// Whether RK4 at the plant's step integrates this car and road stably.
pub fn integrable(car: &CarParams, ds0: f64, alpha_v: f64) -> bool {
    let r = stiffness_ratio(car, ds0, alpha_v);
    r.is_finite() && r <= RK4_STABILITY_LIMIT
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::DS0_UNLOADED;

    #[test]
    fn the_reference_car_is_far_inside_the_bound_and_absurd_ones_are_outside() {
        let car = CarParams::default();
        let r = stiffness_ratio(&car, DS0_UNLOADED, 0.1101 * 20.0);
        assert!(r > 0.0 && r < 0.05, "{r}");
        let light = CarParams { mu: 1e-3, ..car };
        assert!(!integrable(&light, DS0_UNLOADED, 2.2));
        assert!(!integrable(&car, DS0_UNLOADED, 0.1101 * 1e6));
        assert!(!integrable(&car, DS0_UNLOADED, 1e10 * 20.0));
        let stiff = CarParams { k1s: 1e300, ..car };
        assert!(!integrable(&stiff, DS0_UNLOADED, 2.2));
    }

    /// The bound is RK4's: its amplification factor on the real axis is within 1 at -2.78 and
    /// beyond 1 at -2.79.
    #[test]
    fn the_limit_is_rk4_s_real_axis_bound() {
        let step = |z: f64| 1.0 + z + z * z / 2.0 + z * z * z / 6.0 + z.powi(4) / 24.0;
        assert!(step(-RK4_STABILITY_LIMIT).abs() <= 1.0);
        assert!(step(-2.79).abs() > 1.0);
    }
}
