//! Table 7.4: the wrong load in the controller (the real load against the one it assumes), and
//! the conclusions 3 and 4 of section 7.5 that rest on the same grid.

use super::helpers::{aw, q, LOADS};
use super::types::{Claim, Figure, Section};
use super::why::{moves, side};
use super::ClaimsError;
use crate::study::cases::{CaseRuns, StudyRuns, LOAD_GRID};
use crate::study::verdict::Rule;
use qc_analysis::fmt::{fmt_sig, fmt_summary, md_table};
use qc_analysis::stats::{paired_ratio, Summary};

/// A value per cell of the grid, [real load][assumed load].
type Grid3<T> = [[T; 3]; 3];

/// The thesis's mean a_w, [real load][assumed load].
const T74: Grid3<f64> = [
    [0.3449, 0.4358, 0.4325],
    [0.3195, 0.3254, 0.3854],
    [0.2911, 0.2982, 0.3083],
];

const GRID_HEADER: [&str; 4] = ["real \\ assumed", "unloaded", "half", "full"];

/// The grid's case for the real load r and the assumed load a (indices into `LOADS`) with the
/// estimator's noise form `form`.
pub(super) fn cell<'a>(
    st: &'a StudyRuns,
    r: usize,
    a: usize,
    form: &str,
) -> Result<&'a CaseRuns, ClaimsError> {
    st.get(
        LOAD_GRID,
        &[
            ("plant.load", LOADS[r].1),
            ("estimator.assumed_load", LOADS[a].1),
            ("estimator.noise_form", &q(form)),
        ],
    )
}

fn defl(c: &CaseRuns) -> Vec<f64> {
    c.metric(|m| m.susp_defl_rms_mm)
}

/// The grid's numbers: mean a_w and paired ratios to the row's diagonal, and the rows of the
/// three detail tables.
struct Grid {
    means: Grid3<f64>,
    ratios: Grid3<Summary>,
    mean_rows: Vec<Vec<String>>,
    ratio_rows: Vec<Vec<String>>,
    defl_rows: Vec<Vec<String>>,
}

/// The section of Table 7.4, and the figure's means, ratios and the thesis's means.
#[allow(clippy::type_complexity)]
pub(super) fn section(
    st: &StudyRuns,
    form: &str,
) -> Result<(Section, Grid3<f64>, Grid3<Summary>, Grid3<f64>), ClaimsError> {
    let mut sec = Section {
        title: "Table 7.4: the wrong load in the controller".into(),
        intro: "OSMC on road B, 10 s, no estimation phase: the real load (rows) against the load the controller (its sliding surface, its ms and its EKF) assumes (columns), with the process noise of each reading (`tau2` and `tau` in two columns). Ratios are per-seed paired ratios to the row's diagonal cell (the same car and road).".into(),
        ..Default::default()
    };
    let g = grid(st, &mut sec, form)?;
    deflection_claims(st, &mut sec, form)?;
    for rl in [1usize, 2] {
        sec.claims.push(Claim::new(
            format!("7.5 conclusion 3: real {}, assumed unloaded", LOADS[rl].0),
            format!(
                "designing for the unloaded car increases a_w of the {} car",
                LOADS[rl].0
            ),
            "> 1",
            f64::NAN,
            g.ratios[rl][0],
            Rule::Direction {
                reference: 1.0,
                above: true,
            },
            format!(
                "The paired ratio of a_w: {}; the thesis's own Table 7.4 gives {} for it.",
                side(&g.ratios[rl][0], 1.0),
                fmt_sig(T74[rl][0] / T74[rl][rl], 4)
            ),
        ));
    }
    sec.details.push(format!(
        "**Means of a_w (m/s²)**, mean ± sd [95 % CI] (the thesis's value in parentheses); rows: the real load, columns: the load the controller assumes:\n\n{}",
        md_table(&GRID_HEADER, &g.mean_rows)
    ));
    sec.details.push(format!(
        "**Paired ratios of a_w to the diagonal** (the thesis's ratio in parentheses):\n\n{}",
        md_table(&GRID_HEADER, &g.ratio_rows)
    ));
    sec.details.push(format!(
        "**Paired ratios of the RMS suspension deflection to the diagonal:**\n\n{}",
        md_table(&GRID_HEADER, &g.defl_rows)
    ));
    sec.figures.push(Figure {
        file: super::types::FIG_GRID,
        caption: "Table 7.4 as heat maps: the mean a_w of each cell, and its paired ratio to the row's diagonal, with the thesis's values in parentheses.".into(),
    });
    Ok((sec, g.means, g.ratios, T74))
}

