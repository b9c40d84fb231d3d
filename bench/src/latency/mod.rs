//! `bench latency`: the loop latency and jitter of the real stages, measured side by side with a
//! baseline: the identical ring of processes and channels with empty stages (`--empty`: no math,
//! default bodies), i.e. iceoryx2's transport and the wake-ups alone.
//!
//! The rings are run in alternating rounds (ABBA order: round 1 baseline then bench, round 2
//! bench then baseline, ...), each round `duration / rounds` seconds per ring, so that a drift of
//! the machine's load falls on both. The timing of all rounds of a ring is pooled into one
//! hdrhistogram per quantity (see [`crate::timing`]).
//!
//! With `--recorder on` the bench ring streams every tick to an MCAP log on the recorder's
//! thread, as `bench run` does (kept off the ring's CPUs when the ring is pinned); `both` runs
//! the bench ring twice per round, with and without the recorder, to show what recording costs.
//! The baseline never records: it is the transport floor.
//!
//! `--live` adds a ring: the bench ring (recorded as the bench ring is) with a live server on a
//! free loopback port and one viewer connected to it that subscribes to every channel and reads
//! everything (`crate::live::client`), the server and the viewer on the CPUs the ring does not
//! use: the cost of watching a run live, side by side with the same ring unwatched.
//!
//! `--vs SCENARIO` adds a third ring to every round, another workload under the same settings
//! (e.g. a controller written in Python against the same law in Rust), recorded like the bench
//! ring, so that one invocation compares the two and the bare transport.

use crate::attribution::Attribution;
use crate::load::{Load, LoadIntensity, LoadSpec};
use crate::mcap_log::{RecordStats, Recorder};
use crate::orchestrator::{cpus_off_ring, run_multiprocess, MpOptions, Pace};
use crate::platform::{PlatformProbe, PlatformRecord};
use crate::report::LatencyData;
use crate::timing::{Percentiles, TimingStats};
use qc_scenario::Scenario;
use qc_wire::TickTiming;
use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicU64;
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
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "on" => Ok(RecorderMode::On),
            "off" => Ok(RecorderMode::Off),
            "both" => Ok(RecorderMode::Both),
            _ => Err(format!("recorder {s:?}: expected on, off or both")),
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
    /// Show a progress bar on stderr (when it is a terminal).
    pub progress: bool,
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
        if r % 2 == 1 {
            rings.reverse();
        }
        rings
    }

    /// The rings in display order: bench first, baseline last.
    pub fn rings(&self) -> Vec<Ring> {
        let mut r = self.order(0);
        r.reverse();
        r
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
}

impl LatencyRun {
    pub fn get(&self, ring: Ring) -> Option<&RingResult> {
        self.results.iter().find(|r| r.ring == ring)
    }

    /// The attribution of a ring's missed and over-threshold ticks.
    pub fn attribution(&self, opts: &LatencyOptions, r: &RingResult) -> Attribution {
        crate::attribution::attribute(
            &r.timing,
            &r.missed_ticks,
            self.platform.as_ref(),
            opts.threshold_us * 1000,
            opts.stall_us * 1000,
        )
    }
}

/// The folder of the run's files: `--out`, else a private temporary folder (0700, an
/// unpredictable name) removed when the returned guard drops.
fn run_dir(opts: &LatencyOptions) -> Result<(PathBuf, Option<tempfile::TempDir>), String> {
    match &opts.out {
        Some(d) => {
            std::fs::create_dir_all(d)
                .map_err(|e| format!("{}: cannot create: {e}", d.display()))?;
            Ok((d.clone(), None))
        }
        None => {
            let t = crate::private_tmp::dir("qcbench-latency-")?;
            Ok((t.path().to_path_buf(), Some(t)))
        }
    }
}

/// Runs the benchmark: `rounds` rounds of every ring. A ring that fails ends the benchmark with
/// an error naming the ring, the round and the cause.
pub fn run(opts: &LatencyOptions) -> Result<LatencyRun, String> {
    let (dir, _temporary) = run_dir(opts)?;
    let scn_path = dir.join("scenario.resolved.toml");
    std::fs::write(&scn_path, &opts.resolved)
        .map_err(|e| format!("{}: cannot write: {e}", scn_path.display()))?;
    let vs_path = dir.join("scenario.vs.resolved.toml");
    if let Some((_, resolved)) = &opts.vs {
        std::fs::write(&vs_path, resolved)
            .map_err(|e| format!("{}: cannot write: {e}", vs_path.display()))?;
    }
    run_rounds(opts, &dir, &[scn_path.as_path(), vs_path.as_path()])
}

