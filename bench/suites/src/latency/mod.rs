//! `bench latency`: the loop latency and jitter of the real stages, measured side by side with a
//! baseline: the identical ring of processes and channels with empty stages (`--empty`: no math,
//! default bodies), i.e. iceoryx2's transport and the wake-ups alone.
//!
//! The rings are run in alternating rounds (ABBA order: round 1 baseline then bench, round 2
//! bench then baseline, ...), each round `duration / rounds` seconds per ring, so that a drift of
//! the machine's load falls on both. The timing of all rounds of a ring is pooled into one
//! hdrhistogram per quantity (see [`qc_analysis::timing`]).
//!
//! With `--recorder on` the bench ring streams every tick to an MCAP log on the recorder's
//! thread, as `bench run` does (kept off the ring's CPUs when the ring is pinned); `both` runs
//! the bench ring twice per round, with and without the recorder, to show what recording costs.
//! The baseline never records: it is the transport floor.
//!
//! `--live` adds a ring: the bench ring (recorded as the bench ring is) with a live server on a
//! free loopback port and one viewer connected to it that subscribes to every channel and reads
//! everything (`qc_live::client`), the server and the viewer on the CPUs the ring does not
//! use: the cost of watching a run live, side by side with the same ring unwatched.
//!
//! `--vs SCENARIO` adds a third ring to every round, another workload under the same settings
//! (e.g. a controller written in Python against the same law in Rust), recorded like the bench
//! ring, so that one invocation compares the two and the bare transport.

mod error;
pub use error::{LatencyError, UnknownRecorder};

use qc_analysis::attribution::Attribution;
use qc_analysis::platform::PlatformRecord;
use qc_analysis::progress::Progress;
use qc_analysis::summary::RunSummary;
use qc_analysis::timing::{Percentiles, TimingStats};
use qc_log::TickTiming;
use qc_report::LatencyData;
use qc_scenario::Scenario;
use qc_session::load::{LoadIntensity, LoadSpec};
use qc_session::orchestrator::{MpOptions, Pace};
use qc_session::{Attachments, LiveSpec, Plan, PlatformSpec, RunDir, Session};
use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Whether the bench ring records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecorderMode {
    On,
    Off,
    /// Both: the bench ring runs with and without the recorder.
    Both,
}

impl std::str::FromStr for RecorderMode {
    type Err = UnknownRecorder;
    fn from_str(s: &str) -> Result<Self, UnknownRecorder> {
        match s {
            "on" => Ok(RecorderMode::On),
            "off" => Ok(RecorderMode::Off),
            "both" => Ok(RecorderMode::Both),
            _ => Err(UnknownRecorder { text: s.into() }),
        }
    }
}

/// One ring of the benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ring {
    /// Empty stages, no recorder.
    Baseline,
    /// The real stages; `recorder`: streaming to an MCAP log.
    Bench { recorder: bool },
    /// The `--vs` workload (recorded unless `--recorder off`).
    Vs,
    /// `--live`: the bench ring (recorded unless `--recorder off`) served live to one
    /// connected viewer.
    Live,
    /// The bare Zenoh ring beside a `--vs` workload that bridges a stage (`qc-bridge ping`
    /// against the same host: [`remote`]). Its round trips are kept in [`LatencyRun::remote`],
    /// not as a ring of ticks.
    Zenoh,
}

impl Ring {
    /// The key in the JSON output.
    pub fn key(self) -> &'static str {
        match self {
            Ring::Baseline => "baseline",
            Ring::Bench { recorder: true } => "bench",
            Ring::Bench { recorder: false } => "bench_no_recorder",
            Ring::Vs => "vs",
            Ring::Live => "bench_live",
            Ring::Zenoh => "zenoh",
        }
    }
    /// The label in tables and figures.
    pub fn label(self) -> &'static str {
        match self {
            Ring::Baseline => "baseline (empty stages)",
            Ring::Bench { recorder: true } => "bench (recorder on)",
            Ring::Bench { recorder: false } => "bench (recorder off)",
            Ring::Vs => "vs (--vs workload)",
            Ring::Live => "bench (live viewer)",
            Ring::Zenoh => "bare Zenoh (qc-bridge ping)",
        }
    }
}

