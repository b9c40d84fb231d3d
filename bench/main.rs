//! `bench`: the qcbench command line (the crate `qc-cli`, `bench/cli/`). The same executable runs the built-in
//! stage processes of a run (`bench stage ROLE ...`, started by the bench itself), so it counts
//! allocations like the stage aliases do (`QCB_ALLOC_CHECK=1` makes a stage fail when its hot
//! loop allocates).

#[global_allocator]
static ALLOC: qc_runtime::alloc_count::Counting = qc_runtime::alloc_count::Counting;

fn main() -> std::process::ExitCode {
    qc_cli::main()
}
