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
//!
//! The modules: `osmc` (the OSMC design: input checks, regular form, surface), `care` (the CARE
//! solver and its residual), `analysis` (eigenvalues, controllability rank, the PBH test),
//! `iosmc` (the IOSMC's closed-loop eigenvalues).

mod analysis;
mod care;
mod iosmc;
mod osmc;
#[cfg(test)]
mod tests;

use nalgebra::{Matrix4, Vector4};

use crate::params::CarParams;

pub use iosmc::iosmc_closed_loop_eigenvalues;
pub use osmc::design_osmc;

/// Default OSMC weights delta = (d1, d2, d3) of Q = diag(d1, d2, 0, d3) (docs/model.md section 7).
pub const DEFAULT_DELTA: [f64; 3] = [35689.0, 27862.0, 10000.0];

/// Largest accepted relative CARE residual (see [`OsmcDesign::care_residual`]); above it
/// [`design_osmc`] returns [`DesignError::ResidualTooLarge`].
pub const CARE_RESIDUAL_TOL: f64 = 1e-9;

/// Relative singular-value threshold used for numerical ranks (controllability, PBH test):
/// a singular value counts if it exceeds `RANK_RTOL` times the largest one. Columns are
/// normalised to unit length before the SVD (which does not change the exact rank).
pub const RANK_RTOL: f64 = 1e-10;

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
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// (AN11, AN12) has an uncontrollable mode with non-negative real part (PBH test).
    #[error("OSMC design: (AN11, AN12) is not stabilisable")]
    NotStabilizable,
    /// The CARE has no stabilising solution, or the solver could not find it.
    #[error("OSMC design: no stabilising CARE solution: {0}")]
    NoStabilizingSolution(String),
    /// A solution was found but its relative residual (the value) exceeds [`CARE_RESIDUAL_TOL`].
    #[error("OSMC design: relative CARE residual {0:e} exceeds {tol:e}", tol = CARE_RESIDUAL_TOL)]
    ResidualTooLarge(f64),
    /// Non-finite or out-of-range parameters, mass or weights.
    #[error("OSMC design: invalid input: {0}")]
    InvalidInput(String),
}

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
