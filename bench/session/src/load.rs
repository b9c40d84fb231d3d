//! The standard background load of `--load KIND[:N]` (`bench latency`, `bench run`): N worker
//! processes of a built-in kind, started before the rings' rounds and stopped after them, each
//! counting its operations so that the report gives the load's measured intensity (ops/s).
//!
//! The workers are the bench's own executable (`bench load-worker KIND`, hidden), at normal
//! priority (nice 0, SCHED_OTHER), unpinned (the scheduler places them on every allowed CPU,
//! the ring's included: that is the load a 1 kHz loop has to live with). They are defined here,
//! not by a tool's version, so that two machines run the same load:
//!
//! - `cpu`: integer and floating-point arithmetic in registers (a xorshift generator feeding a
//!   square root), no memory traffic; one op = 4096 iterations.
//! - `mem`: a cache and memory thrasher: a 64 MiB buffer (well over any last-level cache),
//!   read-modify-written one 64-byte line at a time at pseudo-random lines, so that every access
//!   misses the caches and the TLB; one op = 4096 lines (256 KiB).
//! - `io`: syscall and I/O heavy: 4 KiB `write`s to an unlinked temporary file, `fdatasync`
//!   every 64 writes, rewound every 4 MiB; one op = one 4 KiB write.
//!
//! A worker stops when its standard input reaches end of file (the bench closes it, or dies),
//! then prints `ops elapsed_ns` on its standard output.

use std::io::{BufRead, Read, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A kind of built-in load worker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadKind {
    Cpu,
    Mem,
    Io,
}

impl LoadKind {
    pub fn name(self) -> &'static str {
        match self {
            LoadKind::Cpu => "cpu",
            LoadKind::Mem => "mem",
            LoadKind::Io => "io",
        }
    }
    /// What one op is, for the report.
    pub fn op(self) -> &'static str {
        match self {
            LoadKind::Cpu => "4096 xorshift+sqrt iterations",
            LoadKind::Mem => "4096 random 64-byte lines of a 64 MiB buffer",
            LoadKind::Io => "one 4 KiB write (fdatasync every 64)",
        }
    }
}

/// `--load KIND[:N]`: N workers of a kind (N defaults to the number of allowed CPUs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoadSpec {
    pub kind: LoadKind,
    pub n: usize,
}

/// Why the load could not be given, started or measured.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LoadError {
    /// A `--load` value that does not parse (bad input).
    #[error("--load {given:?}: {why}")]
    Spec { given: String, why: String },
    /// A worker could not be started.
    #[error("{0}")]
    Start(String),
    /// A worker failed, or printed no count.
    #[error("--load {spec}: worker (pid {pid}) {what}")]
    Worker {
        spec: LoadSpec,
        pid: u32,
        what: String,
    },
    /// In the worker process itself (`bench load-worker`).
    #[error("{0}")]
    InWorker(String),
}

/// For the callers that still return their errors as text.
impl From<LoadError> for String {
    fn from(e: LoadError) -> String {
        e.to_string()
    }
}

impl std::str::FromStr for LoadSpec {
    type Err = LoadError;
    fn from_str(s: &str) -> Result<LoadSpec, LoadError> {
        let bad = |why: &str| LoadError::Spec {
            given: s.to_string(),
            why: why.to_string(),
        };
        let (k, n) = match s.split_once(':') {
            Some((k, n)) => (k, Some(n)),
            None => (s, None),
        };
        let kind = match k {
            "cpu" => LoadKind::Cpu,
            "mem" => LoadKind::Mem,
            "io" => LoadKind::Io,
            _ => {
                return Err(bad(&format!(
                    "unknown kind {k:?}; expected cpu, mem or io, with an optional :N workers"
                )))
            }
        };
        let n = match n {
            None => qc_rt::allowed_cpus().len().max(1),
            Some(n) => match n.parse::<usize>() {
                Ok(n) if (1..=64).contains(&n) => n,
                _ => return Err(bad("N must be a number of workers in 1..=64")),
            },
        };
        Ok(LoadSpec { kind, n })
    }
}

impl std::fmt::Display for LoadSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.kind.name(), self.n)
    }
}

/// The measured intensity of one kind of load.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadIntensity {
    pub spec: LoadSpec,
    /// Sum over the workers.
    pub ops: u64,
    /// Sum of the workers' ops/s.
    pub ops_per_s: f64,
    /// The longest worker's running time, s.
    pub seconds: f64,
}

/// The running workers.
pub struct Load {
    workers: Vec<(LoadSpec, Child, Option<ChildStdin>)>,
}

