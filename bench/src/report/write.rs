//! Writing a report: [`write_report`] draws the figures that the runs allow, then composes
//! `report.md` around the ones that were drawn; [`write_latency_figure`] draws the latency
//! figure alone (for `bench latency`).

use super::ds0::{draw_ds0, Ds0Phase};
use super::latency::{draw_latency, LatencyStats};
use super::psd::draw_psd;
use super::road_psd::{draw_road_psd, FIG_ROAD_PSD};
use super::style::write_svg;
use super::tables::{code_fence, latency_table_md, metrics_table_md, timing_table_md};
use super::timeseries::{draw_timeseries, RunSeries};
use super::{
    LatencyData, ReportInput, TimingSection, FIG_DS0, FIG_LATENCY, FIG_PSD, FIG_TIMESERIES,
};
use crate::fmt::md_escape;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A figure that was drawn: its file, what it shows (the list under the title) and its caption.
struct Figure {
    file: &'static str,
    what: &'static str,
    caption: String,
}

/// What [`draw_figures`] drew, for the text.
struct Drawn {
    figures: Vec<Figure>,
    any_active: bool,
    latency: Vec<LatencyStats>,
}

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
    // The figures first: the text lists the ones that were drawn.
    let drawn = draw_figures(dir, input)?;
    let md = markdown(input, &drawn);
    let path = dir.join("report.md");
    std::fs::write(&path, md).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    Ok(path)
}

/// The time series' caption's sentence on the shaded fault windows ("" without faults).
fn fault_caption(faults: &[super::FaultWindow]) -> String {
    if faults.is_empty() {
        return String::new();
    }
    let list: Vec<String> = faults
        .iter()
        .map(|w| format!("{} (ticks {}..{})", w.label, w.from, w.to))
        .collect();
    format!(
        " Shaded: the signal faults' windows (`[[faults]]`), clipped to the plot: {}.",
        list.join(", ")
    )
}

/// The latency statistics of every series that has a value.
fn latency_stats(data: &[LatencyData]) -> Vec<LatencyStats> {
    data.iter()
        .filter_map(|l| LatencyStats::of(&l.label, l.loop_latency_us))
        .collect()
}

/// The height of the latency figure: a title and one panel per series.
fn latency_height(series: usize) -> u32 {
    110 + 380 * series as u32
}

/// Draws every figure the input allows into `dir`.
fn draw_figures(dir: &Path, input: &ReportInput) -> Result<Drawn, String> {
    let mut figures = Vec::new();
    let series: Vec<RunSeries> = input.runs.iter().map(RunSeries::new).collect();
    let any_active = series.iter().any(|s| !s.t.is_empty());
    if any_active {
        write_svg(dir, FIG_TIMESERIES, (1200, 1400), |root| {
            draw_timeseries(
                root,
                &input.figure_title,
                &input.runs,
                &series,
                &input.faults,
            )
        })?;
        figures.push(Figure {
            file: FIG_TIMESERIES,
            what:
                "sprung acceleration, suspension and tyre deflection and actuator force over time",
            caption: format!(
                "Sprung acceleration, suspension deflection, tyre deflection and actuator \
                 force over the active phase (t = 0 at the controller's switch-on), runs \
                 overlaid. Each pixel column shows the min and max of its samples, so peaks \
                 are kept.{}",
                fault_caption(&input.faults)
            ),
        });
        write_svg(dir, FIG_PSD, (1200, 1000), |root| {
            draw_psd(root, &input.runs, &series)
        })?;
        figures.push(Figure {
            file: FIG_PSD,
            what: "the PSD of the sprung acceleration with the Wk weighting",
            caption: "One-sided PSD S(f) of the true sprung acceleration over the active phase \
                      (solid) and the Wk-weighted PSD |Wk|² S (dashed), averaged in log-spaced \
                      bands (20 per decade); below, the ISO 2631-1 weighting |Wk|². a_w is the \
                      metrics table's PSD value."
                .into(),
        });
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
        figures.push(Figure {
            file: FIG_DS0,
            what: "the d_s0 estimate with P55 and the stop",
            caption: "The d_s0 phase: the EKF's estimate d_s0(t) against the true value \
                      (dashed), its covariance P55 (log axis), and where the phase stopped \
                      (dotted line and ring)."
                .into(),
        });
    }

    if let Some(road) = input.road_psd {
        write_svg(dir, FIG_ROAD_PSD, (1200, 800), |root| {
            draw_road_psd(root, road)
        })?;
        figures.push(Figure {
            file: FIG_ROAD_PSD,
            what: "the road's spatial PSD, both forms, against the ISO 8608 class lines",
            caption: "The road's spatial PSD Φ(Ω) measured from the plant's zr (periodogram, Ω = \
                      2π f / V, averaged in quarter-octave bands of n) for both forms of the \
                      scenario's class: road.form = \"iso8608\" (the default) and \"thesis\" \
                      (eq 6.7-6.13, 0.44-0.57 of the class level: docs/model.md section 3). Solid: \
                      the mean over seeds; shaded: 10-90 % of seeds; black: the ISO 8608 class \
                      lines over the standard's band."
                .into(),
        });
    }

    let latency = latency_stats(&input.latency);
    if !latency.is_empty() {
        let h = latency_height(latency.len());
        write_svg(dir, FIG_LATENCY, (1200, h), |root| {
            draw_latency(root, &latency)
        })?;
        figures.push(Figure {
            file: FIG_LATENCY,
            what: "the loop-latency histogram",
            caption: "Loop latency per tick (plant sample published -> command received by the \
                      plant): histogram with log-scaled counts, p50, p99 and p99.9 marked (the \
                      µs axis is logarithmic when the tail is long)."
                .into(),
        });
    }
    Ok(Drawn {
        figures,
        any_active,
        latency,
    })
}

/// The text of report.md: title, summary, runs, the figure list, the scenario, the metrics,
/// the figures, the loop latency, the timing and the notes.
fn markdown(input: &ReportInput, drawn: &Drawn) -> String {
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
    if drawn.figures.is_empty() {
        md.push_str("Figures: none (no run has an active phase, a d_s0 phase or latency).\n\n");
    } else {
        md.push_str("Figures:\n\n");
        for (i, f) in drawn.figures.iter().enumerate() {
            let _ = writeln!(md, "{}. [{}]({}): {}", i + 1, f.file, f.file, f.what);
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
    if !drawn.figures.is_empty() {
        md.push_str("## Figures\n\n");
        for (i, f) in drawn.figures.iter().enumerate() {
            let file = f.file;
            let _ = writeln!(
                md,
                "![{file}]({file})\n\n*Figure {}. {}*\n",
                i + 1,
                f.caption
            );
        }
    }
    if !drawn.any_active {
        md.push_str("_No run has an active phase: no time-series or PSD figure._\n\n");
    }
    if !drawn.latency.is_empty() {
        md.push_str("## Loop latency\n\n");
        md.push_str(&latency_table_md(&drawn.latency));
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
    md
}

/// Writes the loop-latency histogram figure alone (one panel per series, as in a report) to
/// `dir/file`; returns its path, or `None` when no series has a value.
pub fn write_latency_figure(
    dir: &Path,
    file: &str,
    data: &[LatencyData],
) -> Result<Option<PathBuf>, String> {
    let lat = latency_stats(data);
    if lat.is_empty() {
        return Ok(None);
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    write_svg(dir, file, (1200, latency_height(lat.len())), |root| {
        draw_latency(root, &lat)
    })?;
    Ok(Some(dir.join(file)))
}
