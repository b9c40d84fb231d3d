//! Per-miss attribution: for every missed deadline, and every tick whose latency (deadline ->
//! command at the plant) is over a threshold, which segment of the tick took the budget, and
//! whether the platform thread (measured into [`crate::platform`]) stalled in the same window.
//!
//! A tick's time from its deadline to its command reaching the plant is the sum of ten segments
//! (all from the tick's [`TickTiming`], CLOCK_MONOTONIC ns of one machine): the release jitter
//! (release - deadline), the five hops (release -> plant, plant -> sensor, sensor -> estimator,
//! estimator -> controller, controller -> plant: a publish -> its receiver's wake-up) and the
//! four stages' compute (inputs complete -> output published). The segment that took the budget
//! is a hop or a stage that alone took more than the tick's budget (one period; the longest
//! such), else the segment furthest above its own median over the ring (so a stage that is
//! always a little slow is not blamed for a hop that was late once). A stage slow on every tick
//! is so named on every tick, rather than the release jitter its lateness piles up. The cause of a flagged tick is `platform stall`
//! when the platform thread woke more than `stall` late in the tick's window [deadline, command
//! at the plant] (the machine itself lost the CPU: the ring could not have kept it), else that
//! segment. Without a platform thread (`bench run`, and `bench report` of its log) the cause is
//! the segment; a soak's log keeps the platform's stalls ([`crate::platform::LoggedStalls`]) for
//! its report.

use crate::platform::PlatformRecord;
use qc_log::TickTiming;
use qc_stages::params::TAU_NS;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The ten segments of a tick, in tick order.
pub const SEGMENTS: [&str; 10] = [
    "release jitter",
    "hop release -> plant",
    "plant compute",
    "hop plant -> sensor",
    "sensor compute",
    "hop sensor -> estimator",
    "estimator compute",
    "hop estimator -> controller",
    "controller compute",
    "hop controller -> plant",
];

/// The cause of a platform stall, as counted.
pub const PLATFORM_STALL: &str = "platform stall";
/// A flagged tick whose timing is incomplete (a stamp is missing).
pub const INCOMPLETE: &str = "incomplete timing";

/// The segments of tick `t` (ns), or None when a stamp is missing. Unpaced ticks (deadline 0)
/// have a release jitter of 0.
pub fn segments(t: &TickTiming) -> Option<[u64; 10]> {
    let stamps = [
        if t.deadline_ns == 0 {
            t.release_ns
        } else {
            t.deadline_ns
        },
        t.release_ns,
        t.plant_in_ns,
        t.plant_pub_ns,
        t.sensor_in_ns,
        t.sensor_pub_ns,
        t.estimator_in_ns,
        t.estimator_pub_ns,
        t.controller_in_ns,
        t.controller_pub_ns,
        t.cmd_recv_ns,
    ];
    if stamps.contains(&0) {
        return None;
    }
    let mut s = [0u64; 10];
    for i in 0..10 {
        s[i] = stamps[i + 1].saturating_sub(stamps[i]);
    }
    Some(s)
}

/// One flagged tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Flagged {
    /// Index in the ring's pooled timing.
    pub index: usize,
    /// Deadline (or release when unpaced), ns.
    pub start_ns: u64,
    /// Deadline -> command at the plant, ns (0 when incomplete).
    pub total_ns: u64,
    pub missed: bool,
    /// The cause counted (a segment name, [`PLATFORM_STALL`] or [`INCOMPLETE`]).
    pub cause: &'static str,
    /// The segment furthest above its median (also for platform stalls).
    pub segment: Option<&'static str>,
    /// Platform wake-ups more than `stall` late in the tick's window.
    pub platform_stalls: usize,
}

/// The attribution of one ring.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Attribution {
    pub threshold_ns: u64,
    pub stall_ns: u64,
    /// Whether a platform thread ran beside the ring.
    pub with_platform: bool,
    pub flagged: Vec<Flagged>,
}

