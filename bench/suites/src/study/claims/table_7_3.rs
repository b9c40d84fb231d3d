//! Table 7.3: passive, OSMC and IOSMC on road B, with OSMC fed the true states (the estimator's
//! share of the gain), and the data of the ratio and PSD figures.

use super::helpers::{aw, q};
use super::types::{Claim, Figure, PsdSeries, RatioGroup, Section};
use super::why::side;
use super::ClaimsError;
use crate::study::cases::{CaseRuns, StudyRuns, ISO_SUSPENSIONS, SUSPENSIONS, TRUE_STATES};
use crate::study::verdict::Rule;
use qc_analysis::fmt::{fmt_sig, fmt_summary, md_table};
use qc_analysis::stats::{median_index, paired_ratio, paired_ratios, Summary};
use qc_report::series::psd_bands;
use qc_stages::score::RunMetrics;

type MetricPick = fn(&RunMetrics) -> f64;
/// Per metric: (label, the metric, the thesis's passive, OSMC and IOSMC values).
const T73: [(&str, MetricPick, f64, f64, f64); 6] = [
    (
        "a_w, Wk RMS (m/s²)",
        |m| m.accel_iso_rms_psd,
        0.4332,
        0.3449,
        0.3917,
    ),
    (
        "susp. defl. RMS (mm)",
        |m| m.susp_defl_rms_mm,
        4.6000,
        4.5535,
        4.2136,
    ),
    (
        "susp. defl. max (mm)",
        |m| m.susp_defl_max_mm,
        11.5710,
        5.7753,
        17.2226,
    ),
    (
        "tyre defl. RMS (mm)",
        |m| m.tyre_defl_rms_mm,
        1.7269,
        1.6758,
        1.5045,
    ),
    (
        "tyre defl. max (mm)",
        |m| m.tyre_defl_max_mm,
        6.7566,
        6.5543,
        6.4645,
    ),
    ("force RMS (N)", |m| m.force_rms_n, 0.0, 347.6807, 328.8790),
];

/// The row of T73 of the force RMS (it has no passive value to compare with).
const FORCE: usize = 5;

/// The four cases of the table: passive, OSMC, IOSMC, OSMC fed the true states; and passive,
/// OSMC and IOSMC on the ISO 8608 road (their absolute values, beside the thesis's road's).
struct Cases<'a> {
    p: &'a CaseRuns,
    o: &'a CaseRuns,
    i: &'a CaseRuns,
    t: &'a CaseRuns,
    iso: [&'a CaseRuns; 3],
}

/// One metric's values per seed in each case.
struct Values {
    pv: Vec<f64>,
    ov: Vec<f64>,
    iv: Vec<f64>,
    tv: Vec<f64>,
}

/// The thesis's row of one metric: its label and its passive, OSMC and IOSMC values.
struct ThesisRow<'a> {
    name: &'a str,
    tp: f64,
    to: f64,
    ti: f64,
}

