//! The multi-process bench: spawns the four stage processes, waits until every channel is
//! connected, releases ticks (the scheduler), records every sample of every topic, ends the run,
//! and reaps every child, leaving no file of the run behind on any exit path.
//!
//! The module by concept:
//! - [`scheduler`]: the one home of "when tick k is released" (pacing `max` / `realtime`, the
//!   watchdog, missed deadlines) and of the tick loop and the stop round;
//! - [`collector`]: the samples of the topics assembled into the run's records and timing, and
//!   streamed to the recorder as ticks complete;
//! - [`children`]: spawning the stage processes, their liveness, signals, reaping;
//! - [`ports`]: the bench's node, services and ports, and the start-up handshake;
//! - this file: the options, the errors, and [`run_multiprocess`], which puts them together.
//!
//! One thread does it all: it publishes tick k, then (while the ring works on tick k) drains the
//! plant, measurement and estimate samples of the ticks before into the preallocated records
//! (the collector), hands every tick now complete to the MCAP recorder's bounded channel (a
//! copy; the recorder thread polls the channel, so this takes no lock and makes no system call),
//! then sleeps on the command listener until command k arrives. Collecting costs the ring no
//! wake-up of its own (a subscriber thread would add four wake-ups per tick on a 2-core machine
//! where the five ring processes already share the cores), and it cannot fall behind: the ring
//! is lockstep, so at most one sample per topic is pending when it drains. JSON encoding and
//! compression happen on the recorder's thread, off the ring's CPUs when the ring is pinned.
//! Because ticks are streamed as they complete, a run that fails or is interrupted leaves every
//! completed tick in the log.
//!
//! Faults: a child that dies ends the run at once (the command wait wakes up every 20 ms to look
//! at the children); a stage that stalls (SIGSTOP) is caught by the watchdog (no command within
//! `watchdog` of the release), which names it (the stopped process, else the first topic that
//! did not reach the tick); SIGINT/SIGTERM to the bench closes the run cleanly (the tick in
//! flight completes, the stop message goes round) and returns `MpError::Interrupted`. On every
//! path the children are terminated (SIGTERM + SIGCONT, SIGKILL after 300 ms) and reaped, and the
//! run's files are removed (`qc_runtime::hygiene::finish_run`).

mod children;
mod collector;
mod missed;
mod ports;
mod scheduler;

use children::{describe, spawn_stages, Children};
use collector::{Collector, TickFeed};
use ports::{connect, Transport};
use qc_log::RecorderTx;
use qc_log::TickTiming;
use qc_runtime::hygiene::{self, Cleanup};
use qc_runtime::names::{iox_base, RunNames};
use qc_runtime::rt;
use qc_scenario::Scenario;
use qc_stages::StageName;
use qc_stages::{Tick, TickRecord};
use scheduler::{schedule, STOP_GRACE};
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicU64;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How ticks are released.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pace {
    /// Lockstep as fast as possible: tick k as soon as command k-1 arrived.
    #[default]
    Max,
    /// 1 kHz wall-clock deadlines.
    Realtime,
}

impl Pace {
    /// Its name on the command line and in the run's mode: `max` or `realtime`.
    pub fn name(self) -> &'static str {
        match self {
            Pace::Max => "max",
            Pace::Realtime => "realtime",
        }
    }
}

/// Options of a multi-process run.
#[derive(Debug, Clone)]
pub struct MpOptions {
    pub pace: Pace,
    /// CPUs to place the processes on, round robin in ring order (bench, plant, sensor,
    /// estimator, controller): `[0]` puts all on cpu0, `[0, 1]` alternates. Empty: unpinned.
    pub cpus: Vec<usize>,
    /// SCHED_FIFO for the bench and the stages (a warning and normal scheduling where refused).
    pub fifo: bool,
    /// Realtime pacing: sleep until `spin_us` before the deadline, then spin (0: plain sleep).
    pub spin_us: u64,
    /// No command within this time of a release: the run fails naming the stalled stage.
    pub watchdog: Duration,
    /// The executable that runs the built-in stages, as `PROGRAM stage ROLE --run-id ...`
    /// (default: this process's own executable, i.e. the `bench` binary). A scenario's
    /// `[stages]` replacement is started as given instead.
    pub stage_program: PathBuf,
    /// The run id (default: a fresh one, `<pid>-<time>`).
    pub run_id: Option<String>,
    /// How long the stages may take to start and connect.
    pub connect_timeout: Duration,
    /// Extra environment for the stage processes.
    pub stage_env: Vec<(String, String)>,
    /// Set to the number of ticks completed after each tick (one relaxed store per tick), for
    /// callers that watch a run (tests, progress displays).
    pub progress: Option<Arc<AtomicU64>>,
    /// The baseline ring: the stages run with `--empty` (no math, default bodies), so the run
    /// measures the transport and the wake-ups alone. Its records are not physics.
    pub empty_stages: bool,
    /// Run exactly this many ticks (instead of the scenario's end), e.g. a latency benchmark.
    pub ticks: Option<u64>,
    /// Keep the ring's CPUs from halting with a SCHED_IDLE spinner each (needs `cpus`; see
    /// `qc_rt::IdleSpinners`).
    pub idle_spin: bool,
    /// TickFeed every completed tick (records and timing) to this recorder during the run, so a
    /// run that fails or is interrupted leaves every tick it completed in the log.
    pub sink: Option<RecorderTx>,
    /// Serve every completed tick live (`bench run --live`): handed over where the recorder's
    /// is, never blocking (a tick the live server cannot take is dropped and counted there).
    pub live: Option<qc_log::handover::LiveTx>,
}

