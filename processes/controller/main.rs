//! qc-controller: the controller stage as a process, the same code as `bench stage controller`. The
//! stage is the controller law (OSMC with feedback linearisation, IOSMC, passive, linear): its math
//! is in `processes/stages/src/controller.rs` (the laws) and `design.rs` (the OSMC surface design)
//! (model.md section 7); the scenario's `[controller]` section builds it in
//! `processes/scenario/src/build.rs`, and the iceoryx2 loop that feeds it is
//! `processes/runtime/src/stage.rs`: `qc-controller --run-id ID --scenario FILE [--cpu N]
//! [--fifo]`.

#[global_allocator]
static ALLOC: qc_runtime::alloc_count::Counting = qc_runtime::alloc_count::Counting;

fn main() {
    // With the `fmu` feature the stage can also be an FMU in the built-in one's place.
    #[cfg(feature = "fmu")]
    let code =
        qc_runtime::stage::stage_main_with(qc_runtime::StageName::Controller, qc_fmu::run_stage);
    #[cfg(not(feature = "fmu"))]
    let code = qc_runtime::stage_main(qc_runtime::StageName::Controller);
    std::process::exit(code);
}
