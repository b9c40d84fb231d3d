//! qc-session: one way to run a run. A [`Session`] owns a run from start to finish: its folder, its
//! metadata, the ring of stage processes or the in-process chain, and what watches it (the
//! attachments of [`attach`]: recorder, live server, load, platform thread, resource sampler),
//! each started in a fixed order and finished in reverse exactly once, on every path, so that
//! every failure closes the log with its reason. The verbs (`bench run`, `latency`, `soak`)
//! parse their arguments, build a session, call [`Session::run`] and print what it returns.
//!
//! ```text
//! Session::ring(scn, resolved, mp_options)      Session::in_process(scn, resolved)
//!     .in_dir(&run_dir).record("run.mcap")
//!     .live(LiveSpec::Serve { addr, wait }).load(specs).platform(spec).sample_resources(period)
//!     .run(|ran| Ok((summary, value)))  -> Result<RunReport<T>, SessionError>
//!     .run_scored(threshold_us)         -> Result<RunReport<Scored>, SessionError>
//! ```
//!
//! The summary ([`RunSummary`], the one struct a log's `/summary` is written and read with) is
//! computed once from what ran and what the watchers measured, then the sinks are closed with
//! it: [`Session::run_scored`] computes a run's standard one ([`scored`]: its metrics and, for a
//! ring, its timing, the attribution of its misses and its load), and [`Session::run`] takes the
//! caller's (`bench latency` and `bench soak` keep theirs).

mod attach;
pub mod live;
pub mod load;
pub mod orchestrator;
pub mod platform;
pub mod private_tmp;
pub mod resources;
mod run_dir;
mod scored;

pub use attach::{
    AttachError, Attachments, Closed, Plan, PlatformSpec, ThreadError, Watched, RECORDER_CAPACITY,
};
pub use live::{check_live_addr, LiveAttachError, LiveSpec};
pub use run_dir::{default_out_dir, RunDir, RunDirError, LOCK_FILE};
pub use scored::Scored;

use crate::load::LoadSpec;
use crate::orchestrator::{cpus_off_ring, run_multiprocess, MpError, MpOptions, MpOutcome};
use attach::SamplerSpec;
use qc_analysis::summary::RunSummary;
use qc_log::run_meta;
use qc_scenario::Scenario;
use qc_stages::divergence::Divergence;
use qc_stages::TickRecord;
use std::path::PathBuf;
use std::time::Duration;

/// What a session runs.
enum Workload {
    /// The stage processes over iceoryx2, under the scheduler.
    Ring(Box<MpOptions>),
    /// The four stages in this process.
    InProcess,
    /// Records made elsewhere (`bench replay`: stages re-run on a log's inputs), recorded as a
    /// run is.
    Replayed(Vec<TickRecord>),
}

/// A run being set up; [`Session::run`] runs it.
pub struct Session<'a> {
    scenario: &'a Scenario,
    resolved: &'a str,
    given: &'a str,
    mode: String,
    workload: Workload,
    dir: Option<&'a RunDir>,
    scenario_file: String,
    record: Option<String>,
    plan: Plan,
    sample_period: Option<Duration>,
    /// The log's `fixed_ticks`: a ring's `MpOptions::ticks`, or [`Session::fixed_ticks`].
    fixed_ticks: Option<u64>,
}

/// What ran: the ring's outcome or the in-process records.
#[derive(Debug)]
pub enum Outcome {
    Ring(MpOutcome),
    InProcess(Vec<TickRecord>),
}

impl Outcome {
    pub fn records(&self) -> &[TickRecord] {
        match self {
            Outcome::Ring(o) => &o.records,
            Outcome::InProcess(r) => r,
        }
    }

    /// The ring's outcome, taken (None in process).
    pub fn into_ring(self) -> Option<MpOutcome> {
        match self {
            Outcome::Ring(o) => Some(o),
            Outcome::InProcess(_) => None,
        }
    }

    /// The ring's outcome (None in process).
    pub fn ring(&self) -> Option<&MpOutcome> {
        match self {
            Outcome::Ring(o) => Some(o),
            Outcome::InProcess(_) => None,
        }
    }
}

