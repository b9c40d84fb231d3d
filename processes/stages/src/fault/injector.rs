//! The injector: the plan's faults with their state (a held value, a noise stream, a delay
//! line), all allocated when it is built; applying it allocates nothing.

use super::{Channel, FaultEvent, FaultKind, FaultPlan, SignalFault};
use crate::rng::fault_stream;
use crate::types::{Command, Estimate, Measurement, PlantSample, Tick};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// One fault and its state.
#[derive(Debug, Clone)]
struct Slot {
    fault: SignalFault,
    /// `stuck`: the value held over the window.
    held: f64,
    /// `noise`: the fault's own stream.
    rng: Option<ChaCha8Rng>,
    /// `delay` by N: the channel's last N + 1 samples (sample j at j mod (N + 1)).
    line: Vec<f64>,
}

/// The plan's faults, ready to apply (see the module's documentation in `fault`).
#[derive(Debug, Clone, Default)]
pub struct Injector {
    slots: Vec<Slot>,
    /// The value each channel last delivered to its consumer (what a dropout repeats).
    last: [f64; 8],
    /// Whether each channel has a fault at all (a channel without one costs a load and a test).
    faulted: [bool; 8],
}

impl Injector {
    /// The injector of `plan`: every delay line and stream allocated here.
    pub fn new(plan: &FaultPlan) -> Self {
        let mut faulted = [false; 8];
        let slots = plan
            .faults
            .iter()
            .enumerate()
            .map(|(i, f)| {
                faulted[f.channel.index()] = true;
                Slot {
                    fault: *f,
                    held: 0.0,
                    rng: matches!(f.kind, FaultKind::Noise(_)).then(|| fault_stream(plan.seed, i)),
                    line: match f.kind {
                        FaultKind::Delay(n) => vec![0.0; n as usize + 1],
                        _ => Vec::new(),
                    },
                }
            })
            .collect();
        Injector {
            slots,
            last: [0.0; 8],
            faulted,
        }
    }

    /// Whether the injector has no fault (it then returns every sample as it is).
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Tick `k`'s sample `v` of `channel` as its consumer sees it; `event` gets the fault's
    /// event when a fault's window covers `k`. Call it for every tick of the channel, in order
    /// (the delay lines and the held values follow the samples).
    #[inline]
    pub fn apply(
        &mut self,
        k: Tick,
        channel: Channel,
        v: f64,
        event: &mut impl FnMut(&FaultEvent),
    ) -> f64 {
        let c = channel.index();
        if !self.faulted[c] {
            return v;
        }
        let previous = if k == 0 { v } else { self.last[c] };
        let mut out = v;
        for (i, s) in self.slots.iter_mut().enumerate() {
            if s.fault.channel != channel {
                continue;
            }
            if let FaultKind::Delay(n) = s.fault.kind {
                let len = n + 1;
                s.line[(k % len) as usize] = v;
                if s.fault.covers(k) {
                    out = s.line[(k.saturating_sub(n) % len) as usize];
                }
            } else if s.fault.covers(k) {
                out = s.transform(k, v, previous);
            }
            if s.fault.covers(k) {
                event(&FaultEvent {
                    tick: k,
                    fault: i,
                    channel,
                    kind: s.fault.kind,
                    before: v,
                    after: out,
                });
            }
        }
        self.last[c] = out;
        out
    }

    /// [`Self::apply`] without the events.
    #[inline]
    pub fn apply_quiet(&mut self, k: Tick, channel: Channel, v: f64) -> f64 {
        self.apply(k, channel, v, &mut |_| {})
    }
}

impl Slot {
    /// The value in the window at tick `k` (not `delay`: the caller reads its line).
    #[inline]
    fn transform(&mut self, k: Tick, v: f64, previous: f64) -> f64 {
        let f = &self.fault;
        match f.kind {
            FaultKind::Stuck => {
                if k == f.from {
                    self.held = previous;
                }
                self.held
            }
            FaultKind::Dropout => previous,
            FaultKind::Bias(b) => v + b,
            FaultKind::Drift(rate) => v + rate * ((k - f.from) as f64 * 1e-3),
            FaultKind::Scale(g) => v * g,
            FaultKind::Noise(sd) => {
                let n: f64 = match self.rng.as_mut() {
                    Some(r) => StandardNormal.sample(r),
                    None => 0.0,
                };
                v + sd * n
            }
            FaultKind::Spike(value) => value,
            FaultKind::Delay(_) => v,
        }
    }
}

/// A sample type whose fields are channels: the injector applied to all of them, in the
/// channels' order. A sample without channels (the plant's) passes unchanged.
pub trait FaultTarget: Copy {
    fn inject(&self, k: Tick, inj: &mut Injector, event: &mut impl FnMut(&FaultEvent)) -> Self;
}

impl FaultTarget for Measurement {
    #[inline]
    fn inject(&self, k: Tick, inj: &mut Injector, event: &mut impl FnMut(&FaultEvent)) -> Self {
        Measurement {
            acc_u: inj.apply(k, Channel::MeasY1, self.acc_u, event),
            acc_s: inj.apply(k, Channel::MeasY2, self.acc_s, event),
            fa_applied: self.fa_applied,
        }
    }
}

impl FaultTarget for Estimate {
    #[inline]
    fn inject(&self, k: Tick, inj: &mut Injector, event: &mut impl FnMut(&FaultEvent)) -> Self {
        Estimate {
            x1: inj.apply(k, Channel::EstX1, self.x1, event),
            x2: inj.apply(k, Channel::EstX2, self.x2, event),
            x3: inj.apply(k, Channel::EstX3, self.x3, event),
            x4: inj.apply(k, Channel::EstX4, self.x4, event),
            ds0: inj.apply(k, Channel::EstX5, self.ds0, event),
            ..*self
        }
    }
}

impl FaultTarget for Command {
    #[inline]
    fn inject(&self, k: Tick, inj: &mut Injector, event: &mut impl FnMut(&FaultEvent)) -> Self {
        Command {
            fa: inj.apply(k, Channel::CmdFa, self.fa, event),
            ..*self
        }
    }
}

impl FaultTarget for PlantSample {
    #[inline]
    fn inject(&self, _k: Tick, _inj: &mut Injector, _event: &mut impl FnMut(&FaultEvent)) -> Self {
        *self
    }
}

impl Injector {
    /// The events of tick `k`'s record: the injector applied to the samples the producers
    /// published (what the bench does over a run's records to log `/fault`), in the order the
    /// consumers apply it.
    pub fn record_events(&mut self, rec: &crate::TickRecord, event: &mut impl FnMut(&FaultEvent)) {
        if self.is_empty() {
            return;
        }
        rec.meas.inject(rec.k, self, event);
        rec.est.inject(rec.k, self, event);
        rec.cmd.inject(rec.k, self, event);
    }
}
