//! The `bench` command line.

use crate::parallel::parallel_map;
use crate::scenario_file;
use clap::{Args, Parser, Subcommand};
use qc_scenario::run_in_process;
use qc_scenario::{IosmcCfg, Scenario};
use qc_stages::design::{design_osmc, iosmc_closed_loop_eigenvalues, DEFAULT_DELTA};
use qc_stages::params::{CarParams, DS0_UNLOADED};
use qc_stages::score::{score, RunMetrics};
use serde_json::{json, Map, Value};
use std::path::PathBuf;
use std::process::ExitCode;

/// An error for the user: one line, and the exit code (2: bad input; 1: a run that failed).
#[derive(Debug)]
pub struct CliError {
    pub code: u8,
    pub msg: String,
}

impl CliError {
    pub fn input(msg: impl Into<String>) -> Self {
        CliError {
            code: 2,
            msg: msg.into(),
        }
    }
    pub fn run(msg: impl Into<String>) -> Self {
        CliError {
            code: 1,
            msg: msg.into(),
        }
    }
}

impl From<qc_scenario::ScenarioError> for CliError {
    fn from(e: qc_scenario::ScenarioError) -> Self {
        CliError::input(e.to_string())
    }
}

#[derive(Parser, Debug)]
#[command(name = "bench", version, about = "qcbench: a HIL-style test bench for active-suspension controllers", long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub cmd: Cmd,
}

#[derive(Subcommand, Debug)]
pub enum Cmd {
    /// Design the OSMC sliding surface for a load and print C, the sliding-motion eigenvalues,
    /// the CARE residual, the open-loop eigenvalues and the controllability rank.
    Design(DesignArgs),
    /// Run a scenario and print its metrics.
    Run(RunArgs),
    /// Run every scenario of the folders (all sweep cases and seeds), check the bands and the
    /// committed baseline, print one table, write reports/regress.md and reports/regress.json.
    /// Exits with 1 if any check fails.
    Regress(RegressArgs),
    /// Write a Markdown report with SVG figures for a scenario (run in process, with its
    /// passive twin on the same seed when the scenario has a controller) or a run's MCAP log.
    Report(ReportArgs),
    /// Recompute the metrics of a run from its MCAP log alone (identical to what the run printed).
    Score(ScoreArgs),
    /// Re-run stages on a log's recorded inputs. OPEN LOOP: the stages see the logged inputs
    /// (measurements, applied forces); the plant is not re-simulated unless named, and then it
    /// is driven by the logged commands. Without --set, checks that every re-computed output
    /// equals the logged one bit for bit (or names the first tick and field that differs);
    /// with --set, writes a new log of what the changed stages would have output on the same
    /// inputs and compares their outputs with the logged ones.
    Replay(ReplayArgs),
    /// Compare two runs' logs: metrics side by side with differences, and the first tick where
    /// their physics differ.
    Compare(CompareArgs),
    /// Print the MCAP summary of a log (channels, message counts, size) from its summary section.
    Info(ScoreArgs),
    /// Latency and jitter benchmark: the real stages and, in the same invocation, the baseline
    /// (the identical ring of processes and channels with empty stages: iceoryx2's transport and
    /// wake-ups alone), in alternating rounds; prints loop, per-hop and release-jitter
    /// percentiles side by side with the ratio bench/baseline, and writes reports/latency.md
    /// with a histogram.
    Latency(LatencyArgs),
    /// Benchmark the log: write a synthetic run of N ticks, read it back (as `bench score`
    /// does: physics only) and fully, and print the size and the times.
    LogBench(LogBenchArgs),
    /// The thesis's chapter 7, reproduced or refuted: run the study's scenarios in process and
    /// write reports/thesis/README.md (every claim: thesis, bench mean ± sd and 95 % CI over
    /// the seeds, verdict, why) with its SVG figures.
    Study(crate::study::StudyArgs),
    /// Run one stage process of a run (started by `bench run`, not by hand): the bench starts
    /// each built-in stage from its own executable, so a copied or installed `bench` is all it
    /// needs.
    #[command(hide = true)]
    Stage(StageCmd),
}

#[derive(Args, Debug)]
pub struct StageCmd {
    /// plant, sensor, estimator or controller.
    #[arg(value_parser = clap::value_parser!(StageNameArg))]
    pub role: StageNameArg,
    #[command(flatten)]
    pub args: qc_runtime::StageArgs,
}

/// A stage name on the command line (parsed by `StageName`'s `FromStr`).
#[derive(Debug, Clone, Copy)]
pub struct StageNameArg(pub qc_stages::StageName);

impl std::str::FromStr for StageNameArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        s.parse().map(StageNameArg)
    }
}

