//! qc-sensor: the sensor stage as a process, the same code as `bench stage sensor`. The stage is
//! the accelerometer and deflection sensors with their noise: its math is in
//! `processes/stages/src/sensor.rs` (model.md section 4); the scenario's `[sensor]` section builds
//! it in `processes/scenario/src/build.rs`, and the iceoryx2 loop that feeds it is
//! `processes/runtime/src/stage.rs`: `qc-sensor --run-id ID --scenario FILE [--cpu N] [--fifo]`.

#[global_allocator]
static ALLOC: qc_runtime::alloc_count::Counting = qc_runtime::alloc_count::Counting;

fn main() {
    // With the `fmu` feature the stage can also be an FMU in the built-in one's place.
    #[cfg(feature = "fmu")]
    let code = qc_runtime::stage::stage_main_with(qc_runtime::StageName::Sensor, qc_fmu::run_stage);
    #[cfg(not(feature = "fmu"))]
    let code = qc_runtime::stage_main(qc_runtime::StageName::Sensor);
    std::process::exit(code);
}
