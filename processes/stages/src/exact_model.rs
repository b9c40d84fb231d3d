//! The exact filter's model (docs/model.md section 5.1): the plant's own equations (section 2) with
//! d_s0 a state, the road's states zr and w driven by the road's statistics (`road_stats`), the
//! prediction integrated by classical RK4 with its exact tangent (the Jacobian of the RK4 map,
//! not of an Euler step), and the Kalman update with its log-likelihood increment. Shared by the
//! exact estimator (`ekf::exact`) and the maximum-likelihood fit (`ml`). The same model with the
//! thesis's Euler step (`ExactModel::with_euler`) measures what that discretisation alone costs
//! (docs/model.md section 5.4).

use crate::params::{CarParams, TAU};
use crate::road_stats::RoadStats;
use crate::types::{Measurement, Tick};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

/// States of the filter: x1..x4 (docs/model.md section 2), zr, w, d_s0.
pub const NX: usize = 7;
pub type State = SVector<f64, NX>;
pub type Cov = SMatrix<f64, NX, NX>;
/// Indices of zr, w and d_s0 in the state.
pub const ZR: usize = 4;
pub const W: usize = 5;
pub const D: usize = 6;

/// A filter's belief: the state's mean and covariance. A d_s0 held fixed has zero variance and
/// zero covariances, so no update moves it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Belief {
    pub x: State,
    pub p: Cov,
}

impl Belief {
    /// The prior at the start: the car at equilibrium with variance p0 on x1..x4, the road's
    /// stationary variances, d_s0 = `ds0` with variance `p_ds0` (0: fixed).
    pub fn prior(road: &RoadStats, p0: f64, ds0: f64, p_ds0: f64) -> Belief {
        let mut x = State::zeros();
        x[D] = ds0;
        let p = Cov::from_diagonal(&State::from([
            p0,
            p0,
            p0,
            p0,
            road.zr_var,
            road.sigma_w * road.sigma_w,
            p_ds0,
        ]));
        Belief { x, p }
    }

    /// Holds d_s0 at `ds0` from now on: its variance and covariances become 0.
    pub fn fix_ds0(&mut self, ds0: f64) {
        self.x[D] = ds0;
        self.p.row_mut(D).fill(0.0);
        self.p.column_mut(D).fill(0.0);
    }

    /// w's AR(1) renewal at a block's start: w <- phi w + sqrt(1 - phi^2) sigma_w xi.
    fn renew_w(&mut self, road: &RoadStats) {
        let phi = road.phi;
        self.x[W] *= phi;
        self.p.row_mut(W).scale_mut(phi);
        self.p.column_mut(W).scale_mut(phi);
        self.p[(W, W)] += (1.0 - phi * phi) * road.sigma_w * road.sigma_w;
    }
}

/// The accelerations at a state and their partial derivatives (the rows of x3', x4' in df/dx,
/// and dh/dx).
struct Accels {
    a3: f64,
    a4: f64,
    da3: [f64; NX],
    da4: [f64; NX],
}

/// How the prediction integrates the model over a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Classical RK4 sub-steps with their exact tangent (the exact filter).
    Rk4,
    /// One explicit Euler step x + tau f(x) with the tangent I + tau df/dx: the thesis's
    /// discretisation (eq 4.9-4.11) of the same equations.
    Euler,
}

/// The exact model: the car, the road's statistics, the sensor noise R, RK4 sub-steps per tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactModel {
    car: CarParams,
    road: RoadStats,
    r: Matrix2<f64>,
    substeps: u32,
    integrator: Integrator,
}

impl ExactModel {
    pub fn new(car: CarParams, road: RoadStats, r1: f64, r2: f64, substeps: u32) -> Self {
        ExactModel {
            car,
            road,
            r: Matrix2::new(r1, 0.0, 0.0, r2),
            substeps: substeps.max(1),
            integrator: Integrator::Rk4,
        }
    }

    /// The same equations predicted by one Euler step per tick, as the thesis's filters predict
    /// (docs/model.md section 5): everything else (the road's states, the update, the
    /// likelihood) is the exact model's.
    pub fn with_euler(self) -> Self {
        ExactModel {
            integrator: Integrator::Euler,
            substeps: 1,
            ..self
        }
    }

    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    pub fn road(&self) -> &RoadStats {
        &self.road
    }

