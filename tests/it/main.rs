//! The end-to-end tests: one test binary, one module per subject. Every test that runs the stage
//! processes takes `common::serial()`, one lock over the whole suite.
//!
//! The slow lanes are the modules of `slow` (Python venvs and the notebook, FMPy, Zenoh, a real
//! Slurm, the soak and latency under load, the study, tune): `-- --skip slow::` runs the fast
//! part alone, `-- slow::python::` one lane (docs/ci.md has the commands and what each takes).

mod common;
mod docs;

mod bound;
mod cli;
mod deploy;
mod example;
mod fault;
mod junit;
mod layers;
mod live;
mod mcap;
mod multiprocess;
mod partition;
mod readme;
mod regress;
mod session;
mod shared_builds;
mod slow;
mod temp_paths;
mod trust;
