//! A counting global allocator, so that a process or a test can prove that its hot loop
//! allocates nothing. The one counting allocator of the workspace: the stage binaries and the
//! bench (through `qc_runtime::alloc_count`), the no-allocation test and the in-process
//! benchmark of `qc-scenario` all install this one.
//!
//! A binary or test opts in with
//! `#[global_allocator] static ALLOC: qc_alloc_count::Counting = qc_alloc_count::Counting;`
//! and then reads [`allocations`] (every thread of the process: the stage loop, which runs alone
//! on its thread) or [`thread_allocations`] (the calling thread only: a test whose harness runs
//! other threads meanwhile) before and after the code it checks.
//!
//! Counted: every `alloc`, `alloc_zeroed` and `realloc` (a `dealloc` is not), and the bytes in
//! use ([`live_bytes`]: what was allocated and not yet freed, which `bench soak` samples to tell
//! heap growth from the allocator's own). The cost is two relaxed atomic adds and one
//! thread-local add per allocation, one atomic add per free; nothing on a path that does not
//! allocate.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

static ALLOCS: AtomicU64 = AtomicU64::new(0);
static LIVE_BYTES: AtomicU64 = AtomicU64::new(0);
static INSTALLED: AtomicBool = AtomicBool::new(false);

thread_local! {
    // Const-initialised and without a destructor: reading it never allocates (no recursion
    // into the allocator). `try_with` skips the count while the thread is being torn down.
    static THREAD_ALLOCS: Cell<u64> = const { Cell::new(0) };
}

#[inline]
fn count() {
    ALLOCS.fetch_add(1, Ordering::Relaxed);
    INSTALLED.store(true, Ordering::Relaxed);
    let _ = THREAD_ALLOCS.try_with(|c| c.set(c.get() + 1));
}

/// The system allocator, counting allocations and reallocations.
pub struct Counting;

// SAFETY: forwards every call to the system allocator unchanged; the counting touches only an
// atomic and a const thread-local, neither of which allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            LIVE_BYTES.fetch_add(layout.size() as u64, Ordering::Relaxed);
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            LIVE_BYTES.fetch_add(layout.size() as u64, Ordering::Relaxed);
        }
        p
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            // Wrapping: a shrink subtracts (the sum is exact modulo 2^64).
            let delta = (new_size as u64).wrapping_sub(layout.size() as u64);
            LIVE_BYTES.fetch_add(delta, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE_BYTES.fetch_sub(layout.size() as u64, Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Heap bytes in use by the whole process (allocated through this allocator and not freed), or
/// None when the counting allocator is not the global one.
#[inline]
pub fn live_bytes() -> Option<u64> {
    if INSTALLED.load(Ordering::Relaxed) {
        Some(LIVE_BYTES.load(Ordering::Relaxed))
    } else {
        None
    }
}

/// Allocations so far by every thread of the process, or None when the counting allocator is
/// not the global one (nothing has been counted).
#[inline]
pub fn allocations() -> Option<u64> {
    if INSTALLED.load(Ordering::Relaxed) {
        Some(ALLOCS.load(Ordering::Relaxed))
    } else {
        None
    }
}

/// Allocations so far by the calling thread, or None when the counting allocator is not the
/// global one.
#[inline]
pub fn thread_allocations() -> Option<u64> {
    if INSTALLED.load(Ordering::Relaxed) {
        THREAD_ALLOCS.try_with(Cell::get).ok()
    } else {
        None
    }
}
