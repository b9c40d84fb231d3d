//! Figure 3, `ds0.svg` (when a run had a d_s0 phase): the estimate d_s0(t) against the true
//! value, P55 on a log axis, and where the phase stopped.

use super::style::{
    color, draw_axes, draw_legend, fmt_lin_tick, fmt_log_tick, legend_dashed, legend_line,
    lin_range, log_range, minmax_downsample, panel, titled, Area, DrawResult, PanelLayout,
};
use crate::series::Ds0Phase;
use crate::ReportRun;
use plotters::prelude::*;
use qc_analysis::fmt::fmt_sig;

pub(super) fn draw_ds0(
    root: &Area,
    runs: &[ReportRun],
    phases: &[(usize, Ds0Phase)],
) -> DrawResult {
    let root = titled(root, "The d_s0 estimation phase")?;
    let (upper, lower) = root.split_vertically((root.dim_in_pixel().1 as f64 * 0.55) as i32);
    let t_end = phases
        .iter()
        .filter_map(|(_, p)| p.t.last().copied())
        .fold(0.0f64, f64::max)
        .max(1e-2)
        * 1.02;
    estimate_panel(&upper, runs, phases, t_end)?;
    p55_panel(&lower, runs, phases, t_end)
}

/// The x axis of both panels.
const X_DESC: &str = "time since the start of the run (s)";

/// Upper panel: the estimate, the true value and the stop.
fn estimate_panel(
    area: &Area,
    runs: &[ReportRun],
    phases: &[(usize, Ds0Phase)],
    t_end: f64,
) -> DrawResult {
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
    let layout = PanelLayout {
        top: 6,
        bottom: 0,
        x_labels: 48,
        y_labels: 90,
    };
    let caption = "Estimate d_s0(t) of the static deflection";
    let mut chart = panel(area, Some(caption), layout).build_cartesian_2d(0.0..t_end, y0..y1)?;
    draw_axes(&mut chart, X_DESC, "d_s0 (mm)", fmt_lin_tick, fmt_lin_tick)?;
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
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// Lower panel: the covariance P55 and the stop.
fn p55_panel(
    area: &Area,
    runs: &[ReportRun],
    phases: &[(usize, Ds0Phase)],
    t_end: f64,
) -> DrawResult {
    let (p0, p1) = log_range(
        phases.iter().flat_map(|(_, p)| p.p55.iter().copied()),
        1.5,
        14.0,
    );
    let layout = PanelLayout {
        top: 0,
        bottom: 6,
        x_labels: 48,
        y_labels: 90,
    };
    let caption = "Covariance P55 of the d_s0 state";
    let mut chart =
        panel(area, Some(caption), layout).build_cartesian_2d(0.0..t_end, (p0..p1).log_scale())?;
    draw_axes(&mut chart, X_DESC, "P55 (m²)", fmt_lin_tick, fmt_log_tick)?;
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
