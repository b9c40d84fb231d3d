//! `bench soak --duration D`: one long realtime run of the ring with the recorder and the
//! platform thread beside it, sampling the resources of the bench's processes every few
//! seconds, then checking that nothing grew and nothing was lost.
//!
//! - resources, every `sample` (on a thread off the ring's CPUs): the resident memory (VmRSS)
//!   and the open file descriptors of the bench and of every child process (the four stages),
//!   summed, and the bytes under /dev/shm and the run's iceoryx2 root that belong to the run
//!   (names starting with its prefix `qcb_<id>_`);
//! - growth: the least-squares slope of each resource over the samples after the warm-up (the
//!   first 10 % of the run, at least one sample), per hour, and its growth (last minus first
//!   sample after the warm-up). The bounds: file descriptors and /dev/shm bytes must not grow
//!   at all; resident memory (the sum, the bench's own, its heap in use) by at most
//!   `rss_bound_kib` plus the log's index ([`memory_bound_kib`]: the MCAP writer keeps one
//!   entry per chunk until it writes the file's summary);
//! - the log: every tick's physics and timing read back from the MCAP file (a lost sample
//!   fails the soak);
//! - latency per bucket (`bucket`, default a minute): loop latency and the whole tick
//!   (deadline -> command at the plant) percentiles, as a table and a figure; misses per cause
//!   ([`crate::attribution`]).

use crate::attribution::Attribution;
use crate::fmt::{md_table_head, Align};
use crate::orchestrator::{MpOptions, Pace};
use crate::platform::PlatformRecord;
pub use crate::resources::{sample_resources, ResourceSample};
use crate::session::{PlatformSpec, Ran, RunDir, Session};
use crate::timing::Percentiles;
use qc_scenario::Scenario;
use qc_wire::TickTiming;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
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
    pub sample: Duration,
    pub bucket_s: u64,
    pub rss_bound_kib: u64,
    pub threshold_us: u64,
    pub stall_us: u64,
    /// The log and the report go here.
    pub out: PathBuf,
}

