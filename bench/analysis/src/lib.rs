//! qc-analysis: what a run's numbers say. The timing statistics of a ring and the tick rules
//! (loop latency, missed deadline), per-miss attribution, statistics over seeds and their
//! formatting, the typed run summary a log holds, and working on a recorded run (reading it
//! for analysis, scoring it, replaying stages on its inputs, comparing runs, scoring its d_s0
//! estimate against the information bound). No process is
//! started here and no figure drawn.

pub mod attribution;
pub mod bound;
pub mod fmt;
pub mod junit;
pub mod log_analysis;
pub mod output;
pub mod parallel;
pub mod platform;
pub mod progress;
pub mod replay;
pub mod scenario_file;
pub mod seeds;
pub mod stats;
pub mod summary;
pub mod timing;