#[derive(Args, Debug)]
pub struct LatencyArgs {
    /// The bench ring's workload.
    #[arg(default_value = "scenarios/latency.toml")]
    pub scenario: PathBuf,
    /// A second workload, run as a third ring in every round (e.g. a Python controller).
    #[arg(long, value_name = "SCENARIO")]
    pub vs: Option<PathBuf>,
    /// Seconds of ticks per ring (split over the rounds).
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// Rounds: the rings alternate (ABBA) so that a change of the machine's load falls on both.
    #[arg(long, default_value_t = 6)]
    pub rounds: u32,
    /// `realtime` (1 kHz deadlines) or `max` (lockstep, as fast as possible).
    #[arg(long, default_value = "realtime", value_parser = ["max", "realtime"])]
    pub pace: String,
    /// CPUs of the ring, round robin in ring order (bench, plant, sensor, estimator,
    /// controller): `0` puts the whole ring on cpu0 (the floor on a 2-vCPU VM), `0,1`
    /// alternates, `none` leaves it unpinned. The recorder thread goes to the other CPUs.
    #[arg(long, default_value = "0")]
    pub cpus: String,
    /// SCHED_FIFO (priority 40) for the ring, with memory locked; refused without privileges
    /// (a warning, and the run goes on with normal scheduling).
    #[arg(long)]
    pub fifo: bool,
    /// Realtime pacing: sleep until this many microseconds before each deadline, then spin
    /// (costs up to that much CPU per tick on the bench's core; 0: sleep only).
    #[arg(long, default_value_t = 200)]
    pub spin_us: u64,
    /// Keep the ring's CPUs from halting between ticks: a SCHED_IDLE spinner per ring CPU (it
    /// yields to everything; the CPU shows 100 % busy). Needs pinned CPUs.
    #[arg(long)]
    pub idle_spin: bool,
    /// The bench ring streams every tick to an MCAP log (`on`, as `bench run` does), does not
    /// (`off`), or runs both ways (`both`: shows what recording costs).
    #[arg(long, default_value = "on", value_parser = ["on", "off", "both"])]
    pub recorder: String,
    /// A ring that gives no command within this time of a release fails the benchmark.
    #[arg(long, default_value_t = 1000)]
    pub watchdog_ms: u64,
    /// Override a key of the workload scenario, repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Keep the recorded rounds' logs in DIR (default: a temporary folder, removed).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Where to write the Markdown report (its histogram goes beside it as <stem>_loop.svg).
    #[arg(long, default_value = "reports/latency.md")]
    pub report: PathBuf,
    /// Do not write the report.
    #[arg(long, conflicts_with = "report")]
    pub no_report: bool,
    /// Also replace the latency block of this README (between `<!-- latency:begin -->` and
    /// `<!-- latency:end -->`).
    #[arg(long)]
    pub readme: Option<PathBuf>,
    /// Print one JSON object {"bench": {...}, "baseline": {...}, "ratio": {...}, ...}.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct LogBenchArgs {
    /// Ticks of the synthetic run (600,000 = 600 s at 1 kHz).
    #[arg(long, default_value_t = 600_000)]
    pub ticks: u64,
    /// Folder for the file (removed afterwards).
    #[arg(long, default_value = "/tmp")]
    pub dir: PathBuf,
}

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// A scenario file (.toml) or a run's log (.mcap).
    pub target: PathBuf,
    /// Output folder (default: reports/NAME for a scenario, LOGDIR/report for a log).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a scenario key (scenario targets only: a log is reported as recorded), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Also replace the results block of this README (between the
    /// `<!-- results:begin -->` and `<!-- results:end -->` markers).
    #[arg(long)]
    pub readme: Option<PathBuf>,
    /// Scenario targets: run seeds 1..=N (with the passive twin, paired by seed) and report
    /// each metric as mean ± sd with the paired ratio and its 95 % interval; the figures show
    /// the median seed (of the paired a_w ratio).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(2..=10_000))]
    pub seeds: Option<u64>,
}

