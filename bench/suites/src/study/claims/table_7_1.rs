//! Table 7.1: the linear against the non-linear spring on roads B-E, with the diagnostics of the
//! absolute level (the road's spatial PSD against ISO 8608, the unweighted RMS).

use super::helpers::{aw, pct, pct_change, q};
use super::types::{Claim, Section};
use super::why::{moves, side, within_sym};
use super::ClaimsError;
use crate::study::cases::{CaseRuns, StudyRuns, ISO_SPRING, SPRING};
use crate::study::verdict::Rule;
use qc_analysis::fmt::{fmt_sig, fmt_summary, md_table};
use qc_analysis::stats::Summary;
use qc_stages::metrics::one_sided_psd;
use qc_stages::road::RoadClass;
use qc_stages::score::FS_HZ;

const T71_CLASSES: [(&str, RoadClass, f64, f64, f64); 4] = [
    ("B", RoadClass::B, 0.4332, 0.4292, -0.9250),
    ("C", RoadClass::C, 0.8627, 0.8544, -0.9633),
    ("D", RoadClass::D, 1.7239, 1.7061, -1.0344),
    ("E", RoadClass::E, 3.4519, 3.4102, -1.2077),
];

/// The road's spatial PSD Phi(Omega) (m^3, per rad/m) measured from zr, against the ISO 8608
/// class level Gd(Omega0) (Omega / Omega0)^-2: the mean ratio over the bins of each band.
fn road_psd_ratio(zr: &[f64], class: RoadClass, speed: f64, band: (f64, f64)) -> f64 {
    let (f, s) = one_sided_psd(zr, FS_HZ);
    let mut acc = (0.0, 0usize);
    for (&fi, &si) in f.iter().zip(&s) {
        let omega = 2.0 * std::f64::consts::PI * fi / speed;
        if omega < band.0 || omega >= band.1 {
            continue;
        }
        let phi = si * speed / (2.0 * std::f64::consts::PI);
        let iso = class.gd0() * omega.powi(-2);
        acc.0 += phi / iso;
        acc.1 += 1;
    }
    acc.0 / acc.1.max(1) as f64
}

const OMEGA_BANDS: [(f64, f64); 3] = [(0.05, 0.5), (0.5, 5.0), (5.0, 25.0)];

/// What one road class adds besides its claims: the paired change per seed and its rows of the
/// two diagnostic tables.
struct ClassRows {
    change: Vec<f64>,
    level_row: Vec<String>,
    road_row: Vec<String>,
}

/// The section of Table 7.1.
pub(super) fn section(st: &StudyRuns) -> Result<Section, ClaimsError> {
    let mut sec = Section {
        title: "Table 7.1: linear against non-linear spring, roads B-E".into(),
        intro: "Passive car (unloaded: the same sprung mass on both springs), 10 s on roads B-E, with the cubic spring (k2s = 32000 N/m³) and the linear one (k2s = 0). The change is the per-seed paired change of the Wk-weighted RMS, linear against non-linear, in %.".into(),
        ..Default::default()
    };
    let mut changes: Vec<Vec<f64>> = Vec::new();
    let mut level_rows = Vec::new();
    let mut road_rows = Vec::new();
    for (cls, class, t_nl, _t_lin, t_change) in T71_CLASSES {
        let rows = class_claims(st, &mut sec, cls, class, t_nl, t_change)?;
        changes.push(rows.change);
        level_rows.push(rows.level_row);
        road_rows.push(rows.road_row);
    }
    sec.claims.push(growth_claim(&changes[3], &changes[0]));
    sec.details.push(level_details(&level_rows));
    sec.details.push(road_details(st, &road_rows));
    Ok(sec)
}

/// The claims of one road class (the change, on B the 1 % bound, the a_w level) and its rows.
fn class_claims(
    st: &StudyRuns,
    sec: &mut Section,
    cls: &str,
    class: RoadClass,
    t_nl: f64,
    t_change: f64,
) -> Result<ClassRows, ClaimsError> {
    let nl = st.get(SPRING, &[("road.class", &q(cls)), ("plant.k2s", "32000.0")])?;
    let lin = st.get(SPRING, &[("road.class", &q(cls)), ("plant.k2s", "0.0")])?;
    let ch = pct_change(&nl.metric(aw), &lin.metric(aw));
    let s = Summary::of(&ch);
    sec.claims.push(
        Claim::new(
            format!("7.1 {cls}: change, linear spring"),
            format!("road {cls}: a_w changes by {t_change} % with the linear spring"),
            format!("{t_change} %"),
            t_change,
            s,
            Rule::Effect { reference: 0.0 },
            change_why(nl, &s),
        )
        .headline_if(cls == "B" || cls == "E"),
    );
    if cls == "B" {
        sec.claims.push(Claim::new(
            "7.1 B: |change| < 1 %",
            "road B: the change is below 1 % (the spring can be taken as linear)",
            "< 1 %",
            f64::NAN,
            s,
            Rule::Within { lo: -1.0, hi: 1.0 },
            format!("The paired change: {}.", within_sym(&s, 1.0, " %")),
        ));
    }
    let wk = Summary::of(&nl.metric(aw));
    let raw = Summary::of(&nl.metric(|m| m.accel_rms));
    sec.claims.push(Claim::new(
        format!("7.1 {cls}: a_w level"),
        format!("road {cls}: Wk-weighted RMS of the non-linear car is {t_nl} m/s²"),
        format!("{t_nl} m/s²"),
        t_nl,
        wk,
        Rule::Level,
        format!(
            "The bench's Wk-weighted RMS is {} of the thesis's, its unweighted RMS ({} m/s²) {} of it: which reading of the thesis's level fits is scored against all of its absolute values in the section on the absolute level, not on this value alone.",
            fmt_sig(wk.mean / t_nl, 3),
            fmt_sig(raw.mean, 4),
            fmt_sig(raw.mean / t_nl, 3)
        ),
    ).headline_if(cls == "B"));
    let mut level_row = vec![
        cls.to_string(),
        format!("{t_nl}"),
        fmt_summary(&wk),
        fmt_sig(wk.mean / t_nl, 3),
        fmt_summary(&raw),
        fmt_sig(raw.mean / t_nl, 3),
        fmt_summary(&Summary::of(&nl.metric(|m| m.accel_iso_rms_time))),
    ];
    let iso = Summary::of(&st.get(ISO_SPRING, &[("road.class", &q(cls))])?.metric(aw));
    level_row.extend([fmt_summary(&iso), fmt_sig(iso.mean / t_nl, 3)]);
    let mut road_row = vec![cls.to_string(), format!("{}", class.gd0() * 1e6)];
    for b in OMEGA_BANDS {
        road_row.push(fmt_summary(&Summary::of(&road_psd_ratios(nl, class, b))));
    }
    Ok(ClassRows {
        change: ch,
        level_row,
        road_row,
    })
}

