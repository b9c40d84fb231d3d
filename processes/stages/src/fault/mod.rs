//! Signal faults (`[[faults]]` of a scenario; not the stage-process faults of `[fault]`): what a
//! failure-insertion unit does on the wire between two stages. A sensor that sticks, drops out,
//! drifts or gets noisy, an actuator that loses force, a sample that comes late.
//!
//! [`Injector`] is pure: it maps (tick, the producer's sample) to (the sample the consumer sees,
//! a [`FaultEvent`] when a fault changed it). The same injector runs in the in-process chain
//! (`runner::Chain`) and, in a multi-process run, in the consumer's stage loop
//! (`qc_runtime::stage`) on the sample it received, and in the bench, over the recorded samples,
//! to log the events: the same inputs in the same order give the same bits everywhere.

mod injector;

pub use injector::{FaultTarget, Injector};

use crate::types::Tick;

/// A wire channel that a signal fault can act on: a field of a sample, seen by its consumer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Channel {
    /// The unsprung acceleration measured (`Measurement::acc_u`), seen by the estimator.
    MeasY1,
    /// The sprung acceleration measured (`Measurement::acc_s`), seen by the estimator.
    MeasY2,
    /// The commanded force (`Command::fa`), seen by the plant (the actuator).
    CmdFa,
    /// The estimate's x1..x4 and x5 (d_s0, `Estimate::ds0`), seen by the controller.
    EstX1,
    EstX2,
    EstX3,
    EstX4,
    EstX5,
}

impl Channel {
    pub const ALL: [Channel; 8] = [
        Channel::MeasY1,
        Channel::MeasY2,
        Channel::CmdFa,
        Channel::EstX1,
        Channel::EstX2,
        Channel::EstX3,
        Channel::EstX4,
        Channel::EstX5,
    ];

    /// The name in a scenario file and in the log (`meas.y1`, `cmd.fa`, `estimate.x5`).
    pub fn name(self) -> &'static str {
        match self {
            Channel::MeasY1 => "meas.y1",
            Channel::MeasY2 => "meas.y2",
            Channel::CmdFa => "cmd.fa",
            Channel::EstX1 => "estimate.x1",
            Channel::EstX2 => "estimate.x2",
            Channel::EstX3 => "estimate.x3",
            Channel::EstX4 => "estimate.x4",
            Channel::EstX5 => "estimate.x5",
        }
    }

    pub fn from_name(s: &str) -> Option<Channel> {
        Channel::ALL.into_iter().find(|c| c.name() == s)
    }

    /// The stage that consumes the channel (and, in a multi-process run, injects its faults).
    pub fn consumer(self) -> crate::StageName {
        use crate::StageName;
        match self {
            Channel::MeasY1 | Channel::MeasY2 => StageName::Estimator,
            Channel::CmdFa => StageName::Plant,
            _ => StageName::Controller,
        }
    }

    #[inline]
    pub(crate) fn index(self) -> usize {
        self as usize
    }
}

/// What a fault does to the samples of its window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// Holds the last value delivered before the window (the first sample at tick 0).
    Stuck,
    /// The sample is not delivered: the consumer sees the previous one (the event says dropout).
    Dropout,
    /// + b.
    Bias(f64),
    /// + rate x (t - from), rate per second.
    Drift(f64),
    /// x gain (an actuator at 50 % force: `cmd.fa` x 0.5).
    Scale(f64),
    /// + sd x N(0, 1), from the fault's own stream (`rng::fault_stream`).
    Noise(f64),
    /// The sample of N ticks before (the first sample while fewer than N have come).
    Delay(u64),
    /// The value itself.
    Spike(f64),
}

impl FaultKind {
    pub fn name(&self) -> &'static str {
        match self {
            FaultKind::Stuck => "stuck",
            FaultKind::Dropout => "dropout",
            FaultKind::Bias(_) => "bias",
            FaultKind::Drift(_) => "drift",
            FaultKind::Scale(_) => "scale",
            FaultKind::Noise(_) => "noise",
            FaultKind::Delay(_) => "delay",
            FaultKind::Spike(_) => "spike",
        }
    }
}

/// One signal fault: `kind` on `channel` over the ticks `from..to` (to exclusive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalFault {
    pub channel: Channel,
    pub from: Tick,
    pub to: Tick,
    pub kind: FaultKind,
}

impl SignalFault {
    #[inline]
    pub fn covers(&self, k: Tick) -> bool {
        self.from <= k && k < self.to
    }
}

/// The signal faults of a run and the seed their noise streams derive from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultPlan {
    pub faults: Vec<SignalFault>,
    pub seed: u64,
}

impl FaultPlan {
    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }
    /// Whether a fault acts on a channel that `stage` consumes.
    pub fn touches(&self, stage: crate::StageName) -> bool {
        self.faults.iter().any(|f| f.channel.consumer() == stage)
    }
}

/// A fault that changed a sample: at tick `tick`, fault number `fault` of the plan (`kind` on
/// `channel`) turned `before` (the producer's value) into `after` (what the consumer saw).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultEvent {
    pub tick: Tick,
    pub fault: usize,
    pub channel: Channel,
    pub kind: FaultKind,
    pub before: f64,
    pub after: f64,
}

#[cfg(test)]
mod tests;