/// A resource's trend after the warm-up.
#[derive(Debug, Clone, PartialEq)]
pub struct Growth {
    pub name: &'static str,
    pub unit: &'static str,
    pub first: f64,
    pub last: f64,
    pub max: f64,
    /// Least-squares slope, units per hour.
    pub slope_per_h: f64,
    /// The largest growth allowed (last - first).
    pub bound: f64,
    pub ok: bool,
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

/// A resource: (name, unit, accessor, bound on growth).
type Series = (&'static str, &'static str, fn(&ResourceSample) -> f64, f64);

/// The trend of each resource between the warm-up and the end of the ticks (samples at
/// `warmup_s <= t <= end_s`, at least the last two; the samples after `end_s` see the stages
/// exiting).
pub fn growth(
    samples: &[ResourceSample],
    warmup_s: f64,
    end_s: f64,
    rss_bound_kib: f64,
) -> Vec<Growth> {
    let mut after: Vec<&ResourceSample> = samples
        .iter()
        .filter(|s| s.t_s >= warmup_s && s.t_s <= end_s)
        .collect();
    if after.len() < 2 {
        after = samples.iter().rev().take(2).rev().collect();
    }
    let series: [Series; 6] = [
        (
            "resident memory",
            "KiB",
            |s| s.rss_kib as f64,
            rss_bound_kib,
        ),
        (
            "of which the bench process",
            "KiB",
            |s| s.bench_rss_kib as f64,
            rss_bound_kib,
        ),
        (
            "the bench's heap in use",
            "KiB",
            |s| s.bench_heap_kib as f64,
            rss_bound_kib,
        ),
        ("open file descriptors", "fds", |s| s.fds as f64, 0.0),
        (
            "/dev/shm and iceoryx2 root",
            "bytes",
            |s| s.shm_bytes as f64,
            0.0,
        ),
        ("processes", "processes", |s| s.processes as f64, 0.0),
    ];
    series
        .iter()
        .map(|&(name, unit, f, bound)| {
            let xs: Vec<f64> = after.iter().map(|s| s.t_s).collect();
            let ys: Vec<f64> = after.iter().map(|s| f(s)).collect();
            let n = xs.len() as f64;
            let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
            let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
            let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
            let slope = if sxx > 0.0 { sxy / sxx * 3600.0 } else { 0.0 };
            let first = ys.first().copied().unwrap_or(0.0);
            let last = ys.last().copied().unwrap_or(0.0);
            let max = ys.iter().copied().fold(f64::MIN, f64::max);
            Growth {
                name,
                unit,
                first,
                last,
                max,
                slope_per_h: slope,
                bound,
                // Nothing may end above its first value by more than the bound, and no
                // sample may rise above it by more than the bound either.
                ok: last - first <= bound && max - first <= bound.max(0.0) + rss_slack(unit),
            }
        })
        .collect()
}

/// Resident memory may wobble by a page or two between samples; the end point is what counts.
fn rss_slack(unit: &str) -> f64 {
    if unit == "KiB" {
        256.0
    } else {
        0.0
    }
}

/// The most memory the MCAP writer keeps per chunk until it writes the file's summary: MCAP puts
/// the chunk index at the end of the file, so the writer holds one `ChunkIndex` per chunk
/// (mcap 0.26: 104 bytes, in a vector that doubles, so at most 208), its map of channel offsets
/// (one B-tree leaf: 144 bytes with the allocator's overhead) and its compression name (32).
/// This is the one resource a soak's process may grow by, in proportion to the log's chunks.
pub const INDEX_BYTES_PER_CHUNK: f64 = 512.0;

/// The growth allowed for the memory rows: the fixed bound, plus the log's index for the chunks
/// written after the warm-up (the chunks are spread evenly over the run).
pub fn memory_bound_kib(rss_bound_kib: u64, chunks: u32, duration_s: f64, warmup_s: f64) -> f64 {
    let after = ((duration_s - warmup_s) / duration_s).clamp(0.0, 1.0);
    rss_bound_kib as f64 + chunks as f64 * after * INDEX_BYTES_PER_CHUNK / 1024.0
}

/// The bytes a soak keeps per tick until its end: the physics record and the timing (the
/// collector's buffers, allocated and touched before the first tick) and the platform sample.
pub fn bytes_per_tick() -> u64 {
    (std::mem::size_of::<qc_stages::TickRecord>()
        + std::mem::size_of::<TickTiming>()
        + std::mem::size_of::<crate::platform::PlatformSample>()) as u64
}

/// An error when `ticks` would hold more than 80 % of the `available` memory (bytes).
pub fn check_memory(ticks: u64, available: u64) -> Result<(), String> {
    let need = ticks.saturating_mul(bytes_per_tick());
    if need as f64 > 0.8 * available as f64 {
        let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
        return Err(format!(
            "a soak of {ticks} ticks keeps every tick in memory ({} bytes per tick: the physics \
             record, the timing and the platform sample): {:.1} GiB, more than 80 % of the \
             {:.1} GiB available (MemAvailable in /proc/meminfo); choose a shorter --duration",
            bytes_per_tick(),
            gib(need),
            gib(available)
        ));
    }
    Ok(())
}

/// MemAvailable of /proc/meminfo, bytes (None where it cannot be read).
fn mem_available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// The bench's heap growth after the warm-up per chunk written meanwhile (bytes), when both
/// are known.
fn heap_per_chunk(opts: &SoakOptions, r: &SoakResult) -> Option<f64> {
    let heap = r
        .growth
        .iter()
        .find(|g| g.name == "the bench's heap in use")?;
    let warmup = (opts.duration_s * 0.1).max(opts.sample.as_secs_f64() * 0.5);
    let chunks = r.log_chunks as f64 * ((opts.duration_s - warmup) / opts.duration_s);
    // Over a few chunks the heap's own wobble (tens of KiB) would dominate.
    (chunks >= 500.0).then(|| (heap.last - heap.first) * 1024.0 / chunks)
}

/// The soak's summary (its timing, the attribution of its misses, the platform's stalls) and
/// the attribution.
fn summarise(opts: &SoakOptions, ran: &Ran) -> Result<(Value, Attribution), String> {
    let out = ran
        .outcome
        .ring()
        .ok_or("internal: the soak ran in process")?;
    let platform = ran
        .watched
        .platform
        .as_ref()
        .ok_or("internal: the soak ran without its platform thread")?;
    let missed: Vec<usize> = out.missed_ticks.iter().map(|&k| k as usize).collect();
    let attribution = crate::attribution::attribute(
        &out.timing,
        &missed,
        Some(platform),
        opts.threshold_us * 1000,
        opts.stall_us * 1000,
    );
    let stats = crate::timing::TimingStats::from_ticks(
        &out.timing,
        out.missed_deadlines,
        out.wall_ns,
        qc_stages::params::TAU_NS,
    );
    let summary = json!({"mode": "bench soak", "timing": stats, "attribution": attribution.to_json(),
        "platform": crate::platform::LoggedStalls::to_json(
            platform, opts.stall_us * 1000, opts.threshold_us * 1000)});
    Ok((summary, attribution))
}

/// Runs the soak.
pub fn run(opts: &SoakOptions) -> Result<SoakResult, String> {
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
        ticks: Some(ticks),
        ..MpOptions::default()
    };
    let report = Session::ring(&opts.scenario, &opts.resolved, mp)
        .mode("bench soak")
        .in_dir(&dir)
        .record("soak.mcap")
        .platform(PlatformSpec {
            cpu: opts.cpus.first().copied(),
            fifo: opts.fifo.then_some(qc_runtime::rt::DEFAULT_FIFO_PRIORITY),
            capacity: (ticks + 10_000) as usize,
        })
        .sample_resources(opts.sample)
        .run(|ran| summarise(opts, ran))
        .map_err(|e| e.to_string())?;
    let (log, rs) = report
        .closed
        .log
        .ok_or("internal: the soak's log is missing")?;
    let attribution = report.value;
    let samples = report.ran.watched.samples.unwrap_or_default();
    let platform = report
        .ran
        .watched
        .platform
        .ok_or("internal: the soak ran without its platform thread")?;
    let out = report
        .ran
        .outcome
        .into_ring()
        .ok_or("internal: the soak ran in process")?;
    let back = crate::log_analysis::read_log(&log, true)?;
    let warmup = (opts.duration_s * 0.1).max(opts.sample.as_secs_f64() * 0.5);
    let expected_samples = (opts.duration_s / opts.sample.as_secs_f64()).floor() as usize;
    Ok(SoakResult {
        ticks: out.timing.len() as u64,
        missed: out.missed_deadlines,
        growth: growth(
            &samples,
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

/// Loop latency and whole-tick percentiles per bucket of `bucket_s` seconds of ticks.
pub fn per_bucket(timing: &[TickTiming], bucket_s: u64) -> Vec<(u64, Percentiles, Percentiles)> {
    let n = (bucket_s * 1000).max(1) as usize;
    timing
        .chunks(n)
        .enumerate()
        .map(|(i, c)| {
            let lp = Percentiles::from_ns(
                c.iter()
                    .filter(|t| t.cmd_recv_ns != 0 && t.plant_pub_ns != 0)
                    .map(|t| t.cmd_recv_ns.saturating_sub(t.plant_pub_ns)),
            );
            let tt =
                Percentiles::from_ns(c.iter().filter_map(|t| {
                    crate::attribution::segments(t).map(|s| s.iter().sum::<u64>())
                }));
            (i as u64 * bucket_s, lp, tt)
        })
        .collect()
}

pub fn to_json(opts: &SoakOptions, r: &SoakResult) -> Value {
    json!({
        "ticks": r.ticks,
        "missed_deadlines": r.missed,
        "attribution": r.attribution.to_json(),
        "platform": {
            "wake_latency": serde_json::to_value(r.platform.percentiles()).unwrap_or(Value::Null),
            "overruns": r.platform.overruns, "dropped": r.platform.dropped,
        },
        "per_bucket": per_bucket(&r.timing, opts.bucket_s).iter().map(|(t, l, tt)| json!({
            "t_s": t, "loop_latency": serde_json::to_value(l).unwrap_or(Value::Null),
            "tick_total": serde_json::to_value(tt).unwrap_or(Value::Null),
        })).collect::<Vec<_>>(),
        "resources": r.samples.iter().map(|s| json!({
            "t_s": s.t_s, "processes": s.processes, "rss_kib": s.rss_kib, "fds": s.fds,
            "bench_rss_kib": s.bench_rss_kib, "bench_heap_kib": s.bench_heap_kib,
            "shm_bytes": s.shm_bytes,
        })).collect::<Vec<_>>(),
        "growth": r.growth.iter().map(|g| json!({
            "name": g.name, "unit": g.unit, "first": g.first, "last": g.last, "max": g.max,
            "slope_per_h": g.slope_per_h, "bound": g.bound, "ok": g.ok,
        })).collect::<Vec<_>>(),
        "log": r.log.display().to_string(), "log_chunks": r.log_chunks,
        "log_ticks": r.log_ticks,
        "log_timing": r.log_timing,
        "failures": r.failures(),
        "settings": {
            "scenario": opts.scenario.name, "duration_s": opts.duration_s, "cpus": opts.cpus,
            "fifo": opts.fifo, "spin_us": opts.spin_us, "sample_s": opts.sample.as_secs_f64(),
            "bucket_s": opts.bucket_s, "rss_bound_kib": opts.rss_bound_kib,
            "threshold_us": opts.threshold_us, "stall_us": opts.stall_us,
        },
    })
}

/// The Markdown report (also printed): per-bucket latency, misses per cause, resources.
pub fn markdown(command: &str, opts: &SoakOptions, r: &SoakResult, fig: Option<&str>) -> String {
    let mut md = String::new();
    md.push_str("# Soak: latency per bucket, misses per cause, resource growth\n\n");
    let _ = writeln!(
        md,
        "Generated by `{command}` on {}.\n",
        crate::latency::machine()
    );
    let _ = writeln!(
        md,
        "- {} ticks at 1 kHz (realtime, recorder on, cpus {:?}, fifo {}, spin {} us), {} missed deadlines; \
         platform timer thread: wake-up p50 {:.1} us, p99.9 {:.1} us, max {:.1} us, {} overruns",
        r.ticks,
        opts.cpus,
        opts.fifo,
        opts.spin_us,
        r.missed,
        r.platform.percentiles().p50,
        r.platform.percentiles().p999,
        r.platform.percentiles().max,
        r.platform.overruns
    );
    let _ = writeln!(
        md,
        "- missed deadlines per cause: {}; ticks over {} us per cause: {}",
        r.attribution.summary(true),
        opts.threshold_us,
        r.attribution.summary(false)
    );
    let _ = writeln!(
        md,
        "- log: {} physics and {} timing records read back for {} ticks\n",
        r.log_ticks, r.log_timing, r.ticks
    );
    let cols = [
        "from (s)", "loop p50", "p99", "p99.9", "max", "tick p50", "p99.9", "max",
    ];
    md.push_str(&md_table_head(&cols.map(|c| (c, Align::Right))));
    for (t, l, tt) in per_bucket(&r.timing, opts.bucket_s) {
        let _ = writeln!(
            md,
            "| {t} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |",
            l.p50, l.p99, l.p999, l.max, tt.p50, tt.p999, tt.max
        );
    }
    let _ = writeln!(
        md,
        "\n*Latency in µs per {} s of ticks: the loop (plant publishes -> command at the plant) and the whole tick (deadline -> command at the plant).*\n",
        opts.bucket_s
    );
    if let Some(f) = fig {
        let _ = writeln!(md, "![latency per bucket]({f})\n");
    }
    let _ = writeln!(
        md,
        "Resources of the bench and its {} child processes, sampled every {:.0} s ({} samples), after a warm-up of the first 10 %:\n",
        r.samples.last().map_or(0, |s| s.processes.saturating_sub(1)),
        opts.sample.as_secs_f64(),
        r.samples.len()
    );
    md.push_str(&md_table_head(&[
        ("resource", Align::Left),
        ("first", Align::Right),
        ("last", Align::Right),
        ("max", Align::Right),
        ("slope per hour", Align::Right),
        ("bound on growth", Align::Right),
        ("flat", Align::Left),
    ]));
    for g in &r.growth {
        let _ = writeln!(
            md,
            "| {} ({}) | {:.0} | {:.0} | {:.0} | {:.1} | {:.0} | {} |",
            g.name,
            g.unit,
            g.first,
            g.last,
            g.max,
            g.slope_per_h,
            g.bound,
            if g.ok { "yes" } else { "**no**" }
        );
    }
    let _ = writeln!(
        md,
        "\nThe bound on the memory rows is `--rss-bound-kib` ({}) plus the log's index: MCAP keeps \
         the chunk index at the end of the file, so the writer holds one entry per chunk until \
         it closes the file, at most {:.0} bytes each (`INDEX_BYTES_PER_CHUNK` in \
         bench/src/soak.rs). The log has {} chunks.{}",
        opts.rss_bound_kib,
        INDEX_BYTES_PER_CHUNK,
        r.log_chunks,
        heap_per_chunk(opts, r)
            .map(|b| format!(" The heap in use grew by {b:.0} bytes per chunk written after the warm-up."))
            .unwrap_or_default()
    );
    let f = r.failures();
    let _ = writeln!(
        md,
        "\nVerdict: {}",
        if f.is_empty() {
            "flat, nothing lost.".to_string()
        } else {
            format!("**failed**: {}", f.join("; "))
        }
    );
    md
}

/// The figure: per bucket, loop p50 / p99 / p99.9 / max (µs, log scale).
pub fn write_figure(path: &Path, opts: &SoakOptions, r: &SoakResult) -> Result<(), String> {
    use crate::report::style::{draw_legend, legend_line};
    use plotters::prelude::*;
    let b = per_bucket(&r.timing, opts.bucket_s);
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let root = SVGBackend::new(path, (900, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let x_max = (b.len() as u64 * opts.bucket_s).max(1) as f64;
    let y_max = b.iter().map(|x| x.1.max).fold(100.0, f64::max) * 1.3;
    let y_min = b
        .iter()
        .map(|x| x.1.p50)
        .fold(f64::MAX, f64::min)
        .clamp(1.0, 50.0)
        * 0.7;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("loop latency per {} s of the soak", opts.bucket_s),
            ("sans-serif", 16),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(0f64..x_max, (y_min..y_max).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("loop latency (us)")
        .draw()
        .map_err(|e| err(&e))?;
    type Line = (&'static str, fn(&Percentiles) -> f64, RGBColor);
    let lines: [Line; 4] = [
        ("p50", |p| p.p50, RGBColor(0, 90, 180)),
        ("p99", |p| p.p99, RGBColor(0, 150, 60)),
        ("p99.9", |p| p.p999, RGBColor(200, 0, 40)),
        ("max", |p| p.max, RGBColor(90, 90, 90)),
    ];
    for (name, f, c) in lines {
        let pts: Vec<(f64, f64)> = b
            .iter()
            .filter(|x| x.1.count > 0)
            .map(|(t, l, _)| (*t as f64 + opts.bucket_s as f64 / 2.0, f(l).max(y_min)))
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(name)
            .legend(legend_line(c, 2));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(|e| err(&e))?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(t: f64, rss: u64, fds: u64, shm: u64) -> ResourceSample {
        ResourceSample {
            t_s: t,
            processes: 5,
            rss_kib: rss,
            fds,
            shm_bytes: shm,
            ..ResourceSample::default()
        }
    }

    fn named<'a>(g: &'a [Growth], name: &str) -> &'a Growth {
        g.iter().find(|g| g.name == name).unwrap()
    }

    #[test]
    fn flat_resources_pass_and_growth_fails_with_its_slope() {
        let flat: Vec<_> = (0..20)
            .map(|i| s(i as f64 * 5.0, 50_000 + (i % 2) * 8, 40, 4096))
            .collect();
        let g = growth(&flat, 10.0, 1e9, 1024.0);
        assert!(g.iter().all(|g| g.ok), "{g:?}");
        assert!(g[0].slope_per_h.abs() < 1000.0, "{g:?}");
        // One fd leaked per sample: fails, and the slope says 720 fds/h.
        let leak: Vec<_> = (0..20)
            .map(|i| s(i as f64 * 5.0, 50_000, 40 + i, 4096))
            .collect();
        let g = growth(&leak, 10.0, 1e9, 1024.0);
        let fds = named(&g, "open file descriptors");
        assert!(!fds.ok);
        assert!((fds.slope_per_h - 720.0).abs() < 1e-6, "{g:?}");
        // Memory: 100 KiB per sample over 17 samples after the warm-up > 1 MiB.
        let grow: Vec<_> = (0..20)
            .map(|i| s(i as f64 * 5.0, 50_000 + 100 * i, 40, 4096))
            .collect();
        assert!(!growth(&grow, 10.0, 1e9, 1024.0)[0].ok);
        assert!(growth(&grow, 10.0, 1e9, 4096.0)[0].ok);
        // Samples after the end of the ticks (the stages exiting: fewer processes and fds) do
        // not count.
        let mut teardown = flat.clone();
        teardown.push(ResourceSample {
            processes: 1,
            fds: 10,
            ..s(100.0, 20_000, 10, 0)
        });
        let g = growth(&teardown, 10.0, 99.0, 1024.0);
        assert_eq!(named(&g, "processes").last, 5.0, "{g:?}");
        assert!(
            named(&g, "resident memory").slope_per_h.abs() < 1000.0,
            "{g:?}"
        );
        let g = growth(&teardown, 10.0, 1e9, 1024.0);
        assert_eq!(named(&g, "processes").last, 1.0, "{g:?}");
    }

    #[test]
    fn this_process_is_sampled() {
        let r = sample_resources(0.0, "qcb_no-such-run_", Path::new("/nonexistent-qcb-root"));
        assert!(r.processes >= 1 && r.rss_kib > 0 && r.fds > 0, "{r:?}");
        assert_eq!(r.shm_bytes, 0);
    }

    #[test]
    fn a_soak_that_would_not_fit_in_memory_is_refused_with_the_figures() {
        let per = bytes_per_tick();
        assert!((300..400).contains(&per), "{per} bytes per tick");
        // An hour fits in 24 GiB; a day does not.
        let gib24 = 24u64 << 30;
        assert!(check_memory(3_600_000, gib24).is_ok());
        let e = check_memory(86_400_000, gib24).unwrap_err();
        assert!(
            e.contains("86400000 ticks") && e.contains("24.0 GiB available"),
            "{e}"
        );
    }

    #[test]
    fn the_memory_bound_grows_with_the_logs_chunks_after_the_warm_up() {
        assert_eq!(memory_bound_kib(1024, 0, 3600.0, 360.0), 1024.0);
        // 4000 chunks, 90 % of them after the warm-up, 0.5 KiB each.
        assert!((memory_bound_kib(1024, 4000, 3600.0, 360.0) - (1024.0 + 1800.0)).abs() < 1e-9);
    }

    #[test]
    fn buckets_split_the_ticks() {
        let t: Vec<TickTiming> = (0..2500u64)
            .map(|k| TickTiming {
                tick: k,
                plant_pub_ns: 1_000_000 * k + 10,
                cmd_recv_ns: 1_000_000 * k + 10 + if k < 1000 { 30_000 } else { 60_000 },
                ..TickTiming::default()
            })
            .collect();
        let b = per_bucket(&t, 1);
        assert_eq!(b.len(), 3);
        assert_eq!(b[2].0, 2);
        assert!((b[0].1.p50 - 30.0).abs() < 0.1 && (b[1].1.p50 - 60.0).abs() < 0.1);
    }
}
