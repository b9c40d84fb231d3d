//! `bench tune`'s `convergence.svg`: the objective of each evaluation and the best so far.

use super::style::{
    color, draw_axes, draw_legend, fmt_lin_tick, legend_line, lin_range, panel, titled, write_svg,
    Area, DrawResult, PanelLayout,
};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// What the figure draws.
pub struct Convergence {
    /// How many evaluations the search made.
    pub evaluations: usize,
    /// The objective, as the axis names it.
    pub objective: String,
    /// (evaluation number from 1, objective) of each feasible evaluation.
    pub points: Vec<(f64, f64)>,
    /// (evaluation number, the best feasible objective so far).
    pub best: Vec<(f64, f64)>,
}

/// Writes the figure to `dir/file`; returns its path.
pub fn write_convergence(
    dir: &Path,
    file: &str,
    c: &Convergence,
) -> Result<PathBuf, crate::ReportError> {
    write_svg(dir, file, (1100, 520), |a| draw_convergence(a, c))
}

fn draw_convergence(root: &Area, c: &Convergence) -> DrawResult {
    let root = titled(
        root,
        "Tuning: the objective of each evaluation and the best so far",
    )?;
    let (y0, y1) = lin_range(c.points.iter().map(|p| p.1), 0.08);
    let layout = PanelLayout {
        top: 10,
        bottom: 5,
        x_labels: 50,
        y_labels: 90,
    };
    let mut chart = panel(&root, None, layout)
        .build_cartesian_2d(0.0..(c.evaluations.max(1) as f64 + 1.0), y0..y1)?;
    draw_axes(
        &mut chart,
        "evaluation",
        &c.objective,
        fmt_lin_tick,
        fmt_lin_tick,
    )?;
    chart
        .draw_series(
            c.points
                .iter()
                .map(|&p| Circle::new(p, 3, color(0).mix(0.6).filled())),
        )?
        .label("a feasible point")
        .legend(|(x, y)| Circle::new((x + 12, y), 3, color(0).filled()));
    chart
        .draw_series(LineSeries::new(c.best.clone(), color(1).stroke_width(3)))?
        .label("the best so far")
        .legend(legend_line(color(1), 3));
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
}
