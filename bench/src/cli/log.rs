//! The verbs on a run's log: `bench score`, `bench compare`, `bench replay`, `bench info`, and
//! `bench log-bench`, the log's benchmark.

use super::common::*;
use crate::error::CliError;
use clap::Args;
use qc_stages::score::{score, RunMetrics};
use serde_json::{json, Map, Value};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ScoreArgs {
    /// A run's log.
    pub log: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Accept the score of an incomplete run (a run that ended in an error, a truncated log):
    /// exit 0 with the metrics of the ticks the log holds, marked `"complete": false`.
    #[arg(long)]
    pub partial: bool,
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// A run's log.
    pub log: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct CompareArgs {
    pub a: PathBuf,
    pub b: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// A run's log.
    pub log: PathBuf,
    /// The stages to re-run, comma-separated: plant, sensor, estimator, controller.
    #[arg(long, default_value = "estimator,controller")]
    pub stages: String,
    /// Change the re-run stages (another controller, other gains, other estimator noise), by
    /// the dotted scenario path, repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Where to write the new log (with --set; default: a folder beside the log).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct LogBenchArgs {
    /// Ticks of the synthetic run (600,000 = 600 s at 1 kHz).
    #[arg(long, default_value_t = 600_000)]
    pub ticks: u64,
    /// Folder for the file (the file is removed afterwards); default: a private temporary
    /// folder, removed afterwards.
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// The Python that times `qcbench.log.read` on the same file (and pandas on its Parquet
    /// export); "none" to skip. A Python without qcbench.log is reported, not an error,
    /// unless given here.
    #[arg(long, value_name = "PYTHON")]
    pub python: Option<String>,
}

pub fn print_metrics(title: &str, m: &RunMetrics, json_out: bool, extra: &[(&str, Value)]) {
    let mut obj = metrics_json(m);
    if json_out {
        for (k, v) in extra {
            obj.insert((*k).to_string(), v.clone());
        }
        println!("{}", Value::Object(obj));
    } else {
        let rows: Vec<(String, String)> =
            obj.iter().map(|(k, v)| (k.clone(), value_str(v))).collect();
        print_metrics_table(title, &rows);
    }
}

pub fn execute_score(a: &ScoreArgs) -> Result<(), CliError> {
    let s = crate::log_analysis::score_log(&a.log)?;
    let (run, scn) = (&s.run, &s.scn);
    let mut extra = vec![
        ("scenario", json!(scn.name)),
        ("seed", json!(scn.seed)),
        ("mode", json!(run.meta.mode)),
        ("log", json!(a.log.display().to_string())),
        ("truncated", json!(run.truncated)),
        ("complete", json!(s.incomplete.is_none())),
    ];
    if let Some(why) = &s.incomplete {
        extra.push(("error", json!(why)));
    }
    let title = match &s.incomplete {
        None => format!("{} (scored from {})", scn.name, a.log.display()),
        Some(_) => format!(
            "{} (scored from {}: INCOMPLETE, {} ticks)",
            scn.name,
            a.log.display(),
            run.records.len()
        ),
    };
    print_metrics(&title, &s.metrics, a.json, &extra);
    incomplete_verdict(
        &a.log,
        s.incomplete.as_deref(),
        run.records.len(),
        a.partial,
    )
}

/// A score of an incomplete run is an error (exit 1) unless `--partial` accepts it.
pub fn incomplete_verdict(
    log: &std::path::Path,
    incomplete: Option<&str>,
    ticks: usize,
    partial: bool,
) -> Result<(), CliError> {
    match incomplete {
        Some(why) if !partial => Err(CliError::run(format!(
            "{}: not a complete run ({why}): the metrics above are of its {ticks} ticks only (--partial accepts them)",
            log.display()
        ))),
        _ => Ok(()),
    }
}

pub fn execute_compare(a: &CompareArgs) -> Result<(), CliError> {
    let la = crate::log_analysis::score_log(&a.a)?;
    let lb = crate::log_analysis::score_log(&a.b)?;
    let (ra, sa, ma) = (&la.run, &la.scn, &la.metrics);
    let (rb, sb, mb) = (&lb.run, &lb.scn, &lb.metrics);
    let (ja, jb) = (metrics_json(ma), metrics_json(mb));
    let first = crate::log_analysis::first_difference(&ra.records, &rb.records);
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

pub fn execute_replay(a: &ReplayArgs) -> Result<(), CliError> {
    use crate::log_analysis::{
        first_difference, logged_scenario, output_comparison, read_physics, replay, StageSet,
    };
    let stages = StageSet::parse(&a.stages).map_err(CliError::input)?;
    let run = read_physics(&a.log).map_err(CliError::input)?;
    let scn = logged_scenario(&run, &a.log, &a.sets).map_err(CliError::input)?;
    let new = replay(&run.records, &scn, stages);
    if a.sets.is_empty() {
        let first = first_difference(&run.records, &new);
        let ok = first.is_none();
        if a.json {
            println!(
                "{}",
                json!({"log": a.log.display().to_string(), "stages": a.stages, "ticks": new.len(), "identical": ok,
                       "first_difference": first.as_ref().map(|(k, f)| json!({"tick": k, "field": f}))})
            );
        } else if ok {
            println!(
                "replay of {} on {}: every output equals the logged one, bit for bit ({} ticks)",
                a.stages,
                a.log.display(),
                new.len()
            );
        } else if let Some((k, f)) = &first {
            println!(
                "replay of {} on {}: first difference at tick {k}, {f}",
                a.stages,
                a.log.display()
            );
        }
        return if ok {
            Ok(())
        } else {
            Err(CliError::run("the replay differs from the log"))
        };
    }
    // With changes: a new log and a side-by-side comparison of the outputs.
    let dir = a.out.clone().unwrap_or_else(|| {
        a.log.with_extension("").with_file_name(format!(
            "{}-replay",
            a.log
                .parent()
                .and_then(|p| p.file_name())
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "run".into())
        ))
    });
    std::fs::create_dir_all(&dir)
        .map_err(|e| CliError::run(format!("{}: cannot create: {e}", dir.display())))?;
    let path = dir.join("run.mcap");
    let resolved = scn.to_toml_string();
    let meta = crate::session::run_meta(
        &scn,
        &run.meta.scenario_given,
        &resolved,
        &format!("replay of {} ({}), open loop", a.log.display(), a.stages),
    );
    let rec = crate::mcap_log::Recorder::start(&path, &meta, crate::session::RECORDER_CAPACITY)
        .map_err(|e| CliError::run(e.to_string()))?;
    let tx = rec.sender();
    for r in &new {
        let t = r.k * scn.tau_ns();
        tx.send_tick(r, [t; 4])
            .map_err(|e| CliError::run(e.to_string()))?;
    }
    drop(tx);
    let non_finite = |e: qc_stages::score::NonFiniteSignal| CliError::run(e.to_string());
    let m_new = score(&new, scn.plant.ds0(), &scn.plant.car()).map_err(non_finite)?;
    let m_old = score(&run.records, scn.plant.ds0(), &scn.plant.car()).map_err(non_finite)?;
    let cmp = output_comparison(&run.records, &new, stages);
    rec.finish(
        &json!({"metrics": m_new, "replay_of": a.log.display().to_string(), "outputs": cmp}),
    )
    .map_err(|e| CliError::run(e.to_string()))?;
    if a.json {
        println!(
            "{}",
            json!({"log": path.display().to_string(), "stages": a.stages, "sets": a.sets, "outputs": cmp,
                   "metrics_logged": metrics_json(&m_old), "metrics_replayed": metrics_json(&m_new), "open_loop": true})
        );
    } else {
        println!("open-loop replay of {} with {:?} on {} (the plant sees the logged forces, not the new ones)", a.stages, a.sets, a.log.display());
        println!(
            "{:<12}  {:>14}  {:>14}  {:>14}",
            "output", "logged RMS", "replayed RMS", "max |diff|"
        );
        if let Value::Object(o) = &cmp {
            for (k, v) in o {
                println!(
                    "{k:<12}  {:>14.6}  {:>14.6}  {:>14.6}",
                    v["logged_rms"].as_f64().unwrap_or(f64::NAN),
                    v["replayed_rms"].as_f64().unwrap_or(f64::NAN),
                    v["max_abs_diff"].as_f64().unwrap_or(f64::NAN)
                );
            }
        }
        println!("new log: {}", path.display());
    }
    Ok(())
}

/// `bench info RUN.mcap`: the MCAP summary of a log.
pub fn execute_info(a: &InfoArgs) -> Result<(), CliError> {
    let s = crate::mcap_log::summary_counts(&a.log).map_err(|e| CliError::input(e.to_string()))?;
    if a.json {
        let v = serde_json::to_value(&s).map_err(|e| CliError::run(e.to_string()))?;
        println!("{v}");
    } else {
        print!("{s}");
    }
    Ok(())
}

/// `bench log-bench`: write and read a synthetic log, print the size and the times.
pub fn execute_log_bench(a: &LogBenchArgs) -> Result<(), CliError> {
    let temporary;
    let dir = match &a.dir {
        Some(d) => d.as_path(),
        None => {
            temporary = crate::private_tmp::dir("qcbench-log-bench-").map_err(CliError::run)?;
            temporary.path()
        }
    };
    let f = crate::mcap_log::bench_log(a.ticks, dir).map_err(|e| CliError::run(e.to_string()))?;
    println!("{f}");
    if a.python.as_deref() == Some("none") {
        return Ok(());
    }
    let python = a.python.as_deref().unwrap_or("python3");
    let scratch = dir.join("mcap-bench-parquet");
    let r = crate::export::python_reader_bench(&f.path, &scratch, python, f.read_s, f.read_cpu_s);
    let _ = std::fs::remove_dir_all(&scratch);
    match r {
        Ok(r) => println!("{r}"),
        Err(e) if a.python.is_none() => println!("  python reader: not measured: {e}"),
        Err(e) => return Err(CliError::run(e)),
    }
    Ok(())
}
