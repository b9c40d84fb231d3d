//! The Markdown tables of a report (metrics, timing, loop latency) and the text helpers they
//! and the study's Markdown share (significant digits, cell escaping, code fences).

use super::ReportRun;
use crate::series::LatencyStats;
use qc_analysis::fmt::{fmt_sig, md_escape, md_table_head, Align};
use qc_analysis::timing::TimingStats;
use qc_stages::score::{RunMetrics, FS_HZ};
use std::fmt::Write as _;

/// The Markdown timing table: every row of [`TimingStats::rows`] (loop, hops, stages, and the
/// release jitter of paced runs) as count and p50 / p90 / p99 / p99.9 / max in µs, then the
/// run's totals.
pub fn timing_table_md(s: &TimingStats) -> String {
    let mut out = String::new();
    let mut cols = vec![("quantity", Align::Left), ("ticks", Align::Right)];
    for q in ["p50 (µs)", "p90 (µs)", "p99 (µs)", "p99.9 (µs)", "max (µs)"] {
        cols.push((q, Align::Right));
    }
    out.push_str(&md_table_head(&cols));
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
    let mut names: Vec<String> = runs.iter().map(|r| md_escape(&r.label)).collect();
    for r in &runs[1..] {
        names.push(format!(
            "{} / {}",
            md_escape(&r.label),
            md_escape(&runs[0].label)
        ));
    }
    let mut cols = vec![("metric", Align::Left), ("unit", Align::Left)];
    cols.extend(names.iter().map(|n| (n.as_str(), Align::Right)));
    let mut out = md_table_head(&cols);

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

/// The Markdown loop-latency table: count, p50 / p99 / p99.9 / max in µs, one row per series.
pub(super) fn latency_table_md(lat: &[LatencyStats]) -> String {
    let mut md = String::new();
    let mut cols = vec![("run", Align::Left), ("ticks", Align::Right)];
    for q in ["p50 (µs)", "p99 (µs)", "p99.9 (µs)", "max (µs)"] {
        cols.push((q, Align::Right));
    }
    md.push_str(&md_table_head(&cols));
    for l in lat {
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
    md
}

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

/// A backtick fence longer than any run of backticks in `text`.
pub(super) fn code_fence(text: &str) -> String {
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