#[derive(Args, Debug)]
pub struct RegressArgs {
    /// Scenario folders or files (default: scenarios/).
    pub paths: Vec<PathBuf>,
    /// Run the stages in this process (the default, and the only mode for now; fault cases
    /// always run across the stage processes).
    #[arg(long)]
    pub in_process: bool,
    /// Override a key in every scenario (e.g. --set duration=2), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Where the reports and the baseline live.
    #[arg(long, default_value = "reports")]
    pub reports: PathBuf,
    /// The baseline file (default: REPORTS/baseline.json).
    #[arg(long)]
    pub baseline: Option<PathBuf>,
    /// Rewrite the baseline from this run (on purpose: review the diff before committing).
    #[arg(long)]
    pub update_baseline: bool,
    /// Print the JSON summary instead of the table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct DesignArgs {
    /// Static deflection d_s0 in m (the sprung mass is ms(d_s0) = -(k1s d + k2s d^3)/g).
    #[arg(long, default_value_t = DS0_UNLOADED, allow_hyphen_values = true)]
    pub ds0: f64,
    /// Weights d1,d2,d3 of Q = diag(d1, d2, 0, d3).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "D1,D2,D3",
        allow_hyphen_values = true
    )]
    pub delta: Option<Vec<f64>>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct RunArgs {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// Run the four stages in this process (no IPC). Default: four stage processes over iceoryx2.
    #[arg(long)]
    pub in_process: bool,
    /// Multi-process pacing: `max` (lockstep, as fast as possible) or `realtime` (1 kHz
    /// wall-clock deadlines on CLOCK_MONOTONIC).
    #[arg(long, default_value = "max", value_parser = ["max", "realtime"])]
    pub pace: String,
    /// CPUs for the processes, round robin in ring order (bench, plant, sensor, estimator,
    /// controller): `0` puts the ring on cpu0, `0,1` alternates. Default: unpinned.
    #[arg(long, value_delimiter = ',')]
    pub cpus: Vec<usize>,
    /// SCHED_FIFO for the bench and the stages where permitted (a warning otherwise).
    #[arg(long)]
    pub fifo: bool,
    /// Realtime pacing: sleep until this many microseconds before each deadline, then spin.
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// Keep the ring's CPUs (--cpus) from halting between ticks: a SCHED_IDLE spinner per CPU.
    #[arg(long, requires = "cpus")]
    pub idle_spin: bool,
    /// A stage that gives no command within this time of a release fails the run.
    #[arg(long, default_value_t = 1000)]
    pub watchdog_ms: u64,
    /// Override the scenario's seed.
    #[arg(long)]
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
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Do not write a log.
    #[arg(long, conflicts_with = "out")]
    pub no_record: bool,
}

#[derive(Args, Debug)]
pub struct ScoreArgs {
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

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let res = match cli.cmd {
        Cmd::Stage(s) => {
            let code = qc_runtime::run_stage(s.role.0, &s.args);
            return ExitCode::from(u8::try_from(code).unwrap_or(1));
        }
        Cmd::Design(a) => cmd_design(&a),
        Cmd::Run(a) => cmd_run(&a),
        Cmd::Regress(a) => cmd_regress(&a),
        Cmd::Report(a) => cmd_report(&a),
        Cmd::Score(a) => cmd_score(&a),
        Cmd::Replay(a) => cmd_replay(&a),
        Cmd::Compare(a) => cmd_compare(&a),
        Cmd::Latency(a) => cmd_latency(&a),
        Cmd::Study(a) => crate::study::execute(&a),
        Cmd::LogBench(a) => crate::mcap_log::bench_log(a.ticks, &a.dir)
            .map(|f| print!("{f}"))
            .map_err(|e| CliError::run(e.to_string())),
        Cmd::Info(a) => crate::mcap_log::summary_counts(&a.log)
            .map(|s| print!("{s}"))
            .map_err(|e| CliError::input(e.to_string())),
    };
    match res {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench: error: {}", e.msg);
            ExitCode::from(e.code)
        }
    }
}