impl MpOptions {
    /// The CPU of process `i` in ring order (0 the bench, then plant, sensor, estimator,
    /// controller), round robin over `cpus`; `None` when unpinned.
    pub fn cpu_of(&self, i: usize) -> Option<usize> {
        (!self.cpus.is_empty()).then(|| self.cpus[i % self.cpus.len()])
    }
}

impl Default for MpOptions {
    fn default() -> Self {
        MpOptions {
            pace: Pace::Max,
            cpus: Vec::new(),
            fifo: false,
            spin_us: 0,
            watchdog: Duration::from_secs(1),
            stage_program: default_stage_program(),
            run_id: None,
            connect_timeout: Duration::from_secs(20),
            stage_env: Vec::new(),
            progress: None,
            empty_stages: false,
            ticks: None,
            idle_spin: false,
            sink: None,
            live: None,
        }
    }
}

/// The CPUs left for helper threads (the recorder) when the ring is pinned to `ring`: the
/// allowed CPUs not in `ring`; empty (no pinning) when the ring is unpinned or uses them all.
pub fn cpus_off_ring(ring: &[usize]) -> Vec<usize> {
    if ring.is_empty() {
        return Vec::new();
    }
    rt::allowed_cpus()
        .into_iter()
        .filter(|c| !ring.contains(c))
        .collect()
}

/// The bench's own executable, which runs any built-in stage through its hidden `stage` entry
/// (`bench stage plant ...`): one binary with several roles, so that the bench runs the same
/// whether it was started by `cargo run`, installed by `cargo install`, or copied alone. A
/// program that embeds the orchestrator without that entry sets [`MpOptions::stage_program`].
pub fn default_stage_program() -> PathBuf {
    std::env::current_exe().unwrap_or_else(|_| PathBuf::from("bench"))
}

/// The result of a run that completed.
#[derive(Debug, Clone)]
pub struct MpOutcome {
    pub run_id: String,
    /// Every tick, in tick order, assembled from the four topics.
    pub records: Vec<TickRecord>,
    pub timing: Vec<TickTiming>,
    pub missed_deadlines: u64,
    /// Every tick that missed its deadline, in order (one bit per tick during the run: never
    /// capped, so the attribution's counts per cause are exact).
    pub missed_ticks: Vec<u64>,
    /// Release of tick 0 -> command of the last tick at the bench.
    pub wall_ns: u64,
    /// Warnings (refused FIFO, files that iceoryx2's cleanup left and the bench removed).
    pub warnings: Vec<String>,
}

/// Why a run failed. Every variant that concerns a stage names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MpError {
    /// Options, scenario, iceoryx2 set-up.
    Setup(String),
    /// A stage executable could not be started.
    Spawn {
        stage: StageName,
        exe: PathBuf,
        msg: String,
    },
    /// A stage did not connect its ports in time.
    Connect { missing: String },
    /// A stage process ended before the run was over (or failed at the end).
    StageDied {
        stage: StageName,
        status: String,
        tick: Tick,
    },
    /// No command within the watchdog time.
    Watchdog {
        stage: StageName,
        tick: Tick,
        waited: Duration,
        stopped: bool,
    },
    /// SIGINT/SIGTERM to the bench.
    Interrupted { signal: i32, ticks: u64 },
    /// Tick numbers out of order, lost samples, iceoryx2 errors during the run.
    Protocol(String),
    /// The run's recorder failed (its thread stopped: a write error); the run was ended.
    Recorder(String),
    /// A stage's output was not finite or a plant state diverged (`qc_stages::divergence`: the
    /// receiving stage refused it; the bench finds the same value in what it received).
    Diverged(qc_stages::divergence::Divergence),
}

