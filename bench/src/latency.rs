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

fn run_dir(opts: &LatencyOptions) -> (PathBuf, bool) {
    match &opts.out {
        Some(d) => (d.clone(), false),
        None => (
            std::env::temp_dir().join(format!("qcbench-latency-{}", std::process::id())),
            true,
        ),
    }
}

/// Runs the benchmark: `rounds` rounds of every ring. A ring that fails ends the benchmark with
/// an error naming the ring, the round and the cause.
pub fn run(opts: &LatencyOptions) -> Result<LatencyRun, String> {
    let (dir, temporary) = run_dir(opts);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    let scn_path = dir.join("scenario.resolved.toml");
    std::fs::write(&scn_path, &opts.resolved)
        .map_err(|e| format!("{}: cannot write: {e}", scn_path.display()))?;
    let vs_path = dir.join("scenario.vs.resolved.toml");
    if let Some((_, resolved)) = &opts.vs {
        std::fs::write(&vs_path, resolved)
            .map_err(|e| format!("{}: cannot write: {e}", vs_path.display()))?;
    }
    let res = run_rounds(opts, &dir, &[scn_path.as_path(), vs_path.as_path()]);
    if temporary {
        let _ = std::fs::remove_dir_all(&dir);
    }
    res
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

// ---------------------------------------------------------------------------------------------
// Output

/// The quantities of the table and the JSON: (JSON key, label, accessor).
/// The JSON keys are those of [`TimingStats`]' serialization (dots: nested objects).
type Quantity = (&'static str, &'static str, fn(&TimingStats) -> Percentiles);

const QUANTITIES: [Quantity; 7] = [
    ("loop_latency", "loop (plant pub -> cmd at plant)", |s| {
        s.loop_latency
    }),
    ("hops.release_to_plant", "hop release -> plant", |s| {
        s.hops.release_to_plant
    }),
    ("hops.plant_to_sensor", "hop plant -> sensor", |s| {
        s.hops.plant_to_sensor
    }),
    ("hops.sensor_to_estimator", "hop sensor -> estimator", |s| {
        s.hops.sensor_to_estimator
    }),
    (
        "hops.estimator_to_controller",
        "hop estimator -> controller",
        |s| s.hops.estimator_to_controller,
    ),
    ("hops.controller_to_plant", "hop controller -> plant", |s| {
        s.hops.controller_to_plant
    }),
    (
        "release_jitter",
        "release jitter (release - deadline)",
        |s| s.release_jitter,
    ),
];

/// Deadline -> command at the plant (the whole tick, release jitter included; from the release
/// when unpaced), percentiles in µs: the quantity compared with the platform's wake-up latency.
pub fn tick_total(r: &RingResult) -> Percentiles {
    Percentiles::from_ns(
        r.timing
            .iter()
            .filter_map(|t| crate::attribution::segments(t).map(|s| s.iter().sum::<u64>())),
    )
}

/// One row of the layers table: layer, quantity, p50..max cells, misses.
struct LayerRow {
    layer: String,
    quantity: &'static str,
    cells: Vec<String>,
    misses: String,
}

/// The layers, each over the one below: the platform's wake-up latency, then per ring its tick
/// (deadline -> command at the plant), then the ratios baseline / platform and bench / baseline.
fn layer_rows(run: &LatencyRun) -> Vec<LayerRow> {
    let cells = |p: &Percentiles| COLS.iter().map(|(_, f)| fmt_us(p, *f)).collect::<Vec<_>>();
    let ratios = |a: &Percentiles, b: &Percentiles| {
        COLS.iter()
            .map(|(_, f)| {
                fmt_ratio(
                    (a.count > 0 && b.count > 0)
                        .then(|| ratio(f(a), f(b)))
                        .flatten(),
                )
            })
            .collect::<Vec<_>>()
    };
    let mut rows = Vec::new();
    let plat = run.platform.as_ref().map(|p| p.percentiles());
    if let (Some(p), Some(rec)) = (&plat, &run.platform) {
        rows.push(LayerRow {
            layer: "platform (timer thread)".into(),
            quantity: "wake-up latency",
            cells: cells(p),
            misses: format!("{} overruns", rec.overruns),
        });
    }
    let mut stats: Vec<(Ring, Percentiles, u64)> = run
        .results
        .iter()
        .map(|r| (r.ring, tick_total(r), r.missed_deadlines))
        .collect();
    stats.reverse(); // baseline first, then the bench rings: layer on layer
    for (ring, p, missed) in &stats {
        rows.push(LayerRow {
            layer: ring.label().into(),
            quantity: "deadline -> cmd at plant",
            cells: cells(p),
            misses: format!("{missed} missed"),
        });
    }
    let base = stats.iter().find(|x| x.0 == Ring::Baseline).map(|x| x.1);
    if let (Some(p), Some(b)) = (&plat, &base) {
        rows.push(LayerRow {
            layer: "ratio baseline / platform".into(),
            quantity: "",
            cells: ratios(b, p),
            misses: String::new(),
        });
    }
    if let Some(b) = &base {
        for (ring, p, _) in stats.iter().filter(|x| x.0 != Ring::Baseline) {
            rows.push(LayerRow {
                layer: format!("ratio {}", short(*ring)),
                quantity: "",
                cells: ratios(p, b),
                misses: String::new(),
            });
        }
    }
    rows
}

/// The per-cause lines: (ring label, misses summary, over-threshold summary).
fn cause_rows(opts: &LatencyOptions, run: &LatencyRun) -> Vec<(String, String, String)> {
    run.results
        .iter()
        .map(|r| {
            let a = run.attribution(opts, r);
            (
                r.ring.label().to_string(),
                a.summary(true),
                a.summary(false),
            )
        })
        .collect()
}

/// A ring in the JSON: the shape of `bench run --json`'s `timing` ([`TimingStats`]: `loop_latency`,
/// `hops.*`, `stage.*`, `release_jitter`, each `{count, p50, p90, p99, p999, max}` in µs), plus
/// the ring's own counters.
fn ring_json(r: &RingResult) -> Value {
    let mut v = serde_json::to_value(r.stats()).unwrap_or(Value::Null);
    if let Value::Object(o) = &mut v {
        if matches!(r.ring, Ring::Bench { recorder: true })
            || (matches!(r.ring, Ring::Vs | Ring::Live) && r.log_bytes > 0)
        {
            o.insert("recorder_blocked".into(), json!(r.recorder_blocked));
            o.insert("log_bytes".into(), json!(r.log_bytes));
        }
        if r.ring == Ring::Live {
            o.insert("live_received".into(), json!(r.live_received));
            o.insert("live_sent".into(), json!(r.live_sent));
            o.insert("live_dropped".into(), json!(r.live_dropped));
        }
        o.insert(
            "tick_total".into(),
            serde_json::to_value(tick_total(r)).unwrap_or(Value::Null),
        );
    }
    v
}

fn ratio(a: f64, b: f64) -> Option<f64> {
    (b > 0.0 && a.is_finite() && b.is_finite()).then(|| a / b)
}

/// `a / b` in the same shape as [`ring_json`]: every percentile object becomes the ratios of
/// its percentiles (null where either side was not measured), and `ticks_per_s` its ratio.
fn ratio_json(a: &TimingStats, b: &TimingStats) -> Value {
    fn walk(a: &Value, b: &Value) -> Value {
        match (a, b) {
            (Value::Object(pa), Value::Object(pb)) if pa.contains_key("p50") => {
                let mut o = Map::new();
                for k in ["p50", "p90", "p99", "p999", "max"] {
                    let r = match (pa[k].as_f64(), pb[k].as_f64()) {
                        (Some(x), Some(y)) => ratio(x, y),
                        _ => None,
                    };
                    o.insert(k.into(), json!(r));
                }
                Value::Object(o)
            }
            (Value::Object(pa), Value::Object(pb)) => Value::Object(
                pa.iter()
                    .filter(|(k, v)| v.is_object() || k.as_str() == "ticks_per_s")
                    .map(|(k, v)| (k.clone(), walk(v, &pb[k])))
                    .collect(),
            ),
            _ => json!(a.as_f64().zip(b.as_f64()).and_then(|(x, y)| ratio(x, y))),
        }
    }
    walk(
        &serde_json::to_value(a).unwrap_or(Value::Null),
        &serde_json::to_value(b).unwrap_or(Value::Null),
    )
}

/// `a / b` of two percentile objects (null where not measured).
fn ratio_json_pct(a: &Percentiles, b: &Percentiles) -> Value {
    let mut o = Map::new();
    for (k, f) in COLS {
        let key = if k == "p99.9" { "p999" } else { k };
        let r = (a.count > 0 && b.count > 0)
            .then(|| ratio(f(a), f(b)))
            .flatten();
        o.insert(key.into(), json!(r));
    }
    Value::Object(o)
}

/// The settings, as printed and as stored in the JSON.
pub fn settings_json(opts: &LatencyOptions) -> Value {
    json!({
        "scenario": opts.scenario.name,
        "duration_s": opts.duration_s,
        "rounds": opts.rounds,
        "ticks_per_round": opts.ticks_per_round(),
        "pace": match opts.pace { Pace::Max => "max", Pace::Realtime => "realtime" },
        "cpus": opts.cpus,
        "fifo": opts.fifo,
        "spin_us": opts.spin_us,
        "idle_spin": opts.idle_spin,
        "recorder": match opts.recorder {
            RecorderMode::On => "on", RecorderMode::Off => "off", RecorderMode::Both => "both",
        },
        "vs_scenario": opts.vs.as_ref().map(|(s, _)| s.name.clone()),
        "live": opts.live,
        "load": opts.load.iter().map(|l| l.to_string()).collect::<Vec<_>>(),
        "platform": opts.platform,
        "threshold_us": opts.threshold_us,
        "stall_us": opts.stall_us,
    })
}

/// `{"bench": {...}, "baseline": {...}, ["bench_no_recorder": {...},] "ratio": {...},
/// "settings": {...}}`; "bench" is the recorded bench ring when there is one.
pub fn to_json(opts: &LatencyOptions, run: &LatencyRun) -> Value {
    let mut o = Map::new();
    for r in &run.results {
        let mut v = ring_json(r);
        v["attribution"] = run.attribution(opts, r).to_json();
        o.insert(r.ring.key().into(), v);
    }
    // `bench` is always present: without the recorder it is the unrecorded ring.
    if !o.contains_key("bench") {
        if let Some(v) = o.remove("bench_no_recorder") {
            o.insert("bench".into(), v);
        }
    }
    let base = run.get(Ring::Baseline).map(|r| r.stats());
    if let (Some(b), Some(main)) = (&base, main_bench(run)) {
        o.insert("ratio".into(), ratio_json(&main.stats(), b));
    }
    if let (Some(b), Some(vs)) = (&base, run.get(Ring::Vs)) {
        o.insert("ratio_vs".into(), ratio_json(&vs.stats(), b));
    }
    if let (Some(on), Some(off)) = (
        run.get(Ring::Bench { recorder: true }),
        run.get(Ring::Bench { recorder: false }),
    ) {
        o.insert(
            "ratio_recorder_on_off".into(),
            ratio_json(&on.stats(), &off.stats()),
        );
    }
    if let (Some(live), Some(unwatched)) = (run.get(Ring::Live), unwatched_bench(opts, run)) {
        o.insert(
            "ratio_live_on_off".into(),
            ratio_json(&live.stats(), &unwatched.stats()),
        );
    }
    if let Some(p) = &run.platform {
        let wake = p.percentiles();
        o.insert(
            "platform".into(),
            json!({
                "wake_latency": serde_json::to_value(wake).unwrap_or(Value::Null),
                "samples": p.samples.len(), "overruns": p.overruns, "dropped": p.dropped,
                "cpu": opts.cpus.first(), "fifo": opts.fifo,
            }),
        );
        if let Some(b) = run.get(Ring::Baseline) {
            let t = tick_total(b);
            o.insert("ratio_baseline_platform".into(), ratio_json_pct(&t, &wake));
        }
    }
    if !opts.load.is_empty() {
        o.insert(
            "load".into(),
            json!({
                "workers": crate::load::intensity_json(&run.load),
                "placement": crate::load::placement(&opts.cpus),
            }),
        );
    }
    o.insert("settings".into(), settings_json(opts));
    Value::Object(o)
}

/// The bench ring the headline compares with the baseline: the recorded one if any.
fn main_bench(run: &LatencyRun) -> Option<&RingResult> {
    run.get(Ring::Bench { recorder: true })
        .or_else(|| run.get(Ring::Bench { recorder: false }))
}

/// The bench ring the live ring is compared with: recorded as the live ring is, unwatched.
fn unwatched_bench<'a>(opts: &LatencyOptions, run: &'a LatencyRun) -> Option<&'a RingResult> {
    run.get(Ring::Bench {
        recorder: opts.recorder != RecorderMode::Off,
    })
}

