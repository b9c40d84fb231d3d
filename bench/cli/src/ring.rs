//! The ring's options, one flattened struct for every verb that runs the stage processes
//! (`bench run`, `latency`, `soak`): its CPUs, scheduling, pacing and watchdog. A verb changes
//! a default with `mut_arg` (latency and soak pin the ring to cpu0 and spin 200 µs).

use crate::common::{check_cpus, cpu_list, CpuList};
use crate::error::CliError;
use clap::Args;
use qc_session::orchestrator::{MpOptions, Pace};
use std::time::Duration;

#[derive(Args, Debug, Clone)]
pub struct RingArgs {
    /// CPUs for the processes, round robin in ring order (bench, plant, sensor, estimator,
    /// controller): `0` puts the ring on cpu0 (the floor on a 2-vCPU VM), `0,1` alternates,
    /// `none` leaves it unpinned. The recorder and the other helper threads go to the other
    /// CPUs.
    #[arg(long, default_value = "none", value_parser = cpu_list)]
    pub cpus: CpuList,
    /// SCHED_FIFO (priority 40) for the bench and the stages, with memory locked, where
    /// permitted (a warning otherwise, and the run goes on with normal scheduling).
    #[arg(long)]
    pub fifo: bool,
    /// Realtime pacing: sleep until this many microseconds before each deadline, then spin
    /// (costs up to that much CPU per tick on the bench's core; 0: sleep only).
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// Keep the ring's CPUs (--cpus) from halting between ticks: a SCHED_IDLE spinner per CPU
    /// (it yields to everything; the CPU shows 100 % busy).
    #[arg(long)]
    pub idle_spin: bool,
    /// A stage that gives no command within this time of a release fails the run.
    #[arg(long, default_value_t = 1000)]
    pub watchdog_ms: u64,
}

impl RingArgs {
    /// The ring's CPUs (empty: unpinned).
    pub fn cpus(&self) -> &[usize] {
        &self.cpus.0
    }

    /// The CPUs exist for this process, and `--idle-spin` has CPUs to spin on.
    pub fn check(&self) -> Result<(), CliError> {
        check_cpus(self.cpus())?;
        if self.idle_spin && self.cpus().is_empty() {
            return Err(CliError::input(
                "--idle-spin needs pinned CPUs (--cpus 0 or 0,1)",
            ));
        }
        Ok(())
    }

    /// The options of a ring paced by `pace` (the rest as `MpOptions`'s defaults).
    pub fn options(&self, pace: Pace) -> MpOptions {
        MpOptions {
            pace,
            cpus: self.cpus().to_vec(),
            fifo: self.fifo,
            spin_us: self.spin_us,
            idle_spin: self.idle_spin,
            watchdog: self.watchdog(),
            ..MpOptions::default()
        }
    }

    pub fn watchdog(&self) -> Duration {
        Duration::from_millis(self.watchdog_ms.max(1))
    }
}

/// `--pace max|realtime` (the variants have no doc comments: clap would list them under each
/// option's help instead of the two names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PaceArg {
    // Lockstep as fast as possible: tick k as soon as command k-1 arrived.
    Max,
    // 1 kHz wall-clock deadlines on CLOCK_MONOTONIC.
    Realtime,
}

impl From<PaceArg> for Pace {
    fn from(p: PaceArg) -> Pace {
        match p {
            PaceArg::Max => Pace::Max,
            PaceArg::Realtime => Pace::Realtime,
        }
    }
}

/// A duration on the command line (`--duration`): seconds (`90`, `2.5`), or with a unit (`90s`,
/// `10m`, `1h`); at most a day.
pub fn duration_s(s: &str) -> Result<f64, String> {
    let (num, mult) = match s.chars().last() {
        Some('s') => (&s[..s.len() - 1], 1.0),
        Some('m') => (&s[..s.len() - 1], 60.0),
        Some('h') => (&s[..s.len() - 1], 3600.0),
        _ => (s, 1.0),
    };
    match num.trim().parse::<f64>() {
        Ok(v) if v > 0.0 && v * mult <= 86_400.0 => Ok(v * mult),
        _ => Err(format!(
            "expected a time in (0, 24h] like 90, 2.5, 90s, 10m or 1h (got {s:?})"
        )),
    }
}
