//! Small helpers the claim modules share: the loads and noise forms of the study's cases, the
//! metric the tables judge (a_w), shares, paired changes, quantiles and percent formatting.

use super::types::Section;
use super::ClaimsError;
use crate::study::cases::Run;
use qc_analysis::fmt::fmt_sig;
use qc_analysis::stats::{paired_ratios, Summary};
use qc_stages::score::RunMetrics;

pub(super) const LOADS: [(&str, &str); 3] = [
    ("unloaded", "\"unloaded\""),
    ("half", "\"half\""),
    ("full", "\"full\""),
];
pub(super) const FORMS: [&str; 3] = ["tau2", "tau", "unit"];

pub(super) fn q(s: &str) -> String {
    format!("\"{s}\"")
}

pub(super) fn aw(m: &RunMetrics) -> f64 {
    m.accel_iso_rms_psd
}

pub(super) fn share(runs: &[Run], pred: impl Fn(&Run) -> bool) -> Summary {
    let v: Vec<f64> = runs
        .iter()
        .map(|r| if pred(r) { 1.0 } else { 0.0 })
        .collect();
    Summary::of(&v)
}

pub(super) fn pct_change(a: &[f64], b: &[f64]) -> Vec<f64> {
    paired_ratios(a, b)
        .into_iter()
        .map(|r| 100.0 * (r - 1.0))
        .collect()
}

/// The p-quantile (linear interpolation) of `v`.
pub(super) fn quantile(v: &[f64], p: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    let x = p * (s.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x - x.floor());
    if i + 1 < s.len() {
        s[i] * (1.0 - f) + s[i + 1] * f
    } else {
        s[i]
    }
}

pub(super) fn pct(x: f64) -> String {
    format!("{} %", fmt_sig(100.0 * x, 3))
}

/// The estimator's two readings the report shows side by side (docs/model.md section 5): the
/// thesis's W Q Wᵀ as printed, the claims' own answer, and τ Q, their alternative.
pub(super) const PRINTED: &str = "tau2";
pub(super) const ALT: &str = "tau";

/// The section built under [`PRINTED`] with every claim paired with the same claim of the
/// section built under [`ALT`] (the same claims in the same order), and the alternative's
/// details after its own.
pub(super) fn pair(mut a: Section, b: Section) -> Result<Section, ClaimsError> {
    if a.claims.len() != b.claims.len() {
        return Err(ClaimsError::ClaimCount {
            title: a.title,
            printed: a.claims.len(),
            alt: b.claims.len(),
        });
    }
    for (x, y) in a.claims.iter_mut().zip(&b.claims) {
        if x.id != y.id {
            return Err(ClaimsError::ClaimOrder {
                title: a.title.clone(),
                printed: x.id.to_string(),
                alt: y.id.to_string(),
            });
        }
        x.alt = Some(y.reading());
    }
    for d in b.details {
        a.details
            .push(format!("*The same with `noise_form = \"{ALT}\"`:* {d}"));
    }
    Ok(a)
}
