//! qc-runtime: the iceoryx2 side of qcbench, shared by the stage binaries and the bench.
//!
//! - [`names`]: per-run iceoryx2 prefix, root path and service names;
//! - [`hygiene`]: quiet logging, dead-node cleanup, end-of-run cleanup, permission checks;
//! - [`ports`]: the ports of a topic with the run's QoS (back-pressure, no lost samples);
//! - [`stage`]: the generic stage loop and the CLI of the stage binaries;
//! - [`try_stage`]: [`try_stage::TryStage`] (a stage whose step can fail) and
//!   [`try_stage::StageError`] (how a stage loop ends), which the loop and the FMU share;
//! - [`rt`]: CLOCK_MONOTONIC, absolute sleeps, pinning, SCHED_FIFO, timer slack, mlockall,
//!   parent-death signal, termination flags (the `qc-rt` crate, re-exported);
//! - [`alloc_count`]: a counting allocator to prove the hot loop allocation-free;
//! - [`RuntimeError`]: why a name, a port, the node or a file of the run failed.

pub mod alloc_count;
mod error;
pub mod hygiene;
pub mod names;
pub mod ports;
pub mod stage;
pub mod try_stage;

pub use qc_rt as rt;

pub use error::RuntimeError;
pub use names::RunNames;
pub use qc_stages::StageName;
pub use stage::{run_stage, run_stage_with, stage_main, StageArgs};
