//! The linear analysis the design rests on: eigenvalues by a bounded real Schur iteration, the
//! controllability rank and the PBH stabilisability test.

use nalgebra::{Complex, Matrix3, Matrix4, SMatrix, Schur, Vector3, Vector4, SVD};

use super::{DesignError, LINALG_MAX_ITER, RANK_RTOL};

/// Sorts eigenvalues [re, im] by re, then im.
fn sort_eigs<const D: usize>(mut e: [[f64; 2]; D]) -> [[f64; 2]; D] {
    e.sort_by(|x, y| x[0].total_cmp(&y[0]).then(x[1].total_cmp(&y[1])));
    e
}

macro_rules! eigen_fn {
    ($name:ident, $d:literal) => {
        /// Eigenvalues [re, im] (sorted by re then im) by a bounded real Schur iteration;
        /// None if the matrix is not finite or the iteration does not converge.
        pub(super) fn $name(m: &SMatrix<f64, $d, $d>) -> Option<[[f64; 2]; $d]> {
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
pub(super) fn controllability_rank(a: &Matrix4<f64>, b: &Vector4<f64>) -> usize {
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
pub(super) fn is_stabilizable(a: &Matrix3<f64>, b: &Vector3<f64>) -> Result<bool, DesignError> {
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
