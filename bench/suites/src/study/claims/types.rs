//! What the claims are answered with: a claim, a section of the report, the study, and the data
//! its figures draw.

use crate::study::verdict::{verdict, Rule, Verdict};
use qc_analysis::fmt::fmt_summary;
use qc_analysis::stats::Summary;

/// One claim and its answer.
#[derive(Debug, Clone)]
pub struct Claim {
    /// Short handle, e.g. "7.3 a_w OSMC/passive".
    pub id: String,
    /// The thesis's statement, in a few words.
    pub claim: String,
    pub thesis: f64,
    /// The thesis's value as printed (or the statement's value, e.g. "< 1 %").
    pub thesis_text: String,
    pub bench: Summary,
    /// Replaces the summary in the tables (e.g. a list of eigenvalues).
    pub bench_text: Option<String>,
    pub rule: Rule,
    pub verdict: Verdict,
    pub why: String,
    /// Quoted in the summary table.
    pub headline: bool,
    /// The same claim under the second reading of the estimator (`noise_form = "tau"`; the
    /// claim's own answer is the thesis's equations as printed, `tau2`), for the claims whose
    /// numbers the estimator makes.
    pub alt: Option<Reading>,
}

/// A claim's answer under another reading: the bench's value, its verdict and its why.
#[derive(Debug, Clone)]
pub struct Reading {
    pub bench: Summary,
    pub bench_text: Option<String>,
    pub verdict: Verdict,
    pub why: String,
}

impl Reading {
    pub fn bench_str(&self) -> String {
        self.bench_text
            .clone()
            .unwrap_or_else(|| fmt_summary(&self.bench))
    }
}

impl Claim {
    pub(super) fn new(
        id: impl Into<String>,
        claim: impl Into<String>,
        thesis_text: impl Into<String>,
        thesis: f64,
        bench: Summary,
        rule: Rule,
        why: impl Into<String>,
    ) -> Claim {
        Claim {
            id: id.into(),
            claim: claim.into(),
            thesis,
            thesis_text: thesis_text.into(),
            verdict: verdict(&rule, thesis, &bench),
            bench,
            bench_text: None,
            rule,
            why: why.into(),
            headline: false,
            alt: None,
        }
    }
    /// This claim's answer as a reading (to pair it with the same claim under another one).
    pub fn reading(&self) -> Reading {
        Reading {
            bench: self.bench,
            bench_text: self.bench_text.clone(),
            verdict: self.verdict,
            why: self.why.clone(),
        }
    }
    /// Every reading of the claim: its own, and the alternative if it has one.
    pub fn readings(&self) -> Vec<Reading> {
        let mut v = vec![self.reading()];
        v.extend(self.alt.clone());
        v
    }
    /// The verdict under the alternative reading (its own when it has none).
    pub fn alt_verdict(&self) -> Verdict {
        self.alt.as_ref().map_or(self.verdict, |a| a.verdict)
    }
    pub(super) fn headline(mut self) -> Claim {
        self.headline = true;
        self
    }
    pub(super) fn headline_if(self, yes: bool) -> Claim {
        if yes {
            self.headline()
        } else {
            self
        }
    }
    /// The bench's value as shown in the tables.
    pub fn bench_str(&self) -> String {
        self.bench_text
            .clone()
            .unwrap_or_else(|| fmt_summary(&self.bench))
    }
}

/// A figure of a section: file name and caption.
#[derive(Debug, Clone)]
pub struct Figure {
    pub file: &'static str,
    pub caption: String,
}

/// One section of the report (one thesis table or the combined run).
#[derive(Debug, Clone, Default)]
pub struct Section {
    pub title: String,
    pub intro: String,
    pub claims: Vec<Claim>,
    /// Diagnostic tables and text (Markdown), shown after the claims.
    pub details: Vec<String>,
    pub figures: Vec<Figure>,
}

/// Every section, and the data the figures need.
pub struct Study {
    pub sections: Vec<Section>,
    pub figs: FigureData,
}

// The data of the study's figures is qc-report's (which draws them).
pub use qc_report::study_data::{
    Ds0Band, Ds0Panel, FigureData, PsdBands, PsdSeries, RatioGroup, FIGURES, FIG_DS0, FIG_GRID,
    FIG_PSD, FIG_RATIOS,
};
