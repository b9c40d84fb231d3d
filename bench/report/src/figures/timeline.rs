//! The timeline of a ring's flagged ticks (`bench latency`'s `<stem>_misses.svg`): every
//! missed or over-threshold tick at its time in the run, by cause.

use super::style::draw_legend;
use plotters::prelude::*;
use qc_analysis::attribution::{Attribution, INCOMPLETE, PLATFORM_STALL, SEGMENTS};
use qc_log::TickTiming;

/// The timeline figure: every flagged tick at its time in the run (s, from the ring's first
/// tick; rounds are laid end to end) and its latency (deadline -> command at the plant, µs, log
/// scale), coloured by cause, misses filled and over-threshold ticks hollow; one panel per ring.
pub fn write_timeline(
    path: &std::path::Path,
    rings: &[(String, &[TickTiming], &Attribution)],
) -> Result<(), crate::ReportError> {
    let h = 260 * rings.len().max(1) as u32 + 40;
    let root = SVGBackend::new(path, (1000, h)).into_drawing_area();
    let err = crate::ReportError::draw(path);
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let panels = root.split_evenly((rings.len().max(1), 1));
    let causes: Vec<&str> = std::iter::once(PLATFORM_STALL)
        .chain(SEGMENTS)
        .chain(std::iter::once(INCOMPLETE))
        .collect();
    let colour = |c: &str| {
        let i = causes.iter().position(|x| *x == c).unwrap_or(0);
        Palette99::pick(i).to_rgba()
    };
    for ((label, timing, att), area) in rings.iter().zip(panels.iter()) {
        let n = timing.len().max(1);
        let x_max = n as f64 / 1000.0;
        let ymax = att
            .flagged
            .iter()
            .map(|f| f.total_ns as f64 / 1000.0)
            .fold(att.threshold_ns as f64 / 1000.0 * 2.0, f64::max)
            * 1.2;
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!(
                    "{label}: misses {}; over {:.0} us {}",
                    att.summary(true),
                    att.threshold_ns as f64 / 1000.0,
                    att.summary(false)
                ),
                ("sans-serif", 13),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(55)
            .build_cartesian_2d(0f64..x_max, (10f64..ymax.max(20.0)).log_scale())
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("time in the ring's ticks (s at 1 kHz)")
            .y_desc("deadline -> cmd at plant (us)")
            .draw()
            .map_err(|e| err(&e))?;
        let thr = att.threshold_ns as f64 / 1000.0;
        chart
            .draw_series(LineSeries::new([(0.0, thr), (x_max, thr)], BLACK.mix(0.4)))
            .map_err(|e| err(&e))?;
        let mut seen: Vec<&str> = Vec::new();
        for f in &att.flagged {
            if !seen.contains(&f.cause) {
                seen.push(f.cause);
            }
        }
        // Every flagged tick is marked; ticks of one cause that fall on the same spot of the
        // figure (0.1 % of the time axis, 1 % of the latency) share one mark, so that a run
        // with thousands of misses stays a small file.
        let mut drawn = std::collections::HashSet::new();
        for cause in seen {
            let c = colour(cause);
            let pts: Vec<(f64, f64, bool)> = att
                .flagged
                .iter()
                .filter(|f| f.cause == cause)
                .map(|f| {
                    (
                        f.index as f64 / 1000.0,
                        (f.total_ns as f64 / 1000.0).max(10.0),
                        f.missed,
                    )
                })
                .filter(|&(x, y, m)| {
                    let key = (
                        cause,
                        (x / x_max * 1000.0) as u32,
                        (y.ln() * 100.0) as i64,
                        m,
                    );
                    drawn.insert(key)
                })
                .collect();
            chart
                .draw_series(pts.iter().map(|&(x, y, m)| {
                    let style = if m { c.filled() } else { c.stroke_width(1) };
                    Circle::new((x, y), 3, style)
                }))
                .map_err(|e| err(&e))?
                .label(cause)
                .legend(move |(x, y)| Circle::new((x, y), 3, c.filled()));
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use qc_analysis::attribution::attribute;

    #[test]
    fn the_timeline_names_the_causes_in_its_legend() {
        let t: Vec<TickTiming> = (0..100u64)
            .map(|k| {
                let d = 1_000_000 * (k + 1);
                let slow = if k == 40 { 1_500_000 } else { 0 };
                TickTiming {
                    tick: k,
                    deadline_ns: d,
                    release_ns: d + 1_000,
                    plant_in_ns: d + 2_000,
                    plant_pub_ns: d + 3_000,
                    sensor_in_ns: d + 4_000,
                    sensor_pub_ns: d + 5_000,
                    estimator_in_ns: d + 6_000,
                    estimator_pub_ns: d + 7_000,
                    controller_in_ns: d + 8_000,
                    controller_pub_ns: d + 9_000 + slow,
                    cmd_recv_ns: d + 10_000 + slow,
                }
            })
            .collect();
        let a = attribute(&t, &[40], None, 500_000, 0);
        let tmp = tempfile::tempdir().unwrap();
        let svg = tmp.path().join("attr.svg");
        write_timeline(&svg, &[("bench".into(), &t, &a)]).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("controller compute"), "legend");
    }
}
