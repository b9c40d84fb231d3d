//! Synthetic runs for tests and for `bench log-bench` (bench-only): made-up samples and
//! timing, and the benchmark that writes and reads a log of them.

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::TickTiming;
use qc_stages::{Command, Estimate, Measurement, PlantSample, TickRecord};
use serde::Serialize;

use crate::error::{io_err, LogError};
use crate::format::{RunMeta, TICK_NS};
use crate::info::summary_counts;
use crate::read::{read_run, read_run_with, ReadOptions};
use crate::recorder::Recorder;

/// A made-up but realistic-looking tick record (full-precision values, smooth signals plus
/// noise), deterministic in k. For tests and benchmarks only.
pub fn synthetic_record(k: u64) -> TickRecord {
    // splitmix64 noise in [-1, 1)
    let noise = |salt: u64| {
        let mut z = k
            .wrapping_mul(0x9e37_79b9_7f4a_7c15)
            .wrapping_add(salt.wrapping_mul(0xbf58_476d_1ce4_e5b9));
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    };
    let t = k as f64 * 1e-3;
    let zr = 0.02 * (1.3 * t).sin() + 0.003 * (7.1 * t).sin() + 1e-4 * noise(1);
    let x1 = 1e-3 * (9.7 * t).sin() + 1e-5 * noise(2);
    let x2 = -0.01 * (1.7 * t).cos() + 1e-4 * noise(3);
    let x3 = 0.05 * (9.7 * t).cos() + 1e-3 * noise(4);
    let x4 = 0.02 * (1.7 * t).sin() + 1e-4 * noise(5);
    let acc_u = 3.0 * (9.7 * t).sin() + 0.1 * noise(6);
    let acc_s = 0.4 * (1.7 * t).cos() + 0.01 * noise(7);
    let active = u32::from(k >= 2000);
    let fa_raw = if active == 1 {
        800.0 * (1.7 * t).sin() + 20.0 * noise(8)
    } else {
        0.0
    };
    let fa = fa_raw.clamp(-600.0, 600.0);
    let fa_prev = if k == 0 { 0.0 } else { fa };
    TickRecord {
        k,
        plant: PlantSample {
            x1,
            x2,
            x3,
            x4,
            zr,
            w: 0.1 * noise(9),
            acc_u,
            acc_s,
            fa_applied: fa_prev,
        },
        meas: Measurement {
            acc_u: acc_u + 0.05 * noise(10),
            acc_s: acc_s + 0.05 * noise(11),
            fa_applied: fa_prev,
        },
        est: Estimate {
            x1: x1 + 1e-6 * noise(12),
            x2: x2 + 1e-5 * noise(13),
            x3: x3 + 1e-4 * noise(14),
            x4: x4 + 1e-5 * noise(15),
            ds0: 0.052 + 1e-4 * noise(16),
            p55: if active == 1 { 0.0 } else { 1e-6 / (1.0 + t) },
            window_std: if k < 100 {
                -1.0
            } else {
                1e-5 * (1.0 + noise(17))
            },
            active,
            stop: if active == 1 { 1 } else { 0 },
        },
        cmd: Command {
            fa,
            fa_raw,
            u: if active == 1 {
                -0.4 * (1.7 * t).cos() + 0.01 * noise(18)
            } else {
                0.0
            },
            s: if active == 1 { 0.01 * noise(19) } else { 0.0 },
            ex_abs: if active == 1 {
                0.001 * (1.0 + noise(20))
            } else {
                0.0
            },
            active,
            saturated: u32::from(fa != fa_raw),
        },
    }
}

/// Made-up timing of tick k (CLOCK_MONOTONIC-like values, ~20 us per hop with jitter).
pub fn synthetic_timing(k: u64) -> TickTiming {
    let base = 1_234_567_890_123_456u64 + k * TICK_NS;
    let j = |salt: u64| (k.wrapping_mul(2_654_435_761).wrapping_add(salt * 40_503) >> 3) % 9_000;
    let mut t = TickTiming {
        tick: k,
        deadline_ns: base,
        release_ns: base + 2_000 + j(1),
        ..Default::default()
    };
    t.plant_in_ns = t.release_ns + 3_000 + j(2);
    t.plant_pub_ns = t.plant_in_ns + 25_000 + j(3);
    t.sensor_in_ns = t.plant_pub_ns + 4_000 + j(4);
    t.sensor_pub_ns = t.sensor_in_ns + 2_000 + j(5);
    t.estimator_in_ns = t.sensor_pub_ns + 4_000 + j(6);
    t.estimator_pub_ns = t.estimator_in_ns + 15_000 + j(7);
    t.controller_in_ns = t.estimator_pub_ns + 4_000 + j(8);
    t.controller_pub_ns = t.controller_in_ns + 3_000 + j(9);
    t.cmd_recv_ns = t.controller_pub_ns + 4_000 + j(10);
    t
}

pub(super) fn synthetic_meta(ticks: u64) -> RunMeta {
    RunMeta {
        bench_version: env!("CARGO_PKG_VERSION").to_string(),
        scenario_name: "synthetic".into(),
        scenario_given: format!(
            "name = \"synthetic\"\nduration_s = {}\n",
            ticks as f64 / 1000.0
        ),
        scenario_resolved: format!(
            "name = \"synthetic\"\nduration_s = {}\nseed = 7\n",
            ticks as f64 / 1000.0
        ),
        seed: 7,
        mode: "synthetic".into(),
        fixed_ticks: None,
    }
}

