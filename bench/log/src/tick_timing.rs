//! The timing record of one tick, and the tick rules: what the loop latency of a tick is,
//! when a tick missed its deadline, and the latency above which a tick is attributed. Every
//! part of the bench that computes one of these (the scheduler, the timing statistics, the
//! attribution, the reports of a log, the soak's buckets) calls these, so the rules are stated
//! once.

/// The timing of one tick as seen by the bench, assembled from the headers of the five
/// messages of tick k (CLOCK_MONOTONIC ns; 0 where not applicable, e.g. in-process runs).
/// Timing is kept apart from the physics: it is not deterministic, the physics is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TickTiming {
    pub tick: u64,
    /// Paced runs: the deadline of tick k; 0 for `--pace max`.
    pub deadline_ns: u64,
    /// When the scheduler published tick k's release.
    pub release_ns: u64,
    /// Plant: inputs of tick k complete / sample k published.
    pub plant_in_ns: u64,
    pub plant_pub_ns: u64,
    pub sensor_in_ns: u64,
    pub sensor_pub_ns: u64,
    pub estimator_in_ns: u64,
    pub estimator_pub_ns: u64,
    pub controller_in_ns: u64,
    pub controller_pub_ns: u64,
    /// When the plant received command k (known from the plant's header of tick k+1; for the
    /// last tick, when the scheduler received it).
    pub cmd_recv_ns: u64,
}

impl TickTiming {
    /// The loop latency of the tick: plant sample k published -> command k received by the
    /// plant, in ns; `None` when either time is not known (an in-process run, the last tick of
    /// a run cut short).
    #[inline]
    pub fn loop_latency_ns(&self) -> Option<u64> {
        (self.cmd_recv_ns != 0 && self.plant_pub_ns != 0)
            .then(|| self.cmd_recv_ns.saturating_sub(self.plant_pub_ns))
    }

    /// Whether the tick missed its deadline as the log shows it: its command reached the plant
    /// after the next tick's deadline ([`missed_deadline`]; the scheduler applies the same rule
    /// to the command's arrival at the bench).
    pub fn missed_deadline(&self, tau_ns: u64) -> bool {
        missed_deadline(self.deadline_ns, self.cmd_recv_ns, tau_ns)
    }
}

/// A paced tick with deadline `deadline_ns` missed its deadline when its command arrived
/// (`command_ns`) after the deadline of the next tick, `deadline_ns + tau_ns`. A tick without
/// a deadline (`--pace max`: 0) never misses.
#[inline]
pub fn missed_deadline(deadline_ns: u64, command_ns: u64, tau_ns: u64) -> bool {
    deadline_ns != 0 && command_ns > deadline_ns + tau_ns
}

/// The default latency (release deadline -> command at the plant, µs) above which a tick is
/// attributed to the segment that took its budget, besides the missed deadlines (`--threshold-us`
/// of `bench run`, `latency`, `soak`; what `bench report` of a log uses when the log does not
/// say): half the 1 ms budget.
pub const DEFAULT_THRESHOLD_US: u64 = 500;
