//! The combined run: estimate d_s0, then control with it, against its passive twin, and like
//! with like against the same run given the true d_s0 or the full load's (the estimate forced to
//! the fallback), with the old comparison across windows shown as the confounded one.

use super::helpers::{aw, pct, q, share};
use super::table_7_3::suspension;
use super::table_7_4::cell;
use super::types::{Claim, Section};
use super::why::side;
use super::ClaimsError;
use crate::study::cases::{CaseRuns, Run, StudyRuns, COMBINED, COMBINED_FALLBACK};
use crate::study::verdict::Rule;
use qc_analysis::fmt::{fmt_sig, fmt_summary};
use qc_analysis::stats::{paired_ratios, Summary};

/// The cases compared: the combined run's passive twin (handover), OSMC with the handover and
/// with the reset, the same OSMC run with the estimate forced to the fallback (the true d_s0,
/// the full load's), and, for the comparison across windows, Table 7.3's passive and OSMC and
/// Table 7.4's OSMC assuming the full load.
struct Cases<'a> {
    ph: &'a CaseRuns,
    oh: &'a CaseRuns,
    or: &'a CaseRuns,
    ft: &'a CaseRuns,
    ff: &'a CaseRuns,
    p: &'a CaseRuns,
    o: &'a CaseRuns,
    wrong: &'a CaseRuns,
}

/// The fallback case's label value of the true unloaded d_s0 and of the full load's.
const FALLBACK_TRUE: &str = "-0.15092";
const FALLBACK_FULL: &str = "-0.2";

