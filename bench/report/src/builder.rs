//! What a report is about, one code path for both subjects of `bench report`: a scenario (its
//! run and its passive twin, both run in process now; [`scenario_report`]) and a run's MCAP log
//! (the logged run as recorded, its passive twin run in process now on the same seed, and for a
//! multi-process log the loop latency and the timing; [`log_report`]). [`build`] makes the
//! runs; [`scenario_document`] and [`log_document`] write the text around them.

use super::road_psd::RoadPsd;
use super::{FaultWindow, LatencyData, ReportInput, ReportRun, ScenarioText, TimingSection};
use crate::{ReportError, RunError};
use qc_analysis::log_analysis::logged_summary;
use qc_analysis::platform::LoggedStalls;
use qc_analysis::scenario_file::Loaded;
use qc_analysis::summary::RunSummary;
use qc_analysis::timing::TimingStats;
use qc_log::LoggedRun;
use qc_log::{TickTiming, DEFAULT_THRESHOLD_US};
use qc_scenario::run_in_process;
use qc_scenario::{ControllerKind, Scenario};
use qc_stages::score::RunMetrics;
use qc_stages::types::TickRecord;
use std::path::Path;

/// One run of a [`Report`], owned (see [`ReportRun`]).
pub struct OwnedRun {
    pub label: String,
    pub origin: String,
    pub records: Vec<TickRecord>,
    pub metrics: RunMetrics,
    pub true_ds0: Option<f64>,
}

/// A report's content, owned; [`Report::input`] lends it to [`write_report`].
pub struct Report {
    pub title: String,
    pub figure_title: String,
    pub summary: String,
    pub scenario: Option<ScenarioText>,
    pub runs: Vec<OwnedRun>,
    /// (label, loop latency per tick in µs).
    pub latency: Vec<(String, Vec<f64>)>,
    pub timing: TimingSection,
    pub notes: Vec<String>,
    pub preface: String,
    /// The road's measured PSD, both forms (a random road of a class only).
    pub road_psd: Option<RoadPsd>,
    /// The scenario's signal faults' windows (shaded in the time series).
    pub faults: Vec<FaultWindow>,
}

impl Report {
    pub fn input(&self) -> ReportInput<'_> {
        ReportInput {
            title: self.title.clone(),
            figure_title: self.figure_title.clone(),
            summary: self.summary.clone(),
            scenario: self.scenario.as_ref().map(|s| ScenarioText {
                caption: s.caption.clone(),
                toml: s.toml.clone(),
            }),
            runs: self
                .runs
                .iter()
                .map(|r| ReportRun {
                    label: r.label.clone(),
                    origin: r.origin.clone(),
                    records: &r.records,
                    metrics: &r.metrics,
                    true_ds0: r.true_ds0,
                })
                .collect(),
            latency: self
                .latency
                .iter()
                .map(|(label, v)| LatencyData {
                    label: label.clone(),
                    loop_latency_us: v,
                })
                .collect(),
            timing: self.timing.clone(),
            notes: self.notes.clone(),
            preface: self.preface.clone(),
            road_psd: self.road_psd.as_ref(),
            faults: self.faults.clone(),
        }
    }
}

/// The main run of a report.
enum Subject<'a> {
    /// A scenario file: its run is made in process now.
    Scenario {
        path: &'a Path,
        given: &'a str,
        sets: &'a [String],
    },
    /// A run's log: its run is shown as recorded.
    Log { path: &'a Path, run: Box<LoggedRun> },
}

/// What [`build`] knows of a logged subject besides the main run's records.
struct LogFacts<'a> {
    path: &'a Path,
    meta: qc_log::RunMeta,
    timing: Vec<TickTiming>,
    summary: Option<Box<RunSummary>>,
    warnings: Vec<String>,
    truncated: bool,
    /// Why the log is not a complete run (its run ended in an error, or it is truncated).
    incomplete: Option<String>,
}

/// What [`build`] knows of its subject besides the main run's records.
enum Facts<'a> {
    Scenario {
        path: &'a Path,
        given: &'a str,
        sets_text: String,
    },
    Log(LogFacts<'a>),
}

/// The report of a scenario (`bench report SCENARIO`): the scenario run in process and, when it
/// has a controller, its passive twin on the same seed.
pub fn scenario_report(path: &Path, loaded: &Loaded, sets: &[String]) -> Result<Report, RunError> {
    build(
        &loaded.scenario,
        Subject::Scenario {
            path,
            given: &loaded.given,
            sets,
        },
    )
}

