//! What the platform thread measured (its probe runs in qc-session, beside the rings of
//! `bench latency` and `bench soak`): every wake-up's deadline and when it came, and what a
//! log keeps of it for the attribution of its misses ([`LoggedStalls`]).

use crate::timing::Percentiles;
use serde::{Deserialize, Serialize};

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

impl PlatformRecord {
    /// The wake-up latencies as percentiles (µs).
    pub fn percentiles(&self) -> Percentiles {
        Percentiles::from_ns(self.samples.iter().map(|s| s.latency_ns()))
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

/// What a log keeps of the platform thread (in its `/summary`, key `platform`): the wake-ups
/// later than `stall_ns` (all that per-miss attribution needs) and the attribution's
/// thresholds, so that `bench report RUN.mcap` attributes the misses as the run did. Its JSON
/// is `{"stall_ns", "threshold_ns", "samples", "stalls": [[deadline_ns, wake_ns], ...]}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LoggedStalls {
    pub stall_ns: u64,
    pub threshold_ns: u64,
    /// Wake-ups the thread measured in all.
    pub samples: u64,
    /// The stalls: [deadline, wake] of each wake-up later than `stall_ns`, in time order.
    pub stalls: Vec<[u64; 2]>,
}

impl LoggedStalls {
    /// What a log keeps of `record`.
    pub fn of(record: &PlatformRecord, stall_ns: u64, threshold_ns: u64) -> LoggedStalls {
        LoggedStalls {
            stall_ns,
            threshold_ns,
            samples: record.samples.len() as u64,
            stalls: record
                .samples
                .iter()
                .filter(|s| s.latency_ns() > stall_ns)
                .map(|s| [s.deadline_ns, s.wake_ns])
                .collect(),
        }
    }

    /// The stalls as a record (its samples the stalls alone: enough for
    /// [`PlatformRecord::stalls_in`] with a threshold at or above `stall_ns`).
    pub fn record(&self) -> PlatformRecord {
        PlatformRecord {
            samples: self
                .stalls
                .iter()
                .map(|&[deadline_ns, wake_ns]| PlatformSample {
                    deadline_ns,
                    wake_ns,
                })
                .collect(),
            ..PlatformRecord::default()
        }
    }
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
        let j = serde_json::to_value(LoggedStalls::of(&r, 100_000, 500_000)).unwrap();
        assert_eq!(j["stalls"].as_array().unwrap().len(), 14, "{j}");
        assert_eq!(j["samples"], 100);
        let back: LoggedStalls = serde_json::from_value(j).unwrap();
        assert_eq!((back.stall_ns, back.threshold_ns), (100_000, 500_000));
        for (a, b) in [
            (0, 100 * ms),
            (6 * ms, 8 * ms),
            (8 * ms, 13 * ms),
            (20 * ms, 21 * ms),
        ] {
            assert_eq!(
                back.record().stalls_in(a, b, 100_000),
                r.stalls_in(a, b, 100_000),
                "[{a}, {b}]"
            );
        }
        assert!(serde_json::from_value::<LoggedStalls>(serde_json::json!({"mode": "x"})).is_err());
    }
}
