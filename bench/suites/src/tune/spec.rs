//! What `bench tune` is asked: the parameters and their ranges, the objective, the constraints
//! and the seeds, parsed from the command line's text. Every error is one line that names the
//! flag and the text given.

use super::{SpecError, UnknownMetric};
use qc_stages::score::RunMetrics;

/// A parameter to tune: a scenario key (`estimator.q1`, or one element of an array key:
/// `controller.linear.k[3]`) and its range, searched linearly or on a log scale.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub key: String,
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
}

impl Param {
    /// The value at `u` in [0, 1] of the range (clamped).
    pub fn value(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if self.log {
            (self.lo.ln() + u * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + u * (self.hi - self.lo)
        }
    }

    /// Where `x` lies in the range, as a fraction (0 at `lo`, 1 at `hi`; not clamped).
    pub fn unit(&self, x: f64) -> f64 {
        if self.log {
            (x.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (x - self.lo) / (self.hi - self.lo)
        }
    }

    /// The key without an element index, and the index (`k[3]` -> (`k`, Some(3))).
    pub fn split_index(&self) -> (&str, Option<usize>) {
        split_index(&self.key)
    }
}

fn split_index(key: &str) -> (&str, Option<usize>) {
    match key.strip_suffix(']').and_then(|k| k.split_once('[')) {
        Some((base, i)) => (base, i.parse().ok()),
        None => (key, None),
    }
}

/// Parses `--param KEY=LO..HI`; `log` when the key was named by `--log`.
pub fn parse_param(text: &str, log_keys: &[String]) -> Result<Param, SpecError> {
    let bad = |why: &'static str| SpecError::Param {
        text: text.into(),
        why,
    };
    let (key, range) = text.split_once('=').ok_or_else(|| bad("no `=`"))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(bad("empty key"));
    }
    if key.contains('[') && split_index(key).1.is_none() {
        return Err(bad("an element index is a number: KEY[i]"));
    }
    let (lo, hi) = range
        .split_once("..")
        .ok_or_else(|| bad("no `..` in the range"))?;
    let num = |s: &str| s.trim().parse::<f64>().ok().filter(|x| x.is_finite());
    let (Some(lo), Some(hi)) = (num(lo), num(hi)) else {
        return Err(bad("the range's ends are finite numbers"));
    };
    if lo >= hi {
        return Err(bad("LO must be below HI"));
    }
    if !(hi - lo).is_finite() {
        return Err(bad(
            "the range is wider than a finite number (HI - LO overflows)",
        ));
    }
    // The seeds are the search's own (--train-seeds, --test-seeds), the run's length is not a
    // setting of the method: tuning them does nothing, or fails mid-search.
    for (fixed, why) in [
        ("seed", "the seeds are --train-seeds and --test-seeds"),
        ("duration", "the run's length is not a setting to tune"),
        ("name", "not a number"),
        ("description", "not a number"),
    ] {
        if key == fixed {
            return Err(SpecError::Fixed {
                text: text.into(),
                key: key.into(),
                why,
            });
        }
    }
    let log = log_keys.iter().any(|k| k == key);
    if log && lo <= 0.0 {
        return Err(SpecError::LogRange { text: text.into() });
    }
    Ok(Param {
        key: key.to_string(),
        lo,
        hi,
        log,
    })
}

/// Whether the objective is made small or large.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    Minimize,
    Maximize,
}

/// How the per-run values of the training runs become one number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stat {
    Mean,
    Median,
}

/// The objective: a statistic over the training runs of one metric per run, optionally its
/// absolute value, optionally as the paired ratio to the run's passive twin (same seed).
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    pub metric: String,
    pub abs: bool,
    pub ratio_to_passive: bool,
    pub stat: Stat,
    pub direction: Direction,
}

impl Objective {
    /// How the objective reads in a report: `median |ds0_error_pct|`, `mean accel_iso_rms_psd /
    /// passive`.
    pub fn describe(&self) -> String {
        let stat = match self.stat {
            Stat::Mean => "mean",
            Stat::Median => "median",
        };
        let m = if self.abs {
            format!("|{}|", self.metric)
        } else {
            self.metric.clone()
        };
        let r = if self.ratio_to_passive {
            " / passive"
        } else {
            ""
        };
        format!("{stat} {m}{r}")
    }

