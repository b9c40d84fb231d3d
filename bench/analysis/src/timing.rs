//! Timing statistics of a run, from the per-tick timing the bench assembles from the message
//! headers (`qc_wire::TickTiming`, CLOCK_MONOTONIC ns of one machine).
//!
//! - loop latency: plant sample k published -> command k received by the plant;
//! - per hop: release -> plant, plant -> sensor, sensor -> estimator, estimator -> controller,
//!   controller -> plant (a message's publish time -> its receiver's wake-up with it);
//! - per stage: inputs complete -> output published (the stage's step plus its publish);
//! - tick-release jitter: release - deadline (paced runs only);
//!
//! each as p50 / p90 / p99 / p99.9 / max in microseconds (hdrhistogram, 3 significant digits),
//! plus missed deadlines, ticks, ticks per second and the real-time factor (simulated time / wall
//! time).

use hdrhistogram::Histogram;
use qc_log::TickTiming;
use serde::{Deserialize, Deserializer, Serialize};

/// Percentiles of one quantity, microseconds. Serialized as
/// `{"count", "p50", "p90", "p99", "p999", "max"}`: the one JSON shape of timing in every verb
/// (`bench run --json`'s `timing`, `bench latency --json`'s rings and ratios, the MCAP log's
/// summary shown by `bench info`). `p999` (not `p99.9`) so that it is a plain identifier in jq
/// and Python (`.p999`, `t["p999"]`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Percentiles {
    /// Number of samples (0: the quantity was not measured, e.g. an in-process run).
    pub count: u64,
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}

/// Unmeasured quantities (count 0) have null percentiles, never zeros.
impl Serialize for Percentiles {
    fn serialize<S: serde::Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = ser.serialize_map(Some(6))?;
        m.serialize_entry("count", &self.count)?;
        let some = |v: f64| (self.count > 0).then_some(v);
        m.serialize_entry("p50", &some(self.p50))?;
        m.serialize_entry("p90", &some(self.p90))?;
        m.serialize_entry("p99", &some(self.p99))?;
        m.serialize_entry("p999", &some(self.p999))?;
        m.serialize_entry("max", &some(self.max))?;
        m.end()
    }
}

/// The same shape read back (from a log's `/summary`): a null percentile is 0 with count 0.
impl<'de> Deserialize<'de> for Percentiles {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Percentiles, D::Error> {
        #[derive(Deserialize)]
        struct Shape {
            count: u64,
            p50: Option<f64>,
            p90: Option<f64>,
            p99: Option<f64>,
            p999: Option<f64>,
            max: Option<f64>,
        }
        let s = Shape::deserialize(d)?;
        let v = |x: Option<f64>| x.unwrap_or(0.0);
        Ok(Percentiles {
            count: s.count,
            p50: v(s.p50),
            p90: v(s.p90),
            p99: v(s.p99),
            p999: v(s.p999),
            max: v(s.max),
        })
    }
}

impl Percentiles {
    /// From durations in ns (saturating at 60 s).
    pub fn from_ns(values: impl IntoIterator<Item = u64>) -> Percentiles {
        let Ok(mut h) = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3) else {
            return Percentiles::default();
        };
        for v in values {
            h.saturating_record(v.max(1));
        }
        if h.is_empty() {
            return Percentiles::default();
        }
        let us = |ns: u64| ns as f64 / 1000.0;
        Percentiles {
            count: h.len(),
            p50: us(h.value_at_quantile(0.50)),
            p90: us(h.value_at_quantile(0.90)),
            p99: us(h.value_at_quantile(0.99)),
            p999: us(h.value_at_quantile(0.999)),
            max: us(h.max()),
        }
    }
}

/// The five hops of the ring.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Hops {
    pub release_to_plant: Percentiles,
    pub plant_to_sensor: Percentiles,
    pub sensor_to_estimator: Percentiles,
    pub estimator_to_controller: Percentiles,
    pub controller_to_plant: Percentiles,
}

