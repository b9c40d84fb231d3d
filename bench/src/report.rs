//! Run reports: a Markdown file with the metrics table and SVG figures (issue 5).
//!
//! [`write_report`] writes `DIR/report.md` and, next to it,
//!
//! * `timeseries.svg`: sprung acceleration, suspension deflection, tyre deflection and actuator
//!   force over the active phase (t = 0 at the controller's switch-on), runs overlaid;
//! * `psd.svg`: the one-sided PSD of the sprung acceleration over the active phase and its
//!   Wk-weighted form |Wk|^2 S (log-log, 0.1-100 Hz), with |Wk|^2 in a panel below;
//! * `ds0.svg` (when a run had a d_s0 phase): the estimate d_s0(t) against the true value, P55 on
//!   a log axis, and the stop;
//! * `latency.svg` (when latency data is given): histograms of the loop latency with log-scaled
//!   counts and p50 / p99 / p99.9 marked.
//!
//! The SVGs are drawn by plotters' SVG backend: text stays `<text>` elements, so no font or C
//! library is needed. Long series are reduced to the min and max of each pixel column (in their
//! order of occurrence), which keeps every peak while a figure stays well under 1 MB.
//!
//! [`metrics_table_md`] is the Markdown metrics table alone (the README generator reuses it).
//!
//! What a report shows is built in one place, [`build`], for both subjects of `bench report`:
//! a scenario (its run and its passive twin, both run in process now; [`scenario_report`]) and a
//! run's MCAP log (the logged run as recorded, its passive twin run in process now on the same
//! seed, and for a multi-process log the loop latency and the timing; [`log_report`]).

use crate::mcap_log::LoggedRun;
use crate::scenario_file::Loaded;
use crate::timing::TimingStats;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use qc_scenario::run_in_process;
use qc_scenario::{ControllerKind, Scenario};
use qc_stages::metrics::{one_sided_psd, wk_gain};
use qc_stages::score::{score, RunMetrics, FS_HZ};
use qc_stages::types::{Ds0Stop, TickRecord};
use qc_wire::TickTiming;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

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
}

/// File names of the figures inside the report's folder.
pub const FIG_TIMESERIES: &str = "timeseries.svg";
pub const FIG_PSD: &str = "psd.svg";
pub const FIG_DS0: &str = "ds0.svg";
pub const FIG_LATENCY: &str = "latency.svg";

