//! Table 7.2: estimating d_s0 for the three loads, per process-noise form, with the d_s0 bands
//! of the figure, every estimator against the information bound (`table_7_2_bound`) and the
//! replay of the stop rule with other thresholds.

use super::helpers::{pct, q, quantile, share, ALT, FORMS, LOADS, PRINTED};
use super::table_7_2_bound::{
    at_stop_claims, bias_text, bound_details, excludes_0, load_bounds, sd_rule_details, LoadBound,
};
use super::types::{Claim, Ds0Band, Ds0Panel, Figure, Section};
use super::ClaimsError;
use crate::study::cases::{CaseRuns, Run, StudyRuns, DS0};
use crate::study::verdict::Rule;
use qc_analysis::fmt::{fmt_sig, md_table};
use qc_analysis::stats::Summary;
use qc_stages::ekf::StopRule;
use qc_stages::score::FS_HZ;

/// Per load: (true d_s0 m, the thesis's estimate m, the thesis's stop time s).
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

/// The d_s0 case of one load (its quoted value) and noise form.
fn ds0_case<'a>(st: &'a StudyRuns, form: &str, lq: &str) -> Result<&'a CaseRuns, ClaimsError> {
    st.get(
        DS0,
        &[("plant.load", lq), ("estimator.noise_form", &q(form))],
    )
}

/// The section of Table 7.2 and the d_s0 bands of its figure.
pub(super) fn section(st: &StudyRuns) -> Result<(Section, Vec<Ds0Panel>), ClaimsError> {
    let mut sec = Section {
        title: "Table 7.2: estimating d_s0 for the three loads".into(),
        intro: "The 5-state EKF on the passive car, road B, from x5 = -0.2 m, with the thesis's stop rule (P55 < 1e-5, then 100 consecutive estimates with a sample standard deviation < 1e-6) and the bench's limit of 5 s; per load and per process-noise form (`estimator.noise_form`: `tau2` is the thesis's W Q Wᵀ as printed, `tau` is τ Q, `unit` is Q). The claims show `tau2` and `tau`, the two readings of the thesis (docs/model.md section 5); `unit` is in the tables below, beside the exact filter (`estimator.kind = \"exact\"`, scenario `thesis_7_2_exact`, docs/model.md section 5.1), the maximum-likelihood fit of the same windows and the information bound (section 5.2). The error is (estimate - true) / |true| in %, judged over the accepted estimates; a rejected estimate (ms outside 600-3000 kg, replaced by the fallback) is counted by its own row, and with its raw value in the medians below.".into(),
        ..Default::default()
    };
    let mut form_rows = Vec::new();
    let mut figs = Vec::new();
    let mut sd_rows = Vec::new();
    let (mut printed, mut alt) = (Vec::new(), Vec::new());
    let lb = load_bounds(st)?;
    for form in FORMS {
        let mut bands = Vec::new();
        for (li, (load, lq)) in LOADS.iter().enumerate() {
            let c = ds0_case(st, form, lq)?;
            let s = LoadStats::of(c);
            let claims = load_claims(&s, form, li, load, &lb[li]);
            if form == PRINTED {
                printed.extend(claims);
            } else if form == ALT {
                alt.extend(claims);
            }
            form_rows.push(s.form_row(form, load));
            bands.push(ds0_band(c, load));
            sd_rows.push(end_spread_row(c, form, load));
        }
        figs.push((form.to_string(), bands));
    }
    for (mut p, a) in printed.into_iter().zip(alt) {
        p.alt = Some(a.reading());
        sec.claims.push(p);
    }
    let (at_stop, at_stop_text) = at_stop_claims(st, &T72.map(|t| t.2))?;
    sec.claims.extend(at_stop);
    sec.figures.push(Figure {
        file: super::types::FIG_DS0,
        caption: "The d_s0 estimate of the 5-state EKF over the phase, for every seed: median (line) and 10-90 % band (shaded) per load, with the true value (dashed), for each process-noise form.".into(),
    });
    sec.details.push(form_details(&form_rows));
    sec.details.push(bound_details(&lb));
    sec.details.push(sd_rule_details(st)?);
    sec.details.push(at_stop_text);
    sec.details.push(format!(
        "**Why the rule does not fire.** At the end of the 5 s phase, the sample standard deviation of the last 100 estimates (the rule needs < 1e-6 m) and P55 (the rule needs < 1e-5 m²), medians over the seeds:\n\n{}",
        md_table(&["form", "load", "sd of the last 100 estimates (m)", "P55 at 5 s (m²)"], &sd_rows)
    ));
    sec.details.push(stop_rule_details(st, &lb)?);
    Ok((sec, figs))
}

