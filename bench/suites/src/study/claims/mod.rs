//! The claims of the thesis's chapter 7, each answered with the bench's numbers: the thesis's
//! value, the bench's summary over seeds (paired by seed where two cases are compared), the
//! verdict of [`super::verdict`] and a short explanation; and the diagnostics that explain the
//! differences (tables in Markdown, built here next to the numbers they show).
//!
//! One module per thesis table (`table_7_1` .. `tables_7_5_to_7_7`; Table 7.2's information
//! bound in `table_7_2_bound`), the combined run
//! (`combined`) and the readings of the absolute level (`absolute_level`); the types they fill
//! in `types`, the facts a why states built from the numbers in `why`, the small shared helpers
//! in `helpers`. A claim that depends on the estimator is answered under both readings of its
//! process noise (`tau2` as printed, and `tau`).

mod absolute_level;
mod combined;
mod error;
mod helpers;
mod table_7_1;
mod table_7_2;
mod table_7_2_bound;
mod table_7_3;
mod table_7_4;
mod tables_7_5_to_7_7;
mod types;
mod why;

pub use error::ClaimsError;
pub use types::{
    Claim, Ds0Band, Ds0Panel, Figure, FigureData, PsdBands, PsdSeries, RatioGroup, Reading,
    Section, Study, FIGURES, FIG_DS0, FIG_GRID, FIG_PSD, FIG_RATIOS,
};
pub use why::contradiction;

use helpers::{pair, ALT, PRINTED};

use super::cases::StudyRuns;

/// Builds every section from the runs.
pub fn build(st: &StudyRuns) -> Result<Study, ClaimsError> {
    let s71 = table_7_1::section(st)?;
    let (s72, ds0_fig) = table_7_2::section(st)?;
    let (s73, psd, psd_seed, ratios) = table_7_3::section(st, PRINTED)?;
    let s73 = pair(s73, table_7_3::section(st, ALT)?.0)?;
    let (s74, gm, gr, gt) = table_7_4::section(st, PRINTED)?;
    let s74 = pair(s74, table_7_4::section(st, ALT)?.0)?;
    let level = absolute_level::section(st)?;
    let s75 = tables_7_5_to_7_7::section();
    let s6 = pair(combined::section(st, PRINTED)?, combined::section(st, ALT)?)?;
    Ok(Study {
        sections: vec![s71, s72, s73, s74, level, s75, s6],
        figs: FigureData {
            psd,
            psd_seed,
            ds0: ds0_fig,
            grid_means: gm,
            grid_ratios: gr,
            grid_thesis: gt,
            ratios,
        },
    })
}

#[cfg(test)]
mod tests;