    /// The per-run value: the metric (absolute if asked), over the passive twin's if asked.
    pub fn per_run(&self, m: &RunMetrics, passive: Option<&RunMetrics>) -> Option<f64> {
        let mut v = metric_value(m, &self.metric)?;
        if self.abs {
            v = v.abs();
        }
        if self.ratio_to_passive {
            let mut p = metric_value(passive?, &self.metric)?;
            if self.abs {
                p = p.abs();
            }
            v /= p;
        }
        Some(v)
    }
}

/// A constraint on the training runs: on the mean of a metric (`METRIC<=X`), or on each run
/// with a share of the runs that must satisfy it (`METRIC<=X@95%`).
#[derive(Debug, Clone, PartialEq)]
pub struct Constraint {
    pub text: String,
    pub metric: String,
    pub at_most: bool,
    pub limit: f64,
    /// The share of runs (0-1] that must satisfy it; `None`: the mean must.
    pub share: Option<f64>,
}

impl Constraint {
    /// Whether `v` satisfies the bound.
    pub fn holds(&self, v: f64) -> bool {
        if self.at_most {
            v <= self.limit
        } else {
            v >= self.limit
        }
    }

    /// How far `v` is on the wrong side of the bound, relative to the bound's size (0 when it
    /// holds).
    pub fn excess(&self, v: f64) -> f64 {
        let over = if self.at_most {
            v - self.limit
        } else {
            self.limit - v
        };
        over.max(0.0) / self.limit.abs().max(1e-12)
    }
}

/// Parses `--constraint METRIC<=X`, `METRIC>=X`, optionally followed by `@P%`.
pub fn parse_constraint(text: &str) -> Result<Constraint, SpecError> {
    let bad = |why: String| SpecError::Constraint {
        text: text.into(),
        why,
    };
    let (body, share) = match text.split_once('@') {
        Some((b, s)) => {
            let p = s
                .trim()
                .strip_suffix('%')
                .and_then(|p| p.trim().parse::<f64>().ok())
                .filter(|p| *p > 0.0 && *p <= 100.0)
                .ok_or_else(|| bad(format!("`@{s}` is not a share in (0, 100] %")))?;
            (b, Some(p / 100.0))
        }
        None => (text, None),
    };
    let (metric, at_most, limit) = if let Some((m, x)) = body.split_once("<=") {
        (m, true, x)
    } else if let Some((m, x)) = body.split_once(">=") {
        (m, false, x)
    } else {
        return Err(bad("no `<=` or `>=`".into()));
    };
    let metric = metric.trim().to_string();
    check_metric(&metric).map_err(|source| SpecError::ConstraintMetric {
        text: text.into(),
        source,
    })?;
    let limit = limit
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| bad(format!("`{}` is not a finite number", limit.trim())))?;
    Ok(Constraint {
        text: text.to_string(),
        metric,
        at_most,
        limit,
        share,
    })
}

/// Parses a seed list: `1..20` (inclusive), `7`, or `1,4,9`.
pub fn parse_seeds(flag: &str, text: &str) -> Result<Vec<u64>, SpecError> {
    let bad = || SpecError::Seeds {
        flag: flag.into(),
        text: text.into(),
    };
    let seeds: Vec<u64> = if let Some((a, b)) = text.split_once("..") {
        let (a, b) = (
            a.trim().parse::<u64>().map_err(|_| bad())?,
            b.trim().parse::<u64>().map_err(|_| bad())?,
        );
        if a > b || b - a >= 100_000 {
            return Err(SpecError::SeedRange {
                flag: flag.into(),
                text: text.into(),
            });
        }
        (a..=b).collect()
    } else {
        text.split(',')
            .map(|s| s.trim().parse::<u64>().map_err(|_| bad()))
            .collect::<Result<_, _>>()?
    };
    let mut sorted = seeds.clone();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.len() != seeds.len() {
        return Err(SpecError::SeedTwice {
            flag: flag.into(),
            text: text.into(),
        });
    }
    Ok(seeds)
}

/// The metrics an objective or a constraint can name: the numeric keys of `bench run --json`,
/// and `ds0_rule_time_s` (the d_s0 phase's length when its stop rule fired; absent otherwise,
/// so a constraint on it fails a run whose rule did not fire).
pub const METRICS: [&str; 15] = [
    "accel_iso_rms_psd",
    "accel_iso_rms_time",
    "accel_rms",
    "susp_defl_rms_mm",
    "susp_defl_max_mm",
    "tyre_defl_rms_mm",
    "tyre_defl_max_mm",
    "force_rms_n",
    "saturation_fraction",
    "ex_abs_max",
    "ds0_used",
    "ds0_estimate",
    "ds0_error_pct",
    "ds0_stop_time_s",
    "ds0_rule_time_s",
];

