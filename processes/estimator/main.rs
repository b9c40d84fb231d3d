//! qc-estimator: the estimator stage as a process, the same code as `bench stage estimator`. The
//! stage is the EKFs (the 5-state d_s0 estimation phase, then the 4-state state estimator): its
//! math is in `processes/stages/src/ekf.rs` (model.md sections 5-6); the scenario's `[estimator]`
//! section builds it in `processes/scenario/src/build.rs`, and the iceoryx2 loop that feeds it is
//! `processes/runtime/src/stage.rs`: `qc-estimator --run-id ID --scenario FILE [--cpu N] [--fifo]`.

#[global_allocator]
static ALLOC: qc_runtime::alloc_count::Counting = qc_runtime::alloc_count::Counting;

fn main() {
    // With the `fmu` feature the stage can also be an FMU in the built-in one's place.
    #[cfg(feature = "fmu")]
    let code =
        qc_runtime::stage::stage_main_with(qc_runtime::StageName::Estimator, qc_fmu::run_stage);
    #[cfg(not(feature = "fmu"))]
    let code = qc_runtime::stage_main(qc_runtime::StageName::Estimator);
    std::process::exit(code);
}
