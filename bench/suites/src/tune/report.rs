//! What `bench tune` writes: `tune.md` (the settings found, the training and the held-out
//! results, the verdict: every number and every sentence about them computed here from the
//! outcome), `convergence.svg`, `tune.json` and `tuned.toml` (the resolved scenario with the
//! tuned values, which `bench run` takes as it is).

use super::problem::{Evaluation, Problem};
use super::spec::Direction;
use super::{Outcome, TuneError, Verdict};
use qc_analysis::fmt::fmt_sig;
use qc_analysis::fmt::md_table;
#[cfg(feature = "figures")]
use qc_report::figures::tune::{write_convergence, Convergence};
use serde_json::{json, Value};
use std::path::Path;

pub const FIG_CONVERGENCE: &str = "convergence.svg";

/// Writes tune.md, tune.json, tuned.toml and the figure into `dir`.
pub fn write(dir: &Path, problem: &Problem, o: &Outcome, command: &str) -> Result<(), TuneError> {
    std::fs::create_dir_all(dir).map_err(|source| TuneError::Create {
        path: dir.to_path_buf(),
        source,
    })?;
    let best = &o.trace.evaluations[o.best];
    let tuned = qc_analysis::scenario_file::load(&problem.file, &problem.sets_for(&best.x))?;
    let header = format!(
        "# Tuned by `{command}`\n# objective {}: training {} -> {}; held-out paired ratio {}\n",
        problem.objective.describe(),
        fmt_opt(o.trace.evaluations[0].objective),
        fmt_opt(best.objective),
        fmt_sig(o.held_out.ratio.mean, 4),
    );
    let files = [
        ("tuned.toml", format!("{header}{}", tuned.resolved)),
        ("tune.md", markdown(problem, o, command)),
        ("tune.json", format!("{:#}\n", to_json(problem, o, command))),
    ];
    for (name, text) in files {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|source| TuneError::Write { path, source })?;
    }
    #[cfg(feature = "figures")]
    write_convergence(dir, FIG_CONVERGENCE, &convergence(problem, o))?;
    Ok(())
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or("none".into(), |v| fmt_sig(v, 4))
}

fn fmt_value(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
        format!("{v:.4e}")
    } else {
        fmt_sig(v, 5)
    }
}

/// The verdict as a sentence, from the interval.
pub fn verdict_sentence(o: &Outcome, direction: Direction) -> String {
    let r = &o.held_out.ratio;
    if !(r.ci95_lo.is_finite() && r.ci95_hi.is_finite()) {
        return format!(
            "The gain cannot be judged on the held-out seeds: {} of them give no 95 % interval of \
             the paired ratio (it needs two or more; ratio {}).",
            o.held_out.seeds.len(),
            fmt_sig(r.mean, 4)
        );
    }
    let ci = format!("[{}, {}]", fmt_sig(r.ci95_lo, 4), fmt_sig(r.ci95_hi, 4));
    let better = match direction {
        Direction::Minimize => "below",
        Direction::Maximize => "above",
    };
    match o.held_out.verdict(direction) {
        Verdict::Holds => format!(
            "The gain holds on the held-out seeds: the paired ratio tuned / start is {} with its \
             95 % interval {ci} wholly {better} 1.",
            fmt_sig(r.mean, 4)
        ),
        Verdict::Worse => format!(
            "The gain does not hold: on the held-out seeds the tuned settings are worse (paired \
             ratio {}, 95 % interval {ci}, wholly on the wrong side of 1).",
            fmt_sig(r.mean, 4)
        ),
        Verdict::NotShown => format!(
            "The gain is not shown on the held-out seeds: the paired ratio's 95 % interval {ci} \
             contains 1 (mean {}).",
            fmt_sig(r.mean, 4)
        ),
    }
}

fn constraint_rows(problem: &Problem, label: &str, e: &Evaluation) -> Vec<Vec<String>> {
    problem
        .constraints
        .iter()
        .zip(&e.constraints)
        .map(|(c, &(a, ok))| {
            let what = if c.share.is_some() {
                format!("{} % of runs", fmt_sig(100.0 * a, 4))
            } else {
                format!("mean {}", fmt_value(a))
            };
            vec![
                label.to_string(),
                format!("`{}`", c.text),
                what,
                if ok { "holds" } else { "violated" }.into(),
            ]
        })
        .collect()
}

