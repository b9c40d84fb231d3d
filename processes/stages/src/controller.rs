//! The controller stage (docs/model.md section 7): passive, OSMC (sliding surface from the CARE design,
//! tanh law, de-linearisation, saturation), IOSMC (Chen et al. 2017, fixed G), and a linear
//! state feedback on the estimated states (a reference law that a controller written elsewhere,
//! e.g. `examples/python/linear.py`, can reproduce bit for bit).

use crate::design::{design_osmc, DesignError, OsmcDesign};
use crate::params::{CarParams, TAU};
use crate::types::{Command, Estimate, Stage, Tick};

/// OSMC settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OsmcParams {
    /// Reaching-law gain U, m/s^2.
    pub u: f64,
    /// Boundary-layer width eps of tanh(S / eps).
    pub eps: f64,
    /// Weights (d1, d2, d3) of Q = diag(d1, d2, 0, d3).
    pub delta: [f64; 3],
}

/// IOSMC settings (Table 6.6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IosmcParams {
    pub lambda_a: f64,
    pub a: f64,
    pub b: f64,
    pub g: [f64; 5],
}

/// Linear state feedback: Fa_raw = -(k1 x1 + k2 x2 + k3 x3 + k4 x4) on the estimated states,
/// summed left to right, then saturated (no feedback linearisation). `k = [0, 0, 0, c]` is the
/// skyhook damper Fa = -c x4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearParams {
    pub k: [f64; 4],
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    Passive,
    Osmc(OsmcParams),
    Iosmc(IosmcParams),
    Linear(LinearParams),
}

/// The controller stage. Input of tick k: estimate k; output: command k (Fa_k).
#[derive(Debug, Clone)]
pub struct Controller {
    car: CarParams,
    law: Law,
    fa_max: f64,
    /// The d_s0 the design and the de-linearisation use (taken from the first active estimate).
    ds0_hat: f64,
    ms_hat: f64,
    design: Option<OsmcDesign>,
    /// IOSMC's integrator state Uacc.
    uacc: f64,
}

impl Controller {
    pub fn new(car: CarParams, law: Law, fa_max: f64) -> Self {
        Controller {
            car,
            law,
            fa_max,
            ds0_hat: f64::NAN,
            ms_hat: f64::NAN,
            design: None,
            uacc: 0.0,
        }
    }

    /// The OSMC design in use (after the first active tick).
    pub fn design(&self) -> Option<&OsmcDesign> {
        self.design.as_ref()
    }

    /// Checks, before a run, that the law can be designed for a given d_s0 (a clear error at
    /// start-up rather than a silent passive run).
    pub fn check_design(&self, ds0: f64) -> Result<(), DesignError> {
        if let Law::Osmc(o) = self.law {
            design_osmc(&self.car, self.car.ms(ds0), o.delta)?;
        }
        Ok(())
    }

    /// Adopts the d_s0 of the estimator: ms_hat and, for OSMC, the sliding surface.
    fn adopt(&mut self, ds0: f64) {
        self.ds0_hat = ds0;
        self.ms_hat = self.car.ms(ds0);
        if let Law::Osmc(o) = self.law {
            self.design = design_osmc(&self.car, self.ms_hat, o.delta).ok();
        }
    }

    /// Feedback linearisation (eq 5.53): the force that gives the body the acceleration u.
    #[inline]
    fn delinearise(&self, u: f64, e: &Estimate) -> f64 {
        u * self.ms_hat + self.car.susp_force(self.ds0_hat, e.x2, e.x4 - e.x3)
    }
}

