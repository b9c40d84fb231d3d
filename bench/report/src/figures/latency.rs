//! Figure 4, `latency.svg` (when latency data is given): histograms of the loop latency with
//! log-scaled counts and p50 / p99 / p99.9 marked, one panel per series.

use super::style::{
    color, draw_axes, draw_legend, fmt_lin_tick, fmt_log_tick, legend_dashed, panel, titled, Area,
    DrawResult, PanelLayout,
};
use crate::series::LatencyStats;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use qc_analysis::fmt::fmt_sig;

pub(super) fn draw_latency(root: &Area, stats: &[LatencyStats]) -> DrawResult {
    let root = titled(root, "Loop latency")?;
    let panels = root.split_evenly((stats.len(), 1));
    for (i, (area, s)) in panels.iter().zip(stats).enumerate() {
        let (log, edges) = s.edges();
        let counts = s.counts(&edges);
        let x0 = edges[0];
        let x1 = *edges.last().unwrap_or(&(x0 + 1.0));
        if log {
            latency_panel(
                area,
                (x0..x1).log_scale(),
                fmt_log_tick,
                s,
                &edges,
                &counts,
                i,
            )?;
        } else {
            latency_panel(area, x0..x1, fmt_lin_tick, s, &edges, &counts, i)?;
        }
    }
    Ok(())
}

fn latency_panel<X>(
    area: &Area,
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
    let layout = PanelLayout {
        top: 6,
        bottom: 6,
        x_labels: 48,
        y_labels: 80,
    };
    let caption = format!("{}: {} ticks", s.label, s.n);
    let mut chart =
        panel(area, Some(&caption), layout).build_cartesian_2d(x_spec, (y0..y1).log_scale())?;
    draw_axes(
        &mut chart,
        "loop latency (µs)",
        "ticks per bin",
        x_fmt,
        fmt_log_tick,
    )?;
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
