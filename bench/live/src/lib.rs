//! The live server: every channel of the run log (same topics, schemas and JSON) served while
//! the run goes on, over the Foxglove WebSocket protocol (`foxglove.websocket.v1`), so that
//! Foxglove or Lichtblick shows a run live, and `bench play` plays a log back into it.
//!
//! # Threads and the hand-over
//! The control path hands every completed tick to [`LiveTx`] exactly where it hands it to the
//! recorder (`orchestrator::collector::TickFeed::push`): a copy of the plain sample structs into a
//! bounded crossbeam channel that the live thread polls (it never sleeps inside `recv`, so a send
//! finds no receiver to wake): a few atomic operations, no lock, no system call, no allocation.
//! Unlike the recorder it never blocks: when the channel is full the tick's samples are dropped
//! and counted ([`LiveStats::handover_dropped`]; its timing is dropped uncounted); the MCAP log
//! is fed separately and stays complete.
//!
//! The live thread (`qc-live`, pinned off the ring's CPUs like the recorder) accepts viewers,
//! encodes each sample with the log's codecs and puts the payload into each subscribed viewer's
//! bounded queue. Each viewer has its own thread (`qc-viewer`) that speaks the protocol and
//! writes to its socket without blocking. A viewer that falls behind (its socket and its queue
//! full) loses its oldest queued messages, counted for that viewer only ([`ViewerStats`]): the
//! live thread never waits for a viewer, and the ring never waits for the live thread.
//!
//! # Protocol
//! On connect: `serverInfo` (name `qcbench`, the run's metadata as in the log's `qcbench`
//! record), then one `advertise` with the six channels `/plant`, `/meas`, `/estimate`,
//! `/command`, `/timing`, `/summary` (ids 1..=6, encoding `json`, their `jsonschema` schemas, the
//! log's schema names), and `/fault` (id 7) when the run has signal faults (`[[faults]]`): its
//! events are recomputed on the live thread from the handed-over samples by the injector the
//! consumers ran, as the recorder does for the log (a tick the hand-over dropped is missing from
//! the injector's history too). A client's `subscribe` / `unsubscribe` ops choose what it gets; every
//! message is a binary `messageData` frame (opcode 1, subscription id u32 LE, log time u64 LE =
//! t_k in ns, the same JSON bytes as the log's message). At the end of a run the `/summary`
//! message goes out, then each viewer's queue is sent (for at most [`CLOSE_GRACE`]) and the
//! connection is closed (code 1000, "run finished").

mod error;
mod protocol;
mod viewer;

pub mod client;

use std::net::{SocketAddr, TcpListener};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam::channel::{self, Receiver, Sender, TrySendError};

pub use error::{LiveError, ViewerError};
use qc_log::fault_log::{self, FaultLog};
use qc_log::handover::{handover, LiveMsg, LiveTx};
pub use qc_log::handover::{LiveStats, ViewerStats};
use qc_log::{CommandCodec, EstimateCodec, MeasCodec, PlantCodec, RunMeta, TimingCodec, TICK_NS};
use qc_stages::TickRecord;
use viewer::{Frame, ViewerShared};

/// Where `--live` binds when no address is given (loopback only).
pub const DEFAULT_ADDR: &str = qc_log::handover::DEFAULT_LIVE_ADDR;
/// The WebSocket subprotocol a client must ask for.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Messages a viewer's queue holds (about 0.8 s of the five per-tick channels at 1 kHz).
pub const VIEWER_QUEUE: usize = 4096;
/// How long the end of a run waits for each viewer to take what is queued for it.
pub const CLOSE_GRACE: Duration = Duration::from_secs(2);
/// How long the live thread sleeps when it has nothing to do.
const POLL_INTERVAL: Duration = Duration::from_millis(2);

struct Shared {
    /// Set when some viewer has subscribed to a channel (and signalled on `ready_cv`).
    ready: Mutex<bool>,
    ready_cv: Condvar,
    stop: AtomicBool,
}

/// The live server of one run (or one playback).
pub struct LiveServer {
    addr: SocketAddr,
    tx: LiveTx,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<LiveStats>>,
}

