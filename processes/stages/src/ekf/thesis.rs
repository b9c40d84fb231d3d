//! The thesis's two EKFs (docs/model.md sections 5-6): the 5-state EKF of d_s0 in the passive
//! phase and the 4-state EKF of the active phase, both with the Euler prediction x + tau f(x).
//! `estimator.kind = "thesis"`, bit for bit as before the kinds existed.

use super::stop::Stopper;
use super::{end_phase, EkfStart, EstimatorConfig};
use crate::params::{CarParams, TAU};
use crate::types::{Ds0Stop, Estimate, Measurement, Tick};
use nalgebra::{SMatrix, SVector, Vector2};

/// The model shared by both EKFs: accelerations and their partial derivatives.
#[derive(Debug, Clone, Copy)]
struct Model {
    car: CarParams,
}

/// Accelerations and Jacobian rows at a state.
struct Accels {
    a3: f64,
    a4: f64,
    /// d a3 / d (x1, x2, x3, x4, ds0) and d a4 / d (...).
    da3: [f64; 5],
    da4: [f64; 5],
}

impl Model {
    fn accels(&self, x: [f64; 4], ds0: f64, ms: f64, dms: f64, fa: f64) -> Accels {
        let c = &self.car;
        let [x1, x2, x3, x4] = x;
        let v = x4 - x3;
        let s = c.susp_force(ds0, x2, v);
        let ds_dx2 = -c.fs_prime(ds0 - x2);
        let dfd = c.fd_prime(v);
        let ds_dds0 = c.fs_prime(ds0 - x2) - c.fs_prime(ds0);
        let mu = c.mu;
        let n4 = -s + fa;
        let a3 = (c.kt * x1 + s - fa) / mu;
        let a4 = n4 / ms;
        Accels {
            a3,
            a4,
            da3: [c.kt / mu, ds_dx2 / mu, -dfd / mu, dfd / mu, ds_dds0 / mu],
            da4: [
                0.0,
                -ds_dx2 / ms,
                dfd / ms,
                -dfd / ms,
                (-ds_dds0 * ms - n4 * dms) / (ms * ms),
            ],
        }
    }
}

/// One EKF iteration (docs/model.md sections 5-6): optional prediction from the previous posterior, then
/// the update with measurement y. `fj` gives f(x) and df/dx; `hj` gives h(x) and dh/dx.
#[allow(clippy::too_many_arguments)]
fn ekf_iteration<const N: usize>(
    x: &mut SVector<f64, N>,
    p: &mut SMatrix<f64, N, N>,
    predict: bool,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, 2, 2>,
    y: Vector2<f64>,
    fj: impl Fn(&SVector<f64, N>) -> (SVector<f64, N>, SMatrix<f64, N, N>),
    hj: impl Fn(&SVector<f64, N>) -> (Vector2<f64>, SMatrix<f64, 2, N>),
) {
    if predict {
        let (f, jac) = fj(x);
        let fm = SMatrix::<f64, N, N>::identity() + jac * TAU;
        *x += f * TAU;
        *p = fm * *p * fm.transpose() + q;
    }
    let (h, hm) = hj(x);
    let s = hm * *p * hm.transpose() + r;
    let Some(s_inv) = s.try_inverse() else {
        return; // a singular innovation covariance: skip the update (cannot happen with R > 0)
    };
    let k = *p * hm.transpose() * s_inv;
    *x += k * (y - h);
    *p -= k * hm * *p;
}

/// The thesis's estimator. Input of tick k: measurement k (with Fa_{k-1}); output: estimate k.
#[derive(Debug, Clone)]
pub(super) struct ThesisEstimator {
    cfg: EstimatorConfig,
    model: Model,
    r: SMatrix<f64, 2, 2>,
    // d_s0 phase
    in_phase: bool,
    x5: SVector<f64, 5>,
    p5: SMatrix<f64, 5, 5>,
    q5m: SMatrix<f64, 5, 5>,
    stop: Stopper,
    // active phase
    ds0_used: f64,
    ms_hat: f64,
    x4: SVector<f64, 4>,
    p4: SMatrix<f64, 4, 4>,
    q4m: SMatrix<f64, 4, 4>,
    /// The next active iteration starts from a prior (no prediction).
    fresh: bool,
    how: Ds0Stop,
}

impl ThesisEstimator {
    pub(super) fn new(cfg: EstimatorConfig) -> Self {
        let sc = cfg.noise_form.scale();
        let mut q5m = SMatrix::<f64, 5, 5>::zeros();
        q5m[(0, 0)] = sc * cfg.q1;
        q5m[(4, 4)] = sc * cfg.q5;
        let mut q4m = SMatrix::<f64, 4, 4>::zeros();
        q4m[(0, 0)] = sc * cfg.q1;
        let mut x5 = SVector::<f64, 5>::zeros();
        x5[4] = cfg.x5_0;
        let ds0_used = cfg.assumed_ds0;
        ThesisEstimator {
            model: Model { car: cfg.car },
            r: SMatrix::<f64, 2, 2>::new(cfg.r1, 0.0, 0.0, cfg.r2),
            in_phase: cfg.ds0_phase,
            x5,
            p5: SMatrix::<f64, 5, 5>::identity() * cfg.p0,
            q5m,
            stop: cfg.stopper(),
            ds0_used,
            ms_hat: cfg.car.ms(ds0_used),
            x4: SVector::zeros(),
            p4: SMatrix::<f64, 4, 4>::identity() * cfg.p0,
            q4m,
            fresh: true,
            how: if cfg.ds0_phase {
                Ds0Stop::Running
            } else {
                Ds0Stop::Fixed
            },
            cfg,
        }
    }

