//! The CARE solver: the stabilising solution of P A + A^T P - P G P + Q = 0 by the matrix sign
//! function of the Hamiltonian, a least-squares extraction of P from the sign matrix, and
//! Newton-Kleinman refinement; and the CARE's residual.

use nalgebra::{Matrix3, Matrix6, SMatrix, SVector};

use super::DesignError;

/// Maximum number of matrix-sign Newton iterations.
const SIGN_MAX_ITER: usize = 100;
/// Maximum number of Newton-Kleinman refinement steps.
const NK_MAX_STEPS: usize = 6;

/// The CARE residual matrix P A + A^T P - P G P + Q.
pub(super) fn care_residual_matrix(
    a: &Matrix3<f64>,
    g: &Matrix3<f64>,
    q: &Matrix3<f64>,
    p: &Matrix3<f64>,
) -> Matrix3<f64> {
    p * a + a.transpose() * p - p * g * p + q
}

/// ||Res||_F / (||Q||_F + ||P A||_F + ||A^T P||_F + ||P G P||_F) (0 if the denominator is 0).
pub(super) fn care_relative_residual(
    a: &Matrix3<f64>,
    g: &Matrix3<f64>,
    q: &Matrix3<f64>,
    p: &Matrix3<f64>,
) -> f64 {
    let res = care_residual_matrix(a, g, q, p).norm();
    let den = q.norm() + (p * a).norm() + (a.transpose() * p).norm() + (p * g * p).norm();
    if den > 0.0 {
        res / den
    } else {
        res
    }
}

/// Matrix 1-norm (max column sum).
fn norm1<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

fn fail(s: &str) -> DesignError {
    DesignError::NoStabilizingSolution(s.to_string())
}

/// Stabilising solution of P A + A^T P - P G P + Q = 0 (G, Q symmetric).
pub(super) fn solve_care(
    a: &Matrix3<f64>,
    g: &Matrix3<f64>,
    q: &Matrix3<f64>,
) -> Result<Matrix3<f64>, DesignError> {
    let h = hamiltonian(a, g, q)?;
    let z = matrix_sign(h)?;
    let p = graph_solution(&z)?;
    Ok(newton_kleinman(a, g, q, p))
}

/// Hamiltonian H = [[A, -G], [-Q, -A^T]]; its stable invariant subspace is range [I; P].
fn hamiltonian(
    a: &Matrix3<f64>,
    g: &Matrix3<f64>,
    q: &Matrix3<f64>,
) -> Result<Matrix6<f64>, DesignError> {
    let mut h = Matrix6::<f64>::zeros();
    h.fixed_view_mut::<3, 3>(0, 0).copy_from(a);
    h.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-g));
    h.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-q));
    h.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-a.transpose()));
    if !h.iter().all(|v| v.is_finite()) {
        return Err(fail("non-finite Hamiltonian"));
    }
    Ok(h)
}

/// Matrix sign function, Newton iteration Z <- (Z/c + c Z^-1)/2 with determinant scaling
/// c = |det Z|^(1/6) while far from convergence, unscaled (quadratic) near it.
fn matrix_sign(h: Matrix6<f64>) -> Result<Matrix6<f64>, DesignError> {
    let mut z = h;
    let mut converged = false;
    let mut scaling = true;
    for _ in 0..SIGN_MAX_ITER {
        let lu = z.lu();
        let z_inv = lu.try_inverse().ok_or_else(|| {
            fail("Hamiltonian has eigenvalues on the imaginary axis (singular sign iterate)")
        })?;
        let c = if scaling {
            let det = lu.determinant().abs();
            if !(det.is_finite() && det > 0.0) {
                1.0
            } else {
                det.powf(1.0 / 6.0)
            }
        } else {
            1.0
        };
        let z_next = (z / c + z_inv * c) * 0.5;
        if !z_next.iter().all(|v| v.is_finite()) {
            return Err(fail("sign iteration diverged"));
        }
        let change = norm1(&(z_next - z));
        let size = norm1(&z_next);
        z = z_next;
        if change <= 1e-2 * size {
            scaling = false;
        }
        if change <= 1e-14 * size {
            converged = true;
            break;
        }
    }
    if !converged {
        // Not fatal by itself if the iterate is already a good sign matrix: check Z^2 = I.
        let defect = norm1(&(z * z - Matrix6::identity()));
        if defect.is_nan() || defect >= 1e-6 {
            return Err(fail(
                "sign iteration did not converge (imaginary-axis eigenvalues?)",
            ));
        }
    }
    Ok(z)
}