/// The report of a run's log (`bench report RUN.mcap`): the logged run as recorded (records and,
/// when present, timing; a truncated log gives its readable prefix, with its warnings printed)
/// and, when the logged scenario has a controller, its passive twin run in process now on the
/// same seed. Errors name the file. The second value says why the log is not a complete run
/// (`log_analysis::incomplete_reason`: its run ended in an error, or the file is truncated), if so.
pub fn log_report(path: &Path) -> Result<(Report, Option<String>), ReportError> {
    let run = qc_analysis::log_analysis::read_log(path, true)?;
    let scn = qc_analysis::log_analysis::logged_scenario(&run, path, &[])?;
    let incomplete = qc_analysis::log_analysis::incomplete_reason(&run);
    let report = build(
        &scn,
        Subject::Log {
            path,
            run: Box::new(run),
        },
    )
    .map_err(ReportError::Run)?;
    Ok((report, incomplete))
}

/// The name of the controller that replaced the built-in one in a logged run (`[stages]
/// controller`: a program's or script's file name, an FMU's), if one did.
fn external_controller(scn: &Scenario) -> Option<String> {
    let c = scn.stages.controller.as_ref()?;
    let file_name = |p: &str| {
        Path::new(p)
            .file_name()
            .map_or_else(|| p.to_string(), |n| n.to_string_lossy().into_owned())
    };
    Some(match c.fmu() {
        Some(f) => file_name(&f.fmu),
        // `["python3", "ctrl.py", ...]`: the script names the controller better than python3.
        None => c
            .argv()
            .iter()
            .skip(1)
            .find(|a| !a.starts_with('-'))
            .or_else(|| c.argv().first())
            .map_or_else(|| "external".to_string(), |a| file_name(a)),
    })
}

/// The label of a scenario's controller ("passive", "osmc", "iosmc").
fn controller_label(scn: &Scenario) -> String {
    format!("{:?}", scn.controller.kind).to_lowercase()
}

/// The metrics of a run of `scn`; `partial`: the ticks an incomplete run's log holds (and its
/// twin cut to them), whose window may be shorter than the scenario's.
fn metrics_of(
    scn: &Scenario,
    records: &[TickRecord],
    partial: bool,
) -> Result<RunMetrics, RunError> {
    if partial {
        scn.score_partial(records)
    } else {
        scn.score(records)
    }
    .map_err(|source| RunError::Score {
        scenario: scn.name.clone(),
        source,
    })
}

/// The loop latency of each tick in µs (command received by the plant - plant sample
/// published; ticks where either is not known are skipped).
pub fn loop_latency_us(timing: &[TickTiming]) -> Vec<f64> {
    timing
        .iter()
        .filter_map(TickTiming::loop_latency_ns)
        .map(|ns| ns as f64 / 1000.0)
        .collect()
}

/// The timing statistics of a logged multi-process run, and where the missed-deadline count and
/// the wall time come from: the log's summary when it has them, else counted from the timing
/// (a tick whose command reached the plant after the next tick's deadline; the first release
/// to the last command).
pub(crate) fn logged_timing(
    timing: &[TickTiming],
    summary: Option<&RunSummary>,
    tau_ns: u64,
) -> (TimingStats, String) {
    let st = summary.and_then(|s| s.timing.as_ref());
    let logged_wall = st.map(|t| t.wall_s).filter(|w| w.is_finite() && *w >= 0.0);
    let (missed, missed_from) = match st {
        Some(t) => (t.missed_deadlines, "the log's summary"),
        None => (
            timing.iter().filter(|t| t.missed_deadline(tau_ns)).count() as u64,
            "counted from the timing (command received by the plant after the next tick's \
             deadline)",
        ),
    };
    let wall_ns = match logged_wall {
        Some(w) => (w * 1e9).round() as u64,
        None => {
            let first = timing.iter().map(|t| t.release_ns).find(|&v| v != 0);
            let last = timing.iter().rev().map(|t| t.cmd_recv_ns).find(|&v| v != 0);
            match (first, last) {
                (Some(a), Some(b)) => b.saturating_sub(a),
                _ => 0,
            }
        }
    };
    let stats = TimingStats::from_ticks(timing, missed, wall_ns, tau_ns);
    (stats, missed_from.to_string())
}

/// The main run of a report and what comes with it.
struct MainRun<'a> {
    records: Vec<TickRecord>,
    /// The passive twin's records (run now), when the scenario has a controller.
    twin_records: Option<Vec<TickRecord>>,
    origin: String,
    facts: Facts<'a>,
}

