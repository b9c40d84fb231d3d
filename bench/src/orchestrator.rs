//! The multi-process bench: spawns the four stage processes, waits until every channel is
//! connected, releases ticks (the scheduler), records every sample of every topic, ends the run,
//! and reaps every child, leaving no file of the run behind on any exit path.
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
//! Pacing: `Pace::Max` releases tick k as soon as command k-1 arrived; `Pace::Realtime` releases
//! tick k at the absolute CLOCK_MONOTONIC deadline t0 + k tau (clock_nanosleep TIMER_ABSTIME,
//! timer slack 1 ns, optional sleep-then-spin finish), or at once when command k-1 came after
//! that deadline. Tick k has missed its deadline when command k reaches the bench after the
//! deadline of tick k+1; such ticks are counted, never hidden.
//!
//! Faults: a child that dies ends the run at once (the command wait wakes up every 20 ms to look
//! at the children); a stage that stalls (SIGSTOP) is caught by the watchdog (no command within
//! `watchdog` of the release), which names it (the stopped process, else the first topic that
//! did not reach the tick); SIGINT/SIGTERM to the bench closes the run cleanly (the tick in
//! flight completes, the stop message goes round) and returns `MpError::Interrupted`. On every
//! path the children are terminated (SIGTERM + SIGCONT, SIGKILL after 300 ms) and reaped, and the
//! run's files are removed (`qc_runtime::hygiene::finish_run`).

use crate::mcap_log::RecorderTx;
use qc_runtime::hygiene::{self, Cleanup};
use qc_runtime::names::{iox_base, RunNames};
use qc_runtime::ports::{
    expected_counts, open_topic, Inbox, Outbox, TopicMsg, TopicServices, WaitEnd,
};
use qc_runtime::rt;
use qc_runtime::stage::{create_node, ENV_PARENT_PID};
use qc_scenario::Scenario;
use qc_stages::StageName;
use qc_stages::{Tick, TickRecord};
use qc_wire::{
    CommandMsg, EstimateMsg, Header, MeasMsg, PlantMsg, TickMsg, TickTiming, Topic, FLAG_STOP,
};
use std::fmt;
use std::os::fd::AsFd;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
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

impl std::str::FromStr for Pace {
    type Err = String;
    fn from_str(s: &str) -> Result<Pace, String> {
        match s {
            "max" => Ok(Pace::Max),
            "realtime" => Ok(Pace::Realtime),
            _ => Err(format!("pace {s:?}: expected max or realtime")),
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
    /// `qc_runtime::rt::IdleSpinners`).
    pub idle_spin: bool,
    /// Stream every completed tick (records and timing) to this recorder during the run, so a
    /// run that fails or is interrupted leaves every tick it completed in the log.
    pub sink: Option<RecorderTx>,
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
        }
    }
}

impl std::error::Error for MpError {}

/// How often a blocked command wait wakes up to look at the children and the flags.
const CHECK_SLICE: Duration = Duration::from_millis(20);
/// How long the children get to end after SIGTERM before SIGKILL.
const TERM_GRACE: Duration = Duration::from_millis(300);
/// How long the ring gets to pass the stop message round and exit.
const STOP_GRACE: Duration = Duration::from_secs(5);

struct Stage {
    role: StageName,
    child: Option<Child>,
    status: Option<ExitStatus>,
}

impl Stage {
    fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(|c| c.id())
    }
}

fn describe(status: &ExitStatus) -> String {
    if let Some(sig) = status.signal() {
        format!("was killed by {}", rt::signal_name(sig))
    } else {
        match status.code() {
            Some(0) => "exited".to_string(),
            Some(c) => format!("exited with status {c}"),
            None => "ended".to_string(),
        }
    }
}

/// The state letter of /proc/PID/stat ('T' stopped, 't' traced, 'Z' zombie, ...).
fn proc_state(pid: u32) -> Option<char> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    stat.rsplit_once(')')?.1.trim_start().chars().next()
}

struct Children {
    stages: Vec<Stage>,
}

impl Children {
    /// The first child that has exited (reaped now), if any.
    fn first_exited(&mut self) -> Option<(StageName, ExitStatus)> {
        for s in &mut self.stages {
            if s.status.is_none() {
                if let Some(c) = s.child.as_mut() {
                    if let Ok(Some(st)) = c.try_wait() {
                        s.status = Some(st);
                        return Some((s.role, st));
                    }
                }
            }
        }
        None
    }

