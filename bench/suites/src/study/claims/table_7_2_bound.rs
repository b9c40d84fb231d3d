//! Table 7.2 against the information bound (docs/model.md sections 5.2-5.4): every estimator
//! of the case (the thesis's filters under each noise form, the exact filter) beside the
//! maximum-likelihood fit of the same windows and its sd, with each one's efficiency; the fit on
//! the Euler model, which measures what the thesis's discretisation alone does to d_s0; the
//! exact filter with its sd rule; and the thesis's errors at its stop times against the bound's
//! sd there. The figures are `qc_analysis::bound`'s, as `bench bound` computes them from logs.

use super::helpers::{q, FORMS, LOADS};
use super::types::Claim;
use super::ClaimsError;
use crate::study::cases::{CaseRuns, StudyRuns, WindowFit, DS0, DS0_EXACT, T72_STOP_TICKS};
use crate::study::verdict::Rule;
use qc_analysis::bound::{ScoreOver, Scored};
use qc_analysis::fmt::{fmt_sig, md_table};
use qc_analysis::stats::Summary;
use qc_stages::score::FS_HZ;

/// The thesis's errors in Table 7.2 are below this, % (at its stop times 0.85-2.1 s).
pub(super) const THESIS_BELOW_PCT: f64 = 0.7;

/// The exact filter's case of one load (its quoted value) with the stop rule `stop`.
pub(super) fn exact_case<'a>(
    st: &'a StudyRuns,
    lq: &str,
    stop: &str,
) -> Result<&'a CaseRuns, ClaimsError> {
    st.get(
        DS0_EXACT,
        &[("plant.load", lq), ("estimator.stop", &q(stop))],
    )
}

/// The bound of one load: the ML fit of each seed's window (from the exact filter's case with
/// the rule off), in the study's seed order.
pub(super) struct Bound<'a> {
    case: &'a CaseRuns,
    true_ds0: f64,
    fits: Vec<&'a WindowFit>,
}

