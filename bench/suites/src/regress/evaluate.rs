//! The verdicts: every case's rows (its fault, its failed runs, its bands, the baseline), and a
//! new baseline from the results.

use super::*;

pub(super) fn fmt_band(lo: Option<f64>, hi: Option<f64>, rel: Option<&str>) -> String {
    let r = |x: f64| format!("{x}");
    let b = match (lo, hi) {
        (Some(l), Some(h)) => format!("[{}, {}]", r(l), r(h)),
        (Some(l), None) => format!(">= {}", r(l)),
        (None, Some(h)) => format!("<= {}", r(h)),
        (None, None) => "-".into(),
    };
    match rel {
        Some(o) => format!("x/{o} {b}"),
        None => b,
    }
}

/// Checks the bands of every case and the baseline; returns the table rows.
pub fn evaluate(results: &[CaseResult], baseline: &Baseline) -> Vec<Row> {
    let mut rows = Vec::new();
    let by_name = cases_by_name(results);
    for r in results {
        if let Some(f) = &r.case.scenario.fault {
            fault_rows(r, f, &mut rows);
            continue;
        }
        error_rows(r, &mut rows);
        for b in &r.case.scenario.bands {
            band_rows(r, b, &by_name, &mut rows);
        }
        baseline_rows(r, baseline, &mut rows);
    }
    rows
}

/// The cases by (scenario name, label), for relative bands.
pub(super) fn cases_by_name(results: &[CaseResult]) -> BTreeMap<(String, String), &CaseResult> {
    results
        .iter()
        .map(|r| ((r.case.name.clone(), r.case.label.clone()), r))
        .collect()
}

/// The wall time of seed `i`'s run of a case, s (0 when unknown).
fn seed_seconds(r: &CaseResult, i: usize) -> f64 {
    r.seconds.get(i).copied().unwrap_or(0.0)
}

/// The wall time of every seed's run of a case, s.
pub fn case_seconds(r: &CaseResult) -> f64 {
    r.seconds.iter().sum()
}

/// The rows of a fault case: what happened per seed; no metrics, no bands, no baseline.
pub(super) fn fault_rows(r: &CaseResult, f: &FaultCfg, rows: &mut Vec<Row>) {
    let id = r.case.id();
    for (i, fr) in r.faults.iter().enumerate() {
        let (observed, pass) = (fr.observed.clone(), fr.passed);
        rows.push(Row {
            scenario: id.clone(),
            metric: if r.case.seeds.len() == 1 {
                "fault".into()
            } else {
                format!("fault (seed {})", fr.seed)
            },
            value: f64::NAN,
            observed: Some(observed),
            band: fault_expectation(f),
            verdict: if pass { "ok".into() } else { "FAIL".into() },
            note: format!(
                "{f}, injected into the stage process (multi-process run, watchdog {} ms)",
                FAULT_WATCHDOG.as_millis()
            ),
            seconds: seed_seconds(r, i),
        });
    }
}

/// A row per failed run of a case.
pub(super) fn error_rows(r: &CaseResult, rows: &mut Vec<Row>) {
    let id = r.case.id();
    for (i, run) in r.runs.iter().enumerate() {
        if let Err(e) = run {
            rows.push(Row {
                observed: None,
                scenario: id.clone(),
                metric: format!("run (seed {})", r.case.seeds[i]),
                value: f64::NAN,
                band: "-".into(),
                verdict: "ERROR".into(),
                note: e.clone(),
                seconds: seed_seconds(r, i),
            });
        }
    }
}

/// Whether a value lies in a band's limits (a value that is not finite never does).
pub fn band_holds(b: &Band, v: f64) -> bool {
    v.is_finite() && b.min.is_none_or(|l| v >= l) && b.max.is_none_or(|h| v <= h)
}

/// Whether a band applies to a case (its `case` filter, if any, is in the case's label).
pub fn band_applies(b: &Band, case: &Case) -> bool {
    b.case
        .as_ref()
        .is_none_or(|c| case.label.contains(c.as_str()))
}

