//! The stage interface and the samples that stages exchange. Every sample is plain `#[repr(C)]`
//! data (f64 and integer fields only), so the same values travel in-process and over shared
//! memory, and can be compared bit for bit.

use serde::{Deserialize, Serialize};

/// Tick number: tick k is at t_k = k x 1 ms.
pub type Tick = u64;

/// A pure step function with explicit state: tick k's inputs in, tick k's output out. No I/O.
pub trait Stage {
    type Input: Copy;
    type Output: Copy;
    fn step(&mut self, k: Tick, input: &Self::Input) -> Self::Output;
}

/// The plant's true sample k: the state at t_k, the true accelerations at t_k under the force
/// that was held over [t_{k-1}, t_k], and that force.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PlantSample {
    /// Tyre deflection zr - zu, m.
    pub x1: f64,
    /// Suspension deflection zu - zs from static equilibrium, m.
    pub x2: f64,
    /// Unsprung velocity, m/s.
    pub x3: f64,
    /// Sprung velocity, m/s.
    pub x4: f64,
    /// Road height, m.
    pub zr: f64,
    /// The road's white-noise input held over the last interval, m/s.
    pub w: f64,
    /// True unsprung acceleration x3', m/s^2.
    pub acc_u: f64,
    /// True sprung acceleration x4', m/s^2.
    pub acc_s: f64,
    /// Actuator force held over [t_{k-1}, t_k] (Fa_{k-1}), N.
    pub fa_applied: f64,
}

/// The sensor stage's measurement k: noisy accelerations, plus the applied force that the
/// actuator reports (passed through unchanged; the estimator needs Fa_{k-1}).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Measurement {
    pub acc_u: f64,
    pub acc_s: f64,
    pub fa_applied: f64,
}

/// How the d_s0 phase ended (or that there was none).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ds0Stop {
    /// The phase is still running.
    Running = 0,
    /// The stop rule fired.
    Rule = 1,
    /// `max_time` was reached before the rule fired.
    MaxTime = 2,
    /// The estimate was implausible; the fallback d_s0 is used.
    Rejected = 3,
    /// No d_s0 phase: the scenario gave d_s0.
    Fixed = 4,
}

impl Ds0Stop {
    pub fn from_u32(v: u32) -> Option<Ds0Stop> {
        Some(match v {
            0 => Ds0Stop::Running,
            1 => Ds0Stop::Rule,
            2 => Ds0Stop::MaxTime,
            3 => Ds0Stop::Rejected,
            4 => Ds0Stop::Fixed,
            _ => return None,
        })
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Ds0Stop::Running => "running",
            Ds0Stop::Rule => "rule",
            Ds0Stop::MaxTime => "max_time",
            Ds0Stop::Rejected => "rejected",
            Ds0Stop::Fixed => "fixed",
        }
    }
}

/// The estimator's output k.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Estimate {
    /// Estimated x1..x4.
    pub x1: f64,
    pub x2: f64,
    pub x3: f64,
    pub x4: f64,
    /// The d_s0 phase's current estimate (x5), or the d_s0 in use in the active phase, m.
    pub ds0: f64,
    /// P55 of the 5-state EKF (0 in the active phase).
    pub p55: f64,
    /// Sample standard deviation of the stop rule's window (NaN-free: -1 while not full).
    pub window_std: f64,
    /// 1 when this tick belongs to the active phase (the controller acts), else 0.
    pub active: u32,
    /// `Ds0Stop` as u32: Running during the phase; from the last tick of the phase on, how it ended.
    pub stop: u32,
}

/// The controller's command k: the force applied over [t_k, t_{k+1}].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Command {
    /// Commanded force after saturation, N.
    pub fa: f64,
    /// Commanded force before saturation, N.
    pub fa_raw: f64,
    /// The controller's virtual input u (commanded sprung acceleration), m/s^2.
    pub u: f64,
    /// Sliding variable S (OSMC) or the IOSMC's Ua; 0 for passive.
    pub s: f64,
    /// |E x_hat| (OSMC, sec 5.7); 0 otherwise.
    pub ex_abs: f64,
    /// 1 when the controller acted this tick (active phase), else 0.
    pub active: u32,
    /// 1 when the force was saturated.
    pub saturated: u32,
}

#[cfg(feature = "zero-copy")]
mod zero_copy {
    use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
    // SAFETY: each type is #[repr(C)] and holds only f64 and u32 fields: no pointers, no
    // handles, the same layout in every process. The names are fixed so that an executable
    // built elsewhere from the same contract matches.
    unsafe impl ZeroCopySend for super::PlantSample {
        unsafe fn type_name() -> &'static str {
            "qcbench::PlantSample"
        }
    }
    unsafe impl ZeroCopySend for super::Measurement {
        unsafe fn type_name() -> &'static str {
            "qcbench::Measurement"
        }
    }
    unsafe impl ZeroCopySend for super::Estimate {
        unsafe fn type_name() -> &'static str {
            "qcbench::Estimate"
        }
    }
    unsafe impl ZeroCopySend for super::Command {
        unsafe fn type_name() -> &'static str {
            "qcbench::Command"
        }
    }
}

/// Everything the four stages produced at tick k: the physics of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TickRecord {
    pub k: Tick,
    pub plant: PlantSample,
    pub meas: Measurement,
    pub est: Estimate,
    pub cmd: Command,
}

impl TickRecord {
    /// Bit-exact equality (NaN == NaN when the bits agree; -0.0 != 0.0).
    pub fn bits_eq(&self, other: &TickRecord) -> bool {
        self.k == other.k && self.first_difference(other).is_none()
    }

    /// The first field (topic.field) whose bits differ, if any.
    pub fn first_difference(&self, o: &TickRecord) -> Option<&'static str> {
        macro_rules! cmp {
            ($topic:ident, $($f:ident),*) => {
                $( if self.$topic.$f.to_bits() != o.$topic.$f.to_bits() {
                    return Some(concat!(stringify!($topic), ".", stringify!($f)));
                } )*
            };
        }
        macro_rules! cmpi {
            ($topic:ident, $($f:ident),*) => {
                $( if self.$topic.$f != o.$topic.$f {
                    return Some(concat!(stringify!($topic), ".", stringify!($f)));
                } )*
            };
        }
        cmp!(plant, x1, x2, x3, x4, zr, w, acc_u, acc_s, fa_applied);
        cmp!(meas, acc_u, acc_s, fa_applied);
        cmp!(est, x1, x2, x3, x4, ds0, p55, window_std);
        cmpi!(est, active, stop);
        cmp!(cmd, fa, fa_raw, u, s, ex_abs);
        cmpi!(cmd, active, saturated);
        None
    }
}
