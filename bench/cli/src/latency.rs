//! `bench latency`: the latency and jitter benchmark (bench ring beside the empty-stage baseline).

use crate::common::*;
use crate::error::CliError;
use crate::progress::Bar;
use crate::ring::{duration_s, PaceArg, RingArgs};
use clap::Args;
use qc_analysis::output::update_readme;
use qc_analysis::scenario_file;
use qc_log::DEFAULT_THRESHOLD_US;
use qc_suites::latency::{self, LatencyOptions, RecorderMode};
use std::path::PathBuf;

#[derive(Args, Debug)]
#[command(
    mut_arg("cpus", |a| a.default_value("0")),
    mut_arg("spin_us", |a| a.default_value("200")),
)]
pub struct LatencyArgs {
    /// The bench ring's workload.
    #[arg(default_value = "scenarios/latency.toml")]
    pub scenario: PathBuf,
    /// A second workload, run as a third ring in every round (e.g. a Python controller).
    #[arg(long, value_name = "SCENARIO")]
    pub vs: Option<PathBuf>,
    /// Seconds of ticks per ring (split over the rounds): seconds, or with a unit (`90s`,
    /// `10m`).
    #[arg(long, default_value = "10", value_parser = duration_s)]
    pub duration: f64,
    /// Rounds: the rings alternate (ABBA) so that a change of the machine's load falls on both.
    #[arg(long, default_value_t = 6)]
    pub rounds: u32,
    /// `realtime` (1 kHz deadlines) or `max` (lockstep, as fast as possible).
    #[arg(long, value_enum, default_value_t = PaceArg::Realtime)]
    pub pace: PaceArg,
    #[command(flatten)]
    pub ring: RingArgs,
    /// The bench ring streams every tick to an MCAP log (`on`, as `bench run` does), does not
    /// (`off`), or runs both ways (`both`: shows what recording costs).
    #[arg(long, default_value = "on", value_parser = ["on", "off", "both"])]
    pub recorder: String,
    /// Add a ring: the bench ring served live (a free loopback port) to one connected viewer
    /// that reads every channel, on the CPUs the ring does not use: what watching costs.
    #[arg(long)]
    pub live: bool,
    /// Override a key of the workload scenario, repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Keep the recorded rounds' logs in DIR (default: a temporary folder, removed).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Where to write the Markdown report (its histogram goes beside it as <stem>_loop.svg).
    /// Default: `latency.md` in the --out folder, else in a new folder
    /// `runs/latency-YYYYmmdd-HHMMSS` (as `bench run` names its runs' folders); never a file of
    /// the current folder's `reports/`. The repository's reports/latency.md is written with
    /// `--report reports/latency.md`
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    /// Do not write the report.
    #[arg(long, conflicts_with = "report")]
    pub no_report: bool,
    /// Also replace the latency block of this README (between `<!-- latency:begin -->` and
    /// `<!-- latency:end -->`).
    #[arg(long)]
    pub readme: Option<PathBuf>,
    /// Print one JSON object {"bench": {...}, "baseline": {...}, "ratio": {...}, ...}.
    #[arg(long)]
    pub json: bool,
    /// A standard background load through every round of every ring, repeatable: `cpu`
    /// (arithmetic hogs), `mem` (a 64 MiB cache/memory thrasher), `io` (4 KiB writes and
    /// fdatasync), each `:N` workers (default: one per allowed CPU), unpinned at nice 0.
    #[arg(long = "load", value_name = "KIND[:N]")]
    pub load: Vec<String>,
    /// Do not run the platform thread (the cyclictest-like timer beside the rings).
    #[arg(long)]
    pub no_platform: bool,
    /// Also attribute every tick whose deadline -> command at the plant exceeds this (µs).
    #[arg(long, default_value_t = DEFAULT_THRESHOLD_US)]
    pub threshold_us: u64,
    /// A platform wake-up later than this (µs) is a stall of the machine.
    #[arg(long, default_value_t = 100)]
    pub stall_us: u64,
}

