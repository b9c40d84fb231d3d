//! The house style of every figure (`bench report`'s and `bench study`'s): the fonts, the run
//! palette, the figure title, the chart panel (margins, caption, label areas), the mesh (label
//! fonts, grid lines, tick formats), the legend, the axis ranges, the min-max pixel reduction of
//! long series, and [`write_svg`], which draws a figure into a string and writes it. A figure
//! module calls these and draws only its own series.

use crate::ReportError;
use plotters::chart::MeshStyle;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

pub(crate) type DrawResult = Result<(), Box<dyn std::error::Error>>;
pub(crate) type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

pub(crate) const FONT: &str = "sans-serif";
pub(crate) const TITLE_SIZE: u32 = 26;
pub(crate) const CAPTION_SIZE: u32 = 20;
pub(crate) const LABEL_SIZE: u32 = 15;
pub(crate) const DESC_SIZE: u32 = 17;

/// Run colours (a colour-blind-friendly set); the first run is the reference.
const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(230, 97, 0),    // orange
    RGBColor(0, 158, 115),   // green
    RGBColor(204, 121, 167), // purple
    RGBColor(86, 180, 233),  // sky
    RGBColor(120, 94, 60),   // brown
];

pub(crate) fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Draws a figure into a string and writes it to DIR/NAME.
pub(crate) fn write_svg(
    dir: &Path,
    name: &str,
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> DrawResult,
) -> Result<PathBuf, ReportError> {
    let path = dir.join(name);
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        draw(&root)
            .and_then(|_| root.present().map_err(|e| e.into()))
            .map_err(|e| ReportError::draw(&path)(&e))?;
    }
    std::fs::write(&path, buf).map_err(ReportError::write(&path))?;
    Ok(path)
}

/// Reduces `(x, y)` points (x ascending) to at most two per column of `columns` equal columns
/// over `[x0, x1]`: the min and the max of the column, in their order of occurrence. Non-finite
/// points are dropped.
pub(crate) fn minmax_downsample(
    pts: &[(f64, f64)],
    x0: f64,
    x1: f64,
    columns: usize,
) -> Vec<(f64, f64)> {
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    if pts.len() <= 2 * columns
        || columns == 0
        || x1.partial_cmp(&x0) != Some(std::cmp::Ordering::Greater)
    {
        return pts.iter().filter(finite).copied().collect();
    }
    let scale = columns as f64 / (x1 - x0);
    let col_of = |x: f64| (((x - x0) * scale).floor().max(0.0) as usize).min(columns - 1);
    let mut out = Vec::with_capacity(2 * columns + 2);
    let mut cur: Option<(usize, usize, usize)> = None; // (column, index of min, index of max)
    let flush = |out: &mut Vec<(f64, f64)>, c: (usize, usize, usize)| {
        let (_, a, b) = c;
        let (first, second) = if a <= b { (a, b) } else { (b, a) };
        out.push(pts[first]);
        if second != first {
            out.push(pts[second]);
        }
    };
    for (i, p) in pts.iter().enumerate() {
        if !finite(&p) {
            continue;
        }
        let col = col_of(p.0);
        match cur {
            Some((c, lo, hi)) if c == col => {
                let lo = if p.1 < pts[lo].1 { i } else { lo };
                let hi = if p.1 > pts[hi].1 { i } else { hi };
                cur = Some((c, lo, hi));
            }
            Some(c) => {
                flush(&mut out, c);
                cur = Some((col, i, i));
            }
            None => cur = Some((col, i, i)),
        }
    }
    if let Some(c) = cur {
        flush(&mut out, c);
    }
    out
}

/// Min and max of the finite values, padded by `pad` of the span (or made non-empty).
pub(crate) fn lin_range(values: impl IntoIterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if lo > hi {
        // No finite value.
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * hi.abs().max(lo.abs()).max(1e-300) {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        return (lo - d, hi + d);
    }
    (lo - pad * span, hi + pad * span)
}

/// Min and max of the finite positive values, widened by the factor `pad` on each side; at most
/// `max_decades` decades below the max.
pub(crate) fn log_range(
    values: impl IntoIterator<Item = f64>,
    pad: f64,
    max_decades: f64,
) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in values {
        if v.is_finite() && v > 0.0 {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if hi <= 0.0 {
        return (0.1, 10.0);
    }
    lo = lo.max(hi * 10f64.powf(-max_decades));
    if hi / lo < 10.0 {
        // Keep at least one decade so that the log axis has labelled ticks.
        let mid = (hi * lo).sqrt();
        lo = lo.min(mid / 10f64.sqrt());
        hi = hi.max(mid * 10f64.sqrt());
    }
    (lo / pad, hi * pad)
}

/// A linear-axis tick label: at most 6 decimals, trailing zeros dropped ("2000", "0.5").
pub(crate) fn fmt_lin_tick(v: f64) -> String {
    if !v.is_finite() {
        return String::new();
    }
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// A log-axis tick label: plain decimals from 0.001 to 9999, else `1e-5` style.
pub(crate) fn fmt_log_tick(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return String::new();
    }
    if (1e-3..1e4).contains(&v) {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        return s.to_string();
    }
    let s = format!("{v:.0e}");
    s.replace("e-0", "e-").replace("e0", "e")
}

pub(crate) fn legend_line(
    c: RGBColor,
    width: u32,
) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(width))
}

