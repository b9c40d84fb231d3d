//! `bench soak --duration D`: one long realtime run of the ring with the recorder and the
//! platform thread beside it, sampling the resources of the bench's processes every few
//! seconds, then checking that nothing grew and nothing was lost.
//!
//! - resources, every `sample` (on a thread off the ring's CPUs): the resident memory (VmRSS)
//!   and the open file descriptors of the bench and of every child process (the four stages),
//!   summed, and the bytes under /dev/shm and the run's iceoryx2 root that belong to the run
//!   (names starting with its prefix `qcb_<id>_`);
//! - growth: the least-squares slope of each resource over the samples after the warm-up (the
//!   first 10 % of the run, at least half a sample period, timed from the ring's first release,
//!   not from the sampler's start before the stages), per hour, and its growth (last minus first
//!   sample after the warm-up). The bounds: file descriptors and /dev/shm bytes must not grow
//!   at all; resident memory (the sum, the bench's own, its heap in use) by at most
//!   `rss_bound_kib` plus the log's index ([`memory_bound_kib`]: the MCAP writer keeps one
//!   entry per chunk until it writes the file's summary);
//! - the log: every tick's physics and timing read back from the MCAP file (a lost sample
//!   fails the soak);
//! - latency per bucket (`bucket`, default a minute): loop latency and the whole tick
//!   (deadline -> command at the plant) percentiles, as a table and a figure; misses per cause
//!   ([`qc_analysis::attribution`]).

//!
//! The suite by concept: this file (the options, the run), [`growth`] (what the samples and the
//! timing say: the trend of each resource against its bound, the latency per bucket, the
//! memory a soak needs), [`report`] (the JSON, the Markdown and the figure's data).

mod error;
pub mod growth;
pub mod report;

pub use error::SoakError;
pub use growth::{
    bytes_per_tick, check_memory, growth, growth_on_ring_clock, memory_bound_kib, per_bucket,
    Growth, INDEX_BYTES_PER_CHUNK,
};
pub use qc_session::resources::{sample_resources, ResourceSample};
#[cfg(feature = "figures")]
pub use report::write_figure;
pub use report::{markdown, to_json};

use qc_analysis::attribution::Attribution;
use qc_analysis::platform::{LoggedStalls, PlatformRecord};
use qc_analysis::summary::RunSummary;
use qc_log::TickTiming;
use qc_scenario::Scenario;
use qc_session::orchestrator::{MpOptions, Pace};
use qc_session::{PlatformSpec, Ran, RunDir, Session};
use std::path::PathBuf;
use std::time::Duration;

/// Settings of a soak.
#[derive(Debug, Clone)]
pub struct SoakOptions {
    pub scenario: Scenario,
    pub resolved: String,
    pub duration_s: f64,
    pub cpus: Vec<usize>,
    pub fifo: bool,
    pub spin_us: u64,
    pub idle_spin: bool,
    pub watchdog: Duration,
    pub sample: Duration,
    pub bucket_s: u64,
    pub rss_bound_kib: u64,
    pub threshold_us: u64,
    pub stall_us: u64,
    /// The log and the report go here.
    pub out: PathBuf,
}

/// The outcome of a soak.
pub struct SoakResult {
    pub ticks: u64,
    pub missed: u64,
    pub timing: Vec<TickTiming>,
    pub attribution: Attribution,
    pub samples: Vec<ResourceSample>,
    pub expected_samples: usize,
    pub growth: Vec<Growth>,
    pub platform: PlatformRecord,
    pub log: PathBuf,
    /// Ticks and timing records read back from the log.
    pub log_ticks: u64,
    pub log_timing: u64,
    /// MCAP chunks of the log (their index is the writer's one growing resource).
    pub log_chunks: u32,
    pub warnings: Vec<String>,
}

impl SoakResult {
    /// The failures: resource growth beyond its bound, a lost sample in the log, missing
    /// resource samples.
    pub fn failures(&self) -> Vec<String> {
        let mut f = Vec::new();
        for g in self.growth.iter().filter(|g| !g.ok) {
            f.push(format!(
                "{} grew by {:.0} {} (bound {:.0}; slope {:.1} {}/h)",
                g.name,
                g.last - g.first,
                g.unit,
                g.bound,
                g.slope_per_h,
                g.unit
            ));
        }
        if self.log_ticks != self.ticks || self.log_timing != self.ticks {
            f.push(format!(
                "the log lost samples: {} ticks run, {} physics and {} timing records read back from {}",
                self.ticks,
                self.log_ticks,
                self.log_timing,
                self.log.display()
            ));
        }
        if self.samples.len() < self.expected_samples {
            f.push(format!(
                "{} resource samples taken, {} expected",
                self.samples.len(),
                self.expected_samples
            ));
        }
        f
    }
}