/// Writes DIR/report.md and DIR/*.svg; returns the path of report.md. Errors name the path.
pub fn write_report(dir: &Path, input: &ReportInput) -> Result<PathBuf, String> {
    if input.runs.is_empty() {
        return Err(format!(
            "report {}: no runs to report (at least one run is needed)",
            dir.display()
        ));
    }
    if input.runs.iter().all(|r| r.records.is_empty()) {
        return Err(format!(
            "report {}: every run has no records (nothing to plot)",
            dir.display()
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;

    // The figures first: the text lists the ones that were drawn. (file, what, caption)
    let mut figures: Vec<(&'static str, &'static str, String)> = Vec::new();

    let series: Vec<RunSeries> = input.runs.iter().map(RunSeries::new).collect();
    let any_active = series.iter().any(|s| !s.t.is_empty());
    if any_active {
        write_svg(dir, FIG_TIMESERIES, (1200, 1400), |root| {
            draw_timeseries(root, &input.figure_title, &input.runs, &series)
        })?;
        figures.push((
            FIG_TIMESERIES,
            "sprung acceleration, suspension and tyre deflection and actuator force over time",
            "Sprung acceleration, suspension deflection, tyre deflection and actuator force over \
             the active phase (t = 0 at the controller's switch-on), runs overlaid. Each pixel \
             column shows the min and max of its samples, so peaks are kept."
                .to_string(),
        ));
        write_svg(dir, FIG_PSD, (1200, 1000), |root| {
            draw_psd(root, &input.runs, &series)
        })?;
        figures.push((
            FIG_PSD,
            "the PSD of the sprung acceleration with the Wk weighting",
            "One-sided PSD S(f) of the true sprung acceleration over the active phase (solid) and \
             the Wk-weighted PSD |Wk|² S (dashed), averaged in log-spaced bands (20 per decade); \
             below, the ISO 2631-1 weighting |Wk|². a_w is the metrics table's PSD value."
                .to_string(),
        ));
    }

    let phases: Vec<(usize, Ds0Phase)> = input
        .runs
        .iter()
        .enumerate()
        .filter_map(|(i, r)| Ds0Phase::of(r.records).map(|p| (i, p)))
        .collect();
    if !phases.is_empty() {
        write_svg(dir, FIG_DS0, (1200, 900), |root| {
            draw_ds0(root, &input.runs, &phases)
        })?;
        figures.push((
            FIG_DS0,
            "the d_s0 estimate with P55 and the stop",
            "The d_s0 phase: the EKF's estimate d_s0(t) against the true value (dashed), its \
             covariance P55 (log axis), and where the phase stopped (dotted line and ring)."
                .to_string(),
        ));
    }

    let lat: Vec<LatencyStats> = input
        .latency
        .iter()
        .filter_map(|l| LatencyStats::of(&l.label, l.loop_latency_us))
        .collect();
    if !lat.is_empty() {
        let h = 110 + 380 * lat.len() as u32;
        write_svg(dir, FIG_LATENCY, (1200, h), |root| draw_latency(root, &lat))?;
        figures.push((
            FIG_LATENCY,
            "the loop-latency histogram",
            "Loop latency per tick (plant sample published -> command received by the plant): \
             histogram with log-scaled counts, p50, p99 and p99.9 marked (the µs axis is \
             logarithmic when the tail is long)."
                .to_string(),
        ));
    }

    let mut md = String::new();
    let _ = writeln!(md, "# {}\n", input.title.trim());
    if !input.summary.trim().is_empty() {
        let _ = writeln!(md, "{}\n", input.summary.trim());
    }
    if !input.preface.trim().is_empty() {
        let _ = writeln!(md, "{}\n", input.preface.trim());
    }
    md.push_str("Runs:\n\n");
    for r in &input.runs {
        let _ = writeln!(
            md,
            "- **{}**: {} ({} ticks)",
            md_escape(&r.label),
            r.origin.trim(),
            r.records.len()
        );
    }
    md.push('\n');
    if figures.is_empty() {
        md.push_str("Figures: none (no run has an active phase, a d_s0 phase or latency).\n\n");
    } else {
        md.push_str("Figures:\n\n");
        for (i, (file, what, _)) in figures.iter().enumerate() {
            let _ = writeln!(md, "{}. [{file}]({file}): {what}", i + 1);
        }
        md.push('\n');
    }
    if let Some(sc) = &input.scenario {
        let fence = code_fence(&sc.toml);
        let _ = writeln!(
            md,
            "<details>\n<summary>{}</summary>\n\n{fence}toml\n{}\n{fence}\n\n</details>\n",
            md_escape(&sc.caption),
            sc.toml.trim_end()
        );
    }
    md.push_str("## Metrics\n\n");
    md.push_str(&metrics_table_md(&input.runs));
    md.push('\n');

    if !figures.is_empty() {
        md.push_str("## Figures\n\n");
        for (i, (file, _, cap)) in figures.iter().enumerate() {
            let _ = writeln!(md, "![{file}]({file})\n\n*Figure {}. {cap}*\n", i + 1);
        }
    }
    if !any_active {
        md.push_str("_No run has an active phase: no time-series or PSD figure._\n\n");
    }
    if !lat.is_empty() {
        md.push_str("## Loop latency\n\n");
        md.push_str("| run | ticks | p50 (µs) | p99 (µs) | p99.9 (µs) | max (µs) |\n");
        md.push_str("|---|--:|--:|--:|--:|--:|\n");
        for l in &lat {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} |",
                md_escape(&l.label),
                l.n,
                fmt_sig(l.p50, 4),
                fmt_sig(l.p99, 4),
                fmt_sig(l.p999, 4),
                fmt_sig(l.max, 4)
            );
        }
        md.push('\n');
    }
    md.push_str("## Timing\n\n");
    match &input.timing {
        TimingSection::Absent(why) => {
            let _ = writeln!(md, "_No timing: {}._\n", why.trim().trim_end_matches('.'));
        }
        TimingSection::Present { source, stats } => {
            let _ = writeln!(md, "{}\n", source.trim());
            md.push_str(&timing_table_md(stats));
            md.push('\n');
        }
    }
    if !input.notes.is_empty() {
        md.push_str("## Notes\n\n");
        for n in &input.notes {
            let _ = writeln!(md, "- {}", n.trim());
        }
        md.push('\n');
    }

    let path = dir.join("report.md");
    std::fs::write(&path, md).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    Ok(path)
}

/// Writes the loop-latency histogram figure alone (one panel per series, as in a report) to
/// `dir/file`; returns its path, or `None` when no series has a value.
pub fn write_latency_figure(
    dir: &Path,
    file: &str,
    data: &[LatencyData],
) -> Result<Option<PathBuf>, String> {
    let lat: Vec<LatencyStats> = data
        .iter()
        .filter_map(|l| LatencyStats::of(&l.label, l.loop_latency_us))
        .collect();
    if lat.is_empty() {
        return Ok(None);
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    let h = 110 + 380 * lat.len() as u32;
    write_svg(dir, file, (1200, h), |root| draw_latency(root, &lat))?;
    Ok(Some(dir.join(file)))
}

/// The Markdown timing table: every row of [`TimingStats::rows`] (loop, hops, stages, and the
/// release jitter of paced runs) as count and p50 / p90 / p99 / p99.9 / max in µs, then the
/// run's totals.
pub fn timing_table_md(s: &TimingStats) -> String {
    let mut out = String::new();
    out.push_str("| quantity | ticks | p50 (µs) | p90 (µs) | p99 (µs) | p99.9 (µs) | max (µs) |\n");
    out.push_str("|---|--:|--:|--:|--:|--:|--:|\n");
    for (label, p) in s.rows() {
        let label = md_escape(&label.replace("->", "→"));
        if p.count == 0 {
            let _ = writeln!(out, "| {label} | 0 | — | — | — | — | — |");
        } else {
            let _ = writeln!(
                out,
                "| {label} | {} | {} | {} | {} | {} | {} |",
                p.count,
                fmt_sig(p.p50, 4),
                fmt_sig(p.p90, 4),
                fmt_sig(p.p99, 4),
                fmt_sig(p.p999, 4),
                fmt_sig(p.max, 4)
            );
        }
    }
    let _ = writeln!(
        out,
        "\n{} ticks, wall time {} s, {} ticks/s, real-time factor {}, missed deadlines: {}{}.",
        s.ticks,
        fmt_sig(s.wall_s, 4),
        fmt_sig(s.ticks_per_s, 4),
        fmt_sig(s.realtime_factor, 3),
        s.missed_deadlines,
        if s.paced {
            ""
        } else {
            " (not paced: `--pace max` has no deadlines, so no release jitter)"
        }
    );
    out
}

/// The Markdown metrics table: one row per metric, the runs side by side, then the ratio of each
/// run to the first (for the metrics where a ratio means something).
pub fn metrics_table_md(runs: &[ReportRun]) -> String {
    if runs.is_empty() {
        return "_No runs._\n".to_string();
    }
    let mut out = String::new();
    out.push_str("| metric | unit |");
    for r in runs {
        let _ = write!(out, " {} |", md_escape(&r.label));
    }
    for r in &runs[1..] {
        let _ = write!(
            out,
            " {} / {} |",
            md_escape(&r.label),
            md_escape(&runs[0].label)
        );
    }
    out.push_str("\n|---|---|");
    for _ in 0..(2 * runs.len() - 1) {
        out.push_str("--:|");
    }
    out.push('\n');

    for row in metric_rows() {
        let cells: Vec<Cell> = runs.iter().map(|r| (row.get)(r.metrics)).collect();
        if cells.iter().all(|c| matches!(c, Cell::None)) {
            continue;
        }
        let _ = write!(out, "| {} | {} |", row.name, row.unit);
        for c in &cells {
            let _ = write!(out, " {} |", c.text());
        }
        for c in &cells[1..] {
            let ratio = match (row.ratio, &cells[0], c) {
                (true, Cell::Num(a), Cell::Num(b))
                    if a.is_finite() && b.is_finite() && *a != 0.0 =>
                {
                    format!("{:.3}", b / a)
                }
                _ => "—".to_string(),
            };
            let _ = write!(out, " {ratio} |");
        }
        out.push('\n');
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The metrics table

enum Cell {
    Num(f64),
    Int(u64),
    Text(String),
    None,
}

impl Cell {
    fn text(&self) -> String {
        match self {
            Cell::Num(v) => fmt_sig(*v, 4),
            Cell::Int(v) => v.to_string(),
            Cell::Text(s) => md_escape(s),
            Cell::None => "—".to_string(),
        }
    }
}

struct MetricRow {
    name: &'static str,
    unit: &'static str,
    ratio: bool,
    get: fn(&RunMetrics) -> Cell,
}

fn metric_rows() -> Vec<MetricRow> {
    fn row(
        name: &'static str,
        unit: &'static str,
        ratio: bool,
        get: fn(&RunMetrics) -> Cell,
    ) -> MetricRow {
        MetricRow {
            name,
            unit,
            ratio,
            get,
        }
    }
    vec![
        row("a_w, Wk-weighted RMS (PSD)", "m/s²", true, |m| {
            Cell::Num(m.accel_iso_rms_psd)
        }),
        row("a_w, Wk-weighted RMS (time filter)", "m/s²", true, |m| {
            Cell::Num(m.accel_iso_rms_time)
        }),
        row("sprung acceleration RMS", "m/s²", true, |m| {
            Cell::Num(m.accel_rms)
        }),
        row("comfort class", "", false, |m| {
            Cell::Text(m.comfort.clone())
        }),
        row("suspension deflection RMS", "mm", true, |m| {
            Cell::Num(m.susp_defl_rms_mm)
        }),
        row("suspension deflection max", "mm", true, |m| {
            Cell::Num(m.susp_defl_max_mm)
        }),
        row("tyre deflection RMS", "mm", true, |m| {
            Cell::Num(m.tyre_defl_rms_mm)
        }),
        row("tyre deflection max", "mm", true, |m| {
            Cell::Num(m.tyre_defl_max_mm)
        }),
        row("actuator force RMS", "N", true, |m| {
            Cell::Num(m.force_rms_n)
        }),
        row("saturated ticks", "%", true, |m| {
            Cell::Num(m.saturation_fraction * 100.0)
        }),
        row("max \\|E x̂\\|", "", true, |m| Cell::Num(m.ex_abs_max)),
        row("active ticks", "", false, |m| Cell::Int(m.active_ticks)),
        row("switch-on time", "s", false, |m| {
            Cell::Num(m.active_start_tick as f64 / FS_HZ)
        }),
        row("d_s0 used by the controller", "mm", false, |m| {
            Cell::Num(m.ds0_used * 1000.0)
        }),
        row("d_s0 estimate", "mm", false, |m| {
            m.ds0_estimate
                .map(|v| Cell::Num(v * 1000.0))
                .unwrap_or(Cell::None)
        }),
        row("d_s0 error", "%", false, |m| {
            m.ds0_error_pct.map(Cell::Num).unwrap_or(Cell::None)
        }),
        row("d_s0 phase length", "s", false, |m| {
            m.ds0_stop_time_s.map(Cell::Num).unwrap_or(Cell::None)
        }),
        row("d_s0 stop", "", false, |m| {
            m.ds0_stop.clone().map(Cell::Text).unwrap_or(Cell::None)
        }),
    ]
}

/// `v` with `sig` significant digits (scientific notation for very large or small values).
pub(crate) fn fmt_sig(v: f64, sig: usize) -> String {
    if !v.is_finite() {
        return "n/a".to_string();
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{:.*e}", sig.saturating_sub(1), v);
    }
    let dec = (sig as i32 - 1 - mag).max(0) as usize;
    format!("{v:.dec$}")
}

/// A Markdown table cell's text: pipes escaped, line breaks flattened.
pub(crate) fn md_escape(s: &str) -> String {
    s.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// A backtick fence longer than any run of backticks in `text`.
fn code_fence(text: &str) -> String {
    let mut longest = 0;
    let mut cur = 0;
    for c in text.chars() {
        if c == '`' {
            cur += 1;
            longest = longest.max(cur);
        } else {
            cur = 0;
        }
    }
    "`".repeat((longest + 1).max(3))
}

// ---------------------------------------------------------------------------------------------
// Drawing helpers

pub(crate) type DrawResult = Result<(), Box<dyn std::error::Error>>;
pub(crate) type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

pub(crate) const FONT: &str = "sans-serif";
pub(crate) const TITLE_SIZE: u32 = 26;
pub(crate) const CAPTION_SIZE: u32 = 20;
pub(crate) const LABEL_SIZE: u32 = 15;
pub(crate) const DESC_SIZE: u32 = 17;

/// Run colours (a colour-blind-friendly set); the first run is the reference.
const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(230, 97, 0),    // orange
    RGBColor(0, 158, 115),   // green
    RGBColor(204, 121, 167), // purple
    RGBColor(86, 180, 233),  // sky
    RGBColor(120, 94, 60),   // brown
];

pub(crate) fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Draws a figure into a string and writes it to DIR/NAME.
pub(crate) fn write_svg(
    dir: &Path,
    name: &str,
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> DrawResult,
) -> Result<PathBuf, String> {
    let path = dir.join(name);
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        draw(&root)
            .and_then(|_| root.present().map_err(|e| e.into()))
            .map_err(|e| format!("{}: cannot draw the figure: {e}", path.display()))?;
    }
    std::fs::write(&path, buf).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    Ok(path)
}

/// Reduces `(x, y)` points (x ascending) to at most two per column of `columns` equal columns
/// over `[x0, x1]`: the min and the max of the column, in their order of occurrence. Non-finite
/// points are dropped.
fn minmax_downsample(pts: &[(f64, f64)], x0: f64, x1: f64, columns: usize) -> Vec<(f64, f64)> {
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    if pts.len() <= 2 * columns
        || columns == 0
        || x1.partial_cmp(&x0) != Some(std::cmp::Ordering::Greater)
    {
        return pts.iter().filter(finite).copied().collect();
    }
    let scale = columns as f64 / (x1 - x0);
    let col_of = |x: f64| (((x - x0) * scale).floor().max(0.0) as usize).min(columns - 1);
    let mut out = Vec::with_capacity(2 * columns + 2);
    let mut cur: Option<(usize, usize, usize)> = None; // (column, index of min, index of max)
    let flush = |out: &mut Vec<(f64, f64)>, c: (usize, usize, usize)| {
        let (_, a, b) = c;
        let (first, second) = if a <= b { (a, b) } else { (b, a) };
        out.push(pts[first]);
        if second != first {
            out.push(pts[second]);
        }
    };
    for (i, p) in pts.iter().enumerate() {
        if !finite(&p) {
            continue;
        }
        let col = col_of(p.0);
        match cur {
            Some((c, lo, hi)) if c == col => {
                let lo = if p.1 < pts[lo].1 { i } else { lo };
                let hi = if p.1 > pts[hi].1 { i } else { hi };
                cur = Some((c, lo, hi));
            }
            Some(c) => {
                flush(&mut out, c);
                cur = Some((col, i, i));
            }
            None => cur = Some((col, i, i)),
        }
    }
    if let Some(c) = cur {
        flush(&mut out, c);
    }
    out
}

/// Min and max of the finite values, padded by `pad` of the span (or made non-empty).
pub(crate) fn lin_range(values: impl IntoIterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if lo > hi {
        // No finite value.
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * hi.abs().max(lo.abs()).max(1e-300) {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        return (lo - d, hi + d);
    }
    (lo - pad * span, hi + pad * span)
}

/// Min and max of the finite positive values, widened by the factor `pad` on each side; at most
/// `max_decades` decades below the max.
pub(crate) fn log_range(
    values: impl IntoIterator<Item = f64>,
    pad: f64,
    max_decades: f64,
) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in values {
        if v.is_finite() && v > 0.0 {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if hi <= 0.0 {
        return (0.1, 10.0);
    }
    lo = lo.max(hi * 10f64.powf(-max_decades));
    if hi / lo < 10.0 {
        // Keep at least one decade so that the log axis has labelled ticks.
        let mid = (hi * lo).sqrt();
        lo = lo.min(mid / 10f64.sqrt());
        hi = hi.max(mid * 10f64.sqrt());
    }
    (lo / pad, hi * pad)
}

/// A linear-axis tick label: at most 6 decimals, trailing zeros dropped ("2000", "0.5").
pub(crate) fn fmt_lin_tick(v: f64) -> String {
    if !v.is_finite() {
        return String::new();
    }
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// A log-axis tick label: plain decimals from 0.001 to 9999, else `1e-5` style.
pub(crate) fn fmt_log_tick(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return String::new();
    }
    if (1e-3..1e4).contains(&v) {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        return s.to_string();
    }
    let s = format!("{v:.0e}");
    s.replace("e-0", "e-").replace("e0", "e")
}

pub(crate) fn legend_line(
    c: RGBColor,
    width: u32,
) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(width))
}

pub(crate) fn legend_dashed(
    c: RGBColor,
    width: u32,
) -> impl Fn((i32, i32)) -> DashedPathElement<std::vec::IntoIter<(i32, i32)>, i32> {
    move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 24, y)], 5, 3, c.stroke_width(width))
}

