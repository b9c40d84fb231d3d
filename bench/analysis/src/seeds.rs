//! A scenario over seeds: the scenario and its passive twin on seeds 1..=N (in process, paired
//! by seed: the same road and the same sensor noise in both), each metric as mean ± sd, the
//! paired ratio to passive with its 95 % interval, how the d_s0 phases ended, and the one seed
//! a report shows as an illustration, chosen by a stated rule (the median of the paired a_w
//! ratio). This is `bench report SCENARIO --seeds N` and the README's results block.

use crate::fmt::{fmt_sig, md_table_head, Align};
use crate::parallel::parallel_map;
use crate::stats::{median_index, paired_ratios, Summary};
use qc_scenario::run_in_process;
use qc_scenario::{ControllerKind, Scenario};
use qc_stages::divergence::Divergence;
use qc_stages::score::{RunMetrics, ScoreError};
use std::fmt::Write as _;

/// One row of the table: a metric with its unit and how to read it.
struct MetricRow {
    name: &'static str,
    unit: &'static str,
    get: fn(&RunMetrics) -> f64,
}

const ROWS: [MetricRow; 9] = [
    MetricRow {
        name: "a_w, Wk-weighted RMS (PSD)",
        unit: "m/s²",
        get: |m| m.accel_iso_rms_psd,
    },
    MetricRow {
        name: "a_w, Wk-weighted RMS (time filter)",
        unit: "m/s²",
        get: |m| m.accel_iso_rms_time,
    },
    MetricRow {
        name: "sprung acceleration RMS",
        unit: "m/s²",
        get: |m| m.accel_rms,
    },
    MetricRow {
        name: "suspension deflection RMS",
        unit: "mm",
        get: |m| m.susp_defl_rms_mm,
    },
    MetricRow {
        name: "suspension deflection max",
        unit: "mm",
        get: |m| m.susp_defl_max_mm,
    },
    MetricRow {
        name: "tyre deflection RMS",
        unit: "mm",
        get: |m| m.tyre_defl_rms_mm,
    },
    MetricRow {
        name: "tyre deflection max",
        unit: "mm",
        get: |m| m.tyre_defl_max_mm,
    },
    MetricRow {
        name: "actuator force RMS",
        unit: "N",
        get: |m| m.force_rms_n,
    },
    MetricRow {
        name: "saturated ticks",
        unit: "%",
        get: |m| 100.0 * m.saturation_fraction,
    },
];

/// The scenario and its passive twin over seeds 1..=N.
pub struct SeedStudy {
    pub name: String,
    pub label: String,
    /// Metrics per seed (index i is seed i + 1).
    pub passive: Vec<RunMetrics>,
    pub controlled: Vec<RunMetrics>,
    /// The seed the report shows (the median of the paired a_w ratio).
    pub median_seed: u64,
}

