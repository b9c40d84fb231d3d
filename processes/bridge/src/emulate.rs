//! `qc-bridge host --emulate-delay-us D --emulate-jitter-us J --seed N`: a **test option** that
//! stands in for a network this machine does not have (the kernel has no netem). The host holds
//! each reply (a session's output, an echo) for a delay drawn uniformly from [D - J, D + J] µs,
//! seeded, before it sends it, so that a round trip over loopback costs what one over a slower
//! link would. The draws are a counter-based stream (splitmix64: draw i is a function of the
//! seed and i alone), lock-free, so that Zenoh's callbacks may draw too. The host measures each
//! hold on its own clock ([`HoldStats`]) and reports them when the session or the echo ends.

use crate::error::DelayError;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The longest emulated delay the option accepts (a tick is 1 ms: more is no network).
pub const MAX_DELAY_US: u64 = 100_000;
/// Holds shorter than this are spun out; longer ones sleep first (the kernel's timer slack is
/// about 50 µs), then spin the rest.
const SPIN_NS: u64 = 120_000;

/// The seeded delay stream.
#[derive(Debug)]
pub struct EmulatedDelay {
    pub delay_us: u64,
    pub jitter_us: u64,
    pub seed: u64,
    counter: AtomicU64,
}

const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// splitmix64's output function.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl EmulatedDelay {
    /// The option's values, checked: the error names the option.
    pub fn new(delay_us: u64, jitter_us: u64, seed: u64) -> Result<Self, DelayError> {
        if delay_us == 0 || delay_us > MAX_DELAY_US {
            return Err(DelayError::Delay { delay_us });
        }
        if jitter_us > delay_us {
            return Err(DelayError::Jitter {
                jitter_us,
                delay_us,
            });
        }
        Ok(EmulatedDelay {
            delay_us,
            jitter_us,
            seed,
            counter: AtomicU64::new(0),
        })
    }

    /// The bounds of a draw, ns.
    pub fn bounds_ns(&self) -> (u64, u64) {
        (
            (self.delay_us - self.jitter_us) * 1000,
            (self.delay_us + self.jitter_us) * 1000,
        )
    }

    /// Draw `i` of the stream: uniform over [D - J, D + J] µs, in ns.
    pub fn draw_ns(&self, i: u64) -> u64 {
        let (lo, hi) = self.bounds_ns();
        let z = mix(self
            .seed
            .wrapping_add(GAMMA.wrapping_mul(i.wrapping_add(1))));
        lo + z % (hi - lo + 1)
    }

    /// The next draw of the stream.
    pub fn next_ns(&self) -> u64 {
        self.draw_ns(self.counter.fetch_add(1, Ordering::Relaxed))
    }

    /// Holds the reply that was ready at `ready` until `ready` + the next draw; records the draw
    /// and the hold (on this host's clock) in `stats`.
    pub fn hold(&self, ready: Instant, stats: &HoldStats) {
        let d = self.next_ns();
        let until = ready + Duration::from_nanos(d);
        let left = until.saturating_duration_since(Instant::now());
        if left.as_nanos() as u64 > SPIN_NS {
            std::thread::sleep(left - Duration::from_nanos(SPIN_NS));
        }
        while Instant::now() < until {
            std::hint::spin_loop();
        }
        stats.record(d, ready.elapsed().as_nanos() as u64);
    }

    /// The option as the host states it.
    pub fn describe(&self) -> String {
        format!(
            "{} ± {} µs (seed {})",
            self.delay_us, self.jitter_us, self.seed
        )
    }
}

/// What the holds were: the draws and the measured holds (ns), lock-free.
#[derive(Debug)]
pub struct HoldStats {
    pub count: AtomicU64,
    pub drawn_min: AtomicU64,
    pub drawn_max: AtomicU64,
    pub held_min: AtomicU64,
    pub held_max: AtomicU64,
    pub held_sum: AtomicU64,
}

impl Default for HoldStats {
    fn default() -> Self {
        HoldStats {
            count: AtomicU64::new(0),
            drawn_min: AtomicU64::new(u64::MAX),
            drawn_max: AtomicU64::new(0),
            held_min: AtomicU64::new(u64::MAX),
            held_max: AtomicU64::new(0),
            held_sum: AtomicU64::new(0),
        }
    }
}

