//! The study's SVG figures, drawn with the report's plotting helpers (same fonts, palette,
//! axes and legends as `bench report`).

use super::psd::{draw_psd_pair, psd_freq_axis};
use super::style::{
    color, draw_axes, draw_legend, fmt_lin_tick, fmt_log_tick, legend_dashed, legend_line,
    lin_range, log_range, mesh_style, panel, titled, write_svg, Area, DrawResult, PanelLayout,
    CAPTION_SIZE, FONT, LABEL_SIZE,
};
use crate::study_data::{FigureData, PsdSeries, FIG_DS0, FIG_GRID, FIG_PSD, FIG_RATIOS};
use plotters::prelude::*;
use qc_analysis::fmt::fmt_sig;
use std::path::{Path, PathBuf};

/// Writes every figure into `dir`.
pub fn write_all(dir: &Path, d: &FigureData) -> Result<Vec<PathBuf>, crate::ReportError> {
    Ok(vec![
        write_svg(dir, FIG_PSD, (1200, 1000), |a| draw_psd(a, d))?,
        write_svg(dir, FIG_DS0, (1200, 1100), |a| draw_ds0(a, d))?,
        write_svg(dir, FIG_GRID, (1200, 560), |a| draw_grid(a, d))?,
        write_svg(dir, FIG_RATIOS, (1200, 620), |a| draw_ratios(a, d))?,
    ])
}