fn markdown(problem: &Problem, o: &Outcome, command: &str) -> String {
    let best = &o.trace.evaluations[o.best];
    let start = &o.trace.evaluations[0];
    let h = &o.held_out;
    let dir = match problem.objective.direction {
        Direction::Minimize => "minimised",
        Direction::Maximize => "maximised",
    };
    let mut s = format!(
        "# Tuning `{}`\n\n`{command}`\n\nObjective ({dir}): **{}** over the runs (every case of \
         the scenario's sweep x every seed). Search: Nelder-Mead (argmin) on the parameters' \
         unit cube, {} evaluations of {} training runs each ({} more points answered from the \
         memo); {} of them rejected or infeasible. Training seeds {}; held-out seeds {} ({} \
         runs), never seen by the search.\n\n",
        problem.file.display(),
        problem.objective.describe(),
        o.trace.evaluations.len(),
        start.runs.len(),
        o.trace.repeats,
        o.trace.evaluations.iter().filter(|e| !e.feasible()).count(),
        seed_text(&o.train_seeds),
        seed_text(&h.seeds),
        h.start.runs.len(),
    );
    let params: Vec<Vec<String>> = problem
        .params
        .iter()
        .enumerate()
        .map(|(i, p)| {
            vec![
                format!("`{}`", p.key),
                format!("{} .. {}", fmt_value(p.lo), fmt_value(p.hi)),
                if p.log { "log" } else { "linear" }.into(),
                fmt_value(start.x[i]),
                fmt_value(best.x[i]),
            ]
        })
        .collect();
    s.push_str("## Settings\n\n");
    s.push_str(&md_table(
        &["parameter", "range", "scale", "start", "tuned"],
        &params,
    ));
    s.push_str("\nThe tuned scenario is `tuned.toml` beside this page (`bench run tuned.toml` takes it as it is).\n\n## Training seeds\n\n");
    let mut rows = vec![vec![
        problem.objective.describe(),
        fmt_opt(start.objective),
        fmt_opt(best.objective),
    ]];
    for (i, c) in problem.constraints.iter().enumerate() {
        let v = |e: &Evaluation| {
            let (a, ok) = e.constraints[i];
            format!(
                "{} ({})",
                fmt_value(a),
                if ok { "holds" } else { "violated" }
            )
        };
        rows.push(vec![format!("`{}`", c.text), v(start), v(best)]);
    }
    s.push_str(&md_table(&["", "start", "tuned"], &rows));
    s.push_str(&format!(
        "\n![convergence]({FIG_CONVERGENCE})\n\n## Held-out seeds\n\n{}\n\n",
        verdict_sentence(o, problem.objective.direction)
    ));
    let held = vec![
        vec![
            problem.objective.describe(),
            fmt_opt(h.start.objective),
            fmt_opt(h.tuned.objective),
        ],
        vec![
            "paired ratio tuned / start, mean ± sd".into(),
            String::new(),
            format!("{} ± {}", fmt_sig(h.ratio.mean, 4), fmt_sig(h.ratio.sd, 3)),
        ],
        vec![
            "its 95 % interval".into(),
            String::new(),
            format!(
                "[{}, {}]",
                fmt_sig(h.ratio.ci95_lo, 4),
                fmt_sig(h.ratio.ci95_hi, 4)
            ),
        ],
        vec![
            "paired difference tuned - start, mean [95 % interval]".into(),
            String::new(),
            format!(
                "{} [{}, {}]",
                fmt_value(h.difference.mean),
                fmt_value(h.difference.ci95_lo),
                fmt_value(h.difference.ci95_hi)
            ),
        ],
    ];
    s.push_str(&md_table(&["", "start", "tuned"], &held));
    if let Some(r) = &h.reference {
        let closed = h.gap_closed();
        s.push_str(&format!(
            "\nThe reference (the starting settings with `{}`) on the same held-out seeds: {}. \
             The tuned settings close {} of the gap between the start and the reference.\n",
            h.reference_sets.join(" "),
            fmt_opt(r.objective),
            closed.map_or("none (no gap)".into(), |c| format!(
                "{} %",
                fmt_sig(100.0 * c, 3)
            )),
        ));
    }
    if !problem.constraints.is_empty() {
        s.push_str("\nThe constraints on the held-out seeds:\n\n");
        let mut rows = constraint_rows(problem, "start", &h.start);
        rows.extend(constraint_rows(problem, "tuned", &h.tuned));
        s.push_str(&md_table(
            &["settings", "constraint", "achieved", ""],
            &rows,
        ));
    }
    if let Some(e) = o.trace.evaluations.iter().find_map(|e| e.rejected.as_ref()) {
        s.push_str(&format!("\nA rejected point (the first): {e}.\n"));
    }
    s
}

