//! `bench tune`: parse the flags into a tuning problem, search, prove on held-out seeds, write
//! the report (the work is in `crate::tune`).

use crate::error::CliError;
use clap::Args;
use std::path::PathBuf;
#[cfg(feature = "tune")]
use {
    crate::progress::Bar,
    qc_suites::tune::problem::Problem,
    qc_suites::tune::spec::{self, Direction, Objective, Stat},
};

#[derive(Args, Debug)]
pub struct TuneArgs {
    /// The scenario file; every case of its [sweep] is part of the objective.
    pub scenario: PathBuf,
    /// A parameter and its range, KEY=LO..HI: a scenario key (estimator.q1) or an element of
    /// an array key (controller.linear.k[3]). Repeatable.
    #[arg(long = "param", value_name = "KEY=LO..HI", required = true)]
    pub params: Vec<String>,
    /// Search this parameter's range on a log scale (LO > 0). Repeatable.
    #[arg(long = "log", value_name = "KEY")]
    pub log: Vec<String>,
    /// The metric of each run that the objective aggregates (a key of the JSON of bench run, or
    /// ds0_rule_time_s: the d_s0 phase's length when its stop rule fired).
    #[arg(long)]
    pub objective: String,
    /// Aggregate the metric's absolute value (e.g. |ds0_error_pct|).
    #[arg(long)]
    pub abs: bool,
    /// The statistic over the training runs.
    #[arg(long, value_enum, default_value = "mean")]
    pub stat: StatArg,
    /// Each run's metric over its passive twin's (same scenario with controller.kind =
    /// "passive", same seed): the paired ratio to passive.
    #[arg(long)]
    pub ratio_to_passive: bool,
    /// Make the objective small (the default).
    #[arg(long, conflicts_with = "maximize")]
    pub minimize: bool,
    /// Make the objective large.
    #[arg(long)]
    pub maximize: bool,
    /// A constraint on the training runs: METRIC<=X or METRIC>=X on the mean, or with @P% on
    /// each run, P % of the runs at least (ds0_rule_time_s<=2@95%). Repeatable.
    #[arg(long = "constraint", value_name = "METRIC<=X[@P%]")]
    pub constraints: Vec<String>,
    /// The seeds the search sees: A..B (inclusive), or A,B,C.
    #[arg(long, default_value = "1..20")]
    pub train_seeds: String,
    /// The held-out seeds the tuned and starting settings are compared on (none may be a
    /// training seed).
    #[arg(long, default_value = "21..60")]
    pub test_seeds: String,
    /// Nelder-Mead iterations (each evaluates one to n + 2 points on every training run).
    #[arg(long, default_value_t = 40)]
    pub budget: u64,
    /// Override a scenario key before tuning, as in bench run (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// A reference to compare with on the held-out seeds: the starting settings with this
    /// override too (e.g. estimator.states=plant, the true states); the report says how much
    /// of the gap to it the tuned settings close. Repeatable.
    #[arg(long = "reference-set", value_name = "KEY=VALUE")]
    pub reference_sets: Vec<String>,
    /// Where to write tune.md, convergence.svg, tune.json and tuned.toml (default:
    /// reports/tune/<scenario file stem>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `--stat`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StatArg {
    Mean,
    Median,
}

/// Without the `tune` feature the verb is refused (exit 2), naming it.
#[cfg(not(feature = "tune"))]
pub fn execute(_: &TuneArgs) -> Result<(), CliError> {
    Err(CliError::not_built("bench tune", "tune"))
}

#[cfg(feature = "tune")]
pub fn execute(a: &TuneArgs) -> Result<(), CliError> {
    let (problem, train, test) = problem_of(a).map_err(CliError::input)?;
    let reference = reference_of(a, &problem).map_err(CliError::input)?;
    let bar = Bar::new("tune {pos} evaluations {elapsed} {msg}");
    let outcome =
        qc_suites::tune::tune(&problem, reference.as_ref(), &train, &test, a.budget, &bar)?;
    qc_analysis::progress::Progress::done(&bar);
    let dir = a.out.clone().unwrap_or_else(|| {
        let stem = a
            .scenario
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned());
        PathBuf::from("reports/tune").join(stem.unwrap_or_else(|| "tune".into()))
    });
    let command = std::iter::once("bench".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    qc_suites::tune::report::write(&dir, &problem, &outcome, &command)?;
    print_outcome(&problem, &outcome, &dir);
    Ok(())
}

