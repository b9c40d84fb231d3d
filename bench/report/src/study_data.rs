//! The data of the study's figures (`bench study`'s `reports/thesis/*.svg`): what its claims
//! compute for them, and their file names. The study fills it; [`crate::figures::study`] draws it.

use qc_analysis::stats::Summary;

/// PSD bands (f, S, |Wk|^2 S) of `report::psd_bands`.
pub type PsdBands = Vec<(f64, f64, f64)>;
/// (label, one seed's PSD bands, the mean PSD bands over the seeds, the mean a_w).
pub type PsdSeries = (String, PsdBands, PsdBands, f64);
/// (metric label, [(series label, paired ratio, the thesis's ratio)]).
pub type RatioGroup = (String, Vec<(String, Summary, f64)>);
/// (noise form, one band per load).
pub type Ds0Panel = (String, Vec<Ds0Band>);

/// The figures' file names (in the report's folder), which the claims name and
/// `figures::study` draws.
pub const FIG_PSD: &str = "psd.svg";
pub const FIG_DS0: &str = "ds0.svg";
pub const FIG_GRID: &str = "load_grid.svg";
pub const FIG_RATIOS: &str = "table_7_3_ratios.svg";
pub const FIGURES: [&str; 4] = [FIG_PSD, FIG_DS0, FIG_GRID, FIG_RATIOS];

/// What the figures draw.
pub struct FigureData {
    /// (label, one seed's PSD bands, mean PSD bands over seeds, mean a_w) for passive, OSMC,
    /// IOSMC on road B; and the seed shown.
    pub psd: Vec<PsdSeries>,
    pub psd_seed: u64,
    /// Per noise form, per load: (load label, true d_s0 m, time s, median, p10, p90) of the
    /// estimate over the seeds.
    pub ds0: Vec<Ds0Panel>,
    /// Table 7.4: means [real][assumed] and paired ratios to the row's diagonal (mean, lo, hi).
    pub grid_means: [[f64; 3]; 3],
    pub grid_ratios: [[Summary; 3]; 3],
    pub grid_thesis: [[f64; 3]; 3],
    /// Table 7.3 ratios: (metric label, [(series label, summary, thesis ratio)]).
    pub ratios: Vec<RatioGroup>,
}

pub struct Ds0Band {
    pub label: String,
    pub true_ds0: f64,
    pub t: Vec<f64>,
    pub p50: Vec<f64>,
    pub p10: Vec<f64>,
    pub p90: Vec<f64>,
}