impl HoldStats {
    pub fn record(&self, drawn_ns: u64, held_ns: u64) {
        self.count.fetch_add(1, Ordering::Relaxed);
        self.drawn_min.fetch_min(drawn_ns, Ordering::Relaxed);
        self.drawn_max.fetch_max(drawn_ns, Ordering::Relaxed);
        self.held_min.fetch_min(held_ns, Ordering::Relaxed);
        self.held_max.fetch_max(held_ns, Ordering::Relaxed);
        self.held_sum.fetch_add(held_ns, Ordering::Relaxed);
    }

    /// One line: `emulated delay: N replies, drawn A-B us, held C-D us (mean E us)`; the
    /// figures are this host's own clock.
    pub fn summary(&self) -> String {
        let n = self.count.load(Ordering::Relaxed);
        if n == 0 {
            return "emulated delay: 0 replies".into();
        }
        let us = |a: &AtomicU64| a.load(Ordering::Relaxed) as f64 / 1000.0;
        format!(
            "emulated delay: {n} replies, drawn {:.1}-{:.1} us, held {:.1}-{:.1} us (mean {:.1} us)",
            us(&self.drawn_min),
            us(&self.drawn_max),
            us(&self.held_min),
            us(&self.held_max),
            self.held_sum.load(Ordering::Relaxed) as f64 / n as f64 / 1000.0
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_stay_in_their_bounds_and_follow_the_seed() {
        let d = EmulatedDelay::new(300, 100, 7).unwrap();
        let a: Vec<u64> = (0..10_000).map(|i| d.draw_ns(i)).collect();
        assert!(a.iter().all(|&x| (200_000..=400_000).contains(&x)));
        // Uniform: both ends of the interval are reached and the mean is near the middle.
        assert!(*a.iter().min().unwrap() < 202_000 && *a.iter().max().unwrap() > 398_000);
        let mean = a.iter().sum::<u64>() as f64 / a.len() as f64;
        assert!((mean - 300_000.0).abs() < 3_000.0, "{mean}");
        let same = EmulatedDelay::new(300, 100, 7).unwrap();
        assert_eq!(
            a,
            (0..10_000).map(|_| same.next_ns()).collect::<Vec<_>>(),
            "draw i is the stream's i-th"
        );
        let other = EmulatedDelay::new(300, 100, 8).unwrap();
        assert_ne!(
            a[..10],
            (0..10).map(|i| other.draw_ns(i)).collect::<Vec<_>>()
        );
    }

    #[test]
    fn no_jitter_is_the_delay_itself() {
        let d = EmulatedDelay::new(50, 0, 1).unwrap();
        assert!((0..100).all(|i| d.draw_ns(i) == 50_000));
    }

    #[test]
    fn bad_values_name_the_option() {
        let text = |d, j| EmulatedDelay::new(d, j, 1).unwrap_err().to_string();
        assert_eq!(text(0, 0), "--emulate-delay-us 0: expected 1 to 100000 µs");
        assert_eq!(
            text(MAX_DELAY_US + 1, 0),
            "--emulate-delay-us 100001: expected 1 to 100000 µs"
        );
        assert_eq!(
            text(50, 51),
            "--emulate-jitter-us 51: at most --emulate-delay-us (50); a delay cannot be negative"
        );
    }

    #[test]
    fn a_hold_lasts_at_least_its_draw_on_this_clock() {
        let d = EmulatedDelay::new(200, 50, 3).unwrap();
        let s = HoldStats::default();
        for _ in 0..5 {
            d.hold(Instant::now(), &s);
        }
        assert_eq!(s.count.load(Ordering::Relaxed), 5);
        assert!(s.drawn_min.load(Ordering::Relaxed) >= 150_000);
        assert!(s.drawn_max.load(Ordering::Relaxed) <= 250_000);
        assert!(s.held_min.load(Ordering::Relaxed) >= s.drawn_min.load(Ordering::Relaxed));
    }
}