/// The rows of one band of a case (none when the band names another case).
pub(super) fn band_rows(
    r: &CaseResult,
    b: &Band,
    by_name: &BTreeMap<(String, String), &CaseResult>,
    rows: &mut Vec<Row>,
) {
    let id = r.case.id();
    if !band_applies(b, &r.case) {
        return;
    }
    let band = fmt_band(b.min, b.max, b.relative_to.as_deref());
    let inside = |v: f64| band_holds(b, v);
    let mut push_timed = |value: f64, label: String, note: String, seconds: f64| {
        rows.push(Row {
            observed: None,
            scenario: id.clone(),
            metric: label,
            value,
            band: band.clone(),
            verdict: if inside(value) {
                "ok".into()
            } else {
                "FAIL".into()
            },
            note,
            seconds,
        });
    };
    let total = case_seconds(r);
    let mut push = |value: f64, label: String, note: String| push_timed(value, label, note, total);
    let own = r.values(&b.metric);
    // A run that holds the metric but not as a number (a NaN or infinity, written as null)
    // fails the band: it never passes over a value that is not one.
    let not_numbers = r
        .runs
        .iter()
        .filter_map(|run| run.as_ref().ok())
        .filter(|m| m.get(&b.metric).is_some_and(Value::is_null))
        .count();
    if not_numbers > 0 {
        push(
            f64::NAN,
            b.metric.clone(),
            format!(
                "{not_numbers} run(s) give `{}` as no finite number",
                b.metric
            ),
        );
        return;
    }
    if own.is_empty() {
        push(
            f64::NAN,
            b.metric.clone(),
            format!(
                "no value of `{}` (unknown metric or every run failed)",
                b.metric
            ),
        );
        return;
    }
    // The reference case's value of each seed, paired with this case's by seed (a failed run on
    // either side leaves its seed out of the pair, never shifts the others).
    let reference: Option<Vec<Option<f64>>> = match &b.relative_to {
        None => None,
        Some(other) => {
            // `name` (the same case of another scenario, or its only case) or a
            // whole case id `name [key=value, ...]`.
            let o = by_name
                .get(&(other.clone(), r.case.label.clone()))
                .or_else(|| by_name.get(&(other.clone(), String::new())))
                .or_else(|| by_name.values().find(|c| c.case.id() == *other));
            match o {
                Some(o) if o.case.seeds == r.case.seeds => Some(o.per_seed(&b.metric)),
                Some(_) => {
                    push(
                        f64::NAN,
                        b.metric.clone(),
                        format!("`{other}` ran on other seeds"),
                    );
                    return;
                }
                None => {
                    push(
                        f64::NAN,
                        b.metric.clone(),
                        format!("relative_to `{other}`: no such scenario in this run"),
                    );
                    return;
                }
            }
        }
    };
    let own_per_seed = r.per_seed(&b.metric);
    if let BandStat::Each = b.stat {
        for (i, v) in own_per_seed.iter().enumerate() {
            let Some(v) = *v else { continue };
            let seed = r.case.seeds[i];
            let (val, lab, note) = match &reference {
                None => (v, format!("{} (seed {seed})", b.metric), b.note.clone()),
                Some(rv) => {
                    let lab = format!("{} (ratio, seed {seed})", b.metric);
                    match rv[i] {
                        Some(x) => (v / x, lab, b.note.clone()),
                        None => (f64::NAN, lab, no_reference_note(b, seed)),
                    }
                }
            };
            push_timed(val, lab, note, seed_seconds(r, i));
        }
        return;
    }
    let (own, refv, note) = match &reference {
        None => (own, None, b.note.clone()),
        Some(rv) => {
            let pairs: Vec<(f64, f64)> = own_per_seed
                .iter()
                .zip(rv)
                .filter_map(|(a, x)| Some(((*a)?, (*x)?)))
                .collect();
            if pairs.is_empty() {
                push(
                    f64::NAN,
                    b.metric.clone(),
                    format!(
                        "no seed gave `{}` in both this case and `{}`",
                        b.metric,
                        b.relative_to.as_deref().unwrap_or_default()
                    ),
                );
                return;
            }
            let note = paired_note(&b.note, pairs.len(), r.case.seeds.len());
            let (a, x): (Vec<f64>, Vec<f64>) = pairs.into_iter().unzip();
            (a, Some(x), note)
        }
    };
    let (value, label) = match (b.stat, refv) {
        (BandStat::Median, None) => (median(&own), format!("{} (median)", b.metric)),
        (BandStat::Median, Some(x)) => (
            median(&own) / median(&x),
            format!("{} (median ratio)", b.metric),
        ),
        (_, None) => (mean(&own), format!("{} (mean)", b.metric)),
        (_, Some(x)) => (mean(&own) / mean(&x), format!("{} (mean ratio)", b.metric)),
    };
    push(value, label, note);
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn median(v: &[f64]) -> f64 {
    let mut w = v.to_vec();
    w.sort_by(|a, b| a.total_cmp(b));
    let n = w.len();
    if n % 2 == 1 {
        w[n / 2]
    } else {
        0.5 * (w[n / 2 - 1] + w[n / 2])
    }
}

/// The note of a ratio row over the seeds both cases gave a value for (the rest failed).
fn paired_note(note: &str, paired: usize, seeds: usize) -> String {
    if paired == seeds {
        return note.to_string();
    }
    let over = format!("paired over {paired} of {seeds} seeds (the others failed)");
    if note.is_empty() {
        over
    } else {
        format!("{note}; {over}")
    }
}

fn no_reference_note(b: &Band, seed: u64) -> String {
    format!(
        "seed {seed}: `{}` gave no `{}` to compare with",
        b.relative_to.as_deref().unwrap_or_default(),
        b.metric
    )
}

/// The baseline rows of a case: a DRIFT row per metric that moved, then one summary row.
pub(super) fn baseline_rows(r: &CaseResult, baseline: &Baseline, rows: &mut Vec<Row>) {
    let id = r.case.id();
    let mut metrics: Vec<String> = BASELINE_METRICS.iter().map(|s| s.to_string()).collect();
    for b in &r.case.scenario.bands {
        if !metrics.contains(&b.metric) {
            metrics.push(b.metric.clone());
        }
    }
    match baseline.cases.get(&id) {
        None => rows.push(Row {
            observed: None,
            scenario: id.clone(),
            metric: "baseline".into(),
            value: f64::NAN,
            band: "-".into(),
            verdict: "new".into(),
            note: "no baseline entry (bench regress --update-baseline writes one)".into(),
            seconds: case_seconds(r),
        }),
        Some(bc) if bc.seeds != r.case.seeds => rows.push(Row {
            observed: None,
            scenario: id.clone(),
            metric: "baseline".into(),
            value: f64::NAN,
            band: "-".into(),
            verdict: "new".into(),
            note: format!(
                "the baseline ran seeds {:?}, this run {:?}",
                bc.seeds, r.case.seeds
            ),
            seconds: case_seconds(r),
        }),
        Some(bc) => {
            for m in &metrics {
                let (Some(v), Some(&base)) = (r.mean(m), bc.metrics.get(m)) else {
                    continue;
                };
                let tol = BASELINE_RTOL * base.abs().max(1e-9);
                let same = (v - base).abs() <= tol || (v.is_nan() && base.is_nan());
                if !same {
                    rows.push(Row {
                        observed: None,
                        scenario: id.clone(),
                        metric: format!("{m} (baseline)"),
                        value: v,
                        band: format!("{base} ± {:.1e} rel", BASELINE_RTOL),
                        verdict: "DRIFT".into(),
                        note: format!(
                            "baseline {base}, now {v} ({:+.3e} rel)",
                            (v - base) / base.abs().max(1e-300)
                        ),
                        seconds: case_seconds(r),
                    });
                }
            }
            rows.push(Row {
                observed: None,
                scenario: id.clone(),
                metric: "baseline".into(),
                value: f64::NAN,
                band: format!("{} metrics, rtol {:.0e}", metrics.len(), BASELINE_RTOL),
                verdict: "ok".into(),
                note: String::new(),
                seconds: case_seconds(r),
            });
            // A DRIFT row above makes the case fail; the "ok" row says that it was checked.
            if rows
                .iter()
                .any(|x| x.scenario == id && x.verdict == "DRIFT")
            {
                if let Some(last) = rows.last_mut() {
                    last.verdict = "DRIFT".into();
                }
            }
        }
    }
}

/// A new baseline from the results.
pub fn baseline_of(results: &[CaseResult]) -> Baseline {
    let mut b = Baseline::default();
    for r in results {
        if r.case.scenario.fault.is_some() {
            // No metrics: a fault case is checked by how its run fails, not against a baseline.
            continue;
        }
        let mut metrics = BTreeMap::new();
        let mut names: Vec<String> = BASELINE_METRICS.iter().map(|s| s.to_string()).collect();
        names.extend(r.case.scenario.bands.iter().map(|b| b.metric.clone()));
        for m in names {
            if let Some(v) = r.mean(&m) {
                metrics.insert(m, v);
            }
        }
        b.cases.insert(
            r.case.id(),
            BaselineCase {
                seeds: r.case.seeds.clone(),
                metrics,
            },
        );
    }
    b
}
