//! `bench compare A.mcap B.mcap`: two runs' metrics side by side, and the first tick where
//! their physics differ.

use crate::common::*;
use crate::error::CliError;
use clap::Args;
use serde_json::{json, Map, Value};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct CompareArgs {
    pub a: PathBuf,
    pub b: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub fn execute(a: &CompareArgs) -> Result<(), CliError> {
    let la = qc_analysis::log_analysis::score_log(&a.a)?;
    let lb = qc_analysis::log_analysis::score_log(&a.b)?;
    let (ra, sa, ma) = (&la.run, &la.scn, &la.metrics);
    let (rb, sb, mb) = (&lb.run, &lb.scn, &lb.metrics);
    let (ja, jb) = (metrics_json(ma), metrics_json(mb));
    let first = qc_analysis::replay::first_difference(&ra.records, &rb.records);
    let mut rows = Vec::new();
    let mut diffs = Map::new();
    for (k, va) in &ja {
        let vb = jb.get(k).cloned().unwrap_or(Value::Null);
        let d = match (va.as_f64(), vb.as_f64()) {
            (Some(x), Some(y)) => json!(y - x),
            _ => Value::Null,
        };
        rows.push((
            k.clone(),
            value_str(va),
            value_str(&vb),
            if d.is_null() {
                String::new()
            } else {
                value_str(&d)
            },
        ));
        diffs.insert(k.clone(), d);
    }
    let first_json = first
        .as_ref()
        .map(|(k, f)| json!({"tick": k, "field": f}))
        .unwrap_or(Value::Null);
    if a.json {
        println!(
            "{}",
            json!({"a": {"log": a.a.display().to_string(), "scenario": sa.name, "metrics": ja, "complete": la.incomplete.is_none()},
                   "b": {"log": a.b.display().to_string(), "scenario": sb.name, "metrics": jb, "complete": lb.incomplete.is_none()},
                   "difference_b_minus_a": diffs, "first_physics_difference": first_json})
        );
    } else {
        let w = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
        println!(
            "{:<w$}  {:>16}  {:>16}  {:>14}",
            "metric", "A", "B", "B - A"
        );
        for (k, x, y, d) in &rows {
            println!("{k:<w$}  {x:>16}  {y:>16}  {d:>14}");
        }
        match &first {
            None => println!(
                "physics: identical, bit for bit ({} ticks)",
                ra.records.len()
            ),
            Some((k, f)) => println!("physics: first difference at tick {k}, {f}"),
        }
    }
    // As `bench replay`: runs whose physics differ are a finding, exit 1.
    match &first {
        None => Ok(()),
        Some((k, f)) => Err(CliError::run(format!(
            "the physics of {} and {} differ (first at tick {k}, {f})",
            a.a.display(),
            a.b.display()
        ))),
    }
}