fn draw_psd(root: &Area, d: &FigureData) -> DrawResult {
    let root = titled(
        root,
        "Sprung acceleration PSD, road B: passive, OSMC, IOSMC",
    )?;
    let panels = root.split_evenly((2, 1));
    for (p, area) in panels.iter().enumerate() {
        let pick = |s: &PsdSeries| {
            if p == 0 {
                s.1.clone()
            } else {
                s.2.clone()
            }
        };
        let all: Vec<f64> = d
            .psd
            .iter()
            .flat_map(|s| pick(s).into_iter().flat_map(|b| [b.1, b.2]))
            .collect();
        let (y0, y1) = log_range(all, 2.0, 7.0);
        let caption = if p == 0 {
            format!(
                "seed {} (the median seed of the OSMC / passive ratio)",
                d.psd_seed
            )
        } else {
            "mean PSD over the seeds".to_string()
        };
        let layout = PanelLayout {
            top: 6,
            bottom: 0,
            x_labels: 48,
            y_labels: 90,
        };
        let mut chart = panel(area, Some(&caption), layout)
            .build_cartesian_2d(psd_freq_axis(), (y0..y1).log_scale())?;
        draw_axes(
            &mut chart,
            "frequency (Hz)",
            "PSD ((m/s²)²/Hz)",
            fmt_log_tick,
            fmt_log_tick,
        )?;
        for (i, s) in d.psd.iter().enumerate() {
            let weighted = format!("{}: |Wk|² S (mean a_w {} m/s²)", s.0, fmt_sig(s.3, 3));
            draw_psd_pair(
                &mut chart,
                &pick(s),
                color(i),
                format!("{}: S", s.0),
                weighted,
            )?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
    }
    Ok(())
}

fn draw_ds0(root: &Area, d: &FigureData) -> DrawResult {
    let root = titled(
        root,
        "d_s0 estimate over the seeds: median and 10-90 % band, per load",
    )?;
    let panels = root.split_evenly((d.ds0.len().max(1), 1));
    for (area, (form, bands)) in panels.iter().zip(&d.ds0) {
        let t_end = bands
            .iter()
            .filter_map(|b| b.t.last().copied())
            .fold(0.01f64, f64::max);
        let vals = bands.iter().flat_map(|b| {
            b.p10
                .iter()
                .chain(&b.p90)
                .map(|v| v * 1000.0)
                .chain(std::iter::once(b.true_ds0 * 1000.0))
                .collect::<Vec<_>>()
        });
        // The band's spread at the start is the filter's transient from x5 = -0.2 m; the axis
        // shows from -260 mm to -110 mm so that the loads stay apart.
        let (y0, y1) = lin_range(vals, 0.05);
        let (y0, y1) = (y0.max(-260.0), y1.min(-110.0));
        let layout = PanelLayout {
            top: 6,
            bottom: 0,
            x_labels: 40,
            y_labels: 80,
        };
        let caption = format!("noise_form = \"{form}\"");
        let mut chart =
            panel(area, Some(&caption), layout).build_cartesian_2d(0.0..t_end, y0..y1)?;
        draw_axes(
            &mut chart,
            "time since the start of the phase (s)",
            "d_s0 (mm)",
            fmt_lin_tick,
            fmt_lin_tick,
        )?;
        for (i, b) in bands.iter().enumerate() {
            let c = color(i);
            let clamp = |v: f64| (v * 1000.0).clamp(y0, y1);
            let mut poly: Vec<(f64, f64)> =
                b.t.iter()
                    .zip(&b.p90)
                    .map(|(t, v)| (*t, clamp(*v)))
                    .collect();
            poly.extend(b.t.iter().zip(&b.p10).rev().map(|(t, v)| (*t, clamp(*v))));
            chart.draw_series(std::iter::once(Polygon::new(poly, c.mix(0.2).filled())))?;
            chart
                .draw_series(LineSeries::new(
                    b.t.iter().zip(&b.p50).map(|(t, v)| (*t, clamp(*v))),
                    c.stroke_width(2),
                ))?
                .label(format!("{}: median, 10-90 % band", b.label))
                .legend(legend_line(c, 3));
            let tv = b.true_ds0 * 1000.0;
            chart
                .draw_series(DashedLineSeries::new(
                    [(0.0, tv), (t_end, tv)],
                    9,
                    5,
                    c.mix(0.9).stroke_width(1),
                ))?
                .label(format!("{}: true d_s0 = {} mm", b.label, fmt_sig(tv, 5)))
                .legend(legend_dashed(c, 1));
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

/// A colour from white (0) to the palette's orange (1).
fn heat(x: f64) -> RGBColor {
    let x = x.clamp(0.0, 1.0);
    let lerp = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * x).round() as u8;
    RGBColor(lerp(255, 230), lerp(255, 97), lerp(255, 0))
}

fn draw_grid(root: &Area, d: &FigureData) -> DrawResult {
    let root = titled(
        root,
        "Table 7.4: real load (rows) x load assumed by OSMC (columns), road B",
    )?;
    let halves = root.split_evenly((1, 2));
    let names = ["unloaded", "half", "full"];
    for (h, area) in halves.iter().enumerate() {
        let value = |r: usize, a: usize| {
            if h == 0 {
                d.grid_means[r][a]
            } else {
                d.grid_ratios[r][a].mean
            }
        };
        let vals: Vec<f64> = (0..9).map(|k| value(k / 3, k % 3)).collect();
        let (lo, hi) = vals
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        let caption = if h == 0 {
            "mean a_w (m/s²); thesis in parentheses"
        } else {
            "paired ratio to the diagonal; thesis in parentheses"
        };
        let mut chart = ChartBuilder::on(area)
            .margin(20)
            .caption(caption, (FONT, CAPTION_SIZE))
            .build_cartesian_2d(-0.9..3.0, -0.5..3.0)?;
        let label = (FONT, LABEL_SIZE + 2).into_font().color(&BLACK);
        for (i, n) in names.iter().enumerate() {
            chart.draw_series(std::iter::once(Text::new(
                n.to_string(),
                (i as f64 + 0.3, -0.15),
                label.clone(),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                n.to_string(),
                (-0.85, (2 - i) as f64 + 0.55),
                label.clone(),
            )))?;
        }
        chart.draw_series(std::iter::once(Text::new(
            "columns: assumed load; rows: real load".to_string(),
            (0.3, -0.35),
            (FONT, LABEL_SIZE).into_font().color(&BLACK.mix(0.7)),
        )))?;
        for r in 0..3 {
            for a in 0..3 {
                let v = value(r, a);
                let x = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
                let y = (2 - r) as f64;
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(a as f64, y), (a as f64 + 1.0, y + 1.0)],
                    heat(x).filled(),
                )))?;
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(a as f64, y), (a as f64 + 1.0, y + 1.0)],
                    BLACK.mix(0.4).stroke_width(1),
                )))?;
                let t = if h == 0 {
                    d.grid_thesis[r][a]
                } else {
                    d.grid_thesis[r][a] / d.grid_thesis[r][r]
                };
                let style = (FONT, 20).into_font().color(&BLACK);
                chart.draw_series(std::iter::once(Text::new(
                    fmt_sig(v, 4),
                    (a as f64 + 0.3, y + 0.62),
                    style.clone(),
                )))?;
                chart.draw_series(std::iter::once(Text::new(
                    format!("({})", fmt_sig(t, 4)),
                    (a as f64 + 0.28, y + 0.35),
                    (FONT, 16).into_font().color(&BLACK.mix(0.7)),
                )))?;
            }
        }
    }
    Ok(())
}