/// The estimate's statistics over the seeds of one case.
struct LoadStats {
    /// The error in % per seed (NaN where there is none).
    err: Vec<f64>,
    /// The error of the accepted estimates.
    accepted: Vec<f64>,
    abs_err: Vec<f64>,
    time: Summary,
    fired: Summary,
    w1: Summary,
    w5: Summary,
    rej: Summary,
    /// The median over the seeds of the sd of the last 100 estimates of the phase, m.
    end_sd: f64,
}

impl LoadStats {
    fn of(c: &CaseRuns) -> LoadStats {
        let err = c.metric(|m| m.ds0_error_pct.unwrap_or(f64::NAN));
        // The error claim is judged on the accepted estimates (a rejected one has its row).
        let accepted: Vec<f64> = c
            .runs
            .iter()
            .filter(|r| !r.rejected())
            .map(|r| r.m.ds0_error_pct.unwrap_or(f64::NAN))
            .collect();
        let abs_err: Vec<f64> = err.iter().map(|e| e.abs()).collect();
        LoadStats {
            time: Summary::of(&c.metric(|m| m.ds0_stop_time_s.unwrap_or(f64::NAN))),
            fired: share(&c.runs, Run::rule_fired),
            w1: share(&c.runs, |r| {
                r.m.ds0_error_pct.is_some_and(|e| e.abs() < 1.0)
            }),
            w5: share(&c.runs, |r| {
                r.m.ds0_error_pct.is_some_and(|e| e.abs() < 5.0)
            }),
            rej: share(&c.runs, Run::rejected),
            end_sd: quantile(&end_sds(c), 0.5),
            err,
            accepted,
            abs_err,
        }
    }

    /// Its row of the table of every form.
    fn form_row(&self, form: &str, load: &str) -> Vec<String> {
        vec![
            form.to_string(),
            load.to_string(),
            fmt_sig(quantile(&self.err, 0.5), 3),
            fmt_sig(quantile(&self.abs_err, 0.5), 3),
            pct(self.fired.mean),
            pct(self.w1.mean),
            pct(self.w5.mean),
            pct(self.rej.mean),
            fmt_sig(self.time.mean, 4),
        ]
    }
}

