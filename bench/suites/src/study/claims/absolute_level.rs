//! The absolute level of the thesis's a_w: every candidate reading, stated as a transformation
//! of the bench's metrics, scored against every absolute a_w the thesis prints (Table 7.1 B-E,
//! Table 7.3's passive, OSMC and IOSMC, the nine cells of Table 7.4) under both readings of the
//! estimator. No reading is declared from one value: each is judged by the ratio thesis / bench
//! over all of them.

use super::helpers::{aw, q, ALT, LOADS, PRINTED};
use super::table_7_3::suspension;
use super::table_7_4::cell;
use super::types::Section;
use super::ClaimsError;
use crate::study::cases::{CaseRuns, Run, StudyRuns, ISO_SPRING, ISO_SUSPENSIONS, SPRING};
use qc_analysis::fmt::{fmt_sig, fmt_summary, md_table};
use qc_analysis::stats::Summary;
use qc_stages::metrics::{one_sided_psd, wk_gain};
use qc_stages::road::RoadClass;
use qc_stages::score::FS_HZ;

/// A reading of the thesis's level: how it makes a value from one run of the bench.
#[derive(Clone, Copy, PartialEq)]
enum Hypothesis {
    /// The bench's a_w (Wk, the standard's filter, eq B.6 without the factor 2 on a one-sided PSD).
    Wk,
    /// The unweighted RMS of the sprung acceleration.
    Unweighted,
    /// eq B.6's factor 2 applied to the one-sided PSD the bench already integrates: √2 a_w.
    Sqrt2Wk,
    /// a_w on a road at its ISO 8608 class level: a_w times the factor a road at the class's PSD
    /// would raise it by (from the passive car's spectrum and the road's measured PSD per band).
    IsoRoadWk,
    /// The unweighted RMS on a road at the class level.
    IsoRoadUnweighted,
}

const HYPOTHESES: [Hypothesis; 5] = [
    Hypothesis::Wk,
    Hypothesis::Unweighted,
    Hypothesis::Sqrt2Wk,
    Hypothesis::IsoRoadWk,
    Hypothesis::IsoRoadUnweighted,
];

impl Hypothesis {
    fn name(self) -> &'static str {
        match self {
            Hypothesis::Wk => "Wk RMS (the bench's a_w)",
            Hypothesis::Unweighted => "unweighted RMS",
            Hypothesis::Sqrt2Wk => "√2 Wk RMS",
            Hypothesis::IsoRoadWk => "Wk RMS, road at its ISO level",
            Hypothesis::IsoRoadUnweighted => "unweighted RMS, road at its ISO level",
        }
    }
    fn formula(self) -> &'static str {
        match self {
            Hypothesis::Wk => "a_w = `accel_iso_rms_psd`",
            Hypothesis::Unweighted => "`accel_rms`",
            Hypothesis::Sqrt2Wk => "√2 a_w: eq B.6's 2 ∫ S df read on a one-sided S",
            Hypothesis::IsoRoadWk => "g_w a_w, g_w per seed from the passive car (below)",
            Hypothesis::IsoRoadUnweighted => "g_u `accel_rms`, g_u likewise unweighted",
        }
    }
    /// The reading's value of run `r`, the seed's road factors `g` = (g_w, g_u).
    fn value(self, r: &Run, g: (f64, f64)) -> f64 {
        match self {
            Hypothesis::Wk => aw(&r.m),
            Hypothesis::Unweighted => r.m.accel_rms,
            Hypothesis::Sqrt2Wk => std::f64::consts::SQRT_2 * aw(&r.m),
            Hypothesis::IsoRoadWk => g.0 * aw(&r.m),
            Hypothesis::IsoRoadUnweighted => g.1 * r.m.accel_rms,
        }
    }
}

/// Bands of f for the road factor: 5 per decade, 0.1-100 Hz.
const BANDS_PER_DECADE: f64 = 5.0;
const F_LO: f64 = 0.1;
const F_HI: f64 = 100.0;

