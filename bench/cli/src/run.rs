//! `bench run`: one scenario, across the four stage processes or in process (one seed or many).

use crate::common::*;
use crate::error::CliError;
use crate::ring::{PaceArg, RingArgs};
use clap::Args;
use qc_analysis::scenario_file;
use qc_log::DEFAULT_THRESHOLD_US;
use qc_scenario::Scenario;
use qc_session::{check_live_addr, default_out_dir, LiveSpec, RunDir, RunReport, Scored, Session};
use serde_json::{json, Map, Value};
use std::path::PathBuf;

#[derive(Args, Debug)]
#[command(mut_arg("fifo", |a| a.conflicts_with("in_process")))]
pub struct RunArgs {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// Run the four stages in this process (no IPC). Default: four stage processes over iceoryx2.
    #[arg(long)]
    pub in_process: bool,
    /// Multi-process pacing: `max` (lockstep, as fast as possible) or `realtime` (1 kHz
    /// wall-clock deadlines on CLOCK_MONOTONIC).
    #[arg(long, value_enum, default_value_t = PaceArg::Max, conflicts_with = "in_process")]
    pub pace: PaceArg,
    #[command(flatten)]
    pub ring: RingArgs,
    /// Override the scenario's seed (0..=2^63-1: a scenario file's integers are TOML's, 64-bit
    /// signed).
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=i64::MAX as u64))]
    pub seed: Option<u64>,
    /// Run seeds 1..=N and print the mean and standard deviation of each metric.
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Override a scenario key by its dotted path, e.g. --set road.class=C (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Write the run's log to DIR/run.mcap (default: runs/NAME-seedS-DATE-TIME/; not with --seeds).
    #[arg(long, value_name = "DIR", conflicts_with = "seeds")]
    pub out: Option<PathBuf>,
    /// Do not write a log.
    #[arg(long, conflicts_with = "out")]
    pub no_record: bool,
    /// Serve the run live over the Foxglove WebSocket protocol on ADDR (default
    /// 127.0.0.1:8765; port 0 picks a free port, printed): every channel of the log, for
    /// Foxglove or Lichtblick. Multi-process runs only.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = qc_log::handover::DEFAULT_LIVE_ADDR)]
    pub live: Option<String>,
    /// With --live: wait until a viewer has subscribed before the run starts.
    #[arg(long, requires = "live")]
    pub live_wait: bool,
    /// A standard background load for the run (multi-process), repeatable: `cpu`, `mem` or
    /// `io`, each `:N` workers (see `bench latency --load`).
    #[arg(long = "load", value_name = "KIND[:N]")]
    pub load: Vec<String>,
    /// Attribute every tick whose deadline -> command at the plant exceeds this (µs), besides
    /// the missed deadlines.
    #[arg(long, default_value_t = DEFAULT_THRESHOLD_US)]
    pub threshold_us: u64,
}

pub fn execute(a: &RunArgs) -> Result<(), CliError> {
    let mut sets = a.sets.clone();
    if let Some(seed) = a.seed {
        sets.push(format!("seed={seed}"));
    }
    let loaded = scenario_file::load(&a.scenario, &sets)?;
    let loads = parse_loads(&a.load)?;
    if a.in_process && !loads.is_empty() {
        return Err(CliError::input(
            "--load runs beside the stage processes: drop --in-process",
        ));
    }
    if a.in_process {
        no_fault_in_process(&loaded.scenario, &loaded.origin, "run without --in-process")?;
        if a.live.is_some() {
            return Err(CliError::input(
                "--live serves a multi-process run as it goes: drop --in-process (or play its log: bench play RUN.mcap)",
            ));
        }
    } else {
        a.ring.check()?;
        needs_fmu(&loaded.scenario)?;
    }
    if let Some(addr) = &a.live {
        if !cfg!(feature = "live") {
            return Err(CliError::not_built("--live", "live"));
        }
        check_live_addr(addr).map_err(|e| CliError::input(e.to_string()))?;
    }
    if let Some(n) = a.seeds {
        if !a.in_process {
            return Err(CliError::input("--seeds runs in process: add --in-process"));
        }
        if n == 0 {
            return Err(CliError::input("--seeds: must be at least 1"));
        }
        return run_seeds(&loaded.scenario, n, a.json);
    }
    let mode = run_mode(a);
    let dir = if a.no_record {
        None
    } else {
        let out = a
            .out
            .clone()
            .unwrap_or_else(|| default_out_dir(&loaded.scenario));
        Some(RunDir::kept(&out)?)
    };
    let report = session(a, &loaded, loads, &mode, dir.as_ref())
        .run_scored(a.threshold_us)
        .map_err(|e| CliError::run(e.to_string()))?;
    print_run(&report, &loaded.scenario, &mode, a.json);
    Ok(())
}

/// The run's mode, as the log and the printout state it.
fn run_mode(a: &RunArgs) -> String {
    if a.in_process {
        return "in-process".to_string();
    }
    format!(
        "multi-process, pace {}, cpus {:?}{}",
        qc_session::orchestrator::Pace::from(a.pace).name(),
        a.ring.cpus(),
        if a.ring.fifo { ", fifo" } else { "" }
    )
}