fn fmt_us(p: &Percentiles, f: fn(&Percentiles) -> f64) -> String {
    if p.count == 0 {
        "-".into()
    } else {
        format!("{:.1}", f(p))
    }
}

fn fmt_ratio(x: Option<f64>) -> String {
    x.map_or("-".into(), |r| format!("{r:.2}"))
}

/// A column of the tables: (header, accessor).
type Column = (&'static str, fn(&Percentiles) -> f64);

const COLS: [Column; 5] = [
    ("p50", |p| p.p50),
    ("p90", |p| p.p90),
    ("p99", |p| p.p99),
    ("p99.9", |p| p.p999),
    ("max", |p| p.max),
];

/// The checks of the issue's targets, as (text, met).
pub fn checks(opts: &LatencyOptions, run: &LatencyRun) -> Vec<(String, bool)> {
    let mut out = Vec::new();
    let (Some(b), Some(m)) = (run.get(Ring::Baseline), main_bench(run)) else {
        return out;
    };
    let (bs, ms) = (b.stats(), m.stats());
    match opts.pace {
        Pace::Realtime => {
            if let Some(r) = ratio(ms.loop_latency.p50, bs.loop_latency.p50) {
                out.push((
                    format!("loop p50 within 1.2x of the baseline's: {r:.2}x"),
                    r <= 1.2,
                ));
            }
            out.push((
                format!("loop p99.9 under 250 us: {:.1} us", ms.loop_latency.p999),
                ms.loop_latency.p999 < 250.0,
            ));
            out.push((
                format!(
                    "missed deadlines{}: {} of {} ticks",
                    if opts.fifo {
                        " (SCHED_FIFO: target 0)"
                    } else {
                        ""
                    },
                    ms.missed_deadlines,
                    ms.ticks
                ),
                ms.missed_deadlines == 0,
            ));
        }
        Pace::Max => {
            if let Some(r) = ratio(ms.ticks_per_s, bs.ticks_per_s) {
                out.push((
                    format!(
                        "ticks per second at least 0.8x the baseline's: {:.0} / {:.0} = {r:.2}x",
                        ms.ticks_per_s, bs.ticks_per_s
                    ),
                    r >= 0.8,
                ));
            }
        }
    }
    if let (Some(on), Some(off)) = (
        run.get(Ring::Bench { recorder: true }),
        run.get(Ring::Bench { recorder: false }),
    ) {
        if let Some(r) = ratio(on.stats().loop_latency.p50, off.stats().loop_latency.p50) {
            out.push((
                format!("recorder adds under 10 % to the loop p50: on/off = {r:.3}"),
                r < 1.10,
            ));
        }
    }
    if let (Some(live), Some(unwatched)) = (run.get(Ring::Live), unwatched_bench(opts, run)) {
        if let Some(r) = ratio(
            live.stats().loop_latency.p50,
            unwatched.stats().loop_latency.p50,
        ) {
            out.push((
                format!("loop p50 with a live viewer within 1.1x of without: {r:.3}x"),
                r <= 1.10,
            ));
        }
    }
    out
}

/// The table for people.
pub fn table(opts: &LatencyOptions, run: &LatencyRun) -> String {
    let mut s = String::new();
    let set = settings_json(opts);
    let _ = writeln!(
        s,
        "bench latency: {} ticks per ring ({} round(s) of {}), pace {}, cpus {}, fifo {}, spin {} us, idle spin {}, recorder {}",
        opts.ticks_per_round() * opts.rounds as u64,
        opts.rounds,
        opts.ticks_per_round(),
        set["pace"].as_str().unwrap_or(""),
        if opts.cpus.is_empty() { "unpinned".to_string() } else { format!("{:?}", opts.cpus) },
        if opts.fifo { "on" } else { "off" },
        opts.spin_us,
        if opts.idle_spin { "on" } else { "off" },
        set["recorder"].as_str().unwrap_or(""),
    );
    if let Some((vs, _)) = &opts.vs {
        let _ = writeln!(
            s,
            "bench ring: scenario {}; vs ring: scenario {}",
            opts.scenario.name, vs.name
        );
    }
    if !opts.load.is_empty() {
        let _ = writeln!(
            s,
            "load: {} ({})",
            crate::load::intensity_text(&run.load),
            crate::load::placement(&opts.cpus)
        );
    }
    let stats = ring_stats(run);
    let base = stats
        .iter()
        .find(|(r, _)| *r == Ring::Baseline)
        .map(|x| &x.1);
    let lw = 38;
    let rw = 24;
    let _ = write!(s, "{:<lw$} {:<rw$}", "latency, us", "");
    for (c, _) in COLS {
        let _ = write!(s, " {c:>9}");
    }
    s.push('\n');
    for row in pct_rows(&stats) {
        let _ = write!(s, "{:<lw$} {:<rw$}", row.quantity, row.what);
        for c in &row.cells {
            let _ = write!(s, " {c:>9}");
        }
        s.push('\n');
    }
    s.push('\n');
    let _ = write!(s, "{:<lw$}", "");
    for (ring, _) in &stats {
        let _ = write!(s, " {:>24}", ring.label());
    }
    s.push('\n');
    for (name, cells) in total_rows(&stats, "- (not paced)") {
        let _ = write!(s, "{name:<lw$}");
        for c in cells {
            let _ = write!(s, " {c:>24}");
        }
        s.push('\n');
    }
    if let (Some(b), Some(m)) = (base, main_bench(run)) {
        let _ = writeln!(
            s,
            "{:<lw$} {:>24}",
            "ticks per second, bench / baseline",
            fmt_ratio(ratio(m.stats().ticks_per_s, b.ticks_per_s))
        );
    }
    for r in &run.results {
        if matches!(r.ring, Ring::Bench { recorder: true }) {
            let _ = writeln!(
                s,
                "recorder: {:.1} MiB of MCAP, sender blocked {} times",
                r.log_bytes as f64 / (1 << 20) as f64,
                r.recorder_blocked
            );
        }
        if r.ring == Ring::Live {
            let _ = writeln!(
                s,
                "live: the viewer received {} messages; the server sent it {}, dropped {}",
                r.live_received, r.live_sent, r.live_dropped
            );
        }
    }
    s.push('\n');
    let _ = write!(s, "{:<lw$} {:<rw$}", "layers, us", "");
    for (c, _) in COLS {
        let _ = write!(s, " {c:>9}");
    }
    s.push_str("  misses\n");
    for row in layer_rows(run) {
        let _ = write!(s, "{:<lw$} {:<rw$}", row.layer, row.quantity);
        for c in &row.cells {
            let _ = write!(s, " {c:>9}");
        }
        let _ = writeln!(s, "  {}", row.misses);
    }
    if let Some(p) = &run.platform {
        if p.dropped > 0 {
            let _ = writeln!(s, "platform: {} wake-ups not kept (buffer full)", p.dropped);
        }
    }
    let _ = writeln!(
        s,
        "\nper cause (a platform stall: the timer thread woke more than {} us late in the tick's window; \
         else the segment furthest above its median):",
        opts.stall_us
    );
    for (label, m, o) in cause_rows(opts, run) {
        let _ = writeln!(
            s,
            "  {label}: missed {m}; over {} us {o}",
            opts.threshold_us
        );
    }
    let checks = checks(opts, run);
    if !checks.is_empty() {
        s.push_str("targets:\n");
        for (text, met) in checks {
            let _ = writeln!(s, "  [{}] {text}", if met { "met" } else { "NOT met" });
        }
    }
    s
}

fn short(r: Ring) -> &'static str {
    match r {
        Ring::Baseline => "baseline",
        Ring::Bench { recorder: true } => "rec on / baseline",
        Ring::Bench { recorder: false } => "rec off / baseline",
        Ring::Vs => "vs / baseline",
        Ring::Live => "live / baseline",
    }
}