/// The why of a change claim: its side of 0, and how much softer the linear spring is around
/// the static point (3 k2s d_s0² of k1s).
fn change_why(nl: &CaseRuns, s: &Summary) -> String {
    let car = nl.case.scenario.plant.car();
    let ds0 = nl.case.scenario.plant.ds0();
    format!(
        "a_w {} with the linear spring ({}); around the static point the linear spring is softer by 3 k2s d_s0² = {} of k1s.",
        moves(s, 0.0),
        side(s, 0.0),
        pct(3.0 * car.k2s * ds0 * ds0 / car.k1s)
    )
}

/// Per seed of a case, the road's PSD ratio to its ISO class over one band of Omega.
fn road_psd_ratios(c: &CaseRuns, class: RoadClass, band: (f64, f64)) -> Vec<f64> {
    let speed = c.case.scenario.road.speed;
    c.runs
        .iter()
        .map(|run| road_psd_ratio(&run.zr, class, speed, band))
        .collect()
}

/// The change on road E minus the change on road B, per seed.
fn growth_claim(change_e: &[f64], change_b: &[f64]) -> Claim {
    let grow: Vec<f64> = change_e.iter().zip(change_b).map(|(e, b)| e - b).collect();
    let g = Summary::of(&grow);
    Claim::new(
        "7.1: change grows with roughness",
        "the change grows in size from road B to road E",
        "-1.2077 - (-0.9250) = -0.2827 pp",
        -1.2077 + 0.9250,
        g,
        Rule::Effect { reference: 0.0 },
        format!(
            "Per seed, the change on road E minus the change on road B (percentage points): {}.",
            side(&g, 0.0)
        ),
    )
    .headline()
}

/// The diagnostic table of the absolute level.
fn level_details(level_rows: &[Vec<String>]) -> String {
    format!(
        "**Absolute level.** The thesis's values against the bench's Wk-weighted RMS (PSD and time-domain methods) and the bench's unweighted RMS of the same runs (non-linear spring, the thesis's road; mean ± sd [95 % CI] over the seeds), and in the last two columns the same car on the ISO 8608 road of the class (`road.form = \"iso8608\"`, scenario `{ISO_SPRING}`, the same seeds but another road realisation):\n\n{}",
        md_table(
            &["road", "thesis (m/s²)", "bench a_w, PSD (m/s²)", "bench a_w / thesis", "bench unweighted RMS (m/s²)", "unweighted / thesis", "bench a_w, time filter", "bench a_w, ISO road (m/s²)", "ISO road / thesis"],
            level_rows
        )
    )
}

/// The road's PSD against ISO 8608 (its cause: docs/model.md section 3).
fn road_details(st: &StudyRuns, road_rows: &[Vec<String>]) -> String {
    let lvl = |k: usize| -> f64 {
        let nl = st
            .get(SPRING, &[("road.class", "\"B\""), ("plant.k2s", "32000.0")])
            .ok();
        nl.map(|c| Summary::of(&road_psd_ratios(c, RoadClass::B, OMEGA_BANDS[k])).mean)
            .unwrap_or(f64::NAN)
    };
    format!(
        "**The road's level.** The road's spatial PSD Φ(Ω), measured from the generated zr of the same runs (periodogram, Ω = 2π f / V), against the ISO 8608 class level Gd(Ω0) (Ω/Ω0)⁻² with Ω0 = 1 rad/m: the mean ratio measured / ISO over the bins of three bands of Ω (at 20 m/s, 0.05-0.5 rad/m is 0.16-1.6 Hz, 0.5-5 rad/m is 1.6-16 Hz, 5-25 rad/m is 16-80 Hz):\n\n{}\n\nOn road B the road of eq 6.7 / 6.12 has {} of the class's PSD at Ω 0.05-0.5 rad/m, {} at 0.5-5 rad/m and {} at 5-25 rad/m; each class step quadruples Gd, so the ratios are those of road B on every class. Why the thesis's generator gives this level is derived in docs/model.md section 3. What a road at the class's level would make of a_w is one of the readings scored in the section on the absolute level.",
        md_table(
            &["road", "Gd(Ω0) (1e-6 m³)", "Φ/ISO, Ω 0.05-0.5 rad/m", "Φ/ISO, Ω 0.5-5", "Φ/ISO, Ω 5-25"],
            road_rows
        ),
        fmt_sig(lvl(0), 3),
        fmt_sig(lvl(1), 3),
        fmt_sig(lvl(2), 3),
    )
}
