//! The figures of a report (`timeseries.svg`, `psd.svg`, `ds0.svg`, `road_psd.svg`,
//! `latency.svg`), drawn into its folder, and the latency figure alone (for `bench latency`).

use super::ds0::draw_ds0;
use super::latency::draw_latency;
use super::psd::draw_psd;
use super::road_psd::draw_road_psd;
use super::style::write_svg;
use super::timeseries::draw_timeseries;
use crate::road_psd::FIG_ROAD_PSD;
use crate::series::{latency_stats, Ds0Phase, LatencyStats, RunSeries};
use crate::{
    FaultWindow, Figure, LatencyData, ReportInput, FIG_DS0, FIG_LATENCY, FIG_PSD, FIG_TIMESERIES,
};
use std::path::{Path, PathBuf};

/// The time series' caption's sentence on the shaded fault windows ("" without faults).
fn fault_caption(faults: &[FaultWindow]) -> String {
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

/// The height of the latency figure: a title and one panel per series.
fn latency_height(series: usize) -> u32 {
    110 + 380 * series as u32
}

/// Draws every figure the input allows into `dir`.
pub fn draw_report_figures(
    dir: &Path,
    input: &ReportInput,
    series: &[RunSeries],
    latency: &[LatencyStats],
) -> Result<Vec<Figure>, String> {
    let mut figures = Vec::new();
    if series.iter().any(|s| !s.t.is_empty()) {
        write_svg(dir, FIG_TIMESERIES, (1200, 1400), |root| {
            draw_timeseries(
                root,
                &input.figure_title,
                &input.runs,
                series,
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
            draw_psd(root, &input.runs, series)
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

    if !latency.is_empty() {
        let h = latency_height(latency.len());
        write_svg(dir, FIG_LATENCY, (1200, h), |root| {
            draw_latency(root, latency)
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
    Ok(figures)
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