/// The section of Table 7.3, the PSD figure's series, the seed they show, and the ratio
/// figure's groups.
pub(super) fn section(
    st: &StudyRuns,
    form: &str,
) -> Result<(Section, Vec<PsdSeries>, u64, Vec<RatioGroup>), ClaimsError> {
    let c = Cases {
        p: suspension(st, "passive", form)?,
        o: suspension(st, "osmc", form)?,
        i: suspension(st, "iosmc", form)?,
        t: st.get(TRUE_STATES, &[])?,
        iso: [
            suspension_on(st, ISO_SUSPENSIONS, "passive", form)?,
            suspension_on(st, ISO_SUSPENSIONS, "osmc", form)?,
            suspension_on(st, ISO_SUSPENSIONS, "iosmc", form)?,
        ],
    };
    let mut sec = Section {
        title: "Table 7.3: passive, OSMC and IOSMC on road B".into(),
        intro: "Unloaded car, road B, 10 s, the controller given the true d_s0 (no estimation phase; the thesis's controller study), the 4-state EKF from x0 = 0, with the process noise of each reading (`tau2` and `tau` in two columns). Every comparison is the per-seed paired ratio (the same road and sensor noise). A fourth case, OSMC fed the plant's true states (`estimator.states = \"plant\"`), separates the estimator's share from the controller's.".into(),
        ..Default::default()
    };
    let mut ratio_fig = Vec::new();
    let mut level_rows = Vec::new();
    let mut truth_rows = Vec::new();
    for (k, (name, pick, tp, to, ti)) in T73.iter().enumerate() {
        let th = ThesisRow {
            name,
            tp: *tp,
            to: *to,
            ti: *ti,
        };
        let v = Values {
            pv: c.p.metric(*pick),
            ov: c.o.metric(*pick),
            iv: c.i.metric(*pick),
            tv: c.t.metric(*pick),
        };
        level_rows.push(level_row(&th, &v, &c.iso.map(|k| k.metric(*pick))));
        if k == FORCE {
            sec.claims.push(force_claim(&th, &v));
            truth_rows.push(vec![
                name.to_string(),
                "-".into(),
                fmt_summary(&Summary::of(&v.tv)),
                fmt_summary(&paired_ratio(&v.ov, &v.tv)),
            ]);
            continue;
        }
        let (group, truth_row) = comparison_claims(&mut sec, k, &th, &v);
        ratio_fig.push(group);
        truth_rows.push(truth_row);
    }
    sec.details.push(level_details(&level_rows));
    let share = estimator_share(&c);
    sec.details.push(format!(
        "**The estimator's share.** OSMC with the EKF's states against OSMC fed the plant's true states (same seeds):\n\n{}\n\nWhat this measures: the cost of the 4-state EKF's estimates of x1..x4, the controller and the filter given the true d_s0 (no estimation phase), not of a d_s0 estimate. Of the comfort gain that OSMC achieves with the true states (1 - ratio), the 4-state EKF's state estimates cost {} (per seed: 1 - gain with the EKF / gain with the true states); over the seeds: median {} %, range {} to {} %.",
        md_table(&["metric", "OSMC (EKF) / passive", "OSMC (true states) / passive", "OSMC (true states) / OSMC (EKF)"], &truth_rows),
        fmt_summary_pct(&share),
        fmt_sig(100.0 * share.median, 3),
        fmt_sig(100.0 * share.min, 3),
        fmt_sig(100.0 * share.max, 3)
    ));
    sec.figures.push(Figure {
        file: super::types::FIG_RATIOS,
        caption: "Table 7.3 as paired ratios to the passive car: mean and 95 % CI over the seeds (bars and whiskers), the thesis's ratio as a black dot.".into(),
    });
    sec.figures.push(Figure {
        file: super::types::FIG_PSD,
        caption: "PSD of the sprung acceleration (solid) and its Wk-weighted form |Wk|² S (dashed) for passive, OSMC and IOSMC: one seed (the median seed of the OSMC/passive ratio) and the mean PSD over all seeds.".into(),
    });
    let (psd, mi) = psd_figure(&c);
    Ok((sec, psd, st.seeds[mi], ratio_fig))
}

/// Table 7.3's case of controller `kind` with the estimator's noise form `form`.
pub(super) fn suspension<'a>(
    st: &'a StudyRuns,
    kind: &str,
    form: &str,
) -> Result<&'a CaseRuns, ClaimsError> {
    suspension_on(st, SUSPENSIONS, kind, form)
}

/// The case of controller `kind` and noise form `form` of scenario `name` (the thesis's road or
/// the ISO 8608 one).
fn suspension_on<'a>(
    st: &'a StudyRuns,
    name: &str,
    kind: &str,
    form: &str,
) -> Result<&'a CaseRuns, ClaimsError> {
    st.get(
        name,
        &[
            ("controller.kind", &q(kind)),
            ("estimator.noise_form", &q(form)),
        ],
    )
}

