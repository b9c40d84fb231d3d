//! qc-suites: the bench's suites, each a verb's work without its command line: `regress` (the
//! scenario library against its bands and the baseline), `study` (the thesis's chapter 7),
//! `tune` (calibration), `latency` (the latency and jitter benchmark), `soak` (one long run),
//! `partition` (sweeps in parts and their merge) and `export` (a log for other tools).

pub mod export;
pub mod latency;
pub mod partition;
pub mod regress;
pub mod soak;
pub mod study;
#[cfg(feature = "tune")]
pub mod tune;
