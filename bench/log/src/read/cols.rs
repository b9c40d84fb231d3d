//! The decoded samples of a topic as columns (one `Vec` per field, in message order), the form
//! every phase of the reader keeps them in: a worker fills one per topic and chunk, the merge
//! appends them in file order, and the run is assembled from them (records for the bench,
//! typed columns for `bench export` and the Python package).

use crate::format::TICK_NS;

/// One sample topic's messages: their ticks, then one column per field of the topic's codec
/// (`f64s` in the order of the codec's `FLOATS`, `u32s` or `u64s` in the order of its `INTS`).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct SampleCols {
    pub(crate) ticks: Vec<u64>,
    pub(crate) f64s: Vec<Vec<f64>>,
    pub(crate) u32s: Vec<Vec<u32>>,
    pub(crate) u64s: Vec<Vec<u64>>,
}

impl SampleCols {
    /// Empty columns of the given shape.
    pub(crate) fn new(floats: usize, u32s: usize, u64s: usize) -> SampleCols {
        SampleCols {
            ticks: Vec::new(),
            f64s: vec![Vec::new(); floats],
            u32s: vec![Vec::new(); u32s],
            u64s: vec![Vec::new(); u64s],
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.ticks.len()
    }

    /// Moves the rows of `other` (of the same shape) to the end of these.
    pub(crate) fn append(&mut self, other: &mut SampleCols) {
        self.ticks.append(&mut other.ticks);
        for (a, b) in self.f64s.iter_mut().zip(&mut other.f64s) {
            a.append(b);
        }
        for (a, b) in self.u32s.iter_mut().zip(&mut other.u32s) {
            a.append(b);
        }
        for (a, b) in self.u64s.iter_mut().zip(&mut other.u64s) {
            a.append(b);
        }
    }

    /// Keeps the first `n` rows (and gives the memory of the others back).
    pub(crate) fn truncate(&mut self, n: usize) {
        fn cut<T>(v: &mut Vec<T>, n: usize) {
            if v.len() > n {
                v.truncate(n);
                v.shrink_to_fit();
            }
        }
        cut(&mut self.ticks, n);
        self.f64s.iter_mut().for_each(|v| cut(v, n));
        self.u32s.iter_mut().for_each(|v| cut(v, n));
        self.u64s.iter_mut().for_each(|v| cut(v, n));
    }
}

/// The `/fault` messages as columns (one row per faulted sample).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct FaultCols {
    pub(crate) ticks: Vec<u64>,
    pub(crate) fault: Vec<u64>,
    pub(crate) channel: Vec<String>,
    pub(crate) kind: Vec<String>,
    pub(crate) before: Vec<f64>,
    pub(crate) after: Vec<f64>,
}

impl FaultCols {
    pub(crate) fn len(&self) -> usize {
        self.ticks.len()
    }

    pub(crate) fn append(&mut self, o: &mut FaultCols) {
        self.ticks.append(&mut o.ticks);
        self.fault.append(&mut o.fault);
        self.channel.append(&mut o.channel);
        self.kind.append(&mut o.kind);
        self.before.append(&mut o.before);
        self.after.append(&mut o.after);
    }

    /// Keeps the events of the ticks before `n` (those of the first `n` ticks).
    pub(crate) fn keep_ticks_before(&mut self, n: u64) {
        let keep = self.ticks.iter().take_while(|&&t| t < n).count();
        self.ticks.truncate(keep);
        self.fault.truncate(keep);
        self.channel.truncate(keep);
        self.kind.truncate(keep);
        self.before.truncate(keep);
        self.after.truncate(keep);
    }
}

/// Which ticks a read keeps: `[from, to)`, by log time (t_k = k x 1 ms).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct TickRange {
    pub(crate) from: u64,
    pub(crate) to: u64,
}

impl TickRange {
    pub(crate) const ALL: TickRange = TickRange {
        from: 0,
        to: u64::MAX,
    };

    /// A message at `log_time` belongs to the range (log_time = k x TICK_NS is checked when the
    /// message is decoded).
    #[inline]
    pub(crate) fn holds_time(&self, log_time: u64) -> bool {
        let k = log_time / TICK_NS;
        self.from <= k && k < self.to
    }

    /// The range overlaps the log times `[start, end]` (a chunk's).
    pub(crate) fn overlaps_times(&self, start: u64, end: u64) -> bool {
        let (a, b) = (start / TICK_NS, end / TICK_NS);
        a < self.to && self.from <= b
    }
}