/// The absolute values of one metric against the thesis's, and on the ISO 8608 road (passive,
/// OSMC, IOSMC).
fn level_row(th: &ThesisRow, v: &Values, iso: &[Vec<f64>; 3]) -> Vec<String> {
    let mut row = vec![
        th.name.to_string(),
        format!("{}", th.tp),
        fmt_summary(&Summary::of(&v.pv)),
        format!("{}", th.to),
        fmt_summary(&Summary::of(&v.ov)),
        format!("{}", th.ti),
        fmt_summary(&Summary::of(&v.iv)),
    ];
    row.extend(iso.iter().map(|x| fmt_summary(&Summary::of(x))));
    row
}

/// OSMC's force RMS against IOSMC's.
fn force_claim(th: &ThesisRow, v: &Values) -> Claim {
    Claim::new(
        "7.3 force RMS OSMC/IOSMC",
        "OSMC's force RMS against IOSMC's",
        fmt_sig(th.to / th.ti, 4),
        th.to / th.ti,
        paired_ratio(&v.iv, &v.ov),
        Rule::Effect { reference: 1.0 },
        {
            let r = paired_ratio(&v.iv, &v.ov);
            format!(
                "OSMC {} N RMS, IOSMC {} N RMS (means); the paired ratio: {}.",
                fmt_sig(Summary::of(&v.ov).mean, 3),
                fmt_sig(Summary::of(&v.iv).mean, 3),
                side(&r, 1.0)
            )
        },
    )
}

/// The claims of one metric k (OSMC and IOSMC against passive, and for a_w and the maximum
/// deflection OSMC against IOSMC); returns its group of the ratio figure and its row of the
/// true-states table.
fn comparison_claims(
    sec: &mut Section,
    k: usize,
    th: &ThesisRow,
    v: &Values,
) -> (RatioGroup, Vec<String>) {
    let (name, tp, to, ti) = (th.name, th.tp, th.to, th.ti);
    let ro = paired_ratio(&v.pv, &v.ov);
    let ri = paired_ratio(&v.pv, &v.iv);
    let rt = paired_ratio(&v.pv, &v.tv);
    let why_o = if k == 0 {
        format!(
            "The paired ratio: {}; OSMC fed the true states: {} (its share: below).",
            side(&ro, 1.0),
            fmt_summary(&rt)
        )
    } else {
        format!("The paired ratio: {}.", side(&ro, 1.0))
    };
    sec.claims.push(
        Claim::new(
            format!("7.3 {name}: OSMC/passive"),
            if k == 0 {
                "OSMC improves ride comfort by 20.38 %".to_string()
            } else {
                format!("OSMC against passive: {name}")
            },
            fmt_sig(to / tp, 4),
            to / tp,
            ro,
            Rule::Effect { reference: 1.0 },
            why_o,
        )
        .headline_if(k == 0 || k == 2),
    );
    sec.claims.push(Claim::new(
        format!("7.3 {name}: IOSMC/passive"),
        format!("IOSMC against passive: {name}"),
        fmt_sig(ti / tp, 4),
        ti / tp,
        ri,
        Rule::Effect { reference: 1.0 },
        format!("The paired ratio: {}.", side(&ri, 1.0)),
    ));
    if k == 0 || k == 2 {
        sec.claims.push(osmc_iosmc_claim(k, th, v));
    }
    let group = (
        name.to_string(),
        vec![
            ("OSMC / passive".to_string(), ro, to / tp),
            ("IOSMC / passive".to_string(), ri, ti / tp),
            ("OSMC, true states / passive".to_string(), rt, f64::NAN),
        ],
    );
    let truth_row = vec![
        name.to_string(),
        fmt_summary(&ro),
        fmt_summary(&rt),
        fmt_summary(&paired_ratio(&v.ov, &v.tv)),
    ];
    (group, truth_row)
}