fn fmt_eigs(e: &[[f64; 2]]) -> String {
    e.iter()
        .map(|[re, im]| {
            if *im == 0.0 {
                format!("{re:.4}")
            } else {
                format!("{re:.4}{:+.4}i", im)
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn cmd_design(a: &DesignArgs) -> Result<(), CliError> {
    let car = CarParams::default();
    let delta = match &a.delta {
        Some(d) if d.len() == 3 => [d[0], d[1], d[2]],
        Some(d) => {
            return Err(CliError::input(format!(
                "--delta: expected 3 values, got {}",
                d.len()
            )))
        }
        None => DEFAULT_DELTA,
    };
    if !(a.ds0.is_finite() && a.ds0 < 0.0 && car.ms(a.ds0) > 0.0) {
        return Err(CliError::input(format!(
            "--ds0: must be a static deflection < 0 (got {})",
            a.ds0
        )));
    }
    let ms = car.ms(a.ds0);
    let d = design_osmc(&car, ms, delta)
        .map_err(|e| CliError::input(format!("design for ds0 = {}: {e}", a.ds0)))?;
    let io = IosmcCfg::default();
    let iosmc = iosmc_closed_loop_eigenvalues(&car, ms, io.g, io.a, io.b);
    if a.json {
        let v = json!({
            "ds0": a.ds0, "ms": ms, "delta": delta, "C": d.c, "S0": d.s0, "P": d.p,
            "sliding_eigenvalues": d.sliding_eigenvalues, "care_residual": d.care_residual,
            "open_loop_eigenvalues": d.open_loop_eigenvalues,
            "controllability_rank": d.controllability_rank, "CB": d.cb, "E": d.e,
            "iosmc_closed_loop_eigenvalues": iosmc,
        });
        println!("{v}");
    } else {
        println!(
            "OSMC design for ds0 = {} m (ms = {:.3} kg), delta = {:?}",
            a.ds0, ms, delta
        );
        println!(
            "  sliding surface C     = [{:.6}, {:.6}, {:.6}, {:.6}]",
            d.c[0], d.c[1], d.c[2], d.c[3]
        );
        println!(
            "  S0                    = [{:.6}, {:.6}, {:.6}]",
            d.s0[0], d.s0[1], d.s0[2]
        );
        println!(
            "  sliding eigenvalues   = {}",
            fmt_eigs(&d.sliding_eigenvalues)
        );
        println!("  CARE residual (rel.)  = {:.3e}", d.care_residual);
        println!(
            "  open-loop eigenvalues = {}",
            fmt_eigs(&d.open_loop_eigenvalues)
        );
        println!("  controllability rank  = {}", d.controllability_rank);
        println!("  C B                   = {:.15}", d.cb);
        println!(
            "  E = (CB)^-1 C A       = [{:.4}, {:.4}, {:.4}, {:.4}]",
            d.e[0], d.e[1], d.e[2], d.e[3]
        );
        println!(
            "IOSMC (fixed G) linearised closed loop for this ms: {}",
            fmt_eigs(&iosmc)
        );
        if iosmc.iter().any(|e| e[0] > 0.0) {
            println!("  WARNING: the IOSMC's fixed G gives an UNSTABLE linear closed loop for ms = {ms:.1} kg");
        }
    }
    Ok(())
}

/// A scenario's `[fault]` is injected into a stage process: an in-process run cannot honour it.
fn no_fault_in_process(scn: &Scenario, origin: &str, hint: &str) -> Result<(), CliError> {
    match &scn.fault {
        None => Ok(()),
        Some(f) => Err(CliError::input(format!(
            "{origin}: fault: faults are injected into the stage processes ({f}); {hint}"
        ))),
    }
}

/// The metrics of one run as a JSON object (the documented keys), with run facts.
pub fn metrics_json(m: &RunMetrics) -> Map<String, Value> {
    match serde_json::to_value(m) {
        Ok(Value::Object(o)) => o,
        _ => Map::new(),
    }
}

fn run_one(scn: &Scenario) -> RunMetrics {
    let recs = run_in_process(scn);
    score(&recs, scn.plant.ds0(), &scn.plant.car())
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
            let n = xs.len() as f64;
            let m = xs.iter().sum::<f64>() / n;
            let s = if xs.len() > 1 {
                (xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt()
            } else {
                0.0
            };
            mean.insert(k.clone(), json!(m));
            std.insert(k.clone(), json!(s));
        }
    }
    (mean, std)
}

fn print_metrics_table(title: &str, rows: &[(String, String)]) {
    println!("{title}");
    let w = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
    for (k, v) in rows {
        println!("  {k:<w$}  {v}");
    }
}

fn value_str(v: &Value) -> String {
    match v {
        Value::Number(n) => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if x.fract() == 0.0 && x.abs() < 1e15 {
                format!("{x}")
            } else {
                format!("{x:.6}")
            }
        }
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn cmd_run(a: &RunArgs) -> Result<(), CliError> {
    let mut sets = a.sets.clone();
    if let Some(seed) = a.seed {
        sets.push(format!("seed={seed}"));
    }
    let loaded = scenario_file::load(&a.scenario, &sets)?;
    let scn = loaded.scenario;
    if a.in_process {
        no_fault_in_process(&scn, &loaded.origin, "run without --in-process")?;
    } else {
        check_cpus(&a.cpus)?;
    }
    if !a.in_process && a.seeds.is_some() {
        return Err(CliError::input("--seeds runs in process: add --in-process"));
    }
    if let Some(n) = a.seeds {
        if n == 0 {
            return Err(CliError::input("--seeds: must be at least 1"));
        }
        let scns: Vec<Scenario> = (1..=n)
            .map(|s| Scenario {
                seed: s,
                ..scn.clone()
            })
            .collect();
        let metrics = parallel_map(&scns, run_one);
        let runs: Vec<Map<String, Value>> = metrics.iter().map(metrics_json).collect();
        let (mean, std) = aggregate(&runs);
        if a.json {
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
        } else {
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
        }
        return Ok(());
    }
    let mode = if a.in_process {
        "in-process".to_string()
    } else {
        format!(
            "multi-process, pace {}, cpus {:?}{}",
            a.pace,
            a.cpus,
            if a.fifo { ", fifo" } else { "" }
        )
    };
    let dir = if a.no_record {
        None
    } else {
        Some(
            a.out
                .clone()
                .unwrap_or_else(|| crate::logcmd::default_out_dir(&scn)),
        )
    };
    if let Some(d) = &dir {
        std::fs::create_dir_all(d)
            .map_err(|e| CliError::run(format!("{}: cannot create: {e}", d.display())))?;
    }
    let meta = crate::logcmd::run_meta(&scn, &loaded.given, &loaded.resolved, &mode);
    let mut timing_json = None;
    let mut timing_table = None;
    let (m, log) = if a.in_process {
        match &dir {
            None => (run_one(&scn), None),
            Some(d) => {
                let path = d.join("run.mcap");
                let (_, m, _) = crate::logcmd::run_in_process_recorded(&scn, &meta, &path)
                    .map_err(CliError::run)?;
                (m, Some(path))
            }
        }
    } else {
        // The recorder streams every completed tick to the log during the run, on its own
        // thread, kept off the ring's CPUs when there is a CPU left.
        let recorder = match &dir {
            None => None,
            Some(d) => {
                let path = d.join("run.mcap");
                let cpus = crate::orchestrator::cpus_off_ring(&a.cpus);
                Some(
                    crate::mcap_log::Recorder::start_on(
                        &path,
                        &meta,
                        crate::logcmd::RECORDER_CAPACITY,
                        &cpus,
                    )
                    .map_err(|e| CliError::run(e.to_string()))?,
                )
            }
        };
        let sink = recorder.as_ref().map(|r| r.sender());
        let res = run_multiprocess_cli(a, &scn, &loaded.resolved, dir.as_deref(), sink);
        let out = match res {
            Ok(out) => out,
            Err(e) => {
                // Close the log with what the run completed and say so.
                if let Some(r) = recorder {
                    let path = r.path().to_path_buf();
                    match r.finish(&json!({"error": e.to_string()})) {
                        Ok(st) => eprintln!(
                            "bench: the log {} holds the {} ticks completed before the failure",
                            path.display(),
                            st.ticks
                        ),
                        Err(le) => eprintln!("bench: the log could not be closed: {le}"),
                    }
                }
                return Err(CliError::run(e.to_string()));
            }
        };
        let stats = crate::timing::TimingStats::from_ticks(
            &out.timing,
            out.missed_deadlines,
            out.wall_ns,
            scn.tau_ns(),
        );
        for w in &out.warnings {
            eprintln!("bench: warning: {w}");
        }
        let m = score(&out.records, scn.plant.ds0(), &scn.plant.car());
        let log = match recorder {
            None => None,
            Some(r) => {
                let path = r.path().to_path_buf();
                let st = r
                    .finish(&json!({"metrics": m, "timing": stats}))
                    .map_err(|e| CliError::run(e.to_string()))?;
                st.check_complete()
                    .map_err(|e| CliError::run(format!("{}: {e}", path.display())))?;
                if st.ticks != out.records.len() as u64 {
                    return Err(CliError::run(format!(
                        "{}: the log holds {} ticks, the run {}",
                        path.display(),
                        st.ticks,
                        out.records.len()
                    )));
                }
                Some(path)
            }
        };
        timing_json = serde_json::to_value(&stats).ok();
        timing_table = Some(stats.table());
        (m, log)
    };
    let mut obj = metrics_json(&m);
    if a.json {
        obj.insert("scenario".into(), json!(scn.name));
        obj.insert("seed".into(), json!(scn.seed));
        obj.insert("mode".into(), json!(mode));
        if let Some(t) = timing_json {
            obj.insert("timing".into(), t);
        }
        if let Some(p) = &log {
            obj.insert("log".into(), json!(p.display().to_string()));
        }
        println!("{}", Value::Object(obj));
    } else {
        let rows: Vec<(String, String)> =
            obj.iter().map(|(k, v)| (k.clone(), value_str(v))).collect();
        print_metrics_table(&format!("{} ({mode}, seed {})", scn.name, scn.seed), &rows);
        if let Some(t) = timing_table {
            println!("timing:\n{t}");
        }
        if let Some(p) = &log {
            println!("log: {}", p.display());
        }
    }
    Ok(())
}

/// Runs the scenario across the four stage processes.
fn run_multiprocess_cli(
    a: &RunArgs,
    scn: &Scenario,
    resolved: &str,
    dir: Option<&std::path::Path>,
    sink: Option<crate::mcap_log::RecorderTx>,
) -> Result<crate::orchestrator::MpOutcome, crate::orchestrator::MpError> {
    use crate::orchestrator::{run_multiprocess, MpOptions, Pace};
    // The stages read the resolved scenario from a file of the run.
    let scn_dir = match dir {
        Some(d) => d.to_path_buf(),
        None => std::env::temp_dir().join(format!("qcbench-{}", std::process::id())),
    };
    let setup = |e: String| crate::orchestrator::MpError::Setup(e);
    std::fs::create_dir_all(&scn_dir)
        .map_err(|e| setup(format!("{}: cannot create: {e}", scn_dir.display())))?;
    let path = scn_dir.join("scenario.resolved.toml");
    write_file(&path, resolved).map_err(|e| setup(e.msg))?;
    let opts = MpOptions {
        pace: if a.pace == "realtime" {
            Pace::Realtime
        } else {
            Pace::Max
        },
        cpus: a.cpus.clone(),
        fifo: a.fifo,
        spin_us: a.spin_us,
        idle_spin: a.idle_spin,
        watchdog: std::time::Duration::from_millis(a.watchdog_ms.max(1)),
        sink,
        ..MpOptions::default()
    };
    let res = run_multiprocess(scn, &path, &opts);
    if dir.is_none() {
        let _ = std::fs::remove_dir_all(&scn_dir);
    }
    res
}

fn print_metrics(title: &str, m: &RunMetrics, json_out: bool, extra: &[(&str, Value)]) {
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

fn cmd_score(a: &ScoreArgs) -> Result<(), CliError> {
    let (run, scn, m) = crate::logcmd::score_log(&a.log).map_err(CliError::input)?;
    let extra = [
        ("scenario", json!(scn.name)),
        ("seed", json!(scn.seed)),
        ("mode", json!(run.meta.mode)),
        ("log", json!(a.log.display().to_string())),
        ("truncated", json!(run.truncated)),
    ];
    print_metrics(
        &format!("{} (scored from {})", scn.name, a.log.display()),
        &m,
        a.json,
        &extra,
    );
    Ok(())
}

fn cmd_compare(a: &CompareArgs) -> Result<(), CliError> {
    let (ra, sa, ma) = crate::logcmd::score_log(&a.a).map_err(CliError::input)?;
    let (rb, sb, mb) = crate::logcmd::score_log(&a.b).map_err(CliError::input)?;
    let (ja, jb) = (metrics_json(&ma), metrics_json(&mb));
    let first = crate::logcmd::first_difference(&ra.records, &rb.records);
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
            json!({"a": {"log": a.a.display().to_string(), "scenario": sa.name, "metrics": ja},
                   "b": {"log": a.b.display().to_string(), "scenario": sb.name, "metrics": jb},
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
    Ok(())
}

fn cmd_replay(a: &ReplayArgs) -> Result<(), CliError> {
    use crate::logcmd::{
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
    let meta = crate::logcmd::run_meta(
        &scn,
        &run.meta.scenario_given,
        &resolved,
        &format!("replay of {} ({}), open loop", a.log.display(), a.stages),
    );
    let rec = crate::mcap_log::Recorder::start(&path, &meta, crate::logcmd::RECORDER_CAPACITY)
        .map_err(|e| CliError::run(e.to_string()))?;
    let tx = rec.sender();
    for r in &new {
        let t = r.k * scn.tau_ns();
        tx.send_tick(r, [t; 4])
            .map_err(|e| CliError::run(e.to_string()))?;
    }
    drop(tx);
    let m_new = score(&new, scn.plant.ds0(), &scn.plant.car());
    let m_old = score(&run.records, scn.plant.ds0(), &scn.plant.car());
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

fn cmd_regress(a: &RegressArgs) -> Result<(), CliError> {
    use crate::regress;
    let paths = if a.paths.is_empty() {
        vec![PathBuf::from("scenarios")]
    } else {
        a.paths.clone()
    };
    let files = regress::discover(&paths).map_err(CliError::input)?;
    let mut cases = Vec::new();
    for f in &files {
        cases.extend(regress::expand(f, &a.sets)?);
    }
    let baseline_path = a
        .baseline
        .clone()
        .unwrap_or_else(|| a.reports.join("baseline.json"));
    let baseline: regress::Baseline = match std::fs::read_to_string(&baseline_path) {
        Ok(t) => serde_json::from_str(&t).map_err(|e| {
            CliError::input(format!(
                "{}: not a baseline file: {e}",
                baseline_path.display()
            ))
        })?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => regress::Baseline::default(),
        Err(e) => {
            return Err(CliError::input(format!(
                "{}: cannot read: {e}",
                baseline_path.display()
            )))
        }
    };
    let mode = if cases.iter().any(|c| c.scenario.fault.is_some()) {
        "in-process; fault cases multi-process"
    } else {
        "in-process"
    };
    let pb = indicatif::ProgressBar::new(0);
    pb.set_style(
        indicatif::ProgressStyle::with_template("regress {bar:40} {pos}/{len} runs {elapsed}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let outcome = regress::run_all(
        cases,
        &baseline,
        &|c, seed| regress::run_case_in_process(&c.scenario, seed),
        &|c, seed| regress::run_fault_case(&c.scenario, seed),
        &pb,
    );
    let failed = outcome.rows.iter().filter(|r| r.failed()).count();
    std::fs::create_dir_all(&a.reports)
        .map_err(|e| CliError::run(format!("{}: cannot create: {e}", a.reports.display())))?;
    let md = a.reports.join("regress.md");
    let js = a.reports.join("regress.json");
    let summary = regress::summary_json(&outcome, mode);
    write_file(
        &md,
        &regress::markdown(&outcome.rows, &outcome.results, mode),
    )?;
    write_file(&js, &format!("{:#}\n", summary))?;
    if a.update_baseline {
        let b = regress::baseline_of(&outcome.results);
        write_file(
            &baseline_path,
            &format!("{:#}\n", serde_json::to_value(&b).unwrap_or_default()),
        )?;
        eprintln!(
            "bench: baseline rewritten: {} ({} cases)",
            baseline_path.display(),
            b.cases.len()
        );
    }
    if a.json {
        println!("{summary}");
    } else {
        print!("{}", regress::table(&outcome.rows));
        println!(
            "{} cases, {} checks: {}. Written: {}, {}",
            outcome.results.len(),
            outcome.rows.len(),
            if failed == 0 {
                "all passed".to_string()
            } else {
                format!("{failed} FAILED")
            },
            md.display(),
            js.display()
        );
    }
    if failed > 0 && !a.update_baseline {
        return Err(CliError::run(format!(
            "{failed} regression check(s) failed (see {})",
            md.display()
        )));
    }
    Ok(())
}

/// Writes a file via a temporary name and a rename, so that a reader never sees half a file.
pub fn write_file(path: &std::path::Path, text: &str) -> Result<(), CliError> {
    let tmp = path.with_extension("tmp~");
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| CliError::run(format!("{}: cannot write: {e}", path.display())))
}

/// The README's generated results block for a report folder.
pub fn readme_block(
    report_dir: &std::path::Path,
    preface: &str,
    table: &str,
    title: &str,
) -> String {
    let fig = report_dir.join(crate::report::FIG_TIMESERIES);
    let psd = report_dir.join(crate::report::FIG_PSD);
    let preface = if preface.trim().is_empty() {
        String::new()
    } else {
        format!("{}\n\n", preface.trim())
    };
    format!(
        "<!-- results:begin -->\n<!-- generated by `bench report`; do not edit by hand -->\n**{title}**\n\n{preface}{table}\n![time series]({})\n\n![PSD]({})\n<!-- results:end -->",
        fig.display(),
        psd.display()
    )
}

/// Replaces the results block of a README.
pub fn replace_readme_block(readme: &str, block: &str) -> Option<String> {
    replace_marked_block(readme, "results", block)
}

/// Replaces `<!-- NAME:begin --> ... <!-- NAME:end -->` (markers included) by `block`.
pub fn replace_marked_block(text: &str, name: &str, block: &str) -> Option<String> {
    let begin = format!("<!-- {name}:begin -->");
    let end = format!("<!-- {name}:end -->");
    let b = text.find(&begin)?;
    let e = text[b..].find(&end)? + b + end.len();
    Some(format!("{}{}{}", &text[..b], block, &text[e..]))
}

/// CPUs given on the command line must be ones this process may use.
fn check_cpus(cpus: &[usize]) -> Result<(), CliError> {
    let allowed = qc_runtime::rt::allowed_cpus();
    match cpus.iter().find(|c| !allowed.contains(c)) {
        Some(c) => Err(CliError::input(format!(
            "--cpus: cpu {c} is not available (this process may use {allowed:?})"
        ))),
        None => Ok(()),
    }
}

/// Replaces the `NAME` block of the README file at `path` by `block` (see
/// [`replace_marked_block`]); a missing file or block is an input error naming the file.
fn update_readme(path: &std::path::Path, name: &str, block: &str) -> Result<(), CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::input(format!("{}: cannot read: {e}", path.display())))?;
    let new = replace_marked_block(&text, name, block).ok_or_else(|| {
        CliError::input(format!(
            "{}: no <!-- {name}:begin --> ... <!-- {name}:end --> block",
            path.display()
        ))
    })?;
    write_file(path, &new)
}

fn cmd_latency(a: &LatencyArgs) -> Result<(), CliError> {
    use crate::latency::{LatencyOptions, RecorderMode};
    use crate::orchestrator::Pace;
    if !(a.duration > 0.0 && a.duration <= 86_400.0) {
        return Err(CliError::input(format!(
            "--duration {}: must be in (0, 86400] seconds",
            a.duration
        )));
    }
    if a.rounds == 0 || (a.duration * 1000.0) < a.rounds as f64 {
        return Err(CliError::input(format!(
            "--rounds {}: must be at least 1 and at most the duration's ticks",
            a.rounds
        )));
    }
    let cpus: Vec<usize> = if a.cpus == "none" {
        Vec::new()
    } else {
        a.cpus
            .split(',')
            .map(|c| {
                c.trim().parse::<usize>().map_err(|_| {
                    CliError::input(format!(
                        "--cpus {:?}: expected CPU numbers like 0 or 0,1, or none",
                        a.cpus
                    ))
                })
            })
            .collect::<Result<_, _>>()?
    };
    check_cpus(&cpus)?;
    if a.idle_spin && cpus.is_empty() {
        return Err(CliError::input(
            "--idle-spin needs pinned CPUs (--cpus 0 or 0,1)",
        ));
    }
    // The workload must cover a round: its active duration is set to the round's length.
    let per_round_s = a.duration / a.rounds as f64;
    let mut sets = vec![format!("duration={}", per_round_s.ceil().max(1.0))];
    sets.extend(a.sets.iter().cloned());
    let loaded = scenario_file::load(&a.scenario, &sets)?;
    let vs = match &a.vs {
        Some(p) => scenario_file::load(p, &sets).map(|l| Some((l.scenario, l.resolved)))?,
        None => None,
    };
    let opts = LatencyOptions {
        scenario: loaded.scenario,
        resolved: loaded.resolved,
        vs,
        duration_s: a.duration,
        rounds: a.rounds,
        pace: if a.pace == "max" {
            Pace::Max
        } else {
            Pace::Realtime
        },
        cpus,
        fifo: a.fifo,
        spin_us: a.spin_us,
        idle_spin: a.idle_spin,
        watchdog: std::time::Duration::from_millis(a.watchdog_ms.max(1)),
        recorder: a
            .recorder
            .parse::<RecorderMode>()
            .map_err(CliError::input)?,
        out: a.out.clone(),
        progress: !a.json,
    };
    if let Some(d) = &a.out {
        std::fs::create_dir_all(d)
            .map_err(|e| CliError::run(format!("{}: cannot create: {e}", d.display())))?;
    }
    let run = crate::latency::run(&opts).map_err(CliError::run)?;
    for r in &run.results {
        let mut seen = std::collections::BTreeSet::new();
        for w in &r.warnings {
            if seen.insert(w) {
                eprintln!("bench: warning: {} ring: {w}", r.ring.key());
            }
        }
    }
    let command = std::iter::once("bench".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    if a.json {
        println!("{}", crate::latency::to_json(&opts, &run));
    } else {
        print!("{}", crate::latency::table(&opts, &run));
    }
    if !a.no_report {
        if let Some(dir) = a.report.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| CliError::run(format!("{}: cannot create: {e}", dir.display())))?;
        }
        crate::latency::write_report(&a.report, &command, &opts, &run).map_err(CliError::run)?;
        if !a.json {
            println!("report: {}", a.report.display());
        }
    }
    if let Some(readme) = &a.readme {
        update_readme(
            readme,
            "latency",
            &crate::latency::readme_block(&command, &run),
        )?;
        if !a.json {
            println!("readme: {} (latency block replaced)", readme.display());
        }
    }
    Ok(())
}

fn cmd_report(a: &ReportArgs) -> Result<(), CliError> {
    use crate::report::{log_report, metrics_table_md, scenario_report, write_report};
    let is_log = a.target.extension().is_some_and(|x| x == "mcap");
    let (report, default_dir) = if is_log {
        for (given, what) in [
            (!a.sets.is_empty(), "--set"),
            (a.seeds.is_some(), "--seeds"),
        ] {
            if given {
                return Err(CliError::input(format!(
                    "{}: {what} applies to scenario targets; a log is reported as it was recorded",
                    a.target.display()
                )));
            }
        }
        let report = log_report(&a.target).map_err(CliError::input)?;
        let dir = a
            .target
            .parent()
            .unwrap_or(std::path::Path::new(""))
            .join("report");
        (report, dir)
    } else {
        let loaded = scenario_file::load(&a.target, &a.sets)?;
        // The report runs in process.
        no_fault_in_process(
            &loaded.scenario,
            &loaded.origin,
            "bench report runs in process: use bench run (without --in-process)",
        )?;
        let dir = PathBuf::from("reports").join(&loaded.scenario.name);
        match a.seeds {
            None => (scenario_report(&a.target, &loaded, &a.sets), dir),
            Some(n) => (seeds_report(a, &loaded, n)?, dir),
        }
    };
    let input = report.input();
    let table = metrics_table_md(&input.runs);
    let dir = a.out.clone().unwrap_or(default_dir);
    let md = write_report(&dir, &input).map_err(CliError::run)?;
    println!("report: {}", md.display());
    if let Some(readme) = &a.readme {
        let block = readme_block(&dir, &report.preface, &table, &input.title);
        update_readme(readme, "results", &block)?;
        println!("readme: {} (results block replaced)", readme.display());
    }
    Ok(())
}

/// `bench report SCENARIO --seeds N`: the scenario and its passive twin over seeds 1..=N, then
/// the single-seed report of the median seed below it.
fn seeds_report(
    a: &ReportArgs,
    loaded: &scenario_file::Loaded,
    n: u64,
) -> Result<crate::report::Report, CliError> {
    if loaded.scenario.controller.kind == qc_scenario::ControllerKind::Passive {
        return Err(CliError::input(format!(
            "{}: --seeds compares a controller with its passive twin; this scenario is passive",
            loaded.origin
        )));
    }
    let study = crate::seeds::run(&loaded.scenario, n);
    let mut sets = a.sets.clone();
    sets.push(format!("seed={}", study.median_seed));
    let median = scenario_file::load(&a.target, &sets)?;
    let mut report = crate::report::scenario_report(&a.target, &median, &sets);
    report.title = format!(
        "{}: {} vs passive over seeds 1..={n} (in-process)",
        study.name, study.label
    );
    report.preface = format!(
        "### Over {n} seeds\n\n{}\n### Seed {} (the median seed), as an illustration",
        study.markdown(),
        study.median_seed
    );
    let seeds_note = format!(" --seeds {n}");
    for note in &mut report.notes {
        *note = note.replacen("`.", &format!("{seeds_note}`."), 1);
    }
    Ok(report)
}