pub fn execute(a: &LatencyArgs) -> Result<(), CliError> {
    if a.rounds == 0 || (a.duration * 1000.0) < a.rounds as f64 {
        return Err(CliError::input(format!(
            "--rounds {}: must be at least 1 and at most the duration's ticks",
            a.rounds
        )));
    }
    a.ring.check()?;
    if a.live && !cfg!(feature = "live") {
        return Err(CliError::not_built("--live", "live"));
    }
    // The workload must cover a round: its active duration is set to the round's length.
    let per_round_s = a.duration / a.rounds as f64;
    let mut sets = vec![format!("duration={}", per_round_s.ceil().max(1.0))];
    sets.extend(a.sets.iter().cloned());
    let loaded = scenario_file::load(&a.scenario, &sets)?;
    let vs = match &a.vs {
        Some(p) => scenario_file::load(p, &sets).map(|l| Some((l.scenario, l.resolved)))?,
        None => None,
    };
    let opts = LatencyOptions {
        scenario: loaded.scenario,
        resolved: loaded.resolved,
        vs,
        duration_s: a.duration,
        rounds: a.rounds,
        pace: a.pace.into(),
        cpus: a.ring.cpus().to_vec(),
        fifo: a.ring.fifo,
        spin_us: a.ring.spin_us,
        idle_spin: a.ring.idle_spin,
        watchdog: a.ring.watchdog(),
        recorder: a.recorder.parse::<RecorderMode>()?,
        live: a.live,
        out: a.out.clone(),
        load: parse_loads(&a.load)?,
        platform: !a.no_platform,
        threshold_us: a.threshold_us,
        stall_us: a.stall_us,
    };
    if let Some(d) = &a.out {
        std::fs::create_dir_all(d)
            .map_err(|e| CliError::run(format!("{}: cannot create: {e}", d.display())))?;
    }
    let bar = if a.json {
        Bar::hidden()
    } else {
        Bar::new("{spinner} {msg} [{bar:30}] {pos}/{len} ticks, {elapsed} (eta {eta})")
    };
    let run = latency::run(&opts, &bar)?;
    for r in &run.results {
        let mut seen = std::collections::BTreeSet::new();
        for w in &r.warnings {
            if seen.insert(w) {
                eprintln!("bench: warning: {} ring: {w}", r.ring.key());
            }
        }
    }
    let command = std::iter::once("bench".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    if a.json {
        println!("{}", latency::to_json(&opts, &run));
    } else {
        print!("{}", latency::table(&opts, &run));
    }
    if !a.no_report {
        let report = report_path(a);
        if let Some(dir) = report.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| CliError::run(format!("{}: cannot create: {e}", dir.display())))?;
        }
        latency::write_report(&report, &command, &opts, &run)?;
        if !a.json {
            println!("report: {}", report.display());
        }
    }
    if let Some(readme) = &a.readme {
        update_readme(
            readme,
            "latency",
            &latency::readme_block(&command, &opts, &run),
        )?;
        if !a.json {
            println!("readme: {} (latency block replaced)", readme.display());
        }
    }
    Ok(())
}

/// The report's file: `--report`, else `latency.md` in `--out`, else in a new folder
/// `runs/latency-YYYYmmdd-HHMMSS` (issue 35: it was `reports/latency.md` of whatever folder the
/// bench ran in).
fn report_path(a: &LatencyArgs) -> PathBuf {
    if let Some(r) = &a.report {
        return r.clone();
    }
    if let Some(d) = &a.out {
        return d.join("latency.md");
    }
    let named = qc_scenario::Scenario {
        name: "latency".into(),
        ..qc_scenario::Scenario::default()
    };
    let dir = qc_session::default_out_dir(&named);
    // `runs/latency-seed1-DATE-TIME` -> `runs/latency-DATE-TIME`.
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().replacen("-seed1", "", 1))
        .unwrap_or_else(|| "latency".into());
    dir.with_file_name(name).join("latency.md")
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn args(extra: &[&str]) -> LatencyArgs {
        let mut argv = vec!["bench", "latency"];
        argv.extend_from_slice(extra);
        match crate::Cli::try_parse_from(argv).unwrap().cmd {
            crate::Cmd::Latency(a) => a,
            other => panic!("{other:?}"),
        }
    }

    /// Issue 35: without --report the report went to `reports/latency.md` of whatever folder the
    /// bench ran in; now into --out, else a new `runs/latency-DATE-TIME/`.
    #[test]
    fn the_report_goes_where_the_run_goes_never_into_reports() {
        assert_eq!(
            report_path(&args(&["--out", "/x/y"])),
            PathBuf::from("/x/y/latency.md")
        );
        assert_eq!(
            report_path(&args(&["--report", "reports/latency.md"])),
            PathBuf::from("reports/latency.md")
        );
        let p = report_path(&args(&[]));
        let dir = p.parent().unwrap();
        assert_eq!(p.file_name().unwrap(), "latency.md");
        let name = dir.file_name().unwrap().to_str().unwrap();
        assert!(
            name.starts_with("latency-") && !name.contains("seed"),
            "{p:?}"
        );
        assert!(!p.starts_with("reports"), "{p:?}");
    }
}