/// Every ring's statistics, in display order.
fn ring_stats(run: &LatencyRun) -> Vec<(Ring, TimingStats)> {
    run.results.iter().map(|r| (r.ring, r.stats())).collect()
}

/// One row of the percentile table: the quantity (on its first row only), the ring or the
/// ratio it shows, and its five cells (p50, p90, p99, p99.9, max).
struct PctRow {
    quantity: &'static str,
    what: String,
    cells: Vec<String>,
}

/// The percentile rows shared by the text and the Markdown tables: per quantity, one row per
/// ring, then the ratio of each bench ring to the baseline.
fn pct_rows(stats: &[(Ring, TimingStats)]) -> Vec<PctRow> {
    let base = stats
        .iter()
        .find(|(r, _)| *r == Ring::Baseline)
        .map(|x| &x.1);
    let mut rows = Vec::new();
    for (_, label, get) in QUANTITIES {
        if stats.iter().all(|(_, st)| get(st).count == 0) {
            continue;
        }
        for (i, (ring, st)) in stats.iter().enumerate() {
            let p = get(st);
            rows.push(PctRow {
                quantity: if i == 0 { label } else { "" },
                what: ring.label().to_string(),
                cells: COLS.iter().map(|(_, f)| fmt_us(&p, *f)).collect(),
            });
        }
        if let Some(b) = base {
            let q = get(b);
            for (ring, st) in stats.iter().filter(|(r, _)| *r != Ring::Baseline) {
                let p = get(st);
                rows.push(PctRow {
                    quantity: "",
                    what: format!("ratio {}", short(*ring)),
                    cells: COLS
                        .iter()
                        .map(|(_, f)| {
                            let r = (p.count > 0 && q.count > 0)
                                .then(|| ratio(f(&p), f(&q)))
                                .flatten();
                            fmt_ratio(r)
                        })
                        .collect(),
                });
            }
        }
    }
    rows
}