impl LiveServer {
    /// Binds `addr` (port 0: a free port; [`LiveServer::local_addr`] says which) and starts the
    /// live thread, pinned to `cpus` when not empty.
    pub fn start(addr: &str, meta: &RunMeta, cpus: &[usize]) -> Result<LiveServer, LiveError> {
        let listener = TcpListener::bind(addr).map_err(|source| LiveError::Listen {
            addr: addr.into(),
            source,
        })?;
        let socket = |source| LiveError::Socket {
            addr: addr.into(),
            source,
        };
        let local = listener.local_addr().map_err(socket)?;
        listener.set_nonblocking(true).map_err(socket)?;
        let (tx, rx) = handover();
        let shared = Arc::new(Shared {
            ready: Mutex::new(false),
            ready_cv: Condvar::new(),
            stop: AtomicBool::new(false),
        });
        // A run with signal faults also serves `/fault`: its events are recomputed here, on the
        // live thread, by the injector the consumers ran (as the recorder does on its own).
        let plan = fault_log::plan_of(meta);
        let faults = (!plan.is_empty()).then(|| FaultLog::new(&plan));
        let hello = Arc::new(protocol::Hello::new(meta, faults.is_some()));
        let sh = shared.clone();
        let cpus = cpus.to_vec();
        let thread = std::thread::Builder::new()
            .name("qc-live".into())
            .spawn(move || {
                if !cpus.is_empty() {
                    // Best effort, as the recorder's; the viewer threads inherit it.
                    let _ = qc_rt::pin_to_cpus(&cpus);
                }
                live_thread(listener, rx, sh, hello, faults)
            })
            .map_err(|source| LiveError::Thread {
                addr: addr.into(),
                source,
            })?;
        Ok(LiveServer {
            addr: local,
            tx,
            shared,
            thread: Some(thread),
        })
    }

    /// The address it listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// A handle for the control path.
    pub fn sender(&self) -> LiveTx {
        self.tx.clone()
    }

    /// Waits until a viewer has subscribed to at least one channel, or until `interrupted()`
    /// says to give up (checked every 100 ms). Returns whether a viewer is there.
    pub fn wait_for_viewer(&self, interrupted: impl Fn() -> bool) -> bool {
        let mut ready = self.shared.ready.lock().unwrap_or_else(|e| e.into_inner());
        while !*ready {
            if interrupted() {
                return false;
            }
            ready = self
                .shared
                .ready_cv
                .wait_timeout(ready, Duration::from_millis(100))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        true
    }

    /// Sends `/summary`, lets every viewer take what is queued for it (at most
    /// [`CLOSE_GRACE`]), closes the connections and returns the counters.
    pub fn finish(mut self, summary: &serde_json::Value) -> LiveStats {
        let _ = self.tx.finish(summary);
        self.join()
    }

    fn join(&mut self) -> LiveStats {
        let Some(t) = self.thread.take() else {
            return LiveStats::default();
        };
        let mut st = t.join().unwrap_or_default();
        (st.ticks, st.handover_dropped) = self.tx.counters().counts();
        st
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        if self.thread.is_some() {
            self.shared.stop.store(true, Ordering::Relaxed);
            let _ = self.join();
        }
    }
}

/// A viewer as the live thread sees it.
struct ViewerSlot {
    shared: Arc<ViewerShared>,
    tx: Sender<Frame>,
    /// The live thread's end of the queue, to drop the oldest message when it is full.
    rx: Receiver<Frame>,
    thread: Option<JoinHandle<()>>,
}

impl ViewerSlot {
    /// Queues `payload` on channel `ch` if the viewer subscribed to it; a full queue loses its
    /// oldest message, counted.
    fn offer(&self, ch: usize, log_time: u64, payload: &Arc<[u8]>) {
        if !self.shared.is_subscribed(ch) {
            return;
        }
        let mut f = Frame {
            ch: ch as u8,
            log_time,
            payload: payload.clone(),
        };
        loop {
            match self.tx.try_send(f) {
                Ok(()) => return,
                Err(TrySendError::Full(back)) => {
                    f = back;
                    if self.rx.try_recv().is_ok() {
                        self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                    }
                }
                Err(TrySendError::Disconnected(_)) => return,
            }
        }
    }