/// What the summary is computed from: the run's outcome and what the watchers measured.
#[derive(Debug)]
pub struct Ran {
    pub outcome: Outcome,
    pub watched: Watched,
}

/// A run that completed, its log closed with its summary.
#[derive(Debug)]
pub struct RunReport<T> {
    pub ran: Ran,
    /// What the caller's summary function returned beside the summary.
    pub value: T,
    pub summary: RunSummary,
    pub closed: Closed,
}

/// Why a session failed. Whatever was attached has been closed with this reason.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// Before the first tick: the run folder or the scenario file in it.
    #[error(transparent)]
    Folder(#[from] RunDirError),
    /// Before the first tick: the run's names, a recording without a folder.
    #[error("{0}")]
    Start(String),
    /// An attachment that did not start (those started before it were aborted with its
    /// reason), a watcher that failed, or a sink that could not be closed.
    #[error(transparent)]
    Attach(#[from] AttachError),
    /// The ring failed (a stage, the watchdog, a signal, the protocol, the recorder).
    #[error(transparent)]
    Ring(MpError),
    /// The run went wrong after it started: in process, a non-finite or diverged value; the
    /// summary that could not be computed; a log not closed complete.
    #[error(transparent)]
    Failed(#[from] RunFailure),
}

/// What went wrong in a session's run after it started.
#[derive(Debug, thiserror::Error)]
pub enum RunFailure {
    /// In process: a value a stage rejected (not finite, diverged).
    #[error("{0}")]
    Diverged(#[from] Divergence),
    /// A tick could not be handed to the recorder.
    #[error(transparent)]
    Recorder(#[from] qc_log::LogError),
    /// The caller's `summarise` failed (its own error, e.g. records that do not score).
    #[error("{0}")]
    Summary(Box<dyn std::error::Error + Send + Sync>),
    /// The log was closed without every tick (the recorder's account of what is missing).
    #[error("{}: {source}", path.display())]
    Incomplete {
        path: PathBuf,
        source: qc_log::IncompleteLog,
    },
    /// The log holds another number of ticks than the run made.
    #[error("{}: the log holds {logged} ticks, the run {ran}", path.display())]
    TickCount {
        path: PathBuf,
        logged: u64,
        ran: u64,
    },
}

impl<'a> Session<'a> {
    /// A run of `scn` across the stage processes with the ring's settings `ring` (its sinks are
    /// the session's: `ring.sink` and `ring.live` are replaced).
    pub fn ring(scn: &'a Scenario, resolved: &'a str, ring: MpOptions) -> Self {
        Self::new(
            scn,
            resolved,
            Workload::Ring(Box::new(ring)),
            "multi-process",
        )
    }

    /// A run of `scn` in this process.
    pub fn in_process(scn: &'a Scenario, resolved: &'a str) -> Self {
        Self::new(scn, resolved, Workload::InProcess, "in-process")
    }

    /// The records of a replay of `scn` (its stages re-run on a log's inputs), recorded and
    /// closed as a run is: a failure after the recorder started closes the log with its reason.
    pub fn replayed(scn: &'a Scenario, resolved: &'a str, records: Vec<TickRecord>) -> Self {
        Self::new(scn, resolved, Workload::Replayed(records), "replay")
    }

    fn new(scn: &'a Scenario, resolved: &'a str, workload: Workload, mode: &str) -> Self {
        let fixed_ticks = match &workload {
            Workload::Ring(opts) => opts.ticks,
            Workload::InProcess | Workload::Replayed(_) => None,
        };
        Session {
            fixed_ticks,
            scenario: scn,
            resolved,
            given: resolved,
            mode: mode.to_string(),
            workload,
            dir: None,
            scenario_file: "scenario.resolved.toml".into(),
            record: None,
            plan: Plan::default(),
            sample_period: None,
        }
    }

    /// The scenario's text as the user gave it (the log's metadata; default: the resolved one).
    pub fn given(mut self, text: &'a str) -> Self {
        self.given = text;
        self
    }

    /// The run's mode, as the log's metadata states it.
    pub fn mode(mut self, mode: impl Into<String>) -> Self {
        self.mode = mode.into();
        self
    }

    /// The run holds exactly `n` ticks instead of its scenario's end (a replay of a log that is
    /// scored over the ticks it holds), as its log's metadata states.
    pub fn fixed_ticks(mut self, n: u64) -> Self {
        self.fixed_ticks = Some(n);
        self
    }

    /// The run's folder (default: a private temporary one when the ring needs a folder).
    pub fn in_dir(mut self, dir: &'a RunDir) -> Self {
        self.dir = Some(dir);
        self
    }

    /// The name of the resolved scenario's file in the run's folder (what the stages read).
    pub fn scenario_file(mut self, name: &str) -> Self {
        self.scenario_file = name.to_string();
        self
    }

    /// Record every tick to the file `name` of the run's folder (which must be given).
    pub fn record(mut self, name: &str) -> Self {
        self.record = Some(name.to_string());
        self
    }

    /// Serve the run live.
    pub fn live(mut self, spec: LiveSpec) -> Self {
        self.plan.live = Some(spec);
        self
    }

    /// Background load workers through the run.
    pub fn load(mut self, specs: Vec<LoadSpec>) -> Self {
        self.plan.load = specs;
        self
    }

    /// The platform thread beside the ring.
    pub fn platform(mut self, spec: PlatformSpec) -> Self {
        self.plan.platform = Some(spec);
        self
    }

    /// Sample the resources of the bench's processes every `period` (a ring only).
    pub fn sample_resources(mut self, period: Duration) -> Self {
        self.sample_period = Some(period);
        self
    }

    /// Runs the session with a run's standard summary ([`scored`]): its metrics and, across
    /// the stage processes, its timing, the attribution of its misses and ticks over
    /// `threshold_us` (deadline -> command at the plant), and its load.
    pub fn run_scored(self, threshold_us: u64) -> Result<RunReport<Scored>, SessionError> {
        let scn = self.scenario;
        let mode = self.mode.clone();
        let ring_cpus = match &self.workload {
            Workload::Ring(opts) => opts.cpus.clone(),
            Workload::InProcess | Workload::Replayed(_) => Vec::new(),
        };
        self.run(|ran| scored::summarise(ran, scn, &mode, threshold_us, &ring_cpus))
    }

    /// Runs the session: starts the attachments, runs the ticks, stops the watchers, computes
    /// the summary with `summarise` and closes the sinks with it. On any failure everything
    /// attached is closed with the reason, which is the error.
    pub fn run<T, E: Into<Box<dyn std::error::Error + Send + Sync>>>(
        self,
        summarise: impl FnOnce(&Ran) -> Result<(RunSummary, T), E>,
    ) -> Result<RunReport<T>, SessionError> {
        let Session {
            scenario: scn,
            resolved,
            given,
            mode,
            workload,
            dir,
            scenario_file,
            record,
            mut plan,
            sample_period,
            fixed_ticks,
        } = self;
        let temporary;
        let dir = match (dir, &workload) {
            (Some(d), _) => Some(d),
            (None, Workload::Ring(_)) => {
                temporary = RunDir::temporary("qcbench-run-")?;
                Some(&temporary)
            }
            (None, Workload::InProcess | Workload::Replayed(_)) => None,
        };
        if let Some(name) = &record {
            let d = dir.ok_or_else(|| {
                SessionError::Start(format!("internal: recording {name} without a run folder"))
            })?;
            plan.record = Some(d.path().join(name));
        }
        let mut meta = run_meta(scn, given, resolved, &mode);
        meta.fixed_ticks = fixed_ticks;
        let (att, outcome) = match workload {
            Workload::Ring(mut opts) => {
                let dir = dir.expect("a ring has a run folder");
                let scn_path = dir.write(&scenario_file, resolved)?;
                plan.off_ring = cpus_off_ring(&opts.cpus);
                if let Some(period) = sample_period {
                    plan.sampler = Some(sampler_for(&mut opts, period)?);
                }
                let mut att = Attachments::start(&plan, &meta)?;
                opts.sink = att.record_sink();
                opts.live = att.live_sink();
                let out = run_multiprocess(scn, &scn_path, &opts);
                drop(opts);
                match out {
                    Ok(o) => (att, Outcome::Ring(o)),
                    Err(e) => {
                        att.abort(&e.to_string());
                        return Err(SessionError::Ring(e));
                    }
                }
            }
            Workload::InProcess => {
                let mut att = Attachments::start(&plan, &meta)?;
                match run_in_process(scn, &att) {
                    Ok(records) => (att, Outcome::InProcess(records)),
                    Err(e) => {
                        att.abort(&e.to_string());
                        return Err(SessionError::Failed(e));
                    }
                }
            }
            Workload::Replayed(records) => {
                let mut att = Attachments::start(&plan, &meta)?;
                match record_all(scn, &records, &att) {
                    Ok(()) => (att, Outcome::InProcess(records)),
                    Err(e) => {
                        att.abort(&e.to_string());
                        return Err(SessionError::Failed(e));
                    }
                }
            }
        };
        finish(att, outcome, summarise)
    }
}

/// The ring's run id chosen here, so that the sampler knows the run's iceoryx2 names.
fn sampler_for(opts: &mut MpOptions, period: Duration) -> Result<SamplerSpec, SessionError> {
    let run_id = opts
        .run_id
        .get_or_insert_with(qc_runtime::names::RunNames::fresh_id)
        .clone();
    let names = qc_runtime::names::RunNames::new(&run_id)
        .map_err(|e| SessionError::Start(e.to_string()))?;
    Ok(SamplerSpec {
        period,
        prefix: names.prefix.clone(),
        root: names.root.clone(),
    })
}

/// The four stages in process, every tick sent to the recorder (when attached) as it goes.
/// A non-finite or diverged value ends the run: the error names it.
fn run_in_process(scn: &Scenario, att: &Attachments) -> Result<Vec<TickRecord>, RunFailure> {
    let tx = att.record_sink();
    let mut out = Vec::with_capacity(scn.max_ticks() as usize);
    let mut send_err = None;
    let ran = qc_scenario::run_with(scn, |r| {
        out.push(*r);
        if let (Some(tx), None) = (&tx, &send_err) {
            let t = r.k * scn.tau_ns();
            send_err = tx.send_tick(r, [t; 4]).err();
        }
    });
    ran?;
    match send_err {
        Some(e) => Err(e.into()),
        None => Ok(out),
    }
}

/// Sends every record to the recorder (when attached), log time t_k.
fn record_all(scn: &Scenario, records: &[TickRecord], att: &Attachments) -> Result<(), RunFailure> {
    let Some(tx) = att.record_sink() else {
        return Ok(());
    };
    for r in records {
        let t = r.k * scn.tau_ns();
        tx.send_tick(r, [t; 4])?;
    }
    Ok(())
}

/// After the ticks: stop the watchers, compute the summary, close the sinks with it, and check
/// that the log holds every tick.
fn finish<T, E: Into<Box<dyn std::error::Error + Send + Sync>>>(
    mut att: Attachments,
    outcome: Outcome,
    summarise: impl FnOnce(&Ran) -> Result<(RunSummary, T), E>,
) -> Result<RunReport<T>, SessionError> {
    let log_path: Option<PathBuf> = att.log_path().map(PathBuf::from);
    let watched = match att.stop_watchers() {
        Ok(w) => w,
        Err(e) => {
            att.abort(&e.to_string());
            return Err(SessionError::Attach(e));
        }
    };
    let ran = Ran { outcome, watched };
    let (summary, value) = match summarise(&ran) {
        Ok(s) => s,
        Err(e) => {
            let e = RunFailure::Summary(e.into());
            att.abort(&e.to_string());
            return Err(SessionError::Failed(e));
        }
    };
    let closed = att.finish(&summary.to_value())?;
    if let (Some(path), Some((_, st))) = (&log_path, &closed.log) {
        st.check_complete()
            .map_err(|source| RunFailure::Incomplete {
                path: path.clone(),
                source,
            })?;
        let ticks = ran.outcome.records().len() as u64;
        if st.ticks != ticks {
            return Err(RunFailure::TickCount {
                path: path.clone(),
                logged: st.ticks,
                ran: ticks,
            }
            .into());
        }
    }
    Ok(RunReport {
        ran,
        value,
        summary,
        closed,
    })
}