/// P from the sign matrix Z: (Z + I) [I; P] = 0, solved by least squares and symmetrised.
fn graph_solution(z: &Matrix6<f64>) -> Result<Matrix3<f64>, DesignError> {
    // (Z + I) [I; P] = 0  =>  [Z12; Z22 + I] P = -[Z11 + I; Z21]   (6x3 least squares, QR).
    let zi = z + Matrix6::identity();
    let m: SMatrix<f64, 6, 3> = zi.fixed_view::<6, 3>(0, 3).into_owned();
    let mut rhs: SMatrix<f64, 6, 3> = -zi.fixed_view::<6, 3>(0, 0).into_owned();
    let qr = m.qr();
    qr.q_tr_mul(&mut rhs);
    let r_fac: Matrix3<f64> = qr.r();
    let top: Matrix3<f64> = rhs.fixed_view::<3, 3>(0, 0).into_owned();
    let rmax = r_fac.diagonal().abs().max();
    if rmax.is_nan() || rmax <= 0.0 || r_fac.diagonal().iter().any(|d| d.abs() <= 1e-13 * rmax) {
        return Err(fail("stable invariant subspace is not a graph [I; P]"));
    }
    let p_raw = r_fac
        .solve_upper_triangular(&top)
        .ok_or_else(|| fail("triangular solve failed"))?;
    if !p_raw.iter().all(|v| v.is_finite()) {
        return Err(fail("non-finite P"));
    }
    let asym = (p_raw - p_raw.transpose()).norm();
    if asym > 1e-6 * p_raw.norm().max(f64::MIN_POSITIVE) {
        return Err(fail(&format!(
            "P from the sign function is not symmetric (||P - P^T|| = {asym:e})"
        )));
    }
    Ok((p_raw + p_raw.transpose()) * 0.5)
}

/// Newton-Kleinman refinement in correction form: with Ak = A - G P, solve
/// Ak^T D + D Ak = -Res(P) and set P <- P + D. Keeps the best iterate.
fn newton_kleinman(
    a: &Matrix3<f64>,
    g: &Matrix3<f64>,
    q: &Matrix3<f64>,
    mut p: Matrix3<f64>,
) -> Matrix3<f64> {
    let mut best = p;
    let mut best_res = care_relative_residual(a, g, q, &p);
    for _ in 0..NK_MAX_STEPS {
        if best_res < 1e-15 {
            break;
        }
        let ak = a - g * p;
        let res = care_residual_matrix(a, g, q, &p);
        let d = match solve_lyapunov(&ak, &(-res)) {
            Some(d) => d,
            None => break,
        };
        let p_new = p + (d + d.transpose()) * 0.5;
        let r_new = care_relative_residual(a, g, q, &p_new);
        if !r_new.is_finite() {
            break;
        }
        p = p_new;
        if r_new < best_res {
            best = p_new;
            best_res = r_new;
        } else if r_new > 10.0 * best_res {
            break;
        }
    }
    best
}

/// Solves A^T X + X A = C (3x3) as the 9x9 system (I (x) A^T + A^T (x) I) vec X = vec C
/// (column-major vec). None if singular or non-finite.
fn solve_lyapunov(a: &Matrix3<f64>, c: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let at = a.transpose();
    let mut k = SMatrix::<f64, 9, 9>::zeros();
    // vec(A^T X) = (I (x) A^T) vec X ; vec(X A) = (A^T (x) I) vec X.
    for bi in 0..3 {
        for bj in 0..3 {
            for i in 0..3 {
                for j in 0..3 {
                    let row = 3 * bi + i;
                    let col = 3 * bj + j;
                    let mut v = 0.0;
                    if bi == bj {
                        v += at[(i, j)];
                    }
                    if i == j {
                        v += at[(bi, bj)];
                    }
                    k[(row, col)] = v;
                }
            }
        }
    }
    let mut rhs = SVector::<f64, 9>::zeros();
    for j in 0..3 {
        for i in 0..3 {
            rhs[3 * j + i] = c[(i, j)];
        }
    }
    let sol = k.lu().solve(&rhs)?;
    if !sol.iter().all(|v| v.is_finite()) {
        return None;
    }
    let mut x = Matrix3::<f64>::zeros();
    for j in 0..3 {
        for i in 0..3 {
            x[(i, j)] = sol[3 * j + i];
        }
    }
    Some(x)
}
