//! qc-report: run reports, a Markdown file with the metrics table and SVG figures, and every
//! figure of the bench (the only crate that draws: [`figures`], with the `figures` feature).
//!
//! [`write_report`] writes `DIR/report.md` and, next to it,
//!
//! * `timeseries.svg`: sprung acceleration, suspension deflection, tyre deflection and actuator
//!   force over the active phase (t = 0 at the controller's switch-on), runs overlaid;
//! * `psd.svg`: the one-sided PSD of the sprung acceleration over the active phase and its
//!   Wk-weighted form |Wk|^2 S (log-log, 0.1-100 Hz), with |Wk|^2 in a panel below;
//! * `ds0.svg` (when a run had a d_s0 phase): the estimate d_s0(t) against the true value, P55 on
//!   a log axis, and the stop;
//! * `road_psd.svg` (when the road is a random road of a class): the road's spatial PSD measured
//!   from the plant's zr for both forms (`iso8608`, `thesis`), mean and 10-90 % over 20 seeds,
//!   against the ISO 8608 class lines;
//! * `latency.svg` (when latency data is given): histograms of the loop latency with log-scaled
//!   counts and p50 / p99 / p99.9 marked.
//!
//! The SVGs are drawn by plotters' SVG backend: text stays `<text>` elements, so no font or C
//! library is needed. Long series are reduced to the min and max of each pixel column (in their
//! order of occurrence), which keeps every peak while a figure stays well under 1 MB.
//!
//! [`metrics_table_md`] is the Markdown metrics table alone (the README generator reuses it).
//!
//! What a report shows is built in one place, `builder::build`, for both subjects of `bench report`:
//! a scenario (its run and its passive twin, both run in process now; [`scenario_report`]) and a
//! run's MCAP log (the logged run as recorded, its passive twin run in process now on the same
//! seed, and for a multi-process log the loop latency and the timing; [`log_report`]).
//!
//! The crate by concept: `write` (the report's files), [`tables`] (the Markdown tables),
//! `builder` (what a report of a scenario or a log shows), [`series`] and [`road_psd`] (the
//! data of the figures), and `figures` (one module per figure, and `figures::style`, the
//! plotting set-up every figure shares).

mod builder;
mod error;
#[cfg(feature = "figures")]
pub mod figures;
mod road_psd;
pub mod series;
pub mod study_data;
mod tables;
mod write;

pub use builder::{log_report, loop_latency_us, scenario_report, OwnedRun, Report};
pub use error::{ReportError, RunError};
pub use tables::{metrics_table_md, timing_table_md};
pub use write::{write_report, FIGURES_NOT_BUILT};

use qc_analysis::timing::TimingStats;
use qc_stages::score::RunMetrics;
use qc_stages::types::TickRecord;

#[cfg(test)]
mod tests;

/// One run to report.
pub struct ReportRun<'a> {
    /// Short name shown in legends and table headers, e.g. "passive", "osmc".
    pub label: String,
    /// Where the run comes from, one phrase (listed under the title), e.g. "recorded in
    /// `run.mcap` (multi-process, pace max)" or "the passive twin, run in process now".
    pub origin: String,
    /// The run's 1 kHz records (the whole run: d_s0 phase, if any, then the active phase).
    pub records: &'a [TickRecord],
    /// The run's metrics (`qc_stages::score::score` of `records`).
    pub metrics: &'a RunMetrics,
    /// The plant's true d_s0 (m), drawn as the reference line of the d_s0 figure.
    pub true_ds0: Option<f64>,
}

/// A signal fault's window (`[[faults]]`), shaded in the time-series figure: ticks `from..to`
/// (to exclusive) and its label in the legend (channel and kind, e.g. "meas.y2 stuck").
#[derive(Debug, Clone, PartialEq)]
pub struct FaultWindow {
    pub label: String,
    pub from: u64,
    pub to: u64,
}

impl FaultWindow {
    /// The windows of a scenario's signal faults, in `[[faults]]` order.
    pub fn of(scn: &qc_scenario::Scenario) -> Vec<FaultWindow> {
        scn.fault_plan()
            .faults
            .iter()
            .map(|f| FaultWindow {
                label: format!("{} {}", f.channel.name(), f.kind.name()),
                from: f.from,
                to: f.to,
            })
            .collect()
    }
}

/// The loop latency of one run (multi-process runs).
pub struct LatencyData<'a> {
    pub label: String,
    /// One value per tick, microseconds.
    pub loop_latency_us: &'a [f64],
}

/// A scenario's TOML text, shown collapsed under `caption`.
pub struct ScenarioText {
    pub caption: String,
    pub toml: String,
}

/// The timing section of a report.
#[derive(Clone)]
pub enum TimingSection {
    /// The runs have no timing; the text says why (e.g. "the log has no /timing channel").
    Absent(String),
    /// The timing statistics of a multi-process run; `source` says where they come from.
    Present {
        source: String,
        stats: Box<TimingStats>,
    },
}

/// Everything a report shows.
pub struct ReportInput<'a> {
    /// The Markdown heading.
    pub title: String,
    /// The title of the time-series figure (short: a figure is 1200 px wide).
    pub figure_title: String,
    /// The opening paragraph: what the report is (which runs, which seed).
    pub summary: String,
    /// The scenario's text (shown collapsed).
    pub scenario: Option<ScenarioText>,
    /// The runs; the first is the reference of the ratio columns (e.g. passive).
    pub runs: Vec<ReportRun<'a>>,
    pub latency: Vec<LatencyData<'a>>,
    pub timing: TimingSection,
    /// Free Markdown lines, listed at the end.
    pub notes: Vec<String>,
    /// Markdown placed after the summary, before the runs (e.g. the same scenario over seeds).
    pub preface: String,
    /// The road's measured PSD against ISO 8608, both forms (figure `road_psd.svg`).
    pub road_psd: Option<&'a road_psd::RoadPsd>,
    /// The signal faults' windows, shaded in the time series (none: no shading).
    pub faults: Vec<FaultWindow>,
}

/// A figure that was drawn: its file, what it shows (the list under the title) and its caption.
pub struct Figure {
    pub file: &'static str,
    pub what: &'static str,
    pub caption: String,
}

/// File names of the figures inside the report's folder.
pub const FIG_TIMESERIES: &str = "timeseries.svg";
pub const FIG_PSD: &str = "psd.svg";
pub const FIG_DS0: &str = "ds0.svg";
pub const FIG_LATENCY: &str = "latency.svg";