fn draw_ratios(root: &Area, d: &FigureData) -> DrawResult {
    let root = titled(
        root,
        "Table 7.3 as paired ratios to the passive car (road B)",
    )?;
    let groups = d.ratios.len();
    let series = d.ratios.first().map(|g| g.1.len()).unwrap_or(0).max(1);
    let vals = d.ratios.iter().flat_map(|g| {
        g.1.iter()
            .flat_map(|(_, s, t)| [s.ci95_lo, s.ci95_hi, *t, 1.0])
            .collect::<Vec<_>>()
    });
    let (_, y1) = lin_range(vals, 0.1);
    let y1 = y1 * 1.15; // legend head room
    let layout = PanelLayout {
        top: 10,
        bottom: 0,
        x_labels: 50,
        y_labels: 80,
    };
    let mut chart = panel(&root, None, layout).build_cartesian_2d(0.0..groups as f64, 0.0..y1)?;
    let labels: Vec<String> = d.ratios.iter().map(|g| g.0.clone()).collect();
    let y_fmt = |v: &f64| fmt_lin_tick(*v);
    mesh_style(&mut chart)
        .disable_x_mesh()
        .x_labels(groups * 2 + 1)
        .x_label_formatter(&|v| {
            let i = v.floor() as usize;
            if (v - v.floor() - 0.5).abs() < 0.01 {
                labels.get(i).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc("ratio to passive (-)")
        .y_label_formatter(&y_fmt)
        .draw()?;
    chart.draw_series(DashedLineSeries::new(
        [(0.0, 1.0), (groups as f64, 1.0)],
        6,
        4,
        BLACK.stroke_width(1),
    ))?;
    let w = 0.8 / series as f64;
    for si in 0..series {
        let c = color(si);
        let mut first = true;
        for (g, (_, ser)) in d.ratios.iter().enumerate() {
            let Some((label, s, t)) = ser.get(si) else {
                continue;
            };
            let x0 = g as f64 + 0.1 + si as f64 * w;
            let bar = chart.draw_series(std::iter::once(Rectangle::new(
                [(x0 + 0.05 * w, 0.0), (x0 + 0.95 * w, s.mean)],
                c.mix(0.75).filled(),
            )))?;
            if first {
                bar.label(label.clone()).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 20, y + 6)], c.mix(0.75).filled())
                });
                first = false;
            }
            let xm = x0 + 0.5 * w;
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(xm, s.ci95_lo), (xm, s.ci95_hi)],
                BLACK.stroke_width(2),
            )))?;
            for y in [s.ci95_lo, s.ci95_hi] {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(xm - 0.2 * w, y), (xm + 0.2 * w, y)],
                    BLACK.stroke_width(2),
                )))?;
            }
            if t.is_finite() {
                let anno =
                    chart.draw_series(std::iter::once(Circle::new((xm, *t), 6, BLACK.filled())))?;
                if si == 0 && g == 0 {
                    anno.label("thesis")
                        .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK.filled()));
                }
            }
        }
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(())
}
