//! What watches a run: the recorder, the live server, the load workers, the platform thread and
//! the resource sampler. Each is an attachment with one lifecycle:
//!
//! 1. **start**, in this fixed order (recorder, live, load, platform, sampler), before the first
//!    tick; an attachment that fails to start aborts those already started with its reason;
//! 2. **the tick sinks** it hands the scheduler: the recorder's and the live server's concrete
//!    senders in `MpOptions` (the hot path is the scheduler's as before: no dynamic dispatch,
//!    no allocation per tick);
//! 3. **stop** of the measuring attachments (sampler, platform, load: reverse order) once the
//!    ticks are over, which gives what the summary is computed from;
//! 4. **finish** of the sinks with the summary (live, then recorder), or **abort** of
//!    everything still attached with the reason, in reverse order.
//!
//! Each step takes the attachment out of its slot, so none is finished twice; what is left
//! when the value drops (a panic in the bench) is aborted then, so every path closes the log.

use super::live::{LiveAttachError, LiveAttachment, LiveSpec};
use crate::load::{Load, LoadError, LoadIntensity, LoadSpec};
use crate::platform::PlatformProbe;
use crate::resources::{ResourceSample, Sampler};
use qc_analysis::platform::PlatformRecord;
use qc_analysis::summary::RunSummary;
use qc_log::handover::LiveStats;
use qc_log::{RecordStats, Recorder, RecorderTx, RunMeta};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The recorder's channel capacity, in messages: a tick is two (its samples and its timing,
/// `TickFeed::push`), so 2048 ticks, about 2 s at 1 kHz. A full channel blocks the sender
/// (back-pressure).
pub const RECORDER_CAPACITY: usize = 4096;

/// The platform thread's settings: its CPU, its FIFO priority, room for its samples.
#[derive(Debug, Clone, Copy)]
pub struct PlatformSpec {
    pub cpu: Option<usize>,
    pub fifo: Option<i32>,
    pub capacity: usize,
}

/// The resource sampler's settings: its period and the run it watches.
#[derive(Debug, Clone)]
pub struct SamplerSpec {
    pub period: Duration,
    pub prefix: String,
    pub root: PathBuf,
}