/// The load of a run as its summary and `--json` state it.
pub use qc_analysis::summary::{LoadSummary, LoadWorkers};

/// The load's placement, for the report.
pub fn placement(ring_cpus: &[usize]) -> String {
    format!(
        "load workers unpinned at nice 0 on the allowed CPUs {:?}; ring on {}",
        qc_rt::allowed_cpus(),
        if ring_cpus.is_empty() {
            "unpinned CPUs".to_string()
        } else {
            format!("CPUs {ring_cpus:?}")
        }
    )
}

impl Load {
    /// Starts every worker of `specs` (none: an empty load).
    pub fn start(specs: &[LoadSpec]) -> Result<Load, LoadError> {
        let exe = std::env::current_exe().map_err(|e| {
            LoadError::Start(format!(
                "--load: cannot find the bench's own executable: {e}"
            ))
        })?;
        let mut load = Load {
            workers: Vec::new(),
        };
        for spec in specs {
            for _ in 0..spec.n {
                let mut child = Command::new(&exe)
                    .args(["load-worker", spec.kind.name()])
                    .stdin(Stdio::piped())
                    .stdout(Stdio::piped())
                    .stderr(Stdio::inherit())
                    .spawn()
                    .map_err(|e| {
                        LoadError::Start(format!(
                            "--load {spec}: cannot start a worker ({} load-worker): {e}",
                            exe.display()
                        ))
                    })?;
                let stdin = child.stdin.take();
                load.workers.push((*spec, child, stdin));
            }
        }
        Ok(load)
    }

    /// Stops every worker and returns the intensity per spec. A worker that fails or prints
    /// no count is an error naming its kind and pid.
    pub fn stop(mut self) -> Result<Vec<LoadIntensity>, LoadError> {
        self.finish()
    }