/// `scn_paths`: the bench ring's resolved scenario, then the `--vs` ring's.
fn run_rounds(
    opts: &LatencyOptions,
    dir: &Path,
    scn_paths: &[&Path; 2],
) -> Result<LatencyRun, String> {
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
    let bar = if opts.progress {
        indicatif::ProgressBar::new(total * ticks)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} {msg} [{bar:30}] {pos}/{len} ticks, {elapsed} (eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let mut done_ticks = 0u64;
    // The load, then the platform thread: both run through every round of every ring.
    let load = Load::start(&opts.load)?;
    let platform = if opts.platform {
        // Room for every ring's ticks plus 3 s of set-up per ring and round.
        let cap = (total * (ticks + 3000)) as usize;
        Some(PlatformProbe::start(
            opts.cpus.first().copied(),
            opts.fifo.then_some(qc_runtime::rt::DEFAULT_FIFO_PRIORITY),
            qc_stages::params::TAU_NS,
            cap,
        )?)
    } else {
        None
    };
    let res = rings_loop(
        opts,
        dir,
        scn_paths,
        &bar,
        &mut results,
        ticks,
        rounds,
        &mut done_ticks,
    );
    let platform = platform.map(PlatformProbe::stop);
    let load = load.stop();
    res?;
    let load = load?;
    bar.finish_and_clear();
    Ok(LatencyRun {
        results,
        platform,
        load,
    })
}

/// Every round of every ring, pooled into `results`.
#[allow(clippy::too_many_arguments)]
fn rings_loop(
    opts: &LatencyOptions,
    dir: &Path,
    scn_paths: &[&Path; 2],
    bar: &indicatif::ProgressBar,
    results: &mut [RingResult],
    ticks: u64,
    rounds: u32,
    done_ticks: &mut u64,
) -> Result<(), String> {
    for r in 0..rounds {
        for ring in opts.order(r) {
            bar.set_message(format!("round {}/{rounds}: {}", r + 1, ring.label()));
            let progress = Arc::new(AtomicU64::new(0));
            let watcher = (!bar.is_hidden()).then(|| {
                let p = progress.clone();
                let bar = bar.clone();
                let base = *done_ticks;
                let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
                let s2 = stop.clone();
                let h = std::thread::spawn(move || {
                    while !s2.load(std::sync::atomic::Ordering::Relaxed) {
                        bar.set_position(base + p.load(std::sync::atomic::Ordering::Relaxed));
                        std::thread::sleep(Duration::from_millis(200));
                    }
                });
                (stop, h)
            });
            let out = run_ring(opts, ring, r, ticks, dir, scn_paths, progress);
            if let Some((stop, h)) = watcher {
                stop.store(true, std::sync::atomic::Ordering::Relaxed);
                let _ = h.join();
            }
            let out = out.map_err(|e| {
                bar.abandon();
                format!("{} ring, round {}: {e}", ring.key(), r + 1)
            })?;
            *done_ticks += ticks;
            bar.set_position(*done_ticks);
            let slot = results
                .iter_mut()
                .find(|x| x.ring == ring)
                .ok_or("internal: ring missing")?;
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

fn run_ring(
    opts: &LatencyOptions,
    ring: Ring,
    round: u32,
    ticks: u64,
    dir: &Path,
    scn_paths: &[&Path; 2],
    progress: Arc<AtomicU64>,
) -> Result<RingResult, String> {
    let (scenario, resolved, scn_path) = match (&opts.vs, ring) {
        (Some((s, text)), Ring::Vs) => (s, text, scn_paths[1]),
        _ => (&opts.scenario, &opts.resolved, scn_paths[0]),
    };
    let record = ring_records(opts, ring);
    let recorder = if record {
        let path = dir.join(format!("round{}-{}.mcap", round + 1, ring.key()));
        let meta = crate::logcmd::run_meta(
            scenario,
            resolved,
            resolved,
            &format!("bench latency, {} round {}", ring.key(), round + 1),
        );
        Some(
            Recorder::start_on(
                &path,
                &meta,
                crate::logcmd::RECORDER_CAPACITY,
                &cpus_off_ring(&opts.cpus),
            )
            .map_err(|e| e.to_string())?,
        )
    } else {
        None
    };
    let live = if ring == Ring::Live {
        let meta = crate::logcmd::run_meta(
            scenario,
            resolved,
            resolved,
            &format!("bench latency, {} round {}", ring.key(), round + 1),
        );
        let off = cpus_off_ring(&opts.cpus);
        let srv = crate::live::LiveServer::start("127.0.0.1:0", &meta, &off)?;
        let viewer = crate::live::client::spawn_viewer(srv.local_addr(), &off, 0)?;
        srv.wait_for_viewer(|| false);
        Some((srv, viewer))
    } else {
        None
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
        sink: recorder.as_ref().map(|r| r.sender()),
        live: live.as_ref().map(|(srv, _)| srv.sender()),
        ..MpOptions::default()
    };
    let out = run_multiprocess(scenario, scn_path, &mp).map_err(|e| e.to_string())?;
    drop(mp);
    let (mut live_received, mut live_sent, mut live_dropped) = (0, 0, 0);
    if let Some((srv, viewer)) = live {
        let st = srv.finish(&json!({"mode": "bench latency", "ticks": out.records.len()}));
        let got = viewer
            .join()
            .map_err(|_| "the live viewer panicked".to_string())??;
        live_received = got.counts.values().sum();
        live_sent = st.viewers.iter().map(|v| v.sent).sum();
        live_dropped = st.viewers.iter().map(|v| v.dropped).sum::<u64>() + st.handover_dropped;
    }
    let mut blocked = 0;
    let mut bytes = 0;
    if let Some(rec) = recorder {
        let path = rec.path().to_path_buf();
        let stats: RecordStats = rec
            .finish(&json!({"mode": "bench latency", "ticks": out.records.len()}))
            .map_err(|e| e.to_string())?;
        stats
            .check_complete()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        blocked = stats.sender_blocked;
        bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    }
    Ok(RingResult {
        ring,
        timing: out.timing,
        missed_deadlines: out.missed_deadlines,
        missed_ticks: out.missed_ticks.iter().map(|&k| k as usize).collect(),
        wall_ns: out.wall_ns,
        recorder_blocked: blocked,
        log_bytes: bytes,
        live_received,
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
        Ring::Baseline => false,
    }
}

mod json;
mod markdown;
mod rows;
#[cfg(test)]
mod tests;
mod text;

pub use json::*;
pub use markdown::*;
use rows::*;
pub use text::*;
