//! Figure 2, `psd.svg`: the one-sided PSD of the sprung acceleration over the active phase and
//! its Wk-weighted form |Wk|² S (log-log, 0.1-100 Hz), with |Wk|² in a panel below. The band
//! averaging, the frequency axis and the drawing of one run's S / |Wk|² S pair are shared with
//! the study's PSD figure.

use super::style::{
    color, draw_axes, draw_legend, fmt_log_tick, legend_dashed, legend_line, log_range, panel,
    titled, Area, DrawResult, PanelLayout,
};
use crate::series::RunSeries;
use crate::series::{psd_bands, PSD_F_HI, PSD_F_LO};
use crate::ReportRun;
use plotters::prelude::*;
use qc_analysis::fmt::fmt_sig;
use qc_stages::metrics::wk_gain;

/// The frequency axis of a PSD panel: log scale, 0.1-100 Hz with 2 % room.
pub(crate) fn psd_freq_axis() -> LogCoord<f64> {
    (PSD_F_LO * 0.98..PSD_F_HI * 1.02).log_scale().into()
}

/// A log-log PSD chart.
pub(crate) type PsdChart<'a, 's> =
    ChartContext<'a, SVGBackend<'s>, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>;

/// Draws one run's band PSD `(f, S, |Wk|² S)`: S solid, |Wk|² S dashed, both in colour `c`,
/// with their legend entries.
pub(crate) fn draw_psd_pair(
    chart: &mut PsdChart,
    bands: &[(f64, f64, f64)],
    c: RGBColor,
    s_label: String,
    weighted_label: String,
) -> DrawResult {
    chart
        .draw_series(LineSeries::new(
            bands.iter().filter(|p| p.1 > 0.0).map(|p| (p.0, p.1)),
            c.stroke_width(2),
        ))?
        .label(s_label)
        .legend(legend_line(c, 2));
    chart
        .draw_series(DashedLineSeries::new(
            bands.iter().filter(|p| p.2 > 0.0).map(|p| (p.0, p.2)),
            7,
            4,
            c.stroke_width(2),
        ))?
        .label(weighted_label)
        .legend(legend_dashed(c, 2));
    Ok(())
}

pub(super) fn draw_psd(root: &Area, runs: &[ReportRun], series: &[RunSeries]) -> DrawResult {
    let root = titled(
        root,
        "Sprung acceleration PSD and the ISO 2631-1 Wk weighting",
    )?;
    let h = root.dim_in_pixel().1;
    let (upper, lower) = root.split_vertically((h as f64 * 0.68) as i32);
    let bands: Vec<Vec<(f64, f64, f64)>> = series.iter().map(|s| psd_bands(&s.acc_s)).collect();
    let (y0, y1) = log_range(bands.iter().flatten().flat_map(|b| [b.1, b.2]), 2.0, 8.0);
    let layout = PanelLayout {
        top: 6,
        bottom: 0,
        x_labels: 48,
        y_labels: 90,
    };
    let caption = "One-sided PSD S(f) (solid) and weighted |Wk|² S (dashed), active phase";
    let mut chart = panel(&upper, Some(caption), layout)
        .build_cartesian_2d(psd_freq_axis(), (y0..y1).log_scale())?;
    draw_axes(
        &mut chart,
        "frequency (Hz)",
        "PSD ((m/s²)²/Hz)",
        fmt_log_tick,
        fmt_log_tick,
    )?;
    for (i, (b, run)) in bands.iter().zip(runs).enumerate() {
        if b.is_empty() {
            continue;
        }
        let weighted = format!(
            "{}: |Wk|² S  (a_w = {} m/s²)",
            run.label,
            fmt_sig(run.metrics.accel_iso_rms_psd, 3)
        );
        draw_psd_pair(
            &mut chart,
            b,
            color(i),
            format!("{}: S", run.label),
            weighted,
        )?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;

    let wk: Vec<(f64, f64)> = (0..=300)
        .map(|i| {
            let f = PSD_F_LO * 10f64.powf(i as f64 / 100.0);
            (f, wk_gain(f).powi(2))
        })
        .collect();
    let (w0, w1) = log_range(wk.iter().map(|p| p.1), 1.6, 6.0);
    let layout = PanelLayout {
        top: 0,
        bottom: 6,
        ..layout
    };
    let mut chart = panel(&lower, Some("ISO 2631-1 weighting |Wk(f)|²"), layout)
        .build_cartesian_2d(psd_freq_axis(), (w0..w1).log_scale())?;
    draw_axes(
        &mut chart,
        "frequency (Hz)",
        "|Wk|² (-)",
        fmt_log_tick,
        fmt_log_tick,
    )?;
    chart.draw_series(LineSeries::new(wk, BLACK.stroke_width(2)))?;
    Ok(())
}