/// How much a road at its ISO 8608 class level would raise the RMS of `acc` (Wk-weighted when
/// `weighted`), the car taken as linear: the response power of each band of f scaled by the
/// class's PSD over the road's measured PSD (`zr`, the same run) in that band.
fn iso_road_factor(acc: &[f64], zr: &[f64], class: RoadClass, speed: f64, weighted: bool) -> f64 {
    if acc.len() != zr.len() || acc.is_empty() {
        return f64::NAN;
    }
    let (f, sa) = one_sided_psd(acc, FS_HZ);
    let (_, sz) = one_sided_psd(zr, FS_HZ);
    let nb = ((F_HI / F_LO).log10() * BANDS_PER_DECADE).round() as usize;
    let mut bands = vec![(0.0f64, 0.0f64, 0usize); nb];
    for ((&fi, &a), &z) in f.iter().zip(&sa).zip(&sz) {
        if !(F_LO..F_HI).contains(&fi) {
            continue;
        }
        let b = (((fi / F_LO).log10() * BANDS_PER_DECADE).floor() as usize).min(nb - 1);
        let omega = 2.0 * std::f64::consts::PI * fi / speed;
        let phi = z * speed / (2.0 * std::f64::consts::PI);
        let w2 = if weighted { wk_gain(fi).powi(2) } else { 1.0 };
        bands[b].0 += w2 * a;
        bands[b].1 += phi / (class.gd0() * omega.powi(-2));
        bands[b].2 += 1;
    }
    let (mut raised, mut now) = (0.0, 0.0);
    for (power, ratio, n) in bands.into_iter().filter(|b| b.2 > 0) {
        raised += power / (ratio / n as f64);
        now += power;
    }
    (raised / now).sqrt()
}

/// One absolute a_w of the thesis and the bench's cases for it under each reading of the
/// estimator (the same case twice where the estimator does not enter).
struct Target<'a> {
    label: String,
    thesis: f64,
    cases: [&'a CaseRuns; 2],
}

/// The thesis's absolute a_w of Tables 7.1, 7.3 and 7.4.
fn targets(st: &StudyRuns) -> Result<Vec<Target<'_>>, ClaimsError> {
    let mut t = Vec::new();
    for (cls, thesis) in [("B", 0.4332), ("C", 0.8627), ("D", 1.7239), ("E", 3.4519)] {
        let c = st.get(SPRING, &[("road.class", &q(cls)), ("plant.k2s", "32000.0")])?;
        t.push(Target {
            label: format!("7.1 road {cls}, passive"),
            thesis,
            cases: [c, c],
        });
    }
    for (kind, thesis) in [("passive", 0.4332), ("osmc", 0.3449), ("iosmc", 0.3917)] {
        t.push(Target {
            label: format!("7.3 {kind}"),
            thesis,
            cases: [suspension(st, kind, PRINTED)?, suspension(st, kind, ALT)?],
        });
    }
    const T74: [[f64; 3]; 3] = [
        [0.3449, 0.4358, 0.4325],
        [0.3195, 0.3254, 0.3854],
        [0.2911, 0.2982, 0.3083],
    ];
    for r in 0..3 {
        for a in 0..3 {
            t.push(Target {
                label: format!("7.4 real {}, assumed {}", LOADS[r].0, LOADS[a].0),
                thesis: T74[r][a],
                cases: [cell(st, r, a, PRINTED)?, cell(st, r, a, ALT)?],
            });
        }
    }
    Ok(t)
}

/// The road factors (g_w, g_u) per seed, from the passive car of Table 7.1 on road B.
fn road_factors(st: &StudyRuns) -> Result<Vec<(f64, f64)>, ClaimsError> {
    let c = st.get(SPRING, &[("road.class", "\"B\""), ("plant.k2s", "32000.0")])?;
    let speed = c.case.scenario.road.speed;
    Ok(c.runs
        .iter()
        .map(|r| {
            (
                iso_road_factor(&r.acc, &r.zr, RoadClass::B, speed, true),
                iso_road_factor(&r.acc, &r.zr, RoadClass::B, speed, false),
            )
        })
        .collect())
}

/// The ratio thesis / bench of every target under one hypothesis and one reading (index 0:
/// tau2, 1: tau).
fn ratios(targets: &[Target], h: Hypothesis, form: usize, g: &[(f64, f64)]) -> Vec<f64> {
    targets
        .iter()
        .map(|t| {
            let runs = &t.cases[form].runs;
            let v: Vec<f64> = runs
                .iter()
                .enumerate()
                .map(|(i, r)| h.value(r, g.get(i).copied().unwrap_or((f64::NAN, f64::NAN))))
                .collect();
            t.thesis / Summary::of(&v).mean
        })
        .collect()
}

