//! The scheduler: the one place that decides when tick k is released, and what happens until
//! it is closed. The whole tick across the processes is drawn once in docs/architecture.md
//! ("One tick"); the bench's part of it is:
//!
//! ```text
//!  tick k:  [release]  wait for the release of tick k      (Pacing::wait_release)
//!           publish TickMsg k (deadline, release time)    (release)
//!           drain plant / meas / estimate samples so far  (collector; ticks < k, no wake-up)
//!           stream every completed tick to the recorder
//!           wait for CommandMsg k                         (wait_command: children, signals,
//!                                                          watchdog every 20 ms)
//!           tick k closed: count a missed deadline, end the run after RunEnd's last tick
//!  stop:    TickMsg n with FLAG_STOP round the ring; every topic delivered exactly n samples
//! ```
//!
//! When tick k is released: `Pace::Max` as soon as tick k-1 is closed (command k-1 arrived);
//! `Pace::Realtime` at the absolute CLOCK_MONOTONIC deadline t0 + k tau, t0 being 2 tau after
//! the scheduler starts (clock_nanosleep TIMER_ABSTIME, timer slack 1 ns, optionally sleeping
//! to `spin_us` before the deadline and spinning the rest), or at once when tick k-1 closed
//! after that deadline. Tick k has missed its deadline when command k reaches the bench after
//! the deadline of tick k+1; such ticks are counted, never hidden. The watchdog: no command
//! within `watchdog` of a release fails the run naming the stopped or stalled stage.

use super::children::{describe, Children};
use super::collector::{stalled_stage, Collector, TickFeed};
use super::ports::BenchPorts;
use super::{MpError, MpOptions, Pace};
use qc_runtime::ports::{TopicMsg, WaitEnd};
use qc_runtime::rt;
use qc_scenario::Scenario;
use qc_stages::Tick;
use qc_wire::{CommandMsg, Header, TickMsg, FLAG_STOP};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// How often a blocked command wait wakes up to look at the children and the flags.
const CHECK_SLICE: Duration = Duration::from_millis(20);
/// How long the ring gets to pass the stop message round and exit.
pub(super) const STOP_GRACE: Duration = Duration::from_secs(5);

/// The outcome of a scheduled run: ticks completed, missed deadlines, wall time (release of
/// tick 0 -> command of the last tick at the bench).
pub(super) struct Scheduled {
    pub ticks: u64,
    pub missed: u64,
    /// Every missed tick, in order.
    pub missed_ticks: Vec<Tick>,
    pub wall_ns: u64,
}

/// When tick k is released: the pacing of the run.
struct Pacing {
    paced: bool,
    /// The deadline of tick 0 (realtime pacing).
    t0: u64,
    tau: u64,
    spin_ns: u64,
}

impl Pacing {
    fn new(pace: Pace, tau: u64, spin_us: u64) -> Pacing {
        Pacing {
            paced: pace == Pace::Realtime,
            t0: rt::now_ns() + 2 * tau,
            tau,
            spin_ns: spin_us * 1000,
        }
    }

    /// The deadline of tick k (0: not paced).
    fn deadline(&self, k: Tick) -> u64 {
        if self.paced {
            self.t0 + k * self.tau
        } else {
            0
        }
    }

    /// Returns when tick k may be released (tick k-1 is closed): paced, at its deadline (at once
    /// when that has passed) or at a termination signal; not paced, at once.
    fn wait_release(&self, deadline: u64) {
        if self.paced {
            while !rt::wait_until_ns(deadline, self.spin_ns) {
                if rt::termination_signal().is_some() {
                    break;
                }
            }
        }
    }

    /// Whether a tick whose command reached the bench at `recv_ns` missed its deadline (came
    /// after the deadline of the next tick: the tick rule of `qc_log::missed_deadline`).
    fn missed(&self, deadline: u64, recv_ns: u64) -> bool {
        qc_log::missed_deadline(deadline, recv_ns, self.tau)
    }
}