impl fmt::Display for MpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MpError::Setup(s) => write!(f, "set-up failed: {s}"),
            MpError::Spawn { stage, exe, msg } => {
                write!(f, "stage {stage}: cannot start {}: {msg}", exe.display())
            }
            MpError::Connect { missing } => {
                write!(f, "the stages did not connect in time: {missing}")
            }
            MpError::StageDied {
                stage,
                status,
                tick,
            } => {
                write!(
                    f,
                    "stage {stage} ({}) {status} at tick {tick}",
                    stage.binary()
                )
            }
            MpError::Watchdog {
                stage,
                tick,
                waited,
                stopped,
            } => write!(
                f,
                "watchdog: no command for tick {tick} within {} ms; stage {stage} ({}) {}",
                waited.as_millis(),
                stage.binary(),
                if *stopped {
                    "is stopped"
                } else {
                    "did not deliver"
                }
            ),
            MpError::Interrupted { signal, ticks } => {
                write!(
                    f,
                    "interrupted by {} after {ticks} ticks; all stages ended",
                    rt::signal_name(*signal)
                )
            }
            MpError::Protocol(s) => write!(f, "{s}"),
            MpError::Recorder(s) => write!(f, "the recorder failed, run ended: {s}"),
            MpError::Diverged(d) => write!(f, "{d}"),
        }
    }
}

impl std::error::Error for MpError {}

