//! `bench soak`: a long realtime run with the recorder, resource sampling and the growth check.

use crate::error::CliError;
use crate::ring::{duration_s, RingArgs};
use clap::Args;
use qc_analysis::scenario_file;
use qc_log::DEFAULT_THRESHOLD_US;
use qc_suites::soak;
use std::path::PathBuf;

#[derive(Args, Debug)]
#[command(
    mut_arg("cpus", |a| a.default_value("0")),
    mut_arg("spin_us", |a| a.default_value("200")),
)]
pub struct SoakArgs {
    /// The workload.
    #[arg(default_value = "scenarios/latency.toml")]
    pub scenario: PathBuf,
    /// How long: seconds, or with a unit (`90s`, `10m`, `1h`).
    #[arg(long, default_value = "1h", value_parser = duration_s)]
    pub duration: f64,
    #[command(flatten)]
    pub ring: RingArgs,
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
    #[arg(long, default_value_t = DEFAULT_THRESHOLD_US)]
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

pub fn execute(a: &SoakArgs) -> Result<(), CliError> {
    let duration_s = a.duration;
    if !(a.sample_s >= 0.2 && a.sample_s <= duration_s) {
        return Err(CliError::input(format!(
            "--sample-s {}: must be at least 0.2 and at most the duration",
            a.sample_s
        )));
    }
    if a.bucket_s == 0 {
        return Err(CliError::input("--bucket-s: must be at least 1"));
    }
    a.ring.check()?;
    let mut sets = vec![format!("duration={}", duration_s.ceil() + 1.0)];
    sets.extend(a.sets.iter().cloned());
    let loaded = scenario_file::load(&a.scenario, &sets)?;
    let opts = soak::SoakOptions {
        scenario: loaded.scenario,
        resolved: loaded.resolved,
        duration_s,
        cpus: a.ring.cpus().to_vec(),
        fifo: a.ring.fifo,
        spin_us: a.ring.spin_us,
        idle_spin: a.ring.idle_spin,
        watchdog: a.ring.watchdog(),
        sample: std::time::Duration::from_secs_f64(a.sample_s),
        bucket_s: a.bucket_s,
        rss_bound_kib: a.rss_bound_kib,
        threshold_us: a.threshold_us,
        stall_us: a.stall_us,
        out: a.out.clone(),
    };
    let r = soak::run(&opts)?;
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
    #[cfg(feature = "figures")]
    let fig = {
        let fig = "soak_latency.svg";
        soak::write_figure(&a.out.join(fig), &opts, &r)?;
        Some(fig)
    };
    #[cfg(not(feature = "figures"))]
    let fig = None;
    let md = soak::markdown(&command, &opts, &r, fig);
    let report = a.out.join("README.md");
    std::fs::write(&report, &md)
        .map_err(|e| CliError::run(format!("{}: cannot write: {e}", report.display())))?;
    if !a.keep_log {
        let _ = std::fs::remove_file(&r.log);
    }
    if a.json {
        println!("{}", soak::to_json(&opts, &r));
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