pub(crate) fn draw_legend<'a, 'b: 'a, X, Y>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, Cartesian2d<X, Y>>,
    pos: SeriesLabelPosition,
) -> DrawResult
where
    X: Ranged,
    Y: Ranged,
{
    chart
        .configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .label_font((FONT, LABEL_SIZE))
        .margin(8)
        .draw()?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Figure 1: time series

/// A run's active phase as columns (time from switch-on in s; accelerations, mm and N).
struct RunSeries {
    t: Vec<f64>,
    acc_s: Vec<f64>,
    x2_mm: Vec<f64>,
    x1_mm: Vec<f64>,
    fa: Vec<f64>,
}

impl RunSeries {
    fn new(run: &ReportRun) -> Self {
        let recs = run.records;
        let start = recs
            .iter()
            .position(|r| r.cmd.active != 0)
            .unwrap_or(recs.len());
        let active = &recs[start..];
        let k0 = active.first().map(|r| r.k).unwrap_or(0);
        RunSeries {
            t: active
                .iter()
                .map(|r| (r.k as f64 - k0 as f64) / FS_HZ)
                .collect(),
            acc_s: active.iter().map(|r| r.plant.acc_s).collect(),
            x2_mm: active.iter().map(|r| r.plant.x2 * 1000.0).collect(),
            x1_mm: active.iter().map(|r| r.plant.x1 * 1000.0).collect(),
            fa: active.iter().map(|r| r.cmd.fa).collect(),
        }
    }
}

fn draw_timeseries(
    root: &Area,
    title: &str,
    runs: &[ReportRun],
    series: &[RunSeries],
) -> DrawResult {
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!("{title}: active phase"),
        (FONT, TITLE_SIZE).into_font().style(FontStyle::Bold),
    )?;
    let panels = root.split_evenly((4, 1));
    let t_end = series
        .iter()
        .filter_map(|s| s.t.last().copied())
        .fold(0.0f64, f64::max)
        .max(0.0)
        + 1.0 / FS_HZ; // the active phase covers [0, N tau)
    type Pick = fn(&RunSeries) -> &[f64];
    let specs: [(&str, &str, Pick); 4] = [
        ("Sprung acceleration", "acceleration (m/s²)", |s| &s.acc_s),
        ("Suspension deflection zu - zs", "deflection (mm)", |s| {
            &s.x2_mm
        }),
        ("Tyre deflection zr - zu", "deflection (mm)", |s| &s.x1_mm),
        ("Actuator force (after saturation)", "force (N)", |s| &s.fa),
    ];
    for (p, (panel, (name, ydesc, pick))) in panels.iter().zip(specs.iter()).enumerate() {
        let (mut y0, mut y1) = lin_range(series.iter().flat_map(|s| pick(s).iter().copied()), 0.06);
        if p == 0 {
            // Head room for the legend.
            y1 += 0.35 * (y1 - y0);
        }
        if y0 == y1 {
            y0 -= 1.0;
            y1 += 1.0;
        }
        let mut chart = ChartBuilder::on(panel)
            .margin_left(10)
            .margin_right(25)
            .margin_top(6)
            .margin_bottom(4)
            .caption(*name, (FONT, CAPTION_SIZE))
            .x_label_area_size(if p == 3 { 48 } else { 28 })
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..t_end, y0..y1)?;
        let xdesc = if p == 3 {
            "time since the controller's switch-on (s)"
        } else {
            ""
        };
        chart
            .configure_mesh()
            .x_desc(xdesc)
            .y_desc(*ydesc)
            .x_label_formatter(&|v| fmt_lin_tick(*v))
            .y_label_formatter(&|v| fmt_lin_tick(*v))
            .label_style((FONT, LABEL_SIZE))
            .axis_desc_style((FONT, DESC_SIZE))
            .light_line_style(BLACK.mix(0.05))
            .bold_line_style(BLACK.mix(0.15))
            .draw()?;
        for (i, (s, run)) in series.iter().zip(runs).enumerate() {
            if s.t.is_empty() {
                continue;
            }
            let pts: Vec<(f64, f64)> = s.t.iter().copied().zip(pick(s).iter().copied()).collect();
            let pts = minmax_downsample(&pts, 0.0, t_end, 1100);
            let c = color(i);
            let anno = chart.draw_series(LineSeries::new(pts, c.mix(0.9).stroke_width(1)))?;
            if p == 0 {
                anno.label(run.label.clone()).legend(legend_line(c, 3));
            }
        }
        if p == 0 {
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Figure 2: PSD with the Wk weighting

pub(crate) const PSD_F_LO: f64 = 0.1;
pub(crate) const PSD_F_HI: f64 = 100.0;
const PSD_BANDS_PER_DECADE: f64 = 20.0;

/// `(f, S, |Wk|^2 S)` band-averaged over log-spaced bands between 0.1 and 100 Hz.
pub(crate) fn psd_bands(x: &[f64]) -> Vec<(f64, f64, f64)> {
    let (freqs, psd) = one_sided_psd(x, FS_HZ);
    let nb = ((PSD_F_HI / PSD_F_LO).log10() * PSD_BANDS_PER_DECADE).round() as usize;
    let mut acc = vec![(0.0f64, 0.0f64, 0.0f64, 0usize); nb];
    for (&f, &s) in freqs.iter().zip(&psd) {
        if !(PSD_F_LO..PSD_F_HI).contains(&f) || !s.is_finite() {
            continue;
        }
        let b = (((f / PSD_F_LO).log10() * PSD_BANDS_PER_DECADE).floor() as usize).min(nb - 1);
        let w2 = wk_gain(f).powi(2);
        let a = &mut acc[b];
        a.0 += f;
        a.1 += s;
        a.2 += w2 * s;
        a.3 += 1;
    }
    acc.into_iter()
        .filter(|a| a.3 > 0)
        .map(|(f, s, ws, n)| (f / n as f64, s / n as f64, ws / n as f64))
        .collect()
}

fn draw_psd(root: &Area, runs: &[ReportRun], series: &[RunSeries]) -> DrawResult {
    root.fill(&WHITE)?;
    let root = root.titled(
        "Sprung acceleration PSD and the ISO 2631-1 Wk weighting",
        (FONT, TITLE_SIZE).into_font().style(FontStyle::Bold),
    )?;
    let h = root.dim_in_pixel().1;
    let (upper, lower) = root.split_vertically((h as f64 * 0.68) as i32);
    let bands: Vec<Vec<(f64, f64, f64)>> = series.iter().map(|s| psd_bands(&s.acc_s)).collect();
    let (y0, y1) = log_range(bands.iter().flatten().flat_map(|b| [b.1, b.2]), 2.0, 8.0);
    let mut chart = ChartBuilder::on(&upper)
        .margin_left(10)
        .margin_right(25)
        .margin_top(6)
        .caption(
            "One-sided PSD S(f) (solid) and weighted |Wk|² S (dashed), active phase",
            (FONT, CAPTION_SIZE),
        )
        .x_label_area_size(48)
        .y_label_area_size(90)
        .build_cartesian_2d(
            (PSD_F_LO * 0.98..PSD_F_HI * 1.02).log_scale(),
            (y0..y1).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc("frequency (Hz)")
        .y_desc("PSD ((m/s²)²/Hz)")
        .x_label_formatter(&|v| fmt_log_tick(*v))
        .y_label_formatter(&|v| fmt_log_tick(*v))
        .label_style((FONT, LABEL_SIZE))
        .axis_desc_style((FONT, DESC_SIZE))
        .light_line_style(BLACK.mix(0.05))
        .bold_line_style(BLACK.mix(0.15))
        .draw()?;
    for (i, (b, run)) in bands.iter().zip(runs).enumerate() {
        if b.is_empty() {
            continue;
        }
        let c = color(i);
        chart
            .draw_series(LineSeries::new(
                b.iter().filter(|p| p.1 > 0.0).map(|p| (p.0, p.1)),
                c.stroke_width(2),
            ))?
            .label(format!("{}: S", run.label))
            .legend(legend_line(c, 2));
        chart
            .draw_series(DashedLineSeries::new(
                b.iter().filter(|p| p.2 > 0.0).map(|p| (p.0, p.2)),
                7,
                4,
                c.stroke_width(2),
            ))?
            .label(format!(
                "{}: |Wk|² S  (a_w = {} m/s²)",
                run.label,
                fmt_sig(run.metrics.accel_iso_rms_psd, 3)
            ))
            .legend(legend_dashed(c, 2));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;

    let wk: Vec<(f64, f64)> = (0..=300)
        .map(|i| {
            let f = PSD_F_LO * 10f64.powf(i as f64 / 100.0);
            (f, wk_gain(f).powi(2))
        })
        .collect();
    let (w0, w1) = log_range(wk.iter().map(|p| p.1), 1.6, 6.0);
    let mut chart = ChartBuilder::on(&lower)
        .margin_left(10)
        .margin_right(25)
        .margin_bottom(6)
        .caption("ISO 2631-1 weighting |Wk(f)|²", (FONT, CAPTION_SIZE))
        .x_label_area_size(48)
        .y_label_area_size(90)
        .build_cartesian_2d(
            (PSD_F_LO * 0.98..PSD_F_HI * 1.02).log_scale(),
            (w0..w1).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc("frequency (Hz)")
        .y_desc("|Wk|² (-)")
        .x_label_formatter(&|v| fmt_log_tick(*v))
        .y_label_formatter(&|v| fmt_log_tick(*v))
        .label_style((FONT, LABEL_SIZE))
        .axis_desc_style((FONT, DESC_SIZE))
        .light_line_style(BLACK.mix(0.05))
        .bold_line_style(BLACK.mix(0.15))
        .draw()?;
    chart.draw_series(LineSeries::new(wk, BLACK.stroke_width(2)))?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Figure 3: the d_s0 phase

/// A run's d_s0 phase: the ticks before the switch-on whose `est.stop` is a phase value.
struct Ds0Phase {
    /// Time since the run's first tick, s.
    t: Vec<f64>,
    ds0_mm: Vec<f64>,
    p55: Vec<f64>,
    /// (time of the end of the phase (its length, s), estimate there (mm), P55 there, how).
    stop: Option<(f64, f64, f64, Ds0Stop)>,
}

impl Ds0Phase {
    fn of(records: &[TickRecord]) -> Option<Ds0Phase> {
        let k0 = records.first()?.k;
        let mut ph = Ds0Phase {
            t: Vec::new(),
            ds0_mm: Vec::new(),
            p55: Vec::new(),
            stop: None,
        };
        for r in records.iter().take_while(|r| r.cmd.active == 0) {
            let how = match Ds0Stop::from_u32(r.est.stop) {
                Some(Ds0Stop::Fixed) | None => continue,
                Some(h) => h,
            };
            let t = (r.k - k0) as f64 / FS_HZ;
            ph.t.push(t);
            ph.ds0_mm.push(r.est.ds0 * 1000.0);
            ph.p55.push(r.est.p55);
            if how != Ds0Stop::Running && ph.stop.is_none() {
                ph.stop = Some((t + 1.0 / FS_HZ, r.est.ds0 * 1000.0, r.est.p55, how));
            }
        }
        (!ph.t.is_empty()).then_some(ph)
    }
}

fn draw_ds0(root: &Area, runs: &[ReportRun], phases: &[(usize, Ds0Phase)]) -> DrawResult {
    root.fill(&WHITE)?;
    let root = root.titled(
        "The d_s0 estimation phase",
        (FONT, TITLE_SIZE).into_font().style(FontStyle::Bold),
    )?;
    let (upper, lower) = root.split_vertically((root.dim_in_pixel().1 as f64 * 0.55) as i32);
    let t_end = phases
        .iter()
        .filter_map(|(_, p)| p.t.last().copied())
        .fold(0.0f64, f64::max)
        .max(1e-2)
        * 1.02;

    // Upper panel: the estimate and the true value.
    let truths: Vec<f64> = phases
        .iter()
        .filter_map(|(i, _)| runs[*i].true_ds0.map(|v| v * 1000.0))
        .collect();
    let (y0, y1) = lin_range(
        phases
            .iter()
            .flat_map(|(_, p)| p.ds0_mm.iter().copied())
            .chain(truths.iter().copied()),
        0.08,
    );
    let y1 = y1 + 0.25 * (y1 - y0); // legend head room
    let mut chart = ChartBuilder::on(&upper)
        .margin_left(10)
        .margin_right(25)
        .margin_top(6)
        .caption(
            "Estimate d_s0(t) of the static deflection",
            (FONT, CAPTION_SIZE),
        )
        .x_label_area_size(48)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..t_end, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("time since the start of the run (s)")
        .y_desc("d_s0 (mm)")
        .x_label_formatter(&|v| fmt_lin_tick(*v))
        .y_label_formatter(&|v| fmt_lin_tick(*v))
        .label_style((FONT, LABEL_SIZE))
        .axis_desc_style((FONT, DESC_SIZE))
        .light_line_style(BLACK.mix(0.05))
        .bold_line_style(BLACK.mix(0.15))
        .draw()?;
    for (i, p) in phases {
        let c = color(*i);
        let run = &runs[*i];
        let pts: Vec<(f64, f64)> = p.t.iter().copied().zip(p.ds0_mm.iter().copied()).collect();
        chart
            .draw_series(LineSeries::new(
                minmax_downsample(&pts, 0.0, t_end, 1100),
                c.stroke_width(2),
            ))?
            .label(format!("{}: estimate", run.label))
            .legend(legend_line(c, 2));
        if let Some(tv) = run.true_ds0 {
            let tv = tv * 1000.0;
            chart
                .draw_series(DashedLineSeries::new(
                    [(0.0, tv), (t_end, tv)],
                    9,
                    5,
                    BLACK.mix(0.75).stroke_width(2),
                ))?
                .label(format!("{}: true d_s0 = {} mm", run.label, fmt_sig(tv, 5)))
                .legend(legend_dashed(BLACK, 2));
        }
        if let Some((ts, vs, _, how)) = p.stop {
            chart.draw_series(DashedLineSeries::new(
                [(ts, y0), (ts, y1)],
                3,
                4,
                c.stroke_width(2),
            ))?;
            chart
                .draw_series(std::iter::once(Circle::new((ts, vs), 6, c.stroke_width(2))))?
                .label(format!(
                    "{}: stop ({}) at {} s, d_s0 = {} mm",
                    run.label,
                    how.as_str(),
                    fmt_sig(ts, 4),
                    fmt_sig(vs, 5)
                ))
                .legend(move |(x, y)| Circle::new((x + 12, y), 5, c.stroke_width(2)));
        }
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;

    // Lower panel: P55.
    let (p0, p1) = log_range(
        phases.iter().flat_map(|(_, p)| p.p55.iter().copied()),
        1.5,
        14.0,
    );
    let mut chart = ChartBuilder::on(&lower)
        .margin_left(10)
        .margin_right(25)
        .margin_bottom(6)
        .caption("Covariance P55 of the d_s0 state", (FONT, CAPTION_SIZE))
        .x_label_area_size(48)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..t_end, (p0..p1).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("time since the start of the run (s)")
        .y_desc("P55 (m²)")
        .x_label_formatter(&|v| fmt_lin_tick(*v))
        .y_label_formatter(&|v| fmt_log_tick(*v))
        .label_style((FONT, LABEL_SIZE))
        .axis_desc_style((FONT, DESC_SIZE))
        .light_line_style(BLACK.mix(0.05))
        .bold_line_style(BLACK.mix(0.15))
        .draw()?;
    for (i, p) in phases {
        let c = color(*i);
        let pts: Vec<(f64, f64)> =
            p.t.iter()
                .copied()
                .zip(p.p55.iter().copied())
                .filter(|q| q.1 > 0.0)
                .collect();
        chart
            .draw_series(LineSeries::new(
                minmax_downsample(&pts, 0.0, t_end, 1100),
                c.stroke_width(2),
            ))?
            .label(format!("{}: P55", runs[*i].label))
            .legend(legend_line(c, 2));
        if let Some((ts, _, ps, _)) = p.stop {
            chart.draw_series(DashedLineSeries::new(
                [(ts, p0), (ts, p1)],
                3,
                4,
                c.stroke_width(2),
            ))?;
            if ps > 0.0 {
                chart.draw_series(std::iter::once(Circle::new((ts, ps), 6, c.stroke_width(2))))?;
            }
        }
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Figure 4: latency histogram

struct LatencyStats {
    label: String,
    /// Finite values, sorted.
    sorted: Vec<f64>,
    n: usize,
    p50: f64,
    p99: f64,
    p999: f64,
    max: f64,
}

impl LatencyStats {
    fn of(label: &str, values: &[f64]) -> Option<LatencyStats> {
        let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        if sorted.is_empty() {
            return None;
        }
        sorted.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let n = sorted.len();
            let idx = ((p * n as f64).ceil() as usize).clamp(1, n) - 1;
            sorted[idx]
        };
        Some(LatencyStats {
            label: label.to_string(),
            n: sorted.len(),
            p50: q(0.5),
            p99: q(0.99),
            p999: q(0.999),
            max: *sorted.last().unwrap_or(&0.0),
            sorted,
        })
    }

    /// Bin edges: log-spaced when the tail is long (max > 20 p50 and all values positive).
    fn edges(&self) -> (bool, Vec<f64>) {
        let min = self.sorted[0];
        let max = self.max;
        let log = min > 0.0 && self.p50 > 0.0 && max > 20.0 * self.p50;
        if log {
            // max > 20 min, so [lo, hi] holds at least one power of ten (a labelled tick).
            let lo = min / 1.25;
            let hi = max * 1.05;
            let per_decade = 30.0;
            let nb = (((hi / lo).log10() * per_decade).ceil() as usize).max(1);
            let edges = (0..=nb)
                .map(|i| lo * 10f64.powf(i as f64 / per_decade))
                .collect();
            (true, edges)
        } else {
            let (lo, hi) = if max > min {
                (min, max + (max - min) * 1e-9)
            } else {
                (min - 0.5, max + 0.5)
            };
            let nb = 120;
            let w = (hi - lo) / nb as f64;
            (false, (0..=nb).map(|i| lo + w * i as f64).collect())
        }
    }

    fn counts(&self, edges: &[f64]) -> Vec<u64> {
        let mut counts = vec![0u64; edges.len().saturating_sub(1)];
        let mut b = 0;
        for &v in &self.sorted {
            while b + 1 < counts.len() && v >= edges[b + 1] {
                b += 1;
            }
            if let Some(c) = counts.get_mut(b) {
                *c += 1;
            }
        }
        counts
    }
}

fn draw_latency(root: &Area, stats: &[LatencyStats]) -> DrawResult {
    root.fill(&WHITE)?;
    let root = root.titled(
        "Loop latency",
        (FONT, TITLE_SIZE).into_font().style(FontStyle::Bold),
    )?;
    let panels = root.split_evenly((stats.len(), 1));
    for (i, (panel, s)) in panels.iter().zip(stats).enumerate() {
        let (log, edges) = s.edges();
        let counts = s.counts(&edges);
        let x0 = edges[0];
        let x1 = *edges.last().unwrap_or(&(x0 + 1.0));
        if log {
            latency_panel(
                panel,
                (x0..x1).log_scale(),
                fmt_log_tick,
                s,
                &edges,
                &counts,
                i,
            )?;
        } else {
            latency_panel(panel, x0..x1, fmt_lin_tick, s, &edges, &counts, i)?;
        }
    }
    Ok(())
}

fn latency_panel<X>(
    panel: &Area,
    x_spec: X,
    x_fmt: fn(f64) -> String,
    s: &LatencyStats,
    edges: &[f64],
    counts: &[u64],
    i: usize,
) -> DrawResult
where
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
{
    let cmax = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let (y0, y1) = (0.5, cmax * 8.0);
    let mut chart = ChartBuilder::on(panel)
        .margin_left(10)
        .margin_right(25)
        .margin_top(6)
        .margin_bottom(6)
        .caption(format!("{}: {} ticks", s.label, s.n), (FONT, CAPTION_SIZE))
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(x_spec, (y0..y1).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("loop latency (µs)")
        .y_desc("ticks per bin")
        .x_label_formatter(&|v| x_fmt(*v))
        .y_label_formatter(&|v| fmt_log_tick(*v))
        .label_style((FONT, LABEL_SIZE))
        .axis_desc_style((FONT, DESC_SIZE))
        .light_line_style(BLACK.mix(0.05))
        .bold_line_style(BLACK.mix(0.15))
        .draw()?;
    let c = color(i);
    chart.draw_series(
        edges
            .windows(2)
            .zip(counts)
            .filter(|(_, &n)| n > 0)
            .map(|(w, &n)| Rectangle::new([(w[0], y0), (w[1], n as f64)], c.mix(0.75).filled())),
    )?;
    let marks = [
        ("p50", s.p50, RGBColor(0, 0, 0)),
        ("p99", s.p99, RGBColor(213, 94, 0)),
        ("p99.9", s.p999, RGBColor(200, 0, 40)),
    ];
    for (name, v, mc) in marks {
        chart
            .draw_series(DashedLineSeries::new(
                [(v, y0), (v, y1)],
                6,
                4,
                mc.stroke_width(2),
            ))?
            .label(format!("{name} = {} µs", fmt_sig(v, 4)))
            .legend(legend_dashed(mc, 2));
    }
    chart
        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
        .label(format!("max = {} µs", fmt_sig(s.max, 4)))
        .legend(|(x, y)| Circle::new((x + 12, y), 0, TRANSPARENT));
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// What a report is about: a scenario or a run's log (one code path for both)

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

/// What [`build`] knows of its subject besides the main run's records.
enum Facts<'a> {
    Scenario {
        path: &'a Path,
        given: &'a str,
        sets_text: String,
    },
    Log {
        path: &'a Path,
        meta: crate::mcap_log::RunMeta,
        timing: Vec<TickTiming>,
        summary: Option<serde_json::Value>,
        warnings: Vec<String>,
        truncated: bool,
    },
}

/// The report of a scenario (`bench report SCENARIO`): the scenario run in process and, when it
/// has a controller, its passive twin on the same seed.
pub fn scenario_report(path: &Path, loaded: &Loaded, sets: &[String]) -> Report {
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
/// same seed. Errors name the file.
pub fn log_report(path: &Path) -> Result<Report, String> {
    let run = crate::logcmd::read_log(path, true)?;
    let scn = crate::logcmd::logged_scenario(&run, path, &[])?;
    Ok(build(
        &scn,
        Subject::Log {
            path,
            run: Box::new(run),
        },
    ))
}

/// The label of a scenario's controller ("passive", "osmc", "iosmc").
fn controller_label(scn: &Scenario) -> String {
    format!("{:?}", scn.controller.kind).to_lowercase()
}

fn metrics_of(scn: &Scenario, records: &[TickRecord]) -> RunMetrics {
    score(records, scn.plant.ds0(), &scn.plant.car())
}

/// The loop latency of each tick in µs (command received by the plant - plant sample
/// published; ticks where either is not known are skipped).
pub fn loop_latency_us(timing: &[TickTiming]) -> Vec<f64> {
    timing
        .iter()
        .filter(|t| t.cmd_recv_ns != 0 && t.plant_pub_ns != 0)
        .map(|t| t.cmd_recv_ns.saturating_sub(t.plant_pub_ns) as f64 / 1000.0)
        .collect()
}

/// The timing statistics of a logged multi-process run, and where the missed-deadline count and
/// the wall time come from: the log's summary when it has them, else counted from the timing
/// (a tick whose command reached the plant after the next tick's deadline; the first release
/// to the last command).
fn logged_timing(
    timing: &[TickTiming],
    summary: Option<&serde_json::Value>,
    tau_ns: u64,
) -> (TimingStats, String) {
    let st = summary.and_then(|s| s.get("timing"));
    let logged_missed = st
        .and_then(|t| t.get("missed_deadlines"))
        .and_then(|v| v.as_u64());
    let logged_wall = st
        .and_then(|t| t.get("wall_s"))
        .and_then(|v| v.as_f64())
        .filter(|w| w.is_finite() && *w >= 0.0);
    let (missed, missed_from) = match logged_missed {
        Some(m) => (m, "the log's summary"),
        None => (
            timing
                .iter()
                .filter(|t| t.deadline_ns != 0 && t.cmd_recv_ns > t.deadline_ns + tau_ns)
                .count() as u64,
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

/// Everything a report shows, for either subject: the main run (run now, or as logged), its
/// passive twin (run now on the same seed) when the scenario has a controller, and the timing.
fn build(scn: &Scenario, subject: Subject) -> Report {
    let label = controller_label(scn);
    let seed = scn.seed;
    let twin = (scn.controller.kind != ControllerKind::Passive).then(|| {
        let mut p = scn.clone();
        p.controller.kind = ControllerKind::Passive;
        p
    });
    let twin_origin = format!(
        "the passive twin: the same scenario with `controller.kind = \"passive\"`, run in \
         process by `bench report` on the same seed ({seed})"
    );

    // The main run's records, origin, and the subject's facts.
    let (main_records, twin_records, main_origin, facts) = match subject {
        Subject::Scenario { path, given, sets } => {
            let mut scns: Vec<&Scenario> = twin.iter().collect();
            scns.push(scn);
            let mut recs = crate::parallel::parallel_map(&scns, |s| run_in_process(s));
            let main = recs.pop().unwrap_or_default();
            let sets_text = if sets.is_empty() {
                String::new()
            } else {
                format!(" with `--set {}`", sets.join(" --set "))
            };
            let origin = format!(
                "`{}`{sets_text}, run in process by `bench report` on seed {seed}",
                path.display()
            );
            let facts = Facts::Scenario {
                path,
                given,
                sets_text,
            };
            (main, recs.pop(), origin, facts)
        }
        Subject::Log { path, run } => {
            let mut twin_recs = twin.as_ref().map(run_in_process);
            if run.truncated {
                // Compare like with like: the twin over the logged prefix only.
                if let Some(r) = twin_recs.as_mut() {
                    r.truncate(run.records.len());
                }
            }
            let origin = format!(
                "recorded in `{}` ({}){}; metrics recomputed from the log, as `bench score` does",
                path.display(),
                run.meta.mode,
                if run.truncated {
                    "; the log is truncated: its readable prefix"
                } else {
                    ""
                }
            );
            let LoggedRun {
                meta,
                records,
                timing,
                summary,
                warnings,
                truncated,
                ..
            } = *run;
            let facts = Facts::Log {
                path,
                meta,
                timing,
                summary,
                warnings,
                truncated,
            };
            (records, twin_recs, origin, facts)
        }
    };

    let mut runs = Vec::new();
    if let (Some(t), Some(r)) = (&twin, twin_records) {
        runs.push(OwnedRun {
            label: "passive".into(),
            origin: twin_origin,
            metrics: metrics_of(t, &r),
            records: r,
            true_ds0: Some(t.plant.ds0()),
        });
    }
    let main_ticks = main_records.len();
    runs.push(OwnedRun {
        label: label.clone(),
        origin: main_origin,
        metrics: metrics_of(scn, &main_records),
        records: main_records,
        true_ds0: Some(scn.plant.ds0()),
    });
    let comparison = if twin.is_some() {
        format!(
            "The figures compare the passive car (blue) against the {label} controller (orange) \
             on the same road and seed."
        )
    } else {
        "The scenario has no controller (passive), so there is no twin: the figures show the \
         passive car alone."
            .to_string()
    };

    match facts {
        Facts::Scenario {
            path,
            given,
            sets_text,
        } => Report {
            title: format!("{} (seed {seed}, in-process)", scn.name),
            figure_title: format!("{} (seed {seed})", scn.name),
            summary: format!(
                "Report of the scenario `{}` (`{}`{sets_text}) on seed {seed}: the {label} run{} \
                 made in process now by `bench report`. {comparison}",
                scn.name,
                path.display(),
                if twin.is_some() {
                    " and its passive twin,"
                } else {
                    ","
                }
            ),
            scenario: Some(ScenarioText {
                caption: "Scenario (as given)".into(),
                toml: given.to_string(),
            }),
            runs,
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
        },
        Facts::Log {
            path,
            meta,
            timing,
            summary,
            warnings,
            truncated,
        } => {
            let name = if meta.scenario_name.is_empty() {
                scn.name.clone()
            } else {
                meta.scenario_name.clone()
            };
            let mut notes = vec![format!("Generated by `bench report {}`.", path.display())];
            if twin.is_some() {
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
                let s = &scn.stages;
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
                        "The logged run used external stage executables ({}); the passive \
                         twin uses the built-in stages.",
                        external.join(", ")
                    ));
                }
            }
            if truncated && twin.is_some() {
                notes.push(format!(
                    "The log is truncated: the passive twin is cut to the same {main_ticks} \
                     ticks, so that both runs cover the same stretch of road."
                ));
            }
            for w in &warnings {
                notes.push(format!("Log warning: {w}."));
            }
            let (latency, timing_section) = if timing.is_empty() {
                let why = if meta.mode.starts_with("multi-process") {
                    "the log of this multi-process run holds no /timing message (lost with the \
                     truncated end?), so there is no latency histogram"
                } else {
                    "the log has no /timing channel (an in-process run), so there is no loop \
                     latency histogram and no timing table"
                };
                (Vec::new(), TimingSection::Absent(why.into()))
            } else {
                let (stats, missed_from) = logged_timing(&timing, summary.as_ref(), scn.tau_ns());
                let lat = loop_latency_us(&timing);
                let source = format!(
                    "From the log's /timing channel ({} of {main_ticks} ticks{}): CLOCK_MONOTONIC \
                     times of one machine, as `bench run` printed them (hdrhistogram, 3 \
                     significant digits). Missed deadlines: {missed_from}.",
                    timing.len(),
                    if truncated { ", truncated log" } else { "" }
                );
                (
                    vec![(format!("{label}, {}", meta.mode), lat)],
                    TimingSection::Present {
                        source,
                        stats: Box::new(stats),
                    },
                )
            };
            Report {
                title: format!(
                    "Run log {}: {name}, seed {}, {}",
                    path.display(),
                    meta.seed,
                    meta.mode
                ),
                figure_title: format!("{name} (seed {}, logged)", meta.seed),
                summary: format!(
                    "Report of the run recorded in `{}`: scenario `{name}`, seed {}, {}. The \
                     logged {label} run is shown as it was recorded (its metrics are recomputed \
                     from the log: the same values as `bench score`){}. {comparison}{}",
                    path.display(),
                    meta.seed,
                    meta.mode,
                    if twin.is_some() {
                        ", beside its passive twin, run in process now on the same seed from \
                         the logged scenario"
                    } else {
                        ""
                    },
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
                runs,
                latency,
                timing: timing_section,
                notes,
                preface: String::new(),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use qc_stages::params::CarParams;

    /// A small deterministic generator (LCG) for the synthetic records.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
    }

    const TRUE_DS0: f64 = -0.15092;

    /// Synthetic records: `phase` ticks of d_s0 phase (stop by the rule on its last tick), then
    /// `active` ticks of active phase. `gain` scales the motion (a controller reduces it).
    fn synth(seed: u64, phase: usize, active: usize, gain: f64, force: f64) -> Vec<TickRecord> {
        let mut rng = Lcg(seed);
        let mut v = Vec::with_capacity(phase + active);
        for k in 0..(phase + active) {
            let t = k as f64 / FS_HZ;
            let mut r = TickRecord {
                k: k as u64,
                ..Default::default()
            };
            let tau = 2.0 * std::f64::consts::PI;
            let body = (tau * 1.2 * t).sin() + 0.3 * (tau * 10.5 * t).sin();
            r.plant.acc_s = gain * (body + 0.2 * rng.next());
            r.plant.x2 = gain * 0.01 * ((tau * 1.2 * t).cos() + 0.05 * rng.next());
            r.plant.x1 = 0.002 * ((tau * 10.5 * t).sin() + 0.1 * rng.next());
            if k < phase {
                let s = t / 0.3;
                r.est.ds0 = TRUE_DS0 + (-0.2 - TRUE_DS0) * (-s).exp() + 2e-4 * rng.next();
                r.est.p55 = 0.01 * (-t / 0.05).exp() + 1e-7;
                r.est.stop = if k + 1 == phase {
                    Ds0Stop::Rule as u32
                } else {
                    Ds0Stop::Running as u32
                };
            } else {
                r.cmd.active = 1;
                r.cmd.fa = force * (tau * 1.2 * t).sin() + 50.0 * rng.next();
                r.est.ds0 = TRUE_DS0;
                r.est.stop = if phase > 0 {
                    Ds0Stop::Rule as u32
                } else {
                    Ds0Stop::Fixed as u32
                };
            }
            v.push(r);
        }
        v
    }

    fn tmp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("qc-report-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn latency(n: usize) -> Vec<f64> {
        let mut rng = Lcg(99);
        (0..n)
            .map(|i| {
                let base = 30.0 + 5.0 * rng.next() + 3.0 * rng.next().abs().powi(8) * 40.0;
                if i % 997 == 0 {
                    base + 400.0 * rng.next().abs()
                } else {
                    base
                }
            })
            .collect()
    }

    fn check_svg(path: &Path) {
        let text =
            std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(
            text.trim_start().starts_with("<svg"),
            "{} is not SVG",
            path.display()
        );
        assert!(text.contains("</svg>"), "{} is not closed", path.display());
        let len = text.len();
        assert!(len < 1_000_000, "{} is {len} bytes", path.display());
    }

    #[test]
    fn report_writes_figures_and_table() {
        let car = CarParams::default();
        let passive = synth(1, 0, 4000, 1.0, 0.0);
        let osmc = synth(2, 1500, 4000, 0.5, 800.0);
        let mp = score(&passive, TRUE_DS0, &car);
        let mo = score(&osmc, TRUE_DS0, &car);
        let lat_a = latency(5500);
        let dir = tmp_dir("full");
        let input = ReportInput {
            title: "OSMC against passive, road B".into(),
            figure_title: "OSMC against passive, road B".into(),
            summary: String::new(),
            scenario: Some(ScenarioText {
                caption: "Scenario".into(),
                toml: "name = \"osmc_road_b\"\n[controller]\nkind = \"osmc\"\n".into(),
            }),
            runs: vec![
                ReportRun {
                    label: "passive".into(),
                    origin: "synthetic".into(),
                    records: &passive,
                    metrics: &mp,
                    true_ds0: None,
                },
                ReportRun {
                    label: "osmc".into(),
                    origin: "synthetic".into(),
                    records: &osmc,
                    metrics: &mo,
                    true_ds0: Some(TRUE_DS0),
                },
            ],
            latency: vec![LatencyData {
                label: "osmc (4 processes)".into(),
                loop_latency_us: &lat_a,
            }],
            timing: TimingSection::Present {
                source: "From synthetic timing.".into(),
                stats: Box::new(TimingStats::from_ticks(
                    &(0..50)
                        .map(|k| timing_tick(k, 35, false))
                        .collect::<Vec<_>>(),
                    0,
                    50_000_000,
                    1_000_000,
                )),
            },
            notes: vec!["synthetic records".into()],
            preface: String::new(),
        };
        let md_path = write_report(&dir, &input).expect("report");
        assert_eq!(md_path, dir.join("report.md"));
        let md = std::fs::read_to_string(&md_path).expect("report.md");
        for fig in [FIG_TIMESERIES, FIG_PSD, FIG_DS0, FIG_LATENCY] {
            check_svg(&dir.join(fig));
            assert!(md.contains(&format!("]({fig})")), "report.md lacks {fig}");
        }
        let table = metrics_table_md(&input.runs);
        assert!(md.contains(&table), "report.md lacks the metrics table");
        assert!(table.contains("| metric | unit | passive | osmc | osmc / passive |"));
        assert!(table.contains("a_w, Wk-weighted RMS (PSD)"));
        assert!(table.contains("| d_s0 stop |  | — | rule | — |"), "{table}");
        assert!(md.contains("<details>") && md.contains("kind = \"osmc\""));
        assert!(md.contains("p99.9 (µs)"));
        assert!(md.contains("- synthetic records"));
        // The opening lists the runs and the figures, in order.
        assert!(md.contains("- **passive**: synthetic (4000 ticks)"), "{md}");
        assert!(md.contains("1. [timeseries.svg](timeseries.svg): "), "{md}");
        assert!(md.contains("4. [latency.svg](latency.svg): "), "{md}");
        assert!(md.contains("*Figure 4. Loop latency"), "{md}");
        assert!(
            md.contains("## Timing\n\nFrom synthetic timing.")
                && md.contains("| hop plant → sensor | 50 |"),
            "{md}"
        );
        // The ratio column: osmc's motion is half the passive one.
        let row = table
            .lines()
            .find(|l| l.starts_with("| sprung acceleration RMS"))
            .expect("row");
        let ratio: f64 = row
            .trim_end_matches(" |")
            .rsplit("| ")
            .next()
            .and_then(|s| s.trim().parse().ok())
            .expect("ratio");
        assert!((ratio - 0.5).abs() < 0.02, "{row}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn report_long_run_stays_small_and_keeps_peaks() {
        let car = CarParams::default();
        let mut long = synth(3, 2000, 120_000, 1.0, 500.0);
        long[60_000].plant.acc_s = 40.0; // a single-tick peak must survive the downsampling
        let m = score(&long, TRUE_DS0, &car);
        let dir = tmp_dir("long");
        let lat = latency(122_000);
        let input = ReportInput {
            title: "long".into(),
            figure_title: "long".into(),
            summary: String::new(),
            scenario: None,
            runs: vec![ReportRun {
                label: "osmc".into(),
                origin: "synthetic".into(),
                records: &long,
                metrics: &m,
                true_ds0: Some(TRUE_DS0),
            }],
            latency: vec![LatencyData {
                label: "osmc".into(),
                loop_latency_us: &lat,
            }],
            timing: TimingSection::Absent("synthetic".into()),
            notes: vec![],
            preface: String::new(),
        };
        let md = write_report(&dir, &input).expect("report");
        for fig in [FIG_TIMESERIES, FIG_PSD, FIG_DS0, FIG_LATENCY] {
            check_svg(&dir.join(fig));
        }
        let md = std::fs::read_to_string(md).expect("md");
        assert!(!md.contains("<details>"));
        assert!(md.contains("## Timing\n\n_No timing: synthetic._"), "{md}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn timing_tick(k: u64, loop_us: u64, paced: bool) -> TickTiming {
        let base = 1_000_000 * (k + 1);
        TickTiming {
            tick: k,
            deadline_ns: if paced { base } else { 0 },
            release_ns: base + 1_000,
            plant_in_ns: base + 2_000,
            plant_pub_ns: base + 3_000,
            sensor_in_ns: base + 4_000,
            sensor_pub_ns: base + 5_000,
            estimator_in_ns: base + 6_000,
            estimator_pub_ns: base + 7_000,
            controller_in_ns: base + 8_000,
            controller_pub_ns: base + 9_000,
            cmd_recv_ns: base + 3_000 + loop_us * 1000,
        }
    }

    #[test]
    fn logged_timing_and_loop_latency() {
        let mut t: Vec<TickTiming> = (0..100).map(|k| timing_tick(k, 40, true)).collect();
        t[10].cmd_recv_ns = 0; // not known: skipped
        t[20].plant_pub_ns = 0;
        t[30].cmd_recv_ns = t[30].deadline_ns + 2_500_000; // late: a missed deadline
        let lat = loop_latency_us(&t);
        assert_eq!(lat.len(), 98);
        assert!(lat.iter().filter(|&&v| v == 40.0).count() == 97, "{lat:?}");
        // Without a summary: missed deadlines counted from the timing, wall from the times.
        let (s, from) = logged_timing(&t, None, 1_000_000);
        assert_eq!(s.missed_deadlines, 1);
        assert!(from.contains("counted"), "{from}");
        assert!(
            s.paced && s.wall_s > 0.09 && s.wall_s < 0.11,
            "{}",
            s.wall_s
        );
        assert_eq!(s.loop_latency.count, 98);
        // With the summary: its count and wall time.
        let summary = serde_json::json!({"timing": {"missed_deadlines": 7, "wall_s": 0.5}});
        let (s, from) = logged_timing(&t, Some(&summary), 1_000_000);
        assert_eq!(s.missed_deadlines, 7);
        assert!(from.contains("summary"), "{from}");
        assert!((s.wall_s - 0.5).abs() < 1e-12);
        let md = timing_table_md(&s);
        assert!(
            md.contains("| loop (plant pub → cmd at plant) | 98 | 40."),
            "{md}"
        );
        assert!(md.contains("release jitter"), "{md}");
        assert!(md.contains("missed deadlines: 7."), "{md}");
        // Unpaced: no jitter row, and said so.
        let u: Vec<TickTiming> = (0..10).map(|k| timing_tick(k, 30, false)).collect();
        let (s, _) = logged_timing(&u, None, 1_000_000);
        let md = timing_table_md(&s);
        assert!(
            !md.contains("release jitter (") && md.contains("not paced"),
            "{md}"
        );
    }

    #[test]
    fn downsample_keeps_extremes_in_order() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| {
                (
                    i as f64,
                    if i == 5_123 {
                        9.0
                    } else if i == 7_001 {
                        -9.0
                    } else {
                        0.0
                    },
                )
            })
            .collect();
        let d = minmax_downsample(&pts, 0.0, 10_000.0, 100);
        assert!(d.len() <= 200);
        assert!(d.iter().any(|p| p.1 == 9.0) && d.iter().any(|p| p.1 == -9.0));
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0));
        let small = minmax_downsample(&pts[..50], 0.0, 50.0, 100);
        assert_eq!(small.len(), 50);
    }

    #[test]
    fn report_errors_are_clear() {
        let dir = tmp_dir("empty");
        let input = ReportInput {
            title: "empty".into(),
            figure_title: "empty".into(),
            summary: String::new(),
            scenario: None,
            runs: vec![],
            latency: vec![],
            timing: TimingSection::Absent("synthetic".into()),
            notes: vec![],
            preface: String::new(),
        };
        let err = write_report(&dir, &input).expect_err("no runs must fail");
        assert!(err.contains("no runs"), "{err}");
        assert!(err.contains(&dir.display().to_string()), "{err}");
        assert_eq!(metrics_table_md(&[]), "_No runs._\n");

        let m = score(&[], TRUE_DS0, &CarParams::default());
        let input = ReportInput {
            title: "empty".into(),
            figure_title: "empty".into(),
            summary: String::new(),
            scenario: None,
            runs: vec![ReportRun {
                label: "passive".into(),
                origin: "synthetic".into(),
                records: &[],
                metrics: &m,
                true_ds0: None,
            }],
            latency: vec![],
            timing: TimingSection::Absent("synthetic".into()),
            notes: vec![],
            preface: String::new(),
        };
        let err = write_report(&dir, &input).expect_err("no records must fail");
        assert!(err.contains("no records"), "{err}");

        // A run without an active phase and empty latency data: a report, no panic.
        let only_phase = synth(4, 800, 0, 1.0, 0.0);
        let m = score(&only_phase, TRUE_DS0, &CarParams::default());
        let input = ReportInput {
            title: "phase only".into(),
            figure_title: "phase only".into(),
            summary: String::new(),
            scenario: None,
            runs: vec![ReportRun {
                label: "osmc".into(),
                origin: "synthetic".into(),
                records: &only_phase,
                metrics: &m,
                true_ds0: Some(TRUE_DS0),
            }],
            latency: vec![LatencyData {
                label: "none".into(),
                loop_latency_us: &[],
            }],
            timing: TimingSection::Absent("synthetic".into()),
            notes: vec![],
            preface: String::new(),
        };
        let md = write_report(&dir, &input).expect("report");
        let md = std::fs::read_to_string(md).expect("md");
        assert!(md.contains(FIG_DS0) && !md.contains(FIG_TIMESERIES) && !md.contains(FIG_LATENCY));
        let _ = std::fs::remove_dir_all(&dir);

        // An unwritable folder: the error names it.
        let file = tmp_dir("file");
        std::fs::write(&file, "x").expect("file");
        let input = ReportInput {
            title: "x".into(),
            figure_title: "x".into(),
            summary: String::new(),
            scenario: None,
            runs: vec![ReportRun {
                label: "osmc".into(),
                origin: "synthetic".into(),
                records: &only_phase,
                metrics: &m,
                true_ds0: None,
            }],
            latency: vec![],
            timing: TimingSection::Absent("synthetic".into()),
            notes: vec![],
            preface: String::new(),
        };
        let err = write_report(&file.join("sub"), &input).expect_err("not a folder");
        assert!(err.contains(&file.display().to_string()), "{err}");
        let _ = std::fs::remove_file(&file);
    }

    #[test]
    fn number_formats() {
        assert_eq!(fmt_sig(0.41234, 4), "0.4123");
        assert_eq!(fmt_sig(-150.92, 4), "-150.9");
        assert_eq!(fmt_sig(1234.5, 4), "1234");
        assert_eq!(fmt_sig(0.0, 4), "0");
        assert_eq!(fmt_sig(f64::NAN, 4), "n/a");
        assert_eq!(fmt_sig(1.5e-7, 3), "1.50e-7");
        assert_eq!(fmt_log_tick(0.1), "0.1");
        assert_eq!(fmt_log_tick(100.0), "100");
        assert_eq!(fmt_log_tick(1e-5), "1e-5");
        assert_eq!(code_fence("a ``` b"), "````");
        assert_eq!(md_escape("a|b"), "a\\|b");
    }
}
