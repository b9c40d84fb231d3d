//! `bench tune`: calibration on the bench. A derivative-free search (Nelder-Mead, `optimise`)
//! over scenario parameters (`spec::Param`, applied as `--set` overrides) for an objective over
//! training seeds (`problem`), then the held-out proof: the starting and the tuned settings on
//! test seeds the search never saw, paired by seed, with the 95 % interval of the paired ratio
//! (`HeldOut`); the report, the figure and the tuned scenario (`report`).

mod error;
pub mod optimise;
pub mod problem;
pub mod report;
pub mod spec;

pub use error::{NoValue, SpecError, TuneError, UnknownMetric};
use problem::{Evaluation, Problem};
use qc_analysis::progress::Progress;
use qc_analysis::stats::{paired_ratio, Summary};
use spec::Direction;

/// What the search found, and how it does on the held-out seeds.
pub struct Outcome {
    pub trace: optimise::Trace,
    /// The index of the best evaluation in the trace.
    pub best: usize,
    /// The starting point (the scenario's own values) in the unit cube.
    pub start_u: Vec<f64>,
    pub train_seeds: Vec<u64>,
    pub held_out: HeldOut,
}

/// The starting and the tuned settings on the test seeds.
pub struct HeldOut {
    pub seeds: Vec<u64>,
    pub start: Evaluation,
    pub tuned: Evaluation,
    /// Per run (same case, same seed): tuned / start of the objective's per-run value.
    pub ratio: Summary,
    /// Per run: tuned - start.
    pub difference: Summary,
    /// The reference (`--reference-set`: e.g. the true states instead of the estimate) at the
    /// starting settings on the same seeds, if asked for.
    pub reference: Option<Evaluation>,
    /// The overrides that make the reference.
    pub reference_sets: Vec<String>,
}

/// The held-out verdict, from the paired ratio's interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The interval lies wholly on the better side of 1.
    Holds,
    /// Wholly on the worse side.
    Worse,
    /// It contains 1.
    NotShown,
}

impl HeldOut {
    /// The share of the gap between the start and the reference that the tuned settings
    /// close, on the held-out statistic: (start - tuned) / (start - reference).
    pub fn gap_closed(&self) -> Option<f64> {
        let (s, t, r) = (
            self.start.objective?,
            self.tuned.objective?,
            self.reference.as_ref()?.objective?,
        );
        let gap = s - r;
        (gap != 0.0).then(|| (s - t) / gap)
    }

    pub fn verdict(&self, direction: Direction) -> Verdict {
        match (self.ratio.below(1.0), direction) {
            (Some(true), Direction::Minimize) | (Some(false), Direction::Maximize) => {
                Verdict::Holds
            }
            (Some(_), _) => Verdict::Worse,
            (None, _) => Verdict::NotShown,
        }
    }
}

/// Searches on the training seeds for `iterations` iterations, then scores the start and the
/// best point on the test seeds.
pub fn tune(
    problem: &Problem,
    reference: Option<&Problem>,
    train: &[u64],
    test: &[u64],
    iterations: u64,
    progress: &dyn Progress,
) -> Result<Outcome, TuneError> {
    let start_u = problem.start_unit();
    let trace = optimise::search(problem, train, &start_u, iterations, progress)?;
    let best = trace.best().ok_or(TuneError::NoPoint)?;
    let mut held_out = held_out(problem, &start_u, &trace.evaluations[best].u, test)?;
    if let Some(r) = reference {
        held_out.reference = Some(r.evaluate(&start_u, test)?);
        held_out.reference_sets = r.sets[problem.sets.len().min(r.sets.len())..].to_vec();
    }
    Ok(Outcome {
        trace,
        best,
        start_u,
        train_seeds: train.to_vec(),
        held_out,
    })
}

fn held_out(
    problem: &Problem,
    start: &[f64],
    tuned: &[f64],
    seeds: &[u64],
) -> Result<HeldOut, TuneError> {
    let start = problem.evaluate(start, seeds)?;
    let tuned = problem.evaluate(tuned, seeds)?;
    let (a, b) = (
        problem
            .per_run(&start.runs)
            .map_err(TuneError::StartOnTest)?,
        problem
            .per_run(&tuned.runs)
            .map_err(TuneError::TunedOnTest)?,
    );
    let difference = Summary::of(&a.iter().zip(&b).map(|(a, b)| b - a).collect::<Vec<_>>());
    Ok(HeldOut {
        seeds: seeds.to_vec(),
        ratio: paired_ratio(&a, &b),
        difference,
        reference: None,
        reference_sets: Vec::new(),
        start,
        tuned,
    })
}