impl Attribution {
    /// Counts per cause of the missed ticks (`missed`) or of the ticks over the threshold.
    pub fn counts(&self, missed: bool) -> BTreeMap<&'static str, u64> {
        let mut m = BTreeMap::new();
        for f in self.flagged.iter().filter(|f| {
            if missed {
                f.missed
            } else {
                f.total_ns > self.threshold_ns
            }
        }) {
            *m.entry(f.cause).or_insert(0) += 1;
        }
        m
    }

    /// "31: 22 platform stall, 6 controller compute, 3 hop estimator -> controller" (largest
    /// first); "0" when there is none.
    pub fn summary(&self, missed: bool) -> String {
        let c = self.counts(missed);
        let total: u64 = c.values().sum();
        if total == 0 {
            return "0".into();
        }
        let mut v: Vec<_> = c.into_iter().collect();
        v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
        let parts: Vec<String> = v.iter().map(|(k, n)| format!("{n} {k}")).collect();
        format!("{total}: {}", parts.join(", "))
    }

    /// What a run's summary keeps of it: the thresholds and the counts per cause.
    pub fn to_summary(&self) -> AttributionSummary {
        let side = |missed: bool| {
            let c = self.counts(missed);
            CauseCounts {
                total: c.values().sum(),
                causes: c.into_iter().map(|(k, n)| (k.to_string(), n)).collect(),
            }
        };
        AttributionSummary {
            threshold_us: self.threshold_ns as f64 / 1000.0,
            stall_us: self.stall_ns as f64 / 1000.0,
            platform: self.with_platform,
            misses: side(true),
            over_threshold: side(false),
        }
    }
}

/// The attribution as a run's summary and `--json` state it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AttributionSummary {
    pub threshold_us: f64,
    pub stall_us: f64,
    /// Whether a platform thread ran beside the ring.
    pub platform: bool,
    pub misses: CauseCounts,
    pub over_threshold: CauseCounts,
}

/// Flagged ticks per cause.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CauseCounts {
    pub total: u64,
    pub causes: BTreeMap<String, u64>,
}

/// The hop or stage (not the release jitter, which is the lateness of the ticks before) that
/// alone took more than the tick's budget, the longest if several.
fn over_budget(s: &[u64; 10]) -> Option<usize> {
    s.iter()
        .enumerate()
        .skip(1)
        .filter(|&(_, &v)| v > TAU_NS)
        .max_by_key(|&(i, &v)| (v, std::cmp::Reverse(i)))
        .map(|(i, _)| i)
}