/// Settings of a latency benchmark.
#[derive(Debug, Clone)]
pub struct LatencyOptions {
    /// The bench ring's workload.
    pub scenario: Scenario,
    /// The resolved scenario text (what the stages read).
    pub resolved: String,
    /// `--vs`: a second workload and its resolved text, run as a third ring.
    pub vs: Option<(Scenario, String)>,
    /// Seconds per ring (all rounds together).
    pub duration_s: f64,
    pub rounds: u32,
    pub pace: Pace,
    pub cpus: Vec<usize>,
    pub fifo: bool,
    pub spin_us: u64,
    pub idle_spin: bool,
    pub watchdog: Duration,
    pub recorder: RecorderMode,
    /// Add the [`Ring::Live`] ring.
    pub live: bool,
    /// Keep the logs of the recorded rounds here (default: a temporary folder, removed).
    pub out: Option<PathBuf>,
    /// `--load`: background workers running through every round of every ring.
    pub load: Vec<LoadSpec>,
    /// Run the platform thread ([`crate::platform`]) beside the rings.
    pub platform: bool,
    /// Ticks whose deadline -> command at the plant exceeds this are attributed too (µs).
    pub threshold_us: u64,
    /// A platform wake-up later than this is a stall (µs).
    pub stall_us: u64,
}

impl LatencyOptions {
    /// Ticks per round and ring.
    pub fn ticks_per_round(&self) -> u64 {
        ((self.duration_s * 1000.0).round() as u64 / self.rounds.max(1) as u64).max(1)
    }

    /// The rings, in the order of round `r` (0-based): ABBA.
    pub fn order(&self, r: u32) -> Vec<Ring> {
        let mut rings = vec![Ring::Baseline];
        match self.recorder {
            RecorderMode::On => rings.push(Ring::Bench { recorder: true }),
            RecorderMode::Off => rings.push(Ring::Bench { recorder: false }),
            RecorderMode::Both => {
                rings.push(Ring::Bench { recorder: false });
                rings.push(Ring::Bench { recorder: true });
            }
        }
        if self.live {
            rings.push(Ring::Live);
        }
        if self.vs.is_some() {
            rings.push(Ring::Vs);
        }
        if self.bridged().is_some() {
            rings.push(Ring::Zenoh);
        }
        if r % 2 == 1 {
            rings.reverse();
        }
        rings
    }

    /// The rings of ticks in display order: bench first, baseline last (the bare Zenoh ring
    /// has none: [`LatencyRun::remote`]).
    pub fn rings(&self) -> Vec<Ring> {
        let mut r = self.order(0);
        r.retain(|&x| x != Ring::Zenoh);
        r.reverse();
        r
    }

    /// The stage the `--vs` workload runs through qc-bridge, if any.
    pub fn bridged(&self) -> Option<BridgedStage> {
        self.vs.as_ref().and_then(|(s, _)| bridged_stage(s))
    }
}

/// The pooled result of one ring over all rounds.
#[derive(Debug, Clone)]
pub struct RingResult {
    pub ring: Ring,
    pub timing: Vec<TickTiming>,
    pub missed_deadlines: u64,
    /// Indices into `timing` of the ticks that missed their deadline.
    pub missed_ticks: Vec<usize>,
    pub wall_ns: u64,
    /// Recorder back-pressure events (recorded rings).
    pub recorder_blocked: u64,
    /// MCAP bytes written (recorded rings).
    pub log_bytes: u64,
    /// The live ring: messages the viewer received, and the server's count of messages
    /// sent to it and dropped for it (plus ticks dropped at the hand-over).
    pub live_received: u64,
    pub live_sent: u64,
    pub live_dropped: u64,
    pub warnings: Vec<String>,
}

impl RingResult {
    pub fn stats(&self) -> TimingStats {
        TimingStats::from_ticks(
            &self.timing,
            self.missed_deadlines,
            self.wall_ns,
            qc_stages::params::TAU_NS,
        )
    }
}

/// The whole benchmark.
#[derive(Debug, Clone)]
pub struct LatencyRun {
    pub results: Vec<RingResult>,
    /// The platform thread's wake-ups through all rounds (None: not run).
    pub platform: Option<PlatformRecord>,
    /// The load's measured intensity (empty: no load).
    pub load: Vec<LoadIntensity>,
    /// A bridged `--vs` stage: the bare Zenoh ring and the bridged round trips (None: no
    /// bridged stage).
    pub remote: Option<RemoteResult>,
}

impl LatencyRun {
    pub fn get(&self, ring: Ring) -> Option<&RingResult> {
        self.results.iter().find(|r| r.ring == ring)
    }

    /// The attribution of a ring's missed and over-threshold ticks.
    pub fn attribution(&self, opts: &LatencyOptions, r: &RingResult) -> Attribution {
        qc_analysis::attribution::attribute(
            &r.timing,
            &r.missed_ticks,
            self.platform.as_ref(),
            opts.threshold_us * 1000,
            opts.stall_us * 1000,
        )
    }
}

