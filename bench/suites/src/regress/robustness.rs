//! The robustness page (`bench regress PATHS --robustness FILE`): for every case with signal
//! faults (`[[faults]]`) and each controller, whether it survives its faults within its bands,
//! the faulted and the paired (same seed, no fault) metrics with their per-seed differences,
//! the recovery, and in which phase of the run (the d_s0 estimation or control) each fault's
//! window fell. Every sentence of the page is computed from the results: nothing is typed.

use super::*;
use qc_analysis::fmt::{fmt_sig, fmt_summary, md_escape, md_table};
use qc_analysis::stats::Summary;
use qc_stages::fault::robustness::RECOVERY_BAND_MM;
use qc_stages::fault::{FaultKind as SignalKind, SignalFault};

/// The paired metrics of the page: (what, unit, faulted key, paired key).
pub const PAIRED_METRICS: [(&str, &str, &str, &str); 5] = [
    (
        "peak suspension deflection in the window",
        "mm",
        "fault_susp_defl_max_mm",
        "nofault_susp_defl_max_mm",
    ),
    (
        "saturated ticks in the window",
        "fraction",
        "fault_saturation_fraction",
        "nofault_saturation_fraction",
    ),
    (
        "a_w (Wk RMS) in the window",
        "m/s²",
        "fault_accel_w_rms",
        "nofault_accel_w_rms",
    ),
    (
        "x2 estimate error RMS in the window",
        "mm",
        "fault_est_err_x2_rms_mm",
        "nofault_est_err_x2_rms_mm",
    ),
    (
        "a_w (Wk RMS) after the window",
        "m/s²",
        "after_accel_w_rms",
        "nofault_after_accel_w_rms",
    ),
];

/// Where a fault's window lay in one run: wholly in the d_s0 estimation phase, across the
/// switch-on, or wholly in the control phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Phase {
    Ds0,
    Across,
    Control,
}

impl Phase {
    pub fn describe(self) -> &'static str {
        match self {
            Phase::Ds0 => "in the d_s0 phase",
            Phase::Across => "across the switch-on",
            Phase::Control => "in the control phase",
        }
    }
}

/// The phase of the ticks `from..to` in a run whose control phase starts at `switch_on`
/// (its first active tick, `active_start_tick`; 0 without a d_s0 phase).
pub fn phase_of(from: u64, to: u64, switch_on: u64) -> Phase {
    if to <= switch_on {
        Phase::Ds0
    } else if from >= switch_on {
        Phase::Control
    } else {
        Phase::Across
    }
}

/// Why a seed has no value of a band's metric.
#[derive(Debug, thiserror::Error)]
enum NoSeedValue {
    #[error("the run failed")]
    RunFailed,
    #[error("no finite `{0}`")]
    NotFinite(String),
}

/// A seed's metric: its value, or why there is none (the run failed, or the metric is not a
/// finite number).
fn seed_value(run: &Result<Map<String, Value>, String>, key: &str) -> Result<f64, NoSeedValue> {
    match run {
        Err(_) => Err(NoSeedValue::RunFailed),
        Ok(m) => match m.get(key).and_then(Value::as_f64) {
            Some(v) if v.is_finite() => Ok(v),
            _ => Err(NoSeedValue::NotFinite(key.into())),
        },
    }
}

/// A list of seeds: "3" or "2, 4 and 5".
fn seed_list(seeds: &[u64]) -> String {
    let s: Vec<String> = seeds.iter().map(u64::to_string).collect();
    match s.len() {
        0 => String::new(),
        1 => s[0].clone(),
        n => format!("{} and {}", s[..n - 1].join(", "), s[n - 1]),
    }
}

fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// The verdict of one band of a case.
#[derive(Debug, Clone)]
pub struct BandOutcome {
    /// The band: metric, statistic and limits.
    pub band: String,
    pub held: bool,
    /// The seeds on which an `each` band failed (empty for the other statistics).
    pub failed_seeds: Vec<u64>,
    /// One sentence: where it held or failed, with the values.
    pub text: String,
}