/// OSMC against IOSMC, for a_w (k = 0) and the maximum suspension deflection (k = 2).
fn osmc_iosmc_claim(k: usize, th: &ThesisRow, v: &Values) -> Claim {
    let r = paired_ratio(&v.iv, &v.ov);
    let (claim, what) = if k == 0 {
        (
            "OSMC gives a lower a_w than IOSMC (better ride comfort)",
            "Wk RMS",
        )
    } else {
        (
            "the maximum suspension deflection of OSMC is lower than IOSMC's",
            "maximum |x2|",
        )
    };
    Claim::new(
        format!("7.3 {}: OSMC/IOSMC", th.name),
        claim,
        fmt_sig(th.to / th.ti, 4),
        th.to / th.ti,
        r,
        Rule::Effect { reference: 1.0 },
        format!(
            "Paired OSMC / IOSMC ratio of the {what}: {}.",
            side(&r, 1.0)
        ),
    )
    .headline()
}

/// The table of absolute values against the thesis's.
fn level_details(level_rows: &[Vec<String>]) -> String {
    format!(
        "**Absolute values** (mean ± sd [95 % CI] over the seeds) against the thesis's, on the thesis's road (`road.form = \"thesis\"`, as every case of this section) and, in the last three columns, the same cases on the ISO 8608 class B road (`road.form = \"iso8608\"`, scenario `{ISO_SUSPENSIONS}`; different road realisations, so not paired with the thesis's road):\n\n{}",
        md_table(
            &[
                "metric",
                "thesis passive",
                "bench passive",
                "thesis OSMC",
                "bench OSMC",
                "thesis IOSMC",
                "bench IOSMC",
                "bench passive, ISO road",
                "bench OSMC, ISO road",
                "bench IOSMC, ISO road"
            ],
            level_rows
        )
    )
}

/// The estimator's share of the comfort gain, per seed: 1 - gain with the EKF / gain with the
/// true states.
fn estimator_share(c: &Cases) -> Summary {
    let (pa, oa, ta) = (c.p.metric(aw), c.o.metric(aw), c.t.metric(aw));
    let shares: Vec<f64> = (0..pa.len())
        .map(|s| {
            let g_ekf = 1.0 - oa[s] / pa[s];
            let g_true = 1.0 - ta[s] / pa[s];
            1.0 - g_ekf / g_true
        })
        .collect();
    Summary::of(&shares)
}

/// The PSD figure's series (passive, OSMC, IOSMC: the median seed of the OSMC/passive a_w ratio
/// and the mean over the seeds) and the index of that seed.
fn psd_figure(c: &Cases) -> (Vec<PsdSeries>, usize) {
    let ratios = paired_ratios(&c.p.metric(aw), &c.o.metric(aw));
    let mi = median_index(&ratios).unwrap_or(0);
    let mut psd = Vec::new();
    for (label, c) in [("passive", c.p), ("OSMC", c.o), ("IOSMC", c.i)] {
        let one = psd_bands(&c.runs[mi].acc);
        let mut mean = psd_bands(&c.runs[0].acc);
        for r in &c.runs[1..] {
            for (m, b) in mean.iter_mut().zip(psd_bands(&r.acc)) {
                m.1 += b.1;
                m.2 += b.2;
            }
        }
        let nr = c.runs.len() as f64;
        for m in mean.iter_mut() {
            m.1 /= nr;
            m.2 /= nr;
        }
        psd.push((
            label.to_string(),
            one,
            mean,
            Summary::of(&c.metric(aw)).mean,
        ));
    }
    (psd, mi)
}

fn fmt_summary_pct(s: &Summary) -> String {
    format!(
        "{} ± {} % [{}, {}] %",
        fmt_sig(100.0 * s.mean, 3),
        fmt_sig(100.0 * s.sd, 2),
        fmt_sig(100.0 * s.ci95_lo, 3),
        fmt_sig(100.0 * s.ci95_hi, 3)
    )
}