/// Runs the benchmark: `rounds` rounds of every ring. A ring that fails ends the benchmark with
/// an error naming the ring, the round and the cause; its log is closed with the reason.
pub fn run(opts: &LatencyOptions, progress: &dyn Progress) -> Result<LatencyRun, LatencyError> {
    // `--out`, else a private temporary folder removed when this returns.
    let dir = RunDir::out_or_temporary(opts.out.as_deref(), "qcbench-latency-")?;
    let ticks = opts.ticks_per_round();
    let rounds = opts.rounds.max(1);
    let mut results: Vec<RingResult> = opts
        .rings()
        .into_iter()
        .map(|ring| RingResult {
            ring,
            timing: Vec::with_capacity((ticks * rounds as u64) as usize),
            missed_deadlines: 0,
            missed_ticks: Vec::new(),
            wall_ns: 0,
            recorder_blocked: 0,
            log_bytes: 0,
            live_received: 0,
            live_sent: 0,
            live_dropped: 0,
            warnings: Vec::new(),
        })
        .collect();
    let total = results.len() as u64 * rounds as u64;
    progress.start(total * ticks);
    let mut done_ticks = 0u64;
    let mut remote = opts.bridged().map(|b| RemoteResult {
        stage: Some(b),
        ..RemoteResult::default()
    });
    // The load and the platform thread run through every round of every ring.
    let mut watchers = Attachments::watchers(&Plan {
        load: opts.load.clone(),
        // Room for every ring's ticks plus 3 s of set-up per ring and round.
        platform: opts.platform.then(|| PlatformSpec {
            cpu: opts.cpus.first().copied(),
            fifo: opts.fifo.then_some(qc_rt::DEFAULT_FIFO_PRIORITY),
            capacity: (total * (ticks + 3000)) as usize,
        }),
        ..Plan::default()
    })?;
    let res = rings_loop(
        opts,
        &dir,
        progress,
        &mut results,
        &mut remote,
        ticks,
        rounds,
        &mut done_ticks,
    );
    if let Err(e) = res {
        watchers.abort(&e.to_string());
        return Err(e);
    }
    let watched = watchers.stop_watchers()?;
    progress.done();
    Ok(LatencyRun {
        results,
        platform: watched.platform,
        load: watched.load.unwrap_or_default(),
        remote,
    })
}

/// One round of one ring: its outcome (None for the bare Zenoh ring, whose round trips go
/// into `remote`), with `progress` counting its ticks.
fn run_round(
    opts: &LatencyOptions,
    ring: Ring,
    r: u32,
    ticks: u64,
    dir: &RunDir,
    remote: &mut Option<RemoteResult>,
    progress: Arc<AtomicU64>,
) -> Result<Option<RingResult>, LatencyError> {
    let no_stage = LatencyError::Internal("no bridged stage");
    match (ring, remote.as_mut()) {
        (Ring::Zenoh, Some(rem)) => {
            let b = rem.stage.clone().ok_or(no_stage)?;
            run_zenoh_ring(opts, &b, r, ticks, dir.path()).map(|rtt| {
                rem.zenoh_rtt_ns.extend(rtt);
                None
            })
        }
        (Ring::Vs, Some(rem)) => {
            let b = rem.stage.clone().ok_or(no_stage)?;
            let (path, env) = segments_env(dir.path(), r);
            run_ring(opts, ring, r, ticks, dir, progress, vec![env]).and_then(|out| {
                let (rtt, rows) = read_segments(&path, b.role, &out.timing)?;
                rem.bridged_rtt_ns.extend(rtt);
                rem.segments.extend(rows);
                Ok(Some(out))
            })
        }
        _ => run_ring(opts, ring, r, ticks, dir, progress, Vec::new()).map(Some),
    }
}