    fn stopped(&self) -> Option<StageName> {
        self.stages
            .iter()
            .find(|s| {
                s.status.is_none()
                    && s.pid()
                        .and_then(proc_state)
                        .is_some_and(|c| c == 'T' || c == 't')
            })
            .map(|s| s.role)
    }

    /// Waits (polling, at start-up and shut-down only) until every child exited or `until`.
    fn wait_all(&mut self, until: Instant) -> bool {
        loop {
            let mut all = true;
            for s in &mut self.stages {
                if s.status.is_none() {
                    match s.child.as_mut().map(|c| c.try_wait()) {
                        Some(Ok(Some(st))) => s.status = Some(st),
                        Some(Ok(None)) => all = false,
                        _ => s.status = Some(ExitStatus::from_raw(0)),
                    }
                }
            }
            if all {
                return true;
            }
            if Instant::now() >= until {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn signal_all(&self, sig: libc::c_int) {
        for s in &self.stages {
            if s.status.is_none() {
                if let Some(pid) = s.pid() {
                    // SAFETY: signals a child of ours that has not been reaped (its pid is ours).
                    unsafe { libc::kill(pid as libc::pid_t, sig) };
                }
            }
        }
    }

    /// Ends every child: SIGTERM and SIGCONT (a stopped child wakes up to handle the TERM),
    /// SIGKILL after the grace time; reaps all.
    fn terminate_all(&mut self) {
        self.signal_all(libc::SIGTERM);
        self.signal_all(libc::SIGCONT);
        if !self.wait_all(Instant::now() + TERM_GRACE) {
            self.signal_all(libc::SIGKILL);
            self.wait_all(Instant::now() + Duration::from_secs(5));
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        // Never leave a child behind, whatever path led here.
        if self
            .stages
            .iter()
            .any(|s| s.status.is_none() && s.child.is_some())
        {
            self.terminate_all();
        }
    }
}

/// Per-topic receive state of the bench's collector (the preallocated records of the run).
struct Collector {
    records: Vec<TickRecord>,
    timing: Vec<TickTiming>,
    /// Next expected tick per topic: plant, meas, estimate, command.
    next: [Tick; 4],
    /// The plant's stop message carries when command (last) reached it.
    stop_cmd_recv_ns: u64,
    plant_stopped: bool,
    meas_stopped: bool,
    est_stopped: bool,
    cmd_stopped: bool,
}

impl Collector {
    fn new(max_ticks: usize) -> Collector {
        Collector {
            records: vec![TickRecord::default(); max_ticks],
            timing: vec![TickTiming::default(); max_ticks],
            next: [0; 4],
            stop_cmd_recv_ns: 0,
            plant_stopped: false,
            meas_stopped: false,
            est_stopped: false,
            cmd_stopped: false,
        }
    }

    #[inline]
    fn slot(&self, idx: usize, topic: Topic, hdr: &Header) -> Result<usize, MpError> {
        let expected = self.next[idx];
        if hdr.tick != expected {
            let what = if hdr.tick < expected {
                "repeated or old tick"
            } else {
                "tick gap (lost samples)"
            };
            return Err(MpError::Protocol(format!(
                "bench: {what} on topic {}: expected tick {expected}, got tick {}",
                topic.name(),
                hdr.tick
            )));
        }
        if hdr.tick as usize >= self.records.len() {
            return Err(MpError::Protocol(format!(
                "bench: topic {} sent tick {} beyond the scenario's {} ticks",
                topic.name(),
                hdr.tick,
                self.records.len()
            )));
        }
        Ok(hdr.tick as usize)
    }

    #[inline]
    fn plant(&mut self, m: &PlantMsg) -> Result<(), MpError> {
        if m.hdr.flags & FLAG_STOP != 0 {
            self.plant_stopped = true;
            self.stop_cmd_recv_ns = m.hdr.cmd_recv_ns;
            return Ok(());
        }
        let i = self.slot(0, Topic::Plant, &m.hdr)?;
        self.records[i].k = m.hdr.tick;
        self.records[i].plant = m.body;
        let t = &mut self.timing[i];
        t.tick = m.hdr.tick;
        t.plant_in_ns = m.hdr.input_recv_ns;
        t.plant_pub_ns = m.hdr.publish_ns;
        if i > 0 {
            self.timing[i - 1].cmd_recv_ns = m.hdr.cmd_recv_ns;
        }
        self.next[0] += 1;
        Ok(())
    }

    #[inline]
    fn meas(&mut self, m: &MeasMsg) -> Result<(), MpError> {
        if m.hdr.flags & FLAG_STOP != 0 {
            self.meas_stopped = true;
            return Ok(());
        }
        let i = self.slot(1, Topic::Meas, &m.hdr)?;
        self.records[i].meas = m.body;
        self.timing[i].sensor_in_ns = m.hdr.input_recv_ns;
        self.timing[i].sensor_pub_ns = m.hdr.publish_ns;
        self.next[1] += 1;
        Ok(())
    }

    #[inline]
    fn est(&mut self, m: &EstimateMsg) -> Result<(), MpError> {
        if m.hdr.flags & FLAG_STOP != 0 {
            self.est_stopped = true;
            return Ok(());
        }
        let i = self.slot(2, Topic::Estimate, &m.hdr)?;
        self.records[i].est = m.body;
        self.timing[i].estimator_in_ns = m.hdr.input_recv_ns;
        self.timing[i].estimator_pub_ns = m.hdr.publish_ns;
        self.next[2] += 1;
        Ok(())
    }

    #[inline]
    fn cmd(&mut self, m: &CommandMsg) -> Result<(), MpError> {
        if m.hdr.flags & FLAG_STOP != 0 {
            self.cmd_stopped = true;
            return Ok(());
        }
        let i = self.slot(3, Topic::Command, &m.hdr)?;
        self.records[i].cmd = m.body;
        self.timing[i].controller_in_ns = m.hdr.input_recv_ns;
        self.timing[i].controller_pub_ns = m.hdr.publish_ns;
        self.next[3] += 1;
        Ok(())
    }

    /// Ticks whose four samples and whose timing are all in (the command's arrival at the plant,
    /// the end of the loop latency, comes with the plant's sample of the next tick).
    #[inline]
    fn complete(&self) -> u64 {
        self.next[0]
            .saturating_sub(1)
            .min(self.next[1])
            .min(self.next[2])
            .min(self.next[3])
    }

    /// Ticks whose four samples are in (timing possibly without its last end point).
    fn physics_complete(&self) -> u64 {
        self.next.iter().copied().min().unwrap_or(0)
    }
}

/// Streams completed ticks from the collector to the run's recorder, in tick order, each once.
struct Stream<'a> {
    tx: Option<&'a RecorderTx>,
    sent: u64,
}

impl Stream<'_> {
    /// Sends the ticks below `upto` not sent yet (a copy into the recorder's bounded channel per
    /// message: no allocation, no lock; blocks only when the recorder is seconds behind).
    #[inline]
    fn push(&mut self, c: &Collector, upto: u64) -> Result<(), MpError> {
        let Some(tx) = self.tx else {
            return Ok(());
        };
        while self.sent < upto {
            let i = self.sent as usize;
            let t = &c.timing[i];
            let pub_ns = [
                t.plant_pub_ns,
                t.sensor_pub_ns,
                t.estimator_pub_ns,
                t.controller_pub_ns,
            ];
            let err = |e: crate::mcap_log::LogError| MpError::Recorder(e.to_string());
            tx.send_tick(&c.records[i], pub_ns).map_err(err)?;
            tx.send_timing(t).map_err(err)?;
            self.sent += 1;
        }
        Ok(())
    }
}

/// The bench's ports. Declared after the services they come from, dropped before the node.
struct BenchPorts {
    tick_out: Outbox<TickMsg>,
    plant_in: Inbox<PlantMsg>,
    meas_in: Inbox<MeasMsg>,
    est_in: Inbox<EstimateMsg>,
    cmd_in: Inbox<CommandMsg>,
}

impl BenchPorts {
    /// Drains the recorder subscribers (never blocks).
    #[inline]
    fn drain(&self, rec: &mut Collector) -> Result<(), MpError> {
        let p = |e: String| MpError::Protocol(format!("bench: {e}"));
        while let Some(m) = self.plant_in.try_recv().map_err(p)? {
            rec.plant(&m)?;
        }
        while let Some(m) = self.meas_in.try_recv().map_err(p)? {
            rec.meas(&m)?;
        }
        while let Some(m) = self.est_in.try_recv().map_err(p)? {
            rec.est(&m)?;
        }
        Ok(())
    }
}

struct Services {
    tick: TopicServices<TickMsg>,
    plant: TopicServices<PlantMsg>,
    meas: TopicServices<MeasMsg>,
    est: TopicServices<EstimateMsg>,
    cmd: TopicServices<CommandMsg>,
}

impl Services {
    fn missing(&self) -> Option<String> {
        let mut missing = Vec::new();
        let mut check = |topic: Topic, c: qc_runtime::ports::PortCounts| {
            let e = expected_counts(topic);
            if c != e {
                missing.push(format!(
                    "{}: {}/{} publishers, {}/{} subscribers, {}/{} notifiers, {}/{} listeners",
                    topic.name(),
                    c.publishers,
                    e.publishers,
                    c.subscribers,
                    e.subscribers,
                    c.notifiers,
                    e.notifiers,
                    c.listeners,
                    e.listeners
                ));
            }
        };
        check(Topic::Tick, self.tick.counts());
        check(Topic::Plant, self.plant.counts());
        check(Topic::Meas, self.meas.counts());
        check(Topic::Estimate, self.est.counts());
        check(Topic::Command, self.cmd.counts());
        (!missing.is_empty()).then(|| missing.join("; "))
    }

    /// The stages that have not opened their output ports (a stage opens its inputs first,
    /// then its output), as `stage controller did not connect; ` (empty when all did).
    fn unconnected_stages(&self) -> String {
        let outputs = [
            (StageName::Plant, self.plant.counts()),
            (StageName::Sensor, self.meas.counts()),
            (StageName::Estimator, self.est.counts()),
            (StageName::Controller, self.cmd.counts()),
        ];
        outputs
            .iter()
            .filter(|(_, c)| c.publishers == 0 || c.notifiers == 0)
            .map(|(r, _)| format!("stage {r} did not connect; "))
            .collect()
    }
}

/// The stage that should have produced tick `k` but did not, from what the bench received.
fn stalled_stage(rec: &Collector, k: Tick) -> StageName {
    if rec.next[0] <= k {
        StageName::Plant
    } else if rec.next[1] <= k {
        StageName::Sensor
    } else if rec.next[2] <= k {
        StageName::Estimator
    } else {
        StageName::Controller
    }
}

/// The command that starts stage `role`: the scenario's replacement (a program and its first
/// arguments), or the stage program's built-in stage (`PROGRAM stage ROLE`). The stage options
/// follow. Also returns the program, to name it in errors.
fn stage_command(scn: &Scenario, role: StageName, stage_program: &Path) -> (Command, PathBuf) {
    match scn.stages.get(role) {
        Some(over) => {
            let argv = over.argv();
            let mut cmd = Command::new(&argv[0]);
            cmd.args(&argv[1..]);
            (cmd, PathBuf::from(&argv[0]))
        }
        None => {
            let mut cmd = Command::new(stage_program);
            cmd.arg("stage").arg(role.name());
            (cmd, stage_program.to_path_buf())
        }
    }
}

/// Runs `scn` across the four stage processes. `scenario_toml_path` is the (resolved) scenario
/// file the stages read; it must describe the same scenario as `scn`.
pub fn run_multiprocess(
    scn: &Scenario,
    scenario_toml_path: &Path,
    opts: &MpOptions,
) -> Result<MpOutcome, MpError> {
    hygiene::quiet_iceoryx2_logging();
    let run_id = opts.run_id.clone().unwrap_or_else(RunNames::fresh_id);
    let names = RunNames::new(&run_id).map_err(MpError::Setup)?;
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
    let cfg = names.iox_config().map_err(MpError::Setup)?;

    // Stale resources: dead runs of other (killed) benches, and dead nodes of our own prefix.
    let _ = hygiene::sweep_dead_runs(&iox_base(), &run_id);
    let census = hygiene::remove_dead_nodes(&cfg);
    if census.alive > 0 {
        return Err(MpError::Setup(format!(
            "run id {run_id} is in use by {} live iceoryx2 nodes",
            census.alive
        )));
    }
    let _ = hygiene::finish_run(&names);

    let term = rt::scoped_termination_flags().map_err(MpError::Setup)?;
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

fn run_inner(
    scn: &Scenario,
    scenario_toml_path: &Path,
    opts: &MpOptions,
    names: &RunNames,
) -> Result<MpOutcome, MpError> {
    let mut warnings = Vec::new();
    let setup = |e: String| MpError::Setup(e);
    hygiene::prepare_run_root(names).map_err(setup)?;
    let node = create_node(names, "qc-bench").map_err(setup)?;
    hygiene::restrict_global_mgmt(names).map_err(setup)?;
    let svc = Services {
        tick: open_topic::<TickMsg>(&node, names).map_err(setup)?,
        plant: open_topic::<PlantMsg>(&node, names).map_err(setup)?,
        meas: open_topic::<MeasMsg>(&node, names).map_err(setup)?,
        est: open_topic::<EstimateMsg>(&node, names).map_err(setup)?,
        cmd: open_topic::<CommandMsg>(&node, names).map_err(setup)?,
    };
    let mut ports = BenchPorts {
        tick_out: Outbox::new(&svc.tick).map_err(setup)?,
        plant_in: Inbox::new(&svc.plant, false).map_err(setup)?,
        meas_in: Inbox::new(&svc.meas, false).map_err(setup)?,
        est_in: Inbox::new(&svc.est, false).map_err(setup)?,
        cmd_in: Inbox::new(&svc.cmd, true).map_err(setup)?,
    };

    // Spawn the four stages (own process group: a Ctrl-C at the terminal reaches the bench only,
    // which then ends the run cleanly).
    let cpu_of = |i: usize| (!opts.cpus.is_empty()).then(|| opts.cpus[i % opts.cpus.len()]);
    let mut children = Children { stages: Vec::new() };
    for (i, role) in StageName::ALL.iter().enumerate() {
        let (mut cmd, exe) = stage_command(scn, *role, &opts.stage_program);
        cmd.arg("--run-id")
            .arg(&names.run_id)
            .arg("--scenario")
            .arg(scenario_toml_path);
        if let Some(c) = cpu_of(i + 1) {
            cmd.arg("--cpu").arg(c.to_string());
        }
        if opts.fifo {
            cmd.arg("--fifo");
        }
        if opts.empty_stages {
            cmd.arg("--empty");
        }
        cmd.env(ENV_PARENT_PID, std::process::id().to_string());
        for (k, v) in &opts.stage_env {
            cmd.env(k, v);
        }
        cmd.stdin(Stdio::null());
        // A stage's stdout goes to the bench's stderr: the bench's stdout may carry JSON.
        if let Ok(fd) = std::io::stderr().as_fd().try_clone_to_owned() {
            cmd.stdout(Stdio::from(fd));
        }
        cmd.process_group(0);
        match cmd.spawn() {
            Ok(child) => children.stages.push(Stage {
                role: *role,
                child: Some(child),
                status: None,
            }),
            Err(e) => {
                return Err(MpError::Spawn {
                    stage: *role,
                    exe,
                    msg: e.to_string(),
                });
            }
        }
    }

    // The bench's own scheduling.
    let bench_rt = rt::RtOptions {
        cpu: cpu_of(0),
        // One below the stages: when the controller's command wakes both the plant and the
        // bench on one core, the plant (the end of the loop) runs first; the bench's release
        // is not delayed by it, since the ring is idle at every deadline.
        fifo: opts.fifo.then_some(rt::DEFAULT_FIFO_PRIORITY - 1),
        // With FIFO, as the stages do: no page fault of the bench's thread in the loop.
        mlock: opts.fifo,
        timer_slack_ns: 1,
    };
    for w in rt::apply(&bench_rt).map_err(setup)? {
        eprintln!("bench: warning: {w}");
        warnings.push(w);
    }

    // Spinners keep the ring's CPUs awake for the run (stopped when this function returns).
    let _spinners = if opts.idle_spin && !opts.cpus.is_empty() {
        let (sp, w) = rt::IdleSpinners::start(&opts.cpus);
        for w in w {
            eprintln!("bench: warning: {w}");
            warnings.push(w);
        }
        Some(sp)
    } else {
        None
    };

    // Handshake: every port of every topic connected before tick 0 (history is 0: a sample sent
    // before its subscriber exists would be lost).
    let t_connect = Instant::now();
    while let Some(missing) = svc.missing() {
        if let Some((role, st)) = children.first_exited() {
            return Err(MpError::StageDied {
                stage: role,
                status: format!("{} during start-up", describe(&st)),
                tick: 0,
            });
        }
        if let Some(sig) = rt::termination_signal() {
            return Err(MpError::Interrupted {
                signal: sig,
                ticks: 0,
            });
        }
        if t_connect.elapsed() > opts.connect_timeout {
            let named = svc.unconnected_stages();
            return Err(MpError::Connect {
                missing: format!("{named}{missing}"),
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }

    let mut rec = Collector::new(scn.max_ticks() as usize);
    let mut stream = Stream {
        tx: opts.sink.as_ref(),
        sent: 0,
    };
    let out = schedule(scn, opts, &mut ports, &mut children, &mut rec, &mut stream);
    if out.is_err() {
        // Log every tick the ring completed before the failure (nothing recorded is lost).
        let _ = ports.drain(&mut rec);
        let done = rec.physics_complete();
        let _ = stream.push(&rec, done);
    }
    match out {
        Ok((n, missed, wall_ns)) => {
            // The stop message went round: the stages exit by themselves.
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
                            tick: n,
                        });
                    }
                }
            }
            let mut records = std::mem::take(&mut rec.records);
            let mut timing = std::mem::take(&mut rec.timing);
            records.truncate(n as usize);
            timing.truncate(n as usize);
            drop(ports);
            drop(svc);
            drop(node);
            Ok(MpOutcome {
                run_id: names.run_id.clone(),
                records,
                timing,
                missed_deadlines: missed,
                wall_ns,
                warnings,
            })
        }
        Err(e) => {
            children.terminate_all();
            // A child that was killed, or that failed with a message of its own, is the cause
            // to report when the bench only saw the consequence.
            Err(e)
        }
    }
}

/// Waits for command `k`, looking at the children, the flags and the watchdog every slice.
/// Returns the message and the receive time.
#[inline]
fn wait_command(
    ports: &BenchPorts,
    rec: &mut Collector,
    children: &mut Children,
    k: Tick,
    released_ns: u64,
    watchdog: Duration,
    finish_on_signal: bool,
) -> Result<(CommandMsg, u64), MpError> {
    let slice = CHECK_SLICE.min(watchdog);
    loop {
        match ports
            .cmd_in
            .wait(slice)
            .map_err(|e| MpError::Protocol(format!("bench: {e}")))?
        {
            Ok(m) => return Ok((m, rt::now_ns())),
            Err(WaitEnd::Timeout) | Err(WaitEnd::Interrupted) => {}
        }
        if let Some((role, st)) = children.first_exited() {
            return Err(MpError::StageDied {
                stage: role,
                status: describe(&st),
                tick: k,
            });
        }
        if !finish_on_signal {
            if let Some(sig) = rt::termination_signal() {
                return Err(MpError::Interrupted {
                    signal: sig,
                    ticks: k,
                });
            }
        }
        let waited = rt::now_ns().saturating_sub(released_ns);
        if waited > watchdog.as_nanos() as u64 {
            ports.drain(rec)?;
            let stopped = children.stopped();
            let stage = stopped.unwrap_or_else(|| stalled_stage(rec, k));
            return Err(MpError::Watchdog {
                stage,
                tick: k,
                waited: Duration::from_nanos(waited),
                stopped: stopped.is_some(),
            });
        }
    }
}

type Scheduled = (u64, u64, u64);

/// The scheduler loop. On success the stop message has gone round the ring.
fn schedule(
    scn: &Scenario,
    opts: &MpOptions,
    ports: &mut BenchPorts,
    children: &mut Children,
    rec: &mut Collector,
    stream: &mut Stream,
) -> Result<Scheduled, MpError> {
    let max_ticks = scn.max_ticks() as usize;
    let tau = scn.tau_ns();
    let mut end = scn.run_end();
    let paced = opts.pace == Pace::Realtime;
    let spin_ns = opts.spin_us * 1000;
    let proto = |e: String| MpError::Protocol(format!("bench: {e}"));
    let t0 = rt::now_ns() + 2 * tau;
    let mut missed = 0u64;
    let mut first_release = 0u64;
    let mut last_cmd_ns = 0u64;
    let mut k: Tick = 0;
    let mut interrupted: Option<i32> = None;
    loop {
        let deadline = if paced { t0 + k * tau } else { 0 };
        if paced {
            while !rt::wait_until_ns(deadline, spin_ns) {
                if rt::termination_signal().is_some() {
                    break;
                }
            }
        }
        if let Some(sig) = rt::termination_signal() {
            interrupted = Some(sig);
            break;
        }
        let release_ns = rt::now_ns();
        if k == 0 {
            first_release = release_ns;
        }
        let hdr = Header {
            tick: k,
            publish_ns: release_ns,
            input_recv_ns: 0,
            cmd_recv_ns: 0,
            flags: 0,
            _pad: 0,
        };
        ports
            .tick_out
            .publish(TickMsg::make(hdr, deadline))
            .map_err(proto)?;
        rec.timing[k as usize].deadline_ns = deadline;
        rec.timing[k as usize].release_ns = release_ns;
        // Record the ticks before while the ring works on this one, and stream the completed
        // ones to the log.
        ports.drain(rec)?;
        stream.push(rec, rec.complete())?;
        // The tick in flight is completed even after a SIGINT: the ring then stops cleanly.
        let (c, recv_ns) = wait_command(ports, rec, children, k, release_ns, opts.watchdog, true)?;
        if c.hdr.tick != k || c.hdr.flags & FLAG_STOP != 0 {
            return Err(MpError::Protocol(format!(
                "bench: topic command: expected tick {k}, got tick {}{}",
                c.hdr.tick,
                if c.hdr.flags & FLAG_STOP != 0 {
                    " (stop)"
                } else {
                    ""
                }
            )));
        }
        rec.cmd(&c)?;
        last_cmd_ns = recv_ns;
        if paced && recv_ns > deadline + tau {
            missed += 1;
        }
        if let Some(p) = &opts.progress {
            p.store(k + 1, Ordering::Relaxed);
        }
        let last = match opts.ticks {
            Some(n) => k + 1 >= n,
            None => end.is_last(k, c.body.active),
        };
        if last {
            k += 1;
            break;
        }
        k += 1;
        if k as usize >= max_ticks {
            return Err(MpError::Protocol(format!(
                "bench: the run did not end within the scenario's {max_ticks} ticks"
            )));
        }
    }
    let n = k;
    let wall_ns = last_cmd_ns.saturating_sub(first_release);

    // Stop: tick n with FLAG_STOP goes round the ring; the controller's stop comes back.
    let stop_ns = rt::now_ns();
    let hdr = Header {
        tick: n,
        publish_ns: stop_ns,
        input_recv_ns: 0,
        cmd_recv_ns: 0,
        flags: FLAG_STOP,
        _pad: 0,
    };
    ports
        .tick_out
        .publish(TickMsg::make(hdr, 0))
        .map_err(proto)?;
    let (c, _) = wait_command(ports, rec, children, n, stop_ns, STOP_GRACE, true)?;
    if c.hdr.flags & FLAG_STOP == 0 {
        return Err(MpError::Protocol(format!(
            "bench: topic command: expected the stop message, got tick {}",
            c.hdr.tick
        )));
    }
    rec.cmd(&c)?;
    ports.drain(rec)?;
    if n > 0 {
        let last = &mut rec.timing[n as usize - 1];
        if rec.stop_cmd_recv_ns != 0 {
            last.cmd_recv_ns = rec.stop_cmd_recv_ns;
        }
    }
    // Exactly one sample per topic per tick, and every stop message seen.
    let counts = [rec.next[0], rec.next[1], rec.next[2], rec.next[3]];
    if counts.iter().any(|&c| c != n)
        || !(rec.plant_stopped && rec.meas_stopped && rec.est_stopped && rec.cmd_stopped)
    {
        return Err(MpError::Protocol(format!(
            "bench: lost samples: {n} ticks but plant {}, meas {}, estimate {}, command {} samples",
            counts[0], counts[1], counts[2], counts[3]
        )));
    }
    stream.push(rec, n)?;
    if let Some(signal) = interrupted {
        children.wait_all(Instant::now() + STOP_GRACE);
        return Err(MpError::Interrupted { signal, ticks: n });
    }
    Ok((n, missed, wall_ns))
}
