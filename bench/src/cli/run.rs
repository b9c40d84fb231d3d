//! `bench run`: one scenario, across the four stage processes or in process (one seed or many).

use super::common::*;
use crate::error::CliError;
use crate::orchestrator::Pace;
use crate::output::*;
use crate::scenario_file;
pub use crate::seeds::run_one;
use clap::Args;
use qc_scenario::Scenario;
use qc_stages::score::{score, RunMetrics};
use serde_json::{json, Map, Value};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct RunArgs {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// Run the four stages in this process (no IPC). Default: four stage processes over iceoryx2.
    #[arg(long)]
    pub in_process: bool,
    /// Multi-process pacing: `max` (lockstep, as fast as possible) or `realtime` (1 kHz
    /// wall-clock deadlines on CLOCK_MONOTONIC).
    #[arg(long, value_enum, default_value_t = Pace::Max, conflicts_with = "in_process")]
    pub pace: Pace,
    /// CPUs for the processes, round robin in ring order (bench, plant, sensor, estimator,
    /// controller): `0` puts the ring on cpu0, `0,1` alternates, `none` leaves it unpinned.
    /// Default: unpinned.
    #[arg(long, value_parser = cpu_list)]
    pub cpus: Option<CpuList>,
    /// SCHED_FIFO for the bench and the stages where permitted (a warning otherwise).
    #[arg(long, conflicts_with = "in_process")]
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
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::live::DEFAULT_ADDR)]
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
    #[arg(long, default_value_t = 500)]
    pub threshold_us: u64,
}

impl RunArgs {
    /// The ring's CPUs (`--cpus`; empty: unpinned).
    pub fn ring_cpus(&self) -> &[usize] {
        self.cpus.as_ref().map_or(&[], |c| &c.0)
    }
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
        check_cpus(a.ring_cpus())?;
    }
    if let Some(n) = a.seeds {
        if !a.in_process {
            return Err(CliError::input("--seeds runs in process: add --in-process"));
        }
        if n == 0 {
            return Err(CliError::input("--seeds: must be at least 1"));
        }
        return run_seeds(a, &loaded.scenario, n);
    }
    let mode = if a.in_process {
        "in-process".to_string()
    } else {
        format!(
            "multi-process, pace {}, cpus {:?}{}",
            a.pace.name(),
            a.ring_cpus(),
            if a.fifo { ", fifo" } else { "" }
        )
    };
    let dir = if a.no_record {
        None
    } else {
        let d = a
            .out
            .clone()
            .unwrap_or_else(|| crate::logcmd::default_out_dir(&loaded.scenario));
        std::fs::create_dir_all(&d)
            .map_err(|e| CliError::run(format!("{}: cannot create: {e}", d.display())))?;
        Some(d)
    };
    let meta = crate::logcmd::run_meta(&loaded.scenario, &loaded.given, &loaded.resolved, &mode);
    let done = if a.in_process {
        run_in_process_logged(&loaded.scenario, &meta, dir.as_deref())?
    } else {
        run_multiprocess_logged(a, &loaded, &meta, dir.as_deref())?
    };
    print_run(a, &loaded.scenario, &mode, done);
    Ok(())
}

/// What a run gives the printout: its metrics, its timing (multi-process), its log.
struct Done {
    metrics: RunMetrics,
    timing: Option<crate::timing::TimingStats>,
    log: Option<PathBuf>,
    live: Option<crate::live::LiveStats>,
    /// The misses and over-threshold ticks per cause (multi-process).
    attribution: Option<crate::attribution::Attribution>,
    /// The load's intensity and placement (`--load`).
    load: Option<Value>,
}

