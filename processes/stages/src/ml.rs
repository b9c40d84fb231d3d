//! The maximum-likelihood d_s0 of a window of measurements and its information bound
//! (docs/model.md section 5.2). The likelihood is the prediction-error decomposition of the
//! exact model's Kalman filter (`exact_model`) with d_s0 a fixed parameter: for each d the filter
//! runs over the window from the prior and the log-densities of its innovations add up. Only what a
//! real estimator may know enters: the measurements (acc_u, acc_s, fa_applied per tick), the car,
//! the sensor noise R and the road's statistics, never the road itself. The maximum is found by a
//! grid over the bracket, then Brent's method in 1-D; the sd is 1/sqrt of the observed
//! information, the negative second derivative of the log-likelihood at the maximum (a central
//! difference).

use crate::ekf::EstimatorConfig;
use crate::exact_model::{Belief, ExactModel};
use crate::road_stats::RoadStats;
use crate::types::{Measurement, Tick};

/// Grid points over the bracket before Brent's method.
const GRID: usize = 24;
/// Brent's absolute tolerance on d_s0, m (far below any sd the window allows).
const X_TOL: f64 = 1e-8;
/// Brent's iteration bound.
const MAX_ITER: usize = 100;

/// A window's maximum-likelihood fit of d_s0.
#[derive(Debug, Clone, PartialEq)]
pub struct Ds0Fit {
    /// The maximum-likelihood d_s0, m.
    pub ds0: f64,
    /// 1/sqrt(observed information) over the whole window, m.
    pub sd: f64,
    /// The log-likelihood at the maximum.
    pub loglik: f64,
    /// The same sd after each of the requested numbers of ticks, from the curvature of the
    /// log-likelihood of that prefix at the window's maximum (None where it is not concave there).
    pub sd_at: Vec<Option<f64>>,
    /// Likelihood evaluations (each one filter pass over the window).
    pub evaluations: usize,
}

/// Why a window has no fit.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("no measurements: an empty window has no likelihood")]
    Empty,
    #[error("measurement {tick} is not finite: no likelihood over a non-finite signal")]
    NonFinite { tick: Tick },
    #[error("the bracket [{0}, {1}] is not an interval of finite d_s0 < 0")]
    Bracket(f64, f64),
    #[error("the innovation covariance is singular at tick {tick} (d_s0 = {ds0})")]
    Singular { tick: Tick, ds0: f64 },
    #[error("the likelihood is largest at the bracket's edge d_s0 = {0}: widen the bracket")]
    AtEdge(f64),
    #[error("the log-likelihood is not concave at its maximum d_s0 = {0}")]
    NotConcave(f64),
}

/// What the fit knows besides the measurements: the exact model (car, road statistics, R,
/// sub-steps) and the prior variance p0 of x1..x4 (the car starts at rest: mean 0).
#[derive(Debug, Clone, Copy)]
pub struct FitModel {
    pub model: ExactModel,
    pub p0: f64,
}

impl FitModel {
    /// What the estimator of `cfg` knows: its car, the statistics of its road, its R and its
    /// prior on x1..x4 at rest (`p0_states`), with `substeps` RK4 steps per tick.
    pub fn of(cfg: &EstimatorConfig, substeps: u32) -> FitModel {
        let road = RoadStats::of(&cfg.road);
        FitModel {
            model: ExactModel::new(cfg.car, road, cfg.r1, cfg.r2, substeps),
            p0: cfg.p0_states,
        }
    }

    /// The same fit with the model predicted by one Euler step per tick, as the thesis's filters
    /// predict (docs/model.md section 5.4: what the discretisation alone does to d_s0).
    pub fn with_euler(self) -> FitModel {
        FitModel {
            model: self.model.with_euler(),
            ..self
        }
    }