    /// (x3', x4') and their partials, with Fa held (docs/model.md sections 2 and 5).
    fn accels(&self, x: &State, fa: f64) -> Accels {
        let c = &self.car;
        let (d, x2) = (x[D], x[1]);
        let v = x[3] - x[2];
        let s = c.susp_force(d, x2, v);
        let ms = c.ms(d);
        let ds_dx2 = -c.fs_prime(d - x2);
        let dfd = c.fd_prime(v);
        let ds_dd = c.fs_prime(d - x2) - c.fs_prime(d);
        let (mu, n4) = (c.mu, fa - s);
        Accels {
            a3: (c.kt * x[0] + s - fa) / mu,
            a4: n4 / ms,
            da3: [
                c.kt / mu,
                ds_dx2 / mu,
                -dfd / mu,
                dfd / mu,
                0.0,
                0.0,
                ds_dd / mu,
            ],
            da4: [
                0.0,
                -ds_dx2 / ms,
                dfd / ms,
                -dfd / ms,
                0.0,
                0.0,
                (-ds_dd * ms - n4 * c.ms_prime(d)) / (ms * ms),
            ],
        }
    }

    /// f(x) with Fa held and its accelerations: x1' = zr' - x3, x2' = x3 - x4, x3', x4',
    /// zr' = -alpha V zr + w; w and d_s0 are constant over the interval.
    fn deriv(&self, x: &State, fa: f64) -> (State, Accels) {
        let a = self.accels(x, fa);
        let zr_dot = -self.road.alpha_v * x[ZR] + x[W];
        let f = State::from([zr_dot - x[2], x[2] - x[3], a.a3, a.a4, zr_dot, 0.0, 0.0]);
        (f, a)
    }

    /// df/dx at the state whose accelerations are `a`, times m (A m; A's rows 1, 2 and 5 are
    /// constant and sparse, rows 6 and 7 are zero).
    fn jac_times(&self, a: &Accels, m: &Cov) -> Cov {
        let av = self.road.alpha_v;
        let mut out = Cov::zeros();
        for j in 0..NX {
            let col = m.column(j);
            let zr_dot = -av * col[ZR] + col[W];
            out[(0, j)] = zr_dot - col[2];
            out[(1, j)] = col[2] - col[3];
            out[(2, j)] = (0..NX).map(|i| a.da3[i] * col[i]).sum();
            out[(3, j)] = (0..NX).map(|i| a.da4[i] * col[i]).sum();
            out[(ZR, j)] = zr_dot;
        }
        out
    }

    /// One classical RK4 step of length h and its tangent: (x(t + h), d x(t + h) / d x(t)).
    fn rk4_step(&self, x: &State, fa: f64, h: f64) -> (State, Cov) {
        let id = Cov::identity();
        let (k1, a1) = self.deriv(x, fa);
        let j1 = self.jac_times(&a1, &id);
        let (k2, a2) = self.deriv(&(x + k1 * (0.5 * h)), fa);
        let j2 = self.jac_times(&a2, &(id + j1 * (0.5 * h)));
        let (k3, a3) = self.deriv(&(x + k2 * (0.5 * h)), fa);
        let j3 = self.jac_times(&a3, &(id + j2 * (0.5 * h)));
        let (k4, a4) = self.deriv(&(x + k3 * h), fa);
        let j4 = self.jac_times(&a4, &(id + j3 * h));
        let x1 = x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        let phi = id + (j1 + j2 * 2.0 + j3 * 2.0 + j4) * (h / 6.0);
        (x1, phi)
    }

    /// One filter step on measurement k: the prediction from t_{k-1} (unless the belief is a
    /// prior for t_k: `predict` false), then the update. Returns the update's log-likelihood.
    pub fn step(&self, b: &mut Belief, k: Tick, m: &Measurement, predict: bool) -> Option<f64> {
        if predict {
            self.predict(b, k, m.fa_applied);
        }
        self.update(b, Vector2::new(m.acc_u, m.acc_s), m.fa_applied)
    }

