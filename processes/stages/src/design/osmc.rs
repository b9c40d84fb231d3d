//! The OSMC design: the input checks, the regular form of the linearised car, the CARE's
//! sliding surface and what the controller needs from it (C, C B, E).

use nalgebra::{Matrix3, Matrix4, RowVector3, RowVector4, Vector3, Vector4};

use super::analysis::{controllability_rank, eigenvalues3, eigenvalues4, is_stabilizable};
use super::care::{care_relative_residual, solve_care};
use super::{linear_ab, DesignError, OsmcDesign, CARE_RESIDUAL_TOL};
use crate::params::CarParams;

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
    let rf = regular_form(&a, ms / p.mu, delta)?;

    if !is_stabilizable(&rf.an11, &rf.an12)? {
        return Err(DesignError::NotStabilizable);
    }

    let g = rf.an12 * rf.an12.transpose() / rf.qn22; // AN12 QN22^-1 AN12^T
    let p_care = solve_care(&rf.an11, &g, &rf.qn11)?;
    let care_residual = care_relative_residual(&rf.an11, &g, &rf.qn11, &p_care);
    if !care_residual.is_finite() {
        return Err(DesignError::NoStabilizingSolution(
            "non-finite residual".into(),
        ));
    }

    let (s0, sliding) = sliding_surface(&rf, &p_care)?;
    if care_residual > CARE_RESIDUAL_TOL {
        return Err(DesignError::ResidualTooLarge(care_residual));
    }

    // C = [S0, 1] N.
    let c_row: RowVector4<f64> = RowVector4::new(s0[0], s0[1], s0[2], 1.0) * rf.n;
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

/// The car in regular form: N, N^-1, the blocks AN11, AN12 of AN = N A N^-1 and QN11, QN22 of
/// QN = N^-T Q N^-1.
struct RegularForm {
    n: Matrix4<f64>,
    an11: Matrix3<f64>,
    an12: Vector3<f64>,
    qn11: Matrix3<f64>,
    qn22: f64,
}

/// The regular form for r = ms/mu and the weights; checks that QN12 is zero (the reduced CARE
/// applies) and QN22 > 0.
fn regular_form(a: &Matrix4<f64>, r: f64, delta: [f64; 3]) -> Result<RegularForm, DesignError> {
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
    Ok(RegularForm {
        n,
        an11,
        an12,
        qn11,
        qn22,
    })
}

/// S0 = QN22^-1 AN12^T P and the eigenvalues of the sliding motion AN11 - AN12 S0, which must
/// all have a negative real part.
fn sliding_surface(
    rf: &RegularForm,
    p_care: &Matrix3<f64>,
) -> Result<(RowVector3<f64>, [[f64; 2]; 3]), DesignError> {
    let s0: RowVector3<f64> = rf.an12.transpose() * p_care / rf.qn22;
    let acl = rf.an11 - rf.an12 * s0;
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
    Ok((s0, sliding))
}

/// The inputs' checks: finite mu, kt, ms > 0, d1, d2 >= 0, d3 > 0, and ms/mu, kt/mu in range.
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