impl<'a> Bound<'a> {
    pub(super) fn of(st: &'a StudyRuns, lq: &str) -> Result<Bound<'a>, ClaimsError> {
        let case = exact_case(st, lq, "none")?;
        let fits = case
            .runs
            .iter()
            .map(|r| {
                r.fit.as_ref().ok_or_else(|| ClaimsError::NoFit {
                    case: case.case.name.clone(),
                    seed: r.seed,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Bound {
            case,
            true_ds0: case.case.scenario.plant.ds0(),
            fits,
        })
    }

    fn pct(&self, d: f64) -> f64 {
        (d - self.true_ds0) / self.true_ds0.abs() * 100.0
    }

    fn sd_pct(&self, sd: f64) -> f64 {
        sd / self.true_ds0.abs() * 100.0
    }

    /// The ML fit as an estimator (its err^2/sd^2 in the place of err^2/P55).
    pub(super) fn ml(&self) -> Vec<Scored> {
        self.fits
            .iter()
            .map(|f| Scored {
                err_pct: self.pct(f.ds0),
                ml_err_pct: self.pct(f.ds0),
                sd_pct: self.sd_pct(f.sd),
                z55: Some(((f.ds0 - self.true_ds0) / f.sd).powi(2)),
                accepted: true,
            })
            .collect()
    }

    /// The same fit on the Euler model, against the exact model's bound.
    pub(super) fn euler(&self) -> Vec<Scored> {
        self.fits
            .iter()
            .map(|f| Scored {
                err_pct: self.pct(f.euler_ds0),
                ml_err_pct: self.pct(f.ds0),
                sd_pct: self.sd_pct(f.sd),
                z55: Some(((f.euler_ds0 - self.true_ds0) / f.euler_sd).powi(2)),
                accepted: true,
            })
            .collect()
    }

    /// The windows of `c` (an estimator's case of the same load) scored against this bound:
    /// its estimate and P55 at the window's end. Its windows must be the fit's, seed by seed.
    pub(super) fn score(&self, c: &CaseRuns) -> Result<Vec<Scored>, ClaimsError> {
        c.runs
            .iter()
            .zip(&self.case.runs)
            .zip(&self.fits)
            .map(|((r, b), f)| {
                let same = r.seed == b.seed && (r.window == 0 || r.window == b.window);
                if !same {
                    return Err(ClaimsError::OtherWindow {
                        case: c.case.name.clone(),
                        label: c.case.label.clone(),
                        seed: r.seed,
                        bound_case: self.case.case.name.clone(),
                        bound_label: self.case.case.label.clone(),
                        bound_seed: b.seed,
                    });
                }
                let (d, p55) = r.end_estimate().ok_or_else(|| ClaimsError::NoPhase {
                    case: c.case.name.clone(),
                    label: c.case.label.clone(),
                    seed: r.seed,
                })?;
                Ok(Scored {
                    err_pct: self.pct(d),
                    ml_err_pct: self.pct(f.ds0),
                    sd_pct: self.sd_pct(f.sd),
                    z55: (p55.is_finite() && p55 > 0.0).then(|| (d - self.true_ds0).powi(2) / p55),
                    accepted: !r.rejected(),
                })
            })
            .collect()
    }

    /// The bound's sd after the thesis's stop time `i` of [`T72_STOP_TICKS`], % per seed (the
    /// seeds whose prefix is concave there).
    pub(super) fn sd_at(&self, i: usize) -> Vec<f64> {
        self.fits
            .iter()
            .filter_map(|f| f.sd_at.get(i).copied().flatten())
            .map(|sd| self.sd_pct(sd))
            .collect()
    }
}

/// "+0.891 [+0.615, +1.167]" of a bias, %.
pub(super) fn bias_text(s: &Summary) -> String {
    let sig = |v: f64| {
        let t = fmt_sig(v, 3);
        if v > 0.0 {
            format!("+{t}")
        } else {
            t
        }
    };
    if s.n < 2 {
        return sig(s.mean);
    }
    format!("{} [{}, {}]", sig(s.mean), sig(s.ci95_lo), sig(s.ci95_hi))
}

/// Whether a bias's 95 % interval excludes 0.
pub(super) fn excludes_0(s: &Summary) -> bool {
    s.n >= 2 && (s.ci95_lo > 0.0 || s.ci95_hi < 0.0)
}

/// One estimator's row of the table against the bound.
fn score_row(load: &str, name: &str, s: &ScoreOver) -> Vec<String> {
    let acc = s.windows - s.rejected;
    vec![
        load.to_string(),
        name.to_string(),
        bias_text(&s.err),
        fmt_sig(s.err.sd, 3),
        fmt_sig(s.mean_abs, 3),
        fmt_sig(s.mean_abs / s.ml_mean_abs, 3),
        format!("{}/{acc}", s.within_1),
        s.rejected.to_string(),
        s.z55.map_or("-".into(), |z| fmt_sig(z.median, 3)),
        fmt_sig(s.efficiency, 3),
    ]
}

/// The figures over seeds of one estimator of one load.
fn over(scored: &[Scored], what: &str, load: &str) -> Result<ScoreOver, ClaimsError> {
    ScoreOver::of(scored).ok_or_else(|| ClaimsError::NoAcceptedEstimate {
        load: load.into(),
        what: what.into(),
    })
}

/// The per-load figures the section's sentences state.
pub(super) struct LoadBound {
    pub load: &'static str,
    pub ml: ScoreOver,
    pub euler: ScoreOver,
    /// Per noise form (in [`FORMS`]' order).
    pub thesis: Vec<ScoreOver>,
    pub exact: ScoreOver,
}

/// Every load's estimators against the bound.
pub(super) fn load_bounds(st: &StudyRuns) -> Result<Vec<LoadBound>, ClaimsError> {
    let mut out = Vec::new();
    for (load, lq) in LOADS {
        let b = Bound::of(st, lq)?;
        let mut thesis = Vec::new();
        for form in FORMS {
            let c = st.get(
                DS0,
                &[("plant.load", lq), ("estimator.noise_form", &q(form))],
            )?;
            thesis.push(over(&b.score(c)?, &format!("thesis {form}"), load)?);
        }
        out.push(LoadBound {
            load,
            ml: over(&b.ml(), "the ML fit", load)?,
            euler: over(&b.euler(), "the Euler-model fit", load)?,
            thesis,
            exact: over(&b.score(exact_case(st, lq, "none")?)?, "exact", load)?,
        });
    }
    Ok(out)
}

/// "a / b / c" of a figure per load.
fn per_load(lb: &[LoadBound], f: impl Fn(&LoadBound) -> String) -> String {
    lb.iter().map(f).collect::<Vec<_>>().join(" / ")
}

/// How many of the loads `pred` holds for, in words ("every load", "2 of 3 loads").
fn on_loads(lb: &[LoadBound], pred: impl Fn(&LoadBound) -> bool) -> String {
    let k = lb.iter().filter(|l| pred(l)).count();
    if k == lb.len() {
        "every load".into()
    } else {
        format!("{k} of {} loads", lb.len())
    }
}

/// The table of every estimator against the bound, and what it says about the `tau` error.
pub(super) fn bound_details(lb: &[LoadBound]) -> String {
    let mut rows = Vec::new();
    for l in lb {
        rows.push(vec![
            l.load.to_string(),
            "**the bound**: the ML fit's sd".into(),
            "-".into(),
            fmt_sig(l.ml.bound_var.sqrt(), 3),
            "-".into(),
            "-".into(),
            "-".into(),
            "-".into(),
            "-".into(),
            "1".into(),
        ]);
        rows.push(score_row(l.load, "ML fit (exact model)", &l.ml));
        rows.push(score_row(l.load, "ML fit, Euler model", &l.euler));
        for (form, s) in FORMS.iter().zip(&l.thesis) {
            rows.push(score_row(l.load, &format!("thesis `{form}`"), s));
        }
        rows.push(score_row(l.load, "exact", &l.exact));
    }
    let tau = FORMS.iter().position(|f| *f == "tau").unwrap_or(1);
    let tau_bias = per_load(lb, |l| bias_text(&l.thesis[tau].err));
    let bias_share = lb
        .iter()
        .map(|l| {
            let s = &l.thesis[tau];
            100.0 * s.err.mean * s.err.mean / s.mse
        })
        .collect::<Vec<_>>();
    let lo_hi = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    let (bs_lo, bs_hi) = lo_hi(&bias_share);
    let tau_biased = lb.iter().all(|l| excludes_0(&l.thesis[tau].err));
    let euler_biased = lb.iter().all(|l| excludes_0(&l.euler.err));
    let ml_unbiased = lb.iter().all(|l| !excludes_0(&l.ml.err));
    let cause = if tau_biased && euler_biased && ml_unbiased {
        "The thesis's Euler prediction is its cause: the discretisation alone makes the same bias in a fit that is otherwise exact, and no process noise Q and no stop threshold removes it."
    } else {
        "The discretisation alone does not account for it on every load."
    };
    let exact = &lb
        .iter()
        .map(|l| l.exact.mean_abs / l.ml.mean_abs)
        .collect::<Vec<_>>();
    let (ex_lo, ex_hi) = lo_hi(exact);
    format!(
        "**Every estimator against the information bound** (docs/model.md section 5.2; `bench bound` computes the same from logs). The bound is the maximum-likelihood fit of each seed's 5 s window, with the exact model and only what a real estimator may know (the measurements, the model, the road's statistics), and its sd, 1/sqrt of the observed information. Each estimator's estimate at the end of the same window (the thesis's filters: their rule never fires; the exact filter: `stop = \"none\"`), error (estimate - true) / |true| in %, over the accepted estimates: the bias (the mean) with its 95 % interval, the sd, the mean |error| and its ratio to the ML fit's on the same seeds, the seeds within 1 %, err²/P55 (an honest P55 gives a median of 0.455; for the fits err²/sd²), and the efficiency: the bound's variance over the estimator's mean squared error (1 for an unbiased estimator at the bound). \"ML fit, Euler model\" is the same fit with the thesis's prediction x + τ f(x) in place of RK4.\n\n{}\n\n**The `tau` error is a bias.** Under `noise_form = \"tau\"` the mean error is {tau_bias} % (unloaded / half / full); its 95 % interval excludes 0 on {}, and the bias is {}-{} % of the mean squared error. The same maximum-likelihood fit on the Euler model errs by {} % (its interval excludes 0 on {}); on the exact model by {} % (its interval contains 0 on {}). {cause} The exact filter's mean |error| is {}-{} times the fit's on the same seeds.",
        md_table(
            &["load", "estimator", "bias % [95 % CI]", "sd %", "mean abs %", "/ ML fit's", "within 1 %", "rejected", "median err²/P55", "efficiency"],
            &rows
        ),
        on_loads(lb, |l| excludes_0(&l.thesis[tau].err)),
        fmt_sig(bs_lo, 2),
        fmt_sig(bs_hi, 2),
        per_load(lb, |l| bias_text(&l.euler.err)),
        on_loads(lb, |l| excludes_0(&l.euler.err)),
        per_load(lb, |l| bias_text(&l.ml.err)),
        on_loads(lb, |l| !excludes_0(&l.ml.err)),
        fmt_sig(ex_lo, 3),
        fmt_sig(ex_hi, 3),
    )
}

/// The exact filter with its sd rule on: how often it fires, when, and its error at the stop.
pub(super) fn sd_rule_details(st: &StudyRuns) -> Result<String, ClaimsError> {
    let mut rows = Vec::new();
    for (load, lq) in LOADS {
        let c = exact_case(st, lq, "sd")?;
        let t = c.case.scenario.plant.ds0();
        let fired = c.runs.iter().filter(|r| r.rule_fired()).count();
        let times: Vec<f64> = c.runs.iter().map(|r| r.ds0.len() as f64 / FS_HZ).collect();
        let err: Vec<f64> = c
            .runs
            .iter()
            .filter(|r| !r.rejected())
            .filter_map(|r| r.end_estimate())
            .map(|(d, _)| (d - t) / t.abs() * 100.0)
            .collect();
        let s = Summary::of(&err);
        let ts = Summary::of(&times);
        rows.push(vec![
            load.to_string(),
            format!("{fired}/{}", c.runs.len()),
            format!(
                "{} [{}, {}]",
                fmt_sig(ts.median, 4),
                fmt_sig(ts.min, 4),
                fmt_sig(ts.max, 4)
            ),
            bias_text(&s),
            fmt_sig(
                err.iter().map(|e| e.abs()).sum::<f64>() / err.len().max(1) as f64,
                3,
            ),
            format!(
                "{}/{}",
                err.iter().filter(|e| e.abs() < 1.0).count(),
                err.len()
            ),
        ]);
    }
    Ok(format!(
        "**The exact filter with its stop rule** (`stop = \"sd\"`: sqrt(P55) < 1 % of |x5| on 50 consecutive ticks, docs/model.md section 5.3), the same seeds:\n\n{}",
        md_table(
            &["load", "fired", "stop time s, median [min, max]", "error at the stop: bias % [95 % CI]", "mean abs %", "within 1 %"],
            &rows
        )
    ))
}

/// The standard normal distribution function (Abramowitz and Stegun 7.1.26, |error| < 1.5e-7).
pub(super) fn normal_cdf(z: f64) -> f64 {
    let x = z.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-x * x).exp();
    if z >= 0.0 {
        0.5 * (1.0 + erf)
    } else {
        0.5 * (1.0 - erf)
    }
}

/// The thesis's "< 0.7 % in 0.85-2.1 s" against the bound at its own stop times: per load, a
/// claim on the half-width of the 95 % error range of an unbiased estimator at the bound there
/// (1.96 times the bound's sd, per seed), which must lie within [0, 0.7] % for a method to
/// promise it; and the table of the bound's sd at every stop time.
pub(super) fn at_stop_claims(
    st: &StudyRuns,
    stop_times: &[f64; 3],
) -> Result<(Vec<Claim>, String), ClaimsError> {
    let mut claims = Vec::new();
    let mut rows = Vec::new();
    let mut chance = 1.0;
    for (li, (load, lq)) in LOADS.iter().enumerate() {
        let b = Bound::of(st, lq)?;
        let mut row = vec![load.to_string()];
        for i in 0..T72_STOP_TICKS.len() {
            let v = b.sd_at(i);
            let s = Summary::of(&v);
            row.push(format!(
                "{} [{}, {}]",
                fmt_sig(s.mean, 3),
                fmt_sig(s.min, 3),
                fmt_sig(s.max, 3)
            ));
        }
        rows.push(row);
        let sd = b.sd_at(li);
        let half: Vec<f64> = sd.iter().map(|s| 1.959_964 * s).collect();
        let mean_sd = Summary::of(&sd).mean;
        let p = 2.0 * normal_cdf(THESIS_BELOW_PCT / mean_sd) - 1.0;
        chance *= p;
        claims.push(Claim::new(
            format!("7.2 bound, {load}: < 0.7 % at the stop"),
            format!(
                "{load}: the error is below 0.7 % when the estimate is out after {} s",
                stop_times[li]
            ),
            "< 0.7 %",
            THESIS_BELOW_PCT,
            Summary::of(&half),
            Rule::Within {
                lo: 0.0,
                hi: THESIS_BELOW_PCT,
            },
            format!(
                "The bound at the thesis's stop time ({} s, tick {}): 1.96 × the ML fit's sd after it, per seed ({} of {} seeds concave there), the half-width of the 95 % error range of an unbiased estimator at the bound. Its mean sd there is {} %: such an estimator ends within 0.7 % with probability {} (2Φ(0.7 / sd) - 1). It does not depend on the estimator.",
                stop_times[li],
                T72_STOP_TICKS[li],
                sd.len(),
                b.fits.len(),
                fmt_sig(mean_sd, 3),
                fmt_sig(p, 2)
            ),
        ));
    }
    let header: Vec<String> = std::iter::once("load".to_string())
        .chain(stop_times.iter().map(|t| format!("after {t} s")))
        .collect();
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let text = format!(
        "**The thesis's \"< 0.7 % in 0.85-2.1 s\" against the bound.** The bound's sd (% of |d_s0|) after each of the thesis's stop times, from the curvature of the log-likelihood of the window's first ticks at the window's maximum (docs/model.md section 5.2), mean [min, max] over the seeds:\n\n{}\n\nAt its own stop times an unbiased estimator at the bound ends within 0.7 % on all three loads with probability {} (the product of the three): the thesis's errors there are what one run can give by chance, not what the measurements allow a method to promise.",
        md_table(&header, &rows),
        fmt_sig(chance, 2)
    );
    Ok((claims, text))
}