/// Inputs complete -> output published, per stage.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StageTimes {
    pub plant: Percentiles,
    pub sensor: Percentiles,
    pub estimator: Percentiles,
    pub controller: Percentiles,
}

/// The timing summary of a run (goes under "timing" in the JSON output).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TimingStats {
    pub ticks: u64,
    pub paced: bool,
    pub missed_deadlines: u64,
    pub wall_s: f64,
    pub ticks_per_s: f64,
    /// Simulated time / wall time (1.0 for a paced run that kept up).
    pub realtime_factor: f64,
    pub loop_latency: Percentiles,
    pub hops: Hops,
    pub stage: StageTimes,
    /// release - deadline; count 0 for `--pace max`.
    pub release_jitter: Percentiles,
}

fn diff(later: u64, earlier: u64) -> Option<u64> {
    (later != 0 && earlier != 0).then(|| later.saturating_sub(earlier))
}

impl TimingStats {
    /// Statistics of `t` (one entry per tick), `missed` deadlines, `wall_ns` of wall time for
    /// the ticks, `tau_ns` per tick of simulated time.
    pub fn from_ticks(t: &[TickTiming], missed: u64, wall_ns: u64, tau_ns: u64) -> TimingStats {
        let ticks = t.len() as u64;
        let paced = t.iter().any(|x| x.deadline_ns != 0);
        let p =
            |f: &dyn Fn(&TickTiming) -> Option<u64>| Percentiles::from_ns(t.iter().filter_map(f));
        let wall_s = wall_ns as f64 / 1e9;
        TimingStats {
            ticks,
            paced,
            missed_deadlines: missed,
            wall_s,
            ticks_per_s: if wall_ns > 0 {
                ticks as f64 / wall_s
            } else {
                0.0
            },
            realtime_factor: if wall_ns > 0 {
                (ticks * tau_ns) as f64 / wall_ns as f64
            } else {
                0.0
            },
            loop_latency: p(&TickTiming::loop_latency_ns),
            hops: Hops {
                release_to_plant: p(&|x| diff(x.plant_in_ns, x.release_ns)),
                plant_to_sensor: p(&|x| diff(x.sensor_in_ns, x.plant_pub_ns)),
                sensor_to_estimator: p(&|x| diff(x.estimator_in_ns, x.sensor_pub_ns)),
                estimator_to_controller: p(&|x| diff(x.controller_in_ns, x.estimator_pub_ns)),
                controller_to_plant: p(&|x| diff(x.cmd_recv_ns, x.controller_pub_ns)),
            },
            stage: StageTimes {
                plant: p(&|x| diff(x.plant_pub_ns, x.plant_in_ns)),
                sensor: p(&|x| diff(x.sensor_pub_ns, x.sensor_in_ns)),
                estimator: p(&|x| diff(x.estimator_pub_ns, x.estimator_in_ns)),
                controller: p(&|x| diff(x.controller_pub_ns, x.controller_in_ns)),
            },
            release_jitter: p(&|x| diff(x.release_ns, x.deadline_ns)),
        }
    }

    /// The rows of the table: (label, percentiles).
    pub fn rows(&self) -> Vec<(&'static str, Percentiles)> {
        let mut rows = vec![
            ("loop (plant pub -> cmd at plant)", self.loop_latency),
            ("hop release -> plant", self.hops.release_to_plant),
            ("hop plant -> sensor", self.hops.plant_to_sensor),
            ("hop sensor -> estimator", self.hops.sensor_to_estimator),
            (
                "hop estimator -> controller",
                self.hops.estimator_to_controller,
            ),
            ("hop controller -> plant", self.hops.controller_to_plant),
            ("stage plant (in -> pub)", self.stage.plant),
            ("stage sensor (in -> pub)", self.stage.sensor),
            ("stage estimator (in -> pub)", self.stage.estimator),
            ("stage controller (in -> pub)", self.stage.controller),
        ];
        if self.paced {
            rows.push(("release jitter (release - deadline)", self.release_jitter));
        }
        rows
    }