    /// The prediction from t_{k-1} to t_k with Fa_{k-1} held: w renewed if a block starts, then
    /// `substeps` RK4 steps of the mean, and P <- F P F^T with F the tangent of those steps.
    pub fn predict(&self, b: &mut Belief, k: Tick, fa: f64) {
        if self.road.renews_w(k) {
            b.renew_w(&self.road);
        }
        let (x, f) = self.propagate(&b.x, fa);
        b.x = x;
        b.p = f * b.p * f.transpose();
    }

    /// One Euler step of length h and its tangent: (x + h f(x), I + h df/dx).
    fn euler_step(&self, x: &State, fa: f64, h: f64) -> (State, Cov) {
        let id = Cov::identity();
        let (k1, a1) = self.deriv(x, fa);
        (x + k1 * h, id + self.jac_times(&a1, &id) * h)
    }

    /// The state at t_k from the state at t_{k-1} (`substeps` RK4 steps, or one Euler step, Fa
    /// held) and the tangent of that map.
    fn propagate(&self, x: &State, fa: f64) -> (State, Cov) {
        if self.integrator == Integrator::Euler {
            return self.euler_step(x, fa, TAU);
        }
        let h = TAU / self.substeps as f64;
        let (mut x, mut f) = self.rk4_step(x, fa, h);
        for _ in 1..self.substeps {
            let (x1, phi) = self.rk4_step(&x, fa, h);
            x = x1;
            f = phi * f;
        }
        (x, f)
    }