/// The root mean square of ln(ratio): how far a reading is from the thesis, both ways alike.
fn log_rms(r: &[f64]) -> f64 {
    (r.iter().map(|x| x.ln().powi(2)).sum::<f64>() / r.len().max(1) as f64).sqrt()
}

/// How many of `r` are within ±5 % of 1.
fn within5(r: &[f64]) -> usize {
    r.iter().filter(|x| (*x - 1.0).abs() <= 0.05).count()
}

/// The section: every value against every reading, the scores, the best reading and what no
/// reading explains.
pub(super) fn section(st: &StudyRuns) -> Result<Section, ClaimsError> {
    let targets = targets(st)?;
    let g = road_factors(st)?;
    let scored: Vec<[Vec<f64>; 2]> = HYPOTHESES
        .iter()
        .map(|&h| [ratios(&targets, h, 0, &g), ratios(&targets, h, 1, &g)])
        .collect();
    let mut sec = Section {
        title: "The absolute level: which reading of the thesis's a_w?".into(),
        intro: format!(
            "The thesis prints {} absolute values of a_w (Table 7.1 B-E, Table 7.3's passive, OSMC and IOSMC, the nine cells of Table 7.4). Each reading below is a transformation of the bench's metrics of the same runs; it is scored by the ratio thesis / bench (the bench's mean over the seeds) of every value, under both readings of the estimator (`tau2` / `tau`; Table 7.1 and the passive car do not depend on it). A reading that explained the thesis would give ratios of 1 everywhere; the spread says how well it does.",
            targets.len()
        ),
        ..Default::default()
    };
    sec.details.push(value_table(&targets, &scored));
    sec.details.push(score_table(&scored));
    sec.details.push(road_factor_text(&g));
    sec.details.push(road_factor_check(st, &g)?);
    sec.details.push(verdict_text(st, &targets, &scored)?);
    Ok(sec)
}

/// The table of every value: the thesis's, and the ratio thesis / bench under each reading.
fn value_table(targets: &[Target], scored: &[[Vec<f64>; 2]]) -> String {
    let mut header = vec!["value".to_string(), "thesis (m/s²)".to_string()];
    header.extend(HYPOTHESES.iter().map(|h| h.name().to_string()));
    let rows: Vec<Vec<String>> = targets
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let mut row = vec![t.label.clone(), format!("{}", t.thesis)];
            for s in scored {
                let (a, b) = (fmt_sig(s[0][k], 3), fmt_sig(s[1][k], 3));
                row.push(if std::ptr::eq(t.cases[0], t.cases[1]) {
                    a
                } else {
                    format!("{a} / {b}")
                });
            }
            row
        })
        .collect();
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    format!(
        "**Every value, thesis / bench** (`tau2` / `tau` where the estimator enters):\n\n{}",
        md_table(&h, &rows)
    )
}

/// The score of each reading: the ratios' mean ± sd, their range and how many are within 5 %.
fn score_table(scored: &[[Vec<f64>; 2]]) -> String {
    let rows: Vec<Vec<String>> = HYPOTHESES
        .iter()
        .zip(scored)
        .map(|(h, s)| {
            let mut row = vec![h.name().to_string(), h.formula().to_string()];
            for r in s {
                let (lo, hi) = range(r);
                row.push(format!(
                    "{} ± {} [{}, {}]",
                    fmt_sig(Summary::of(r).mean, 3),
                    fmt_sig(Summary::of(r).sd, 2),
                    fmt_sig(lo, 3),
                    fmt_sig(hi, 3)
                ));
                row.push(format!("{} of {}", within5(r), r.len()));
            }
            row
        })
        .collect();
    format!(
        "**The readings scored**: the ratio thesis / bench over all values, mean ± sd [smallest, largest], and how many values it brings within ±5 %:\n\n{}",
        md_table(
            &["reading", "transformation", "tau2: ratio", "tau2: within 5 %", "tau: ratio", "tau: within 5 %"],
            &rows
        )
    )
}

fn range(r: &[f64]) -> (f64, f64) {
    r.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}

