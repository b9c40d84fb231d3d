//! A counting global allocator, so that a process can prove that its hot loop allocates nothing.
//! A binary opts in with
//! `#[global_allocator] static ALLOC: qc_runtime::alloc_count::Counting = qc_runtime::alloc_count::Counting;`
//! and the stage loop then reports (with `QCB_ALLOC_CHECK=1`: fails on) allocations between its
//! first tick and the stop. The cost is one relaxed atomic add per allocation.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

static ALLOCS: AtomicU64 = AtomicU64::new(0);
static INSTALLED: AtomicBool = AtomicBool::new(false);

/// The system allocator, counting allocations and reallocations.
pub struct Counting;

// SAFETY: forwards every call to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        INSTALLED.store(true, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        INSTALLED.store(true, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations so far, or None when the counting allocator is not the global one.
#[inline]
pub fn allocations() -> Option<u64> {
    if INSTALLED.load(Ordering::Relaxed) {
        Some(ALLOCS.load(Ordering::Relaxed))
    } else {
        None
    }
}

/// True when `QCB_ALLOC_CHECK` asks for a hard check.
pub fn check_requested() -> bool {
    std::env::var_os("QCB_ALLOC_CHECK").is_some_and(|v| !v.is_empty() && v != "0")
}