    /// The Kalman update with measurement y = (acc_u, acc_s) of the accelerations at t_k under
    /// Fa_{k-1}. Returns the log-likelihood of y given the past,
    /// -(ln det S + e^T S^-1 e + 2 ln 2 pi) / 2, or None if S is singular (the belief unchanged).
    pub fn update(&self, b: &mut Belief, y: Vector2<f64>, fa: f64) -> Option<f64> {
        let a = self.accels(&b.x, fa);
        let h = SMatrix::<f64, 2, NX>::from_rows(&[a.da3.into(), a.da4.into()]);
        let e = y - Vector2::new(a.a3, a.a4);
        let ph = b.p * h.transpose();
        let s = h * ph + self.r;
        let s_inv = s.try_inverse()?;
        let k = ph * s_inv;
        b.x += k * e;
        b.p -= k * ph.transpose();
        b.p = (b.p + b.p.transpose()) * 0.5;
        let ln_2pi = (2.0 * std::f64::consts::PI).ln();
        Some(-0.5 * (s.determinant().ln() + (e.transpose() * s_inv * e)[0] + 2.0 * ln_2pi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::DS0_UNLOADED;
    use crate::plant::Plant;
    use crate::rng::{stream, StreamId};
    use crate::road::{RoadClass, RoadForm, RoadModel, RoadNoise, RoadParams};
    use crate::types::Stage;

    fn thesis_road() -> RoadParams {
        RoadParams {
            class: RoadClass::B,
            speed: 20.0,
            alpha: 0.1101,
            model: RoadModel::Shaped,
            form: RoadForm::Thesis,
        }
    }

    fn model(substeps: u32) -> ExactModel {
        let road = RoadStats::of(&thesis_road());
        ExactModel::new(CarParams::default(), road, 0.1, 0.01, substeps)
    }

    /// A state in motion, with a road input and a d_s0 off the true one.
    fn moving() -> State {
        State::from([1.2e-3, -4e-3, 0.11, -0.03, 2e-3, 0.15, -0.17])
    }

    /// With 10 sub-steps the prediction of the mean is the plant's integration: fed the plant's
    /// state, road input and force at t_{k-1}, it lands on the plant's state at t_k.
    #[test]
    fn the_prediction_with_ten_substeps_is_the_plants_integration() {
        let r = thesis_road();
        let mut plant = Plant::new(
            CarParams::default(),
            DS0_UNLOADED,
            &r,
            RoadNoise::new(&r, stream(5, StreamId::Road)),
        );
        let m = model(10);
        let mut x = State::zeros();
        for k in 0..400 {
            let s = plant.step(k, &150.0);
            if k > 0 {
                x[W] = s.w; // the w held over [t_{k-1}, t_k]
                let (got, _) = m.propagate(&x, 150.0);
                let want = [s.x1, s.x2, s.x3, s.x4, s.zr];
                for (i, w) in want.iter().enumerate() {
                    assert!((got[i] - w).abs() < 1e-12, "tick {k}: {got:?} vs {want:?}");
                }
            }
            x = State::from([s.x1, s.x2, s.x3, s.x4, s.zr, s.w, DS0_UNLOADED]);
        }
    }

    /// The tangent is the Jacobian of the RK4 map: against central differences of the mean.
    #[test]
    fn the_tangent_is_the_derivative_of_the_rk4_map() {
        let m = model(2);
        let x0 = moving();
        let (_, f) = m.propagate(&x0, 80.0);
        for j in 0..NX {
            let eps = 1e-6 * x0[j].abs().max(1e-3);
            let mut dx = State::zeros();
            dx[j] = eps;
            let col =
                (m.propagate(&(x0 + dx), 80.0).0 - m.propagate(&(x0 - dx), 80.0).0) / (2.0 * eps);
            let err = (col - f.column(j)).abs().max();
            assert!(
                err < 1e-6 * f.column(j).abs().max().max(1.0),
                "column {j}: {err}"
            );
        }
    }

    /// The Euler model's step is x + tau f(x) and its tangent I + tau df/dx: against the RK4
    /// tangent's first-order part (one RK4 stage) and the mean's difference quotient.
    #[test]
    fn the_euler_model_steps_once_by_tau_f() {
        let rk = model(1);
        let eu = model(10).with_euler();
        assert_eq!(eu.integrator(), Integrator::Euler);
        let x0 = moving();
        let (f, _) = rk.deriv(&x0, 80.0);
        let (x1, phi) = eu.propagate(&x0, 80.0);
        assert_eq!(x1, x0 + f * TAU);
        for j in 0..NX {
            let eps = 1e-6 * x0[j].abs().max(1e-3);
            let mut dx = State::zeros();
            dx[j] = eps;
            let col =
                (eu.propagate(&(x0 + dx), 80.0).0 - eu.propagate(&(x0 - dx), 80.0).0) / (2.0 * eps);
            let err = (col - phi.column(j)).abs().max();
            assert!(
                err < 1e-6 * phi.column(j).abs().max().max(1.0),
                "column {j}: {err}"
            );
        }
    }

    /// The update's likelihood is the Gaussian density of the innovation.
    #[test]
    fn the_update_returns_the_innovations_log_density() {
        let m = model(1);
        let mut b = Belief::prior(m.road(), 1e-6, -0.17, 1e-4);
        b.x = moving();
        let prior = b;
        let a = m.accels(&prior.x, 10.0);
        let y = Vector2::new(a.a3 + 0.3, a.a4 - 0.1);
        let ll = m.update(&mut b, y, 10.0).unwrap();
        let h = SMatrix::<f64, 2, NX>::from_rows(&[a.da3.into(), a.da4.into()]);
        let s = h * prior.p * h.transpose() + m.r;
        let e = Vector2::new(0.3, -0.1);
        let want = -0.5
            * (s.determinant().ln()
                + (e.transpose() * s.try_inverse().unwrap() * e)[0]
                + 2.0 * (2.0 * std::f64::consts::PI).ln());
        assert!((ll - want).abs() < 1e-12, "{ll} vs {want}");
        assert!(b.p[(D, D)] < prior.p[(D, D)]);
    }

    /// A fixed d_s0 stays fixed through predictions, renewals and updates.
    #[test]
    fn a_fixed_ds0_never_moves() {
        let m = model(1);
        let mut b = Belief::prior(m.road(), 0.01, -0.2, 0.01);
        b.fix_ds0(-0.16);
        for k in 0..50 {
            if k > 0 {
                m.predict(&mut b, k, 0.0);
            }
            m.update(&mut b, Vector2::new(1.0, -0.5), 0.0).unwrap();
        }
        assert_eq!(b.x[D], -0.16);
        assert_eq!(b.p.row(D).abs().max(), 0.0);
    }
}
