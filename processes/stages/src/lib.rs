//! qc-stages: the physics, estimation, control and scoring of the qcbench quarter car, as pure
//! stages (docs/model.md). No I/O and no transport: the same code runs in one process and in four.

pub mod design;
pub mod divergence;
pub mod ekf;
pub mod exact_model;
pub mod fault;
pub mod fft;
pub mod metrics;
pub mod ml;
pub mod params;
pub mod plant;
pub mod rng;
pub mod road;
pub mod road_class;
pub mod road_profile;
pub mod road_psd;
pub mod road_stats;
pub mod sensor;
pub mod stage_name;
pub mod stiffness;
pub mod types;

pub use stage_name::{StageName, UnknownStage};
pub use types::*;
pub mod controller;
pub mod runner;
pub mod score;
