//! The tuning problem: a scenario file (with its sweep's cases), the parameters as `--set`
//! overrides, and the evaluation of one point of the parameter space over a set of seeds (in
//! process, on all cores): the objective and the constraints of the runs.

use super::spec::{metric_value, Constraint, Objective, Param, Stat};
use super::{NoValue, TuneError};
use crate::regress::{self, Case};
use qc_analysis::parallel::parallel_map;
use qc_analysis::scenario_file;
pub use qc_analysis::seeds::{run_one, RunFailed};
use qc_scenario::{ControllerKind, Scenario, ScenarioError};
use qc_stages::score::RunMetrics;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Mutex;

/// What an infeasible point costs at least: above any objective a feasible point can have, so
/// the optimiser prefers every feasible point, and among infeasible ones the smaller violation.
pub const INFEASIBLE: f64 = 1e9;

/// The scenario, the parameters, the objective and the constraints.
pub struct Problem {
    pub file: PathBuf,
    /// The user's own `--set` overrides (applied before the parameters).
    pub sets: Vec<String>,
    pub params: Vec<Param>,
    pub objective: Objective,
    pub constraints: Vec<Constraint>,
    /// The resolved scenario (with `sets`): array keys' other elements, integer keys.
    base: toml::Table,
    /// The passive twins' metrics by (twin's resolved TOML, seed): a twin that the parameters
    /// do not change is run once.
    twins: Mutex<HashMap<(String, u64), Result<RunMetrics, RunFailed>>>,
}

/// One run of a point: its case (the sweep's label), seed, metrics and passive twin's (or why
/// the run has none: it diverged, a signal went non-finite).
#[derive(Debug, Clone)]
pub struct Run {
    pub case: String,
    pub seed: u64,
    pub metrics: Result<RunMetrics, RunFailed>,
    pub passive: Option<Result<RunMetrics, RunFailed>>,
}

/// A point's result over a set of seeds.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The point in the unit cube, and the parameters' values there.
    pub u: Vec<f64>,
    pub x: Vec<f64>,
    /// The objective's statistic; `None` when a run has no finite value of it.
    pub objective: Option<f64>,
    /// Each constraint's achieved value (the mean, or the share of runs that satisfy it) and
    /// whether it holds.
    pub constraints: Vec<(f64, bool)>,
    /// What the optimiser minimises.
    pub cost: f64,
    /// Why the point is rejected, if it is (a run without a finite objective).
    pub rejected: Option<String>,
    pub runs: Vec<Run>,
}

impl Evaluation {
    pub fn feasible(&self) -> bool {
        self.rejected.is_none() && self.constraints.iter().all(|c| c.1)
    }
}

impl Problem {
    /// Loads the scenario and checks that every parameter is a key the scenario takes at both
    /// ends of its range (the scenario's own validation decides).
    pub fn new(
        file: PathBuf,
        sets: Vec<String>,
        params: Vec<Param>,
        objective: Objective,
        constraints: Vec<Constraint>,
    ) -> Result<Problem, TuneError> {
        let loaded = scenario_file::load(&file, &sets)?;
        let base: toml::Table =
            toml::from_str(&loaded.resolved).map_err(|source| TuneError::Resolved {
                file: file.clone(),
                source,
            })?;
        let p = Problem {
            file,
            sets,
            params,
            objective,
            constraints,
            base,
            twins: Mutex::new(HashMap::new()),
        };
        p.check_params()?;
        Ok(p)
    }

    fn check_params(&self) -> Result<(), TuneError> {
        for (i, p) in self.params.iter().enumerate() {
            if self.params[..i].iter().any(|q| q.key == p.key) {
                return Err(TuneError::ParamTwice { key: p.key.clone() });
            }
            if let (base, Some(idx)) = p.split_index() {
                let len = self.array(base).map(|a| a.len());
                if len.is_none_or(|n| idx >= n) {
                    return Err(TuneError::NoElement {
                        key: p.key.clone(),
                        base: base.to_string(),
                        index: idx,
                    });
                }
            }
            // Both ends and a point inside that no round value hits (a key that takes whole
            // numbers only, `duration` in whole ms or `seed`, fails there, not mid-search).
            for (end, u) in [
                ("LO", 0.0),
                ("HI", 1.0),
                ("a value inside", 0.381_966_011_250_105),
            ] {
                let mut at = self.start_unit();
                at[i] = u;
                self.cases(&self.values(&at))
                    .map_err(|source| TuneError::Rejected {
                        key: p.key.clone(),
                        lo: p.lo,
                        hi: p.hi,
                        end,
                        value: p.value(u),
                        source: Box::new(source),
                    })?;
            }
        }
        Ok(())
    }

