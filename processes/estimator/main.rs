//! qc-estimator: the estimator stage as a process. It builds its stage from the scenario file and runs the
//! qc-runtime stage loop: `qc-estimator --run-id ID --scenario FILE [--cpu N] [--fifo]`.

#[global_allocator]
static ALLOC: qc_runtime::alloc_count::Counting = qc_runtime::alloc_count::Counting;

fn main() {
    std::process::exit(qc_runtime::stage_main(qc_runtime::StageName::Estimator));
}
