//! Controller design (docs/model.md section 7): the OSMC sliding surface computed from the CARE of the
//! regular-form linearised quarter car, and the linear analysis of the IOSMC gain.
//!
//! Everything here is fixed size (nalgebra `SMatrix`): no heap allocation, and no panics on any
//! input. Non-finite or out-of-range inputs give [`DesignError::InvalidInput`].
//!
//! The linearised plant under exact feedback linearisation is x' = A x + B u, u = x4' (the
//! commanded sprung acceleration), with
//! A = [[0,0,-1,0],[0,0,1,-1],[kt/mu,0,0,0],[0,0,0,0]] and B = (0, 0, -ms/mu, 1).
//!
//! The regular-form transform N = I + (ms/mu) e2 e3^T gives N B = e3, AN = N A N^-1 and the
//! reduced CARE P AN11 + AN11^T P - P AN12 QN22^-1 AN12^T P + QN11 = 0 with QN = N^-T Q N^-1.
//! The CARE is solved by the matrix sign function of its 6x6 Hamiltonian (Newton iteration with
//! determinant scaling), a least-squares extraction of P from the sign matrix, and
//! Newton-Kleinman refinement (3x3 Lyapunov equations solved as 9x9 Kronecker systems).

use std::fmt;

use nalgebra::{
    Complex, Matrix3, Matrix4, Matrix6, RowVector3, RowVector4, SMatrix, SVector, Schur, Vector3,
    Vector4, SVD,
};

use crate::params::CarParams;

/// Default OSMC weights delta = (d1, d2, d3) of Q = diag(d1, d2, 0, d3) (docs/model.md section 7).
pub const DEFAULT_DELTA: [f64; 3] = [35689.0, 27862.0, 10000.0];

/// Largest accepted relative CARE residual (see [`OsmcDesign::care_residual`]); above it
/// [`design_osmc`] returns [`DesignError::ResidualTooLarge`].
pub const CARE_RESIDUAL_TOL: f64 = 1e-9;

/// Relative singular-value threshold used for numerical ranks (controllability, PBH test):
/// a singular value counts if it exceeds `RANK_RTOL` times the largest one. Columns are
/// normalised to unit length before the SVD (which does not change the exact rank).
pub const RANK_RTOL: f64 = 1e-10;

/// Maximum number of matrix-sign Newton iterations.
const SIGN_MAX_ITER: usize = 100;
/// Maximum number of Newton-Kleinman refinement steps.
const NK_MAX_STEPS: usize = 6;
/// Iteration bound handed to nalgebra's Schur and SVD (so that they can never loop forever).
const LINALG_MAX_ITER: usize = 10_000;

/// The result of the OSMC design for one sprung mass and one set of weights.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OsmcDesign {
    /// Sprung mass used in B and N, kg.
    pub ms: f64,
    /// The weights (d1, d2, d3).
    pub delta: [f64; 3],
    /// The sliding surface C = [S0, 1] N (S = C x_hat).
    pub c: [f64; 4],
    /// S0 = QN22^-1 AN12^T P.
    pub s0: [f64; 3],
    /// The stabilising CARE solution P (symmetric, 3x3), row-major.
    pub p: [[f64; 3]; 3],
    /// Relative CARE residual:
    /// ||Res||_F / (||QN11||_F + ||P AN11||_F + ||AN11^T P||_F + ||P AN12 QN22^-1 AN12^T P||_F),
    /// Res = P AN11 + AN11^T P - P AN12 QN22^-1 AN12^T P + QN11, i.e. the residual relative
    /// to the sizes of the four terms that cancel (1 would mean "no cancellation at all").
    pub care_residual: f64,
    /// Eigenvalues [re, im] of the sliding motion AN11 - AN12 S0, sorted by re then im.
    pub sliding_eigenvalues: [[f64; 2]; 3],
    /// Eigenvalues [re, im] of the open-loop A, sorted by re then im.
    pub open_loop_eigenvalues: [[f64; 2]; 4],
    /// Numerical rank of [B AB A^2B A^3B] (unit-normalised columns, relative SVD threshold
    /// [`RANK_RTOL`]).
    pub controllability_rank: usize,
    /// C B (1 by construction, since N B = e3).
    pub cb: f64,
    /// E = (C B)^-1 C A (docs/model.md section 7, the thesis's section 5.7: max |E x| must stay below U).
    pub e: [f64; 4],
}

