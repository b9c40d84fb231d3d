//! The live hand-over: the control path's lossy channel to a live server (`qc-live`), beside
//! the recorder's lossless one ([`crate::RecorderTx`]). The scheduler hands every completed
//! tick to both (`collector::TickFeed::push` of qc-session); this half is what it holds, so the
//! scheduler needs nothing of the server (its sockets, its WebSocket library) to serve a run
//! live.
//!
//! [`LiveTx`] copies the plain sample structs into a bounded crossbeam channel that the live
//! thread polls (it never sleeps inside `recv`, so a send finds no receiver to wake): a few
//! atomic operations, no lock, no system call, no allocation. It never blocks: when the channel
//! is full the tick's samples are dropped and counted ([`Handover::dropped`]; its timing is
//! dropped uncounted); the MCAP log is fed separately and stays complete.

use crate::TickTiming;
use crossbeam::channel::{self, Receiver, Sender, TrySendError};
use qc_stages::TickRecord;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Where a live server binds when no address is given (loopback only).
pub const DEFAULT_LIVE_ADDR: &str = "127.0.0.1:8765";

/// Messages the hand-over channel holds: a tick is two (its samples and its timing,
/// `TickFeed::push`), so 2048 ticks, about 2 s at 1 kHz. A full channel drops.
pub const HANDOVER_CAPACITY: usize = 4096;

/// What crosses the hand-over.
// The tick variant is ~250 bytes; boxing it would allocate on the control path.
#[allow(clippy::large_enum_variant)]
pub enum LiveMsg {
    Tick(TickRecord),
    Timing(TickTiming),
    /// Log time offset (ns) added to every later message (`bench play --loop`).
    Offset(u64),
    /// The run's summary: the last message.
    Finish(serde_json::Value),
}

/// The hand-over's counters, shared by both ends.
#[derive(Debug, Default)]
pub struct Handover {
    /// Ticks handed over by the control path.
    pub handed: AtomicU64,
    /// Ticks whose samples were dropped because the channel was full.
    pub dropped: AtomicU64,
}

impl Handover {
    /// (handed, dropped) as they stand.
    pub fn counts(&self) -> (u64, u64) {
        (
            self.handed.load(Ordering::Relaxed),
            self.dropped.load(Ordering::Relaxed),
        )
    }
}

/// A new hand-over: the control path's sender and the live thread's receiver.
pub fn handover() -> (LiveTx, Receiver<LiveMsg>) {
    let (tx, rx) = channel::bounded::<LiveMsg>(HANDOVER_CAPACITY);
    let counters = Arc::new(Handover::default());
    (LiveTx { tx, counters }, rx)
}

/// The control path's handle: copies a tick into the bounded hand-over channel, or drops it
/// (counted) when the channel is full. Never blocks, never allocates, takes no lock.
#[derive(Clone)]
pub struct LiveTx {
    tx: Sender<LiveMsg>,
    counters: Arc<Handover>,
}

impl std::fmt::Debug for LiveTx {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveTx").finish_non_exhaustive()
    }
}

impl LiveTx {
    /// The hand-over's counters.
    pub fn counters(&self) -> &Arc<Handover> {
        &self.counters
    }

    /// Hands tick k's four samples to the live server (dropped and counted if it is behind).
    #[inline]
    pub fn send_tick(&self, rec: &TickRecord) {
        self.counters.handed.fetch_add(1, Ordering::Relaxed);
        match self.tx.try_send(LiveMsg::Tick(*rec)) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.counters.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Hands tick k's timing to the live server, dropped if it is behind and not counted:
    /// [`Handover::dropped`] counts ticks whose samples were dropped (a dropped timing leaves a
    /// gap in `/timing` only).
    #[inline]
    pub fn send_timing(&self, t: &TickTiming) {
        let _ = self.tx.try_send(LiveMsg::Timing(*t));
    }

    /// As [`LiveTx::send_tick`], waiting for room instead of dropping (`bench play`: not a
    /// control path). Returns false when the server is gone.
    pub fn send_tick_wait(&self, rec: &TickRecord) -> bool {
        self.counters.handed.fetch_add(1, Ordering::Relaxed);
        self.tx.send(LiveMsg::Tick(*rec)).is_ok()
    }

    /// As [`LiveTx::send_timing`], waiting for room.
    pub fn send_timing_wait(&self, t: &TickTiming) -> bool {
        self.tx.send(LiveMsg::Timing(*t)).is_ok()
    }

    /// From now on, add `ns` to every message's log time (a replay loop keeps time increasing).
    pub fn set_time_offset(&self, ns: u64) -> bool {
        self.tx.send(LiveMsg::Offset(ns)).is_ok()
    }

    /// The last message: the run's summary. Returns false when the server is gone.
    pub fn finish(&self, summary: &serde_json::Value) -> bool {
        self.tx.send(LiveMsg::Finish(summary.clone())).is_ok()
    }
}

/// What a viewer got, at the end of the run (or when it left).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ViewerStats {
    pub addr: String,
    /// Messages written to its socket.
    pub sent: u64,
    /// Messages dropped for it because it fell behind (its queue was full).
    pub dropped: u64,
    /// Why it ended: "closed by the viewer", "run finished", an error.
    pub end: String,
}

/// The live server's counters at the end.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct LiveStats {
    /// Ticks handed over by the control path.
    pub ticks: u64,
    /// Ticks the control path dropped because the hand-over channel was full.
    pub handover_dropped: u64,
    /// Every viewer that connected, in order.
    pub viewers: Vec<ViewerStats>,
}

impl LiveStats {
    /// One line per viewer, for stderr.
    pub fn lines(&self) -> Vec<String> {
        let mut v: Vec<String> = self
            .viewers
            .iter()
            .map(|s| {
                format!(
                    "live: viewer {}: {} messages sent, {} dropped ({})",
                    s.addr, s.sent, s.dropped, s.end
                )
            })
            .collect();
        if self.handover_dropped > 0 {
            v.push(format!(
                "live: {} of {} ticks were not served (the live thread fell behind)",
                self.handover_dropped, self.ticks
            ));
        }
        v
    }
}