pub(crate) fn legend_dashed(
    c: RGBColor,
    width: u32,
) -> impl Fn((i32, i32)) -> DashedPathElement<std::vec::IntoIter<(i32, i32)>, i32> {
    move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 24, y)], 5, 3, c.stroke_width(width))
}

pub(crate) fn draw_legend<'a, 'b: 'a, X, Y>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, Cartesian2d<X, Y>>,
    pos: SeriesLabelPosition,
) -> DrawResult
where
    X: Ranged,
    Y: Ranged,
{
    chart
        .configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .label_font((FONT, LABEL_SIZE))
        .margin(8)
        .draw()?;
    Ok(())
}

/// Fills the figure white and writes its bold title; returns the area below the title.
pub(crate) fn titled<'s>(
    root: &Area<'s>,
    title: &str,
) -> Result<Area<'s>, Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    Ok(root.titled(title, (FONT, TITLE_SIZE).into_font().style(FontStyle::Bold))?)
}

/// Where a chart panel sits in its area: the top and bottom margins and the sizes of the x and
/// y label areas (the left and right margins, 10 and 25 px, are the same for every panel).
#[derive(Clone, Copy)]
pub(crate) struct PanelLayout {
    pub top: u32,
    pub bottom: u32,
    pub x_labels: u32,
    pub y_labels: u32,
}

/// A chart builder on `area` in the house layout, with its caption (if any) in the caption font;
/// the caller builds the coordinates (`.build_cartesian_2d(x, y)`).
pub(crate) fn panel<'a, 'b, 's>(
    area: &'a Area<'s>,
    caption: Option<&str>,
    layout: PanelLayout,
) -> ChartBuilder<'a, 'b, SVGBackend<'s>> {
    let mut b = ChartBuilder::on(area);
    b.margin_left(10)
        .margin_right(25)
        .margin_top(layout.top)
        .margin_bottom(layout.bottom)
        .x_label_area_size(layout.x_labels)
        .y_label_area_size(layout.y_labels);
    if let Some(c) = caption {
        b.caption(c, (FONT, CAPTION_SIZE));
    }
    b
}

/// The house mesh of a chart: label and description fonts, light and bold grid lines. The
/// caller adds what differs (descriptions, tick formats) and draws it; [`draw_axes`] is the
/// usual case.
pub(crate) fn mesh_style<'a, 'm, 's, X, Y>(
    chart: &'m mut ChartContext<'a, SVGBackend<'s>, Cartesian2d<X, Y>>,
) -> MeshStyle<'a, 'm, X, Y, SVGBackend<'s>>
where
    X: Ranged + ValueFormatter<X::ValueType>,
    Y: Ranged + ValueFormatter<Y::ValueType>,
{
    let mut m = chart.configure_mesh();
    m.label_style((FONT, LABEL_SIZE))
        .axis_desc_style((FONT, DESC_SIZE))
        .light_line_style(BLACK.mix(0.05))
        .bold_line_style(BLACK.mix(0.15));
    m
}

/// Draws the house mesh with the axis descriptions and the tick formats
/// ([`fmt_lin_tick`] / [`fmt_log_tick`]) of a chart over f64 axes.
pub(crate) fn draw_axes<X, Y>(
    chart: &mut ChartContext<'_, SVGBackend<'_>, Cartesian2d<X, Y>>,
    x_desc: &str,
    y_desc: &str,
    x_fmt: fn(f64) -> String,
    y_fmt: fn(f64) -> String,
) -> DrawResult
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let fx = move |v: &f64| x_fmt(*v);
    let fy = move |v: &f64| y_fmt(*v);
    mesh_style(chart)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .draw()?;
    Ok(())
}
