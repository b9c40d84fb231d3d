//! The search: argmin's Nelder-Mead simplex over the unit cube of the parameters (each
//! parameter's range mapped to [0, 1], linearly or on a log scale; a point the simplex moves
//! outside is reflected back in at the faces, so the cube has no flat margins where the simplex
//! would stall, and a face is reached exactly),
//! minimising the problem's cost of the mean (or median) over the training seeds. It needs no
//! gradient (a run's metrics are not smooth in the parameters: saturation, the stop rule) and it
//! is deterministic: the same arguments give the same points in the same order.

use super::problem::{Evaluation, Problem};
use super::TuneError;
use argmin::core::{CostFunction, Error, Executor};
use argmin::solver::neldermead::NelderMead;
use qc_analysis::progress::Progress;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Every evaluation of a search, in the order the optimiser asked for them.
#[derive(Default)]
pub struct Trace {
    pub evaluations: Vec<Evaluation>,
    /// Points asked for again (answered from the memo, not run).
    pub repeats: usize,
}

impl Trace {
    /// The index of the best evaluation (the lowest cost; the first of equals).
    pub fn best(&self) -> Option<usize> {
        (0..self.evaluations.len()).min_by(|&a, &b| {
            self.evaluations[a]
                .cost
                .total_cmp(&self.evaluations[b].cost)
                .then(a.cmp(&b))
        })
    }
}

struct Cost<'p> {
    problem: &'p Problem,
    seeds: Vec<u64>,
    trace: Arc<Mutex<Trace>>,
    memo: Mutex<HashMap<Vec<u64>, f64>>,
    progress: &'p dyn Progress,
}

impl CostFunction for Cost<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Vec<f64>) -> Result<f64, Error> {
        let clamped: Vec<f64> = u.iter().map(|&v| reflect(v)).collect();
        let key: Vec<u64> = clamped.iter().map(|v| v.to_bits()).collect();
        if let Some(c) = self.memo.lock().ok().and_then(|m| m.get(&key).copied()) {
            if let Ok(mut t) = self.trace.lock() {
                t.repeats += 1;
            }
            return Ok(c);
        }
        let e = self
            .problem
            .evaluate(&clamped, &self.seeds)
            .map_err(Error::msg)?;
        let c = e.cost;
        if let Ok(mut m) = self.memo.lock() {
            m.insert(key, c);
        }
        if let Ok(mut t) = self.trace.lock() {
            t.evaluations.push(e);
            let best = t.best().map(|b| t.evaluations[b].cost).unwrap_or(c);
            self.progress.note(&format!("best cost {best:.6}"));
        }
        self.progress.step();
        Ok(c)
    }
}

/// The point of [0, 1] that `v` stands for: the unit interval reflected at its ends (a
/// triangle wave of period 2).
pub fn reflect(v: f64) -> f64 {
    let r = v.rem_euclid(2.0);
    if r > 1.0 {
        2.0 - r
    } else {
        r
    }
}

/// The first simplex: the start and, for each parameter, the start moved by a quarter of the
/// range (towards the middle when a quarter would leave it).
pub fn initial_simplex(start: &[f64]) -> Vec<Vec<f64>> {
    let mut simplex = vec![start.to_vec()];
    for i in 0..start.len() {
        let mut v = start.to_vec();
        v[i] += if start[i] + 0.25 <= 1.0 { 0.25 } else { -0.25 };
        simplex.push(v);
    }
    simplex
}

/// Searches for `iterations` Nelder-Mead iterations from `start` (a point of the unit cube),
/// evaluating on `seeds`; `progress` counts the evaluations.
pub fn search(
    problem: &Problem,
    seeds: &[u64],
    start: &[f64],
    iterations: u64,
    progress: &dyn Progress,
) -> Result<Trace, TuneError> {
    let trace = Arc::new(Mutex::new(Trace::default()));
    let cost = Cost {
        problem,
        seeds: seeds.to_vec(),
        trace: Arc::clone(&trace),
        memo: Mutex::new(HashMap::new()),
        progress,
    };
    let solver: NelderMead<Vec<f64>, f64> = NelderMead::new(initial_simplex(start))
        .with_sd_tolerance(1e-9)
        .map_err(|e| TuneError::Solver(e.to_string()))?;
    Executor::new(cost, solver)
        .configure(|s| s.max_iters(iterations))
        .run()
        .map_err(|e| TuneError::Search(e.to_string()))?;
    let mut t = trace.lock().map_err(|_| TuneError::Poisoned)?;
    Ok(std::mem::take(&mut *t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_folds_into_the_cube() {
        for (v, u) in [
            (0.25, 0.25),
            (1.0, 1.0),
            (1.25, 0.75),
            (-0.25, 0.25),
            (2.5, 0.5),
            (-1.5, 0.5),
        ] {
            assert!((reflect(v) - u).abs() < 1e-15, "{v}");
        }
        let s = initial_simplex(&[0.9, 0.1]);
        assert_eq!(s, vec![vec![0.9, 0.1], vec![0.65, 0.1], vec![0.9, 0.35]]);
    }
}
