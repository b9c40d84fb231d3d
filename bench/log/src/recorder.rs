//! The recorder: a thread that owns the [`WriterState`](crate::writer) of one run, fed by a
//! bounded channel from the control path (no allocation, no lock, no system call per sample).

use std::fmt;
use std::path::Path;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::TickTiming;
use crossbeam::channel::{self, Receiver, Sender, TryRecvError, TrySendError};
use qc_stages::TickRecord;

use crate::error::{io_err, panic_text, LogError};
use crate::format::RunMeta;
use crate::writer::{Hooks, RecordStats, WriterState};

// The tick variant is ~250 bytes; boxing it would allocate on the control path.
#[allow(clippy::large_enum_variant)]
enum Msg {
    Tick(TickRecord, [u64; 4]),
    Timing(TickTiming),
    Finish(serde_json::Value),
    Abort,
}

struct Shared {
    path: PathBuf,
    blocked: AtomicU64,
    /// Samples accepted by senders (incremented before the send, undone if it fails).
    accepted: AtomicU64,
    /// The writer thread's first error, set before it drops the receiver.
    failure: Mutex<Option<String>>,
}

/// Records one run to one MCAP file on its own thread. See the module docs for the layout.
pub struct Recorder {
    tx: Sender<Msg>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<Result<(RecordStats, u64), LogError>>>,
}

/// A cheap, clonable handle to hand samples to the recorder from the control path: it copies
/// the plain sample structs into a bounded channel (no allocation, no serialisation). The
/// writer thread polls the channel (it never sleeps inside `recv`), so a send finds no waiting
/// receiver to wake: it is a few atomic operations, with no lock and no system call. When the
/// channel is full the send blocks until the recorder has made room (back-pressure, counted in
/// [`RecordStats::sender_blocked`](crate::RecordStats::sender_blocked)); it never drops a sample.
#[derive(Clone)]
pub struct RecorderTx {
    tx: Sender<Msg>,
    shared: Arc<Shared>,
}

impl fmt::Debug for RecorderTx {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("RecorderTx")
            .field("path", &self.shared.path)
            .finish_non_exhaustive()
    }
}

/// How long the writer thread sleeps when the channel is empty. At 1 kHz that is a batch of
/// about 5 ticks per wake-up; the channel (`session::RECORDER_CAPACITY`) holds seconds.
const POLL_INTERVAL: Duration = Duration::from_millis(5);

impl Recorder {
    /// Creates the file at `path`, writes the header, schemas, channels, attachments and the
    /// `qcbench` metadata (all on the recorder thread) and returns once that is done (or failed).
    /// `capacity` is the bounded channel's size in samples (at least 1).
    pub fn start(path: &Path, meta: &RunMeta, capacity: usize) -> Result<Recorder, LogError> {
        Self::start_with(path, meta, capacity, Hooks::default())
    }

    /// As [`Recorder::start`], with the writer thread pinned to `cpus` (the multi-process bench
    /// keeps JSON encoding and compression off the cores of the ring). An empty list leaves the
    /// thread where it is.
    pub fn start_on(
        path: &Path,
        meta: &RunMeta,
        capacity: usize,
        cpus: &[usize],
    ) -> Result<Recorder, LogError> {
        let hooks = Hooks {
            cpus: cpus.to_vec(),
            ..Hooks::default()
        };
        Self::start_with(path, meta, capacity, hooks)
    }