/// Why a design failed.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignError {
    /// (AN11, AN12) has an uncontrollable mode with non-negative real part (PBH test).
    NotStabilizable,
    /// The CARE has no stabilising solution, or the solver could not find it.
    NoStabilizingSolution(String),
    /// A solution was found but its relative residual (the value) exceeds [`CARE_RESIDUAL_TOL`].
    ResidualTooLarge(f64),
    /// Non-finite or out-of-range parameters, mass or weights.
    InvalidInput(String),
}

impl fmt::Display for DesignError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DesignError::NotStabilizable => {
                write!(f, "OSMC design: (AN11, AN12) is not stabilisable")
            }
            DesignError::NoStabilizingSolution(why) => {
                write!(f, "OSMC design: no stabilising CARE solution: {why}")
            }
            DesignError::ResidualTooLarge(r) => write!(
                f,
                "OSMC design: relative CARE residual {r:e} exceeds {CARE_RESIDUAL_TOL:e}"
            ),
            DesignError::InvalidInput(why) => write!(f, "OSMC design: invalid input: {why}"),
        }
    }
}

impl std::error::Error for DesignError {}

/// The linearised plant under exact feedback linearisation, x' = A x + B u with u = x4':
/// A = [[0,0,-1,0],[0,0,1,-1],[kt/mu,0,0,0],[0,0,0,0]], B = (0, 0, -ms/mu, 1).
/// No validation: non-finite inputs give non-finite entries.
pub fn linear_ab(p: &CarParams, ms: f64) -> (Matrix4<f64>, Vector4<f64>) {
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, 0.0, -1.0, 0.0,
        0.0, 0.0, 1.0, -1.0,
        p.kt / p.mu, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0,
    );
    let b = Vector4::new(0.0, 0.0, -ms / p.mu, 1.0);
    (a, b)
}