    /// The log-likelihood of the window `meas` (ticks 0, 1, ...) for a fixed d_s0; `marks[i]`
    /// receives the log-likelihood of the first `prefix[i]` ticks.
    pub fn loglik(
        &self,
        meas: &[Measurement],
        ds0: f64,
        prefix: &[usize],
        marks: &mut [f64],
    ) -> Result<f64, FitError> {
        let mut b = Belief::prior(self.model.road(), self.p0, ds0, 0.0);
        let mut total = 0.0;
        for (i, m) in meas.iter().enumerate() {
            let k = i as Tick;
            total += self
                .model
                .step(&mut b, k, m, k > 0)
                .ok_or(FitError::Singular { tick: k, ds0 })?;
            for (mark, _) in marks.iter_mut().zip(prefix).filter(|(_, &n)| n == i + 1) {
                *mark = total;
            }
        }
        Ok(total)
    }
}

/// The maximum-likelihood d_s0 of the window `meas` (its ticks 0, 1, ...) within `bracket`
/// (m, both < 0), its sd from the observed information, and that sd after each of `prefix`
/// ticks.
pub fn ds0_bound(
    meas: &[Measurement],
    fit: &FitModel,
    bracket: [f64; 2],
    prefix: &[usize],
) -> Result<Ds0Fit, FitError> {
    check_window(meas)?;
    let [lo, hi] = bracket;
    if !(lo.is_finite() && hi.is_finite() && lo < hi && hi < 0.0) {
        return Err(FitError::Bracket(lo, hi));
    }
    let mut evaluations = 0;
    let mut neg_ll = |d: f64| {
        evaluations += 1;
        fit.loglik(meas, d, &[], &mut []).map(|l| -l)
    };
    let (a, b) = grid_bracket(&mut neg_ll, lo, hi)?;
    let (ds0, neg_max) = brent_min(&mut neg_ll, a, b)?;
    if ds0 - lo < 2.0 * X_TOL || hi - ds0 < 2.0 * X_TOL {
        return Err(FitError::AtEdge(ds0));
    }
    // The curvature: a first central difference with h = 1e-3 |d_s0|, then again with h at the
    // sd it gives (the likelihood's own scale).
    let first = curvature(fit, meas, ds0, -neg_max, 1e-3 * ds0.abs(), prefix)?;
    let h = first.0.max(X_TOL * 10.0);
    let (sd, sd_at) = curvature(fit, meas, ds0, -neg_max, h, prefix)?;
    Ok(Ds0Fit {
        ds0,
        sd,
        loglik: -neg_max,
        sd_at,
        evaluations: evaluations + 4,
    })
}

/// A window has a likelihood if it is not empty and every value in it is finite.
fn check_window(meas: &[Measurement]) -> Result<(), FitError> {
    if meas.is_empty() {
        return Err(FitError::Empty);
    }
    match meas
        .iter()
        .position(|m| !(m.acc_u.is_finite() && m.acc_s.is_finite() && m.fa_applied.is_finite()))
    {
        Some(i) => Err(FitError::NonFinite { tick: i as Tick }),
        None => Ok(()),
    }
}

/// The grid cell around the grid's smallest value of g: [d_{i-1}, d_{i+1}] within [lo, hi].
fn grid_bracket(
    g: &mut impl FnMut(f64) -> Result<f64, FitError>,
    lo: f64,
    hi: f64,
) -> Result<(f64, f64), FitError> {
    let step = (hi - lo) / (GRID - 1) as f64;
    let mut best = (0, f64::INFINITY);
    for i in 0..GRID {
        let v = g(lo + step * i as f64)?;
        if v < best.1 {
            best = (i, v);
        }
    }
    let i = best.0 as f64;
    Ok((
        (lo + step * (i - 1.0)).max(lo),
        (lo + step * (i + 1.0)).min(hi),
    ))
}

