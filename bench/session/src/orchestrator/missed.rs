//! The ticks of a run that missed their deadline: one bit per tick of the scenario, allocated
//! before the loop (so the loop never allocates) and never full, so the list of missed ticks
//! and the attribution's totals per cause are exact however many ticks miss (a list capped at
//! a fixed length undercounted the causes in silence once a run missed more).

use qc_stages::Tick;

/// One bit per tick: set when the tick missed its deadline.
pub(super) struct MissedTicks {
    bits: Vec<u64>,
    count: u64,
}

impl MissedTicks {
    /// Room for ticks 0..max_ticks (max_ticks / 8 bytes).
    pub fn new(max_ticks: usize) -> MissedTicks {
        MissedTicks {
            bits: vec![0; max_ticks.div_ceil(64)],
            count: 0,
        }
    }

    /// Marks tick `k` missed (no allocation; a tick beyond the scenario's is only counted,
    /// which the scheduler's tick bound rules out).
    #[inline]
    pub fn mark(&mut self, k: Tick) {
        if let Some(w) = self.bits.get_mut((k / 64) as usize) {
            *w |= 1 << (k % 64);
        }
        self.count += 1;
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    /// Every missed tick, in order (after the loop).
    pub fn ticks(&self) -> Vec<Tick> {
        let mut out = Vec::with_capacity(self.count as usize);
        for (i, &w) in self.bits.iter().enumerate() {
            let mut w = w;
            while w != 0 {
                let b = w.trailing_zeros() as u64;
                out.push(i as u64 * 64 + b);
                w &= w - 1;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// More misses than the 65,536 the scheduler used to keep by number: every one is kept,
    /// in order, so the attribution counts every miss.
    #[test]
    fn every_missed_tick_is_kept_however_many() {
        let n = 200_000usize;
        let mut m = MissedTicks::new(n);
        for k in (0..n as u64).filter(|k| k % 3 != 1) {
            m.mark(k);
        }
        let ticks = m.ticks();
        assert_eq!(ticks.len() as u64, m.count());
        assert!(ticks.len() > 1 << 16, "{}", ticks.len());
        assert!(ticks.windows(2).all(|w| w[0] < w[1]));
        assert!(ticks.iter().all(|k| k % 3 != 1));
        assert_eq!(
            ticks.last(),
            (0..n as u64).rev().find(|k| k % 3 != 1).as_ref()
        );
    }
}
