//! qc-bench: the bench's library: scenarios on disk, orchestration of the stage processes, the
//! scheduler, timing statistics, the MCAP recorder, scoring, replay and reports.

pub mod attribution;
pub mod cli;
pub mod error;
pub mod export;
pub mod fmt;
pub mod junit;
pub mod latency;
pub mod live;
pub mod load;
pub mod log_analysis;
pub mod mcap_log;
pub mod orchestrator;
pub mod output;
pub mod parallel;
pub mod partition;
pub mod platform;
pub mod private_tmp;
pub mod regress;
pub mod report;
pub mod resources;
pub mod scenario_file;
pub mod seeds;
pub mod session;
pub mod soak;
pub mod stats;
pub mod study;
pub mod timing;
pub mod tune;
