//! Why the runs do not answer the claims.

use super::helpers::{ALT, PRINTED};

/// Why the runs do not answer the claims (the study folder's cases are not the ones the claims
/// read: bad input).
#[derive(Debug, thiserror::Error)]
pub enum ClaimsError {
    /// A case a claim reads is not among the runs.
    #[error("the study needs the case `{name} [{label}]`; its scenario file must sweep exactly these keys in this order")]
    NoCase { name: String, label: String },
    /// The two noise forms' sections have other numbers of claims.
    #[error(
        "{title}: {printed} claims with noise_form \"{}\" but {alt} with \"{}\"",
        PRINTED,
        ALT
    )]
    ClaimCount {
        title: String,
        printed: usize,
        alt: usize,
    },
    /// The two noise forms' sections have their claims in another order.
    #[error("{title}: claim `{printed}` paired with `{alt}`")]
    ClaimOrder {
        title: String,
        printed: String,
        alt: String,
    },
    /// A run of the bound's case has no fit of its window.
    #[error("{case} seed {seed}: no maximum-likelihood fit of its window")]
    NoFit { case: String, seed: u64 },
    /// An estimator's window is not the bound's, seed by seed.
    #[error("{case} [{label}] seed {seed}: its d_s0 window is not the one of {bound_case} [{bound_label}] seed {bound_seed} (the bound is of another window)")]
    OtherWindow {
        case: String,
        label: String,
        seed: u64,
        bound_case: String,
        bound_label: String,
        bound_seed: u64,
    },
    /// A run of a d_s0 case without its d_s0 phase.
    #[error("{case} [{label}] seed {seed}: no d_s0 phase")]
    NoPhase {
        case: String,
        label: String,
        seed: u64,
    },
    /// No seed's estimate of a load was accepted.
    #[error("Table 7.2 {load}, {what}: no accepted estimate")]
    NoAcceptedEstimate { load: String, what: String },
}