/// The verdict of a band of a case. An `each` band without `relative_to` is checked seed by
/// seed (a failed run or a value that is not a finite number fails its seed); the others by
/// the rows `bench regress` checks ([`band_rows`]).
pub fn band_outcome(
    r: &CaseResult,
    b: &Band,
    by_name: &BTreeMap<(String, String), &CaseResult>,
) -> BandOutcome {
    let limits = evaluate::fmt_band(b.min, b.max, b.relative_to.as_deref());
    let stat = match b.stat {
        BandStat::Each => "every seed",
        BandStat::Mean => "mean over seeds",
        BandStat::Median => "median over seeds",
    };
    let band = format!("`{}` {limits} ({stat})", b.metric);
    if b.stat == BandStat::Each && b.relative_to.is_none() {
        let mut held = Vec::new();
        let mut failed: Vec<(u64, String)> = Vec::new();
        for (seed, run) in r.case.seeds.iter().zip(&r.runs) {
            match seed_value(run, &b.metric) {
                Ok(v) if band_holds(b, v) => held.push(v),
                Ok(v) => failed.push((*seed, fmt_sig(v, 4))),
                Err(why) => failed.push((*seed, why.to_string())),
            }
        }
        // Seeds without a run (a partial outcome) fail too: the band is a claim about each.
        for seed in r.case.seeds.iter().skip(r.runs.len()) {
            failed.push((*seed, "no run".into()));
        }
        let n = r.case.seeds.len();
        let text = if failed.is_empty() {
            let s = Summary::of(&held);
            format!(
                "held on every seed ({n} of {n}; values {} to {})",
                fmt_sig(s.min, 4),
                fmt_sig(s.max, 4)
            )
        } else {
            let which: Vec<String> = failed
                .iter()
                .map(|(seed, v)| format!("seed {seed} ({v})"))
                .collect();
            format!(
                "failed on {} of {n} seeds: {}",
                failed.len(),
                which.join(", ")
            )
        };
        return BandOutcome {
            band,
            held: failed.is_empty(),
            failed_seeds: failed.iter().map(|(s, _)| *s).collect(),
            text,
        };
    }
    let mut rows = Vec::new();
    band_rows(r, b, by_name, &mut rows);
    let held = !rows.is_empty() && rows.iter().all(|x| !x.failed());
    let parts: Vec<String> = rows
        .iter()
        .map(|x| {
            let note = if x.value.is_finite() {
                String::new()
            } else {
                format!(" ({})", x.note)
            };
            format!(
                "{} = {}: {}{note}",
                x.metric,
                fmt_sig(x.value, 4),
                if x.failed() { "failed" } else { "held" }
            )
        })
        .collect();
    BandOutcome {
        band,
        held,
        failed_seeds: Vec::new(),
        text: parts.join("; "),
    }
}

/// Whether a case survived its faults: every run completed and every band held.
#[derive(Debug, Clone)]
pub struct Survival {
    pub bands: Vec<BandOutcome>,
    /// Seeds whose run failed.
    pub failed_runs: Vec<u64>,
}

impl Survival {
    pub fn of(r: &CaseResult, by_name: &BTreeMap<(String, String), &CaseResult>) -> Survival {
        Survival {
            bands: r
                .case
                .scenario
                .bands
                .iter()
                .filter(|b| band_applies(b, &r.case))
                .map(|b| band_outcome(r, b, by_name))
                .collect(),
            failed_runs: r
                .case
                .seeds
                .iter()
                .zip(&r.runs)
                .filter(|(_, run)| run.is_err())
                .map(|(s, _)| *s)
                .collect(),
        }
    }
    /// `None` when the case has no band (no claim to check).
    pub fn survived(&self) -> Option<bool> {
        if self.bands.is_empty() {
            None
        } else {
            Some(self.failed_runs.is_empty() && self.bands.iter().all(|b| b.held))
        }
    }
    /// The summary table's cell.
    pub fn cell(&self, seeds: usize) -> String {
        match self.survived() {
            None => "no band: no claim".into(),
            Some(true) => format!(
                "survives: {} held, {}",
                plural(self.bands.len(), "band", "bands"),
                plural(seeds, "seed", "seeds")
            ),
            Some(false) => {
                let mut why: Vec<String> = self
                    .bands
                    .iter()
                    .filter(|b| !b.held)
                    .map(|b| {
                        if b.failed_seeds.is_empty() {
                            format!("{} failed", b.band)
                        } else {
                            format!("{} failed on seed {}", b.band, seed_list(&b.failed_seeds))
                        }
                    })
                    .collect();
                if !self.failed_runs.is_empty() {
                    why.push(format!(
                        "the run failed on seed {}",
                        seed_list(&self.failed_runs)
                    ));
                }
                format!("**fails**: {}", why.join("; "))
            }
        }
    }
}