/// Runs (or takes from the log) the main run and runs the twin, if any, on the same seed.
fn main_run<'a>(
    scn: &Scenario,
    twin: Option<&Scenario>,
    subject: Subject<'a>,
) -> Result<MainRun<'a>, RunError> {
    let seed = scn.seed;
    match subject {
        Subject::Scenario { path, given, sets } => {
            let mut scns: Vec<&Scenario> = twin.into_iter().collect();
            scns.push(scn);
            let ran = qc_analysis::parallel::parallel_map(&scns, |s| run_in_process(s));
            let mut recs = ran
                .into_iter()
                .map(|r| {
                    r.map_err(|source| RunError::Diverged {
                        scenario: scn.name.clone(),
                        source,
                    })
                })
                .collect::<Result<Vec<_>, RunError>>()?;
            let records = recs.pop().unwrap_or_default();
            let sets_text = if sets.is_empty() {
                String::new()
            } else {
                format!(" with `--set {}`", sets.join(" --set "))
            };
            let origin = format!(
                "`{}`{sets_text}, run in process by `bench report` on seed {seed}",
                path.display()
            );
            Ok(MainRun {
                records,
                twin_records: recs.pop(),
                origin,
                facts: Facts::Scenario {
                    path,
                    given,
                    sets_text,
                },
            })
        }
        Subject::Log { path, run } => {
            let mut twin_recs = twin
                .map(run_in_process)
                .transpose()
                .map_err(RunError::TwinDiverged)?;
            let incomplete = qc_analysis::log_analysis::incomplete_reason(&run);
            if incomplete.is_some() {
                // Compare like with like: the twin over the logged prefix only.
                if let Some(r) = twin_recs.as_mut() {
                    r.truncate(run.records.len());
                }
            }
            let origin = format!(
                "recorded in `{}` ({}){}; metrics recomputed from the log, as `bench score` does",
                path.display(),
                run.meta.mode,
                match &incomplete {
                    Some(why) => format!(
                        "; an incomplete run ({why}): the metrics of its {} ticks",
                        run.records.len()
                    ),
                    None => String::new(),
                }
            );
            let summary = logged_summary(&run, path)
                .map_err(RunError::Summary)?
                .map(Box::new);
            let LoggedRun {
                meta,
                records,
                timing,
                warnings,
                truncated,
                ..
            } = *run;
            Ok(MainRun {
                records,
                twin_records: twin_recs,
                origin,
                facts: Facts::Log(LogFacts {
                    path,
                    meta,
                    timing,
                    summary,
                    warnings,
                    truncated,
                    incomplete,
                }),
            })
        }
    }
}

/// Everything a report shows, for either subject: the main run (run now, or as logged), its
/// passive twin (run now on the same seed) when the scenario has a controller, and the timing.
fn build(scn: &Scenario, subject: Subject) -> Result<Report, RunError> {
    // A logged run whose controller was a program or an FMU of its own (`[stages]`) ran that
    // controller, whatever `controller.kind` says (a Python controller's scenario may well
    // say "passive"): it is named, and compared with the passive twin.
    let external = match &subject {
        Subject::Log { run, .. } if run.meta.mode.starts_with("multi-process") => {
            external_controller(scn)
        }
        _ => None,
    };
    let label = external.clone().unwrap_or_else(|| controller_label(scn));
    let seed = scn.seed;
    let controlled = scn.controller.kind != ControllerKind::Passive || external.is_some();
    let twin = controlled.then(|| {
        let mut p = scn.clone();
        p.controller.kind = ControllerKind::Passive;
        p
    });
    let twin_origin = format!(
        "the passive twin: the same scenario with `controller.kind = \"passive\"`, run in \
         process by `bench report` on the same seed ({seed})"
    );
    let main = main_run(scn, twin.as_ref(), subject)?;
    // Scored as what the log holds: an incomplete run, and a ring run for a fixed tick count
    // (`bench soak --duration`), not for the scenario's duration.
    let partial = matches!(&main.facts, Facts::Log(f)
        if qc_analysis::log_analysis::scored_as_held(&f.meta, f.incomplete.is_some()));

    let mut runs = Vec::new();
    if let (Some(t), Some(r)) = (&twin, main.twin_records) {
        runs.push(OwnedRun {
            label: "passive".into(),
            origin: twin_origin,
            metrics: metrics_of(t, &r, partial)?,
            records: r,
            true_ds0: Some(t.plant.ds0()),
        });
    }
    let main_ticks = main.records.len();
    runs.push(OwnedRun {
        label: label.clone(),
        origin: main.origin,
        metrics: metrics_of(scn, &main.records, partial)?,
        records: main.records,
        true_ds0: Some(scn.plant.ds0()),
    });
    let doc = Document {
        scn,
        label,
        has_twin: twin.is_some(),
        runs,
    };
    let mut report = match main.facts {
        Facts::Scenario {
            path,
            given,
            sets_text,
        } => scenario_document(doc, path, given, &sets_text),
        Facts::Log(facts) => log_document(doc, facts, main_ticks),
    };
    report.road_psd = RoadPsd::of(scn, ROAD_PSD_SEEDS, ROAD_PSD_LENGTH_M);
    report.faults = FaultWindow::of(scn);
    Ok(report)
}

