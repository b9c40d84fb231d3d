//! The claims of the thesis's chapter 7, each answered with the bench's numbers: the thesis's
//! value, the bench's summary over seeds (paired by seed where two cases are compared), the
//! verdict of [`super::verdict`] and a short explanation; and the diagnostics that explain the
//! differences (tables in Markdown, built here next to the numbers they show).

use super::cases::{
    CaseRuns, Run, StudyRuns, COMBINED, DS0, LOAD_GRID, SPRING, SUSPENSIONS, TRUE_STATES,
};
use super::markdown::{fmt_summary, md_table, num};
use super::verdict::{half_unit_of, verdict, Rule, Verdict};
use crate::report::psd_bands;
use crate::stats::{median_index, paired_ratio, paired_ratios, Summary};
use qc_stages::design::{design_osmc, DEFAULT_DELTA};
use qc_stages::ekf::StopRule;
use qc_stages::metrics::one_sided_psd;
use qc_stages::params::CarParams;
use qc_stages::road::RoadClass;
use qc_stages::score::{RunMetrics, FS_HZ};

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
}

impl Claim {
    fn new(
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
        }
    }
    fn headline(mut self) -> Claim {
        self.headline = true;
        self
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

/// PSD bands (f, S, |Wk|^2 S) of `report::psd_bands`.
pub type PsdBands = Vec<(f64, f64, f64)>;
/// (label, one seed's PSD bands, the mean PSD bands over the seeds, the mean a_w).
pub type PsdSeries = (String, PsdBands, PsdBands, f64);
/// (metric label, [(series label, paired ratio, the thesis's ratio)]).
pub type RatioGroup = (String, Vec<(String, Summary, f64)>);
/// (noise form, one band per load).
pub type Ds0Panel = (String, Vec<Ds0Band>);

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

const LOADS: [(&str, &str); 3] = [
    ("unloaded", "\"unloaded\""),
    ("half", "\"half\""),
    ("full", "\"full\""),
];
const FORMS: [&str; 3] = ["tau2", "tau", "unit"];

fn q(s: &str) -> String {
    format!("\"{s}\"")
}

fn aw(m: &RunMetrics) -> f64 {
    m.accel_iso_rms_psd
}

fn share(runs: &[Run], pred: impl Fn(&Run) -> bool) -> Summary {
    let v: Vec<f64> = runs
        .iter()
        .map(|r| if pred(r) { 1.0 } else { 0.0 })
        .collect();
    Summary::of(&v)
}

fn pct_change(a: &[f64], b: &[f64]) -> Vec<f64> {
    paired_ratios(a, b)
        .into_iter()
        .map(|r| 100.0 * (r - 1.0))
        .collect()
}

/// The p-quantile (linear interpolation) of `v`.
fn quantile(v: &[f64], p: f64) -> f64 {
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

/// Builds every section from the runs.
pub fn build(st: &StudyRuns) -> Result<Study, String> {
    let n = st.seeds.len();
    let (s71, _) = table_7_1(st)?;
    let (s72, ds0_fig) = table_7_2(st)?;
    let (s73, psd, psd_seed, ratios) = table_7_3(st)?;
    let (s74, gm, gr, gt) = table_7_4(st)?;
    let s75 = tables_7_5_to_7_7();
    let s6 = combined(st)?;
    let _ = n;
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

// ---------------------------------------------------------------------------------------------
// Table 7.1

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

fn table_7_1(st: &StudyRuns) -> Result<(Section, ()), String> {
    let mut sec = Section {
        title: "Table 7.1: linear against non-linear spring, roads B-E".into(),
        intro: "Passive car (unloaded: the same sprung mass on both springs), 10 s on roads B-E, with the cubic spring (k2s = 32000 N/m³) and the linear one (k2s = 0). The change is the per-seed paired change of the Wk-weighted RMS, linear against non-linear, in %.".into(),
        ..Default::default()
    };
    let mut changes: Vec<Vec<f64>> = Vec::new();
    let mut level_rows = Vec::new();
    let mut road_rows = Vec::new();
    for (cls, class, t_nl, _t_lin, t_change) in T71_CLASSES {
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
                if s.mean < 0.0 {
                    "The linear spring is softer by 3 k2s d_s0² = 2.7 % of k1s around the static point, so the body is slightly less excited."
                } else {
                    "The linear spring keeps the mass but not the stiffness around the static point."
                },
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
                "The whole interval of the paired change lies within ±1 %.",
            ));
        }
        changes.push(ch);
        let wk = Summary::of(&nl.metric(aw));
        let raw = Summary::of(&nl.metric(|m| m.accel_rms));
        sec.claims.push(Claim::new(
            format!("7.1 {cls}: a_w level"),
            format!("road {cls}: Wk-weighted RMS of the non-linear car is {t_nl} m/s²"),
            format!("{t_nl} m/s²"),
            t_nl,
            wk,
            Rule::Level { tol: 0.1 * t_nl },
            format!(
                "The bench's Wk-weighted RMS is {} of the thesis's, while its *unweighted* RMS, {} m/s², is {} of it: the thesis's 'ISO-filtered' values are the unweighted level (see the diagnostics).",
                num(wk.mean / t_nl, 3),
                num(raw.mean, 4),
                num(raw.mean / t_nl, 3)
            ),
        ).headline_if(cls == "B"));
        level_rows.push(vec![
            cls.to_string(),
            format!("{t_nl}"),
            fmt_summary(&wk),
            num(wk.mean / t_nl, 3),
            fmt_summary(&raw),
            num(raw.mean / t_nl, 3),
            fmt_summary(&Summary::of(&nl.metric(|m| m.accel_iso_rms_time))),
        ]);
        let speed = nl.case.scenario.road.speed;
        let mut row = vec![cls.to_string(), format!("{}", class.gd0() * 1e6)];
        for b in OMEGA_BANDS {
            let r: Vec<f64> = nl
                .runs
                .iter()
                .map(|run| road_psd_ratio(&run.zr, class, speed, b))
                .collect();
            row.push(fmt_summary(&Summary::of(&r)));
        }
        road_rows.push(row);
    }
    let grow: Vec<f64> = changes[3]
        .iter()
        .zip(&changes[0])
        .map(|(e, b)| e - b)
        .collect();
    let g = Summary::of(&grow);
    sec.claims.push(Claim::new(
        "7.1: change grows with roughness",
        "the change grows in size from road B to road E",
        "-1.2077 - (-0.9250) = -0.2827 pp",
        -1.2077 + 0.9250,
        g,
        Rule::Effect { reference: 0.0 },
        "Per seed, the change on road E minus the change on road B (percentage points): the larger deflections of a rougher road reach further into the cubic term.",
    ).headline());
    sec.details.push(format!(
        "**Absolute level.** The thesis's values against the bench's Wk-weighted RMS (PSD and time-domain methods) and the bench's unweighted RMS of the same runs (non-linear spring; mean ± sd [95 % CI] over the seeds):\n\n{}",
        md_table(
            &["road", "thesis (m/s²)", "bench a_w, PSD (m/s²)", "bench a_w / thesis", "bench unweighted RMS (m/s²)", "unweighted / thesis", "bench a_w, time filter"],
            &level_rows
        )
    ));
    let lvl = |k: usize| -> f64 {
        let nl = st
            .get(SPRING, &[("road.class", "\"B\""), ("plant.k2s", "32000.0")])
            .ok();
        nl.map(|c| {
            let r: Vec<f64> = c
                .runs
                .iter()
                .map(|run| {
                    road_psd_ratio(
                        &run.zr,
                        RoadClass::B,
                        c.case.scenario.road.speed,
                        OMEGA_BANDS[k],
                    )
                })
                .collect();
            Summary::of(&r).mean
        })
        .unwrap_or(f64::NAN)
    };
    let (r_lo, r_mid) = (lvl(0), lvl(1));
    let raw_b = level_rows[0][5].clone();
    sec.details.push(format!(
        "**Which of the two candidates, the road or the Wk evaluation?** The road's spatial PSD Φ(Ω), measured from the generated zr of the same runs (periodogram, Ω = 2π f / V), against the ISO 8608 class level Gd(Ω0) (Ω/Ω0)⁻² with Ω0 = 1 rad/m: the mean ratio measured / ISO over the bins of three bands of Ω (at 20 m/s, 0.05-0.5 rad/m is 0.16-1.6 Hz, 0.5-5 rad/m is 1.6-16 Hz, 5-25 rad/m is 16-80 Hz):\n\n{}\n\n\
Both candidates are measured here. (1) **The road** generated by eq 6.7 / 6.12 (docs/model.md section 3) lies *below* its ISO 8608 class: its PSD is {} of the class level where the body responds (Ω 0.05-0.5 rad/m) and {} around the wheel mode, i.e. about {} of the class's amplitude, on every class alike (each class step quadruples Gd and the ratio stays). (2) **The weighting**: on that road the bench's *unweighted* RMS equals the thesis's 'ISO-2631 filtered' value ({} of it on road B, and within 1 % on every class), while the Wk-weighted RMS, whose filter the bench checks against the standard's table (docs/model.md section 8), is two thirds of it, because the body's 1-2 Hz motion lies where |Wk| is about 0.5. The bench follows the thesis's road equations, so the thesis's runs had the same low road; what separates the numbers is the weighting: the thesis's values behave like an unweighted RMS (appendix B's filters as printed are not the standard's, docs/model.md section 9, item 14). A road at its full ISO class level would raise every absolute value by about {} (the car is nearly linear), which would not make the Wk values agree either.",
        md_table(
            &["road", "Gd(Ω0) (1e-6 m³)", "Φ/ISO, Ω 0.05-0.5 rad/m", "Φ/ISO, Ω 0.5-5", "Φ/ISO, Ω 5-25"],
            &road_rows
        ),
        num(r_lo, 2),
        num(r_mid, 2),
        num(((r_lo + r_mid) / 2.0).sqrt(), 2),
        raw_b,
        num(1.0 / ((r_lo + r_mid) / 2.0).sqrt(), 3),
    ));
    Ok((sec, ()))
}