/// Runs `scn` across the four stage processes. `scenario_toml_path` is the (resolved) scenario
/// file the stages read; it must describe the same scenario as `scn`.
pub fn run_multiprocess(
    scn: &Scenario,
    scenario_toml_path: &Path,
    opts: &MpOptions,
) -> Result<MpOutcome, MpError> {
    hygiene::quiet_iceoryx2_logging();
    let run_id = opts.run_id.clone().unwrap_or_else(RunNames::fresh_id);
    let names = RunNames::new(&run_id).map_err(|e| MpError::Setup(e.to_string()))?;
    let allowed = rt::allowed_cpus();
    if let Some(c) = opts.cpus.iter().find(|c| !allowed.contains(c)) {
        return Err(MpError::Setup(format!(
            "cpu {c} is not available (this process may use {allowed:?})"
        )));
    }
    if scn.max_ticks() == 0 {
        return Err(MpError::Setup("the scenario has no ticks".into()));
    }
    if scn.estimator.states == qc_scenario::StateSource::Plant {
        return Err(MpError::Setup(
            "estimator.states = \"plant\" hands the plant's states to the controller, which only the in-process runner can do (bench run --in-process)".into(),
        ));
    }
    if let Some(n) = opts.ticks {
        if n == 0 || n > scn.max_ticks() {
            return Err(MpError::Setup(format!(
                "{n} ticks requested; the scenario allows 1..={}",
                scn.max_ticks()
            )));
        }
    }
    let cfg = names
        .iox_config()
        .map_err(|e| MpError::Setup(e.to_string()))?;

    // Stale resources: dead runs of other (killed) benches, and dead nodes of our own prefix.
    let _ = hygiene::sweep_dead_runs(&iox_base(), &run_id);
    let _ = hygiene::sweep_dead_stage_dirs(&std::env::temp_dir());
    let census = hygiene::remove_dead_nodes(&cfg);
    if census.alive > 0 {
        return Err(MpError::Setup(format!(
            "run id {run_id} is in use by {} live iceoryx2 nodes",
            census.alive
        )));
    }
    let _ = hygiene::finish_run(&names);

    let term = rt::scoped_termination_flags().map_err(|e| MpError::Setup(e.to_string()))?;
    let sched = rt::save_sched();
    let result = run_inner(scn, scenario_toml_path, opts, &names);
    rt::restore_sched(&sched);
    drop(term);

    // Every child is reaped and every port and node of ours dropped: remove what is left.
    let cleanup: Cleanup = hygiene::finish_run(&names);
    let mut warnings = Vec::new();
    if !cleanup.swept.is_empty() {
        warnings.push(format!(
            "iceoryx2 left {} file(s) of run {run_id}; removed: {}",
            cleanup.swept.len(),
            cleanup
                .swept
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    if !cleanup.left.is_empty() {
        warnings.push(format!(
            "could not remove {} file(s) of run {run_id}: {}",
            cleanup.left.len(),
            cleanup
                .left
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    match result {
        Ok(mut out) => {
            out.warnings.extend(warnings);
            Ok(out)
        }
        Err(e) => {
            for w in &warnings {
                eprintln!("bench: warning: {w}");
            }
            Err(e)
        }
    }
}

/// The bench's own scheduling (pinning, FIFO one below the stages, mlock, timer slack) and the
/// idle spinners that keep the ring's CPUs awake (stopped when the returned value drops).
/// Warnings (e.g. a refused FIFO) are printed and kept.
fn bench_scheduling(
    opts: &MpOptions,
    warnings: &mut Vec<String>,
) -> Result<Option<rt::IdleSpinners>, MpError> {
    let bench_rt = rt::RtOptions {
        cpu: opts.cpu_of(0),
        // One below the stages: when the controller's command wakes both the plant and the
        // bench on one core, the plant (the end of the loop) runs first; the bench's release
        // is not delayed by it, since the ring is idle at every deadline.
        fifo: opts.fifo.then_some(rt::DEFAULT_FIFO_PRIORITY - 1),
        // With FIFO, as the stages do: no page fault of the bench's thread in the loop.
        mlock: opts.fifo,
        timer_slack_ns: 1,
    };
    for w in rt::apply(&bench_rt).map_err(|e| MpError::Setup(e.to_string()))? {
        eprintln!("bench: warning: {w}");
        warnings.push(w);
    }
    if opts.idle_spin && !opts.cpus.is_empty() {
        let (sp, w) = rt::IdleSpinners::start(&opts.cpus);
        for w in w {
            eprintln!("bench: warning: {w}");
            warnings.push(w);
        }
        Ok(Some(sp))
    } else {
        Ok(None)
    }
}

fn run_inner(
    scn: &Scenario,
    scenario_toml_path: &Path,
    opts: &MpOptions,
    names: &RunNames,
) -> Result<MpOutcome, MpError> {
    let mut warnings = Vec::new();
    hygiene::prepare_run_root(names).map_err(|e| MpError::Setup(e.to_string()))?;
    let mut transport = Transport::open(names)?;
    let mut children = spawn_stages(scn, scenario_toml_path, opts, names)?;
    // Spinners keep the ring's CPUs awake for the run (stopped when this function returns).
    let _spinners = bench_scheduling(opts, &mut warnings)?;
    connect(&transport.svc, &mut children, opts.connect_timeout)?;

    let mut rec = Collector::new(scn.max_ticks() as usize);
    let mut stream = TickFeed {
        tx: opts.sink.as_ref(),
        live: opts.live.as_ref(),
        sent: 0,
    };
    let ports = &mut transport.ports;
    let out = schedule(scn, opts, ports, &mut children, &mut rec, &mut stream);
    let out = match out {
        Ok(s) => s,
        Err(e) => {
            // Log every tick the ring completed before the failure (nothing recorded is lost).
            let _ = ports.drain(&mut rec);
            // A stage that refused a non-finite or diverged input ended the run: the bench
            // names the value as the stage did (and as the in-process run does), from what it
            // received, and logs only the ticks before it.
            let bad = qc_stages::divergence::first_in(&rec.records, rec.next);
            let done = match bad {
                Some(d) => rec.physics_complete().min(d.ticks_completed()),
                None => rec.physics_complete(),
            };
            let _ = stream.push(&rec, done);
            children.terminate_all();
            return Err(bad.map_or(e, MpError::Diverged));
        }
    };
    // The stop message went round: the stages exit by themselves.
    reap_after_stop(&mut children, out.ticks)?;
    let mut records = std::mem::take(&mut rec.records);
    let mut timing = std::mem::take(&mut rec.timing);
    records.truncate(out.ticks as usize);
    timing.truncate(out.ticks as usize);
    drop(transport);
    // A stage in place of the bench's own (`[stages]`) may not check its inputs: the run's
    // records get the stages' checks all the same, the last command's force included.
    if let Some(d) = qc_stages::divergence::first_in(&records, [out.ticks; 4]) {
        return Err(MpError::Diverged(d));
    }
    Ok(MpOutcome {
        run_id: names.run_id.clone(),
        records,
        timing,
        missed_deadlines: out.missed,
        missed_ticks: out.missed_ticks,
        wall_ns: out.wall_ns,
        warnings,
    })
}

/// After the stop round: waits for every stage to exit by itself, and fails naming a stage that
/// did not exit or exited with an error.
fn reap_after_stop(children: &mut Children, ticks: Tick) -> Result<(), MpError> {
    if !children.wait_all(Instant::now() + STOP_GRACE) {
        children.terminate_all();
        return Err(MpError::Protocol(
            "bench: the stages did not exit after the stop message".into(),
        ));
    }
    for s in &children.stages {
        if let Some(st) = s.status {
            if !st.success() {
                return Err(MpError::StageDied {
                    stage: s.role,
                    status: describe(&st),
                    tick: ticks,
                });
            }
        }
    }
    Ok(())
}