/// The five claims of one load and form (error, time, the rule fires, within 1 %, rejected).
fn load_claims(s: &LoadStats, form: &str, li: usize, load: &str, lb: &LoadBound) -> Vec<Claim> {
    let (true_ds0, t_est, t_time) = T72[li];
    let t_err = (t_est - true_ds0) / true_ds0.abs() * 100.0;
    let tag = format!("7.2 {load}");
    let thesis_form = form == PRINTED;
    let fi = FORMS.iter().position(|f| *f == form).unwrap_or(0);
    let b = &lb.thesis[fi];
    let bias = format!(
        "Against the bound of the same windows (below): the error is {} with a mean of {} % (its 95 % interval {} 0), {} % of the mean squared error; the maximum-likelihood fit on the thesis's Euler model errs by {} %, on the exact model by {} %; efficiency {}.",
        if excludes_0(&b.err) { "a bias" } else { "not shown to be a bias" },
        bias_text(&b.err),
        if excludes_0(&b.err) { "excludes" } else { "contains" },
        fmt_sig(100.0 * b.err.mean * b.err.mean / b.mse, 2),
        bias_text(&lb.euler.err),
        bias_text(&lb.ml.err),
        fmt_sig(b.efficiency, 3)
    );
    let fired = if s.fired.mean == 0.0 {
        "the stop rule fired on none of the seeds".to_string()
    } else {
        format!("the stop rule fired on {} of the seeds", pct(s.fired.mean))
    };
    vec![
        Claim::new(
            format!("{tag}: error"),
            format!("{load}: d̂s0 = {t_est} m, error {} %", fmt_sig(t_err, 3)),
            format!("{} %", fmt_sig(t_err, 3)),
            t_err,
            Summary::of(&s.accepted),
            Rule::Level,
            format!(
                "Over the {} accepted estimates; median |error| {} % over all seeds. {bias} At the end of the phase the sd of the last 100 estimates is {:.2e} m (median over the seeds; the rule needs < 1e-6 m).",
                s.accepted.len(),
                fmt_sig(quantile(&s.abs_err, 0.5), 3),
                s.end_sd
            ),
        )
        .headline_if(thesis_form),
        Claim::new(
            format!("{tag}: time to the stop"),
            format!("{load}: the estimate is out after {t_time} s"),
            format!("{t_time} s"),
            t_time,
            s.time,
            Rule::Level,
            format!(
                "The phase's length (the stop rule, or the 5 s limit when the rule has not fired): {fired}."
            ),
        )
        .headline_if(thesis_form && li == 0),
        Claim::new(
            format!("{tag}: stop rule fires"),
            format!("{load}: the stop rule ends the estimation (every time)"),
            "100 %",
            1.0,
            s.fired,
            Rule::Level,
            "Share of seeds whose stop rule fired within 5 s.",
        ),
        Claim::new(
            format!("{tag}: within 1 %"),
            format!("{load}: the estimate is within 1 % (maximum error 0.6 %)"),
            "100 %",
            1.0,
            s.w1,
            Rule::Level,
            format!(
                "Share of seeds within 1 %; within 5 %: {} of the seeds.",
                fmt_sig(s.w5.mean * 100.0, 3) + " %"
            ),
        ),
        Claim::new(
            format!("{tag}: rejected"),
            format!("{load}: no estimate is implausible"),
            "0 %",
            0.0,
            s.rej,
            Rule::Level,
            "Share of seeds whose estimate fell outside 600-3000 kg and was replaced by the fallback.",
        ),
    ]
}

/// The d_s0 band of one case over time, every 10 ms.
fn ds0_band(c: &CaseRuns, load: &str) -> Ds0Band {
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
    b
}

/// Per seed, the sd of the last 100 estimates of the phase.
fn end_sds(c: &CaseRuns) -> Vec<f64> {
    c.runs
        .iter()
        .filter(|r| r.ds0.len() >= 100)
        .map(|r| Summary::of(&r.ds0[r.ds0.len() - 100..]).sd)
        .collect()
}

/// How much the estimate still moves at the end: the median sd of the last 100 estimates, and
/// the median P55 at the end.
fn end_spread_row(c: &CaseRuns, form: &str, load: &str) -> Vec<String> {
    let sds = end_sds(c);
    let p55_end: Vec<f64> = c
        .runs
        .iter()
        .filter_map(|r| r.p55.last().copied())
        .collect();
    vec![
        form.to_string(),
        load.to_string(),
        format!("{:.2e}", quantile(&sds, 0.5)),
        format!("{:.2e}", quantile(&p55_end, 0.5)),
    ]
}

/// The table of every form side by side.
fn form_details(form_rows: &[Vec<String>]) -> String {
    format!(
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
            form_rows
        )
    )
}

