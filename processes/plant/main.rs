//! qc-plant: the plant stage as a process, the same code as `bench stage plant`. The stage is the
//! non-linear quarter car and the ISO 8608 road: its math is in `processes/stages/src/plant.rs`
//! (equations of motion, RK4) and `road.rs` (the road profile) (model.md sections 2-3); the
//! scenario's `[plant]` and `[road]` sections build it in `processes/scenario/src/build.rs`, and
//! the iceoryx2 loop that feeds it is `processes/runtime/src/stage.rs`: `qc-plant --run-id ID
//! --scenario FILE [--cpu N] [--fifo]`.

#[global_allocator]
static ALLOC: qc_runtime::alloc_count::Counting = qc_runtime::alloc_count::Counting;

fn main() {
    // With the `fmu` feature the stage can also be an FMU in the built-in one's place.
    #[cfg(feature = "fmu")]
    let code = qc_runtime::stage::stage_main_with(qc_runtime::StageName::Plant, qc_fmu::run_stage);
    #[cfg(not(feature = "fmu"))]
    let code = qc_runtime::stage_main(qc_runtime::StageName::Plant);
    std::process::exit(code);
}