/// A fault in words: its channel, its kind and parameter, its window in ticks and seconds.
pub fn describe_fault(f: &SignalFault) -> String {
    let what = match f.kind {
        SignalKind::Stuck | SignalKind::Dropout => String::new(),
        SignalKind::Bias(b) => format!(" + {b}"),
        SignalKind::Drift(r) => format!(" + {r}/s x (t - from)"),
        SignalKind::Scale(g) => format!(" x {g}"),
        SignalKind::Noise(sd) => format!(" sd {sd}"),
        SignalKind::Delay(n) => format!(" {}", plural(n as usize, "tick", "ticks")),
        SignalKind::Spike(v) => format!(" = {v}"),
    };
    format!(
        "`{}` {}{what}, ticks {}..{} ({} s to {} s)",
        f.channel.name(),
        f.kind.name(),
        f.from,
        f.to,
        fmt_sig(f.from as f64 * qc_stages::params::TAU, 4),
        fmt_sig(f.to as f64 * qc_stages::params::TAU, 4)
    )
}

/// The phase of a fault's window on every seed of a case, in words ("in the d_s0 phase on 5
/// of 5 seeds (switch-on at 1.2 s to 1.5 s)"), and the phases seen.
pub fn phase_text(r: &CaseResult, f: &SignalFault) -> (String, Vec<Phase>) {
    let mut switch_on = Vec::new();
    let mut phases: BTreeMap<Phase, Vec<u64>> = BTreeMap::new();
    let mut unknown = Vec::new();
    for (seed, run) in r.case.seeds.iter().zip(&r.runs) {
        match run
            .as_ref()
            .ok()
            .and_then(|m| m.get("active_start_tick"))
            .and_then(Value::as_u64)
        {
            Some(k) => {
                switch_on.push(k as f64 * qc_stages::params::TAU);
                phases
                    .entry(phase_of(f.from, f.to, k))
                    .or_default()
                    .push(*seed);
            }
            None => unknown.push(*seed),
        }
    }
    let n = r.case.seeds.len();
    let mut parts: Vec<String> = phases
        .iter()
        .map(|(p, seeds)| {
            if seeds.len() == n {
                format!("{} on every seed ({n} of {n})", p.describe())
            } else {
                format!("{} on seed {}", p.describe(), seed_list(seeds))
            }
        })
        .collect();
    if !unknown.is_empty() {
        parts.push(format!("unknown on seed {} (no run)", seed_list(&unknown)));
    }
    let s = Summary::of(&switch_on);
    let on = if s.n == 0 {
        String::new()
    } else if s.max == 0.0 {
        " (the run has no d_s0 phase: control from tick 0)".to_string()
    } else if s.min == s.max {
        format!(" (the control phase began at {} s)", fmt_sig(s.min, 4))
    } else {
        format!(
            " (the control phase began at {} s to {} s)",
            fmt_sig(s.min, 4),
            fmt_sig(s.max, 4)
        )
    };
    (
        format!("{}{on}", parts.join(", ")),
        phases.keys().copied().collect(),
    )
}

/// The paired table of a case: per metric the faulted and paired values over the seeds, the
/// per-seed difference (faulted - no fault) and its mean with the 95 % interval.
pub fn paired_table(r: &CaseResult) -> String {
    let mut rows = Vec::new();
    for (what, unit, fk, nk) in PAIRED_METRICS {
        let mut f = Vec::new();
        let mut p = Vec::new();
        let mut d = Vec::new();
        let mut missing = Vec::new();
        for (seed, run) in r.case.seeds.iter().zip(&r.runs) {
            match (seed_value(run, fk), seed_value(run, nk)) {
                (Ok(a), Ok(b)) => {
                    f.push(a);
                    p.push(b);
                    d.push((*seed, a - b));
                }
                _ => missing.push(*seed),
            }
        }
        if !missing.is_empty() {
            let no = format!("no finite value on seed {}", seed_list(&missing));
            rows.push(vec![
                what.to_string(),
                unit.to_string(),
                no.clone(),
                no.clone(),
                no.clone(),
                no,
                "-".into(),
            ]);
            continue;
        }
        let diffs: Vec<f64> = d.iter().map(|(_, v)| *v).collect();
        let ds = Summary::of(&diffs);
        let effect = if diffs.iter().all(|v| *v == 0.0) {
            "the same on every seed".to_string()
        } else {
            match ds.below(0.0) {
                Some(true) => "lower with the fault (interval below 0)".into(),
                Some(false) => "higher with the fault (interval above 0)".into(),
                None if ds.n < 2 => "one seed: no interval".into(),
                None => "no clear difference (interval contains 0)".into(),
            }
        };
        rows.push(vec![
            what.to_string(),
            unit.to_string(),
            fmt_summary(&Summary::of(&f)),
            fmt_summary(&Summary::of(&p)),
            d.iter()
                .map(|(s, v)| format!("{s}: {}", fmt_sig(*v, 3)))
                .collect::<Vec<_>>()
                .join(", "),
            fmt_summary(&ds),
            effect,
        ]);
    }
    md_table(
        &[
            "metric",
            "unit",
            "with the fault: mean ± sd [95 % CI]",
            "no fault, same seed",
            "faulted − no fault, per seed (seed: value)",
            "paired difference: mean ± sd [95 % CI]",
            "so",
        ],
        &rows,
    )
}

