//! The platform's own floor: a cyclictest-like timer thread beside the rings.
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

use qc_runtime::rt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// One wake-up of the platform thread: its deadline and when it woke (CLOCK_MONOTONIC ns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlatformSample {
    pub deadline_ns: u64,
    pub wake_ns: u64,
}

impl PlatformSample {
    /// wake - deadline, ns.
    pub fn latency_ns(&self) -> u64 {
        self.wake_ns.saturating_sub(self.deadline_ns)
    }
}

/// What the platform thread measured.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlatformRecord {
    /// In time order.
    pub samples: Vec<PlatformSample>,
    /// Wake-ups not kept because the buffer was full.
    pub dropped: u64,
    /// Wake-ups that came after the next deadline (the period was lost entirely).
    pub overruns: u64,
    /// Settings the thread could not get (pinning, FIFO), as warnings.
    pub warnings: Vec<String>,
}

/// What a log keeps of the platform thread (in its `/summary`, key `platform`): the wake-ups
/// later than `stall_ns` (all that per-miss attribution needs) and the attribution's thresholds,
/// so that `bench report RUN.mcap` attributes the misses as the run did.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedStalls {
    pub stall_ns: u64,
    pub threshold_ns: u64,
    pub record: PlatformRecord,
}

impl LoggedStalls {
    /// `{"stall_ns", "threshold_ns", "samples", "stalls": [[deadline_ns, wake_ns], ...]}`.
    pub fn to_json(record: &PlatformRecord, stall_ns: u64, threshold_ns: u64) -> serde_json::Value {
        let stalls: Vec<[u64; 2]> = record
            .samples
            .iter()
            .filter(|s| s.latency_ns() > stall_ns)
            .map(|s| [s.deadline_ns, s.wake_ns])
            .collect();
        serde_json::json!({
            "stall_ns": stall_ns, "threshold_ns": threshold_ns,
            "samples": record.samples.len(), "stalls": stalls,
        })
    }

    /// The stalls of a log's summary, if the run had a platform thread.
    pub fn from_json(v: &serde_json::Value) -> Option<LoggedStalls> {
        let samples = v["stalls"]
            .as_array()?
            .iter()
            .map(|p| {
                Some(PlatformSample {
                    deadline_ns: p.get(0)?.as_u64()?,
                    wake_ns: p.get(1)?.as_u64()?,
                })
            })
            .collect::<Option<Vec<_>>>()?;
        Some(LoggedStalls {
            stall_ns: v["stall_ns"].as_u64()?,
            threshold_ns: v["threshold_ns"].as_u64()?,
            record: PlatformRecord {
                samples,
                ..PlatformRecord::default()
            },
        })
    }
}

impl PlatformRecord {
    /// The wake-up latencies as percentiles (µs).
    pub fn percentiles(&self) -> crate::timing::Percentiles {
        crate::timing::Percentiles::from_ns(self.samples.iter().map(|s| s.latency_ns()))
    }

    /// The samples whose wake-up was more than `stall_ns` late and whose late interval
    /// [deadline, wake] overlaps [from_ns, to_ns].
    pub fn stalls_in(&self, from_ns: u64, to_ns: u64, stall_ns: u64) -> usize {
        // Samples are in time order: start at the first whose wake is at or after `from_ns`.
        let i = self.samples.partition_point(|s| s.wake_ns < from_ns);
        self.samples[i..]
            .iter()
            .take_while(|s| s.deadline_ns <= to_ns)
            .filter(|s| s.latency_ns() > stall_ns)
            .count()
    }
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
    ) -> Result<PlatformProbe, String> {
        let stop = Arc::new(AtomicBool::new(false));
        let s2 = stop.clone();
        let handle = std::thread::Builder::new()
            .name("qc-platform".into())
            .spawn(move || probe(cpu, fifo, tau_ns, capacity, &s2))
            .map_err(|e| format!("platform thread: cannot start: {e}"))?;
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
    fn stalls_are_found_in_their_window_only() {
        let ms = 1_000_000;
        let mut r = PlatformRecord::default();
        for k in 1..=10u64 {
            let late = if k == 5 { 3 * ms } else { 10_000 };
            r.samples.push(PlatformSample {
                deadline_ns: k * ms,
                wake_ns: k * ms + late,
            });
        }
        // Sample 5 was asleep 5 ms .. 8 ms.
        assert_eq!(r.stalls_in(6 * ms, 7 * ms, 100_000), 1);
        assert_eq!(r.stalls_in(9 * ms, 10 * ms, 100_000), 0);
        assert_eq!(r.stalls_in(ms, 4 * ms, 100_000), 0);
        assert_eq!(r.stalls_in(ms, 4 * ms, 5_000), 4);
        assert!((r.percentiles().max - 3000.0).abs() < 5.0);
    }

    #[test]
    fn a_logs_stalls_give_the_same_counts_as_the_whole_record() {
        let ms = 1_000_000;
        let mut r = PlatformRecord::default();
        for k in 1..=100u64 {
            let late = if k % 7 == 0 { 300_000 } else { 5_000 };
            r.samples.push(PlatformSample {
                deadline_ns: k * ms,
                wake_ns: k * ms + late,
            });
        }
        let j = LoggedStalls::to_json(&r, 100_000, 500_000);
        assert_eq!(j["stalls"].as_array().unwrap().len(), 14, "{j}");
        let back = LoggedStalls::from_json(&j).unwrap();
        assert_eq!((back.stall_ns, back.threshold_ns), (100_000, 500_000));
        for (a, b) in [
            (0, 100 * ms),
            (6 * ms, 8 * ms),
            (8 * ms, 13 * ms),
            (20 * ms, 21 * ms),
        ] {
            assert_eq!(
                back.record.stalls_in(a, b, 100_000),
                r.stalls_in(a, b, 100_000),
                "[{a}, {b}]"
            );
        }
        assert!(LoggedStalls::from_json(&serde_json::json!({"mode": "x"})).is_none());
    }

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