/// Brent's minimisation of g on [a, b] (golden sections with parabolic steps): (x, g(x)).
fn brent_min(
    g: &mut impl FnMut(f64) -> Result<f64, FitError>,
    mut a: f64,
    mut b: f64,
) -> Result<(f64, f64), FitError> {
    const CGOLD: f64 = 0.381_966_011_250_105_1;
    let mut x = a + CGOLD * (b - a);
    let (mut w, mut v) = (x, x);
    let mut fx = g(x)?;
    let (mut fw, mut fv) = (fx, fx);
    let (mut d, mut e) = (0.0f64, 0.0f64);
    for _ in 0..MAX_ITER {
        let xm = 0.5 * (a + b);
        let tol1 = X_TOL * 0.5 + 1e-12 * x.abs();
        if (x - xm).abs() <= 2.0 * tol1 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            // A parabola through (v, w, x), accepted if it falls inside and shrinks the step.
            let r = (x - w) * (fx - fv);
            let q0 = (x - v) * (fx - fw);
            let mut p = (x - v) * q0 - (x - w) * r;
            let mut q = 2.0 * (q0 - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            if p.abs() < (0.5 * q * e).abs() && p > q * (a - x) && p < q * (b - x) {
                e = d;
                d = p / q;
                let u = x + d;
                if u - a < 2.0 * tol1 || b - u < 2.0 * tol1 {
                    d = tol1.copysign(xm - x);
                }
                golden = false;
            }
        }
        if golden {
            e = if x >= xm { a - x } else { b - x };
            d = CGOLD * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else {
            x + tol1.copysign(d)
        };
        let fu = g(u)?;
        if fu <= fx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    Ok((x, fx))
}

/// The sd 1/sqrt(-l''(d)) by the central difference of step h, over the whole window and over
/// each prefix (None where the prefix's log-likelihood is not concave at d).
fn curvature(
    fit: &FitModel,
    meas: &[Measurement],
    ds0: f64,
    ll0: f64,
    h: f64,
    prefix: &[usize],
) -> Result<(f64, Vec<Option<f64>>), FitError> {
    let n = prefix.len();
    let (mut at0, mut up, mut down) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    fit.loglik(meas, ds0, prefix, &mut at0)?;
    let l_up = fit.loglik(meas, ds0 + h, prefix, &mut up)?;
    let l_down = fit.loglik(meas, ds0 - h, prefix, &mut down)?;
    let sd_of = |lu: f64, l0: f64, ld: f64| {
        let info = -(lu - 2.0 * l0 + ld) / (h * h);
        (info > 0.0).then(|| 1.0 / info.sqrt())
    };
    let sd = sd_of(l_up, ll0, l_down).ok_or(FitError::NotConcave(ds0))?;
    let sd_at = (0..n).map(|i| sd_of(up[i], at0[i], down[i])).collect();
    Ok((sd, sd_at))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brent_finds_the_minimum_of_a_parabola_and_of_a_skewed_function() {
        let mut calls = 0;
        let mut g = |x: f64| {
            calls += 1;
            Ok((x + 0.17).powi(2) * 3.0 + 1.0)
        };
        let (x, fx) = brent_min(&mut g, -0.3, -0.05).unwrap();
        assert!(
            (x + 0.17).abs() < 1e-7 && (fx - 1.0).abs() < 1e-12,
            "{x} {fx}"
        );
        assert!(calls < 20, "{calls} evaluations for a parabola");
        let mut skew = |x: f64| Ok((x - 0.5).exp() - x);
        let (x, _) = brent_min(&mut skew, -2.0, 3.0).unwrap();
        assert!((x - 0.5).abs() < 1e-7, "{x}");
    }

    #[test]
    fn the_grid_brackets_the_smallest_cell() {
        let mut g = |x: f64| Ok((x + 0.1234).abs());
        let (a, b) = grid_bracket(&mut g, -0.3, -0.05).unwrap();
        assert!(a < -0.1234 && b > -0.1234 && b - a < 0.025, "[{a}, {b}]");
        // At an edge the cell is clamped to the bracket.
        let mut edge = |x: f64| Ok(x);
        assert_eq!(grid_bracket(&mut edge, -0.3, -0.05).unwrap().0, -0.3);
    }

    #[test]
    fn an_empty_or_non_finite_window_has_no_fit() {
        assert_eq!(check_window(&[]), Err(FitError::Empty));
        let mut m = vec![Measurement::default(); 5];
        m[3].acc_s = f64::NAN;
        assert_eq!(check_window(&m), Err(FitError::NonFinite { tick: 3 }));
    }
}