/// The recovery of a case in one sentence: on how many seeds the deflection came back within
/// the band of the paired run's, and the time it took.
pub fn recovery_text(r: &CaseResult) -> String {
    let mut times = Vec::new();
    let mut not = Vec::new();
    let mut missing = Vec::new();
    for (seed, run) in r.case.seeds.iter().zip(&r.runs) {
        match (
            seed_value(run, "fault_recovery_s"),
            seed_value(run, "fault_recovered"),
        ) {
            (Ok(t), Ok(ok)) => {
                if ok == 1.0 {
                    times.push((*seed, t));
                } else {
                    not.push(*seed);
                }
            }
            _ => missing.push(*seed),
        }
    }
    let n = r.case.seeds.len();
    let mut s = format!(
        "Recovery (the suspension deflection within {} mm of the paired run's from then to the run's end): ",
        fmt_sig(RECOVERY_BAND_MM, 3)
    );
    if times.len() == n {
        s.push_str(&format!("recovered on every seed ({n} of {n})"));
    } else {
        s.push_str(&format!("recovered on {} of {n} seeds", times.len()));
    }
    if !times.is_empty() {
        let t: Vec<f64> = times.iter().map(|(_, t)| *t).collect();
        s.push_str(&format!(
            ", {} s after the window's end ({}: mean ± sd [95 % CI]: {})",
            fmt_sig(Summary::of(&t).mean, 3),
            times
                .iter()
                .map(|(seed, t)| format!("seed {seed} {} s", fmt_sig(*t, 3)))
                .collect::<Vec<_>>()
                .join(", "),
            fmt_summary(&Summary::of(&t))
        ));
    }
    if !not.is_empty() {
        s.push_str(&format!(
            "; not recovered by the run's end on seed {}",
            seed_list(&not)
        ));
    }
    if !missing.is_empty() {
        s.push_str(&format!("; no value on seed {}", seed_list(&missing)));
    }
    s.push('.');
    s
}

/// The name of a case's controller ("OSMC").
fn controller_of(r: &CaseResult) -> String {
    format!("{:?}", r.case.scenario.controller.kind).to_uppercase()
}

