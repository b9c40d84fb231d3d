//! The counting allocator of `qc-alloc-count`, for the stage processes: a binary opts in with
//! `#[global_allocator] static ALLOC: qc_runtime::alloc_count::Counting = qc_runtime::alloc_count::Counting;`
//! and the stage loop then reports (with `QCB_ALLOC_CHECK=1`: fails on) allocations between its
//! first tick and the stop. The cost is one relaxed atomic add per allocation.

pub use qc_alloc_count::{allocations, live_bytes, thread_allocations, Counting};

/// True when `QCB_ALLOC_CHECK` asks for a hard check.
pub fn check_requested() -> bool {
    std::env::var_os("QCB_ALLOC_CHECK").is_some_and(|v| !v.is_empty() && v != "0")
}