/// The OSMC design of docs/model.md section 7 for sprung mass `ms` (normally `p.ms(d_s0)` with the d_s0
/// the controller uses) and weights `delta` = (d1, d2, d3), Q = diag(d1, d2, 0, d3).
///
/// Requires finite mu > 0, kt > 0, ms > 0, d1 >= 0, d2 >= 0, d3 > 0. Returns the sliding surface
/// C, the CARE solution and its relative residual, the sliding-motion eigenvalues (all with
/// negative real part, else an error), the open-loop eigenvalues, the controllability rank,
/// C B and E = (C B)^-1 C A.
pub fn design_osmc(p: &CarParams, ms: f64, delta: [f64; 3]) -> Result<OsmcDesign, DesignError> {
    validate(p, ms, delta)?;
    let (a, b) = linear_ab(p, ms);
    let r = ms / p.mu;

    // Regular form: N = I + r e2 e3^T (0-based), N^-1 = I - r e2 e3^T.
    let mut n = Matrix4::<f64>::identity();
    n[(2, 3)] = r;
    let mut n_inv = Matrix4::<f64>::identity();
    n_inv[(2, 3)] = -r;
    let an = n * a * n_inv;
    let an11: Matrix3<f64> = an.fixed_view::<3, 3>(0, 0).into_owned();
    let an12: Vector3<f64> = an.fixed_view::<3, 1>(0, 3).into_owned();

    let q = Matrix4::from_diagonal(&Vector4::new(delta[0], delta[1], 0.0, delta[2]));
    let qn = n_inv.transpose() * q * n_inv;
    let qn11: Matrix3<f64> = qn.fixed_view::<3, 3>(0, 0).into_owned();
    let qn22 = qn[(3, 3)];
    // QN12 = N^-T Q N^-1 restricted to (rows 0..3, col 3). With Q[2][2] = 0 it is exactly zero,
    // which the reduced CARE of docs/model.md section 7 assumes; check it rather than silently drop it.
    let qn12_norm = qn.fixed_view::<3, 1>(0, 3).norm();
    if qn12_norm > 1e-12 * qn.norm() {
        return Err(DesignError::InvalidInput(format!(
            "QN12 = {qn12_norm:e} is not zero: the reduced CARE does not apply"
        )));
    }
    if qn22.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(DesignError::InvalidInput(format!(
            "QN22 = {qn22} must be > 0"
        )));
    }

    if !is_stabilizable(&an11, &an12)? {
        return Err(DesignError::NotStabilizable);
    }

    let g = an12 * an12.transpose() / qn22; // AN12 QN22^-1 AN12^T
    let p_care = solve_care(&an11, &g, &qn11)?;
    let care_residual = care_relative_residual(&an11, &g, &qn11, &p_care);
    if !care_residual.is_finite() {
        return Err(DesignError::NoStabilizingSolution(
            "non-finite residual".into(),
        ));
    }

    let s0: RowVector3<f64> = an12.transpose() * p_care / qn22;
    let acl = an11 - an12 * s0;
    let sliding = eigenvalues3(&acl).ok_or_else(|| {
        DesignError::NoStabilizingSolution("Schur of AN11 - AN12 S0 failed".into())
    })?;
    if let Some(bad) = sliding
        .iter()
        .find(|l| l[0].partial_cmp(&0.0) != Some(std::cmp::Ordering::Less))
    {
        return Err(DesignError::NoStabilizingSolution(format!(
            "sliding motion has eigenvalue {} {:+}i with non-negative real part",
            bad[0], bad[1]
        )));
    }
    if care_residual > CARE_RESIDUAL_TOL {
        return Err(DesignError::ResidualTooLarge(care_residual));
    }

    // C = [S0, 1] N.
    let c_row: RowVector4<f64> = RowVector4::new(s0[0], s0[1], s0[2], 1.0) * n;
    let cb = (c_row * b)[0];
    if !(cb.is_finite() && cb.abs() > 1e-300) {
        return Err(DesignError::NoStabilizingSolution(format!(
            "C B = {cb} is not invertible"
        )));
    }
    let e_row: RowVector4<f64> = c_row * a / cb;

    let open_loop = eigenvalues4(&a)
        .ok_or_else(|| DesignError::NoStabilizingSolution("Schur of A failed".into()))?;
    let controllability_rank = controllability_rank(&a, &b);

    let mut p_arr = [[0.0; 3]; 3];
    for (i, row) in p_arr.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = p_care[(i, j)];
        }
    }
    Ok(OsmcDesign {
        ms,
        delta,
        c: [c_row[0], c_row[1], c_row[2], c_row[3]],
        s0: [s0[0], s0[1], s0[2]],
        p: p_arr,
        care_residual,
        sliding_eigenvalues: sliding,
        open_loop_eigenvalues: open_loop,
        controllability_rank,
        cb,
        e: [e_row[0], e_row[1], e_row[2], e_row[3]],
    })
}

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

// ---------------------------------------------------------------------------------------------
// Internals.

fn validate(p: &CarParams, ms: f64, delta: [f64; 3]) -> Result<(), DesignError> {
    let positive = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(DesignError::InvalidInput(format!(
                "{name} = {v} must be finite and > 0"
            )))
        }
    };
    let non_negative = |name: &str, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(DesignError::InvalidInput(format!(
                "{name} = {v} must be finite and >= 0"
            )))
        }
    };
    positive("mu", p.mu)?;
    positive("kt", p.kt)?;
    positive("ms", ms)?;
    non_negative("d1", delta[0])?;
    non_negative("d2", delta[1])?;
    positive("d3", delta[2])?;
    let r = ms / p.mu;
    let w2 = p.kt / p.mu;
    if !(r.is_finite() && w2.is_finite() && r < 1e150 && w2 < 1e150) {
        return Err(DesignError::InvalidInput(format!(
            "ms/mu = {r}, kt/mu = {w2} out of range"
        )));
    }
    Ok(())
}