/// The session of one run: in process or across the stage processes, recorded in `dir`
/// (none: not recorded), served live and loaded as the flags say.
fn session<'a>(
    a: &RunArgs,
    loaded: &'a scenario_file::Loaded,
    loads: Vec<qc_session::load::LoadSpec>,
    mode: &str,
    dir: Option<&'a RunDir>,
) -> Session<'a> {
    let mut s = if a.in_process {
        Session::in_process(&loaded.scenario, &loaded.resolved)
    } else {
        Session::ring(
            &loaded.scenario,
            &loaded.resolved,
            a.ring.options(a.pace.into()),
        )
        .load(loads)
    };
    s = s.given(&loaded.given).mode(mode);
    if let Some(addr) = &a.live {
        s = s.live(LiveSpec::Serve {
            addr: addr.clone(),
            wait: a.live_wait,
        });
    }
    match dir {
        Some(d) => s.in_dir(d).record("run.mcap"),
        None => s,
    }
}

/// A scenario that puts an FMU in a stage's place needs the FMU stage, which a bench built
/// without the `fmu` feature does not have.
fn needs_fmu(scn: &Scenario) -> Result<(), CliError> {
    let fmu = qc_stages::StageName::ALL
        .iter()
        .any(|&r| scn.stages.get(r).and_then(|c| c.fmu()).is_some());
    if fmu && !cfg!(feature = "fmu") {
        return Err(CliError::not_built("a scenario with an FMU stage", "fmu"));
    }
    Ok(())
}

/// `--seeds N` (in process): seeds 1..=N on all cores, each metric's mean and sd.
fn run_seeds(scn: &Scenario, n: u64, json: bool) -> Result<(), CliError> {
    let jobs: Vec<(Scenario, u64)> = (1..=n).map(|seed| (scn.clone(), seed)).collect();
    let metrics =
        qc_analysis::seeds::metrics_over_seeds(&jobs).map_err(|e| CliError::run(e.to_string()))?;
    let runs: Vec<Map<String, Value>> = metrics.iter().map(metrics_json).collect();
    let (mean, std) = aggregate(&runs);
    if json {
        let runs: Vec<Value> = runs
            .into_iter()
            .zip(1..)
            .map(|(mut r, s): (Map<String, Value>, u64)| {
                r.insert("seed".into(), json!(s));
                Value::Object(r)
            })
            .collect();
        println!(
            "{}",
            json!({"scenario": scn.name, "seeds": n, "mean": mean, "std": std, "runs": runs})
        );
        return Ok(());
    }
    let rows: Vec<(String, String)> = mean
        .iter()
        .map(|(k, v)| {
            (
                k.clone(),
                format!("{} ± {}", value_str(v), value_str(&std[k])),
            )
        })
        .collect();
    print_metrics_table(
        &format!("{} (in-process, seeds 1..={n}): mean ± sd", scn.name),
        &rows,
    );
    let stops: Vec<String> = metrics.iter().filter_map(|m| m.ds0_stop.clone()).collect();
    if !stops.is_empty() {
        let count = |s: &str| stops.iter().filter(|x| x.as_str() == s).count();
        println!(
            "  ds0 phase ended by: rule {}, max_time {}, rejected {} (of {n})",
            count("rule"),
            count("max_time"),
            count("rejected")
        );
    }
    Ok(())
}

/// Prints a run's metrics (and timing, and log), as a table or as one JSON object.
fn print_run(report: &RunReport<Scored>, scn: &Scenario, mode: &str, json: bool) {
    let done = &report.value;
    let log = report.closed.log.as_ref().map(|(p, _)| p);
    let mut obj = metrics_json(&done.metrics);
    if json {
        obj.insert("scenario".into(), json!(scn.name));
        obj.insert("seed".into(), json!(scn.seed));
        obj.insert("mode".into(), json!(mode));
        if let Some(t) = done
            .timing
            .as_ref()
            .and_then(|t| serde_json::to_value(t).ok())
        {
            obj.insert("timing".into(), t);
        }
        if let Some(at) = &done.attribution {
            obj.insert("attribution".into(), json!(at.to_summary()));
        }
        if let Some(l) = &done.load {
            obj.insert("load".into(), json!(l));
        }
        if let Some(p) = log {
            obj.insert("log".into(), json!(p.display().to_string()));
        }
        if let Some(l) = report
            .closed
            .live
            .as_ref()
            .and_then(|l| serde_json::to_value(l).ok())
        {
            obj.insert("live".into(), l);
        }
        println!("{}", Value::Object(obj));
        return;
    }
    let rows: Vec<(String, String)> = obj.iter().map(|(k, v)| (k.clone(), value_str(v))).collect();
    print_metrics_table(&format!("{} ({mode}, seed {})", scn.name, scn.seed), &rows);
    if let Some(t) = &done.timing {
        println!("timing:\n{}", t.table());
    }
    if let Some(at) = &done.attribution {
        println!(
            "missed deadlines per cause: {}; ticks over {} us per cause: {}",
            at.summary(true),
            at.threshold_ns / 1000,
            at.summary(false)
        );
    }
    if let Some(l) = &done.load {
        println!("load: {} ({})", l.text, l.placement);
    }
    if let Some(p) = log {
        println!("log: {}", p.display());
    }
}

/// Mean and sample standard deviation of every numeric key over the runs.
pub fn aggregate(runs: &[Map<String, Value>]) -> (Map<String, Value>, Map<String, Value>) {
    let mut mean = Map::new();
    let mut std = Map::new();
    if let Some(first) = runs.first() {
        for (k, v) in first {
            if !v.is_number() {
                continue;
            }
            let xs: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.get(k).and_then(Value::as_f64))
                .collect();
            let s = qc_analysis::stats::Summary::of(&xs);
            mean.insert(k.clone(), json!(s.mean));
            std.insert(k.clone(), json!(s.sd));
        }
    }
    (mean, std)
}
