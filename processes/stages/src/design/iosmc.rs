//! The IOSMC's linear analysis: the closed-loop eigenvalues of its gain on a car of a given
//! sprung mass.

use nalgebra::SMatrix;

use super::analysis::eigenvalues5;
use super::linear_ab;
use crate::params::CarParams;

/// Closed-loop eigenvalues (continuous time) of the IOSMC's linear analysis for a car of sprung
/// mass ms: the 5x5 system x' = A x + B Uacc, Uacc' = a Uacc + b G xi,
/// xi = (-x1, -x2, x3, x4, Uacc). Sorted by re then im, each [re, im]. Returns NaNs if the
/// inputs are not finite or the eigenvalue iteration fails (never panics).
pub fn iosmc_closed_loop_eigenvalues(
    p: &CarParams,
    ms: f64,
    g: [f64; 5],
    a: f64,
    b: f64,
) -> [[f64; 2]; 5] {
    let nan = [[f64::NAN; 2]; 5];
    let all_finite = [p.mu, p.kt, ms, a, b]
        .iter()
        .chain(g.iter())
        .all(|v| v.is_finite());
    if !all_finite || p.mu == 0.0 {
        return nan;
    }
    let (am, bm) = linear_ab(p, ms);
    let mut m = SMatrix::<f64, 5, 5>::zeros();
    m.fixed_view_mut::<4, 4>(0, 0).copy_from(&am);
    m.fixed_view_mut::<4, 1>(0, 4).copy_from(&bm);
    // xi = T (x, Uacc), T = diag(-1, -1, 1, 1, 1).
    let sign = [-1.0, -1.0, 1.0, 1.0, 1.0];
    for j in 0..5 {
        m[(4, j)] = b * g[j] * sign[j];
    }
    m[(4, 4)] += a;
    eigenvalues5(&m).unwrap_or(nan)
}