fn sort_eigs<const D: usize>(mut e: [[f64; 2]; D]) -> [[f64; 2]; D] {
    e.sort_by(|x, y| x[0].total_cmp(&y[0]).then(x[1].total_cmp(&y[1])));
    e
}

macro_rules! eigen_fn {
    ($name:ident, $d:literal) => {
        /// Eigenvalues [re, im] (sorted by re then im) by a bounded real Schur iteration;
        /// None if the matrix is not finite or the iteration does not converge.
        fn $name(m: &SMatrix<f64, $d, $d>) -> Option<[[f64; 2]; $d]> {
            if !m.iter().all(|v| v.is_finite()) {
                return None;
            }
            let schur = Schur::try_new(*m, f64::EPSILON, LINALG_MAX_ITER)?;
            let ev = schur.complex_eigenvalues();
            let mut out = [[0.0; 2]; $d];
            for (o, l) in out.iter_mut().zip(ev.iter()) {
                *o = [l.re, l.im];
            }
            if !out.iter().flatten().all(|v| v.is_finite()) {
                return None;
            }
            Some(sort_eigs(out))
        }
    };
}
eigen_fn!(eigenvalues3, 3);
eigen_fn!(eigenvalues4, 4);
eigen_fn!(eigenvalues5, 5);

/// Rank of [B AB A^2B A^3B] with unit-normalised columns and relative threshold RANK_RTOL.
fn controllability_rank(a: &Matrix4<f64>, b: &Vector4<f64>) -> usize {
    let mut k = Matrix4::<f64>::zeros();
    let mut col = *b;
    for j in 0..4 {
        let nrm = col.norm();
        if nrm.is_finite() && nrm > 0.0 {
            k.set_column(j, &(col / nrm));
        }
        col = a * col;
    }
    if !k.iter().all(|v| v.is_finite()) {
        return 0;
    }
    match SVD::try_new(k, false, false, f64::EPSILON, LINALG_MAX_ITER) {
        Some(svd) => {
            let sv = svd.singular_values;
            let smax = sv.max();
            if smax > 0.0 {
                sv.iter().filter(|&&s| s > RANK_RTOL * smax).count()
            } else {
                0
            }
        }
        None => 0,
    }
}

/// PBH test: every eigenvalue lambda of `a` with Re(lambda) >= 0 must have
/// rank [lambda I - a, b] = 3. Err if an eigen/SVD iteration fails.
fn is_stabilizable(a: &Matrix3<f64>, b: &Vector3<f64>) -> Result<bool, DesignError> {
    let eigs = eigenvalues3(a)
        .ok_or_else(|| DesignError::NoStabilizingSolution("Schur of AN11 failed".into()))?;
    let scale = a.norm().max(b.norm()).max(f64::MIN_POSITIVE);
    for l in eigs {
        if l[0] < -1e-9 * scale {
            continue;
        }
        let lam = Complex::new(l[0], l[1]);
        let mut m = SMatrix::<Complex<f64>, 3, 4>::zeros();
        for i in 0..3 {
            for j in 0..3 {
                let d = if i == j { lam } else { Complex::new(0.0, 0.0) };
                m[(i, j)] = d - Complex::new(a[(i, j)], 0.0);
            }
            m[(i, 3)] = Complex::new(b[i], 0.0);
        }
        // Normalise the columns (rank-preserving).
        for j in 0..4 {
            let nrm = m.column(j).norm();
            if nrm > 0.0 {
                let c = m.column(j) / Complex::new(nrm, 0.0);
                m.set_column(j, &c);
            }
        }
        let svd = SVD::try_new(m, false, false, f64::EPSILON, LINALG_MAX_ITER)
            .ok_or_else(|| DesignError::NoStabilizingSolution("SVD in PBH test failed".into()))?;
        let sv = svd.singular_values;
        let smax = sv.max();
        let rank = sv.iter().filter(|&&s| s > RANK_RTOL * smax).count();
        if rank < 3 {
            return Ok(false);
        }
    }
    Ok(true)
}