/// A case's label without its controller (the other swept keys, if any).
fn rest_of_label(r: &CaseResult) -> String {
    r.case
        .label
        .split(", ")
        .filter(|p| !p.is_empty() && !p.starts_with("controller.kind="))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The robustness page of the results' cases with signal faults; `None` when there is none.
/// `command` is the command line that wrote it (for the page's first line).
pub fn robustness_page(results: &[CaseResult], command: &str) -> Option<String> {
    let faulted: Vec<&CaseResult> = results
        .iter()
        .filter(|r| !r.case.scenario.faults.is_empty() && r.case.scenario.fault.is_none())
        .collect();
    if faulted.is_empty() {
        return None;
    }
    let by_name = cases_by_name(results);
    // Rows: (scenario name, the label without the controller), in order; columns: controllers.
    let mut groups: Vec<((String, String), Vec<&CaseResult>)> = Vec::new();
    let mut controllers: Vec<String> = Vec::new();
    for r in &faulted {
        let key = (r.case.name.clone(), rest_of_label(r));
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(r),
            None => groups.push((key, vec![r])),
        }
        let c = controller_of(r);
        if !controllers.contains(&c) {
            controllers.push(c);
        }
    }
    let seeds: Vec<u64> = {
        let mut s: Vec<u64> = faulted.iter().flat_map(|r| r.case.seeds.clone()).collect();
        s.sort_unstable();
        s.dedup();
        s
    };
    let mut s = format!(
        "# Robustness to signal faults\n\n<!-- generated by `{command}`; do not edit by hand -->\n\n\
         Written by `{command}` from the same runs as its regression report: {} with signal \
         faults ({} fault cases x {}), on seeds {}, each seed's faulted run paired with the same \
         scenario and seed without `[[faults]]` (the same road and sensor noise). A controller \
         **survives** a fault case when every run completed and every band of the case held \
         (an `each` band on every seed). The metrics are those of \
         [docs/faults.md](../../docs/faults.md#robustness-metrics).\n\n",
        plural(faulted.len(), "case", "cases"),
        groups.len(),
        plural(controllers.len(), "controller", "controllers"),
        seed_list(&seeds),
    );
    // The summary: one row per fault case, one column per controller.
    s.push_str("## Which faults each controller survives\n\n");
    let mut header: Vec<String> = vec!["fault case".into(), "fault(s)".into(), "window".into()];
    header.extend(controllers.iter().cloned());
    let mut rows = Vec::new();
    let mut tally: BTreeMap<&str, (Vec<String>, Vec<String>, usize)> = BTreeMap::new();
    for ((name, rest), cases) in &groups {
        let id = if rest.is_empty() {
            name.clone()
        } else {
            format!("{name} [{rest}]")
        };
        let plan = cases[0].case.scenario.fault_plan();
        let mut phases: Vec<Phase> = Vec::new();
        for c in cases {
            for f in &plan.faults {
                phases.extend(phase_text(c, f).1);
            }
        }
        phases.sort();
        phases.dedup();
        let mut row = vec![
            id.clone(),
            plan.faults
                .iter()
                .map(|f| format!("{} {}", f.channel.name(), f.kind.name()))
                .collect::<Vec<_>>()
                .join(", "),
            phases
                .iter()
                .map(|p| p.describe())
                .collect::<Vec<_>>()
                .join(" / "),
        ];
        for ctrl in &controllers {
            match cases.iter().find(|c| controller_of(c) == *ctrl) {
                None => row.push("-".into()),
                Some(c) => {
                    let sv = Survival::of(c, &by_name);
                    row.push(sv.cell(c.case.seeds.len()));
                    let t = tally.entry(ctrl.as_str()).or_default();
                    match sv.survived() {
                        Some(true) => t.0.push(id.clone()),
                        Some(false) => t.1.push(id.clone()),
                        None => t.2 += 1,
                    }
                }
            }
        }
        rows.push(row);
    }
    let hdr: Vec<&str> = header.iter().map(String::as_str).collect();
    s.push_str(&md_table(&hdr, &rows));
    s.push('\n');
    for ctrl in &controllers {
        let (ok, bad, none) = tally.get(ctrl.as_str()).cloned().unwrap_or_default();
        let total = ok.len() + bad.len();
        let mut line = format!(
            "- **{ctrl}** survives {} of {} fault cases with bands",
            ok.len(),
            total
        );
        if bad.is_empty() {
            line.push_str(" (all of them)");
        } else {
            line.push_str(&format!(
                "; it fails {}",
                bad.iter()
                    .map(|b| format!("`{b}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        if none > 0 {
            line.push_str(&format!(
                "; {} without a band (no claim)",
                plural(none, "case", "cases")
            ));
        }
        line.push_str(".\n");
        s.push_str(&line);
    }
    s.push('\n');
    // One section per fault case and controller.
    for ((name, rest), cases) in &groups {
        let head = if rest.is_empty() {
            name.clone()
        } else {
            format!("{name} [{rest}]")
        };
        s.push_str(&format!("## {head}\n\n"));
        let desc = &cases[0].case.scenario.description;
        if !desc.is_empty() {
            s.push_str(&format!("{}.\n\n", md_escape(desc.trim_end_matches('.'))));
        }
        for c in cases {
            let n = c.case.seeds.len();
            s.push_str(&format!(
                "### {}, seeds {}\n\n",
                controller_of(c),
                seed_list(&c.case.seeds)
            ));
            for f in &c.case.scenario.fault_plan().faults {
                s.push_str(&format!(
                    "- Fault: {}; the window lay {}.\n",
                    describe_fault(f),
                    phase_text(c, f).0
                ));
            }
            let sv = Survival::of(c, &by_name);
            if !sv.failed_runs.is_empty() {
                s.push_str(&format!(
                    "- The run failed on seed {} ({} of {n}).\n",
                    seed_list(&sv.failed_runs),
                    sv.failed_runs.len()
                ));
            }
            for b in &sv.bands {
                s.push_str(&format!("- Band {}: {}.\n", b.band, b.text));
            }
            if sv.bands.is_empty() {
                s.push_str("- No band: the case makes no claim.\n");
            }
            s.push_str(&format!("- {}\n\n", recovery_text(c)));
            s.push_str(&paired_table(c));
            s.push('\n');
        }
    }
    Some(s)
}