/// An error naming the known metrics unless `name` is one.
pub fn check_metric(name: &str) -> Result<(), UnknownMetric> {
    if METRICS.contains(&name) {
        Ok(())
    } else {
        Err(UnknownMetric { name: name.into() })
    }
}

/// The value of a metric of a run (`None`: the run has none, e.g. no d_s0 phase).
pub fn metric_value(m: &RunMetrics, name: &str) -> Option<f64> {
    let v = match name {
        "accel_iso_rms_psd" => m.accel_iso_rms_psd,
        "accel_iso_rms_time" => m.accel_iso_rms_time,
        "accel_rms" => m.accel_rms,
        "susp_defl_rms_mm" => m.susp_defl_rms_mm,
        "susp_defl_max_mm" => m.susp_defl_max_mm,
        "tyre_defl_rms_mm" => m.tyre_defl_rms_mm,
        "tyre_defl_max_mm" => m.tyre_defl_max_mm,
        "force_rms_n" => m.force_rms_n,
        "saturation_fraction" => m.saturation_fraction,
        "ex_abs_max" => m.ex_abs_max,
        "ds0_used" => m.ds0_used,
        "ds0_estimate" => m.ds0_estimate?,
        "ds0_error_pct" => m.ds0_error_pct?,
        "ds0_stop_time_s" => m.ds0_stop_time_s?,
        "ds0_rule_time_s" => match m.ds0_stop.as_deref() {
            Some("rule") => m.ds0_stop_time_s?,
            _ => return None,
        },
        _ => return None,
    };
    Some(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_parse_and_map() {
        let p = parse_param("estimator.q1=1e-6..1e-2", &["estimator.q1".into()]).unwrap();
        assert!(p.log);
        assert!((p.value(0.5) - 1e-4).abs() < 1e-16);
        assert!((p.unit(1e-4) - 0.5).abs() < 1e-12);
        assert_eq!(p.value(2.0), p.value(1.0));
        let q = parse_param("controller.linear.k[3]=0..4000", &[]).unwrap();
        assert_eq!(q.split_index(), ("controller.linear.k", Some(3)));
        assert_eq!(q.value(0.25), 1000.0);
        for bad in [
            "x",
            "x=1",
            "x=2..1",
            "=0..1",
            "x=a..1",
            "x[a]=0..1",
            "x=0..inf",
            // Issue 35: did nothing, failed mid-search, or was reported as LO = NaN.
            "seed=1..100",
            "duration=0.5..2",
            "x=-1e308..1e308",
        ] {
            assert!(parse_param(bad, &[]).is_err(), "{bad}");
        }
        assert_eq!(
            parse_param("seed=1..100", &[]).unwrap_err().to_string(),
            "--param seed=1..100: `seed` cannot be tuned (the seeds are --train-seeds and \
             --test-seeds)"
        );
        assert!(
            parse_param("x=0..1", &["x".into()]).is_err(),
            "log range from 0"
        );
    }

    #[test]
    fn constraints_parse() {
        let c = parse_constraint("ds0_rule_time_s<=2@95%").unwrap();
        assert!(c.at_most && c.limit == 2.0 && c.share == Some(0.95));
        assert!(c.holds(2.0) && !c.holds(2.1));
        assert!((c.excess(3.0) - 0.5).abs() < 1e-15);
        let d = parse_constraint("susp_defl_max_mm >= 10").unwrap();
        assert!(!d.at_most && d.share.is_none() && d.excess(12.0) == 0.0);
        for bad in [
            "x<=1",
            "accel_rms<1",
            "accel_rms<=a",
            "accel_rms<=1@0%",
            "accel_rms<=1@x",
        ] {
            assert!(parse_constraint(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn seeds_parse() {
        assert_eq!(parse_seeds("--train-seeds", "1..3").unwrap(), vec![1, 2, 3]);
        assert_eq!(parse_seeds("--train-seeds", "4,2").unwrap(), vec![4, 2]);
        assert!(parse_seeds("--train-seeds", "3..1").is_err());
        assert!(parse_seeds("--train-seeds", "1,1").is_err());
        assert!(parse_seeds("--train-seeds", "x").is_err());
    }
}