/// The road PSD figure's seeds and record length per seed (kilometres, so that its lowest
/// octave, 0.011-0.022 cycles/m, has some 20 periodogram bins per seed).
const ROAD_PSD_SEEDS: u64 = 20;
const ROAD_PSD_LENGTH_M: f64 = 2000.0;

/// The runs of a report and what its text says of them.
struct Document<'s> {
    scn: &'s Scenario,
    /// The main run's controller label.
    label: String,
    has_twin: bool,
    runs: Vec<OwnedRun>,
}

impl Document<'_> {
    /// The sentence that says what the figures compare.
    fn comparison(&self) -> String {
        if self.has_twin {
            format!(
                "The figures compare the passive car (blue) against the {} controller (orange) \
                 on the same road and seed.",
                self.label
            )
        } else {
            "The scenario has no controller (passive), so there is no twin: the figures show \
             the passive car alone."
                .to_string()
        }
    }
}

/// The report of a scenario run in process now.
fn scenario_document(doc: Document, path: &Path, given: &str, sets_text: &str) -> Report {
    let scn = doc.scn;
    let seed = scn.seed;
    let comparison = doc.comparison();
    Report {
        title: format!("{} (seed {seed}, in-process)", scn.name),
        figure_title: format!("{} (seed {seed})", scn.name),
        summary: format!(
            "Report of the scenario `{}` (`{}`{sets_text}) on seed {seed}: the {} run{} \
             made in process now by `bench report`. {comparison}",
            scn.name,
            path.display(),
            doc.label,
            if doc.has_twin {
                " and its passive twin,"
            } else {
                ","
            }
        ),
        scenario: Some(ScenarioText {
            caption: "Scenario (as given)".into(),
            toml: given.to_string(),
        }),
        runs: doc.runs,
        latency: Vec::new(),
        timing: TimingSection::Absent(
            "the runs were made in process; report the log of a multi-process `bench run` \
             (`bench report RUN.mcap`) for the loop latency and the timing"
                .into(),
        ),
        notes: vec![format!(
            "Generated by `bench report {}`{sets_text}.",
            path.display()
        )],
        preface: String::new(),
        road_psd: None,
        faults: Vec::new(),
    }
}

/// The report of a logged run.
fn log_document(doc: Document, f: LogFacts, main_ticks: usize) -> Report {
    let scn = doc.scn;
    let name = if f.meta.scenario_name.is_empty() {
        scn.name.clone()
    } else {
        f.meta.scenario_name.clone()
    };
    let notes = log_notes(&doc, &f, main_ticks);
    let (latency, timing) = log_timing(&doc, &f, main_ticks);
    let meta = &f.meta;
    Report {
        title: format!(
            "Run log {}: {name}, seed {}, {}",
            f.path.display(),
            meta.seed,
            meta.mode
        ),
        figure_title: format!("{name} (seed {}, logged)", meta.seed),
        summary: format!(
            "Report of the run recorded in `{}`: scenario `{name}`, seed {}, {}. The \
             logged {} run is shown as it was recorded (its metrics are recomputed \
             from the log: the same values as `bench score`){}. {}{}",
            f.path.display(),
            meta.seed,
            meta.mode,
            doc.label,
            if doc.has_twin {
                ", beside its passive twin, run in process now on the same seed from \
                 the logged scenario"
            } else {
                ""
            },
            doc.comparison(),
            if latency.is_empty() {
                " The log has no timing: no latency figure."
            } else {
                " The loop latency and the timing come from the log's /timing channel."
            }
        ),
        scenario: Some(ScenarioText {
            caption: "Scenario (as run: the log's resolved scenario)".into(),
            toml: meta.scenario_resolved.clone(),
        }),
        runs: doc.runs,
        latency,
        timing,
        notes,
        preface: String::new(),
        road_psd: None,
        faults: Vec::new(),
    }
}

