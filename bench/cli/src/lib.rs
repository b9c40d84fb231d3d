//! qc-cli, the `bench` command line: one module per verb, each an args struct and its `execute`
//! function (parse, call the library, print); [`main`] parses and dispatches. The verbs' shared
//! helpers are in `common`, the ring's options in `ring`, the error and its exit codes in
//! `error` (the only place exit codes are decided). This is the only crate of the bench that
//! knows clap.

mod bound;
mod common;
mod compare;
mod design;
mod error;
mod export;
mod info;
mod latency;
mod log_bench;
mod play;
mod progress;
pub mod reference;
pub mod regress;
mod replay;
mod report;
mod ring;
mod run;
mod score;
mod soak;
mod stage;
mod study;
mod tune;

use clap::{Parser, Subcommand};
pub use error::CliError;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(name = "bench", version, about = "qcbench: a HIL-style test bench for active-suspension controllers", long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub cmd: Cmd,
}

#[derive(Subcommand, Debug)]
pub enum Cmd {
    /// Design the OSMC sliding surface for a load and print C, the sliding-motion eigenvalues,
    /// the CARE residual, the open-loop eigenvalues and the controllability rank.
    Design(design::DesignArgs),
    /// Run a scenario and print its metrics.
    Run(run::RunArgs),
    /// Run every scenario of the folders (all sweep cases and seeds), check the bands and the
    /// committed baseline, print one table, write reports/regress.md and reports/regress.json.
    /// Exits with 1 if any check fails.
    Regress(regress::RegressArgs),
    /// Write a Markdown report with SVG figures for a scenario (run in process, with its
    /// passive twin on the same seed when the scenario has a controller) or a run's MCAP log.
    Report(report::ReportArgs),
    /// Recompute the metrics of a run from its MCAP log alone (identical to what the run printed).
    Score(score::ScoreArgs),
    /// Re-run stages on a log's recorded inputs. OPEN LOOP: the stages see the logged inputs
    /// (measurements, applied forces); the plant is not re-simulated unless named, and then it
    /// is driven by the logged commands. Without --set, checks that every re-computed output
    /// equals the logged one bit for bit (or names the first tick and field that differs);
    /// with --set, writes a new log of what the changed stages would have output on the same
    /// inputs and compares their outputs with the logged ones.
    Replay(replay::ReplayArgs),
    /// Compare two runs' logs: metrics side by side with differences, and the first tick where
    /// their physics differ.
    Compare(compare::CompareArgs),
    /// Score the d_s0 estimate of each log against the information bound: over each log's d_s0
    /// phase (the passive ticks before the controller's first active command), the
    /// maximum-likelihood d_s0 and its Fisher-information sd from the window's measurements and
    /// the logged scenario's exact model, beside the logged estimator's own estimate; then the
    /// bias, the share within 1 %, err²/P55 and the efficiency over the logs.
    Bound(bound::BoundArgs),
    /// Print the MCAP summary of a log (channels, message counts, size) from its summary section.
    Info(info::InfoArgs),
    /// Export a run's log for analysis tools: one CSV or Parquet file per topic (columns
    /// log_time_ns, tick and the schema's fields, floats bit for bit), columns.csv (types,
    /// units, descriptions) and summary.json.
    Export(export::ExportArgs),
    /// Latency and jitter benchmark: the real stages and, in the same invocation, the baseline
    /// (the identical ring of processes and channels with empty stages: iceoryx2's transport and
    /// wake-ups alone), in alternating rounds; prints loop, per-hop and release-jitter
    /// percentiles side by side with the ratio bench/baseline, and writes a Markdown report
    /// with a histogram (latency.md in --out, else in a new runs/latency-DATE-TIME/).
    Latency(latency::LatencyArgs),
    /// Play a run's log into the live server (Foxglove WebSocket protocol) at the speed of its
    /// log times (or --rate times it), with a progress line; waits for a viewer first.
    Play(play::PlayArgs),
    /// Soak: one long realtime run of the ring with the recorder and the platform thread;
    /// samples the processes' resident memory, open file descriptors and /dev/shm use, reports
    /// the latency per minute, the misses per cause and each resource's growth, and fails (exit
    /// 1) on growth beyond its bound or a sample lost in the log.
    Soak(soak::SoakArgs),
    /// Benchmark the log: write a synthetic run of N ticks, read it back (as `bench score`
    /// does: physics only) and fully, and print the size and the times.
    LogBench(log_bench::LogBenchArgs),
    /// The thesis's chapter 7, reproduced or refuted: run the study's scenarios in process and
    /// write reports/thesis/README.md (every claim: thesis, bench mean ± sd and 95 % CI over
    /// the seeds, verdict, why) with its SVG figures.
    Study(study::StudyArgs),
    /// Calibrate: search scenario parameters (controller gains, estimator noise, thresholds)
    /// for an objective over training seeds (Nelder-Mead, in process, on all cores), then
    /// compare the tuned and the starting settings on held-out seeds, paired by seed; writes
    /// tune.md, convergence.svg, tune.json and tuned.toml.
    Tune(tune::TuneArgs),
    /// Run one stage process of a run (started by `bench run`, not by hand): the bench starts
    /// each built-in stage from its own executable, so a copied or installed `bench` is all it
    /// needs.
    #[command(hide = true)]
    Stage(stage::StageCmd),
    /// One worker of a `--load` (started by the bench, not by hand): runs until its standard
    /// input closes, then prints `ops elapsed_ns`.
    #[command(hide = true)]
    LoadWorker {
        /// cpu, mem or io.
        kind: String,
    },
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let res = match cli.cmd {
        Cmd::Stage(s) => return stage::execute(&s),
        Cmd::Design(a) => design::execute(&a),
        Cmd::Run(a) => run::execute(&a),
        Cmd::Regress(a) => regress::execute(&a),
        Cmd::Report(a) => report::execute(&a),
        Cmd::Score(a) => score::execute(&a),
        Cmd::Replay(a) => replay::execute(&a),
        Cmd::Compare(a) => compare::execute(&a),
        Cmd::Info(a) => info::execute(&a),
        Cmd::Bound(a) => bound::execute(&a),
        Cmd::Export(a) => export::execute(&a),
        Cmd::LogBench(a) => log_bench::execute(&a),
        Cmd::Latency(a) => latency::execute(&a),
        Cmd::Play(a) => play::execute(&a),
        Cmd::Soak(a) => soak::execute(&a),
        Cmd::Study(a) => study::execute(&a),
        Cmd::Tune(a) => tune::execute(&a),
        Cmd::LoadWorker { kind } => qc_session::load::worker(&kind).map_err(CliError::run),
    };
    match res {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench: error: {}", e.msg);
            ExitCode::from(e.code)
        }
    }
}