impl<'a> Cases<'a> {
    fn get(st: &'a StudyRuns, form: &str) -> Result<Cases<'a>, ClaimsError> {
        let fq = q(form);
        let combined = |kind: &str, start: &str| {
            st.get(
                COMBINED,
                &[
                    ("controller.kind", kind),
                    ("estimator.start", start),
                    ("estimator.noise_form", &fq),
                ],
            )
        };
        let fallback = |ds0: &str| {
            st.get(
                COMBINED_FALLBACK,
                &[
                    ("estimator.fallback_ds0", ds0),
                    ("estimator.noise_form", &fq),
                ],
            )
        };
        Ok(Cases {
            ph: combined("\"passive\"", "\"handover\"")?,
            oh: combined("\"osmc\"", "\"handover\"")?,
            or: combined("\"osmc\"", "\"reset\"")?,
            ft: fallback(FALLBACK_TRUE)?,
            ff: fallback(FALLBACK_FULL)?,
            p: suspension(st, "passive", form)?,
            o: suspension(st, "osmc", form)?,
            wrong: cell(st, 0, 2, form)?,
        })
    }
}

/// The per-seed a_w ratios: the combined run to its passive twin with the handover (rh) and
/// the reset (rr); like with like, the combined run to the same run given the true d_s0 (vt)
/// and the full load's (vf); across windows, Table 7.3's OSMC to its passive car (rt) and
/// Table 7.4's full-load OSMC to the same passive car (rw).
struct Ratios {
    rh: Vec<f64>,
    rr: Vec<f64>,
    vt: Vec<f64>,
    vf: Vec<f64>,
    rt: Vec<f64>,
    rw: Vec<f64>,
}

/// The section of the combined run under the estimator's noise form `form`.
pub(super) fn section(st: &StudyRuns, form: &str) -> Result<Section, ClaimsError> {
    let c = Cases::get(st, form)?;
    let mut sec = Section {
        title: "The combined run: estimate d_s0, then control with it".into(),
        intro: "The bench's default scenario: the d_s0 phase (passive, up to 5 s), then OSMC designed for the accepted estimate (or the fallback) for 10 s, with the 4-state EKF handed over from the phase or reset (the thesis's eq 6.16), under each reading of the process noise (`tau2` and `tau` in two columns). Its passive twin runs the same phase and the same road after it. Like with like: OSMC with the true d_s0 and OSMC assuming the full load are the same run after the same phase with the same handed-over EKF, only the estimate forced to the fallback (`thesis_combined_fallback`: a mass range that admits no estimate, the fallback the true d_s0 or the full load's).".into(),
        ..Default::default()
    };
    let r = Ratios {
        rh: paired_ratios(&c.ph.metric(aw), &c.oh.metric(aw)),
        rr: paired_ratios(&c.ph.metric(aw), &c.or.metric(aw)),
        vt: paired_ratios(&c.ft.metric(aw), &c.oh.metric(aw)),
        vf: paired_ratios(&c.ff.metric(aw), &c.oh.metric(aw)),
        rt: paired_ratios(&c.p.metric(aw), &c.o.metric(aw)),
        rw: paired_ratios(&c.p.metric(aw), &c.wrong.metric(aw)),
    };
    push_claims(&mut sec, &c, &r);
    sec.details.push(details(&c, &r));
    Ok(sec)
}

/// Whether every seed's active window starts on the same tick in cases `a` and `b`.
fn same_windows(a: &CaseRuns, b: &CaseRuns) -> bool {
    a.metric(|m| m.active_start_tick as f64) == b.metric(|m| m.active_start_tick as f64)
}

/// The d_s0 used, the forced fallbacks, and the same comparisons across windows (the
/// confounded ones), with what separates them.
fn details(c: &Cases, r: &Ratios) -> String {
    let used = Summary::of(&c.oh.metric(|m| m.ds0_used));
    let rej = share(&c.oh.runs, Run::rejected);
    let forced = share(&c.ft.runs, Run::rejected)
        .mean
        .min(share(&c.ff.runs, Run::rejected).mean);
    let rr_h = Summary::of(&paired_ratios(&c.oh.metric(aw), &c.or.metric(aw)));
    let across_t: Vec<f64> = r.rh.iter().zip(&r.rt).map(|(a, b)| a / b).collect();
    let across_w: Vec<f64> = r.rh.iter().zip(&r.rw).map(|(a, b)| a / b).collect();
    let window: Vec<f64> = paired_ratios(&c.ph.metric(aw), &c.ft.metric(aw))
        .iter()
        .zip(&r.rt)
        .map(|(a, b)| a / b)
        .collect();
    let same = same_windows(c.oh, c.ft) && same_windows(c.oh, c.ff) && same_windows(c.oh, c.ph);
    format!(
        "The d_s0 the controller used: {} m (true: {} m); {} of the estimates rejected for the fallback; in the forced cases {} of the estimates were rejected (the fallback used on every seed: {}). The active windows of the estimate's run, its twin and the forced runs start on the same tick on every seed: {}. The reset against the handover (paired a_w ratio): {}.\n\n\
**Across windows (confounded).** Compared as before, through Table 7.3's runs (no phase: the window from t = 0, the EKF from x0 = 0) and their passive car, the same two claims read: combined / true d_s0 {}, combined / assumed full load {}. Their part that is not the estimate, OSMC given the true d_s0 after the phase (with its twin) over Table 7.3's OSMC (with its passive car), is {}: the window and the EKF start, which these cases do not separate from each other. The thesis's 20.38 % comes from its Table 7.3 (no phase), so its claim that the combined run keeps that gain mixes the estimate with the window and the EKF start; the rows above give the estimate's share alone.",
        fmt_summary(&used),
        c.oh.case.scenario.plant.ds0(),
        pct(rej.mean),
        pct(forced),
        if forced == 1.0 { "yes" } else { "no" },
        if same { "yes" } else { "no" },
        fmt_summary(&rr_h),
        fmt_summary(&Summary::of(&across_t)),
        fmt_summary(&Summary::of(&across_w)),
        fmt_summary(&Summary::of(&window)),
    )
}

/// The four claims of the combined run.
fn push_claims(sec: &mut Section, c: &Cases, r: &Ratios) {
    let thesis = 0.3449 / 0.4332;
    let rh = Summary::of(&r.rh);
    sec.claims.push(
        Claim::new(
            "combined (handover): OSMC/passive",
            "estimating d_s0 and controlling with it improves ride comfort (Table 7.3: 20.38 %)",
            fmt_sig(thesis, 4),
            thesis,
            rh,
            Rule::Effect { reference: 1.0 },
            format!(
                "Paired with the passive twin on the same road after the phase: {}.",
                side(&rh, 1.0)
            ),
        )
        .headline(),
    );
    let rr = Summary::of(&r.rr);
    sec.claims.push(Claim::new(
        "combined (reset): OSMC/passive",
        "the same with the thesis's EKF restart (eq 6.16)",
        fmt_sig(thesis, 4),
        thesis,
        rr,
        Rule::Effect { reference: 1.0 },
        format!(
            "The same with the EKF restarted from x0 = 0 at the switch-on: {}.",
            side(&rr, 1.0)
        ),
    ));
    let vt = Summary::of(&r.vt);
    sec.claims.push(
        Claim::new(
            "combined / true d_s0",
            "with the estimate, OSMC is as good as with the true d_s0 (within 2 %)",
            "1",
            1.0,
            vt,
            Rule::Within { lo: 0.98, hi: 1.02 },
            format!(
                "Per seed, OSMC with the estimate over OSMC given the true d_s0 after the same phase (the same window, road and handed-over EKF): {}; the d_s0 it used: {} m on average against the true {} m.",
                side(&vt, 1.0),
                fmt_sig(Summary::of(&c.oh.metric(|m| m.ds0_used)).mean, 4),
                c.oh.case.scenario.plant.ds0()
            ),
        )
        .headline(),
    );
    let tw = (0.3449 / 0.4332) / (0.4325 / 0.4332);
    let vf = Summary::of(&r.vf);
    sec.claims.push(
        Claim::new(
            "combined / assumed full load",
            "estimating beats assuming the worst case (full load) on the unloaded car",
            fmt_sig(tw, 4),
            tw,
            vf,
            Rule::Effect { reference: 1.0 },
            format!(
                "Per seed, OSMC with the estimate over OSMC given the full load's d_s0 after the same phase: {}.",
                side(&vf, 1.0)
            ),
        )
        .headline(),
    );
}