#[cfg(feature = "tune")]
fn print_outcome(problem: &Problem, o: &qc_suites::tune::Outcome, dir: &std::path::Path) {
    let best = &o.trace.evaluations[o.best];
    let start = &o.trace.evaluations[0];
    println!(
        "tune {}: {} over {} evaluations",
        problem.file.display(),
        problem.objective.describe(),
        o.trace.evaluations.len()
    );
    for (i, p) in problem.params.iter().enumerate() {
        println!(
            "  {:<28} {:>12.6e} -> {:>12.6e}",
            p.key, start.x[i], best.x[i]
        );
    }
    let f = |v: Option<f64>| v.map_or("none".into(), |v| format!("{v:.6}"));
    println!(
        "  training: {} -> {}",
        f(start.objective),
        f(best.objective)
    );
    println!(
        "  held out: {} -> {}",
        f(o.held_out.start.objective),
        f(o.held_out.tuned.objective)
    );
    println!(
        "  {}",
        qc_suites::tune::report::verdict_sentence(o, problem.objective.direction)
    );
    println!(
        "  wrote {}/{{tune.md, convergence.svg, tune.json, tuned.toml}}",
        dir.display()
    );
}

#[cfg(feature = "tune")]
/// The reference problem of `--reference-set`, if any.
fn reference_of(a: &TuneArgs, problem: &Problem) -> Result<Option<Problem>, String> {
    if a.reference_sets.is_empty() {
        return Ok(None);
    }
    let mut sets = a.sets.clone();
    sets.extend(a.reference_sets.iter().cloned());
    Problem::new(
        a.scenario.clone(),
        sets,
        problem.params.clone(),
        problem.objective.clone(),
        problem.constraints.clone(),
    )
    .map(Some)
    .map_err(|e| format!("--reference-set: {e}"))
}

#[cfg(feature = "tune")]
/// The problem and the two seed sets, or the one-line reason they cannot be.
fn problem_of(a: &TuneArgs) -> Result<(Problem, Vec<u64>, Vec<u64>), String> {
    if a.budget == 0 {
        return Err("--budget 0: the search needs at least one iteration".into());
    }
    spec::check_metric(&a.objective).map_err(|e| format!("--objective {}: {e}", a.objective))?;
    let params = a
        .params
        .iter()
        .map(|p| spec::parse_param(p, &a.log))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(k) = a.log.iter().find(|k| !params.iter().any(|p| &p.key == *k)) {
        return Err(format!("--log {k}: no --param names this key"));
    }
    let constraints = a
        .constraints
        .iter()
        .map(|c| spec::parse_constraint(c))
        .collect::<Result<Vec<_>, _>>()?;
    let train = spec::parse_seeds("--train-seeds", &a.train_seeds)?;
    let test = spec::parse_seeds("--test-seeds", &a.test_seeds)?;
    if let Some(s) = test.iter().find(|s| train.contains(s)) {
        return Err(format!(
            "--test-seeds {} and --train-seeds {} overlap (seed {s}): a held-out seed is one the search never saw",
            a.test_seeds, a.train_seeds
        ));
    }
    let objective = Objective {
        metric: a.objective.clone(),
        abs: a.abs,
        ratio_to_passive: a.ratio_to_passive,
        stat: match a.stat {
            StatArg::Mean => Stat::Mean,
            StatArg::Median => Stat::Median,
        },
        direction: if a.maximize {
            Direction::Maximize
        } else {
            Direction::Minimize
        },
    };
    let problem = Problem::new(
        a.scenario.clone(),
        a.sets.clone(),
        params,
        objective,
        constraints,
    )?;
    Ok((problem, train, test))
}