/// The totals: (name, one cell per ring); `unpaced` is shown for the deadlines of `--pace max`.
fn total_rows(stats: &[(Ring, TimingStats)], unpaced: &str) -> Vec<(&'static str, Vec<String>)> {
    let cells = |f: &dyn Fn(&TimingStats) -> String| stats.iter().map(|(_, st)| f(st)).collect();
    vec![
        ("ticks", cells(&|st| st.ticks.to_string())),
        (
            "missed deadlines",
            cells(&|st| {
                if st.paced {
                    st.missed_deadlines.to_string()
                } else {
                    unpaced.to_string()
                }
            }),
        ),
        (
            "ticks per second",
            cells(&|st| format!("{:.0}", st.ticks_per_s)),
        ),
        (
            "real-time factor",
            cells(&|st| format!("{:.2}", st.realtime_factor)),
        ),
    ]
}

/// The Markdown table (for reports/latency.md and the README).
pub fn markdown_table(run: &LatencyRun) -> String {
    let stats = ring_stats(run);
    let mut s = String::new();
    s.push_str(
        "| quantity (µs) | ring | p50 | p90 | p99 | p99.9 | max |\n|---|---|--:|--:|--:|--:|--:|\n",
    );
    for row in pct_rows(&stats) {
        let italic = row.what.starts_with("ratio");
        let cell = |c: &str| {
            if italic {
                format!("*{c}*")
            } else {
                c.to_string()
            }
        };
        let _ = write!(s, "| {} | {} |", row.quantity, cell(&row.what));
        for c in &row.cells {
            let _ = write!(s, " {} |", cell(c));
        }
        s.push('\n');
    }
    s.push_str("\n| | ");
    s.push_str(
        &stats
            .iter()
            .map(|(r, _)| r.label())
            .collect::<Vec<_>>()
            .join(" | "),
    );
    s.push_str(" |\n|---|");
    s.push_str(&"--:|".repeat(stats.len()));
    s.push('\n');
    for (name, cells) in total_rows(&stats, "not paced") {
        let _ = writeln!(s, "| {name} | {} |", cells.join(" | "));
    }
    s
}

