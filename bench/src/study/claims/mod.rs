//! The claims of the thesis's chapter 7, each answered with the bench's numbers: the thesis's
//! value, the bench's summary over seeds (paired by seed where two cases are compared), the
//! verdict of [`super::verdict`] and a short explanation; and the diagnostics that explain the
//! differences (tables in Markdown, built here next to the numbers they show).
//!
//! One module per thesis table (`table_7_1` .. `tables_7_5_to_7_7`) and the combined run
//! (`combined`); the types they fill in `types`, the small shared helpers in `helpers`.

mod combined;
mod helpers;
mod table_7_1;
mod table_7_2;
mod table_7_3;
mod table_7_4;
mod tables_7_5_to_7_7;
mod types;

pub use types::{
    Claim, Ds0Band, Ds0Panel, Figure, FigureData, PsdBands, PsdSeries, RatioGroup, Section, Study,
};

use super::cases::StudyRuns;

/// Builds every section from the runs.
pub fn build(st: &StudyRuns) -> Result<Study, String> {
    let s71 = table_7_1::section(st)?;
    let (s72, ds0_fig) = table_7_2::section(st)?;
    let (s73, psd, psd_seed, ratios) = table_7_3::section(st)?;
    let (s74, gm, gr, gt) = table_7_4::section(st)?;
    let s75 = tables_7_5_to_7_7::section();
    let s6 = combined::section(st)?;
    Ok(Study {
        sections: vec![s71, s72, s73, s74, s75, s6],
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
