//! The platform's own floor: a cyclictest-like timer thread beside the rings (what it measured,
//! and what a log keeps of it, is `qc_analysis::platform`'s).
//!
//! One thread in the bench process, pinned to the ring's first CPU and at the ring's scheduling
//! (SCHED_FIFO at the stages' priority with `--fifo`, normal otherwise; timer slack 1 ns), sleeps
//! with absolute CLOCK_MONOTONIC deadlines every `tau` (clock_nanosleep TIMER_ABSTIME, no spin)
//! and records when it woke. Its wake-up latency (wake - deadline) is the machine's own jitter:
//! what any 1 kHz loop on that CPU would see with no transport and no work. It runs through every
//! round of every ring, so the bench, the baseline and the platform are measured in the same
//! window, and a stall of the machine (a KVM guest losing its vCPU) shows up in the platform's
//! samples at the same time as in the ring's.
//!
//! The samples go to a buffer allocated before the thread starts; when it is full the thread
//! counts the wake-ups it could not keep (`dropped`) and allocates nothing.

use crate::ThreadError;
use qc_analysis::platform::{PlatformRecord, PlatformSample};
use qc_rt as rt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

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
        rt::allowed_cpus().len()
    )
}

/// A running platform thread; [`PlatformProbe::stop`] ends it and returns its record.
pub struct PlatformProbe {
    stop: Arc<AtomicBool>,
    handle: JoinHandle<PlatformRecord>,
}

impl PlatformProbe {
    /// Starts the thread on `cpu` (None: unpinned), SCHED_FIFO at `fifo` when given, period
    /// `tau_ns`, room for `capacity` samples.
    pub fn start(
        cpu: Option<usize>,
        fifo: Option<i32>,
        tau_ns: u64,
        capacity: usize,
    ) -> Result<PlatformProbe, ThreadError> {
        let stop = Arc::new(AtomicBool::new(false));
        let s2 = stop.clone();
        let handle = std::thread::Builder::new()
            .name("qc-platform".into())
            .spawn(move || probe(cpu, fifo, tau_ns, capacity, &s2))
            .map_err(|source| ThreadError {
                thread: "platform thread",
                source,
            })?;
        Ok(PlatformProbe { stop, handle })
    }

    /// Stops the thread (at its next wake-up) and returns what it measured.
    pub fn stop(self) -> PlatformRecord {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.join().unwrap_or_else(|_| PlatformRecord {
            warnings: vec!["platform thread panicked".into()],
            ..PlatformRecord::default()
        })
    }
}

fn probe(
    cpu: Option<usize>,
    fifo: Option<i32>,
    tau: u64,
    capacity: usize,
    stop: &AtomicBool,
) -> PlatformRecord {
    let mut rec = PlatformRecord {
        samples: Vec::with_capacity(capacity),
        ..PlatformRecord::default()
    };
    // Touch every page of the buffer now (non-zero, so that it is not a lazily mapped calloc):
    // no page fault in the loop, and the process's resident memory does not grow with the
    // samples (a soak checks that).
    let fill = PlatformSample {
        deadline_ns: u64::MAX,
        wake_ns: u64::MAX,
    };
    rec.samples.resize(capacity, fill);
    std::hint::black_box(&mut rec.samples);
    rec.samples.clear();
    if let Some(c) = cpu {
        if let Err(e) = rt::pin_to_cpu(c) {
            rec.warnings.push(format!("platform thread: {e}"));
        }
    }
    if let Some(p) = fifo {
        if let Err(e) = rt::set_fifo(p) {
            rec.warnings
                .push(format!("platform thread: {e}; normal scheduling"));
        }
    }
    let _ = rt::set_timer_slack_ns(1);
    let mut deadline = rt::now_ns() + tau;
    while !stop.load(Ordering::Relaxed) {
        while !rt::sleep_until_ns(deadline) {}
        let wake = rt::now_ns();
        if rec.samples.len() < rec.samples.capacity() {
            rec.samples.push(PlatformSample {
                deadline_ns: deadline,
                wake_ns: wake,
            });
        } else {
            rec.dropped += 1;
        }
        if wake > deadline + tau {
            rec.overruns += 1;
        }
        // As cyclictest: the next period follows the last deadline, not the late wake-up.
        deadline += tau;
    }
    rec
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thread_wakes_every_period_and_stops() {
        let p = PlatformProbe::start(None, None, 1_000_000, 10_000).unwrap();
        let t0 = rt::now_ns();
        // Wait on the clock for 150 periods (the thread's own samples are the measurement; the
        // slack covers a thread that starts late on a loaded machine: after a late start or a
        // stall it catches up, one sample per period).
        while rt::now_ns() < t0 + 150_000_000 {
            std::thread::yield_now();
        }
        let r = p.stop();
        assert!(r.samples.len() >= 40, "{} samples", r.samples.len());
        assert!(r
            .samples
            .windows(2)
            .all(|w| w[1].deadline_ns == w[0].deadline_ns + 1_000_000));
        assert_eq!(r.dropped, 0);
    }
}
