//! What the bench's processes hold, sampled while a run goes (`bench soak`'s resource
//! sampler, a session attachment): resident memory and open file descriptors of the bench and
//! its children, the heap the bench's code holds, and the run's own shared-memory bytes.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

/// One resource sample: when it was taken, and the sums over the bench's processes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ResourceSample {
    /// Seconds since the sampler started ([`ResourceSample::rebase`] moves it to another
    /// origin, e.g. a ring's first release: the stages start and connect after the sampler).
    pub t_s: f64,
    /// CLOCK_MONOTONIC ns of the sample (the clock of a ring's timing).
    pub at_ns: u64,
    pub processes: u32,
    pub rss_kib: u64,
    pub fds: u64,
    pub shm_bytes: u64,
    /// The bench process alone: its resident memory, and the heap bytes its code holds
    /// ([`qc_alloc_count::live_bytes`]), which tells what the program keeps from what the
    /// allocator keeps.
    pub bench_rss_kib: u64,
    pub bench_heap_kib: u64,
}

/// The direct children of `pid` (from /proc/*/stat).
fn children_of(pid: u32) -> Vec<u32> {
    let Ok(rd) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    rd.flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|p| {
            std::fs::read_to_string(format!("/proc/{p}/stat"))
                .ok()
                .and_then(|s| {
                    // pid (comm) state ppid ...: comm may hold spaces, so split after ')'.
                    let rest = &s[s.rfind(')')? + 1..];
                    rest.split_whitespace().nth(1)?.parse::<u32>().ok()
                })
                == Some(pid)
        })
        .collect()
}

fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

fn fds(pid: u32) -> Option<u64> {
    Some(std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count() as u64)
}

/// Bytes (allocated blocks) of the entries directly in `dir` whose name starts with `prefix`,
/// and of everything under `root` (the run's own iceoryx2 directory).
fn run_bytes(prefix: &str, root: &Path) -> u64 {
    use std::os::unix::fs::MetadataExt;
    let mut total = 0;
    if let Ok(rd) = std::fs::read_dir("/dev/shm") {
        for e in rd.flatten() {
            if e.file_name().to_string_lossy().starts_with(prefix) {
                total += e.metadata().map(|m| m.blocks() * 512).unwrap_or(0);
            }
        }
    }
    fn walk(p: &Path, total: &mut u64) {
        let Ok(rd) = std::fs::read_dir(p) else {
            return;
        };
        for e in rd.flatten() {
            match e.metadata() {
                Ok(m) if m.is_dir() => walk(&e.path(), total),
                Ok(m) => *total += m.blocks() * 512,
                Err(_) => {}
            }
        }
    }
    walk(root, &mut total);
    total
}

impl ResourceSample {
    /// Measures `t_s` from `origin_ns` (CLOCK_MONOTONIC) instead: negative before it.
    pub fn rebase(&mut self, origin_ns: u64) {
        self.t_s = (self.at_ns as f64 - origin_ns as f64) / 1e9;
    }
}

/// One sample of the bench (this process) and its children.
pub fn sample_resources(t_s: f64, prefix: &str, root: &Path) -> ResourceSample {
    let me = std::process::id();
    let mut pids = vec![me];
    pids.extend(children_of(me));
    let mut s = ResourceSample {
        t_s,
        at_ns: qc_rt::now_ns(),
        ..ResourceSample::default()
    };
    for p in pids {
        if let (Some(r), Some(f)) = (rss_kib(p), fds(p)) {
            s.processes += 1;
            s.rss_kib += r;
            s.fds += f;
            if p == me {
                s.bench_rss_kib = r;
            }
        }
    }
    s.bench_heap_kib = qc_runtime::alloc_count::live_bytes().unwrap_or(0) / 1024;
    s.shm_bytes = run_bytes(prefix, root);
    s
}

/// The sampler thread: one [`ResourceSample`] per period until stopped (the stop message ends
/// it at once: the channel's timeout is its clock), off the ring's CPUs.
pub struct Sampler {
    stop: mpsc::Sender<()>,
    thread: std::thread::JoinHandle<Vec<ResourceSample>>,
}

impl Sampler {
    /// Starts sampling the run of iceoryx2 `prefix` and `root` every `period`, on `cpus`
    /// (empty: unpinned).
    pub fn start(
        period: Duration,
        prefix: String,
        root: PathBuf,
        cpus: Vec<usize>,
    ) -> Result<Sampler, crate::ThreadError> {
        let (stop, stop_rx) = mpsc::channel::<()>();
        let thread = std::thread::Builder::new()
            .name("qc-soak-sampler".into())
            .spawn(move || {
                if !cpus.is_empty() {
                    let _ = qc_rt::pin_to_cpus(&cpus);
                }
                let t0 = qc_rt::now_ns();
                let mut v = Vec::new();
                loop {
                    let t = (qc_rt::now_ns() - t0) as f64 / 1e9;
                    v.push(sample_resources(t, &prefix, &root));
                    match stop_rx.recv_timeout(period) {
                        Err(mpsc::RecvTimeoutError::Timeout) => continue,
                        _ => break,
                    }
                }
                v
            })
            .map_err(|source| crate::ThreadError {
                thread: "resource sampler",
                source,
            })?;
        Ok(Sampler { stop, thread })
    }

    /// Stops the thread and returns its samples (none if it panicked).
    pub fn stop(self) -> Vec<ResourceSample> {
        let _ = self.stop.send(());
        self.thread.join().unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn this_process_is_sampled() {
        let r = sample_resources(0.0, "qcb_no-such-run_", Path::new("/nonexistent-qcb-root"));
        assert!(r.processes >= 1 && r.rss_kib > 0 && r.fds > 0, "{r:?}");
        assert_eq!(r.shm_bytes, 0);
    }
}