/// Publishes tick k (or the stop message, `flags = FLAG_STOP`) with its deadline; returns the
/// release time.
fn release(ports: &mut BenchPorts, k: Tick, deadline: u64, flags: u32) -> Result<u64, MpError> {
    let release_ns = rt::now_ns();
    let hdr = Header {
        tick: k,
        publish_ns: release_ns,
        input_recv_ns: 0,
        cmd_recv_ns: 0,
        flags,
        _pad: 0,
    };
    ports
        .tick_out
        .publish(TickMsg::make(hdr, deadline))
        .map_err(|e| MpError::Protocol(format!("bench: {e}")))?;
    Ok(release_ns)
}

/// Waits for command `k`, looking at the children, the flags and the watchdog every slice.
/// Returns the message and the receive time.
#[inline]
/// Whether a stage's exit fails the run. During the stop round a stage that has forwarded the
/// stop exits with status 0 while the bench still waits for the stop to come round the ring
/// (a slow controller on a loaded machine): that exit is the stage's normal end. A stage that
/// exits 0 without forwarding the stop leaves a topic short, which the round's count names.
fn ends_the_run(stopping: bool, status: &std::process::ExitStatus) -> bool {
    !(stopping && status.success())
}

pub(super) fn wait_command(
    ports: &BenchPorts,
    rec: &mut Collector,
    children: &mut Children,
    k: Tick,
    released_ns: u64,
    watchdog: Duration,
    stopping: bool,
) -> Result<(CommandMsg, u64), MpError> {
    let slice = CHECK_SLICE.min(watchdog);
    loop {
        match ports
            .cmd_in
            .wait(slice)
            .map_err(|e| MpError::Protocol(format!("bench: {e}")))?
        {
            Ok(m) => return Ok((m, rt::now_ns())),
            Err(WaitEnd::Timeout) | Err(WaitEnd::Interrupted) => {}
        }
        if let Some((role, st)) = children.first_exited() {
            if ends_the_run(stopping, &st) {
                return Err(MpError::StageDied {
                    stage: role,
                    status: describe(&st),
                    tick: k,
                });
            }
        }
        let waited = rt::now_ns().saturating_sub(released_ns);
        if waited > watchdog.as_nanos() as u64 {
            ports.drain(rec)?;
            let stopped = children.stopped();
            let stage = stopped.unwrap_or_else(|| stalled_stage(rec, k));
            return Err(MpError::Watchdog {
                stage,
                tick: k,
                waited: Duration::from_nanos(waited),
                stopped: stopped.is_some(),
            });
        }
    }
}

/// The scheduler loop: releases tick after tick, collects, closes each tick on its command, and
/// ends the run with the stop round. On success the stop message has gone round the ring.
pub(super) fn schedule(
    scn: &Scenario,
    opts: &MpOptions,
    ports: &mut BenchPorts,
    children: &mut Children,
    rec: &mut Collector,
    stream: &mut TickFeed,
) -> Result<Scheduled, MpError> {
    let max_ticks = scn.max_ticks() as usize;
    let mut end = scn.run_end();
    let pacing = Pacing::new(opts.pace, scn.tau_ns(), opts.spin_us);
    let mut missed = super::missed::MissedTicks::new(max_ticks);
    let mut first_release = 0u64;
    let mut last_cmd_ns = 0u64;
    let mut k: Tick = 0;
    let mut interrupted: Option<i32> = None;
    loop {
        let deadline = pacing.deadline(k);
        pacing.wait_release(deadline);
        if let Some(sig) = rt::termination_signal() {
            interrupted = Some(sig);
            break;
        }
        let release_ns = release(ports, k, deadline, 0)?;
        if k == 0 {
            first_release = release_ns;
        }
        rec.timing[k as usize].deadline_ns = deadline;
        rec.timing[k as usize].release_ns = release_ns;
        // Record the ticks before while the ring works on this one, and stream the completed
        // ones to the log.
        ports.drain(rec)?;
        stream.push(rec, rec.complete())?;
        // The tick in flight is completed even after a SIGINT: the ring then stops cleanly.
        let (c, recv_ns) = wait_command(ports, rec, children, k, release_ns, opts.watchdog, false)?;
        if c.hdr.tick != k || c.hdr.flags & FLAG_STOP != 0 {
            return Err(MpError::Protocol(format!(
                "bench: topic command: expected tick {k}, got tick {}{}",
                c.hdr.tick,
                if c.hdr.flags & FLAG_STOP != 0 {
                    " (stop)"
                } else {
                    ""
                }
            )));
        }
        rec.cmd(&c)?;
        last_cmd_ns = recv_ns;
        if pacing.missed(deadline, recv_ns) {
            missed.mark(k);
        }
        if let Some(p) = &opts.progress {
            p.store(k + 1, Ordering::Relaxed);
        }
        let last = match opts.ticks {
            Some(n) => k + 1 >= n,
            None => end.is_last(k, c.body.active),
        };
        if last {
            k += 1;
            break;
        }
        k += 1;
        if k as usize >= max_ticks {
            return Err(MpError::Protocol(format!(
                "bench: the run did not end within the scenario's {max_ticks} ticks"
            )));
        }
    }
    let n = k;
    let wall_ns = last_cmd_ns.saturating_sub(first_release);
    stop_round(ports, children, rec, stream, n)?;
    if let Some(signal) = interrupted {
        children.wait_all(Instant::now() + STOP_GRACE);
        return Err(MpError::Interrupted { signal, ticks: n });
    }
    Ok(Scheduled {
        ticks: n,
        missed: missed.count(),
        missed_ticks: missed.ticks(),
        wall_ns,
    })
}

