//! `bench soak`'s figure: the loop latency per bucket of ticks (p50, p99, p99.9, max; µs, log
//! scale).

use super::style::{draw_legend, legend_line};
use plotters::prelude::*;
use qc_analysis::timing::Percentiles;
use std::path::Path;

/// Draws the figure to `path`: `buckets` are (start of the bucket, s; its loop latency), each
/// `bucket_s` seconds of ticks.
pub fn write_buckets(
    path: &Path,
    bucket_s: u64,
    buckets: &[(u64, Percentiles)],
) -> Result<(), crate::ReportError> {
    let b = buckets;
    let err = crate::ReportError::draw(path);
    let root = SVGBackend::new(path, (900, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let x_max = (b.len() as u64 * bucket_s).max(1) as f64;
    let y_max = b.iter().map(|x| x.1.max).fold(100.0, f64::max) * 1.3;
    let y_min = b
        .iter()
        .map(|x| x.1.p50)
        .fold(f64::MAX, f64::min)
        .clamp(1.0, 50.0)
        * 0.7;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("loop latency per {} s of the soak", bucket_s),
            ("sans-serif", 16),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(0f64..x_max, (y_min..y_max).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("loop latency (us)")
        .draw()
        .map_err(|e| err(&e))?;
    type Line = (&'static str, fn(&Percentiles) -> f64, RGBColor);
    let lines: [Line; 4] = [
        ("p50", |p| p.p50, RGBColor(0, 90, 180)),
        ("p99", |p| p.p99, RGBColor(0, 150, 60)),
        ("p99.9", |p| p.p999, RGBColor(200, 0, 40)),
        ("max", |p| p.max, RGBColor(90, 90, 90)),
    ];
    for (name, f, c) in lines {
        let pts: Vec<(f64, f64)> = b
            .iter()
            .filter(|x| x.1.count > 0)
            .map(|(t, l)| (*t as f64 + bucket_s as f64 / 2.0, f(l).max(y_min)))
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(name)
            .legend(legend_line(c, 2));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(|e| err(&e))?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