/// Stop-rule thresholds that would reproduce the thesis's stop times: every form and threshold
/// pair replayed, and the closest that fires on at least 90 % of the seeds.
fn stop_rule_details(st: &StudyRuns, lb: &[LoadBound]) -> Result<String, ClaimsError> {
    let mut rows = Vec::new();
    let mut best: Option<(f64, String)> = None;
    for form in FORMS {
        for p55 in [1e-5, 1e-4, 1e-3] {
            for std in [1e-6, 1e-5, 1e-4, 1e-3] {
                let (cells, score, share_fired, at_stop) = replay_thresholds(st, form, p55, std)?;
                let label = format!(
                    "`noise_form = \"{form}\"`, `stop_p55 = {p55:.0e}`, `stop_std = {std:.0e}`"
                );
                if share_fired >= 0.9 && best.as_ref().is_none_or(|b| score < b.0) {
                    let fi = FORMS.iter().position(|f| *f == form).unwrap_or(0);
                    let at_end =
                        lb.iter().map(|l| l.thesis[fi].mean_abs).sum::<f64>() / lb.len() as f64;
                    let exact = lb.iter().map(|l| l.exact.mean_abs).sum::<f64>() / lb.len() as f64;
                    best = Some((
                        score,
                        format!(
                            "{label} (median stop times {} s; median |error| at the stop {} %). Its mean |error| at the stop, {} %, is {} the same filter's at the end of the 5 s window ({} %, the table against the bound, mean over the loads) and {} the exact filter's at 5 s ({} %)",
                            cells[3..6].join(" / "),
                            cells[7],
                            fmt_sig(at_stop, 3),
                            if at_stop > at_end { "worse than" } else { "no worse than" },
                            fmt_sig(at_end, 3),
                            if at_stop > exact { "worse than" } else { "no worse than" },
                            fmt_sig(exact, 3)
                        ),
                    ));
                }
                rows.push(cells);
            }
        }
    }
    Ok(format!(
        "**Which stop rule would reproduce the thesis's 0.85 / 1.33 / 2.09 s?** The recorded phases replayed through the stage's `StopRule` with other thresholds (window 100; a seed whose rule does not fire counts 5 s): median stop time per load, the share of seeds whose rule fires, and the median, RMS and mean |error| of the estimate at the stop (over the seeds whose rule fires):\n\n{}\n\nClosest to the thesis's times with the rule firing on at least 90 % of the seeds: {}.",
        md_table(&["form", "stop_p55", "stop_std", "unloaded (s)", "half (s)", "full (s)", "fires", "median abs. error at stop %", "RMS error at stop %", "mean abs. error at stop %"], &rows),
        best.map(|b| b.1).unwrap_or_else(|| "none of these thresholds".into())
    ))
}

/// One form's phases replayed with the thresholds (p55, std): its table row, its distance to
/// the thesis's stop times (sum of |ln(median / thesis)| over the loads), the share of seeds
/// whose rule fired and the mean |error| at the stop, %.
fn replay_thresholds(
    st: &StudyRuns,
    form: &str,
    p55: f64,
    std: f64,
) -> Result<(Vec<String>, f64, f64, f64), ClaimsError> {
    let mut cells = vec![form.to_string(), format!("{p55:.0e}"), format!("{std:.0e}")];
    let mut fired_all = 0usize;
    let mut total = 0usize;
    let mut errs = Vec::new();
    let mut score = 0.0;
    for (li, (_, lq)) in LOADS.iter().enumerate() {
        let c = ds0_case(st, form, lq)?;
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
        cells.push(fmt_sig(med, 3));
    }
    let share_fired = fired_all as f64 / total.max(1) as f64;
    cells.push(pct(share_fired));
    cells.push(fmt_sig(quantile(&errs, 0.5), 3));
    // No seed fired: no error at the stop (n/a, never 0).
    let n = errs.len() as f64;
    cells.push(fmt_sig(
        (errs.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        3,
    ));
    let mean_abs = errs.iter().sum::<f64>() / n;
    cells.push(fmt_sig(mean_abs, 3));
    Ok((cells, score, share_fired, mean_abs))
}