    /// Estimate k from measurement k: the d_s0 phase's EKF, then the active phase's.
    pub(super) fn step(&mut self, k: Tick, m: &Measurement) -> Estimate {
        if self.in_phase {
            self.step_phase(k, m)
        } else {
            self.step_active(m)
        }
    }

    fn step_phase(&mut self, k: Tick, m: &Measurement) -> Estimate {
        let model = self.model;
        let fa = m.fa_applied;
        let fj = |x: &SVector<f64, 5>| {
            let ms = model.car.ms(x[4]);
            let a = model.accels(
                [x[0], x[1], x[2], x[3]],
                x[4],
                ms,
                model.car.ms_prime(x[4]),
                fa,
            );
            let f = SVector::<f64, 5>::from([-x[2], x[2] - x[3], a.a3, a.a4, 0.0]);
            let mut j = SMatrix::<f64, 5, 5>::zeros();
            j[(0, 2)] = -1.0;
            j[(1, 2)] = 1.0;
            j[(1, 3)] = -1.0;
            for c in 0..5 {
                j[(2, c)] = a.da3[c];
                j[(3, c)] = a.da4[c];
            }
            (f, j)
        };
        let hj = |x: &SVector<f64, 5>| {
            let ms = model.car.ms(x[4]);
            let a = model.accels(
                [x[0], x[1], x[2], x[3]],
                x[4],
                ms,
                model.car.ms_prime(x[4]),
                fa,
            );
            let mut h = SMatrix::<f64, 2, 5>::zeros();
            for c in 0..5 {
                h[(0, c)] = a.da3[c];
                h[(1, c)] = a.da4[c];
            }
            (Vector2::new(a.a3, a.a4), h)
        };
        let y = Vector2::new(m.acc_u, m.acc_s);
        ekf_iteration(
            &mut self.x5,
            &mut self.p5,
            k > 0,
            &self.q5m,
            &self.r,
            y,
            fj,
            hj,
        );
        let ds0 = self.x5[4];
        let p55 = self.p5[(4, 4)];
        let fired = self.stop.push(ds0, p55);
        let mut stop = Ds0Stop::Running;
        if fired || k + 1 >= self.cfg.max_ticks {
            (stop, self.ds0_used) = end_phase(&self.cfg, ds0, fired);
            self.ms_hat = self.cfg.car.ms(self.ds0_used);
            self.how = stop;
            self.in_phase = false;
            match self.cfg.start {
                EkfStart::Handover => {
                    self.x4 =
                        SVector::<f64, 4>::from([self.x5[0], self.x5[1], self.x5[2], self.x5[3]]);
                    self.p4 = self.p5.fixed_view::<4, 4>(0, 0).into_owned();
                    self.fresh = false;
                }
                EkfStart::Reset => {
                    self.x4 = SVector::zeros();
                    self.p4 = SMatrix::<f64, 4, 4>::identity() * self.cfg.p0;
                    self.fresh = true;
                }
            }
        }
        let x = &self.x5;
        Estimate {
            x1: x[0],
            x2: x[1],
            x3: x[2],
            x4: x[3],
            ds0,
            p55,
            window_std: self.stop.window_std(),
            active: 0,
            stop: stop as u32,
        }
    }

    fn step_active(&mut self, m: &Measurement) -> Estimate {
        let model = self.model;
        let fa = m.fa_applied;
        let (ds0, ms) = (self.ds0_used, self.ms_hat);
        let fj = |x: &SVector<f64, 4>| {
            let a = model.accels([x[0], x[1], x[2], x[3]], ds0, ms, 0.0, fa);
            let f = SVector::<f64, 4>::from([-x[2], x[2] - x[3], a.a3, a.a4]);
            let mut j = SMatrix::<f64, 4, 4>::zeros();
            j[(0, 2)] = -1.0;
            j[(1, 2)] = 1.0;
            j[(1, 3)] = -1.0;
            for c in 0..4 {
                j[(2, c)] = a.da3[c];
                j[(3, c)] = a.da4[c];
            }
            (f, j)
        };
        let hj = |x: &SVector<f64, 4>| {
            let a = model.accels([x[0], x[1], x[2], x[3]], ds0, ms, 0.0, fa);
            let mut h = SMatrix::<f64, 2, 4>::zeros();
            for c in 0..4 {
                h[(0, c)] = a.da3[c];
                h[(1, c)] = a.da4[c];
            }
            (Vector2::new(a.a3, a.a4), h)
        };
        let y = Vector2::new(m.acc_u, m.acc_s);
        let predict = !self.fresh;
        self.fresh = false;
        ekf_iteration(
            &mut self.x4,
            &mut self.p4,
            predict,
            &self.q4m,
            &self.r,
            y,
            fj,
            hj,
        );
        let x = &self.x4;
        Estimate {
            x1: x[0],
            x2: x[1],
            x3: x[2],
            x4: x[3],
            ds0,
            p55: 0.0,
            window_std: -1.0,
            active: 1,
            stop: self.how as u32,
        }
    }
}