/// Every cell of the grid, with a claim for each off-diagonal cell.
fn grid(st: &StudyRuns, sec: &mut Section, form: &str) -> Result<Grid, ClaimsError> {
    let mut means = [[0.0; 3]; 3];
    let nan = Summary::of(&[]);
    let mut ratios = [[nan; 3]; 3];
    let mut mean_rows = Vec::new();
    let mut ratio_rows = Vec::new();
    let mut defl_rows = Vec::new();
    for r in 0..3 {
        let diag = cell(st, r, r, form)?;
        let mut mr = vec![LOADS[r].0.to_string()];
        let mut rr = vec![LOADS[r].0.to_string()];
        let mut dr = vec![LOADS[r].0.to_string()];
        for a in 0..3 {
            let c = cell(st, r, a, form)?;
            let s = Summary::of(&c.metric(aw));
            means[r][a] = s.mean;
            ratios[r][a] = paired_ratio(&diag.metric(aw), &c.metric(aw));
            mr.push(format!("{} ({})", fmt_summary(&s), T74[r][a]));
            rr.push(format!(
                "{} ({})",
                fmt_summary(&ratios[r][a]),
                fmt_sig(T74[r][a] / T74[r][r], 4)
            ));
            dr.push(fmt_summary(&paired_ratio(&defl(diag), &defl(c))));
            if a != r {
                sec.claims.push(wrong_load_claim(r, a, ratios[r][a]));
            }
        }
        mean_rows.push(mr);
        ratio_rows.push(rr);
        defl_rows.push(dr);
    }
    Ok(Grid {
        means,
        ratios,
        mean_rows,
        ratio_rows,
        defl_rows,
    })
}

/// The claim of the off-diagonal cell (r, a): a_w against the matched controller.
fn wrong_load_claim(r: usize, a: usize, ratio: Summary) -> Claim {
    let heavier = a > r;
    Claim::new(
        format!("7.4 real {}, assumed {}", LOADS[r].0, LOADS[a].0),
        if heavier {
            "a_w rises when the controller assumes a heavier load than the real one"
        } else {
            "a_w falls when the controller assumes a lighter load than the real one"
        },
        fmt_sig(T74[r][a] / T74[r][r], 4),
        T74[r][a] / T74[r][r],
        ratio,
        Rule::Effect { reference: 1.0 },
        format!(
            "Paired ratio to the matched controller of the same car: a_w {} ({}).",
            moves(&ratio, 1.0),
            side(&ratio, 1.0)
        ),
    )
    .headline_if(r == 0 && a == 2)
}

/// The suspension deflection's claims: the full car with the unloaded design (Table 7.4's
/// text), and conclusion 4 (designing for the full load).
fn deflection_claims(st: &StudyRuns, sec: &mut Section, form: &str) -> Result<(), ClaimsError> {
    let (full_unl, full_full) = (cell(st, 2, 0, form)?, cell(st, 2, 2, form)?);
    let r = paired_ratio(&defl(full_full), &defl(full_unl));
    sec.claims.push(
        Claim::new(
            "7.4 susp. defl., real full, assumed unloaded",
            "the RMS suspension deflection increases 2.67 times (real d_s0 -0.2 m, controller -0.15 m)",
            "2.67",
            2.67,
            r,
            Rule::Effect { reference: 1.0 },
            format!(
                "Paired ratio of the RMS suspension deflection to the matched controller: {}.",
                side(&r, 1.0)
            ),
        )
        .headline(),
    );
    for rl in [0usize, 1] {
        let r = paired_ratio(
            &defl(cell(st, rl, rl, form)?),
            &defl(cell(st, rl, 2, form)?),
        );
        sec.claims.push(Claim::new(
            format!("7.5 conclusion 4: real {}, assumed full", LOADS[rl].0),
            format!(
                "designing for the full load increases the suspension deflection of the {} car",
                LOADS[rl].0
            ),
            "> 1",
            f64::NAN,
            r,
            Rule::Direction {
                reference: 1.0,
                above: true,
            },
            format!(
                "Paired ratio of the RMS suspension deflection to the matched controller: {}.",
                side(&r, 1.0)
            ),
        ));
    }
    Ok(())
}