/// Why a run in process has no metrics.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RunFailed {
    /// A value a stage rejected (not finite, diverged).
    #[error("{0}")]
    Diverged(#[from] Divergence),
    /// The records do not score.
    #[error("{0}")]
    Score(#[from] ScoreError),
}

/// Why one seed of a set of runs has no metrics.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("seed {seed}: {source}")]
pub struct SeedFailed {
    pub seed: u64,
    pub source: RunFailed,
}

/// One run in process and its metrics, or why it has none (a value not finite or diverged).
pub fn run_one(scn: &Scenario) -> Result<RunMetrics, RunFailed> {
    let recs = run_in_process(scn)?;
    Ok(scn.score(&recs)?)
}

/// Each (scenario, seed) run in process with its seed replaced, on all cores, in order: their
/// metrics, or the first failure naming its seed.
pub fn metrics_over_seeds(jobs: &[(Scenario, u64)]) -> Result<Vec<RunMetrics>, SeedFailed> {
    parallel_map(jobs, |(s, seed)| {
        let s = Scenario {
            seed: *seed,
            ..s.clone()
        };
        run_one(&s).map_err(|source| SeedFailed {
            seed: *seed,
            source,
        })
    })
    .into_iter()
    .collect()
}

/// Runs `scn` (with its seed replaced) and its passive twin on seeds 1..=n, on all cores.
pub fn run(scn: &Scenario, n: u64) -> Result<SeedStudy, SeedFailed> {
    let mut twin = scn.clone();
    twin.controller.kind = ControllerKind::Passive;
    let jobs: Vec<(Scenario, u64)> = (1..=n)
        .flat_map(|seed| [(twin.clone(), seed), (scn.clone(), seed)])
        .collect();
    let mut metrics = metrics_over_seeds(&jobs)?.into_iter();
    let (mut passive, mut controlled) = (Vec::new(), Vec::new());
    while let (Some(p), Some(c)) = (metrics.next(), metrics.next()) {
        passive.push(p);
        controlled.push(c);
    }
    let a = |v: &[RunMetrics]| v.iter().map(|m| m.accel_iso_rms_psd).collect::<Vec<_>>();
    let ratios = paired_ratios(&a(&passive), &a(&controlled));
    let median_seed = median_index(&ratios).map_or(1, |i| i as u64 + 1);
    Ok(SeedStudy {
        name: scn.name.clone(),
        label: format!("{:?}", scn.controller.kind).to_lowercase(),
        passive,
        controlled,
        median_seed,
    })
}

/// A mean and its sd, four significant digits each (side by side they read alike).
fn mean_sd(s: &Summary) -> String {
    format!("{} ± {}", fmt_sig(s.mean, 4), fmt_sig(s.sd, 4))
}

impl SeedStudy {
    pub fn seeds(&self) -> usize {
        self.passive.len()
    }

    /// How the controlled runs' d_s0 phases ended: (rule, max_time, rejected), or None when
    /// the scenario has no d_s0 phase.
    pub fn ds0_stops(&self) -> Option<(usize, usize, usize)> {
        let stops: Vec<&str> = self
            .controlled
            .iter()
            .filter_map(|m| m.ds0_stop.as_deref())
            .collect();
        if stops.is_empty() {
            return None;
        }
        let count = |s: &str| stops.iter().filter(|x| **x == s).count();
        Some((count("rule"), count("max_time"), count("rejected")))
    }

    /// The Markdown table: passive and controlled as mean ± sd, the paired ratio with its 95 %
    /// interval, then the d_s0 phase's outcome and the rule that picked the illustrated seed.
    pub fn markdown(&self) -> String {
        let n = self.seeds();
        let l = &self.label;
        let mut md = String::new();
        let (own, ratio) = (
            format!("{l} (mean ± sd)"),
            format!("{l} / passive, paired (mean ± sd)"),
        );
        md.push_str(&md_table_head(&[
            ("metric", Align::Left),
            ("unit", Align::Left),
            ("passive (mean ± sd)", Align::Right),
            (&own, Align::Right),
            (&ratio, Align::Right),
            ("95 % CI of the ratio", Align::Right),
        ]));
        for row in &ROWS {
            let p: Vec<f64> = self.passive.iter().map(row.get).collect();
            let c: Vec<f64> = self.controlled.iter().map(row.get).collect();
            let (sp, sc) = (Summary::of(&p), Summary::of(&c));
            let ratio = if p.iter().all(|x| *x != 0.0) {
                let r = Summary::of(&paired_ratios(&p, &c));
                (mean_sd(&r), format!("[{:.3}, {:.3}]", r.ci95_lo, r.ci95_hi))
            } else {
                ("—".into(), "—".into())
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} |",
                row.name,
                row.unit,
                mean_sd(&sp),
                mean_sd(&sc),
                ratio.0,
                ratio.1
            );
        }
        let _ = writeln!(
            md,
            "\nOver seeds 1..={n}, each seed's road and sensor noise shared by both runs (paired); \
             metrics over the active phase."
        );
        if let Some((rule, max_time, rejected)) = self.ds0_stops() {
            let est: Vec<f64> = self
                .controlled
                .iter()
                .filter_map(|m| m.ds0_error_pct)
                .map(f64::abs)
                .collect();
            let e = Summary::of(&est);
            let _ = writeln!(
                md,
                "The d_s0 phase ended by the stop rule on {rule} of {n} seeds, at max_time on \
                 {max_time}, and its estimate was rejected as implausible on {rejected} (the \
                 controller then uses the fallback d_s0); |d_s0 error| median {:.2} % (min {:.2}, \
                 max {:.1} %).",
                e.median, e.min, e.max
            );
        }
        let _ = writeln!(
            md,
            "The figures below show one seed as an illustration: seed {}, the median of the \
             paired a_w (PSD) ratio {l} / passive over the {n} seeds.",
            self.median_seed
        );
        md
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_study_pairs_by_seed_and_picks_the_median_seed() {
        let scn = Scenario::from_toml_with_sets(
            "duration = 0.5\n[controller]\nkind = \"osmc\"\n",
            &[],
            "t",
        )
        .unwrap();
        let s = run(&scn, 5).unwrap();
        assert_eq!(s.seeds(), 5);
        // Pairing: each index is its seed's runs, and the twin is passive on the same road.
        for (i, (p, c)) in s.passive.iter().zip(&s.controlled).enumerate() {
            let one = Scenario {
                seed: i as u64 + 1,
                ..scn.clone()
            };
            let recs = run_in_process(&one).unwrap();
            let m = one.score(&recs).unwrap();
            assert_eq!(c.accel_iso_rms_psd.to_bits(), m.accel_iso_rms_psd.to_bits());
            assert_eq!(p.force_rms_n, 0.0);
        }
        let r: Vec<f64> = (0..5)
            .map(|i| s.controlled[i].accel_iso_rms_psd / s.passive[i].accel_iso_rms_psd)
            .collect();
        let mut sorted = r.clone();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(r[s.median_seed as usize - 1], sorted[2]);
        let md = s.markdown();
        assert!(md.contains("osmc / passive, paired"), "{md}");
        assert!(md.contains(&format!("seed {}", s.median_seed)), "{md}");
    }
}