    fn stats(&self) -> ViewerStats {
        self.shared.stats()
    }
}

fn live_thread(
    listener: TcpListener,
    rx: Receiver<LiveMsg>,
    shared: Arc<Shared>,
    hello: Arc<protocol::Hello>,
    faults: Option<FaultLog>,
) -> LiveStats {
    let mut faults = faults.map(MirroredFaults::new);
    let mut viewers: Vec<ViewerSlot> = Vec::new();
    let mut done: Vec<ViewerStats> = Vec::new();
    let mut buf: Vec<u8> = Vec::with_capacity(1024);
    let mut offset = 0u64;
    // Log time just after the last message, for /summary (as in the log: t_n).
    let mut end_time = 0u64;
    let on_subscribe: Arc<dyn Fn() + Send + Sync> = {
        let sh = shared.clone();
        Arc::new(move || {
            let mut r = sh.ready.lock().unwrap_or_else(|e| e.into_inner());
            *r = true;
            sh.ready_cv.notify_all();
        })
    };
    let summary = loop {
        if shared.stop.load(Ordering::Relaxed) {
            break None;
        }
        let mut busy = false;
        busy |= accept_viewers(&listener, &mut viewers, &hello, &on_subscribe);
        let mut out = Out {
            viewers: &viewers,
            buf: &mut buf,
            offset: &mut offset,
            end_time: &mut end_time,
            faults: faults.as_mut(),
        };
        let (drained, finish) = drain_samples(&rx, &mut out);
        busy |= drained;
        if let Some(s) = finish {
            break Some(s);
        }
        reap_viewers(&mut viewers, &mut done);
        if !busy {
            std::thread::sleep(POLL_INTERVAL);
        }
    };
    if let Some(s) = &summary {
        buf.clear();
        let body = if s.is_object() {
            s.clone()
        } else {
            serde_json::json!({ "value": s })
        };
        if serde_json::to_writer(&mut buf, &body).is_ok() {
            fan_out(&viewers, 5, end_time, &buf);
        }
    }
    for v in &viewers {
        v.shared.close();
    }
    for mut v in viewers {
        if let Some(t) = v.thread.take() {
            let _ = t.join();
        }
        done.push(v.stats());
    }
    LiveStats {
        ticks: 0,
        handover_dropped: 0,
        viewers: done,
    }
}

/// Accepts every pending connection and starts its viewer thread; true when one came.
fn accept_viewers(
    listener: &TcpListener,
    viewers: &mut Vec<ViewerSlot>,
    hello: &Arc<protocol::Hello>,
    on_subscribe: &Arc<dyn Fn() + Send + Sync>,
) -> bool {
    let mut busy = false;
    while let Ok((stream, peer)) = listener.accept() {
        busy = true;
        let (tx, vrx) = channel::bounded::<Frame>(VIEWER_QUEUE);
        let vs = Arc::new(ViewerShared::new(peer));
        let th = viewer::spawn(
            stream,
            vs.clone(),
            vrx.clone(),
            hello.clone(),
            on_subscribe.clone(),
        );
        viewers.push(ViewerSlot {
            shared: vs,
            tx,
            rx: vrx,
            thread: th,
        });
    }
    busy
}

/// Where the live thread's messages go, and its state between them.
struct Out<'a> {
    viewers: &'a [ViewerSlot],
    buf: &'a mut Vec<u8>,
    /// Log time offset (ns) added to every message.
    offset: &'a mut u64,
    /// Log time just after the last tick (for `/summary`).
    end_time: &'a mut u64,
    /// The mirrored injector of a run with signal faults (`/fault`).
    faults: Option<&'a mut MirroredFaults>,
}

/// The live thread's mirror of the run's injector. It must see every tick in order (its held
/// values, delay lines and noise streams follow the samples): a tick the hand-over dropped
/// would make every later event differ from the log's. So at the first gap it stops: the
/// `/fault` channel a viewer gets is then the log's up to the gap, never a diverging one.
pub(crate) struct MirroredFaults {
    log: FaultLog,
    /// The tick expected next.
    next: u64,
    /// The first tick that did not come (the hand-over dropped it), if any.
    gap_at: Option<u64>,
}