    pub(super) fn start_with(
        path: &Path,
        meta: &RunMeta,
        capacity: usize,
        hooks: Hooks,
    ) -> Result<Recorder, LogError> {
        let (tx, rx) = channel::bounded::<Msg>(capacity.max(1));
        let (init_tx, init_rx) = channel::bounded::<Result<(), LogError>>(1);
        let shared = Arc::new(Shared {
            path: path.to_path_buf(),
            blocked: AtomicU64::new(0),
            accepted: AtomicU64::new(0),
            failure: Mutex::new(None),
        });
        let thread_shared = shared.clone();
        let meta = meta.clone();
        let thread = std::thread::Builder::new()
            .name("qc-recorder".into())
            .spawn(move || writer_thread(rx, init_tx, thread_shared, meta, hooks))
            .map_err(io_err(path, "spawning the recorder thread"))?;
        match init_rx.recv() {
            Ok(Ok(())) => Ok(Recorder {
                tx,
                shared,
                thread: Some(thread),
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => {
                let detail = match thread.join() {
                    Err(p) => format!(
                        "the recorder thread panicked while starting: {}",
                        panic_text(&*p)
                    ),
                    Ok(Err(e)) => e.to_string(),
                    Ok(Ok(_)) => "the recorder thread ended while starting".into(),
                };
                Err(LogError::Internal {
                    path: path.to_path_buf(),
                    detail,
                })
            }
        }
    }

    /// The log file's path.
    pub fn path(&self) -> &Path {
        &self.shared.path
    }

    /// A handle for the control path.
    pub fn sender(&self) -> RecorderTx {
        RecorderTx {
            tx: self.tx.clone(),
            shared: self.shared.clone(),
        }
    }

    /// Closes the log: everything sent before this call is written, then a `/summary` message
    /// (`summary` as given; a non-object is wrapped as `{"value": ...}`), a `summary` metadata
    /// record and the MCAP summary section; the file is synced and the thread joined. Returns
    /// the writer's first error if it failed at any point.
    pub fn finish(mut self, summary: &serde_json::Value) -> Result<RecordStats, LogError> {
        // If the writer already stopped, the send fails and the join below returns its error.
        let _ = self.tx.send(Msg::Finish(summary.clone()));
        let thread = self.thread.take().expect("finish() consumes the recorder");
        let (mut stats, received) = join_writer(thread, &self.shared.path)?;
        stats.sender_blocked = self.shared.blocked.load(Ordering::SeqCst);
        let accepted = self.shared.accepted.load(Ordering::SeqCst);
        if accepted > received {
            return Err(LogError::LateSamples {
                path: self.shared.path.clone(),
                count: accepted - received,
            });
        }
        Ok(stats)
    }
}

fn join_writer(
    thread: JoinHandle<Result<(RecordStats, u64), LogError>>,
    path: &Path,
) -> Result<(RecordStats, u64), LogError> {
    match thread.join() {
        Ok(r) => r,
        Err(p) => Err(LogError::Internal {
            path: path.to_path_buf(),
            detail: format!("the recorder thread panicked: {}", panic_text(&*p)),
        }),
    }
}

impl Drop for Recorder {
    /// Dropped without [`Recorder::finish`] (e.g. a failed run): what was sent is written, the
    /// last chunk is closed, and the file is left without its summary section, so that
    /// [`read_run`](crate::read_run) reads it as truncated with every sample it holds.
    fn drop(&mut self) {
        if let Some(thread) = self.thread.take() {
            let _ = self.tx.send(Msg::Abort);
            let _ = thread.join();
        }
    }
}

impl RecorderTx {
    #[inline]
    fn send(&self, msg: Msg) -> Result<(), LogError> {
        self.shared.accepted.fetch_add(1, Ordering::SeqCst);
        let sent = match self.tx.try_send(msg) {
            Ok(()) => return Ok(()),
            Err(TrySendError::Full(msg)) => {
                self.shared.blocked.fetch_add(1, Ordering::Relaxed);
                self.tx.send(msg).is_ok()
            }
            Err(TrySendError::Disconnected(_)) => false,
        };
        if sent {
            Ok(())
        } else {
            self.shared.accepted.fetch_sub(1, Ordering::SeqCst);
            Err(self.stopped_error())
        }
    }

    #[cold]
    fn stopped_error(&self) -> LogError {
        let failure = self
            .shared
            .failure
            .lock()
            .map(|f| f.clone())
            .unwrap_or_default();
        LogError::Writer {
            path: self.shared.path.clone(),
            detail: failure.unwrap_or_else(|| {
                "the log is closed (finish() was called or the recorder was dropped)".into()
            }),
        }
    }

    /// Hands tick k's four samples to the recorder. `pub_ns` are the CLOCK_MONOTONIC publish
    /// times of /plant, /meas, /estimate, /command (0 = unknown: t_k is used).
    #[inline]
    pub fn send_tick(&self, rec: &TickRecord, pub_ns: [u64; 4]) -> Result<(), LogError> {
        self.send(Msg::Tick(*rec, pub_ns))
    }

    /// Hands tick k's timing to the recorder.
    #[inline]
    pub fn send_timing(&self, t: &TickTiming) -> Result<(), LogError> {
        self.send(Msg::Timing(*t))
    }

    /// Back-pressure events so far.
    pub fn blocked_count(&self) -> u64 {
        self.shared.blocked.load(Ordering::Relaxed)
    }
}

fn writer_thread(
    rx: Receiver<Msg>,
    init_tx: Sender<Result<(), LogError>>,
    shared: Arc<Shared>,
    meta: RunMeta,
    hooks: Hooks,
) -> Result<(RecordStats, u64), LogError> {
    let path = shared.path.clone();
    let delay = hooks.per_message_delay;
    if !hooks.cpus.is_empty() {
        // Best effort: a refused pinning leaves the thread where the scheduler puts it.
        let _ = qc_rt::pin_to_cpus(&hooks.cpus);
    }
    let mut st = match WriterState::open(&path, &meta, hooks.open, hooks.chunk_size) {
        Ok(st) => {
            let _ = init_tx.send(Ok(()));
            st
        }
        Err(e) => {
            let detail = e.to_string();
            let _ = init_tx.send(Err(e));
            return Err(LogError::Writer { path, detail });
        }
    };
    drop(init_tx);
    let mut received = 0u64;
    let fail = |st: &mut WriterState, rx: Receiver<Msg>, e: LogError| {
        if let Ok(mut f) = shared.failure.lock() {
            *f = Some(e.to_string());
        }
        // Senders see the disconnection (and the failure above) from now on.
        drop(rx);
        st.abandon();
        Err(e)
    };
    loop {
        // Poll rather than block in recv(): a blocked receiver registers with the channel's
        // waker, and every send would then lock it and wake this thread (a system call and a
        // wake-up per sample on the control path).
        let msg = match rx.try_recv() {
            Ok(m) => m,
            Err(TryRecvError::Empty) => {
                std::thread::sleep(POLL_INTERVAL);
                continue;
            }
            Err(TryRecvError::Disconnected) => Msg::Abort,
        };
        let r = match msg {
            Msg::Tick(rec, pub_ns) => {
                received += 1;
                st.write_tick(&rec, pub_ns)
            }
            Msg::Timing(t) => {
                received += 1;
                st.write_timing(&t)
            }
            Msg::Finish(summary) => {
                drop(rx);
                let blocked = shared.blocked.load(Ordering::SeqCst);
                return match st.finish(&summary, blocked) {
                    Ok(stats) => Ok((stats, received)),
                    Err(e) => {
                        if let Ok(mut f) = shared.failure.lock() {
                            *f = Some(e.to_string());
                        }
                        st.abandon();
                        Err(e)
                    }
                };
            }
            Msg::Abort => {
                drop(rx);
                st.abandon();
                return Err(LogError::Writer {
                    path,
                    detail:
                        "the recorder was dropped without finish(); the file has no summary section"
                            .into(),
                });
            }
        };
        if let Err(e) = r {
            return fail(&mut st, rx, e);
        }
        if !delay.is_zero() {
            std::thread::sleep(delay);
        }
    }
}
