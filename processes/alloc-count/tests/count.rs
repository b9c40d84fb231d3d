//! The counts move with allocations: the process-wide one for every thread, the per-thread one
//! for the calling thread only.

#[global_allocator]
static GLOBAL: qc_alloc_count::Counting = qc_alloc_count::Counting;

#[test]
fn counts_allocations_globally_and_per_thread() {
    std::hint::black_box(vec![0u8; 16]);
    let (g0, t0) = (
        qc_alloc_count::allocations().unwrap(),
        qc_alloc_count::thread_allocations().unwrap(),
    );
    let v: Vec<u64> = Vec::with_capacity(64);
    std::hint::black_box(&v);
    let (g1, t1) = (
        qc_alloc_count::allocations().unwrap(),
        qc_alloc_count::thread_allocations().unwrap(),
    );
    assert!(
        g1 > g0 && t1 == t0 + 1,
        "global {g0} -> {g1}, thread {t0} -> {t1}"
    );
    // Another thread's allocations reach the global count, not this thread's.
    std::thread::spawn(|| std::hint::black_box(vec![1u8; 1024]).len())
        .join()
        .unwrap();
    let (g2, t2) = (
        qc_alloc_count::allocations().unwrap(),
        qc_alloc_count::thread_allocations().unwrap(),
    );
    assert!(g2 > g1, "global {g1} -> {g2}");
    // Spawning and joining allocate on this thread too, but the other thread's vector does not.
    let spawned = g2 - g1;
    assert!(t2 - t1 < spawned, "thread {t1} -> {t2}, global +{spawned}");
}

#[test]
fn live_bytes_rise_with_an_allocation_and_fall_when_it_is_freed() {
    // Other test threads allocate meanwhile, so the block is large enough to stand out of
    // their noise: 64 MiB, grown by realloc to 96 MiB.
    const MIB: u64 = 1 << 20;
    let before = qc_alloc_count::live_bytes().unwrap();
    let mut v: Vec<u8> = Vec::with_capacity(64 * MIB as usize);
    std::hint::black_box(&mut v);
    let held = qc_alloc_count::live_bytes().unwrap();
    v.reserve_exact(96 * MIB as usize);
    std::hint::black_box(&mut v);
    let grown = qc_alloc_count::live_bytes().unwrap();
    drop(v);
    let after = qc_alloc_count::live_bytes().unwrap();
    let d = |a: u64, b: u64| b as i64 - a as i64;
    assert!(d(before, held) >= (63 * MIB) as i64, "{before} -> {held}");
    assert!(d(held, grown) >= (31 * MIB) as i64, "{held} -> {grown}");
    assert!(d(grown, after) <= -(95 * MIB as i64), "{grown} -> {after}");
}