impl Stage for Controller {
    type Input = Estimate;
    type Output = Command;
    fn step(&mut self, _k: Tick, e: &Estimate) -> Command {
        if e.active == 0 {
            return Command::default();
        }
        if e.ds0.to_bits() != self.ds0_hat.to_bits() {
            self.adopt(e.ds0);
        }
        let (u, s, ex_abs) = match self.law {
            Law::Passive => {
                return Command {
                    active: 1,
                    ..Command::default()
                }
            }
            Law::Osmc(o) => {
                let Some(d) = &self.design else {
                    // The design failed for this d_s0 (reported by `check_design` before the
                    // run where possible): act passively and flag it with S = NaN.
                    return Command {
                        active: 1,
                        s: f64::NAN,
                        ..Command::default()
                    };
                };
                let x = [e.x1, e.x2, e.x3, e.x4];
                let s: f64 = (0..4).map(|i| d.c[i] * x[i]).sum();
                let ex: f64 = (0..4).map(|i| d.e[i] * x[i]).sum();
                (-o.u * (s / o.eps).tanh(), s, ex.abs())
            }
            Law::Linear(p) => {
                // The operations, in this order, are the contract with its ports to other
                // languages (examples/python/linear.py): four products, three additions left to
                // right, a negation, then `clamp` (NaN stays NaN, -0.0 stays -0.0).
                let fa_raw = -(p.k[0] * e.x1 + p.k[1] * e.x2 + p.k[2] * e.x3 + p.k[3] * e.x4);
                let fa = fa_raw.clamp(-self.fa_max, self.fa_max);
                return Command {
                    fa,
                    fa_raw,
                    active: 1,
                    saturated: u32::from(fa_raw.abs() > self.fa_max),
                    ..Command::default()
                };
            }
            Law::Iosmc(p) => {
                let xi = [-e.x1, -e.x2, e.x3, e.x4, self.uacc];
                let ua: f64 = (0..5).map(|i| p.g[i] * xi[i]).sum();
                self.uacc += TAU * (p.a * self.uacc + p.b * ua);
                (self.uacc, ua, 0.0)
            }
        };
        let fa_raw = self.delinearise(u, e);
        let fa = fa_raw.clamp(-self.fa_max, self.fa_max);
        Command {
            fa,
            fa_raw,
            u,
            s,
            ex_abs,
            active: 1,
            saturated: u32::from(fa_raw.abs() > self.fa_max),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est(active: u32, x: [f64; 4]) -> Estimate {
        Estimate {
            x1: x[0],
            x2: x[1],
            x3: x[2],
            x4: x[3],
            ds0: -0.15092,
            active,
            ..Estimate::default()
        }
    }

    #[test]
    fn linear_feedback_is_the_documented_sum_then_the_saturation() {
        let k = [1000.0, -2000.0, 300.0, 2500.0];
        let mut c = Controller::new(
            CarParams::default(),
            Law::Linear(LinearParams { k }),
            2100.0,
        );
        // Not active: no force, not active.
        assert_eq!(c.step(0, &est(0, [0.1, 0.2, 0.3, 0.4])), Command::default());
        let x = [0.001, -0.002, 0.05, -0.3];
        let cmd = c.step(1, &est(1, x));
        let raw = -(k[0] * x[0] + k[1] * x[1] + k[2] * x[2] + k[3] * x[3]);
        assert_eq!(cmd.fa_raw.to_bits(), raw.to_bits());
        assert_eq!(cmd.fa.to_bits(), raw.to_bits());
        assert_eq!((cmd.active, cmd.saturated, cmd.u, cmd.s), (1, 0, 0.0, 0.0));
        // Saturated both ways.
        let cmd = c.step(2, &est(1, [0.0, 0.0, 0.0, 1.0]));
        assert_eq!((cmd.fa, cmd.fa_raw, cmd.saturated), (-2100.0, -2500.0, 1));
        let cmd = c.step(3, &est(1, [0.0, 0.0, 0.0, -1.0]));
        assert_eq!((cmd.fa, cmd.fa_raw, cmd.saturated), (2100.0, 2500.0, 1));
        // A zero state gives -0.0 (the sign is part of the bits a port must reproduce).
        let cmd = c.step(4, &est(1, [0.0; 4]));
        assert_eq!(cmd.fa.to_bits(), (-0.0f64).to_bits());
    }
}
