//! Figure 1, `timeseries.svg`: sprung acceleration, suspension deflection, tyre deflection and
//! actuator force over the active phase (t = 0 at the controller's switch-on), runs overlaid.

use super::style::{
    color, draw_axes, draw_legend, fmt_lin_tick, legend_line, lin_range, minmax_downsample, panel,
    titled, Area, DrawResult, PanelLayout,
};
use crate::series::RunSeries;
use crate::{FaultWindow, ReportRun};
use plotters::prelude::*;
use qc_stages::score::FS_HZ;

/// The fill of fault window `i` (drawn at [`FAULT_OPACITY`]): colours apart from the runs'.
const FAULT_SHADES: [RGBColor; 3] = [
    RGBColor(213, 94, 0),    // vermilion
    RGBColor(117, 112, 179), // violet
    RGBColor(102, 102, 102), // grey
];
pub(super) const FAULT_OPACITY: f64 = 0.18;

pub(super) fn fault_shade(i: usize) -> RGBColor {
    FAULT_SHADES[i % FAULT_SHADES.len()]
}

/// A fault window on the figure's time axis (s since the switch-on at tick `k0`), clipped to
/// `[0, t_end]`; `None` when it lies wholly outside (e.g. in the d_s0 phase, before the plot).
pub(super) fn fault_span(w: &FaultWindow, k0: u64, t_end: f64) -> Option<(f64, f64)> {
    let a = ((w.from as f64 - k0 as f64) / FS_HZ).max(0.0);
    let b = ((w.to as f64 - k0 as f64) / FS_HZ).min(t_end);
    (a < b).then_some((a, b))
}

/// A fault window's legend text: its label and its ticks (and where it lies when not shown).
fn fault_legend(w: &FaultWindow, span: Option<(f64, f64)>, k0: u64) -> String {
    let shown = match span {
        Some(_) => String::new(),
        None if w.to <= k0 => ", before the switch-on (not shown)".into(),
        None => ", after the plot (not shown)".into(),
    };
    format!("fault: {}, ticks {}..{}{shown}", w.label, w.from, w.to)
}

pub(super) fn draw_timeseries(
    root: &Area,
    title: &str,
    runs: &[ReportRun],
    series: &[RunSeries],
    faults: &[FaultWindow],
) -> DrawResult {
    let root = titled(root, &format!("{title}: active phase"))?;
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
    for (p, (area, (name, ydesc, pick))) in panels.iter().zip(specs.iter()).enumerate() {
        let (mut y0, mut y1) = lin_range(series.iter().flat_map(|s| pick(s).iter().copied()), 0.06);
        if p == 0 {
            // Head room for the legend.
            y1 += 0.35 * (y1 - y0);
        }
        if y0 == y1 {
            y0 -= 1.0;
            y1 += 1.0;
        }
        let layout = PanelLayout {
            top: 6,
            bottom: 4,
            x_labels: if p == 3 { 48 } else { 28 },
            y_labels: 80,
        };
        let mut chart = panel(area, Some(name), layout).build_cartesian_2d(0.0..t_end, y0..y1)?;
        let xdesc = if p == 3 {
            "time since the controller's switch-on (s)"
        } else {
            ""
        };
        draw_axes(&mut chart, xdesc, ydesc, fmt_lin_tick, fmt_lin_tick)?;
        // The fault windows first, behind the runs; on the time axis of the first run that
        // has an active phase (a report's runs share the seed and the switch-on).
        let k0 = series
            .iter()
            .find(|s| !s.t.is_empty())
            .map(|s| s.k0)
            .unwrap_or(0);
        for (i, w) in faults.iter().enumerate() {
            let span = fault_span(w, k0, t_end);
            let c = fault_shade(i);
            let style = c.mix(FAULT_OPACITY).filled();
            let anno =
                chart.draw_series(span.map(|(a, b)| Rectangle::new([(a, y0), (b, y1)], style)))?;
            if p == 0 {
                anno.label(fault_legend(w, span, k0)).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 24, y + 6)], c.mix(FAULT_OPACITY).filled())
                });
            }
        }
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