/// The notes of a logged run's report: how it was made, the external stages, the truncation
/// and the log's warnings.
fn log_notes(doc: &Document, f: &LogFacts, main_ticks: usize) -> Vec<String> {
    let meta = &f.meta;
    let mut notes = vec![format!("Generated by `bench report {}`.", f.path.display())];
    if doc.has_twin {
        notes.push(format!(
            "The passive twin was run by bench {} from the log's resolved scenario; the \
             log was written by bench {}.",
            env!("CARGO_PKG_VERSION"),
            if meta.bench_version.is_empty() {
                "(unknown)"
            } else {
                &meta.bench_version
            }
        ));
        let s = &doc.scn.stages;
        let external: Vec<&str> = [
            ("plant", &s.plant),
            ("sensor", &s.sensor),
            ("estimator", &s.estimator),
            ("controller", &s.controller),
        ]
        .iter()
        .filter(|(_, v)| v.is_some())
        .map(|(n, _)| *n)
        .collect();
        if !external.is_empty() {
            notes.push(format!(
                "The logged run used external stages, executables or FMUs ({}); the \
                 passive twin uses the built-in stages.",
                external.join(", ")
            ));
        }
    }
    if let Some(why) = &f.incomplete {
        notes.push(format!(
            "Incomplete run ({why}): the metrics are of the {main_ticks} ticks the log holds{}.",
            if doc.has_twin {
                ", and the passive twin is cut to the same ticks, so that both runs cover the \
                 same stretch of road"
            } else {
                ""
            }
        ));
    }
    for w in &f.warnings {
        notes.push(format!("Log warning: {w}."));
    }
    notes
}

/// The loop latency and the timing section of a logged run's report.
fn log_timing(
    doc: &Document,
    f: &LogFacts,
    main_ticks: usize,
) -> (Vec<(String, Vec<f64>)>, TimingSection) {
    if f.timing.is_empty() {
        let why = if f.meta.mode.starts_with("multi-process") {
            "the log of this multi-process run holds no /timing message (lost with the \
             truncated end?), so there is no latency histogram"
        } else {
            "the log has no /timing channel (an in-process run), so there is no loop \
             latency histogram and no timing table"
        };
        return (Vec::new(), TimingSection::Absent(why.into()));
    }
    let (stats, missed_from) = logged_timing(&f.timing, f.summary.as_deref(), doc.scn.tau_ns());
    let lat = loop_latency_us(&f.timing);
    let source = format!(
        "From the log's /timing channel ({} of {main_ticks} ticks{}): CLOCK_MONOTONIC \
         times of one machine, as `bench run` printed them (hdrhistogram, 3 \
         significant digits). Missed deadlines: {missed_from}.",
        f.timing.len(),
        if f.truncated { ", truncated log" } else { "" }
    );
    // Per-miss attribution from /timing, with the platform thread's stalls when the run had
    // one (`bench soak` keeps them in the /summary), else the segment that grew; a miss is
    // counted as in `logged_timing`'s fallback.
    let tau = doc.scn.tau_ns();
    let missed: Vec<usize> = f
        .timing
        .iter()
        .enumerate()
        .filter(|(_, t)| t.missed_deadline(tau))
        .map(|(i, _)| i)
        .collect();
    let logged = f.summary.as_deref().and_then(|s| s.platform.as_ref());
    let (threshold_ns, stall_ns) = logged.map_or((DEFAULT_THRESHOLD_US * 1000, 0), |l| {
        (l.threshold_ns, l.stall_ns)
    });
    let stalls = logged.map(LoggedStalls::record);
    let att = qc_analysis::attribution::attribute(
        &f.timing,
        &missed,
        stalls.as_ref(),
        threshold_ns,
        stall_ns,
    );
    let how = match &logged {
        Some(l) => format!(
            "from /timing and the platform thread's wake-ups later than {} µs, kept in the \
             log's /summary",
            l.stall_ns / 1000
        ),
        None => "from /timing: the segment furthest above its median; `bench latency` and \
                 `bench soak` also test the platform thread"
            .to_string(),
    };
    let source = format!(
        "{source} Per cause ({how}): missed (command at the plant after the next deadline) {}; \
         ticks over {} µs (deadline -> command at the plant) {}.",
        att.summary(true),
        threshold_ns / 1000,
        att.summary(false)
    );
    (
        vec![(format!("{}, {}", doc.label, f.meta.mode), lat)],
        TimingSection::Present {
            source,
            stats: Box::new(stats),
        },
    )
}
