//! The slow lanes: the suites that build Python venvs and run the notebook (`python`,
//! `analysis`), FMPy (`fmu`), Zenoh (`remote`), a real Slurm (`slurm`), the soak and latency
//! under load (`load`), the thesis study (`study`) and tune (`tune`). Their files sit beside the
//! others in tests/it/; grouping them here lets `-- --skip slow::` run the fast part alone.

#[path = "analysis.rs"]
mod analysis;
#[path = "fmu.rs"]
mod fmu;
#[path = "load.rs"]
mod load;
#[path = "python.rs"]
mod python;
#[path = "remote.rs"]
mod remote;
#[path = "slurm.rs"]
mod slurm;
#[path = "study.rs"]
mod study;
#[path = "tune.rs"]
mod tune;
