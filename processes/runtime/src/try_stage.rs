//! A stage whose step can fail, and how a stage loop ends other than by its stop message: the
//! two names every stage loop ([`crate::stage`]) and every fallible stage (the FMU controller
//! in [`crate::fmu`], the remote stage of qc-bridge) share, in a file of their own so that the
//! loop and the stages it runs do not import each other.

use crate::rt;
use qc_stages::divergence::Divergence;
use qc_stages::{Stage, Tick};
use std::time::Duration;

/// How a stage loop ended other than by a stop message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StageError {
    /// Tick numbers out of order on an input topic.
    TickMismatch {
        topic: &'static str,
        expected: Tick,
        got: Tick,
    },
    /// No input within the input timeout.
    InputTimeout {
        topic: &'static str,
        tick: Tick,
        after: Duration,
    },
    /// SIGINT/SIGTERM.
    Terminated(i32),
    /// The bench is gone.
    ParentGone(u32),
    /// The hot loop allocated (with `QCB_ALLOC_CHECK`).
    Allocated(u64),
    /// The scenario's `[fault]` made this stage exit at this tick (on purpose).
    InjectedExit(Tick),
    /// Anything else (iceoryx2 errors, set-up).
    Other(String),
}

/// Exit status of a stage that exits by an injected fault.
pub const INJECTED_EXIT_STATUS: i32 = 3;

impl std::fmt::Display for StageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StageError::TickMismatch {
                topic,
                expected,
                got,
            } => {
                let what = if got < expected {
                    "repeated or old tick"
                } else {
                    "tick gap"
                };
                write!(
                    f,
                    "{what} on topic {topic}: expected tick {expected}, got tick {got}"
                )
            }
            StageError::InputTimeout { topic, tick, after } => {
                write!(
                    f,
                    "no input on topic {topic} for tick {tick} within {} ms",
                    after.as_millis()
                )
            }
            StageError::Terminated(sig) => write!(f, "terminated by {}", rt::signal_name(*sig)),
            StageError::ParentGone(p) => write!(f, "the bench (pid {p}) is gone"),
            StageError::Allocated(n) => {
                write!(f, "the hot loop allocated {n} times besides iceoryx2's one per loaned sample (QCB_ALLOC_CHECK)")
            }
            StageError::InjectedExit(k) => write!(f, "injected fault: exit at tick {k}"),
            StageError::Other(s) => f.write_str(s),
        }
    }
}

impl From<String> for StageError {
    fn from(s: String) -> Self {
        StageError::Other(s)
    }
}

impl From<crate::RuntimeError> for StageError {
    fn from(e: crate::RuntimeError) -> Self {
        StageError::Other(e.to_string())
    }
}

impl From<rt::RtError> for StageError {
    fn from(e: rt::RtError) -> Self {
        match e {
            rt::RtError::ParentGone(p) => StageError::ParentGone(p),
            e => StageError::Other(e.to_string()),
        }
    }
}

impl From<Divergence> for StageError {
    /// A value received that is not finite or has diverged (off the hot path: the run ends).
    #[cold]
    fn from(d: Divergence) -> Self {
        StageError::Other(d.to_string())
    }
}

/// A stage whose step can fail (an FMU's call returns an error, a remote stage's link breaks):
/// the loop ends with the error. Every pure [`Stage`] is one that never fails.
pub trait TryStage {
    type Input: Copy;
    type Output: Copy;
    fn try_step(&mut self, k: Tick, input: &Self::Input) -> Result<Self::Output, StageError>;
    /// The stop message arrived after `ticks` ticks, before the loop forwards it downstream: a
    /// stage with something to end (a remote stage's far side) ends it here.
    fn finish(&mut self, _ticks: Tick) -> Result<(), StageError> {
        Ok(())
    }
}

impl<S: Stage> TryStage for S {
    type Input = S::Input;
    type Output = S::Output;
    #[inline]
    fn try_step(&mut self, k: Tick, input: &S::Input) -> Result<S::Output, StageError> {
        Ok(self.step(k, input))
    }
}