/// What the road factor is and its size.
fn road_factor_text(g: &[(f64, f64)]) -> String {
    let gw: Vec<f64> = g.iter().map(|x| x.0).collect();
    let gu: Vec<f64> = g.iter().map(|x| x.1).collect();
    format!(
        "**The road factor.** g is how much a road at its ISO 8608 class level would raise the RMS, per seed from the passive car on road B (Table 7.1's runs): the car taken as linear, each band of f (5 per decade, 0.1-100 Hz) of the response's power is scaled by the class's PSD over the generated road's measured PSD in that band. g_w (Wk-weighted) = {}, g_u (unweighted) = {}. The controlled cars are given their seed's passive factor (their spectra differ; the runs on the ISO road below measure how far that carries).",
        fmt_summary(&Summary::of(&gw)),
        fmt_summary(&Summary::of(&gu)),
    )
}

/// The road factor's estimate against the measurement: the same cases run on the ISO 8608 road
/// (`iso_7_1_spring`, `iso_7_3_suspensions`), their a_w against g_w times the thesis road's a_w.
fn road_factor_check(st: &StudyRuns, g: &[(f64, f64)]) -> Result<String, ClaimsError> {
    let mut pairs: Vec<(String, &CaseRuns, &CaseRuns)> = Vec::new();
    for cls in ["B", "C", "D", "E"] {
        let thesis = st.get(SPRING, &[("road.class", &q(cls)), ("plant.k2s", "32000.0")])?;
        let iso = st.get(ISO_SPRING, &[("road.class", &q(cls))])?;
        pairs.push((format!("7.1 road {cls}, passive"), thesis, iso));
    }
    for form in [PRINTED, ALT] {
        for kind in ["passive", "osmc", "iosmc"] {
            let iso = st.get(
                ISO_SUSPENSIONS,
                &[
                    ("controller.kind", &q(kind)),
                    ("estimator.noise_form", &q(form)),
                ],
            )?;
            pairs.push((
                format!("7.3 {kind}, {form}"),
                suspension(st, kind, form)?,
                iso,
            ));
        }
    }
    let mut ratios = Vec::new();
    let rows: Vec<Vec<String>> = pairs
        .iter()
        .map(|(label, thesis, iso)| {
            let est: Vec<f64> = thesis
                .runs
                .iter()
                .zip(g)
                .map(|(r, gs)| Hypothesis::IsoRoadWk.value(r, *gs))
                .collect();
            let (e, m) = (Summary::of(&est), Summary::of(&iso.metric(aw)));
            ratios.push(m.mean / e.mean);
            vec![
                label.clone(),
                fmt_summary(&Summary::of(&thesis.metric(aw))),
                fmt_summary(&e),
                fmt_summary(&m),
                fmt_sig(m.mean / e.mean, 3),
            ]
        })
        .collect();
    let (lo, hi) = range(&ratios);
    Ok(format!(
        "**The road factor, measured.** The same cases run on the ISO 8608 road (`road.form = \"iso8608\"`: scenarios `{ISO_SPRING}` and `{ISO_SUSPENSIONS}`, the same seeds, another road realisation) against the estimate g_w a_w from the thesis's road:\n\n{}\n\nOver these {} cases the measured a_w is {} to {} of the estimate (mean {}).",
        md_table(
            &["case", "a_w, thesis's road (m/s²)", "estimate g_w a_w (m/s²)", "a_w, ISO road (m/s²)", "measured / estimate"],
            &rows
        ),
        ratios.len(),
        fmt_sig(lo, 3),
        fmt_sig(hi, 3),
        fmt_sig(Summary::of(&ratios).mean, 3),
    ))
}