    fn finish(&mut self) -> Result<Vec<LoadIntensity>, LoadError> {
        for w in &mut self.workers {
            w.2 = None; // EOF on the worker's stdin: it stops.
        }
        let mut out: Vec<LoadIntensity> = Vec::new();
        let mut first_err = None;
        for (spec, mut child, _) in self.workers.drain(..) {
            let pid = child.id();
            let mut text = String::new();
            if let Some(mut so) = child.stdout.take() {
                let _ = so.read_to_string(&mut text);
            }
            let status = child.wait();
            let parsed = text.split_whitespace().collect::<Vec<_>>();
            let res = match (status, parsed.as_slice()) {
                (Ok(st), [ops, ns]) if st.success() => ops
                    .parse::<u64>()
                    .ok()
                    .zip(ns.parse::<u64>().ok())
                    .ok_or_else(|| format!("unreadable count {text:?}")),
                (Ok(st), _) => Err(format!("exited with {st}, printed {text:?}")),
                (Err(e), _) => Err(format!("cannot wait: {e}")),
            };
            match res {
                Ok((ops, ns)) => {
                    let secs = ns as f64 / 1e9;
                    let rate = if secs > 0.0 { ops as f64 / secs } else { 0.0 };
                    match out.iter_mut().find(|x| x.spec == spec) {
                        Some(x) => {
                            x.ops += ops;
                            x.ops_per_s += rate;
                            x.seconds = x.seconds.max(secs);
                        }
                        None => out.push(LoadIntensity {
                            spec,
                            ops,
                            ops_per_s: rate,
                            seconds: secs,
                        }),
                    }
                }
                Err(e) => {
                    first_err.get_or_insert(LoadError::Worker { spec, pid, what: e });
                }
            }
        }
        match first_err {
            Some(e) => Err(e),
            None => Ok(out),
        }
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

/// The load of a ring on `ring_cpus`: its workers' intensities, their placement, one line.
pub fn summary(v: &[LoadIntensity], ring_cpus: &[usize]) -> LoadSummary {
    LoadSummary {
        workers: workers(v),
        placement: placement(ring_cpus),
        text: intensity_text(v),
    }
}

/// The intensities, one entry per kind (JSON `[{"kind", "workers", "op", "ops", "ops_per_s",
/// "seconds"}]`).
pub fn workers(v: &[LoadIntensity]) -> Vec<LoadWorkers> {
    v.iter()
        .map(|x| LoadWorkers {
            kind: x.spec.kind.name().to_string(),
            workers: x.spec.n as u64,
            op: x.spec.kind.op().to_string(),
            ops: x.ops,
            ops_per_s: x.ops_per_s,
            seconds: x.seconds,
        })
        .collect()
}

/// One line per kind: "cpu:2 at 12345 ops/s (op: ...)".
pub fn intensity_text(v: &[LoadIntensity]) -> String {
    v.iter()
        .map(|x| {
            format!(
                "{} at {:.0} ops/s over {:.1} s (op: {})",
                x.spec,
                x.ops_per_s,
                x.seconds,
                x.spec.kind.op()
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The worker (`bench load-worker KIND`): runs until stdin closes, prints `ops elapsed_ns`.
pub fn worker(kind: &str) -> Result<(), LoadError> {
    let kind = match kind {
        "cpu" => LoadKind::Cpu,
        "mem" => LoadKind::Mem,
        "io" => LoadKind::Io,
        _ => {
            return Err(LoadError::InWorker(format!(
                "load-worker {kind:?}: expected cpu, mem or io"
            )))
        }
    };
    let _ = qc_rt::die_with_parent(None);
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    std::thread::spawn(move || {
        let stdin = std::io::stdin();
        let mut lock = stdin.lock();
        let mut buf = Vec::new();
        // Returns at end of file (the bench closed the pipe or died).
        while lock
            .read_until(b'\n', &mut buf)
            .map(|n| n > 0)
            .unwrap_or(false)
        {
            buf.clear();
        }
        s2.store(true, Ordering::Relaxed);
    });
    let t0 = qc_rt::now_ns();
    let ops = match kind {
        LoadKind::Cpu => cpu_worker(&stop),
        LoadKind::Mem => mem_worker(&stop),
        LoadKind::Io => io_worker(&stop)?,
    };
    let ns = qc_rt::now_ns().saturating_sub(t0);
    let mut out = std::io::stdout();
    writeln!(out, "{ops} {ns}")
        .map_err(|e| LoadError::InWorker(format!("load-worker: stdout: {e}")))?;
    Ok(())
}

fn cpu_worker(stop: &AtomicBool) -> u64 {
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut acc = 0f64;
    let mut ops = 0;
    while !stop.load(Ordering::Relaxed) {
        for _ in 0..4096 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            acc += ((x >> 11) as f64).sqrt();
        }
        ops += 1;
    }
    std::hint::black_box(acc);
    ops
}

fn mem_worker(stop: &AtomicBool) -> u64 {
    const LINES: usize = (64 << 20) / 64;
    let mut buf = vec![0u64; LINES * 8];
    let mut x: u64 = 0x2545_F491_4F6C_DD1D;
    let mut ops = 0;
    while !stop.load(Ordering::Relaxed) {
        for _ in 0..4096 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let i = (x as usize % LINES) * 8;
            buf[i] = buf[i].wrapping_add(x);
        }
        ops += 1;
    }
    std::hint::black_box(&buf);
    ops
}

fn io_worker(stop: &AtomicBool) -> Result<u64, LoadError> {
    let io =
        |what: &str, e: std::io::Error| LoadError::InWorker(format!("load-worker io: {what}: {e}"));
    // A file without a name (unlinked from the start where the system allows): nothing to
    // plant or to leave behind, whatever happens to the worker.
    let mut f = tempfile::tempfile().map_err(|e| io("a temporary file", e))?;
    let block = [0x5au8; 4096];
    let mut ops = 0u64;
    use std::io::Seek;
    while !stop.load(Ordering::Relaxed) {
        f.write_all(&block).map_err(|e| io("write", e))?;
        ops += 1;
        if ops.is_multiple_of(64) {
            let _ = f.sync_data();
        }
        if ops.is_multiple_of(1024) {
            f.rewind().map_err(|e| io("seek", e))?;
        }
    }
    Ok(ops)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_bad_ones_are_named() {
        let s: LoadSpec = "cpu:2".parse().unwrap();
        assert_eq!(
            s,
            LoadSpec {
                kind: LoadKind::Cpu,
                n: 2
            }
        );
        assert_eq!(s.to_string(), "cpu:2");
        assert!("mem".parse::<LoadSpec>().unwrap().n >= 1);
        let e = "disk:2".parse::<LoadSpec>().unwrap_err();
        assert!(matches!(&e, LoadError::Spec { given, .. } if given == "disk:2"));
        let e = e.to_string();
        assert!(
            e.starts_with("--load \"disk:2\": unknown kind \"disk\"")
                && e.contains("cpu, mem or io"),
            "{e}"
        );
        let e = "io:0".parse::<LoadSpec>().unwrap_err().to_string();
        assert!(e.contains("1..=64"), "{e}");
    }
}
