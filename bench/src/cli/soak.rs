//! `bench soak`: a long realtime run with the recorder, resource sampling and the growth check.

use super::common::*;
use crate::error::CliError;
use crate::scenario_file;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct SoakArgs {
    /// The workload.
    #[arg(default_value = "scenarios/latency.toml")]
    pub scenario: PathBuf,
    /// How long: seconds, or with a unit (`90s`, `10m`, `1h`).
    #[arg(long, default_value = "1h")]
    pub duration: String,
    /// CPUs of the ring (as `bench latency --cpus`); the sampler and the recorder go elsewhere.
    #[arg(long, default_value = "0", value_parser = cpu_list)]
    pub cpus: CpuList,
    /// SCHED_FIFO for the ring where permitted (a warning otherwise).
    #[arg(long)]
    pub fifo: bool,
    /// Sleep-then-spin before each deadline (µs).
    #[arg(long, default_value_t = 200)]
    pub spin_us: u64,
    /// Seconds between resource samples.
    #[arg(long, default_value_t = 5.0)]
    pub sample_s: f64,
    /// Seconds of ticks per latency bucket (a row of the table, a point of the figure).
    #[arg(long, default_value_t = 60)]
    pub bucket_s: u64,
    /// The largest growth of the resident memory allowed after the warm-up (KiB), besides the
    /// log's chunk index (at most 512 bytes per chunk, which the MCAP writer keeps until the end).
    #[arg(long, default_value_t = 1024)]
    pub rss_bound_kib: u64,
    /// Attribute ticks whose deadline -> command at the plant exceeds this (µs).
    #[arg(long, default_value_t = 500)]
    pub threshold_us: u64,
    /// A platform wake-up later than this (µs) is a stall.
    #[arg(long, default_value_t = 100)]
    pub stall_us: u64,
    /// Where the log and the report go.
    #[arg(long, default_value = "reports/soak")]
    pub out: PathBuf,
    /// Override a key of the workload, repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Keep the MCAP log in the output folder (default: removed after it was read back).
    #[arg(long)]
    pub keep_log: bool,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `90`, `90s`, `10m`, `1h` -> seconds.
pub fn parse_duration(s: &str) -> Result<f64, String> {
    let (num, mult) = match s.chars().last() {
        Some('s') => (&s[..s.len() - 1], 1.0),
        Some('m') => (&s[..s.len() - 1], 60.0),
        Some('h') => (&s[..s.len() - 1], 3600.0),
        _ => (s, 1.0),
    };
    match num.trim().parse::<f64>() {
        Ok(v) if v > 0.0 && v * mult <= 86_400.0 => Ok(v * mult),
        _ => Err(format!(
            "--duration {s:?}: expected a time in (0, 24h] like 90, 90s, 10m or 1h"
        )),
    }
}

pub fn execute(a: &SoakArgs) -> Result<(), CliError> {
    let duration_s = parse_duration(&a.duration).map_err(CliError::input)?;
    if !(a.sample_s >= 0.2 && a.sample_s <= duration_s) {
        return Err(CliError::input(format!(
            "--sample-s {}: must be at least 0.2 and at most the duration",
            a.sample_s
        )));
    }
    if a.bucket_s == 0 {
        return Err(CliError::input("--bucket-s: must be at least 1"));
    }
    check_cpus(&a.cpus.0)?;
    let cpus = a.cpus.0.clone();
    let mut sets = vec![format!("duration={}", duration_s.ceil() + 1.0)];
    sets.extend(a.sets.iter().cloned());
    let loaded = scenario_file::load(&a.scenario, &sets)?;
    let opts = crate::soak::SoakOptions {
        scenario: loaded.scenario,
        resolved: loaded.resolved,
        duration_s,
        cpus,
        fifo: a.fifo,
        spin_us: a.spin_us,
        sample: std::time::Duration::from_secs_f64(a.sample_s),
        bucket_s: a.bucket_s,
        rss_bound_kib: a.rss_bound_kib,
        threshold_us: a.threshold_us,
        stall_us: a.stall_us,
        out: a.out.clone(),
    };
    let r = crate::soak::run(&opts).map_err(CliError::run)?;
    let mut seen = std::collections::BTreeSet::new();
    for w in &r.warnings {
        if seen.insert(w) {
            eprintln!("bench: warning: {w}");
        }
    }
    let command = std::iter::once("bench".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let fig = "soak_latency.svg";
    crate::soak::write_figure(&a.out.join(fig), &opts, &r).map_err(CliError::run)?;
    let md = crate::soak::markdown(&command, &opts, &r, Some(fig));
    let report = a.out.join("README.md");
    std::fs::write(&report, &md)
        .map_err(|e| CliError::run(format!("{}: cannot write: {e}", report.display())))?;
    if !a.keep_log {
        let _ = std::fs::remove_file(&r.log);
    }
    if a.json {
        println!("{}", crate::soak::to_json(&opts, &r));
    } else {
        print!("{md}");
        println!("report: {}", report.display());
    }
    let failures = r.failures();
    if failures.is_empty() {
        Ok(())
    } else {
        Err(CliError::run(format!(
            "soak failed: {}",
            failures.join("; ")
        )))
    }
}