/// Attributes the flagged ticks of a ring: `missed` holds indices into `timing` (sorted or
/// not); a tick is also flagged when deadline -> command at the plant exceeds `threshold_ns`.
pub fn attribute(
    timing: &[TickTiming],
    missed: &[usize],
    platform: Option<&PlatformRecord>,
    threshold_ns: u64,
    stall_ns: u64,
) -> Attribution {
    let segs: Vec<Option<[u64; 10]>> = timing.iter().map(segments).collect();
    let mut medians = [0u64; 10];
    for (i, m) in medians.iter_mut().enumerate() {
        let mut v: Vec<u64> = segs.iter().flatten().map(|s| s[i]).collect();
        if !v.is_empty() {
            let mid = v.len() / 2;
            *m = *v.select_nth_unstable(mid).1;
        }
    }
    let missed_set: std::collections::BTreeSet<usize> = missed.iter().copied().collect();
    let mut flagged = Vec::new();
    for (index, (t, s)) in timing.iter().zip(&segs).enumerate() {
        let total: u64 = s.map_or(0, |s| s.iter().sum());
        let is_missed = missed_set.contains(&index);
        if !is_missed && total <= threshold_ns {
            continue;
        }
        let start = if t.deadline_ns == 0 {
            t.release_ns
        } else {
            t.deadline_ns
        };
        let segment = s.map(|s| {
            if let Some(i) = over_budget(&s) {
                return SEGMENTS[i];
            }
            let (i, _) = s
                .iter()
                .zip(&medians)
                .map(|(v, m)| v.saturating_sub(*m))
                .enumerate()
                .max_by_key(|&(i, x)| (x, std::cmp::Reverse(i)))
                .unwrap_or((0, 0));
            SEGMENTS[i]
        });
        let end = if t.cmd_recv_ns != 0 {
            t.cmd_recv_ns
        } else {
            start + threshold_ns.max(1)
        };
        let platform_stalls = platform.map_or(0, |p| p.stalls_in(start, end, stall_ns));
        let cause = if platform_stalls > 0 {
            PLATFORM_STALL
        } else {
            segment.unwrap_or(INCOMPLETE)
        };
        flagged.push(Flagged {
            index,
            start_ns: start,
            total_ns: total,
            missed: is_missed,
            cause,
            segment,
            platform_stalls,
        });
    }
    Attribution {
        threshold_ns,
        stall_ns,
        with_platform: platform.is_some(),
        flagged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::platform::PlatformSample;

    fn tick(k: u64, controller_extra: u64, hop_extra: u64) -> TickTiming {
        let d = 1_000_000 * (k + 1);
        TickTiming {
            tick: k,
            deadline_ns: d,
            release_ns: d + 1_000,
            plant_in_ns: d + 10_000,
            plant_pub_ns: d + 12_000,
            sensor_in_ns: d + 20_000,
            sensor_pub_ns: d + 21_000,
            estimator_in_ns: d + 30_000,
            estimator_pub_ns: d + 31_000,
            controller_in_ns: d + 40_000 + hop_extra,
            controller_pub_ns: d + 45_000 + hop_extra + controller_extra,
            cmd_recv_ns: d + 55_000 + hop_extra + controller_extra,
        }
    }

    #[test]
    fn each_flagged_tick_gets_the_segment_that_grew_or_the_platform() {
        let mut t: Vec<TickTiming> = (0..100).map(|k| tick(k, 0, 0)).collect();
        t[10] = tick(10, 1_500_000, 0); // the controller ate the budget: a miss
        t[20] = tick(20, 0, 600_000); // hop estimator -> controller, over the threshold
        t[30] = tick(30, 0, 1_200_000); // a miss while the platform stalled
        t[40].cmd_recv_ns = 0; // a miss with incomplete timing
        let mut p = PlatformRecord::default();
        for k in 0..200u64 {
            let d = 500_000 * (k + 1);
            let late = if d == 31_000_000 { 900_000 } else { 5_000 };
            p.samples.push(PlatformSample {
                deadline_ns: d,
                wake_ns: d + late,
            });
        }
        let a = attribute(&t, &[10, 30, 40], Some(&p), 500_000, 100_000);
        assert_eq!(a.flagged.len(), 4, "{a:?}");
        let m = a.counts(true);
        assert_eq!(m["controller compute"], 1);
        assert_eq!(m[PLATFORM_STALL], 1);
        assert_eq!(m[INCOMPLETE], 1);
        assert_eq!(a.flagged[2].segment, Some("hop estimator -> controller"));
        let o = a.counts(false);
        assert_eq!(o["hop estimator -> controller"], 1);
        assert_eq!(o.values().sum::<u64>(), 3, "{o:?}");
        assert_eq!(
            a.summary(true),
            "3: 1 controller compute, 1 incomplete timing, 1 platform stall"
        );
        let j = serde_json::to_value(a.to_summary()).unwrap();
        assert_eq!(j["misses"]["total"], 3);
        assert_eq!(j["over_threshold"]["causes"]["platform stall"], 1);
        // Without the platform thread the stalled tick goes to its segment.
        let b = attribute(&t, &[10, 30, 40], None, 500_000, 100_000);
        assert_eq!(b.counts(true)["hop estimator -> controller"], 1);
    }

    /// Issue #25: a controller that takes 5 ms on every tick (1000 of 1000 missed) was blamed on
    /// release jitter and hops, each segment being compared with its own median (the
    /// controller's is 5 ms too). Against the tick's budget it is named on every tick.
    #[test]
    fn a_stage_over_the_budget_on_every_tick_is_named() {
        let t: Vec<TickTiming> = (0..1000)
            .map(|k| {
                let mut x = tick(k, 5_000_000, 0);
                // Each tick is released when the one before closed: 4 ms later per tick (the
                // release jitter piles up), and the other segments vary a little, as they do.
                let late = k * 4_000_000 + (k * 7919) % 13_000;
                for v in [
                    &mut x.release_ns,
                    &mut x.plant_in_ns,
                    &mut x.plant_pub_ns,
                    &mut x.sensor_in_ns,
                    &mut x.sensor_pub_ns,
                    &mut x.estimator_in_ns,
                    &mut x.estimator_pub_ns,
                    &mut x.controller_in_ns,
                    &mut x.controller_pub_ns,
                    &mut x.cmd_recv_ns,
                ] {
                    *v += late;
                }
                x.plant_in_ns += (k * 104_729) % 17_000;
                x
            })
            .collect();
        let all: Vec<usize> = (0..1000).collect();
        let a = attribute(&t, &all, None, 500_000, 0);
        assert_eq!(
            a.counts(true).get("controller compute"),
            Some(&1000),
            "{:?}",
            a.counts(true)
        );
    }
}
