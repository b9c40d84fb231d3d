//! The combined run: estimate d_s0, then control with it, against its passive twin, OSMC with
//! the true d_s0 and OSMC assuming the full load.

use super::helpers::{aw, pct, share};
use super::types::{Claim, Section};
use crate::stats::{paired_ratios, Summary};
use crate::study::cases::{CaseRuns, Run, StudyRuns, COMBINED, LOAD_GRID, SUSPENSIONS};
use crate::study::markdown::{fmt_summary, num};
use crate::study::verdict::Rule;

/// The cases compared: the combined run's passive twin (handover), OSMC with the handover and
/// with the reset, Table 7.3's passive and OSMC, and OSMC assuming the full load.
struct Cases<'a> {
    ph: &'a CaseRuns,
    oh: &'a CaseRuns,
    or: &'a CaseRuns,
    p: &'a CaseRuns,
    o: &'a CaseRuns,
    wrong: &'a CaseRuns,
}

impl<'a> Cases<'a> {
    fn get(st: &'a StudyRuns) -> Result<Cases<'a>, String> {
        let combined = |kind: &str, start: &str| {
            st.get(
                COMBINED,
                &[("controller.kind", kind), ("estimator.start", start)],
            )
        };
        Ok(Cases {
            ph: combined("\"passive\"", "\"handover\"")?,
            oh: combined("\"osmc\"", "\"handover\"")?,
            or: combined("\"osmc\"", "\"reset\"")?,
            p: st.get(SUSPENSIONS, &[("controller.kind", "\"passive\"")])?,
            o: st.get(SUSPENSIONS, &[("controller.kind", "\"osmc\"")])?,
            wrong: st.get(
                LOAD_GRID,
                &[
                    ("plant.load", "\"unloaded\""),
                    ("estimator.assumed_load", "\"full\""),
                ],
            )?,
        })
    }
}

/// The per-seed a_w ratios to the passive twins: the combined run with the handover (rh) and
/// the reset (rr), OSMC with the true d_s0 (rt), OSMC assuming the full load (rw).
struct Ratios {
    rh: Vec<f64>,
    rr: Vec<f64>,
    rt: Vec<f64>,
    rw: Vec<f64>,
}

/// The section of the combined run.
pub(super) fn section(st: &StudyRuns) -> Result<Section, String> {
    let c = Cases::get(st)?;
    let mut sec = Section {
        title: "The combined run: estimate d_s0, then control with it".into(),
        intro: "The bench's default scenario: the d_s0 phase (passive, up to 5 s), then OSMC designed for the accepted estimate (or the fallback) for 10 s, with the 4-state EKF handed over from the phase or reset (the thesis's eq 6.16). Its passive twin runs the same phase and the same road after it. OSMC with the true d_s0 and OSMC assuming the full load (both on the unloaded car) are compared through their own passive twins (Table 7.3's passive car, the same seeds).".into(),
        ..Default::default()
    };
    let r = Ratios {
        rh: paired_ratios(&c.ph.metric(aw), &c.oh.metric(aw)),
        rr: paired_ratios(&c.ph.metric(aw), &c.or.metric(aw)),
        rt: paired_ratios(&c.p.metric(aw), &c.o.metric(aw)),
        rw: paired_ratios(&c.p.metric(aw), &c.wrong.metric(aw)),
    };
    push_claims(&mut sec, &c, &r);
    let used = Summary::of(&c.oh.metric(|m| m.ds0_used));
    let rej = share(&c.oh.runs, Run::rejected);
    let rr_h = Summary::of(&paired_ratios(&c.oh.metric(aw), &c.or.metric(aw)));
    sec.details.push(format!(
        "The d_s0 the controller used: {} m (true: {} m); {} of the estimates rejected for the fallback. The reset against the handover (paired a_w ratio): {}. Ratios to the passive twin: with the true d_s0 {}, assuming the full load {}.",
        fmt_summary(&used),
        c.oh.case.scenario.plant.ds0(),
        pct(rej.mean),
        fmt_summary(&rr_h),
        fmt_summary(&Summary::of(&r.rt)),
        fmt_summary(&Summary::of(&r.rw)),
    ));
    Ok(sec)
}

/// The four claims of the combined run.
fn push_claims(sec: &mut Section, c: &Cases, r: &Ratios) {
    let thesis = 0.3449 / 0.4332;
    sec.claims.push(
        Claim::new(
            "combined (handover): OSMC/passive",
            "estimating d_s0 and controlling with it improves ride comfort (Table 7.3: 20.38 %)",
            num(thesis, 4),
            thesis,
            Summary::of(&r.rh),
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
        Summary::of(&r.rr),
        Rule::Effect { reference: 1.0 },
        "The reset's transient (x0 = 0 on a moving car) costs a burst of force in the first 0.1 s.",
    ));
    let vs_true: Vec<f64> = r.rh.iter().zip(&r.rt).map(|(a, b)| a / b).collect();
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
                num(Summary::of(&c.oh.metric(|m| m.ds0_used)).mean, 4),
                c.oh.case.scenario.plant.ds0()
            ),
        )
        .headline(),
    );
    let vs_wrong: Vec<f64> = r.rh.iter().zip(&r.rw).map(|(a, b)| a / b).collect();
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
}