/// The Markdown layers table (platform / baseline / bench) and the per-cause counts.
pub fn markdown_layers(opts: &LatencyOptions, run: &LatencyRun) -> String {
    let mut s = String::new();
    s.push_str(
        "| layer (µs) | quantity | p50 | p90 | p99 | p99.9 | max | misses |\n|---|---|--:|--:|--:|--:|--:|--:|\n",
    );
    for row in layer_rows(run) {
        let italic = row.layer.starts_with("ratio");
        let cell = |c: &str| {
            if italic && !c.is_empty() {
                format!("*{c}*")
            } else {
                c.to_string()
            }
        };
        let _ = write!(s, "| {} | {} |", cell(&row.layer), row.quantity);
        for c in &row.cells {
            let _ = write!(s, " {} |", cell(c));
        }
        let _ = writeln!(s, " {} |", row.misses);
    }
    let _ = writeln!(
        s,
        "\n| ring | missed deadlines, per cause | ticks over {} µs, per cause |\n|---|---|---|",
        opts.threshold_us
    );
    for (label, m, o) in cause_rows(opts, run) {
        let _ = writeln!(s, "| {label} | {m} | {o} |");
    }
    s
}

/// The loop latency of every ring, µs per tick, for the histogram.
pub fn loop_latency_us(r: &RingResult) -> Vec<f64> {
    r.timing
        .iter()
        .filter(|t| t.cmd_recv_ns != 0 && t.plant_pub_ns != 0)
        .map(|t| t.cmd_recv_ns.saturating_sub(t.plant_pub_ns) as f64 / 1000.0)
        .collect()
}

