//! One parallel map for the in-process runs (seeds, sweeps, twins): a worker per CPU takes the
//! next item from an atomic counter, and the results come back in the items' order, so the
//! output is the same whatever the machine. (Twenty lines of std; a thread-pool crate would add
//! a global pool and nothing this needs.)

/// How many workers [`parallel_map`] uses for `n` items: one per CPU, at most one per item.
pub fn workers(n: usize) -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(n.max(1))
}

/// Maps `f` over `items` on all cores (order kept).
pub fn parallel_map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let workers = workers(items.len());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut out: Vec<Option<R>> = (0..items.len()).map(|_| None).collect();
    let results = std::sync::Mutex::new(&mut out);
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if i >= items.len() {
                    break;
                }
                let r = f(&items[i]);
                if let Ok(mut g) = results.lock() {
                    g[i] = Some(r);
                }
            });
        }
    });
    out.into_iter().flatten().collect()
}