/// Figures of [`bench_log`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchFigures {
    pub path: PathBuf,
    pub ticks: u64,
    pub file_bytes: u64,
    pub payload_bytes: u64,
    pub messages: u64,
    /// start() .. finish() returned, sending every tick as fast as possible.
    pub write_s: f64,
    /// A full read_run (decompress, parse, check, assemble), wall clock.
    pub read_s: f64,
    /// CPU time (all threads) of that read_run: the work, whatever else runs on the machine.
    pub read_cpu_s: f64,
    /// read_run with `skip_timing` (physics only, what scoring needs): wall and CPU time.
    pub read_physics_s: f64,
    pub read_physics_cpu_s: f64,
    pub read_threads: usize,
    /// CPU time of the whole process during the write (the recorder thread, mostly).
    pub write_cpu_s: f64,
    /// summary_counts().
    pub summary_s: f64,
    pub sender_blocked: u64,
}

impl fmt::Display for BenchFigures {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "mcap log benchmark: {} ticks ({:.0} s at 1 kHz), {} messages",
            self.ticks,
            self.ticks as f64 / 1000.0,
            self.messages
        )?;
        writeln!(
            f,
            "  size:  {:.1} MiB on disk ({:.1} MiB of JSON, {:.1} bytes/tick)",
            self.file_bytes as f64 / 1048576.0,
            self.payload_bytes as f64 / 1048576.0,
            self.file_bytes as f64 / self.ticks.max(1) as f64
        )?;
        writeln!(
            f,
            "  write: {:.3} s wall, {:.3} s CPU ({:.2} us CPU/tick; sender blocked {} times)",
            self.write_s,
            self.write_cpu_s,
            self.write_cpu_s * 1e6 / self.ticks.max(1) as f64,
            self.sender_blocked
        )?;
        writeln!(
            f,
            "  read:  {:.3} s wall, {:.3} s CPU, {} decoding threads (read_run: every topic, checked)",
            self.read_s, self.read_cpu_s, self.read_threads
        )?;
        writeln!(
            f,
            "  read physics only: {:.3} s wall, {:.3} s CPU (skip_timing: what scoring needs)",
            self.read_physics_s, self.read_physics_cpu_s
        )?;
        writeln!(f, "  summary: {:.4} s (summary_counts)", self.summary_s)?;
        write!(f, "  file:  {}", self.path.display())
    }
}

/// Writes a synthetic run of `ticks` ticks (with timing) to `dir/mcap-bench.mcap` through the
/// recorder, reads it back with [`read_run`](crate::read_run), checks it bit for bit, and reports size and times.
pub fn bench_log(ticks: u64, dir: &Path) -> Result<BenchFigures, LogError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir, "creating the benchmark folder"))?;
    let path = dir.join("mcap-bench.mcap");
    let meta = synthetic_meta(ticks);
    let records: Vec<TickRecord> = (0..ticks).map(synthetic_record).collect();
    let timing: Vec<TickTiming> = (0..ticks).map(synthetic_timing).collect();
    let (cpu0, t0) = (qc_rt::process_cpu_seconds(), Instant::now());
    let rec = Recorder::start(&path, &meta, 4096)?;
    let tx = rec.sender();
    for (r, t) in records.iter().zip(&timing) {
        tx.send_tick(
            r,
            [
                t.plant_pub_ns,
                t.sensor_pub_ns,
                t.estimator_pub_ns,
                t.controller_pub_ns,
            ],
        )?;
        tx.send_timing(t)?;
    }
    drop(tx);
    let stats = rec.finish(&serde_json::json!({ "synthetic": true, "ticks": ticks }))?;
    let write_s = t0.elapsed().as_secs_f64();
    let read_threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let write_cpu_s = qc_rt::process_cpu_seconds() - cpu0;
    let (c1, t1) = (qc_rt::process_cpu_seconds(), Instant::now());
    let run = read_run(&path)?;
    let read_s = t1.elapsed().as_secs_f64();
    let read_cpu_s = qc_rt::process_cpu_seconds() - c1;
    let (c3, t3) = (qc_rt::process_cpu_seconds(), Instant::now());
    let physics = read_run_with(
        &path,
        &ReadOptions {
            threads: None,
            skip_timing: true,
        },
    )?;
    let read_physics_s = t3.elapsed().as_secs_f64();
    let read_physics_cpu_s = qc_rt::process_cpu_seconds() - c3;
    drop(physics);
    let t2 = Instant::now();
    let summary = summary_counts(&path)?;
    let summary_s = t2.elapsed().as_secs_f64();
    let same = run.records.len() == records.len()
        && run.records.iter().zip(&records).all(|(a, b)| a.bits_eq(b))
        && run.timing == timing;
    if !same {
        return Err(LogError::Content {
            path,
            detail: "benchmark: the log read back differs from what was written".into(),
        });
    }
    Ok(BenchFigures {
        path,
        ticks,
        file_bytes: stats.file_bytes,
        payload_bytes: stats.payload_bytes.values().sum(),
        messages: summary.messages,
        write_s,
        write_cpu_s,
        read_s,
        read_cpu_s,
        read_physics_s,
        read_physics_cpu_s,
        read_threads,
        summary_s,
        sender_blocked: stats.sender_blocked,
    })
}