/// A description of the machine for the report (kernel, CPU model, CPUs).
pub fn machine() -> String {
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "?".into());
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "?".into());
    format!(
        "Linux {kernel}, {} CPUs ({model})",
        qc_runtime::rt::allowed_cpus().len()
    )
}

/// Writes `path` (Markdown) and the histogram beside it (`<stem>_loop.svg`); returns the
/// figure's path.
pub fn write_report(
    path: &Path,
    command: &str,
    opts: &LatencyOptions,
    run: &LatencyRun,
) -> Result<Option<PathBuf>, String> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("latency");
    let fig_name = format!("{stem}_loop.svg");
    let series: Vec<(String, Vec<f64>)> = run
        .results
        .iter()
        .map(|r| (r.ring.label().to_string(), loop_latency_us(r)))
        .collect();
    let data: Vec<LatencyData> = series
        .iter()
        .map(|(l, v)| LatencyData {
            label: l.clone(),
            loop_latency_us: v,
        })
        .collect();
    let fig = crate::report::write_latency_figure(dir, &fig_name, &data)?;
    let mut md = String::new();
    md.push_str("# Loop latency and jitter: the bench against the bare-transport baseline\n\n");
    let _ = writeln!(md, "Generated by `{command}`.\n");
    let _ = writeln!(md, "- machine: {}", machine());
    let _ = writeln!(
        md,
        "- the baseline is the same ring of five processes and channels with empty stages \
         (`--empty`: no math, default message bodies): iceoryx2's transport and the wake-ups alone"
    );
    let _ = writeln!(
        md,
        "- rings run in alternating rounds (ABBA), pooled per ring; settings: `{}`\n",
        settings_json(opts)
    );
    if !opts.load.is_empty() {
        let _ = writeln!(
            md,
            "- load: {} ({})\n",
            crate::load::intensity_text(&run.load),
            crate::load::placement(&opts.cpus)
        );
    }
    md.push_str(&markdown_table(run));
    md.push('\n');
    md.push_str(&layers_intro(opts));
    md.push_str(&markdown_layers(opts, run));
    md.push('\n');
    let tl_name = format!("{stem}_misses.svg");
    let atts: Vec<(Ring, Attribution)> = run
        .results
        .iter()
        .map(|r| (r.ring, run.attribution(opts, r)))
        .collect();
    let panels: Vec<(String, &[TickTiming], &Attribution)> = run
        .results
        .iter()
        .zip(&atts)
        .map(|(r, (_, a))| (r.ring.label().to_string(), r.timing.as_slice(), a))
        .collect();
    crate::attribution::write_timeline(&dir.join(&tl_name), &panels)?;
    let _ = writeln!(
        md,
        "![misses by cause]({tl_name})\n\n*Every missed deadline (filled) and every tick over {} µs \
         (hollow) at its time in the ring's pooled ticks, by cause; one panel per ring.*\n",
        opts.threshold_us
    );
    let checks = checks(opts, run);
    if !checks.is_empty() {
        md.push_str("Targets:\n\n");
        for (text, met) in checks {
            let _ = writeln!(md, "- {}: {text}", if met { "met" } else { "**not met**" });
        }
        md.push('\n');
    }
    if fig.is_some() {
        let _ = writeln!(
            md,
            "![loop latency]({fig_name})\n\n*Loop latency per tick (plant publishes sample k -> \
             command k reaches the plant), one panel per ring: histogram with log-scaled counts, \
             p50, p99 and p99.9 marked.*\n"
        );
    }
    std::fs::write(path, md).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    Ok(fig)
}