/// Why an attachment could not start, measure or close.
#[derive(Debug, thiserror::Error)]
pub enum AttachError {
    /// The recorder: the log could not be opened, written or closed.
    #[error(transparent)]
    Recorder(#[from] qc_log::LogError),
    /// The live server or the session's own viewer.
    #[error(transparent)]
    Live(#[from] LiveAttachError),
    /// The load workers.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// The platform thread did not start.
    #[error(transparent)]
    Platform(ThreadError),
    /// The resource sampler did not start.
    #[error(transparent)]
    Sampler(ThreadError),
}

/// A watcher's thread that the system would not start.
#[derive(Debug, thiserror::Error)]
#[error("{thread}: cannot start: {source}")]
pub struct ThreadError {
    /// `platform thread`, `resource sampler`.
    pub thread: &'static str,
    pub source: std::io::Error,
}

/// For the callers that still return their errors as text.
impl From<AttachError> for String {
    fn from(e: AttachError) -> String {
        e.to_string()
    }
}

/// What to attach, and where the threads go (`off_ring`: the CPUs the ring does not use).
#[derive(Debug, Clone, Default)]
pub struct Plan {
    pub record: Option<PathBuf>,
    pub live: Option<LiveSpec>,
    pub load: Vec<LoadSpec>,
    pub platform: Option<PlatformSpec>,
    pub sampler: Option<SamplerSpec>,
    pub off_ring: Vec<usize>,
}

/// What the measuring attachments measured (each None when not attached).
#[derive(Debug, Default)]
pub struct Watched {
    pub load: Option<Vec<LoadIntensity>>,
    pub platform: Option<PlatformRecord>,
    pub samples: Option<Vec<ResourceSample>>,
}

/// What the sinks report once finished.
#[derive(Debug, Default)]
pub struct Closed {
    /// The log's path and the recorder's statistics.
    pub log: Option<(PathBuf, RecordStats)>,
    pub live: Option<LiveStats>,
    /// Messages the session's own viewer received (`LiveSpec::LoopbackViewer`).
    pub viewer_received: Option<u64>,
}

/// The attachments of one session, each in its slot until finished or aborted.
#[derive(Default)]
pub struct Attachments {
    recorder: Option<Recorder>,
    live: Option<LiveAttachment>,
    load: Option<Load>,
    platform: Option<PlatformProbe>,
    sampler: Option<Sampler>,
}

impl Attachments {
    /// Starts what `plan` names, in the fixed order. On a failure those started are aborted
    /// with the reason, which is returned.
    pub fn start(plan: &Plan, meta: &RunMeta) -> Result<Attachments, AttachError> {
        let mut a = Attachments::default();
        let started = a
            .start_sinks(plan, meta)
            .and_then(|()| a.start_watchers(plan));
        if let Err(reason) = started {
            a.abort(&reason.to_string());
            return Err(reason);
        }
        Ok(a)
    }

    /// Watchers only (load, platform, sampler): what runs through several sessions, e.g. every
    /// ring and round of `bench latency`. Finished with [`Attachments::stop_watchers`].
    pub fn watchers(plan: &Plan) -> Result<Attachments, AttachError> {
        let mut a = Attachments::default();
        if let Err(reason) = a.start_watchers(plan) {
            a.abort(&reason.to_string());
            return Err(reason);
        }
        Ok(a)
    }

    fn start_sinks(&mut self, plan: &Plan, meta: &RunMeta) -> Result<(), AttachError> {
        if let Some(path) = &plan.record {
            self.recorder = Some(Recorder::start_on(
                path,
                meta,
                RECORDER_CAPACITY,
                &plan.off_ring,
            )?);
        }
        if let Some(spec) = &plan.live {
            self.live =
                Some(LiveAttachment::start(spec, meta, &plan.off_ring).map_err(AttachError::Live)?);
        }
        Ok(())
    }

    fn start_watchers(&mut self, plan: &Plan) -> Result<(), AttachError> {
        if !plan.load.is_empty() {
            self.load = Some(Load::start(&plan.load)?);
        }
        if let Some(p) = plan.platform {
            self.platform = Some(
                PlatformProbe::start(p.cpu, p.fifo, qc_stages::params::TAU_NS, p.capacity)
                    .map_err(AttachError::Platform)?,
            );
        }
        if let Some(s) = &plan.sampler {
            self.sampler = Some(
                Sampler::start(
                    s.period,
                    s.prefix.clone(),
                    s.root.clone(),
                    plan.off_ring.clone(),
                )
                .map_err(AttachError::Sampler)?,
            );
        }
        Ok(())
    }

    /// The recorder's sender, for the scheduler (None: not recording).
    pub fn record_sink(&self) -> Option<RecorderTx> {
        self.recorder.as_ref().map(Recorder::sender)
    }

    /// The live server's sender, for the scheduler (None: not served live).
    pub fn live_sink(&self) -> Option<qc_log::handover::LiveTx> {
        self.live.as_ref().map(LiveAttachment::sender)
    }

    /// The log's path, when recording.
    pub fn log_path(&self) -> Option<&Path> {
        self.recorder.as_ref().map(Recorder::path)
    }

    /// Stops the measuring attachments (sampler, platform, load) and returns what they
    /// measured. A load worker that failed is an error; the sinks stay attached for the caller
    /// to abort with it.
    pub fn stop_watchers(&mut self) -> Result<Watched, AttachError> {
        let samples = self.sampler.take().map(Sampler::stop);
        let platform = self.platform.take().map(PlatformProbe::stop);
        let load = self.load.take().map(Load::stop).transpose()?;
        Ok(Watched {
            load,
            platform,
            samples,
        })
    }

    /// Finishes what is still attached with `summary`: the watchers are stopped (their
    /// measurements discarded), then the live server and the recorder are closed. The
    /// recorder's failure to close is the error (the live server's figures are printed anyway).
    pub fn finish(mut self, summary: &Value) -> Result<Closed, AttachError> {
        let _ = self.stop_watchers();
        let mut closed = Closed::default();
        let mut first_err = None;
        if let Some(live) = self.live.take() {
            match live.finish(summary) {
                Ok((stats, received)) => {
                    closed.live = Some(stats);
                    closed.viewer_received = received;
                }
                Err(e) => first_err = Some(AttachError::Live(e)),
            }
        }
        if let Some(rec) = self.recorder.take() {
            let path = rec.path().to_path_buf();
            match rec.finish(summary) {
                Ok(stats) => closed.log = Some((path, stats)),
                Err(e) => first_err = first_err.or(Some(AttachError::Recorder(e))),
            }
        }
        match first_err {
            Some(e) => Err(e),
            None => Ok(closed),
        }
    }

    /// Ends everything still attached, in reverse order, closing the live server and the log
    /// with `reason` as their summary's `error` (the log keeps every tick sent before).
    pub fn abort(&mut self, reason: &str) {
        let _ = self.stop_watchers();
        let failed = RunSummary::failed(reason).to_value();
        if let Some(live) = self.live.take() {
            live.abort(&failed);
        }
        if let Some(rec) = self.recorder.take() {
            let path = rec.path().to_path_buf();
            match rec.finish(&failed) {
                Ok(st) => eprintln!(
                    "bench: the log {} holds the {} ticks completed before the failure",
                    path.display(),
                    st.ticks
                ),
                Err(e) => eprintln!("bench: the log could not be closed: {e}"),
            }
        }
    }
}

impl Drop for Attachments {
    fn drop(&mut self) {
        if self.recorder.is_some()
            || self.live.is_some()
            || self.load.is_some()
            || self.platform.is_some()
            || self.sampler.is_some()
        {
            self.abort("the bench ended the run without closing it (an internal error)");
        }
    }
}