/// The best reading, how well it fits, the one nearest to it, and what none explains.
fn verdict_text(
    st: &StudyRuns,
    targets: &[Target],
    scored: &[[Vec<f64>; 2]],
) -> Result<String, ClaimsError> {
    let pooled: Vec<Vec<f64>> = scored
        .iter()
        .map(|s| [s[0].clone(), s[1].clone()].concat())
        .collect();
    let mut order: Vec<usize> = (0..HYPOTHESES.len()).collect();
    order.sort_by(|&a, &b| log_rms(&pooled[a]).total_cmp(&log_rms(&pooled[b])));
    let (best, next) = (order[0], order[1]);
    let b = &scored[best];
    let worst = |form: usize| -> String {
        let k = (0..targets.len())
            .max_by(|&i, &j| (b[form][i].ln().abs()).total_cmp(&b[form][j].ln().abs()))
            .unwrap_or(0);
        format!("{} ({})", targets[k].label, fmt_sig(b[form][k], 3))
    };
    let between: Vec<f64> = pooled[best]
        .iter()
        .zip(&pooled[next])
        .map(|(x, y)| y / x)
        .collect();
    let unexplained: Vec<String> = (0..targets.len())
        .filter(|&k| (0..2).all(|f| scored.iter().all(|s| (s[f][k] - 1.0).abs() > 0.05)))
        .map(|k| targets[k].label.clone())
        .collect();
    let b71 = &targets[..4];
    Ok(format!(
        "**Which reading fits.** Ranked by the root mean square of ln(thesis / bench) over all {n} values of both readings of the estimator, the best is **{bn}**: thesis / bench {m0} ± {s0} with `tau2` ({w0} of {k} values within ±5 %, the farthest {x0}) and {m1} ± {s1} with `tau` ({w1} of {k}, the farthest {x1}). Next is {nn} (root mean square of ln {l1} against {l0}); the two differ by a factor {fb} ± {fs} from value to value, so where that spread is small the thesis's values cannot tell them apart. Table 7.1's C-E are road B's value times {c}, {d} and {e} (each class quadruples the road's PSD, so a linear car doubles a_w): against any reading that scales with the road they repeat road B's ratio and add no evidence of their own.\n\n\
**What no reading explains.** {none} None of these readings touches the deflections, which the weighting does not enter: Table 7.3's thesis / bench (`tau2`) for the RMS suspension deflection passive {dp}, OSMC {do_}, IOSMC {di}; for the maximum passive {mp}, OSMC {mo}, IOSMC {mi}. A road at the class level would multiply every bench deflection as well (by about g_u).",
        n = 2 * targets.len(),
        bn = HYPOTHESES[best].name(),
        m0 = fmt_sig(Summary::of(&b[0]).mean, 3),
        s0 = fmt_sig(Summary::of(&b[0]).sd, 2),
        w0 = within5(&b[0]),
        k = targets.len(),
        x0 = worst(0),
        m1 = fmt_sig(Summary::of(&b[1]).mean, 3),
        s1 = fmt_sig(Summary::of(&b[1]).sd, 2),
        w1 = within5(&b[1]),
        x1 = worst(1),
        nn = HYPOTHESES[next].name(),
        l1 = fmt_sig(log_rms(&pooled[next]), 3),
        l0 = fmt_sig(log_rms(&pooled[best]), 3),
        fb = fmt_sig(Summary::of(&between).mean, 3),
        fs = fmt_sig(Summary::of(&between).sd, 2),
        c = fmt_sig(b71[1].thesis / b71[0].thesis, 4),
        d = fmt_sig(b71[2].thesis / b71[0].thesis, 4),
        e = fmt_sig(b71[3].thesis / b71[0].thesis, 4),
        none = if unexplained.is_empty() {
            "Every value is within ±5 % under at least one reading (not always the same one).".to_string()
        } else {
            format!(
                "No reading brings these within ±5 % under either form of the estimator: {}.",
                unexplained.join("; ")
            )
        },
        dp = defl_ratio(st, "passive", 4.6, |m| m.susp_defl_rms_mm)?,
        do_ = defl_ratio(st, "osmc", 4.5535, |m| m.susp_defl_rms_mm)?,
        di = defl_ratio(st, "iosmc", 4.2136, |m| m.susp_defl_rms_mm)?,
        mp = defl_ratio(st, "passive", 11.571, |m| m.susp_defl_max_mm)?,
        mo = defl_ratio(st, "osmc", 5.7753, |m| m.susp_defl_max_mm)?,
        mi = defl_ratio(st, "iosmc", 17.2226, |m| m.susp_defl_max_mm)?,
    ))
}

/// Table 7.3's thesis value over the bench's mean of a deflection metric (`tau2`).
fn defl_ratio(
    st: &StudyRuns,
    kind: &str,
    thesis: f64,
    f: fn(&qc_stages::score::RunMetrics) -> f64,
) -> Result<String, ClaimsError> {
    let c = suspension(st, kind, PRINTED)?;
    Ok(fmt_sig(thesis / Summary::of(&c.metric(f)).mean, 3))
}