    /// A table for people: aligned columns, microseconds.
    pub fn table(&self) -> String {
        let rows = self.rows();
        let w = rows
            .iter()
            .map(|r| r.0.len())
            .max()
            .unwrap_or(0)
            .max("timing, us".len());
        let mut s = String::new();
        s.push_str(&format!(
            "{:<w$} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
            "timing, us", "p50", "p90", "p99", "p99.9", "max"
        ));
        for (label, p) in rows {
            if p.count == 0 {
                s.push_str(&format!(
                    "{label:<w$} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
                    "-", "-", "-", "-", "-"
                ));
            } else {
                s.push_str(&format!(
                    "{label:<w$} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1}\n",
                    p.p50, p.p90, p.p99, p.p999, p.max
                ));
            }
        }
        s.push_str(&format!(
            "ticks {}  wall {:.3} s  {:.0} ticks/s  real-time factor {:.2}  missed deadlines {}{}\n",
            self.ticks,
            self.wall_s,
            self.ticks_per_s,
            self.realtime_factor,
            self.missed_deadlines,
            if self.paced { "" } else { " (not paced)" }
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(k: u64, base: u64) -> TickTiming {
        TickTiming {
            tick: k,
            deadline_ns: base,
            release_ns: base + 1_000,
            plant_in_ns: base + 11_000,
            plant_pub_ns: base + 12_000,
            sensor_in_ns: base + 22_000,
            sensor_pub_ns: base + 23_000,
            estimator_in_ns: base + 33_000,
            estimator_pub_ns: base + 34_000,
            controller_in_ns: base + 44_000,
            controller_pub_ns: base + 45_000,
            cmd_recv_ns: base + 55_000,
        }
    }

    #[test]
    fn statistics_of_a_known_ring() {
        let t: Vec<TickTiming> = (0..1000).map(|k| tick(k, 1_000_000 * (k + 1))).collect();
        let s = TimingStats::from_ticks(&t, 3, 1_000_000_000, 1_000_000);
        assert_eq!(s.ticks, 1000);
        assert!(s.paced);
        assert_eq!(s.missed_deadlines, 3);
        assert!(
            (s.loop_latency.p50 - 43.0).abs() < 0.1,
            "{:?}",
            s.loop_latency
        );
        assert!((s.hops.release_to_plant.p99 - 10.0).abs() < 0.1);
        assert!((s.hops.controller_to_plant.max - 10.0).abs() < 0.1);
        assert!((s.stage.estimator.p50 - 1.0).abs() < 0.01);
        assert!((s.release_jitter.p999 - 1.0).abs() < 0.01);
        assert!((s.realtime_factor - 1.0).abs() < 1e-9);
        assert!((s.ticks_per_s - 1000.0).abs() < 1e-9);
        let table = s.table();
        assert!(table.contains("loop"), "{table}");
        let widths: Vec<usize> = table.lines().take(12).map(|l| l.len()).collect();
        assert!(widths.windows(2).all(|w| w[0] == w[1]), "{table}");
        let json = serde_json::to_value(&s).unwrap();
        assert!(json["loop_latency"]["p999"].is_number());
        assert!(json["loop_latency"].get("p99.9").is_none());
    }

    #[test]
    fn unmeasured_quantities_are_empty() {
        let t = vec![TickTiming::default(); 10];
        let s = TimingStats::from_ticks(&t, 0, 0, 1_000_000);
        assert_eq!(s.loop_latency.count, 0);
        assert!(!s.paced);
        assert!(s.table().contains('-'));
        let json = serde_json::to_value(&s).unwrap();
        assert!(json["loop_latency"]["p999"].is_null(), "{json}");
        assert_eq!(json["loop_latency"]["count"], 0);
    }
}
