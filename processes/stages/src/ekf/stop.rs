//! The rules that end the d_s0 phase (docs/model.md section 5): the thesis's window rule
//! ([`StopRule`]), the covariance rule of the exact filter ([`SdRule`]), or none, behind one
//! [`Stopper`] that the estimators feed with each posterior (x5, P55).

use serde::{Deserialize, Serialize};

/// Which rule ends the d_s0 phase before `max_time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopKind {
    /// The thesis's: P55 < stop_p55, then a window of estimates whose sample sd < stop_std.
    Window,
    /// sqrt(P55) < stop_rel_sd |x5| on stop_hold consecutive ticks.
    Sd,
    /// No rule: the phase runs to `max_time`.
    None,
}

/// The largest stop-rule window the estimator holds (fixed-size ring buffer).
pub const MAX_STOP_WINDOW: usize = 1000;

/// The stop rule of docs/model.md section 5, on its own so that it can be tested on synthetic sequences.
#[derive(Debug, Clone)]
pub struct StopRule {
    p55_max: f64,
    window: usize,
    std_max: f64,
    buf: [f64; MAX_STOP_WINDOW],
    /// Consecutive collected estimates (capped at `window` for indexing, counted fully).
    count: usize,
    head: usize,
    pub last_std: f64,
}

impl StopRule {
    pub fn new(p55_max: f64, window: usize, std_max: f64) -> Self {
        let window = window.clamp(2, MAX_STOP_WINDOW);
        StopRule {
            p55_max,
            window,
            std_max,
            buf: [0.0; MAX_STOP_WINDOW],
            count: 0,
            head: 0,
            last_std: -1.0,
        }
    }

    /// Feeds one (estimate, P55). Returns true when the rule fires on this estimate.
    pub fn push(&mut self, ds0: f64, p55: f64) -> bool {
        let collected = p55 < self.p55_max; // false for NaN
        if !collected {
            // Not collected: the window of consecutive collected estimates starts again.
            self.count = 0;
            self.head = 0;
            self.last_std = -1.0;
            return false;
        }
        self.buf[self.head] = ds0;
        self.head = (self.head + 1) % self.window;
        self.count += 1;
        if self.count < self.window {
            self.last_std = -1.0;
            return false;
        }
        let w = &self.buf[..self.window];
        let n = self.window as f64;
        let mean = w.iter().sum::<f64>() / n;
        let ss: f64 = w.iter().map(|v| (v - mean) * (v - mean)).sum();
        self.last_std = (ss / (n - 1.0)).sqrt();
        self.last_std < self.std_max
    }
}

/// The covariance rule (docs/model.md section 5.3): fires on the `hold`-th consecutive posterior
/// whose standard deviation sqrt(P55) is below `rel_max` |x5|. It trusts the filter's P55, so it
/// is meant for a filter whose covariance is honest (the exact filter's).
#[derive(Debug, Clone, Copy)]
pub struct SdRule {
    rel_max: f64,
    hold: u32,
    count: u32,
}

impl SdRule {
    pub fn new(rel_max: f64, hold: u32) -> Self {
        SdRule {
            rel_max,
            hold: hold.max(1),
            count: 0,
        }
    }

    /// Feeds one (estimate, P55). Returns true when the rule fires on this estimate.
    pub fn push(&mut self, ds0: f64, p55: f64) -> bool {
        let below = p55.sqrt() < self.rel_max * ds0.abs(); // false for NaN
        self.count = if below { self.count + 1 } else { 0 };
        self.count >= self.hold
    }
}

/// The phase's rule, as configured.
// The window rule carries its 8 KB ring inline: the stopper lives in the estimator for the whole
// run and is never moved on the hot path, so boxing it would only add an indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Stopper {
    Window(StopRule),
    Sd(SdRule),
    None,
}

impl Stopper {
    /// Feeds one (estimate, P55). Returns true when the rule fires on this estimate.
    pub fn push(&mut self, ds0: f64, p55: f64) -> bool {
        match self {
            Stopper::Window(r) => r.push(ds0, p55),
            Stopper::Sd(r) => r.push(ds0, p55),
            Stopper::None => false,
        }
    }

    /// The window rule's last sample sd (`Estimate.window_std`); -1 for the other rules.
    pub fn window_std(&self) -> f64 {
        match self {
            Stopper::Window(r) => r.last_std,
            Stopper::Sd(_) | Stopper::None => -1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stop_rule_fires_exactly_when_the_window_is_steady() {
        // A converging sequence: ds0_k = -0.15 + 1e-3 * 0.9^k. The window of 100 has sample sd
        // below 1e-6 from a computable k on; the rule must fire there and not earlier.
        let seq: Vec<f64> = (0..2000).map(|k| -0.15 + 1e-3 * 0.97f64.powi(k)).collect();
        let sd = |w: &[f64]| {
            let m = w.iter().sum::<f64>() / w.len() as f64;
            (w.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (w.len() as f64 - 1.0)).sqrt()
        };
        let expected = (99..seq.len())
            .find(|&i| sd(&seq[i - 99..=i]) < 1e-6)
            .unwrap();
        let mut rule = StopRule::new(1e-5, 100, 1e-6);
        let fired = seq.iter().position(|&v| rule.push(v, 1e-6)).unwrap();
        assert_eq!(fired, expected);
        assert!(
            expected > 200,
            "the test sequence must converge slowly ({expected})"
        );
    }

    #[test]
    fn stop_rule_collects_only_while_p55_is_small_and_consecutively() {
        let mut rule = StopRule::new(1e-5, 100, 1e-6);
        // A constant estimate, but P55 too large for the first 50: nothing collected there.
        for _ in 0..50 {
            assert!(!rule.push(-0.15, 1e-4));
        }
        for i in 0..99 {
            assert!(
                !rule.push(-0.15, 1e-6),
                "fired after {i} collected estimates"
            );
        }
        // One uncollected estimate breaks the run of consecutive ones.
        assert!(!rule.push(-0.15, 2e-5));
        for i in 0..99 {
            assert!(
                !rule.push(-0.15, 1e-6),
                "fired after {i} collected estimates"
            );
        }
        assert!(rule.push(-0.15, 1e-6));
    }

    #[test]
    fn the_sd_rule_fires_on_the_hold_th_consecutive_small_sd() {
        // rel 0.5 % of |x5| = 0.2: sqrt(P55) must be < 1e-3, i.e. P55 < 1e-6.
        let mut rule = SdRule::new(0.005, 3);
        assert!(!rule.push(-0.2, 0.9e-6));
        assert!(!rule.push(-0.2, 0.9e-6));
        assert!(
            !rule.push(-0.2, 1.1e-6),
            "a larger sd starts the count again"
        );
        assert!(!rule.push(-0.2, f64::NAN), "NaN is never below");
        assert!(!rule.push(-0.2, 0.9e-6));
        assert!(!rule.push(-0.2, 0.9e-6));
        assert!(rule.push(-0.2, 0.9e-6));
        assert!(
            !SdRule::new(0.005, 1).push(-0.1, 0.9e-6),
            "relative to |x5|"
        );
    }
}