impl Claim {
    fn headline_if(self, yes: bool) -> Claim {
        if yes {
            self.headline()
        } else {
            self
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Table 7.2

const T72: [(f64, f64, f64); 3] = [
    (-0.15092, -0.1519, 0.8530),
    (-0.175, -0.1762, 1.3330),
    (-0.2, -0.2001, 2.0850),
];

/// When the stop rule with other thresholds would fire on a recorded phase: (time s, estimate).
fn replay_stop(run: &Run, p55: f64, std: f64, window: usize) -> Option<(f64, f64)> {
    let mut rule = StopRule::new(p55, window, std);
    run.ds0
        .iter()
        .zip(&run.p55)
        .position(|(&d, &p)| rule.push(d, p))
        .map(|i| ((i + 1) as f64 / FS_HZ, run.ds0[i]))
}

fn table_7_2(st: &StudyRuns) -> Result<(Section, Vec<Ds0Panel>), String> {
    let mut sec = Section {
        title: "Table 7.2: estimating d_s0 for the three loads".into(),
        intro: "The 5-state EKF on the passive car, road B, from x5 = -0.2 m, with the thesis's stop rule (P55 < 1e-5, then 100 consecutive estimates with a sample standard deviation < 1e-6) and the bench's limit of 5 s; per load and per process-noise form (`estimator.noise_form`: `tau2` is the thesis's W Q Wᵀ, `tau` is τ Q, `unit` is Q). The error is (estimate - true) / |true| in %, judged over the accepted estimates; a rejected estimate (ms outside 600-3000 kg, replaced by the fallback) is counted by its own row, and with its raw value in the medians below.".into(),
        ..Default::default()
    };
    let mut form_rows = Vec::new();
    let mut figs = Vec::new();
    let mut sd_rows = Vec::new();
    for form in FORMS {
        let mut bands = Vec::new();
        for (li, (load, lq)) in LOADS.iter().enumerate() {
            let c = st.get(
                DS0,
                &[("plant.load", lq), ("estimator.noise_form", &q(form))],
            )?;
            let (true_ds0, t_est, t_time) = T72[li];
            let t_err = (t_est - true_ds0) / true_ds0.abs() * 100.0;
            let err = c.metric(|m| m.ds0_error_pct.unwrap_or(f64::NAN));
            // The error claim is judged on the accepted estimates (a rejected one has its row).
            let accepted: Vec<f64> = c
                .runs
                .iter()
                .filter(|r| !r.rejected())
                .map(|r| r.m.ds0_error_pct.unwrap_or(f64::NAN))
                .collect();
            let abs_err: Vec<f64> = err.iter().map(|e| e.abs()).collect();
            let time = Summary::of(&c.metric(|m| m.ds0_stop_time_s.unwrap_or(f64::NAN)));
            let fired = share(&c.runs, Run::rule_fired);
            let w1 = share(&c.runs, |r| {
                r.m.ds0_error_pct.is_some_and(|e| e.abs() < 1.0)
            });
            let w5 = share(&c.runs, |r| {
                r.m.ds0_error_pct.is_some_and(|e| e.abs() < 5.0)
            });
            let rej = share(&c.runs, Run::rejected);
            let e = Summary::of(&accepted);
            let tag = format!("7.2 {load} ({form})");
            let thesis_form = form == "tau2";
            sec.claims.push(
                Claim::new(
                    format!("{tag}: error"),
                    format!("{load}: d̂s0 = {t_est} m, error {} %", num(t_err, 3)),
                    format!("{} %", num(t_err, 3)),
                    t_err,
                    e,
                    Rule::Level { tol: 1.0 },
                    format!(
                        "Over the {} accepted estimates; median |error| {} % over all seeds. The estimate of x5 still wanders at 5 s (see the diagnostics below).",
                        accepted.len(),
                        num(quantile(&abs_err, 0.5), 3)
                    ),
                )
                .headline_if(thesis_form),
            );
            sec.claims.push(
                Claim::new(
                    format!("{tag}: time to the stop"),
                    format!("{load}: the estimate is out after {t_time} s"),
                    format!("{t_time} s"),
                    t_time,
                    time,
                    Rule::Level { tol: 0.5 },
                    "The phase's length (the stop rule, or the 5 s limit when the rule has not fired): with the thesis's thresholds the estimate never settles to a window sd < 1e-6 m.",
                )
                .headline_if(thesis_form && li == 0),
            );
            sec.claims.push(Claim::new(
                format!("{tag}: stop rule fires"),
                format!("{load}: the stop rule ends the estimation (every time)"),
                "100 %",
                1.0,
                fired,
                Rule::Level { tol: 0.1 },
                "Share of seeds whose stop rule fired within 5 s.",
            ));
            sec.claims.push(Claim::new(
                format!("{tag}: within 1 %"),
                format!("{load}: the estimate is within 1 % (maximum error 0.6 %)"),
                "100 %",
                1.0,
                w1,
                Rule::Level { tol: 0.1 },
                format!(
                    "Share of seeds within 1 %; within 5 %: {} of the seeds.",
                    num(w5.mean * 100.0, 3) + " %"
                ),
            ));
            sec.claims.push(Claim::new(
                format!("{tag}: rejected"),
                format!("{load}: no estimate is implausible"),
                "0 %",
                0.0,
                rej,
                Rule::Level { tol: 0.0 },
                "Share of seeds whose estimate fell outside 600-3000 kg and was replaced by the fallback.",
            ));
            form_rows.push(vec![
                form.to_string(),
                load.to_string(),
                num(quantile(&err, 0.5), 3),
                num(quantile(&abs_err, 0.5), 3),
                pct(fired.mean),
                pct(w1.mean),
                pct(w5.mean),
                pct(rej.mean),
                num(time.mean, 4),
            ]);
            // The d_s0 band over time, every 10 ms.
            let len = c.runs.iter().map(|r| r.ds0.len()).min().unwrap_or(0);
            let mut b = Ds0Band {
                label: load.to_string(),
                true_ds0: c.case.scenario.plant.ds0(),
                t: Vec::new(),
                p50: Vec::new(),
                p10: Vec::new(),
                p90: Vec::new(),
            };
            for k in (0..len).step_by(10) {
                let v: Vec<f64> = c.runs.iter().map(|r| r.ds0[k]).collect();
                b.t.push(k as f64 / FS_HZ);
                b.p50.push(quantile(&v, 0.5));
                b.p10.push(quantile(&v, 0.1));
                b.p90.push(quantile(&v, 0.9));
            }
            bands.push(b);
            // How much the estimate still moves at the end: sd of the last 100 estimates.
            let sds: Vec<f64> = c
                .runs
                .iter()
                .filter(|r| r.ds0.len() >= 100)
                .map(|r| Summary::of(&r.ds0[r.ds0.len() - 100..]).sd)
                .collect();
            let p55_end: Vec<f64> = c
                .runs
                .iter()
                .filter_map(|r| r.p55.last().copied())
                .collect();
            sd_rows.push(vec![
                form.to_string(),
                load.to_string(),
                format!("{:.2e}", quantile(&sds, 0.5)),
                format!("{:.2e}", quantile(&p55_end, 0.5)),
            ]);
        }
        figs.push((form.to_string(), bands));
    }
    sec.figures.push(Figure {
        file: super::figures::FIG_DS0,
        caption: "The d_s0 estimate of the 5-state EKF over the phase, for every seed: median (line) and 10-90 % band (shaded) per load, with the true value (dashed), for each process-noise form.".into(),
    });
    sec.details.push(format!(
        "**Every form side by side** (medians over the seeds; shares of the seeds):\n\n{}",
        md_table(
            &[
                "form",
                "load",
                "median error %",
                "median abs. error %",
                "rule fires",
                "within 1 %",
                "within 5 %",
                "rejected",
                "mean phase length (s)"
            ],
            &form_rows
        )
    ));
    sec.details.push(format!(
        "**Why the rule does not fire.** At the end of the 5 s phase, the sample standard deviation of the last 100 estimates (the rule needs < 1e-6 m) and P55 (the rule needs < 1e-5 m²), medians over the seeds:\n\n{}",
        md_table(&["form", "load", "sd of the last 100 estimates (m)", "P55 at 5 s (m²)"], &sd_rows)
    ));
    // Stop-rule thresholds that would reproduce the thesis's stop times.
    let mut rows = Vec::new();
    let mut best: Option<(f64, String)> = None;
    for form in FORMS {
        for p55 in [1e-5, 1e-4, 1e-3] {
            for std in [1e-6, 1e-5, 1e-4, 1e-3] {
                let mut cells = vec![form.to_string(), format!("{p55:.0e}"), format!("{std:.0e}")];
                let mut fired_all = 0usize;
                let mut total = 0usize;
                let mut errs = Vec::new();
                let mut score = 0.0;
                for (li, (_, lq)) in LOADS.iter().enumerate() {
                    let c = st.get(
                        DS0,
                        &[("plant.load", lq), ("estimator.noise_form", &q(form))],
                    )?;
                    let mut times = Vec::new();
                    for r in &c.runs {
                        total += 1;
                        match replay_stop(r, p55, std, 100) {
                            Some((t, d)) => {
                                fired_all += 1;
                                times.push(t);
                                errs.push(((d - T72[li].0) / T72[li].0.abs() * 100.0).abs());
                            }
                            None => times.push(5.0),
                        }
                    }
                    let med = quantile(&times, 0.5);
                    score += (med / T72[li].2).ln().abs();
                    cells.push(num(med, 3));
                }
                let share_fired = fired_all as f64 / total.max(1) as f64;
                cells.push(pct(share_fired));
                cells.push(num(quantile(&errs, 0.5), 3));
                let label = format!(
                    "`noise_form = \"{form}\"`, `stop_p55 = {p55:.0e}`, `stop_std = {std:.0e}`"
                );
                if share_fired >= 0.9 && best.as_ref().is_none_or(|b| score < b.0) {
                    best = Some((
                        score,
                        format!(
                            "{label} (median stop times {} s; median |error| at the stop {} %)",
                            cells[3..6].join(" / "),
                            cells[7]
                        ),
                    ));
                }
                rows.push(cells);
            }
        }
    }
    sec.details.push(format!(
        "**Which stop rule would reproduce the thesis's 0.85 / 1.33 / 2.09 s?** The recorded phases replayed through the stage's `StopRule` with other thresholds (window 100; a seed whose rule does not fire counts 5 s): median stop time per load, the share of seeds whose rule fires, and the median |error| of the estimate at the stop:\n\n{}\n\nClosest to the thesis's times with the rule firing on at least 90 % of the seeds: {}.",
        md_table(&["form", "stop_p55", "stop_std", "unloaded (s)", "half (s)", "full (s)", "fires", "median abs. error at stop %"], &rows),
        best.map(|b| b.1).unwrap_or_else(|| "none of these thresholds".into())
    ));
    Ok((sec, figs))
}

fn pct(x: f64) -> String {
    format!("{} %", num(100.0 * x, 3))
}

// ---------------------------------------------------------------------------------------------
// Table 7.3

type MetricPick = fn(&RunMetrics) -> f64;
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

#[allow(clippy::type_complexity)]
fn table_7_3(
    st: &StudyRuns,
) -> Result<
    (
        Section,
        Vec<(String, Vec<(f64, f64, f64)>, Vec<(f64, f64, f64)>, f64)>,
        u64,
        Vec<(String, Vec<(String, Summary, f64)>)>,
    ),
    String,
> {
    let p = st.get(SUSPENSIONS, &[("controller.kind", "\"passive\"")])?;
    let o = st.get(SUSPENSIONS, &[("controller.kind", "\"osmc\"")])?;
    let i = st.get(SUSPENSIONS, &[("controller.kind", "\"iosmc\"")])?;
    let t = st.get(TRUE_STATES, &[])?;
    let mut sec = Section {
        title: "Table 7.3: passive, OSMC and IOSMC on road B".into(),
        intro: "Unloaded car, road B, 10 s, the controller given the true d_s0 (no estimation phase; the thesis's controller study), the 4-state EKF from x0 = 0. Every comparison is the per-seed paired ratio (the same road and sensor noise). A fourth case, OSMC fed the plant's true states (`estimator.states = \"plant\"`), separates the estimator's share from the controller's.".into(),
        ..Default::default()
    };
    let mut ratio_fig = Vec::new();
    let mut level_rows = Vec::new();
    let mut truth_rows = Vec::new();
    for (k, (name, pick, tp, to, ti)) in T73.iter().enumerate() {
        let (pv, ov, iv, tv) = (
            p.metric(*pick),
            o.metric(*pick),
            i.metric(*pick),
            t.metric(*pick),
        );
        level_rows.push(vec![
            name.to_string(),
            format!("{tp}"),
            fmt_summary(&Summary::of(&pv)),
            format!("{to}"),
            fmt_summary(&Summary::of(&ov)),
            format!("{ti}"),
            fmt_summary(&Summary::of(&iv)),
        ]);
        if k == 5 {
            let r = paired_ratio(&iv, &ov);
            sec.claims.push(Claim::new(
                "7.3 force RMS OSMC/IOSMC",
                "OSMC's force RMS against IOSMC's",
                num(to / ti, 4),
                to / ti,
                r,
                Rule::Effect { reference: 1.0 },
                "Both controllers spend a few hundred newtons RMS; the relay law's chatter is smoothed by eps = 1/3.",
            ));
            truth_rows.push(vec![
                name.to_string(),
                "-".into(),
                fmt_summary(&Summary::of(&tv)),
                fmt_summary(&paired_ratio(&ov, &tv)),
            ]);
            continue;
        }
        let ro = paired_ratio(&pv, &ov);
        let ri = paired_ratio(&pv, &iv);
        let rt = paired_ratio(&pv, &tv);
        let why_o = if k == 0 {
            format!(
                "OSMC lowers the weighted acceleration in the 1-4 Hz band (see the PSD); with the true states the ratio would be {}.",
                num(rt.mean, 3)
            )
        } else {
            String::new()
        };
        sec.claims.push(
            Claim::new(
                format!("7.3 {name}: OSMC/passive"),
                if k == 0 {
                    "OSMC improves ride comfort by 20.38 %".to_string()
                } else {
                    format!("OSMC against passive: {name}")
                },
                num(to / tp, 4),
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
            num(ti / tp, 4),
            ti / tp,
            ri,
            Rule::Effect { reference: 1.0 },
            "",
        ));
        ratio_fig.push((
            name.to_string(),
            vec![
                ("OSMC / passive".to_string(), ro, to / tp),
                ("IOSMC / passive".to_string(), ri, ti / tp),
                ("OSMC, true states / passive".to_string(), rt, f64::NAN),
            ],
        ));
        truth_rows.push(vec![
            name.to_string(),
            fmt_summary(&ro),
            fmt_summary(&rt),
            fmt_summary(&paired_ratio(&ov, &tv)),
        ]);
        if k == 0 || k == 2 {
            let r = paired_ratio(&iv, &ov);
            let (claim, why) = if k == 0 {
                (
                    "OSMC gives a lower a_w than IOSMC (better ride comfort)",
                    "Paired OSMC / IOSMC ratio of the Wk RMS.",
                )
            } else {
                (
                    "the maximum suspension deflection of OSMC is lower than IOSMC's",
                    "Paired OSMC / IOSMC ratio of the maximum |x2|.",
                )
            };
            sec.claims.push(
                Claim::new(
                    format!("7.3 {name}: OSMC/IOSMC"),
                    claim,
                    num(to / ti, 4),
                    to / ti,
                    r,
                    Rule::Effect { reference: 1.0 },
                    why,
                )
                .headline(),
            );
        }
    }
    // The estimator's share of the comfort gain.
    let (pa, oa, ta) = (p.metric(aw), o.metric(aw), t.metric(aw));
    let shares: Vec<f64> = (0..pa.len())
        .map(|s| {
            let g_ekf = 1.0 - oa[s] / pa[s];
            let g_true = 1.0 - ta[s] / pa[s];
            1.0 - g_ekf / g_true
        })
        .collect();
    let sh = Summary::of(&shares);
    sec.details.push(format!(
        "**Absolute values** (mean ± sd [95 % CI] over the seeds) against the thesis's:\n\n{}",
        md_table(
            &[
                "metric",
                "thesis passive",
                "bench passive",
                "thesis OSMC",
                "bench OSMC",
                "thesis IOSMC",
                "bench IOSMC"
            ],
            &level_rows
        )
    ));
    sec.details.push(format!(
        "**The estimator's share.** OSMC with the EKF's states against OSMC fed the plant's true states (same seeds):\n\n{}\n\nOf the comfort gain that OSMC achieves with the true states (1 - ratio), the EKF's estimation errors cost {} (per seed: 1 - gain with the EKF / gain with the true states).",
        md_table(&["metric", "OSMC (EKF) / passive", "OSMC (true states) / passive", "OSMC (true states) / OSMC (EKF)"], &truth_rows),
        fmt_summary_pct(&sh)
    ));
    sec.figures.push(Figure {
        file: super::figures::FIG_RATIOS,
        caption: "Table 7.3 as paired ratios to the passive car: mean and 95 % CI over the seeds (bars and whiskers), the thesis's ratio as a black dot.".into(),
    });
    sec.figures.push(Figure {
        file: super::figures::FIG_PSD,
        caption: "PSD of the sprung acceleration (solid) and its Wk-weighted form |Wk|² S (dashed) for passive, OSMC and IOSMC: one seed (the median seed of the OSMC/passive ratio) and the mean PSD over all seeds.".into(),
    });
    // PSD figure data.
    let ratios = paired_ratios(&pa, &oa);
    let mi = median_index(&ratios).unwrap_or(0);
    let mut psd = Vec::new();
    for (label, c) in [("passive", p), ("OSMC", o), ("IOSMC", i)] {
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
    Ok((sec, psd, st.seeds[mi], ratio_fig))
}

fn fmt_summary_pct(s: &Summary) -> String {
    format!(
        "{} ± {} % [{}, {}] %",
        num(100.0 * s.mean, 3),
        num(100.0 * s.sd, 2),
        num(100.0 * s.ci95_lo, 3),
        num(100.0 * s.ci95_hi, 3)
    )
}

// ---------------------------------------------------------------------------------------------
// Table 7.4

const T74: [[f64; 3]; 3] = [
    [0.3449, 0.4358, 0.4325],
    [0.3195, 0.3254, 0.3854],
    [0.2911, 0.2982, 0.3083],
];

#[allow(clippy::type_complexity)]
fn table_7_4(
    st: &StudyRuns,
) -> Result<(Section, [[f64; 3]; 3], [[Summary; 3]; 3], [[f64; 3]; 3]), String> {
    let mut sec = Section {
        title: "Table 7.4: the wrong load in the controller".into(),
        intro: "OSMC on road B, 10 s, no estimation phase: the real load (rows) against the load the controller (its sliding surface, its ms and its EKF) assumes (columns). Ratios are per-seed paired ratios to the row's diagonal cell (the same car and road).".into(),
        ..Default::default()
    };
    let cell = |r: usize, a: usize| -> Result<&CaseRuns, String> {
        st.get(
            LOAD_GRID,
            &[
                ("plant.load", LOADS[r].1),
                ("estimator.assumed_load", LOADS[a].1),
            ],
        )
    };
    let mut means = [[0.0; 3]; 3];
    let nan = Summary::of(&[]);
    let mut ratios = [[nan; 3]; 3];
    let mut mean_rows = Vec::new();
    let mut ratio_rows = Vec::new();
    let mut defl_rows = Vec::new();
    for r in 0..3 {
        let diag = cell(r, r)?;
        let mut mr = vec![LOADS[r].0.to_string()];
        let mut rr = vec![LOADS[r].0.to_string()];
        let mut dr = vec![LOADS[r].0.to_string()];
        for a in 0..3 {
            let c = cell(r, a)?;
            let s = Summary::of(&c.metric(aw));
            means[r][a] = s.mean;
            ratios[r][a] = paired_ratio(&diag.metric(aw), &c.metric(aw));
            mr.push(format!("{} ({})", fmt_summary(&s), T74[r][a]));
            rr.push(format!(
                "{} ({})",
                fmt_summary(&ratios[r][a]),
                num(T74[r][a] / T74[r][r], 4)
            ));
            dr.push(fmt_summary(&paired_ratio(
                &diag.metric(|m| m.susp_defl_rms_mm),
                &c.metric(|m| m.susp_defl_rms_mm),
            )));
            if a != r {
                let heavier = a > r;
                sec.claims.push(
                    Claim::new(
                        format!("7.4 real {}, assumed {}", LOADS[r].0, LOADS[a].0),
                        format!(
                            "a_w rises when the controller assumes a {} load than the real one",
                            if heavier {
                                "heavier"
                            } else {
                                "lighter (the thesis: falls)"
                            }
                        ),
                        num(T74[r][a] / T74[r][r], 4),
                        T74[r][a] / T74[r][r],
                        ratios[r][a],
                        Rule::Effect { reference: 1.0 },
                        "Paired ratio to the matched controller of the same car.",
                    )
                    .headline_if(r == 0 && a == 2),
                );
            }
        }
        mean_rows.push(mr);
        ratio_rows.push(rr);
        defl_rows.push(dr);
    }
    let (full_unl, full_full) = (cell(2, 0)?, cell(2, 2)?);
    let r = paired_ratio(
        &full_full.metric(|m| m.susp_defl_rms_mm),
        &full_unl.metric(|m| m.susp_defl_rms_mm),
    );
    sec.claims.push(
        Claim::new(
            "7.4 susp. defl., real full, assumed unloaded",
            "the RMS suspension deflection increases 2.67 times (real d_s0 -0.2 m, controller -0.15 m)",
            "2.67",
            2.67,
            r,
            Rule::Effect { reference: 1.0 },
            "Paired ratio of the RMS suspension deflection to the matched controller.",
        )
        .headline(),
    );
    for rl in [0usize, 1] {
        let r = paired_ratio(
            &cell(rl, rl)?.metric(|m| m.susp_defl_rms_mm),
            &cell(rl, 2)?.metric(|m| m.susp_defl_rms_mm),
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
            "Paired ratio of the RMS suspension deflection to the matched controller.",
        ));
    }
    for rl in [1usize, 2] {
        sec.claims.push(Claim::new(
            format!("7.5 conclusion 3: real {}, assumed unloaded", LOADS[rl].0),
            format!(
                "designing for the unloaded car increases a_w of the {} car",
                LOADS[rl].0
            ),
            "> 1",
            f64::NAN,
            ratios[rl][0],
            Rule::Direction {
                reference: 1.0,
                above: true,
            },
            format!(
                "The thesis's own Table 7.4 gives {} for this ratio.",
                num(T74[rl][0] / T74[rl][rl], 4)
            ),
        ));
    }
    sec.details.push(format!(
        "**Means of a_w (m/s²)**, mean ± sd [95 % CI] (the thesis's value in parentheses); rows: the real load, columns: the load the controller assumes:\n\n{}",
        md_table(&["real \\ assumed", "unloaded", "half", "full"], &mean_rows)
    ));
    sec.details.push(format!(
        "**Paired ratios of a_w to the diagonal** (the thesis's ratio in parentheses):\n\n{}",
        md_table(
            &["real \\ assumed", "unloaded", "half", "full"],
            &ratio_rows
        )
    ));
    sec.details.push(format!(
        "**Paired ratios of the RMS suspension deflection to the diagonal:**\n\n{}",
        md_table(&["real \\ assumed", "unloaded", "half", "full"], &defl_rows)
    ));
    sec.figures.push(Figure {
        file: super::figures::FIG_GRID,
        caption: "Table 7.4 as heat maps: the mean a_w of each cell, and its paired ratio to the row's diagonal, with the thesis's values in parentheses.".into(),
    });
    Ok((sec, means, ratios, T74))
}

// ---------------------------------------------------------------------------------------------
// Tables 7.5-7.7

fn tables_7_5_to_7_7() -> Section {
    let car = CarParams::default();
    let d = DEFAULT_DELTA;
    let mut sec = Section {
        title: "Tables 7.5-7.7: sliding-surface eigenvalues and the gain change".into(),
        intro: "Deterministic: the OSMC design of `bench design` (`design_osmc`) for the d̂s0 the thesis's controller held (its estimates -0.1519 and -0.2001 m), with the printed weights; and the change of the effective gain U ms_hat / ms of eq 7.2 for the thesis's estimates d̂s0 (columns) on the real loads (rows), in %. `bench design --ds0 D --delta D1,D2,D3` prints the same eigenvalues.".into(),
        ..Default::default()
    };
    let designs: [(&str, [f64; 3], f64, [&str; 3]); 4] = [
        (
            "δ as printed, d̂s0 = -0.1519",
            d,
            -0.1519,
            ["-1.6838", "-15.7499", "61.3728"],
        ),
        (
            "δ3 / 2, d̂s0 = -0.1519",
            [d[0], d[1], d[2] / 2.0],
            -0.1519,
            ["-2.4030", "-22.2621", "59.0151"],
        ),
        (
            "δ as printed, d̂s0 = -0.2001",
            d,
            -0.2001,
            ["-1.6888", "-20.8871", "59.7216"],
        ),
        (
            "δ2 / 2, d̂s0 = -0.2001",
            [d[0], d[1] / 2.0, d[2]],
            -0.2001,
            ["-1.18715", "-18.4616", "60.7105"],
        ),
    ];
    let mut rows = Vec::new();
    for (label, delta, ds0, printed) in designs {
        let (bench, text) = match design_osmc(&car, car.ms(ds0), delta) {
            Ok(des) => {
                let e = des.sliding_eigenvalues;
                let real = e
                    .iter()
                    .find(|x| x[1] == 0.0)
                    .copied()
                    .unwrap_or([f64::NAN, 0.0]);
                let pair = e
                    .iter()
                    .find(|x| x[1] != 0.0)
                    .copied()
                    .unwrap_or([f64::NAN, f64::NAN]);
                let v = [real[0], pair[0], pair[1].abs()];
                (v, format!("{:.4}, {:.4} ± {:.4}i", v[0], v[1], v[2]))
            }
            Err(e) => ([f64::NAN; 3], format!("design failed: {e}")),
        };
        let mut worst = Verdict::Holds;
        for (k, p) in printed.iter().enumerate() {
            let t: f64 = p.parse().unwrap_or(f64::NAN);
            let v = verdict(
                &Rule::Digits {
                    half_unit: half_unit_of(p),
                },
                t,
                &Summary::of(&[bench[k]]),
            );
            worst = worst.max(v);
        }
        let thesis_text = format!("{}, {} ± {}i", printed[0], printed[1], printed[2]);
        rows.push(vec![
            label.to_string(),
            thesis_text.clone(),
            text.clone(),
            worst.md(),
        ]);
        let mut c = Claim::new(
            format!("7.5/7.6 {label}"),
            format!("sliding-motion eigenvalues for {label}"),
            thesis_text,
            printed[0].parse().unwrap_or(f64::NAN),
            Summary::of(&[bench[0]]),
            Rule::Digits { half_unit: half_unit_of(printed[0]) },
            "Worst of the three printed numbers (the real eigenvalue, the real and imaginary part of the pair).",
        );
        c.verdict = worst;
        c.bench_text = Some(text);
        c.headline = true;
        sec.claims.push(c);
    }
    sec.details.push(format!(
        "**Tables 7.5 and 7.6** (Table 7.5's third row is Table 7.6's first, and Table 7.6's third is Table 7.5's first):\n\n{}",
        md_table(&["design", "thesis", "bench", "verdict"], &rows)
    ));
    let real = [-0.15092, -0.175, -0.2];
    let hat = [-0.1519, -0.1762, -0.2001];
    let t77 = [
        ["0.6747", "17.1491", "33.5120"],
        ["-13.4590", "0.7024", "14.7682"],
        ["-24.5561", "-12.2105", "0.05157"],
    ];
    let names = ["unloaded", "half", "full"];
    let mut rows = Vec::new();
    for r in 0..3 {
        let mut row = vec![names[r].to_string()];
        for a in 0..3 {
            let b = 100.0 * (car.ms(hat[a]) / car.ms(real[r]) - 1.0);
            let t: f64 = t77[r][a].parse().unwrap_or(f64::NAN);
            let c = Claim::new(
                format!("7.7 real {}, design {}", names[r], names[a]),
                format!("gain change {} %", t77[r][a]),
                format!("{} %", t77[r][a]),
                t,
                Summary::of(&[b]),
                Rule::Digits { half_unit: half_unit_of(t77[r][a]) },
                "100 (ms(d̂s0) / ms(d_s0) - 1), eq 7.2. The thesis's d̂s0 is itself printed to 0.1 mm, which alone moves a cell by up to about 0.03 percentage points.",
            );
            row.push(format!("{} ({}) {}", num(b, 5), t77[r][a], c.verdict.md()));
            let quoted = (r == 2 && a == 0) || (r == 0 && a == 2);
            sec.claims.push(c.headline_if(quoted));
        }
        rows.push(row);
    }
    sec.details.push(format!(
        "**Table 7.7**, the bench's gain change in % (the thesis's in parentheses) and the verdict; rows: the real load, columns: the thesis's estimate the controller holds:\n\n{}",
        md_table(&["real \\ design", "d̂s0 = -0.1519", "-0.1762", "-0.2001"], &rows)
    ));
    sec
}

// ---------------------------------------------------------------------------------------------
// The combined run

fn combined(st: &StudyRuns) -> Result<Section, String> {
    let ph = st.get(
        COMBINED,
        &[
            ("controller.kind", "\"passive\""),
            ("estimator.start", "\"handover\""),
        ],
    )?;
    let oh = st.get(
        COMBINED,
        &[
            ("controller.kind", "\"osmc\""),
            ("estimator.start", "\"handover\""),
        ],
    )?;
    let or = st.get(
        COMBINED,
        &[
            ("controller.kind", "\"osmc\""),
            ("estimator.start", "\"reset\""),
        ],
    )?;
    let p = st.get(SUSPENSIONS, &[("controller.kind", "\"passive\"")])?;
    let o = st.get(SUSPENSIONS, &[("controller.kind", "\"osmc\"")])?;
    let wrong = st.get(
        LOAD_GRID,
        &[
            ("plant.load", "\"unloaded\""),
            ("estimator.assumed_load", "\"full\""),
        ],
    )?;
    let mut sec = Section {
        title: "The combined run: estimate d_s0, then control with it".into(),
        intro: "The bench's default scenario: the d_s0 phase (passive, up to 5 s), then OSMC designed for the accepted estimate (or the fallback) for 10 s, with the 4-state EKF handed over from the phase or reset (the thesis's eq 6.16). Its passive twin runs the same phase and the same road after it. OSMC with the true d_s0 and OSMC assuming the full load (both on the unloaded car) are compared through their own passive twins (Table 7.3's passive car, the same seeds).".into(),
        ..Default::default()
    };
    let rh = paired_ratios(&ph.metric(aw), &oh.metric(aw));
    let rr = paired_ratios(&ph.metric(aw), &or.metric(aw));
    let rt = paired_ratios(&p.metric(aw), &o.metric(aw));
    let rw = paired_ratios(&p.metric(aw), &wrong.metric(aw));
    let thesis = 0.3449 / 0.4332;
    sec.claims.push(
        Claim::new(
            "combined (handover): OSMC/passive",
            "estimating d_s0 and controlling with it improves ride comfort (Table 7.3: 20.38 %)",
            num(thesis, 4),
            thesis,
            Summary::of(&rh),
            Rule::Effect { reference: 1.0 },
            "Paired with the passive twin on the same road after the phase.",
        )
        .headline(),
    );
    sec.claims.push(Claim::new(
        "combined (reset): OSMC/passive",
        "the same with the thesis's EKF restart (eq 6.16)",
        num(thesis, 4),
        thesis,
        Summary::of(&rr),
        Rule::Effect { reference: 1.0 },
        "The reset's transient (x0 = 0 on a moving car) costs a burst of force in the first 0.1 s.",
    ));
    let vs_true: Vec<f64> = rh.iter().zip(&rt).map(|(a, b)| a / b).collect();
    sec.claims.push(
        Claim::new(
            "combined / true d_s0",
            "with the estimate, OSMC is as good as with the true d_s0 (within 2 %)",
            "1",
            1.0,
            Summary::of(&vs_true),
            Rule::Level { tol: 0.02 },
            format!(
                "Per seed, the combined run's ratio to its passive twin over OSMC-with-the-true-d_s0's ratio to its own. Below 1 means the estimate does *better* than the truth: the tau2 estimate is biased light (mean d_s0 used {} m against {} m), and a lighter assumed load lowers a_w (Table 7.4's unloaded row read backwards).",
                num(Summary::of(&oh.metric(|m| m.ds0_used)).mean, 4),
                oh.case.scenario.plant.ds0()
            ),
        )
        .headline(),
    );
    let vs_wrong: Vec<f64> = rh.iter().zip(&rw).map(|(a, b)| a / b).collect();
    let tw = (0.3449 / 0.4332) / (0.4325 / 0.4332);
    sec.claims.push(
        Claim::new(
            "combined / assumed full load",
            "estimating beats assuming the worst case (full load) on the unloaded car",
            num(tw, 4),
            tw,
            Summary::of(&vs_wrong),
            Rule::Effect { reference: 1.0 },
            "Per seed, the combined run's ratio to its twin over the full-load controller's ratio to its twin.",
        )
        .headline(),
    );
    let used = Summary::of(&oh.metric(|m| m.ds0_used));
    let rej = share(&oh.runs, Run::rejected);
    let rr_h = Summary::of(&paired_ratios(&oh.metric(aw), &or.metric(aw)));
    sec.details.push(format!(
        "The d_s0 the controller used: {} m (true: {} m); {} of the estimates rejected for the fallback. The reset against the handover (paired a_w ratio): {}. Ratios to the passive twin: with the true d_s0 {}, assuming the full load {}.",
        fmt_summary(&used),
        oh.case.scenario.plant.ds0(),
        pct(rej.mean),
        fmt_summary(&rr_h),
        fmt_summary(&Summary::of(&rt)),
        fmt_summary(&Summary::of(&rw)),
    ));
    Ok(sec)
}