    fn lookup(&self, dotted: &str) -> Option<&toml::Value> {
        let mut parts = dotted.split('.');
        let mut v = self.base.get(parts.next()?)?;
        for p in parts {
            v = v.as_table()?.get(p)?;
        }
        Some(v)
    }

    fn array(&self, key: &str) -> Option<&Vec<toml::Value>> {
        self.lookup(key)?.as_array()
    }

    /// Whether the key holds an integer (its values are rounded).
    fn integer(&self, p: &Param) -> bool {
        let v = match p.split_index() {
            (base, Some(i)) => self.array(base).and_then(|a| a.get(i)),
            (key, None) => self.lookup(key),
        };
        matches!(v, Some(toml::Value::Integer(_)))
    }

    /// The scenario's own value of each parameter, as a point of the unit cube (the middle of
    /// the range for a key the scenario leaves unset or sets outside the range).
    pub fn start_unit(&self) -> Vec<f64> {
        self.params
            .iter()
            .map(|p| {
                let v = match p.split_index() {
                    (base, Some(i)) => self.array(base).and_then(|a| a.get(i)),
                    (key, None) => self.lookup(key),
                };
                let x = v.and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)));
                x.map(|x| p.unit(x))
                    .filter(|u| (0.0..=1.0).contains(u))
                    .unwrap_or(0.5)
            })
            .collect()
    }

    /// The parameters' values at `u` (rounded for integer keys).
    pub fn values(&self, u: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .zip(u)
            .map(|(p, &u)| {
                let x = p.value(u);
                if self.integer(p) {
                    x.round()
                } else {
                    x
                }
            })
            .collect()
    }

    /// The `--set` overrides of the point `x`: the user's, then one per parameter (the
    /// elements of one array key as one override of the whole array).
    pub fn sets_for(&self, x: &[f64]) -> Vec<String> {
        let mut sets = self.sets.clone();
        let mut arrays: Vec<(String, Vec<toml::Value>)> = Vec::new();
        for (p, &v) in self.params.iter().zip(x) {
            let value = if self.integer(p) {
                toml::Value::Integer(v as i64)
            } else {
                toml::Value::Float(v)
            };
            match p.split_index() {
                (base, Some(i)) => {
                    let at = match arrays.iter().position(|a| a.0 == base) {
                        Some(at) => at,
                        None => {
                            let a = self.array(base).cloned().unwrap_or_default();
                            arrays.push((base.to_string(), a));
                            arrays.len() - 1
                        }
                    };
                    if let Some(e) = arrays[at].1.get_mut(i) {
                        *e = value;
                    }
                }
                (key, None) => sets.push(format!("{key}={value}")),
            }
        }
        for (key, a) in arrays {
            sets.push(format!("{key}={}", toml::Value::Array(a)));
        }
        sets
    }

    /// The cases of the scenario (its sweep) with the point `x`.
    pub fn cases(&self, x: &[f64]) -> Result<Vec<Case>, ScenarioError> {
        regress::expand(&self.file, &self.sets_for(x))
    }

    /// Runs the point `u` on `seeds` (every case of the sweep, every seed; on all cores, in a
    /// fixed order) and scores it.
    pub fn evaluate(&self, u: &[f64], seeds: &[u64]) -> Result<Evaluation, ScenarioError> {
        let u: Vec<f64> = u.iter().map(|v| v.clamp(0.0, 1.0)).collect();
        let x = self.values(&u);
        let jobs: Vec<(String, Scenario)> = self
            .cases(&x)?
            .into_iter()
            .flat_map(|c| {
                seeds.iter().map(move |&seed| {
                    (
                        c.label.clone(),
                        Scenario {
                            seed,
                            ..c.scenario.clone()
                        },
                    )
                })
            })
            .collect();
        let runs = parallel_map(&jobs, |(case, scn)| Run {
            case: case.clone(),
            seed: scn.seed,
            metrics: run_one(scn),
            passive: self.objective.ratio_to_passive.then(|| self.twin(scn)),
        });
        Ok(self.score(u, x, runs))
    }

    fn twin(&self, scn: &Scenario) -> Result<RunMetrics, RunFailed> {
        let mut twin = scn.clone();
        twin.controller.kind = ControllerKind::Passive;
        let key = (twin.to_toml_string(), twin.seed);
        if let Some(m) = self.twins.lock().ok().and_then(|t| t.get(&key).cloned()) {
            return m;
        }
        let m = run_one(&twin);
        if let Ok(mut t) = self.twins.lock() {
            t.insert(key, m.clone());
        }
        m
    }

    /// The objective and the constraints of a point's runs, and its cost.
    pub fn score(&self, u: Vec<f64>, x: Vec<f64>, runs: Vec<Run>) -> Evaluation {
        let values = self.per_run(&runs);
        let (objective, rejected) = match &values {
            Ok(v) => (Some(statistic(v, self.objective.stat)), None),
            Err(why) => (None, Some(why.to_string())),
        };
        let constraints: Vec<(f64, bool)> = self
            .constraints
            .iter()
            .map(|c| achieved(c, &runs))
            .collect();
        let excess: f64 = self
            .constraints
            .iter()
            .zip(&constraints)
            .map(|(c, &(a, ok))| match (ok, c.share) {
                (true, _) => 0.0,
                (false, Some(share)) => share - a,
                (false, None) if a.is_nan() => 1.0,
                (false, None) => c.excess(a).min(1e6),
            })
            .sum();
        let signed = objective.map(|o| match self.objective.direction {
            super::spec::Direction::Minimize => o,
            super::spec::Direction::Maximize => -o,
        });
        let cost = match signed {
            None => f64::INFINITY,
            Some(_) if excess > 0.0 => INFEASIBLE + excess,
            Some(s) => s,
        };
        Evaluation {
            u,
            x,
            objective,
            constraints,
            cost,
            rejected,
            runs,
        }
    }

    /// The objective's value of each run, or why a run has none.
    pub fn per_run(&self, runs: &[Run]) -> Result<Vec<f64>, NoValue> {
        runs.iter().map(|r| self.value_of(r)).collect()
    }

    fn value_of(&self, r: &Run) -> Result<f64, NoValue> {
        let case = if r.case.is_empty() {
            String::new()
        } else {
            format!(" ({})", r.case)
        };
        let at = format!("seed {}{case}", r.seed);
        let m = r.metrics.as_ref().map_err(|e| NoValue::Run {
            at: at.clone(),
            why: *e,
        })?;
        let p = match &r.passive {
            Some(Err(e)) => return Err(NoValue::Twin { at, why: *e }),
            Some(Ok(p)) => Some(p),
            None => None,
        };
        self.objective
            .per_run(m, p)
            .filter(|v| v.is_finite())
            .ok_or_else(|| NoValue::NotFinite {
                objective: self.objective.describe(),
                at,
            })
    }
}

/// The mean or the median.
pub fn statistic(v: &[f64], stat: Stat) -> f64 {
    let s = qc_analysis::stats::Summary::of(v);
    match stat {
        Stat::Mean => s.mean,
        Stat::Median => s.median,
    }
}

/// A constraint's achieved value over runs, and whether it holds: the mean (every run must
/// have the metric), or the share of runs that have it and satisfy the bound.
fn achieved(c: &Constraint, runs: &[Run]) -> (f64, bool) {
    let vals: Vec<Option<f64>> = runs
        .iter()
        .map(|r| {
            let m = r.metrics.as_ref().ok()?;
            metric_value(m, &c.metric).filter(|v| v.is_finite())
        })
        .collect();
    match c.share {
        Some(share) => {
            let ok = vals
                .iter()
                .filter(|v| v.is_some_and(|v| c.holds(v)))
                .count();
            let got = ok as f64 / runs.len().max(1) as f64;
            (got, got >= share)
        }
        None => match vals.iter().copied().collect::<Option<Vec<f64>>>() {
            Some(v) if !v.is_empty() => {
                let mean = statistic(&v, Stat::Mean);
                (mean, c.holds(mean))
            }
            _ => (f64::NAN, false),
        },
    }
}