/// `--seeds N` (in process): seeds 1..=N on all cores, each metric's mean and sd.
fn run_seeds(a: &RunArgs, scn: &Scenario, n: u64) -> Result<(), CliError> {
    let jobs: Vec<(Scenario, u64)> = (1..=n).map(|seed| (scn.clone(), seed)).collect();
    let metrics = crate::seeds::metrics_over_seeds(&jobs).map_err(CliError::run)?;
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

/// One run in process, recorded to DIR/run.mcap unless `dir` is None.
fn run_in_process_logged(
    scn: &Scenario,
    meta: &crate::mcap_log::RunMeta,
    dir: Option<&std::path::Path>,
) -> Result<Done, CliError> {
    let Some(d) = dir else {
        return Ok(Done {
            metrics: run_one(scn).map_err(CliError::run)?,
            timing: None,
            log: None,
            live: None,
            attribution: None,
            load: None,
        });
    };
    let path = d.join("run.mcap");
    let (_, metrics, _) =
        crate::logcmd::run_in_process_recorded(scn, meta, &path).map_err(CliError::run)?;
    Ok(Done {
        metrics,
        timing: None,
        log: Some(path),
        live: None,
        attribution: None,
        load: None,
    })
}

/// One run across the stage processes. The recorder streams every completed tick to the log
/// during the run, on its own thread, kept off the ring's CPUs when there is a CPU left; a run
/// that fails closes the log with what it completed and says so.
fn run_multiprocess_logged(
    a: &RunArgs,
    loaded: &scenario_file::Loaded,
    meta: &crate::mcap_log::RunMeta,
    dir: Option<&std::path::Path>,
) -> Result<Done, CliError> {
    let scn = &loaded.scenario;
    let recorder = match dir {
        None => None,
        Some(d) => Some(
            crate::mcap_log::Recorder::start_on(
                &d.join("run.mcap"),
                meta,
                crate::logcmd::RECORDER_CAPACITY,
                &crate::orchestrator::cpus_off_ring(a.ring_cpus()),
            )
            .map_err(|e| CliError::run(e.to_string()))?,
        ),
    };
    let sink = recorder.as_ref().map(|r| r.sender());
    let live = match &a.live {
        None => None,
        Some(addr) => match start_live(
            addr,
            meta,
            &crate::orchestrator::cpus_off_ring(a.ring_cpus()),
            a.live_wait,
        ) {
            Ok(l) => Some(l),
            Err(e) => {
                // Nothing ran: the log is closed with the reason rather than left as a header.
                if let Some(r) = recorder {
                    let _ = r.finish(&json!({"error": e.msg}));
                }
                return Err(e);
            }
        },
    };
    let live_tx = live.as_ref().map(|l| l.sender());
    let load = crate::load::Load::start(&parse_loads(&a.load)?).map_err(CliError::run)?;
    let out = run_multiprocess_cli(a, scn, &loaded.resolved, dir, sink, live_tx);
    let intensity = load.stop();
    let out = match out {
        Ok(out) => out,
        Err(e) => {
            if let Some(l) = live {
                for line in l.finish(&json!({"error": e.to_string()})).lines() {
                    eprintln!("bench: {line}");
                }
            }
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
    let intensity = intensity.map_err(CliError::run)?;
    let load = (!a.load.is_empty()).then(|| {
        json!({
            "workers": crate::load::intensity_json(&intensity),
            "placement": crate::load::placement(a.ring_cpus()),
            "text": crate::load::intensity_text(&intensity),
        })
    });
    let missed: Vec<usize> = out.missed_ticks.iter().map(|&k| k as usize).collect();
    let attribution =
        crate::attribution::attribute(&out.timing, &missed, None, a.threshold_us * 1000, 0);
    let metrics = match score(&out.records, scn.plant.ds0(), &scn.plant.car()) {
        Ok(m) => m,
        Err(e) => {
            // Records that the stages' checks let through (possible only with stages of one's
            // own in `[stages]`): no metrics; the log is closed with the error.
            let failed = json!({"error": e.to_string()});
            if let Some(l) = live {
                let _ = l.finish(&failed);
            }
            if let Some(r) = recorder {
                let _ = r.finish(&failed);
            }
            return Err(CliError::run(e.to_string()));
        }
    };
    // The run's summary, the same for the log and the live viewers.
    let summary = json!({
        "metrics": metrics, "timing": stats,
        "attribution": attribution.to_json(), "load": load,
    });
    let live = live.map(|l| {
        let st = l.finish(&summary);
        for line in st.lines() {
            eprintln!("bench: {line}");
        }
        st
    });
    let log = match recorder {
        None => None,
        Some(r) => {
            let path = r.path().to_path_buf();
            let st = r
                .finish(&summary)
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
    Ok(Done {
        metrics,
        timing: Some(stats),
        log,
        live,
        attribution: Some(attribution),
        load,
    })
}

/// Starts the live server of a run on `addr` (its thread on `cpus`), says where on stderr, and
/// with `wait` returns once a viewer has subscribed.
pub fn start_live(
    addr: &str,
    meta: &crate::mcap_log::RunMeta,
    cpus: &[usize],
    wait: bool,
) -> Result<crate::live::LiveServer, CliError> {
    use std::net::ToSocketAddrs;
    if addr
        .to_socket_addrs()
        .map(|mut a| a.next().is_none())
        .unwrap_or(true)
    {
        return Err(CliError::input(format!(
            "--live {addr}: expected an address HOST:PORT such as 127.0.0.1:8765"
        )));
    }
    let srv = crate::live::LiveServer::start(addr, meta, cpus).map_err(CliError::run)?;
    eprintln!(
        "bench: live: serving ws://{} ({}; in Foxglove: Open connection > Foxglove WebSocket)",
        srv.local_addr(),
        crate::live::SUBPROTOCOL
    );
    if wait {
        // The flags first: Ctrl-C from the moment the bench says it waits ends the wait.
        let term = qc_runtime::rt::scoped_termination_flags().map_err(CliError::run)?;
        eprintln!("bench: live: waiting for a viewer to subscribe");
        let viewer = srv.wait_for_viewer(|| qc_runtime::rt::termination_signal().is_some());
        drop(term);
        if !viewer {
            srv.finish(&json!({"error": LIVE_WAIT_INTERRUPTED}));
            return Err(CliError::run(LIVE_WAIT_INTERRUPTED.to_string()));
        }
    }
    Ok(srv)
}

/// Why a run with `--live-wait` ended before its first tick.
const LIVE_WAIT_INTERRUPTED: &str =
    "interrupted while waiting for a live viewer (--live-wait): no tick ran";

/// Prints a run's metrics (and timing, and log), as a table or as one JSON object.
fn print_run(a: &RunArgs, scn: &Scenario, mode: &str, done: Done) {
    let mut obj = metrics_json(&done.metrics);
    if a.json {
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
            obj.insert("attribution".into(), at.to_json());
        }
        if let Some(l) = &done.load {
            obj.insert("load".into(), l.clone());
        }
        if let Some(p) = &done.log {
            obj.insert("log".into(), json!(p.display().to_string()));
        }
        if let Some(l) = done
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
        println!(
            "load: {} ({})",
            l["text"].as_str().unwrap_or(""),
            l["placement"].as_str().unwrap_or("")
        );
    }
    if let Some(p) = &done.log {
        println!("log: {}", p.display());
    }
}

/// Runs the scenario across the four stage processes.
pub fn run_multiprocess_cli(
    a: &RunArgs,
    scn: &Scenario,
    resolved: &str,
    dir: Option<&std::path::Path>,
    sink: Option<crate::mcap_log::RecorderTx>,
    live: Option<crate::live::LiveTx>,
) -> Result<crate::orchestrator::MpOutcome, crate::orchestrator::MpError> {
    use crate::orchestrator::{run_multiprocess, MpOptions};
    // The stages read the resolved scenario from a file of the run: in its folder, else in a
    // private temporary folder (0700, an unpredictable name) removed when this returns.
    let setup = |e: String| crate::orchestrator::MpError::Setup(e);
    let temporary;
    let scn_dir = match dir {
        Some(d) => {
            std::fs::create_dir_all(d)
                .map_err(|e| setup(format!("{}: cannot create: {e}", d.display())))?;
            d
        }
        None => {
            temporary = crate::private_tmp::dir("qcbench-run-").map_err(setup)?;
            temporary.path()
        }
    };
    let path = scn_dir.join("scenario.resolved.toml");
    write_file(&path, resolved).map_err(|e| setup(e.msg))?;
    let opts = MpOptions {
        pace: a.pace,
        cpus: a.ring_cpus().to_vec(),
        fifo: a.fifo,
        spin_us: a.spin_us,
        idle_spin: a.idle_spin,
        watchdog: std::time::Duration::from_millis(a.watchdog_ms.max(1)),
        sink,
        live,
        ..MpOptions::default()
    };
    run_multiprocess(scn, &path, &opts)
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
            let s = crate::stats::Summary::of(&xs);
            mean.insert(k.clone(), json!(s.mean));
            std.insert(k.clone(), json!(s.sd));
        }
    }
    (mean, std)
}