/// The stop: tick n with FLAG_STOP goes round the ring; the controller's stop comes back. Then
/// every topic must have delivered exactly one sample per tick and its stop message.
fn stop_round(
    ports: &mut BenchPorts,
    children: &mut Children,
    rec: &mut Collector,
    stream: &mut TickFeed,
    n: Tick,
) -> Result<(), MpError> {
    let stop_ns = release(ports, n, 0, FLAG_STOP)?;
    let (c, _) = wait_command(ports, rec, children, n, stop_ns, STOP_GRACE, true)?;
    if c.hdr.flags & FLAG_STOP == 0 {
        return Err(MpError::Protocol(format!(
            "bench: topic command: expected the stop message, got tick {}",
            c.hdr.tick
        )));
    }
    rec.cmd(&c)?;
    ports.drain(rec)?;
    if n > 0 {
        let last = &mut rec.timing[n as usize - 1];
        if rec.stop_cmd_recv_ns != 0 {
            last.cmd_recv_ns = rec.stop_cmd_recv_ns;
        }
    }
    // Exactly one sample per topic per tick, and every stop message seen.
    let counts = [rec.next[0], rec.next[1], rec.next[2], rec.next[3]];
    if counts.iter().any(|&c| c != n)
        || !(rec.plant_stopped && rec.meas_stopped && rec.est_stopped && rec.cmd_stopped)
    {
        return Err(MpError::Protocol(format!(
            "bench: lost samples: {n} ticks but plant {}, meas {}, estimate {}, command {} samples",
            counts[0], counts[1], counts[2], counts[3]
        )));
    }
    stream.push(rec, n)
}

#[cfg(test)]
mod stop_round_tests {
    use super::ends_the_run;
    use std::os::unix::process::ExitStatusExt;
    use std::process::ExitStatus;

    /// The race seen under load (tests/it/load.rs, 2026-12-17): the estimator forwarded the stop
    /// and exited 0 before the controller's stop reached the bench, and the run failed with
    /// "stage estimator exited at tick 500".
    #[test]
    fn a_clean_exit_after_the_stop_does_not_fail_the_run() {
        let ok = ExitStatus::from_raw(0);
        let failed = ExitStatus::from_raw(1 << 8);
        let killed = ExitStatus::from_raw(9);
        assert!(!ends_the_run(true, &ok));
        assert!(ends_the_run(true, &failed));
        assert!(ends_the_run(true, &killed));
        // Before the stop any exit is a stage that died.
        assert!(ends_the_run(false, &ok));
        assert!(ends_the_run(false, &failed));
    }
}