fn seed_text(seeds: &[u64]) -> String {
    match (seeds.first(), seeds.last()) {
        (Some(a), Some(b)) if seeds.len() as u64 == b - a + 1 => format!("{a}..{b}"),
        _ => seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(","),
    }
}

fn eval_json(problem: &Problem, e: &Evaluation) -> Value {
    let params: serde_json::Map<String, Value> = problem
        .params
        .iter()
        .zip(&e.x)
        .map(|(p, x)| (p.key.clone(), json!(x)))
        .collect();
    json!({
        "params": params,
        "objective": e.objective,
        "cost": if e.cost.is_finite() { json!(e.cost) } else { Value::Null },
        "feasible": e.feasible(),
        "constraints": e.constraints.iter().map(|c| json!({"achieved": c.0, "holds": c.1})).collect::<Vec<_>>(),
        "rejected": e.rejected,
    })
}

fn to_json(problem: &Problem, o: &Outcome, command: &str) -> Value {
    let h = &o.held_out;
    json!({
        "command": command,
        "scenario": problem.file.display().to_string(),
        "objective": problem.objective.describe(),
        "direction": format!("{:?}", problem.objective.direction).to_lowercase(),
        "train_seeds": o.train_seeds,
        "test_seeds": h.seeds,
        "start": eval_json(problem, &o.trace.evaluations[0]),
        "tuned": eval_json(problem, &o.trace.evaluations[o.best]),
        "evaluations": o.trace.evaluations.iter().map(|e| eval_json(problem, e)).collect::<Vec<_>>(),
        "held_out": {
            "start": eval_json(problem, &h.start),
            "tuned": eval_json(problem, &h.tuned),
            "ratio": h.ratio,
            "difference": h.difference,
            "verdict": format!("{:?}", h.verdict(problem.objective.direction)),
            "reference": h.reference.as_ref().map(|r| eval_json(problem, r)),
            "gap_closed": h.gap_closed(),
        },
    })
}

/// The convergence figure's data: each feasible evaluation's objective and the best so far.
#[cfg(feature = "figures")]
fn convergence(problem: &Problem, o: &Outcome) -> Convergence {
    let evals = &o.trace.evaluations;
    let points: Vec<(f64, f64)> = evals
        .iter()
        .enumerate()
        .filter(|(_, e)| e.feasible())
        .filter_map(|(i, e)| e.objective.map(|v| ((i + 1) as f64, v)))
        .collect();
    let mut best = Vec::new();
    let mut so_far: Option<(f64, f64)> = None;
    for (i, e) in evals.iter().enumerate() {
        if e.feasible() && so_far.is_none_or(|b| e.cost < b.1) {
            so_far = e.objective.map(|v| (v, e.cost));
        }
        if let Some((v, _)) = so_far {
            best.push(((i + 1) as f64, v));
        }
    }
    Convergence {
        evaluations: evals.len(),
        objective: problem.objective.describe(),
        points,
        best,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tune::optimise::Trace;
    use crate::tune::HeldOut;
    use qc_analysis::stats::Summary;

    fn evaluation() -> Evaluation {
        Evaluation {
            u: vec![0.5],
            x: vec![1.0],
            objective: Some(1.0),
            constraints: Vec::new(),
            cost: 1.0,
            rejected: None,
            runs: Vec::new(),
        }
    }

    fn outcome(ratios: &[f64]) -> Outcome {
        Outcome {
            trace: Trace {
                evaluations: vec![evaluation()],
                repeats: 0,
            },
            best: 0,
            start_u: vec![0.5],
            train_seeds: vec![1],
            held_out: HeldOut {
                seeds: (0..ratios.len() as u64).collect(),
                start: evaluation(),
                tuned: evaluation(),
                ratio: Summary::of(ratios),
                difference: Summary::of(ratios),
                reference: None,
                reference_sets: Vec::new(),
            },
        }
    }

    /// Issue 35: one held-out seed gives no interval; the verdict said `interval [n/a, n/a]
    /// contains 1`.
    #[test]
    fn one_held_out_seed_gives_no_verdict_on_an_interval() {
        let s = verdict_sentence(&outcome(&[0.9]), Direction::Minimize);
        assert!(s.starts_with("The gain cannot be judged"), "{s}");
        assert!(!s.contains("n/a") && !s.contains("contains 1"), "{s}");
        let s = verdict_sentence(&outcome(&[0.8, 0.81, 0.79]), Direction::Minimize);
        assert!(s.starts_with("The gain holds"), "{s}");
    }
}