/// The CARE residual matrix P A + A^T P - P G P + Q.
fn care_residual_matrix(
    a: &Matrix3<f64>,
    g: &Matrix3<f64>,
    q: &Matrix3<f64>,
    p: &Matrix3<f64>,
) -> Matrix3<f64> {
    p * a + a.transpose() * p - p * g * p + q
}

/// ||Res||_F / (||Q||_F + ||P A||_F + ||A^T P||_F + ||P G P||_F) (0 if the denominator is 0).
fn care_relative_residual(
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

/// Stabilising solution of P A + A^T P - P G P + Q = 0 (G, Q symmetric).
fn solve_care(
    a: &Matrix3<f64>,
    g: &Matrix3<f64>,
    q: &Matrix3<f64>,
) -> Result<Matrix3<f64>, DesignError> {
    let fail = |s: &str| DesignError::NoStabilizingSolution(s.to_string());

    // Hamiltonian H = [[A, -G], [-Q, -A^T]]; its stable invariant subspace is range [I; P].
    let mut h = Matrix6::<f64>::zeros();
    h.fixed_view_mut::<3, 3>(0, 0).copy_from(a);
    h.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-g));
    h.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-q));
    h.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-a.transpose()));
    if !h.iter().all(|v| v.is_finite()) {
        return Err(fail("non-finite Hamiltonian"));
    }

    // Matrix sign function, Newton iteration Z <- (Z/c + c Z^-1)/2 with determinant scaling
    // c = |det Z|^(1/6) while far from convergence, unscaled (quadratic) near it.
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
    let mut p = (p_raw + p_raw.transpose()) * 0.5;

    // Newton-Kleinman refinement in correction form: with Ak = A - G P, solve
    // Ak^T D + D Ak = -Res(P) and set P <- P + D. Keep the best iterate.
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
    Ok(best)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{DS0_FULL, DS0_HALF, DS0_UNLOADED};

    const G_IOSMC: [f64; 5] = [-11371139.0, -52782.0, 82786.0, -63479.0, -47881.0];

    fn loads() -> [f64; 3] {
        let p = CarParams::default();
        [p.ms(DS0_UNLOADED), p.ms(DS0_HALF), p.ms(DS0_FULL)]
    }

    fn near(l: [f64; 2], re: f64, im: f64, tol: f64) -> bool {
        (l[0] - re).abs() <= tol && (l[1] - im).abs() <= tol
    }

    #[test]
    fn open_loop_eigenvalues_and_rank() {
        let p = CarParams::default();
        for ms in loads() {
            let d = design_osmc(&p, ms, DEFAULT_DELTA).unwrap();
            let ev = d.open_loop_eigenvalues;
            let w = (p.kt / p.mu).sqrt();
            assert!((w - 63.6396).abs() < 1e-3);
            let zeros = ev.iter().filter(|l| l[0].hypot(l[1]) < 1e-6).count();
            assert_eq!(zeros, 2, "{ev:?}");
            assert!(ev.iter().any(|l| near(*l, 0.0, 63.6396, 1e-3)), "{ev:?}");
            assert!(ev.iter().any(|l| near(*l, 0.0, -63.6396, 1e-3)), "{ev:?}");
            assert_eq!(d.controllability_rank, 4);
        }
        // And an uncontrollable pair is detected: B = 0.
        let (a, _) = linear_ab(&p, 1000.0);
        assert_eq!(controllability_rank(&a, &Vector4::zeros()), 0);
        let e = Vector4::new(1.0, 0.0, 0.0, 0.0);
        assert!(controllability_rank(&a, &e) < 4);
    }

    #[test]
    fn care_residual_small_and_sliding_stable() {
        let p = CarParams::default();
        let half_d2 = [DEFAULT_DELTA[0], DEFAULT_DELTA[1] / 2.0, DEFAULT_DELTA[2]];
        let half_d3 = [DEFAULT_DELTA[0], DEFAULT_DELTA[1], DEFAULT_DELTA[2] / 2.0];
        for ms in loads() {
            for delta in [DEFAULT_DELTA, half_d2, half_d3] {
                let d = design_osmc(&p, ms, delta).unwrap();
                assert!(
                    d.care_residual < 1e-9,
                    "ms {ms} delta {delta:?}: {}",
                    d.care_residual
                );
                for l in d.sliding_eigenvalues {
                    assert!(
                        l[0] < 0.0,
                        "ms {ms} delta {delta:?}: {:?}",
                        d.sliding_eigenvalues
                    );
                }
                assert!((d.cb - 1.0).abs() < 1e-12, "{}", d.cb);
                // P symmetric positive definite.
                let pm = Matrix3::from_fn(|i, j| d.p[i][j]);
                assert!((pm - pm.transpose()).norm() <= 1e-12 * pm.norm());
                assert!(pm.symmetric_eigenvalues().iter().all(|&l| l > 0.0));
            }
        }
    }

    /// Recomputes AN, QN and the CARE residual from scratch with plain arrays.
    #[test]
    fn independent_residual_and_surface() {
        let p = CarParams::default();
        for ms in loads() {
            let d = design_osmc(&p, ms, DEFAULT_DELTA).unwrap();
            let r = ms / p.mu;
            let a = [
                [0.0, 0.0, -1.0, 0.0],
                [0.0, 0.0, 1.0, -1.0],
                [p.kt / p.mu, 0.0, 0.0, 0.0],
                [0.0; 4],
            ];
            let bvec = [0.0, 0.0, -r, 1.0];
            let mut n = [[0.0; 4]; 4];
            let mut ni = [[0.0; 4]; 4];
            for i in 0..4 {
                n[i][i] = 1.0;
                ni[i][i] = 1.0;
            }
            n[2][3] = r;
            ni[2][3] = -r;
            let mul = |x: &[[f64; 4]; 4], y: &[[f64; 4]; 4]| {
                let mut z = [[0.0; 4]; 4];
                for i in 0..4 {
                    for j in 0..4 {
                        for k in 0..4 {
                            z[i][j] += x[i][k] * y[k][j];
                        }
                    }
                }
                z
            };
            // N N^-1 = I.
            let id = mul(&n, &ni);
            for (i, row) in id.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    assert_eq!(*v, if i == j { 1.0 } else { 0.0 });
                }
            }
            let an = mul(&mul(&n, &a), &ni);
            let mut q = [[0.0; 4]; 4];
            q[0][0] = DEFAULT_DELTA[0];
            q[1][1] = DEFAULT_DELTA[1];
            q[3][3] = DEFAULT_DELTA[2];
            let mut nit = [[0.0; 4]; 4];
            for i in 0..4 {
                for j in 0..4 {
                    nit[i][j] = ni[j][i];
                }
            }
            let qn = mul(&mul(&nit, &q), &ni);
            let pp = d.p;
            // Res = P AN11 + AN11^T P - P AN12 AN12^T P / QN22 + QN11.
            let mut pb = [0.0; 3]; // P AN12
            for i in 0..3 {
                for k in 0..3 {
                    pb[i] += pp[i][k] * an[k][3];
                }
            }
            let mut res = 0.0f64;
            let mut scale = 0.0f64;
            for i in 0..3 {
                for j in 0..3 {
                    let mut pa = 0.0;
                    let mut atp = 0.0;
                    for k in 0..3 {
                        pa += pp[i][k] * an[k][j];
                        atp += an[k][i] * pp[k][j];
                    }
                    let quad = pb[i] * pb[j] / qn[3][3];
                    let v = pa + atp - quad + qn[i][j];
                    res = res.max(v.abs());
                    scale = scale
                        .max(pa.abs())
                        .max(atp.abs())
                        .max(quad.abs())
                        .max(qn[i][j].abs());
                }
            }
            assert!(
                res <= 1e-10 * scale,
                "ms {ms}: max |Res| = {res:e}, scale {scale:e}"
            );
            // S0 = AN12^T P / QN22 and C = [S0, 1] N.
            let s0 = [pb[0] / qn[3][3], pb[1] / qn[3][3], pb[2] / qn[3][3]];
            let srow = [s0[0], s0[1], s0[2], 1.0];
            for (j, (s_mine, s_theirs)) in s0.iter().zip(d.s0).enumerate() {
                assert!(
                    (s_mine - s_theirs).abs() <= 1e-9 * s_mine.abs().max(1.0),
                    "S0[{j}]"
                );
            }
            for (j, c_theirs) in d.c.iter().enumerate() {
                let cj: f64 = (0..4).map(|k| srow[k] * n[k][j]).sum();
                assert!((cj - c_theirs).abs() <= 1e-9 * cj.abs().max(1.0), "C[{j}]");
            }
            let cb: f64 = (0..4).map(|k| d.c[k] * bvec[k]).sum();
            assert!((cb - 1.0).abs() < 1e-12, "C B = {cb}");
            for (j, e_theirs) in d.e.iter().enumerate() {
                let ej: f64 = (0..4).map(|k| d.c[k] * a[k][j]).sum::<f64>() / cb;
                assert!((ej - e_theirs).abs() <= 1e-9 * ej.abs().max(1.0), "E[{j}]");
            }
        }
    }

    #[test]
    fn surface_depends_on_ms() {
        let p = CarParams::default();
        let [m0, _, m2] = loads();
        let d0 = design_osmc(&p, m0, DEFAULT_DELTA).unwrap();
        let d2 = design_osmc(&p, m2, DEFAULT_DELTA).unwrap();
        assert!((d0.c[3] - d2.c[3]).abs() > 1e-6 * d0.c[3].abs());
        assert_eq!(d0.ms, m0);
    }

    #[test]
    fn invalid_inputs_are_rejected() {
        let p = CarParams::default();
        let ms = p.ms(DS0_UNLOADED);
        let bad_deltas = [
            [f64::NAN, 1.0, 1.0],
            [1.0, -1.0, 1.0],
            [1.0, 1.0, 0.0],
            [1.0, 1.0, -5.0],
            [1.0, 1.0, f64::INFINITY],
        ];
        for delta in bad_deltas {
            assert!(
                matches!(
                    design_osmc(&p, ms, delta),
                    Err(DesignError::InvalidInput(_))
                ),
                "{delta:?}"
            );
        }
        for m in [f64::NAN, -1.0, 0.0, f64::INFINITY] {
            assert!(matches!(
                design_osmc(&p, m, DEFAULT_DELTA),
                Err(DesignError::InvalidInput(_))
            ));
        }
        let mut bad = p;
        bad.mu = 0.0;
        assert!(matches!(
            design_osmc(&bad, ms, DEFAULT_DELTA),
            Err(DesignError::InvalidInput(_))
        ));
        bad = p;
        bad.kt = f64::NAN;
        assert!(matches!(
            design_osmc(&bad, ms, DEFAULT_DELTA),
            Err(DesignError::InvalidInput(_))
        ));
        // Degenerate but valid: no state weight at all (d1 = d2 = 0) leaves the oscillator
        // undetectable (imaginary-axis Hamiltonian eigenvalues): an error, not a panic.
        let r = design_osmc(&p, ms, [0.0, 0.0, 1.0]);
        assert!(
            matches!(
                r,
                Err(DesignError::NoStabilizingSolution(_)) | Err(DesignError::ResidualTooLarge(_))
            ),
            "{r:?}"
        );
        println!("d1 = d2 = 0: {r:?}");
        assert!(!format!("{}", r.unwrap_err()).is_empty());
        // Extreme weights: still no panic.
        for delta in [
            [1e-300, 1e-300, 1e300],
            [1e300, 1e300, 1e-300],
            [1e-3, 0.0, 1e12],
        ] {
            let _ = design_osmc(&p, ms, delta);
        }
        let nan = iosmc_closed_loop_eigenvalues(&p, f64::NAN, G_IOSMC, 1.0, 0.001);
        assert!(nan.iter().flatten().all(|v| v.is_nan()));
    }

    /// Tolerance 0.1 on each of re and im (and 0.01 on the reaching mode).
    #[test]
    fn iosmc_unloaded_matches_spec() {
        let p = CarParams::default();
        let ms = p.ms(DS0_UNLOADED);
        assert!((ms - 1241.96).abs() < 0.01);
        let ev = iosmc_closed_loop_eigenvalues(&p, ms, G_IOSMC, 1.0, 0.001);
        let expect = [(-18.4, 66.2), (-18.4, -66.2), (-4.5, 5.0), (-4.5, -5.0)];
        for (re, im) in expect {
            assert!(
                ev.iter().any(|l| near(*l, re, im, 0.1)),
                "{re}{im:+}i not in {ev:?}"
            );
        }
        assert!(ev.iter().any(|l| near(*l, -1.005, 0.0, 0.01)), "{ev:?}");
        assert!(ev.iter().all(|l| l[0] < 0.0));
    }

    /// "G implies ms = 1250.1 kg": the mass at which the reaching mode is exactly -lambda_a = -1
    /// (found by bisection; tolerance 0.1 kg).
    #[test]
    fn iosmc_gain_implies_ms() {
        let p = CarParams::default();
        let reaching = |ms: f64| {
            let ev = iosmc_closed_loop_eigenvalues(&p, ms, G_IOSMC, 1.0, 0.001);
            // The real eigenvalue closest to -1.
            ev.iter()
                .filter(|l| l[1] == 0.0)
                .map(|l| l[0])
                .fold(f64::NAN, |acc, x| {
                    if acc.is_nan() || (x + 1.0).abs() < (acc + 1.0).abs() {
                        x
                    } else {
                        acc
                    }
                })
        };
        let (mut lo, mut hi) = (1200.0, 1300.0);
        assert!(reaching(lo) < -1.0 && reaching(hi) > -1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if reaching(mid) < -1.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        println!("reaching mode = -1 at ms = {lo:.4}");
        assert!((lo - 1250.1).abs() < 0.1, "{lo}");
    }

    /// Tolerance 0.05 on re and im.
    #[test]
    fn iosmc_full_load_has_unstable_pair() {
        let p = CarParams::default();
        let ev = iosmc_closed_loop_eigenvalues(&p, p.ms(DS0_FULL), G_IOSMC, 1.0, 0.001);
        assert!(ev.iter().any(|l| near(*l, 0.40, 6.89, 0.05)), "{ev:?}");
        assert!(ev.iter().any(|l| near(*l, 0.40, -6.89, 0.05)), "{ev:?}");
    }

    /// Prints the designs (run with --nocapture).
    #[test]
    fn print_designs() {
        let p = CarParams::default();
        for ds0 in [DS0_UNLOADED, -0.1519, DS0_HALF, DS0_FULL] {
            let ms = p.ms(ds0);
            let d = design_osmc(&p, ms, DEFAULT_DELTA).unwrap();
            println!("ds0 = {ds0}, ms = {ms:.6}");
            println!("  C  = {:?}", d.c);
            println!("  S0 = {:?}", d.s0);
            println!("  P  = {:?}", d.p);
            println!("  sliding eigenvalues = {:?}", d.sliding_eigenvalues);
            println!("  open-loop eigenvalues = {:?}", d.open_loop_eigenvalues);
            println!(
                "  CARE residual = {:e}, rank = {}, CB = {}",
                d.care_residual, d.controllability_rank, d.cb
            );
            println!("  E = {:?}", d.e);
            let ev = iosmc_closed_loop_eigenvalues(&p, ms, G_IOSMC, 1.0, 0.001);
            println!("  IOSMC eigenvalues = {ev:?}");
            assert!(d.care_residual < 1e-9);
        }
    }
}
