//! The end-to-end tests: one test binary, one module per subject (`cargo test --profile ci
//! --test it`; one module: `cargo test --profile ci --test it -- cli::`). Every test that runs
//! the stage processes takes `common::serial()`, one lock over the whole suite.
//!
//! The slow lanes, by module: `python` (Python venvs), `fmu` (FMPy), `remote` (Zenoh), `slurm`,
//! `load` (soak and latency under load), `study`; `docs/ci.md` names the commands that run the
//! fast part alone.

mod common;
mod docs;

mod analysis;
mod cli;
mod deploy;
mod example;
mod fault;
mod fmu;
mod junit;
mod layers;
mod live;
mod load;
mod mcap;
mod multiprocess;
mod partition;
mod python;
mod readme;
mod regress;
mod remote;
mod session;
mod slurm;
mod study;
mod temp_paths;
mod trust;
mod tune;