impl MirroredFaults {
    pub(crate) fn new(log: FaultLog) -> Self {
        MirroredFaults {
            log,
            next: 0,
            gap_at: None,
        }
    }

    /// The events of tick `rec.k`: none from the first dropped tick on.
    pub(crate) fn events_of(&mut self, rec: &TickRecord) -> &[qc_stages::fault::FaultEvent] {
        if rec.k != self.next && self.gap_at.is_none() {
            self.gap_at = Some(self.next);
        }
        self.next = rec.k + 1;
        if self.gap_at.is_some() {
            return &[];
        }
        self.log.events_of(rec)
    }

    /// A replay's next pass: ticks and faults start again at 0.
    pub(crate) fn restart(&mut self) {
        self.log.restart();
        self.next = 0;
        self.gap_at = None;
    }

    /// The first tick the mirror missed.
    #[cfg(test)]
    pub(crate) fn gap_at(&self) -> Option<u64> {
        self.gap_at
    }
}

/// Encodes and fans out up to 256 handed-over messages; (any came, the run's summary if it
/// ended).
fn drain_samples(rx: &Receiver<LiveMsg>, out: &mut Out) -> (bool, Option<serde_json::Value>) {
    let mut busy = false;
    for _ in 0..256 {
        let Ok(msg) = rx.try_recv() else { break };
        busy = true;
        match msg {
            LiveMsg::Tick(rec) => {
                let t = rec.k.saturating_mul(TICK_NS) + *out.offset;
                *out.end_time = t + TICK_NS;
                let buf = &mut *out.buf;
                for ch in 0..4 {
                    buf.clear();
                    match ch {
                        0 => PlantCodec::encode(rec.k, &rec.plant, buf),
                        1 => MeasCodec::encode(rec.k, &rec.meas, buf),
                        2 => EstimateCodec::encode(rec.k, &rec.est, buf),
                        _ => CommandCodec::encode(rec.k, &rec.cmd, buf),
                    }
                    fan_out(out.viewers, ch, t, buf);
                }
                // Every tick goes through the injector (its held values and delay lines follow
                // the samples), whether a viewer subscribed to `/fault` or not.
                if let Some(f) = out.faults.as_deref_mut() {
                    for e in f.events_of(&rec).iter() {
                        buf.clear();
                        fault_log::encode(e, buf);
                        fan_out(out.viewers, protocol::FAULT_CHANNEL, t, buf);
                    }
                }
            }
            LiveMsg::Timing(tt) => {
                out.buf.clear();
                TimingCodec::encode(tt.tick, &tt, out.buf);
                let t = tt.tick.saturating_mul(TICK_NS) + *out.offset;
                fan_out(out.viewers, 4, t, out.buf);
            }
            LiveMsg::Offset(ns) => {
                // A replay's next pass: its ticks start again at 0, and so do the faults.
                *out.offset = ns;
                if let Some(f) = out.faults.as_deref_mut() {
                    f.restart();
                }
            }
            LiveMsg::Finish(s) => return (true, Some(s)),
        }
    }
    (busy, None)
}

/// Joins the threads of the viewers that left and keeps their counters.
fn reap_viewers(viewers: &mut Vec<ViewerSlot>, done: &mut Vec<ViewerStats>) {
    viewers.retain_mut(|v| {
        if v.shared.gone() {
            if let Some(t) = v.thread.take() {
                let _ = t.join();
            }
            done.push(v.stats());
            false
        } else {
            true
        }
    });
}

fn fan_out(viewers: &[ViewerSlot], ch: usize, log_time: u64, payload: &[u8]) {
    if viewers.iter().all(|v| !v.shared.is_subscribed(ch)) {
        return;
    }
    let p: Arc<[u8]> = Arc::from(payload);
    for v in viewers {
        v.offer(ch, log_time, &p);
    }
}

#[cfg(test)]
mod tests;
