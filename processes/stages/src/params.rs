//! Physical parameters of the quarter car (docs/model.md section 1) and the spring/damper laws.

use serde::{Deserialize, Serialize};

/// Gravitational acceleration, m/s^2.
pub const G: f64 = 9.81;
/// Exchange / sensor / estimator / controller period, s.
pub const TAU: f64 = 1e-3;
/// Exchange period in integer nanoseconds.
pub const TAU_NS: u64 = 1_000_000;
/// Plant RK4 sub-steps per exchange period (0.1 ms each).
pub const PLANT_SUBSTEPS: u32 = 10;
/// Static deflections of the three load cases of Table 6.1, m.
pub const DS0_UNLOADED: f64 = -0.15092;
pub const DS0_HALF: f64 = -0.175;
pub const DS0_FULL: f64 = -0.2;

/// The quarter car's parameters. `Default` is docs/model.md section 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CarParams {
    /// Unsprung mass, kg.
    pub mu: f64,
    /// Linear spring coefficient, N/m.
    pub k1s: f64,
    /// Cubic spring coefficient, N/m^3 (0 for the linear-spring variant).
    pub k2s: f64,
    /// Smooth damper: cs(v) = dcs atan(1000 v) + cbar, N s/m.
    pub dcs: f64,
    pub cbar: f64,
    /// Tyre stiffness, N/m.
    pub kt: f64,
}

impl Default for CarParams {
    fn default() -> Self {
        CarParams {
            mu: 100.0,
            k1s: 80_000.0,
            k2s: 32_000.0,
            dcs: 775.0,
            cbar: 2800.0,
            kt: 405_000.0,
        }
    }
}

impl CarParams {
    /// Spring force Fs(d) = k1s d + k2s d^3 (d: compression from the unstressed length).
    #[inline]
    pub fn fs(&self, d: f64) -> f64 {
        self.k1s * d + self.k2s * d * d * d
    }
    /// dFs/dd.
    #[inline]
    pub fn fs_prime(&self, d: f64) -> f64 {
        self.k1s + 3.0 * self.k2s * d * d
    }
    /// Damper force Fd(v) = cs(v) v.
    #[inline]
    pub fn fd(&self, v: f64) -> f64 {
        (self.dcs * (1000.0 * v).atan() + self.cbar) * v
    }
    /// dFd/dv.
    #[inline]
    pub fn fd_prime(&self, v: f64) -> f64 {
        let a = 1000.0 * v;
        self.dcs * a.atan() + self.cbar + v * self.dcs * 1000.0 / (1.0 + a * a)
    }
    /// Sprung mass from the static deflection (eq 4.1): ms = -(k1s ds0 + k2s ds0^3) / g.
    #[inline]
    pub fn ms(&self, ds0: f64) -> f64 {
        -self.fs(ds0) / G
    }
    /// d ms / d ds0.
    #[inline]
    pub fn ms_prime(&self, ds0: f64) -> f64 {
        -self.fs_prime(ds0) / G
    }
    /// The suspension force acting on the body, spring and damper, measured from equilibrium:
    /// Fs(ds0 - x2) - Fs(ds0) + Fd(v). It pushes the wheel down and the body up with opposite
    /// signs (see the plant equations).
    #[inline]
    pub fn susp_force(&self, ds0: f64, x2: f64, v: f64) -> f64 {
        self.fs(ds0 - x2) - self.fs(ds0) + self.fd(v)
    }
}

/// Fixed-point iteration is not needed: ms(ds0) is explicit. The inverse (ds0 for a given ms)
/// is found by Newton's method on the monotone cubic; used to describe load cases by mass.
pub fn ds0_for_ms(p: &CarParams, ms: f64) -> f64 {
    let mut d = -ms * G / p.k1s;
    for _ in 0..60 {
        let f = p.ms(d) - ms;
        let df = p.ms_prime(d);
        let step = f / df;
        d -= step;
        if step.abs() < 1e-15 {
            break;
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ms_of_unloaded_ds0_matches_spec() {
        let p = CarParams::default();
        // docs/model.md section 1: ds0 = -0.15092 gives 1241.96 kg.
        assert!(
            (p.ms(DS0_UNLOADED) - 1241.96).abs() < 0.01,
            "{}",
            p.ms(DS0_UNLOADED)
        );
        let d = ds0_for_ms(&p, p.ms(DS0_FULL));
        assert!((d - DS0_FULL).abs() < 1e-12);
    }

    #[test]
    fn damper_derivative_matches_finite_difference() {
        let p = CarParams::default();
        for v in [-0.3, -0.01, -1e-4, 0.0, 2e-4, 0.05, 0.4] {
            let h = 1e-7;
            let fd = (p.fd(v + h) - p.fd(v - h)) / (2.0 * h);
            assert!(
                (fd - p.fd_prime(v)).abs() < 1e-3 * fd.abs().max(1.0),
                "v={v}"
            );
        }
    }
}