/// Every round of every ring, pooled into `results`.
#[allow(clippy::too_many_arguments)]
fn rings_loop(
    opts: &LatencyOptions,
    dir: &RunDir,
    bar: &dyn Progress,
    results: &mut [RingResult],
    remote: &mut Option<RemoteResult>,
    ticks: u64,
    rounds: u32,
    done_ticks: &mut u64,
) -> Result<(), LatencyError> {
    for r in 0..rounds {
        for ring in opts.order(r) {
            bar.note(&format!("round {}/{rounds}: {}", r + 1, ring.label()));
            let ticks_done = Arc::new(AtomicU64::new(0));
            let stop = std::sync::atomic::AtomicBool::new(false);
            let base = *done_ticks;
            let out = std::thread::scope(|scope| {
                if bar.watched() {
                    scope.spawn(|| {
                        while !stop.load(Ordering::Relaxed) {
                            bar.position(base + ticks_done.load(Ordering::Relaxed));
                            std::thread::sleep(Duration::from_millis(200));
                        }
                    });
                }
                let out = run_round(opts, ring, r, ticks, dir, remote, ticks_done.clone());
                stop.store(true, Ordering::Relaxed);
                out
            });
            let out = out.map_err(|e| {
                bar.failed();
                LatencyError::Ring {
                    ring: ring.key(),
                    round: r + 1,
                    source: Box::new(e),
                }
            })?;
            *done_ticks += ticks;
            bar.position(*done_ticks);
            let Some(out) = out else {
                continue;
            };
            let slot = results
                .iter_mut()
                .find(|x| x.ring == ring)
                .ok_or(LatencyError::Internal("ring missing"))?;
            let offset = slot.timing.len();
            slot.missed_ticks
                .extend(out.missed_ticks.iter().map(|k| offset + k));
            slot.timing.extend_from_slice(&out.timing);
            slot.missed_deadlines += out.missed_deadlines;
            slot.wall_ns += out.wall_ns;
            slot.recorder_blocked += out.recorder_blocked;
            slot.log_bytes += out.log_bytes;
            slot.live_received += out.live_received;
            slot.live_sent += out.live_sent;
            slot.live_dropped += out.live_dropped;
            slot.warnings.extend(out.warnings);
        }
    }
    Ok(())
}

/// One ring of one round, as a session: recorded and served live as the ring says.
fn run_ring(
    opts: &LatencyOptions,
    ring: Ring,
    round: u32,
    ticks: u64,
    dir: &RunDir,
    progress: Arc<AtomicU64>,
    stage_env: Vec<(String, String)>,
) -> Result<RingResult, LatencyError> {
    let (scenario, resolved, file) = match (&opts.vs, ring) {
        (Some((s, text)), Ring::Vs) => (s, text, "scenario.vs.resolved.toml"),
        _ => (&opts.scenario, &opts.resolved, "scenario.resolved.toml"),
    };
    let mp = MpOptions {
        pace: opts.pace,
        cpus: opts.cpus.clone(),
        fifo: opts.fifo,
        spin_us: opts.spin_us,
        idle_spin: opts.idle_spin,
        watchdog: opts.watchdog,
        progress: Some(progress),
        empty_stages: ring == Ring::Baseline,
        ticks: Some(ticks),
        stage_env,
        ..MpOptions::default()
    };
    let mut session = Session::ring(scenario, resolved, mp)
        .mode(format!("bench latency, {} round {}", ring.key(), round + 1))
        .in_dir(dir)
        .scenario_file(file);
    if ring_records(opts, ring) {
        session = session.record(&format!("round{}-{}.mcap", round + 1, ring.key()));
    }
    if ring == Ring::Live {
        session = session.live(LiveSpec::LoopbackViewer);
    }
    let report = session.run(|ran| {
        let ticks = ran.outcome.records().len();
        let summary = RunSummary {
            mode: Some("bench latency".into()),
            ticks: Some(ticks as u64),
            ..RunSummary::default()
        };
        Ok::<_, std::convert::Infallible>((summary, ()))
    })?;
    let closed = report.closed;
    let out = report
        .ran
        .outcome
        .into_ring()
        .ok_or(LatencyError::Internal("a latency ring ran in process"))?;
    let (blocked, bytes) = match &closed.log {
        Some((path, stats)) => (
            stats.sender_blocked,
            std::fs::metadata(path).map(|m| m.len()).unwrap_or(0),
        ),
        None => (0, 0),
    };
    let (live_sent, live_dropped) = closed.live.as_ref().map_or((0, 0), |st| {
        (
            st.viewers.iter().map(|v| v.sent).sum(),
            st.viewers.iter().map(|v| v.dropped).sum::<u64>() + st.handover_dropped,
        )
    });
    Ok(RingResult {
        ring,
        timing: out.timing,
        missed_deadlines: out.missed_deadlines,
        missed_ticks: out.missed_ticks.iter().map(|&k| k as usize).collect(),
        wall_ns: out.wall_ns,
        recorder_blocked: blocked,
        log_bytes: bytes,
        live_received: closed.viewer_received.unwrap_or(0),
        live_sent,
        live_dropped,
        warnings: out.warnings,
    })
}

/// Whether a ring streams to an MCAP log.
fn ring_records(opts: &LatencyOptions, ring: Ring) -> bool {
    match ring {
        Ring::Bench { recorder } => recorder,
        Ring::Vs | Ring::Live => opts.recorder != RecorderMode::Off,
        Ring::Baseline | Ring::Zenoh => false,
    }
}

mod json;
mod markdown;
mod remote;
mod rows;
#[cfg(test)]
mod tests;
mod text;

pub use json::*;
pub use markdown::*;
pub use remote::*;
use rows::*;
pub use text::*;