fn layers_intro(opts: &LatencyOptions) -> String {
    format!(
        "Layers, measured in the same rounds: the platform is a timer thread (absolute 1 ms \
         sleeps, cyclictest-like) on {} at {} through every round; each ring's quantity is its \
         whole tick, deadline -> command at the plant. A miss is attributed to a platform stall \
         when the timer thread woke more than {} µs late in the tick's window, else to the \
         segment (release jitter, a hop, a stage's compute) furthest above its median.\n\n",
        opts.cpus
            .first()
            .map_or("an unpinned CPU".to_string(), |c| format!("cpu{c}")),
        if opts.fifo {
            "SCHED_FIFO 40 (the stages' priority)"
        } else {
            "normal priority (as the ring)"
        },
        opts.stall_us
    )
}

/// The README's latency block (between `<!-- latency:begin -->` and `<!-- latency:end -->`).
pub fn readme_block(command: &str, opts: &LatencyOptions, run: &LatencyRun) -> String {
    format!(
        "<!-- latency:begin -->\n<!-- generated by `bench latency` with `--readme`; do not edit by hand -->\n`{command}` on {}:\n\n{}\n{}<!-- latency:end -->",
        machine(),
        markdown_table(run),
        markdown_layers(opts, run)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(recorder: RecorderMode, pace: Pace) -> LatencyOptions {
        LatencyOptions {
            scenario: Scenario::default(),
            resolved: String::new(),
            vs: None,
            duration_s: 2.0,
            rounds: 2,
            pace,
            cpus: vec![0],
            fifo: false,
            spin_us: 0,
            idle_spin: false,
            watchdog: Duration::from_secs(1),
            recorder,
            live: false,
            out: None,
            progress: false,
            load: vec![],
            platform: true,
            threshold_us: 500,
            stall_us: 100,
        }
    }

    fn ring(ring: Ring, loop_ns: u64, n: u64) -> RingResult {
        let timing = (0..n)
            .map(|k| {
                let base = 1_000_000 * (k + 1);
                TickTiming {
                    tick: k,
                    deadline_ns: base,
                    release_ns: base + 500,
                    plant_in_ns: base + 5_000,
                    plant_pub_ns: base + 6_000,
                    sensor_in_ns: base + 10_000,
                    sensor_pub_ns: base + 11_000,
                    estimator_in_ns: base + 15_000,
                    estimator_pub_ns: base + 16_000,
                    controller_in_ns: base + 20_000,
                    controller_pub_ns: base + 21_000,
                    cmd_recv_ns: base + 6_000 + loop_ns,
                }
            })
            .collect();
        RingResult {
            ring,
            timing,
            missed_deadlines: 0,
            missed_ticks: vec![],
            wall_ns: n * 1_000_000,
            recorder_blocked: 0,
            log_bytes: 0,
            live_received: 0,
            live_sent: 0,
            live_dropped: 0,
            warnings: vec![],
        }
    }

    fn run_of(results: Vec<RingResult>) -> LatencyRun {
        LatencyRun {
            results,
            platform: None,
            load: vec![],
        }
    }

    #[test]
    fn rounds_alternate_and_split_the_duration() {
        let o = opts(RecorderMode::Both, Pace::Realtime);
        assert_eq!(o.ticks_per_round(), 1000);
        assert_eq!(o.order(0)[0], Ring::Baseline);
        assert_eq!(*o.order(1).last().unwrap(), Ring::Baseline);
        assert_eq!(o.order(0).len(), 3);
        assert_eq!(o.rings()[2], Ring::Baseline);
    }

    #[test]
    fn json_has_the_issue_keys_and_ratios() {
        let o = opts(RecorderMode::On, Pace::Realtime);
        let run = run_of(vec![
            ring(Ring::Bench { recorder: true }, 60_000, 1000),
            ring(Ring::Baseline, 40_000, 1000),
        ]);
        let j = to_json(&o, &run);
        for side in ["bench", "baseline"] {
            for (key, _, _) in QUANTITIES {
                let mut q = &j[side];
                for part in key.split('.') {
                    q = &q[part];
                }
                for p in ["p50", "p90", "p99", "p999", "max"] {
                    assert!(q[p].is_number(), "{side}.{key}.{p}: {j}");
                }
            }
            // One shape for timing: a ring is exactly `bench run --json`'s `timing` object.
            let run_shape = serde_json::to_value(run.results[0].stats()).unwrap();
            for k in run_shape.as_object().unwrap().keys() {
                assert!(j[side].get(k).is_some(), "{side} lacks {k}: {j}");
            }
            assert!(j[side]["stage"]["controller"]["p999"].is_number(), "{j}");
            assert_eq!(j[side]["ticks"], 1000);
            assert_eq!(j[side]["missed_deadlines"], 0);
            assert!(j[side]["ticks_per_s"].as_f64().unwrap() > 999.0);
        }
        let r = j["ratio"]["loop_latency"]["p50"].as_f64().unwrap();
        assert!((r - 1.5).abs() < 0.01, "{r}");
        let c = checks(&o, &run);
        assert!(!c[0].1, "1.5x is not within 1.2x: {c:?}");
        assert!(c[1].1, "60 us p99.9 is under 250: {c:?}");
        let t = table(&o, &run);
        assert!(t.contains("ratio rec on / baseline"), "{t}");
        assert!(t.contains("NOT met"), "{t}");
        let md = markdown_table(&run);
        assert!(
            md.contains("| loop (plant pub -> cmd at plant) | bench (recorder on) | 60.0 |"),
            "{md}"
        );
        // The layers: a platform thread woke 10 µs late every ms; the baseline's whole tick
        // (deadline -> cmd at the plant) is 6 µs + its 40 µs loop.
        let mut run = run;
        let mut p = PlatformRecord::default();
        for k in 1..=1000u64 {
            p.samples.push(crate::platform::PlatformSample {
                deadline_ns: k * 1_000_000,
                wake_ns: k * 1_000_000 + 10_000,
            });
        }
        run.platform = Some(p);
        let j = to_json(&o, &run);
        let near = |v: &Value, x: f64| (v.as_f64().unwrap() - x).abs() < 0.05;
        assert!(near(&j["platform"]["wake_latency"]["p50"], 10.0), "{j}");
        assert!(near(&j["baseline"]["tick_total"]["p50"], 46.0), "{j}");
        let r = j["ratio_baseline_platform"]["p50"].as_f64().unwrap();
        assert!((r - 4.6).abs() < 0.01, "{r}");
        assert_eq!(j["bench"]["attribution"]["misses"]["total"], 0, "{j}");
        let md = markdown_layers(&o, &run);
        assert!(
            md.contains("| platform (timer thread) | wake-up latency | 10.0 |"),
            "{md}"
        );
        assert!(
            md.contains("| *ratio baseline / platform* |  | *4.60* |"),
            "{md}"
        );
        let t = table(&o, &run);
        assert!(t.contains("per cause"), "{t}");
    }

    #[test]
    fn a_vs_workload_is_a_third_ring_with_its_ratio() {
        let mut o = opts(RecorderMode::On, Pace::Realtime);
        let other = Scenario {
            name: "python_linear".into(),
            ..Scenario::default()
        };
        o.vs = Some((other, String::new()));
        assert_eq!(o.order(0).len(), 3);
        assert!(o.order(1).contains(&Ring::Vs));
        assert!(ring_records(&o, Ring::Vs));
        let run = run_of(vec![
            ring(Ring::Bench { recorder: true }, 60_000, 1000),
            ring(Ring::Vs, 80_000, 1000),
            ring(Ring::Baseline, 40_000, 1000),
        ]);
        let j = to_json(&o, &run);
        assert!(j["vs"]["loop_latency"]["p50"].is_number(), "{j}");
        let r = j["ratio_vs"]["loop_latency"]["p50"].as_f64().unwrap();
        assert!((r - 2.0).abs() < 0.01, "{r}");
        assert_eq!(j["settings"]["vs_scenario"], "python_linear");
        let t = table(&o, &run);
        assert!(t.contains("vs ring: scenario python_linear"), "{t}");
        assert!(t.contains("ratio vs / baseline"), "{t}");
        let md = markdown_table(&run);
        assert!(md.contains("| vs (--vs workload) | 80."), "{md}");
    }

    #[test]
    fn the_live_ring_is_compared_with_the_same_ring_unwatched() {
        let mut o = opts(RecorderMode::On, Pace::Realtime);
        o.live = true;
        assert!(o.order(0).contains(&Ring::Live));
        assert!(ring_records(&o, Ring::Live));
        let mut live = ring(Ring::Live, 63_000, 1000);
        live.live_received = 5001;
        let run = run_of(vec![
            live,
            ring(Ring::Bench { recorder: true }, 60_000, 1000),
            ring(Ring::Baseline, 40_000, 1000),
        ]);
        let j = to_json(&o, &run);
        let r = j["ratio_live_on_off"]["loop_latency"]["p50"]
            .as_f64()
            .unwrap();
        assert!((r - 1.05).abs() < 0.01, "{r}");
        assert_eq!(j["bench_live"]["live_received"], 5001);
        let t = table(&o, &run);
        assert!(
            t.contains("[met] loop p50 with a live viewer within 1.1x of without: 1.05"),
            "{t}"
        );
        assert!(t.contains("bench (live viewer)"), "{t}");
        assert!(markdown_table(&run).contains("ratio live / baseline"));
    }

    #[test]
    fn unrecorded_bench_is_reported_as_bench_and_max_pace_checks_throughput() {
        let o = opts(RecorderMode::Off, Pace::Max);
        let mut slow = ring(Ring::Bench { recorder: false }, 60_000, 1000);
        slow.wall_ns *= 2;
        let run = run_of(vec![slow, ring(Ring::Baseline, 40_000, 1000)]);
        let j = to_json(&o, &run);
        assert!(j["bench"]["loop_latency"]["p50"].is_number(), "{j}");
        assert!(j.get("bench_no_recorder").is_none());
        let c = checks(&o, &run);
        assert_eq!(c.len(), 1);
        assert!(!c[0].1, "0.5x throughput fails the 0.8x target: {c:?}");
    }
}