/// The soak's summary (its timing, the attribution of its misses, the platform's stalls) and
/// the attribution.
fn summarise(opts: &SoakOptions, ran: &Ran) -> Result<(RunSummary, Attribution), SoakError> {
    let out = ran.outcome.ring().ok_or(IN_PROCESS)?;
    let platform = ran.watched.platform.as_ref().ok_or(NO_PLATFORM)?;
    let missed: Vec<usize> = out.missed_ticks.iter().map(|&k| k as usize).collect();
    let attribution = qc_analysis::attribution::attribute(
        &out.timing,
        &missed,
        Some(platform),
        opts.threshold_us * 1000,
        opts.stall_us * 1000,
    );
    let stats = qc_analysis::timing::TimingStats::from_ticks(
        &out.timing,
        out.missed_deadlines,
        out.wall_ns,
        qc_stages::params::TAU_NS,
    );
    let summary = RunSummary {
        mode: Some("bench soak".into()),
        timing: Some(stats),
        attribution: Some(attribution.to_summary()),
        platform: Some(LoggedStalls::of(
            platform,
            opts.stall_us * 1000,
            opts.threshold_us * 1000,
        )),
        ..RunSummary::default()
    };
    Ok((summary, attribution))
}

const IN_PROCESS: SoakError = SoakError::Internal("the soak ran in process");
const NO_PLATFORM: SoakError = SoakError::Internal("the soak ran without its platform thread");

/// Runs the soak.
pub fn run(opts: &SoakOptions) -> Result<SoakResult, SoakError> {
    let ticks = (opts.duration_s * 1000.0).round().max(1.0) as u64;
    if let Some(avail) = mem_available() {
        check_memory(ticks, avail)?;
    }
    let dir = RunDir::kept(&opts.out)?;
    let mp = MpOptions {
        pace: Pace::Realtime,
        cpus: opts.cpus.clone(),
        fifo: opts.fifo,
        spin_us: opts.spin_us,
        idle_spin: opts.idle_spin,
        watchdog: opts.watchdog,
        ticks: Some(ticks),
        ..MpOptions::default()
    };
    let report = Session::ring(&opts.scenario, &opts.resolved, mp)
        .mode("bench soak")
        .in_dir(&dir)
        .record("soak.mcap")
        .platform(PlatformSpec {
            cpu: opts.cpus.first().copied(),
            fifo: opts.fifo.then_some(qc_rt::DEFAULT_FIFO_PRIORITY),
            capacity: (ticks + 10_000) as usize,
        })
        .sample_resources(opts.sample)
        .run(|ran| summarise(opts, ran))?;
    let (log, rs) = report
        .closed
        .log
        .ok_or(SoakError::Internal("the soak's log is missing"))?;
    let attribution = report.value;
    let mut samples = report.ran.watched.samples.unwrap_or_default();
    let platform = report.ran.watched.platform.ok_or(NO_PLATFORM)?;
    let out = report.ran.outcome.into_ring().ok_or(IN_PROCESS)?;
    let back = qc_analysis::log_analysis::read_log(&log, true)?;
    let warmup = (opts.duration_s * 0.1).max(opts.sample.as_secs_f64() * 0.5);
    let expected_samples = (opts.duration_s / opts.sample.as_secs_f64()).floor() as usize;
    Ok(SoakResult {
        ticks: out.timing.len() as u64,
        missed: out.missed_deadlines,
        growth: growth_on_ring_clock(
            &mut samples,
            out.timing.first().map(|t| t.release_ns),
            warmup,
            opts.duration_s,
            memory_bound_kib(opts.rss_bound_kib, rs.chunks, opts.duration_s, warmup),
        ),
        log_chunks: rs.chunks,
        timing: out.timing,
        attribution,
        samples,
        expected_samples,
        platform,
        log: log.clone(),
        log_ticks: back.records.len() as u64,
        log_timing: back.timing.len() as u64,
        warnings: out.warnings,
    })
}

/// MemAvailable of /proc/meminfo, bytes (None where it cannot be read).
fn mem_available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}
